//! The casting's surface as a triangle mesh (the article's §3.3): the iso-surface
//! φ_metal = ½ of the metaball field, extracted by surface nets (one vertex per voxel
//! cube the surface crosses, at the mean of its edge crossings; one quad per crossed
//! edge, split into two triangles, wound so that normals point out of the metal).
//! The field is padded with zeros, so the surface is closed. A 2-D section becomes a
//! slab one r0 thick about z = 0 ([`slab`]). Written as ASCII PLY or STL, which
//! ParaView, MeshLab and Blender read.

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

    /// Writes the mesh as PLY, or as ASCII STL if `path` ends in `.stl`.
    pub fn write(&self, path: &Path) -> Result<(), PostError> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("stl"))
        {
            self.write_stl(path)
        } else {
            self.write_ply(path)
        }
    }

    /// ASCII STL: a facet per triangle with its unit normal, m.
    pub fn write_stl(&self, path: &Path) -> Result<(), PostError> {
        let werr = |e: std::io::Error| PostError::Write {
            path: path.display().to_string(),
            source: e,
        };
        let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(werr)?);
        writeln!(w, "solid mpscast_casting").map_err(werr)?;
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            let (u, v) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
                .sqrt()
                .max(f64::MIN_POSITIVE);
            writeln!(
                w,
                "  facet normal {:e} {:e} {:e}",
                n[0] / l,
                n[1] / l,
                n[2] / l
            )
            .map_err(werr)?;
            writeln!(w, "    outer loop").map_err(werr)?;
            for p in [a, b, c] {
                writeln!(w, "      vertex {:.7e} {:.7e} {:.7e}", p[0], p[1], p[2]).map_err(werr)?;
            }
            writeln!(w, "    endloop\n  endfacet").map_err(werr)?;
        }
        writeln!(w, "endsolid mpscast_casting").map_err(werr)?;
        w.flush().map_err(werr)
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
    // a 2-D section: its outline extruded to a slab one r0 thick, centred on z = 0
    slab(&grid, &phi, 0.5, r0)
}

