//! Isolated liquid: the shrinkage that liquid cut off from every free surface must
//! leave inside the casting (design §5: "liquid cut off by a solid bridge leaves an
//! internal cavity"), found from the frames of a result.
//!
//! The voids of the last frame (the rest of the report) show where the particles
//! put the deficit; they see a cavity only once it is about a particle wide, and the
//! shrinkage of a small pocket ends as gaps between particles narrower than that. So
//! the report also follows the feeding, the way casting codes predict internal
//! shrinkage from isolated liquid: in each frame the liquid particles are split into
//! connected groups (centres closer than [`LINK`] r0), and a group is **open** if one
//! of its particles has, within [`REACH`] r0 of its centre, a voxel of a void that
//! reaches the top (the pipe or the space above the metal; voxels and metaball field
//! as in the last-frame analysis), else **cut off**. A particle's liquid is isolated from the
//! first frame after which it is in a cut-off group in every frame until it freezes;
//! the particles isolated from the same frame and group form one **pocket**. Its
//! shrinkage, Σ (r0_i^d − m_i/ρ_s,i) over its particles at that frame, is what no
//! liquid from outside can feed. The frames set the time resolution: a pocket is
//! dated at the first frame that shows it cut off, and shrinkage between the true
//! moment and that frame is not counted.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use mpscast_pipeline::material::Materials;
use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::Kind;
use mpscast_stages::neighbour::{components, CellList};

use super::{bridge_above, Bridge, Voxels};
use crate::field::Grid;
use crate::result::{Frame, ResultFile};
use crate::PostError;

/// Liquid particles whose centres are closer than this × r0 belong to one group
/// (nearest and diagonal lattice neighbours, √2 = 1.41; not across a layer of solid).
pub const LINK: f64 = 1.5;

/// A liquid particle is at the open surface if an open void's voxel lies within this
/// × r0 of its centre. The void's edge (φ = ½) lies r0/2 beyond a flat surface's
/// centres, so under a lid of one solid particle it starts 1.5 r0 from the liquid's
/// centres; at the bottom of a narrow pipe the smoothing pulls it in from 0.5 r0 to
/// about r0 (measured 1.04 r0 at the tip of the Sn section's pipe).
pub const REACH: f64 = 1.25;

/// One pocket of isolated liquid.
#[derive(Clone, Debug, Serialize)]
pub struct Pocket {
    /// Time of the first frame from which its liquid stays cut off until it freezes, s.
    pub cut_off_at: f64,
    pub particles: usize,
    /// Σ r0^d of its particles at that frame, m³ (m² per unit depth in 2-D).
    pub liquid_volume: f64,
    /// Σ (r0^d − m/ρ_s) at that frame: the shrinkage it still has to undergo, which
    /// stays inside the casting.
    pub shrinkage: f64,
    pub centroid: Vec<f64>,
    /// Lowest and highest point of its particles at that frame (centre ∓ r0/2), m.
    pub bottom: f64,
    pub top: f64,
    /// The solid metal above it at that frame, along the vertical through its
    /// highest particle; `above` is "pipe", "top", "cavity", "mold" or "liquid" (metal
    /// that is not solid there: φ_solid < ½ ≤ φ_metal).
    pub bridge: Option<Bridge>,
    /// Internal cavities of the last frame in its former extent (a cavity's centroid
    /// within [`EXTENT`] r0 of one of its particles at the cut-off frame), m³.
    pub cavity_volume: f64,
    /// `cavity_volume` / `shrinkage`: how much of the shrinkage it could not feed
    /// ended as a cavity where it was (the rest stays as gaps between particles).
    pub captured: Option<f64>,
    /// Ids of its particles (for outlining where it froze).
    #[serde(skip)]
    pub ids: Vec<usize>,
    /// Their positions at the cut-off frame, flat.
    #[serde(skip)]
    pub positions: Vec<f64>,
}

