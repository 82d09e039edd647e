//! The casting's surface as a triangle mesh (the article's §3.3): the iso-surface
//! φ_metal = ½ of the metaball field, extracted by surface nets (one vertex per voxel
//! cube the surface crosses, at the mean of its edge crossings; one quad per crossed
//! edge, split into two triangles, wound so that normals point out of the metal).
//! The field is padded with zeros, so the surface is closed. A 2-D section becomes a
//! slab one voxel thick. Written as ASCII PLY, which ParaView, MeshLab and Blender read.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use crate::field::{metaball, Grid, SMOOTHING};
use crate::result::Frame;
use crate::PostError;

#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Volume enclosed (divergence theorem); positive when the winding is outward.
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }

    pub fn write_ply(&self, path: &Path) -> Result<(), PostError> {
        let werr = |e: std::io::Error| PostError::Write {
            path: path.display().to_string(),
            source: e,
        };
        let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(werr)?);
        write!(
            w,
            "ply\nformat ascii 1.0\ncomment mpscast casting surface (metaball iso-surface), m\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            self.vertices.len(),
            self.triangles.len()
        )
        .map_err(werr)?;
        for v in &self.vertices {
            writeln!(w, "{:.7e} {:.7e} {:.7e}", v[0], v[1], v[2]).map_err(werr)?;
        }
        for t in &self.triangles {
            writeln!(w, "3 {} {} {}", t[0], t[1], t[2]).map_err(werr)?;
        }
        w.flush().map_err(werr)
    }
}

/// Surface nets of `values` (nodes at voxel centres of `grid`, 3-D layout) at `iso`.
pub fn surface_nets(grid: &Grid, values: &[f64], iso: f64) -> Mesh {
    // padded node array: index p = voxel + 1, zero outside
    let n = [grid.n[0] + 2, grid.n[1] + 2, grid.n[2] + 2];
    let at = |p: [usize; 3]| -> f64 {
        if (0..3).any(|a| p[a] == 0 || p[a] > grid.n[a]) {
            -iso
        } else {
            values[grid.index([p[0] - 1, p[1] - 1, p[2] - 1])] - iso
        }
    };
    let node_pos = |p: [usize; 3]| -> [f64; 3] {
        let mut x = [0.0; 3];
        for a in 0..3 {
            x[a] = grid.origin[a] + (p[a] as f64 - 0.5) * grid.h;
        }
        x
    };
    let mut mesh = Mesh::default();
    let mut vertex_of: HashMap<[usize; 3], u32> = HashMap::new();
    // cubes have lower corners 0..n-1 per axis
    for cz in 0..n[2] - 1 {
        for cy in 0..n[1] - 1 {
            for cx in 0..n[0] - 1 {
                let c = [cx, cy, cz];
                let mut sum = [0.0; 3];
                let mut k = 0;
                for a in 0..3 {
                    for corner in 0..4 {
                        // the 4 edges along axis a of this cube
                        let mut p = c;
                        let (b1, b2) = ((a + 1) % 3, (a + 2) % 3);
                        p[b1] += corner & 1;
                        p[b2] += corner >> 1 & 1;
                        let mut q = p;
                        q[a] += 1;
                        let (v0, v1) = (at(p), at(q));
                        if (v0 >= 0.0) != (v1 >= 0.0) {
                            let t = v0 / (v0 - v1);
                            let x0 = node_pos(p);
                            let x1 = node_pos(q);
                            for m in 0..3 {
                                sum[m] += x0[m] + t * (x1[m] - x0[m]);
                            }
                            k += 1;
                        }
                    }
                }
                if k > 0 {
                    vertex_of.insert(c, mesh.vertices.len() as u32);
                    mesh.vertices.push(sum.map(|s| s / k as f64));
                }
            }
        }
    }
    // one quad per crossed edge; edges whose 4 surrounding cubes exist
    for pz in 1..n[2] {
        for py in 1..n[1] {
            for px in 1..n[0] {
                let p = [px, py, pz];
                for a in 0..3 {
                    let mut q = p;
                    q[a] += 1;
                    if q[a] >= n[a] {
                        continue;
                    }
                    let (v0, v1) = (at(p), at(q));
                    if (v0 >= 0.0) == (v1 >= 0.0) {
                        continue;
                    }
                    let (i, j) = ((a + 1) % 3, (a + 2) % 3);
                    let mut c1 = p;
                    c1[i] -= 1;
                    let mut c2 = c1;
                    c2[j] -= 1;
                    let mut c3 = p;
                    c3[j] -= 1;
                    let ids: Option<Vec<u32>> = [p, c1, c2, c3]
                        .iter()
                        .map(|c| vertex_of.get(c).copied())
                        .collect();
                    let Some(mut v) = ids else { continue };
                    if v0 < 0.0 {
                        v.reverse();
                    }
                    mesh.triangles.push([v[0], v[1], v[2]]);
                    mesh.triangles.push([v[0], v[2], v[3]]);
                }
            }
        }
    }
    mesh
}

/// The metal surface of a frame, from a field on voxels of side `voxel` × r0.
pub fn casting_surface(frame: &Frame, r0: f64, voxel: f64) -> Mesh {
    let d = frame.dim;
    let metal: Vec<usize> = (0..frame.len())
        .filter(|&i| frame.kind[i].is_metal())
        .collect();
    if metal.is_empty() {
        return Mesh::default();
    }
    let s = SMOOTHING * r0;
    let mut lo = vec![f64::INFINITY; d];
    let mut hi = vec![f64::NEG_INFINITY; d];
    for &i in &metal {
        for a in 0..d {
            lo[a] = lo[a].min(frame.pos(i)[a] - 2.0 * s);
            hi[a] = hi[a].max(frame.pos(i)[a] + 2.0 * s);
        }
    }
    let h = voxel * r0;
    let grid = Grid::covering(d, &lo, &hi, h);
    let phi = metaball(&grid, metal.iter().map(|&i| (frame.pos(i), frame.r0[i])), s);
    if d == 3 {
        return surface_nets(&grid, &phi, 0.5);
    }
    // a 2-D section: one layer of nodes at z = 0, extruded by the zero padding
    let g3 = Grid {
        dim: 3,
        origin: [grid.origin[0], grid.origin[1], -0.5 * h],
        h,
        n: [grid.n[0], grid.n[1], 1],
    };
    surface_nets(&g3, &phi, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ball of φ = 1 − |x|/R (iso ½ at R/2): closed, outward, the right volume.
    #[test]
    fn sphere_volume_and_winding() {
        let g = Grid::covering(3, &[-1.0; 3], &[1.0; 3], 0.05);
        let phi: Vec<f64> = (0..g.len())
            .map(|c| {
                let x = g.centre(c);
                1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()
            })
            .collect();
        let m = surface_nets(&g, &phi, 0.5);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.125;
        let v = m.volume();
        assert!((v / exact - 1.0).abs() < 0.02, "volume {v} vs {exact}");
        // closed: every edge is shared by exactly two triangles
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2));
    }
}