/// A 2-D field's region φ ≥ `iso` as a closed slab from z = −thickness/2 to
/// +thickness/2. Each grid square is cut into four triangles about its centre
/// (valued at the mean of its corners), each triangle clipped to φ ≥ iso with the
/// crossings interpolated on its edges; a crossing is one vertex shared by every
/// triangle on its edge, so the caps close up, and each cut edge becomes a wall. The
/// field is padded with φ = 0 outside the grid.
pub fn slab(grid: &Grid, values: &[f64], iso: f64, thickness: f64) -> Mesh {
    let (nx, ny) = (grid.n[0] as i64, grid.n[1] as i64);
    let node = |i: i64, j: i64| -> u64 { ((j + 1) * (nx + 2) + (i + 1)) as u64 };
    let centre_id =
        |i: i64, j: i64| -> u64 { ((nx + 2) * (ny + 2) + (j + 1) * (nx + 2) + (i + 1)) as u64 };
    let value = |i: i64, j: i64| -> f64 {
        if i < 0 || j < 0 || i >= nx || j >= ny {
            -iso
        } else {
            values[grid.index([i as usize, j as usize, 0])] - iso
        }
    };
    let pos = |i: f64, j: f64| -> [f64; 2] {
        [
            grid.origin[0] + (i + 0.5) * grid.h,
            grid.origin[1] + (j + 0.5) * grid.h,
        ]
    };
    // cap vertices (2-D), keyed by the node or by the edge a crossing lies on
    let mut index: HashMap<(u64, u64), u32> = HashMap::new();
    let mut xy: Vec<[f64; 2]> = Vec::new();
    let mut vertex = |key: (u64, u64), p: [f64; 2]| -> u32 {
        *index.entry(key).or_insert_with(|| {
            xy.push(p);
            (xy.len() - 1) as u32
        })
    };
    let mut caps: Vec<[u32; 3]> = Vec::new();
    let mut walls: Vec<[u32; 2]> = Vec::new();
    for j in -1..ny {
        for i in -1..nx {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let cv: Vec<f64> = corners.iter().map(|&(a, b)| value(a, b)).collect();
            let centre_v = 0.25 * cv.iter().sum::<f64>() + 0.0;
            let centre = (
                centre_id(i, j),
                pos(i as f64 + 0.5, j as f64 + 0.5),
                centre_v,
            );
            for k in 0..4 {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                // counter-clockwise: a, b, centre
                let tri = [
                    (node(a.0, a.1), pos(a.0 as f64, a.1 as f64), cv[k]),
                    (node(b.0, b.1), pos(b.0 as f64, b.1 as f64), cv[(k + 1) % 4]),
                    centre,
                ];
                if tri.iter().all(|t| t.2 < 0.0) {
                    continue;
                }
                // the clipped polygon, counter-clockwise; the cut edge goes from the
                // crossing leaving the region to the one entering it
                let mut poly: Vec<u32> = Vec::with_capacity(4);
                let mut cut: [Option<u32>; 2] = [None, None];
                for e in 0..3 {
                    let (p, q) = (tri[e], tri[(e + 1) % 3]);
                    if p.2 >= 0.0 {
                        poly.push(vertex((p.0, p.0), p.1));
                    }
                    if (p.2 >= 0.0) != (q.2 >= 0.0) {
                        let t = p.2 / (p.2 - q.2);
                        let x = [
                            p.1[0] + t * (q.1[0] - p.1[0]),
                            p.1[1] + t * (q.1[1] - p.1[1]),
                        ];
                        let v = vertex((p.0.min(q.0), p.0.max(q.0)), x);
                        poly.push(v);
                        cut[if p.2 >= 0.0 { 0 } else { 1 }] = Some(v);
                    }
                }
                for m in 1..poly.len().saturating_sub(1) {
                    caps.push([poly[0], poly[m], poly[m + 1]]);
                }
                if let [Some(out), Some(back)] = cut {
                    walls.push([out, back]);
                }
            }
        }
    }
    let n = xy.len() as u32;
    let (lo, hi) = (-0.5 * thickness, 0.5 * thickness);
    let mut mesh = Mesh::default();
    mesh.vertices.extend(xy.iter().map(|p| [p[0], p[1], hi]));
    mesh.vertices.extend(xy.iter().map(|p| [p[0], p[1], lo]));
    for t in &caps {
        mesh.triangles.push(*t);
        mesh.triangles.push([t[0] + n, t[2] + n, t[1] + n]);
    }
    // a wall on each cut, the region on its left: facing out to its right
    for &[a, b] in &walls {
        mesh.triangles.push([a + n, b + n, b]);
        mesh.triangles.push([a + n, b, a]);
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every directed edge once and its reverse once: closed, and wound one way.
    fn assert_closed_and_oriented(m: &Mesh) {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &c) in &edges {
            assert_eq!(c, 1, "edge {a}-{b} used {c} times one way");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} is open");
        }
        // no two vertices at one place
        let mut seen = std::collections::HashSet::new();
        for v in &m.vertices {
            assert!(seen.insert(v.map(f64::to_bits)), "duplicated vertex {v:?}");
        }
    }

    /// A 2-D disc with a hole, φ = 1 − |r − 0.6|/0.4 (φ ≥ ½ for r in [0.4, 0.8]), as
    /// a slab 0.1 thick: closed, oriented, centred on z = 0, its volume the ring's
    /// area π (0.8² − 0.4²) × 0.1 within 1 %.
    #[test]
    fn a_2d_ring_becomes_a_closed_slab() {
        let g = Grid::covering(2, &[-1.0, -1.0], &[1.0, 1.0], 0.02);
        let phi: Vec<f64> = (0..g.len())
            .map(|c| {
                let x = g.centre(c);
                let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                1.0 - (r - 0.6).abs() / 0.4
            })
            .collect();
        let m = slab(&g, &phi, 0.5, 0.1);
        assert_closed_and_oriented(&m);
        let exact = std::f64::consts::PI * (0.64 - 0.16) * 0.1;
        let v = m.volume();
        assert!((v / exact - 1.0).abs() < 0.01, "volume {v} vs {exact}");
        let (zmin, zmax) = m
            .vertices
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v[2]), b.max(v[2]))
            });
        assert_eq!((zmin, zmax), (-0.05, 0.05));
    }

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