/// A cavity lies in a pocket's former extent if its centroid is within this × r0 of
/// one of the pocket's particles at the cut-off frame (a particle's own cell and
/// its nearest neighbours' half-way points).
pub const EXTENT: f64 = 1.5;

impl Pocket {
    /// The least distance from `x` to its particles at the cut-off frame.
    pub fn distance_to(&self, x: &[f64]) -> f64 {
        let d = x.len();
        self.positions
            .chunks(d)
            .map(|p| (0..d).map(|a| (p[a] - x[a]).powi(2)).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }
}

/// All pockets of a result, largest shrinkage first.
#[derive(Clone, Debug, Serialize)]
pub struct IsolatedLiquid {
    pub pockets: Vec<Pocket>,
    /// Σ of the pockets' shrinkage.
    pub shrinkage: f64,
    /// Σ of the pockets' `cavity_volume`, and its share of `shrinkage`.
    pub cavity_volume: f64,
    pub captured: Option<f64>,
    /// Frames examined.
    pub frames: usize,
}

/// The liquid of one frame: rows, whether each row's group is cut off, and its
/// group (the index in `rows` of its first member).
struct LiquidGroups {
    rows: Vec<usize>,
    cut_off: Vec<bool>,
    group: Vec<usize>,
}

/// The liquid particles of one frame (in row order) with their groups: what the
/// analysis keeps of a frame.
struct LiquidFrame {
    time: f64,
    dim: usize,
    id: Vec<usize>,
    material: Vec<u8>,
    /// Flat, `dim` per particle.
    position: Vec<f64>,
    r0: Vec<f64>,
    cut_off: Vec<bool>,
    /// The group, named by its first particle here.
    group: Vec<usize>,
}

impl LiquidFrame {
    fn of(frame: &Frame, g: LiquidGroups) -> Self {
        let d = frame.dim;
        LiquidFrame {
            time: frame.time,
            dim: d,
            id: g.rows.iter().map(|&i| frame.id[i]).collect(),
            material: g.rows.iter().map(|&i| frame.material[i]).collect(),
            position: g.rows.iter().flat_map(|&i| frame.pos(i).to_vec()).collect(),
            r0: g.rows.iter().map(|&i| frame.r0[i]).collect(),
            cut_off: g.cut_off,
            group: g.group,
        }
    }

    fn pos(&self, q: usize) -> &[f64] {
        &self.position[q * self.dim..(q + 1) * self.dim]
    }
}

/// A frame's voxels over the metal's box (one r0 around it, one r0 and a voxel above
/// its top, so that the top layer is open wherever the metal does not reach it), and
/// which void components reach that top layer.
struct OpenVoxels {
    v: Voxels,
    open: Vec<bool>,
}

fn voxelise(frame: &Frame, r0: f64, h: f64, with_solid: bool) -> Option<OpenVoxels> {
    let d = frame.dim;
    let up = d - 1;
    let mut lo = vec![f64::INFINITY; d];
    let mut hi = vec![f64::NEG_INFINITY; d];
    for i in (0..frame.len()).filter(|&i| frame.kind[i].is_metal()) {
        let x = frame.pos(i);
        for a in 0..d {
            lo[a] = lo[a].min(x[a] - frame.r0[i] - r0);
            hi[a] = hi[a].max(x[a] + frame.r0[i] + r0);
        }
    }
    if !lo[0].is_finite() {
        return None;
    }
    hi[up] += h;
    let v = Voxels::of(Grid::covering(d, &lo, &hi, h), frame, r0, with_solid);
    let g = &v.grid;
    let mut open = vec![false; v.count];
    for c in 0..g.len() {
        if v.label[c] != u32::MAX && g.ijk(c)[up] == g.n[up] - 1 {
            open[v.label[c] as usize] = true;
        }
    }
    Some(OpenVoxels { v, open })
}

/// Whether a voxel of an open void lies within `reach` of `x`.
fn near_open_void(o: &OpenVoxels, x: &[f64], reach: f64) -> bool {
    let g = &o.v.grid;
    let d = g.dim;
    let Some((lo, hi)) = g.span(x, reach) else {
        return false;
    };
    for kz in lo[2]..hi[2] {
        for ky in lo[1]..hi[1] {
            for kx in lo[0]..hi[0] {
                let c = g.index([kx, ky, kz]);
                let l = o.v.label[c];
                if l == u32::MAX || !o.open[l as usize] {
                    continue;
                }
                let p = g.centre(c);
                let r2: f64 = (0..d).map(|a| (p[a] - x[a]).powi(2)).sum();
                if r2 <= reach * reach {
                    return true;
                }
            }
        }
    }
    false
}

/// The liquid groups of `frame` and which of them are cut off.
fn liquid_groups(frame: &Frame, voxels: Option<&OpenVoxels>, r0: f64) -> LiquidGroups {
    let liquid: Vec<bool> = frame.kind.iter().map(|&k| k == Kind::Liquid).collect();
    let rows: Vec<usize> = (0..frame.len()).filter(|&i| liquid[i]).collect();
    let n = rows.len();
    let mut group: Vec<usize> = (0..n).collect();
    if n > 0 {
        let link = LINK * r0;
        let pos = &frame.position;
        let near = CellList::build(pos, frame.dim, link, Some(&liquid)).neighbours(
            pos,
            link,
            Some(&liquid),
        );
        // row → index among the liquid rows
        let mut q_of = vec![usize::MAX; frame.len()];
        for (q, &i) in rows.iter().enumerate() {
            q_of[i] = q;
        }
        // a group is named by its first member
        let (label, first) = components(
            n,
            |_| true,
            |q, f| near.of(rows[q]).iter().for_each(|&j| f(q_of[j as usize])),
        );
        group = label.iter().map(|&l| first[l as usize]).collect();
    }
    let mut open = vec![false; n];
    if let Some(v) = voxels {
        for (q, &i) in rows.iter().enumerate() {
            if !open[group[q]] && near_open_void(v, frame.pos(i), REACH * r0) {
                open[group[q]] = true;
            }
        }
    }
    LiquidGroups {
        cut_off: (0..n).map(|q| !open[group[q]]).collect(),
        rows,
        group,
    }
}

/// Per row of `frame`: whether it is liquid in a group cut off from every free
/// surface in this frame (the pictures' `feeding` field).
pub fn cut_off_liquid(frame: &Frame, r0: f64, voxel: f64) -> Vec<bool> {
    let voxels = if frame.kind.contains(&Kind::Liquid) {
        voxelise(frame, r0, voxel * r0, false)
    } else {
        None
    };
    let g = liquid_groups(frame, voxels.as_ref(), r0);
    let mut out = vec![false; frame.len()];
    for (&i, &c) in g.rows.iter().zip(&g.cut_off) {
        out[i] = c;
    }
    out
}

/// For each particle id (below `capacity`), the first frame of the unbroken run of
/// frames, up to its last frame as liquid, in which it was liquid and cut off; None if
/// it was open in its last liquid frame or never liquid. `liquid[f]` lists the liquid
/// particles of frame f as (id, cut off).
fn isolated_since(liquid: &[Vec<(usize, bool)>], capacity: usize) -> Vec<Option<usize>> {
    let mut since = vec![None; capacity];
    let mut broken = vec![false; capacity];
    for f in (0..liquid.len()).rev() {
        for &(id, cut_off) in &liquid[f] {
            if broken[id] {
                continue;
            }
            if cut_off {
                since[id] = Some(f);
            } else {
                broken[id] = true;
            }
        }
    }
    since
}

/// The isolated liquid of a result, every frame examined.
pub fn isolated_liquid(file: &ResultFile, voxel: f64) -> Result<IsolatedLiquid, PostError> {
    file.check_voxel(voxel)?;
    let r0 = file.config.r0;
    let h = voxel * r0;
    let d = file.dim;
    let materials = Materials::from_config(&file.config);
    let mass = file.per_particle("mass")?;
    let frames = file.times.len();
    // The frames are read in turn (one file handle) and examined in parallel a few at
    // a time (each frame's groups depend on that frame alone); only their liquid
    // particles are kept.
    const CHUNK: usize = 8;
    let mut liquid: Vec<LiquidFrame> = Vec::with_capacity(frames);
    for first in (0..frames).step_by(CHUNK) {
        let chunk = (first..(first + CHUNK).min(frames))
            .map(|f| file.frame(f))
            .collect::<Result<Vec<_>, _>>()?;
        liquid.par_extend(chunk.into_par_iter().map(|frame| {
            let voxels = if frame.kind.contains(&Kind::Liquid) {
                voxelise(&frame, r0, h, false)
            } else {
                None
            };
            LiquidFrame::of(&frame, liquid_groups(&frame, voxels.as_ref(), r0))
        }));
    }
    let since = isolated_since(
        &liquid
            .iter()
            .map(|l| {
                l.id.iter()
                    .copied()
                    .zip(l.cut_off.iter().copied())
                    .collect()
            })
            .collect::<Vec<Vec<_>>>(),
        mass.len(),
    );
    // pockets: (frame, group) → its liquid rows, in frame and group order
    let mut members: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (f, l) in liquid.iter().enumerate() {
        for (q, &id) in l.id.iter().enumerate() {
            if since[id] == Some(f) {
                members.entry((f, l.group[q])).or_default().push(q);
            }
        }
    }
    let up = d - 1;
    let mut pockets = Vec::with_capacity(members.len());
    let mut voxels_of: Option<(usize, Option<OpenVoxels>)> = None;
    for (&(f, _), rows) in &members {
        let l = &liquid[f];
        // A frame that starts a pocket is read and voxelised again, with the solid
        // field for its bridge: keeping every frame's voxels would hold the run.
        if voxels_of.as_ref().is_none_or(|(vf, _)| *vf != f) {
            voxels_of = Some((f, voxelise(&file.frame(f)?, r0, h, true)));
        }
        let mut liquid_volume = 0.0;
        let mut shrinkage = 0.0;
        let mut centroid = vec![0.0; d];
        let mut top = f64::NEG_INFINITY;
        let mut bottom = f64::INFINITY;
        let mut highest = rows[0];
        for &q in rows {
            let m = materials.get(l.material[q]);
            let ts = m.melting.map_or(0.0, |(ts, _)| ts);
            let v = particle_volume(l.r0[q], d);
            liquid_volume += v;
            shrinkage += v - mass[l.id[q]] / m.density(ts, 1.0);
            let x = l.pos(q);
            for a in 0..d {
                centroid[a] += x[a] / rows.len() as f64;
            }
            bottom = bottom.min(x[up] - 0.5 * l.r0[q]);
            if x[up] + 0.5 * l.r0[q] > top {
                top = x[up] + 0.5 * l.r0[q];
                highest = q;
            }
        }
        let bridge = voxels_of
            .as_ref()
            .and_then(|(_, v)| v.as_ref())
            .and_then(|o| bridge_above(&o.v, &o.open, &o.v.is_solid, l.pos(highest), top));
        pockets.push(Pocket {
            cut_off_at: l.time,
            particles: rows.len(),
            liquid_volume,
            shrinkage,
            centroid,
            bottom,
            top,
            bridge,
            cavity_volume: 0.0,
            captured: None,
            ids: rows.iter().map(|&q| l.id[q]).collect(),
            positions: rows.iter().flat_map(|&q| l.pos(q).to_vec()).collect(),
        });
    }
    pockets.sort_by(|a, b| b.shrinkage.total_cmp(&a.shrinkage));
    Ok(IsolatedLiquid {
        shrinkage: pockets.iter().fold(0.0, |a, p| a + p.shrinkage),
        cavity_volume: 0.0,
        captured: None,
        pockets,
        frames,
    })
}

/// Gives each internal cavity to the pocket in whose former extent it lies (the
/// nearest, if several), and sums what each pocket and all of them hold.
pub fn assign_cavities(iso: &mut IsolatedLiquid, cavities: &[super::Cavity], r0: f64) {
    for c in cavities {
        let best = iso
            .pockets
            .iter()
            .enumerate()
            .map(|(n, p)| (p.distance_to(&c.centroid), n))
            .filter(|&(dist, _)| dist <= EXTENT * r0)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, n)) = best {
            iso.pockets[n].cavity_volume += c.volume;
        }
    }
    let share = |v: f64, s: f64| (s > 0.0).then(|| v / s);
    for p in &mut iso.pockets {
        p.captured = share(p.cavity_volume, p.shrinkage);
    }
    iso.cavity_volume = iso.pockets.iter().map(|p| p.cavity_volume).sum();
    iso.captured = share(iso.cavity_volume, iso.shrinkage);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pocket of the 2-D particles at `at` (r0 = 1 mm) with shrinkage `s`.
    fn pocket(at: &[[f64; 2]], s: f64) -> Pocket {
        Pocket {
            cut_off_at: 0.0,
            particles: at.len(),
            liquid_volume: 0.0,
            shrinkage: s,
            centroid: vec![0.0, 0.0],
            bottom: 0.0,
            top: 0.0,
            bridge: None,
            cavity_volume: 0.0,
            captured: None,
            ids: (0..at.len()).collect(),
            positions: at.iter().flatten().copied().collect(),
        }
    }

    fn cavity(volume: f64, x: f64, y: f64) -> super::super::Cavity {
        super::super::Cavity {
            volume,
            centroid: vec![x, y],
            bottom: y,
            top: y,
            bridge: None,
        }
    }

    /// Pocket A is two particles at (0, 0) and (1, 0) mm, pocket B one at (10, 0) mm,
    /// r0 = 1 mm. A cavity centred 1.4 mm above A's second particle is A's (within
    /// 1.5 r0); one 1.2 mm from A's first and 8.8 mm from B is A's (the nearer); one
    /// 1.5 mm right of B is B's; one 1.6 mm under B is nobody's. A holds 3 of its 4,
    /// B 1 of its 2; of 6 in all, 4.
    #[test]
    fn a_cavity_counts_for_the_pocket_in_whose_extent_it_lies() {
        let mut iso = IsolatedLiquid {
            pockets: vec![
                pocket(&[[0.0, 0.0], [1e-3, 0.0]], 4.0),
                pocket(&[[10e-3, 0.0]], 2.0),
            ],
            shrinkage: 6.0,
            cavity_volume: 0.0,
            captured: None,
            frames: 1,
        };
        let cavities = [
            cavity(2.0, 1e-3, 1.4e-3),
            cavity(1.0, -1.2e-3, 0.0),
            cavity(1.0, 11.5e-3, 0.0),
            cavity(5.0, 10e-3, -1.6e-3),
        ];
        assign_cavities(&mut iso, &cavities, 1e-3);
        assert_eq!(iso.pockets[0].cavity_volume, 3.0);
        assert_eq!(iso.pockets[0].captured, Some(0.75));
        assert_eq!(iso.pockets[1].cavity_volume, 1.0);
        assert_eq!(iso.pockets[1].captured, Some(0.5));
        assert_eq!(iso.cavity_volume, 4.0);
        assert_eq!(iso.captured, Some(4.0 / 6.0));
    }

    /// Particle 0 is cut off in every frame; 1 is cut off, open for a frame (a pocket
    /// that was not yet shut), then cut off until it freezes after frame 3; 2 is open
    /// in its last liquid frame; 3 is never liquid.
    #[test]
    fn isolated_from_the_last_unbroken_run_of_cut_off_frames() {
        let frames = vec![
            vec![(0, true), (1, true), (2, true)],
            vec![(0, true), (1, false), (2, true)],
            vec![(0, true), (1, true), (2, false)],
            vec![(0, true), (1, true)],
            vec![(0, true)],
        ];
        assert_eq!(
            isolated_since(&frames, 4),
            vec![Some(0), Some(2), None, None]
        );
    }
}
