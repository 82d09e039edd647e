//! The shrinkage report (design §7) of the last frame of a result: the mold cavity is
//! voxelised, metal and mold are marked by their metaball fields (φ ≥ ½), and the
//! voids (neither metal nor mold) are labelled by connectivity below a reference
//! height, the higher of the highest metal point and the **fill level** (the height
//! to which the metal's liquid volume would fill this mold): a void open to the top
//! is the **pipe** (outer shrinkage, including a top surface that sank all over), an
//! enclosed void is an **internal cavity**. For
//! each internal cavity the report gives the solid **bridge** above it, along the
//! vertical through its centroid.
//!
//! Balance: the voids add up to the volume the metal lost, (1 − ρ_l/ρ_s) × the metal's
//! liquid volume Σ m/ρ_l (ρ at the melting point), up to what stays dispersed as
//! small gaps between particles (below `min_cavity`; reported) and the voxel
//! resolution. In 2-D every volume is an area per unit depth (m²), said in the JSON.
//!
//! Isolated liquid ([`isolated`]): the pockets of liquid that were cut off from every
//! free surface, followed through the frames, and the shrinkage each must leave
//! inside the casting whether or not the particles show it as a cavity.
//!
//! Also: the casting's freezing time (the last particle to freeze), where that was,
//! and the Niyama criterion G/√Ṫ over the metal (minimum and percentiles).

use serde::Serialize;

use mpscast_pipeline::material::Materials;
use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::Kind;

pub mod isolated;

pub use isolated::{IsolatedLiquid, Pocket};

use crate::field::{label::components, metaball, Grid, SMOOTHING};
use crate::result::{Frame, ResultFile};
use crate::PostError;

/// Options of the analysis.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// Voxel side as a fraction of r0.
    pub voxel: f64,
    /// Voids smaller than this × r0^d are counted as dispersed, not as cavities.
    pub min_cavity: f64,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            voxel: 0.25,
            min_cavity: 1.0,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Pipe {
    /// m³ (m² per unit depth in 2-D).
    pub volume: f64,
    /// From the highest metal point down to the pipe's lowest point, m.
    pub depth: f64,
    /// Lowest point of the pipe, m (vertical coordinate).
    pub bottom: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Bridge {
    /// Metal along the vertical through the cavity's centroid, from the cavity's top
    /// upward: bottom and top height, m, and thickness.
    pub bottom: f64,
    pub top: f64,
    pub thickness: f64,
    /// What is above the bridge: "pipe", "cavity" (another one), "top" (the bridge
    /// reaches the highest metal level), "mold", or for a pocket's solid bridge
    /// "liquid" (metal that is not solid there).
    pub above: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Cavity {
    pub volume: f64,
    pub centroid: Vec<f64>,
    /// Lowest and highest point, m (vertical coordinate).
    pub bottom: f64,
    pub top: f64,
    pub bridge: Option<Bridge>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Niyama {
    /// K^½ s^½ m⁻¹ (multiply by 1e-3 for (K s)^½/mm).
    pub min: Option<f64>,
    pub p10: Option<f64>,
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub particles: usize,
    pub units: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Balance {
    /// Pipe + internal cavities + dispersed voids.
    pub cavity_volume: f64,
    /// (1 − ρ_l/ρ_s) × Σ m/ρ_l.
    pub expected_deficit: f64,
    /// cavity_volume / expected_deficit − 1.
    pub relative_error: Option<f64>,
    /// Voids below `min_cavity` (part of cavity_volume).
    pub dispersed_volume: f64,
    /// Σ m/ρ_l − Σ r0_i^d: what the particles themselves lost.
    pub particle_deficit: f64,
    /// Σ r0_i^d of the metal at the end.
    pub metal_volume: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub result: String,
    pub time: f64,
    pub dimension: usize,
    /// "m3", or "m2 per unit depth (2-D section)".
    pub volume_units: String,
    pub metal_particles: usize,
    pub liquid_particles: usize,
    pub pipe: Pipe,
    pub internal_cavities: Vec<Cavity>,
    /// Liquid cut off from every free surface until it froze, and its shrinkage.
    pub isolated_liquid: IsolatedLiquid,
    /// Time the last metal particle froze, s (None if some metal is still liquid).
    pub freezing_time: Option<f64>,
    pub last_to_freeze: Option<Vec<f64>>,
    pub niyama: Niyama,
    pub balance: Balance,
    /// Highest metal point at the end, m.
    pub top_height: f64,
    /// The height the metal's liquid volume Σ m/ρ_l fills this mold to, m: voids
    /// count up to the higher of it and `top_height`.
    pub fill_level: f64,
    pub voxel_size: f64,
    /// The pipe and the internal cavities (numbered as listed, from 1) on the
    /// section a picture shows (the mid-plane in 3-D): for outlining them.
    #[serde(skip)]
    pub outlines: Vec<crate::render::Outline>,
}

fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    Some(sorted[i])
}

/// The report of the last frame of `file`.
pub fn analyse(file: &ResultFile, opt: &ReportOptions) -> Result<Report, PostError> {
    file.check_voxel(opt.voxel)?;
    let frame = file.frame(file.times.len() - 1)?;
    let cfg = &file.config;
    let d = file.dim;
    let up = d - 1;
    let r0 = cfg.r0;
    let metal: Vec<usize> = (0..frame.len())
        .filter(|&i| frame.kind[i].is_metal())
        .collect();
    if metal.is_empty() {
        return Err(PostError::Invalid(format!(
            "{}: the last frame holds no metal",
            file.path
        )));
    }
    let mold: Vec<usize> = (0..frame.len())
        .filter(|&i| frame.kind[i] == Kind::Mold)
        .collect();
    let mut lo = vec![f64::INFINITY; d];
    let mut hi = vec![f64::NEG_INFINITY; d];
    let mut top_height = f64::NEG_INFINITY;
    for &i in &metal {
        let x = frame.pos(i);
        for a in 0..d {
            lo[a] = lo[a].min(x[a] - frame.r0[i]);
            hi[a] = hi[a].max(x[a] + frame.r0[i]);
        }
        top_height = top_height.max(x[up] + 0.5 * frame.r0[i]);
    }
    // the metal's volumes: liquid (at the melting point), its deficit, and now
    let materials = Materials::from_config(cfg);
    let mass = file.per_particle("mass")?;
    let mut liquid_volume = 0.0;
    let mut expected = 0.0;
    let mut metal_volume = 0.0;
    for &i in &metal {
        let m = materials.get(frame.material[i]);
        let (ts, tl) = m.melting.unwrap_or((0.0, 0.0));
        let rl = m.density(tl, 0.0);
        let rs = m.density(ts, 1.0);
        let vl = mass[frame.id[i]] / rl;
        liquid_volume += vl;
        expected += (1.0 - rl / rs) * vl;
        metal_volume += particle_volume(frame.r0[i], d);
    }
    let h = opt.voxel * r0;
    // the fill level, on the lattice of the metal's box up to the mold's top
    let mut box_hi = hi.clone();
    for &i in &mold {
        box_hi[up] = box_hi[up].max(frame.pos(i)[up]);
    }
    let fill_level = fill_level(
        d,
        r0,
        &lo,
        &box_hi,
        mold.iter().map(|&i| frame.pos(i)),
        liquid_volume,
    );
    // one voxel layer above the higher of the metal's top and the fill level: the
    // open top every pipe reaches
    hi[up] = top_height.max(fill_level) + h;
    let grid = Grid::covering(d, &lo, &hi, h);
    let vv = grid.voxel_volume();
    // Voids count up to the higher of the metal's top and the fill level, so that a
    // top surface that sank all over is outer shrinkage (part of the pipe) too.
    let reference = top_height.max(fill_level);
    let voxels = Voxels::of(grid, &frame, r0, false);
    let (grid, label, count) = (&voxels.grid, &voxels.label, voxels.count);
    let top_layer = ((reference - grid.origin[up]) / h).floor() as usize;
    // the voxel layer of the section a picture shows (3-D: its mid-plane)
    let plane_y = (d == 3).then(|| crate::render::section::plane(&frame));
    let plane_layer = plane_y.map(|y| ((y - grid.origin[1]) / h).floor().max(0.0) as usize);
    let mut in_plane: Vec<Vec<[f64; 2]>> = vec![Vec::new(); count];
    struct Acc {
        n: usize,
        sum: [f64; 3],
        zmin: f64,
        zmax: f64,
        open: bool,
    }
    let mut acc: Vec<Acc> = (0..count)
        .map(|_| Acc {
            n: 0,
            sum: [0.0; 3],
            zmin: f64::INFINITY,
            zmax: f64::NEG_INFINITY,
            open: false,
        })
        .collect();
    for c in 0..grid.len() {
        let l = label[c];
        if l == u32::MAX {
            continue;
        }
        let a = &mut acc[l as usize];
        let x = grid.centre(c);
        if grid.ijk(c)[up] == top_layer {
            a.open = true;
        }
        if x[up] >= reference {
            continue; // above the metal: not a void of the casting
        }
        if plane_layer.is_none_or(|j| grid.ijk(c)[1] == j) {
            in_plane[l as usize].push([x[0], x[up]]);
        }
        a.n += 1;
        for k in 0..3 {
            a.sum[k] += x[k];
        }
        a.zmin = a.zmin.min(x[up] - 0.5 * h);
        a.zmax = a.zmax.max(x[up] + 0.5 * h);
    }
    let min_vol = opt.min_cavity * particle_volume(r0, d);
    let mut pipe = Pipe {
        volume: 0.0,
        depth: 0.0,
        bottom: None,
    };
    let mut dispersed = 0.0;
    let mut cavities = Vec::new();
    let open: Vec<bool> = acc.iter().map(|a| a.open).collect();
    let mut pipe_cells: Vec<[f64; 2]> = Vec::new();

    for (l, a) in acc.iter().enumerate() {
        let vol = a.n as f64 * vv;
        if a.n == 0 {
            continue;
        }
        if a.open {
            pipe_cells.extend_from_slice(&in_plane[l]);
            pipe.volume += vol;
            let b = pipe.bottom.map_or(a.zmin, |z: f64| z.min(a.zmin));
            pipe.bottom = Some(b);
            pipe.depth = top_height - b;
        } else if vol < min_vol {
            dispersed += vol;
        } else {
            let centroid: Vec<f64> = (0..d).map(|k| a.sum[k] / a.n as f64).collect();
            let cavity = Cavity {
                volume: vol,
                bridge: bridge_above(&voxels, &open, &voxels.is_metal, &centroid, a.zmax),
                centroid,
                bottom: a.zmin,
                top: a.zmax,
            };
            cavities.push((cavity, std::mem::take(&mut in_plane[l])));
        }
    }
    cavities.sort_by(|a, b| b.0.volume.total_cmp(&a.0.volume));
    let mut outlines = vec![];
    if !pipe_cells.is_empty() {
        outlines.push(crate::render::Outline {
            label: "pipe".into(),
            shut_in: false,
            cells: pipe_cells,
            cell: h,
        });
    }
    let cavities: Vec<Cavity> = cavities
        .into_iter()
        .enumerate()
        .map(|(n, (c, cells))| {
            if !cells.is_empty() {
                outlines.push(crate::render::Outline {
                    label: format!("cavity {}", n + 1),
                    shut_in: false,
                    cells,
                    cell: h,
                });
            }
            c
        })
        .collect();
    let cavity_volume = pipe.volume + cavities.iter().map(|c| c.volume).sum::<f64>() + dispersed;
    // freezing
    let ft = file.per_particle("freezing_time")?;
    let ny = file.per_particle("niyama")?;
    let liquid = metal
        .iter()
        .filter(|&&i| frame.kind[i] == Kind::Liquid)
        .count();
    let mut last: Option<(f64, usize)> = None;
    for &i in &metal {
        let t = ft[frame.id[i]];
        if t.is_finite() && last.is_none_or(|(tl, _)| t > tl) {
            last = Some((t, i));
        }
    }
    let mut nys: Vec<f64> = metal
        .iter()
        .map(|&i| ny[frame.id[i]])
        .filter(|v| v.is_finite())
        .collect();
    nys.sort_by(f64::total_cmp);
    let mut isolated_liquid = isolated::isolated_liquid(file, opt.voxel)?;
    isolated::assign_cavities(&mut isolated_liquid, &cavities, r0);
    // where each pocket's particles are at the end, on the section
    let by_id: std::collections::HashMap<usize, usize> =
        (0..frame.len()).map(|i| (frame.id[i], i)).collect();
    for (n, p) in isolated_liquid.pockets.iter().enumerate() {
        let cells: Vec<[f64; 2]> = p
            .ids
            .iter()
            .filter_map(|id| by_id.get(id))
            .filter(|&&i| plane_y.is_none_or(|y| (frame.pos(i)[1] - y).abs() < 0.5 * frame.r0[i]))
            .map(|&i| [frame.pos(i)[0], frame.pos(i)[up]])
            .collect();
        if !cells.is_empty() {
            outlines.push(crate::render::Outline {
                label: format!("shut in {}", n + 1),
                shut_in: true,
                cells,
                cell: r0,
            });
        }
    }
    Ok(Report {
        result: file.path.clone(),
        time: frame.time,
        dimension: d,
        volume_units: if d == 2 {
            "m2 per unit depth (2-D section)".into()
        } else {
            "m3".into()
        },
        metal_particles: metal.len(),
        liquid_particles: liquid,
        pipe,
        internal_cavities: cavities,
        isolated_liquid,
        freezing_time: if liquid == 0 { last.map(|l| l.0) } else { None },
        last_to_freeze: last.map(|(_, i)| frame.pos(i).to_vec()),
        niyama: Niyama {
            min: nys.first().copied(),
            p10: percentile(&nys, 0.1),
            p50: percentile(&nys, 0.5),
            p90: percentile(&nys, 0.9),
            particles: nys.len(),
            units: "K0.5 s0.5 m-1".into(),
        },
        balance: Balance {
            cavity_volume,
            expected_deficit: expected,
            relative_error: (expected > 0.0).then(|| cavity_volume / expected - 1.0),
            dispersed_volume: dispersed,
            particle_deficit: liquid_volume - metal_volume,
            metal_volume,
        },
        top_height,
        fill_level,
        voxel_size: h,
        outlines,
    })
}

/// The voxel picture of one frame on a grid: where the metal is (φ_metal ≥ ½ and
/// over φ_mold), where solid metal is (only if asked for; else empty), and the void
/// (φ_metal + φ_mold < ½) labelled by connectivity.
pub(crate) struct Voxels {
    pub grid: Grid,
    pub is_metal: Vec<bool>,
    pub is_solid: Vec<bool>,
    pub label: Vec<u32>,
    pub count: usize,
}

impl Voxels {
    pub fn of(grid: Grid, frame: &Frame, r0: f64, with_solid: bool) -> Self {
        let s = SMOOTHING * r0;
        let of = |keep: &dyn Fn(Kind) -> bool| {
            metaball(
                &grid,
                (0..frame.len())
                    .filter(|&i| keep(frame.kind[i]))
                    .map(|i| (frame.pos(i), frame.r0[i])),
                s,
            )
        };
        let phi_metal = of(&|k| k.is_metal());
        let phi_mold = of(&|k| k == Kind::Mold);
        let void: Vec<bool> = (0..grid.len())
            .map(|c| phi_metal[c] + phi_mold[c] < 0.5)
            .collect();
        let is_metal = (0..grid.len())
            .map(|c| phi_metal[c] >= 0.5 && phi_metal[c] >= phi_mold[c])
            .collect();
        let is_solid = if with_solid {
            let phi_solid = of(&|k| k == Kind::Solid);
            (0..grid.len())
                .map(|c| phi_solid[c] >= 0.5 && phi_solid[c] >= phi_mold[c])
                .collect()
        } else {
            Vec::new()
        };
        let (label, count) = components(&grid, &void);
        Voxels {
            grid,
            is_metal,
            is_solid,
            label,
            count,
        }
    }
}

/// The height to which `volume` fills the mold's cavity, counted on the scene's
/// lattice (cells of side r0 centred at (i + ½) r0, where the mold particles sit and
/// the melt was placed): layer by layer from the bottom, the cells of the box
/// `lo`..`hi` that hold no mold particle and are enclosed by mold cells within the
/// layer, linear within a layer; the top of the box if it does not fit. (The ½ level
/// of a smoothed mold field would round the cavity's corners in and put the fill
/// level too high: at t = 0 by a good part of a casting's deficit.)
fn fill_level<'a>(
    d: usize,
    r0: f64,
    lo: &[f64],
    hi: &[f64],
    mold: impl Iterator<Item = &'a [f64]>,
    volume: f64,
) -> f64 {
    let (first, layers) = cavity_layers(d, r0, lo, hi, mold);
    let mut filled = 0.0;
    for (z, &v) in layers.iter().enumerate() {
        if v > 0.0 && filled + v >= volume {
            return (first + z as i64) as f64 * r0 + (volume - filled) / v * r0;
        }
        filled += v;
    }
    (first + layers.len() as i64) as f64 * r0
}

/// The mold's cavity by layers of lattice cells (side r0, at (i + ½) r0) in the box
/// `lo`..`hi`: in each layer, the cells that hold no mold particle and are enclosed
/// by mold cells within the layer (not joined to the box's side). Returns the
/// lowest layer's index and each layer's cavity volume.
pub fn cavity_layers<'a>(
    d: usize,
    r0: f64,
    lo: &[f64],
    hi: &[f64],
    mold: impl Iterator<Item = &'a [f64]>,
) -> (i64, Vec<f64>) {
    let up = d - 1;
    let cell = |x: f64| (x / r0).floor() as i64;
    let mut first = [0i64; 3];
    let mut n = [1usize; 3];
    for k in 0..d {
        first[k] = cell(lo[k]);
        n[k] = (cell(hi[k]) - first[k] + 1) as usize;
    }
    // one layer of cells: a line in 2-D, a plane in 3-D
    let mut layer_n = [1usize; 3];
    layer_n[..up].copy_from_slice(&n[..up]);
    let layer = Grid {
        dim: 2,
        origin: [0.0; 3],
        h: r0,
        n: layer_n,
    };
    let mut is_mold = vec![vec![false; layer.len()]; n[up]];
    for x in mold {
        let mut k = [0usize; 3];
        let mut inside = true;
        for a in 0..d {
            let c = cell(x[a]) - first[a];
            inside &= c >= 0 && c < n[a] as i64;
            k[a] = c.max(0) as usize;
        }
        if inside {
            let z = k[up];
            k[up] = 0;
            is_mold[z][layer.index(k)] = true;
        }
    }
    let cell_volume = particle_volume(r0, d);
    let mut layers = Vec::with_capacity(n[up]);
    for mold_cells in &is_mold {
        // free cells of one component with a cell on the box's side lie outside the
        // mold; the others are its cavity
        let free: Vec<bool> = mold_cells.iter().map(|m| !m).collect();
        let (label, count) = components(&layer, &free);
        let mut outside = vec![false; count];
        for c in 0..layer.len() {
            let k = layer.ijk(c);
            let edge = (0..up).any(|a| k[a] == 0 || k[a] == layer.n[a] - 1);
            if edge && free[c] {
                outside[label[c] as usize] = true;
            }
        }
        let cavity = (0..layer.len())
            .filter(|&c| free[c] && !outside[label[c] as usize])
            .count();
        layers.push(cavity as f64 * cell_volume);
    }
    (first[up], layers)
}

/// The run of `bridge` voxels above a void (or pocket) along the vertical through
/// `centroid`, starting at its top `ztop`; what follows the run is "top" (the grid's
/// top), "pipe" or "cavity" (an open or enclosed void), "liquid" (metal outside
/// `bridge`: a solid bridge ending in liquid) or "mold".
fn bridge_above(
    v: &Voxels,
    open: &[bool],
    bridge: &[bool],
    centroid: &[f64],
    ztop: f64,
) -> Option<Bridge> {
    let grid = &v.grid;
    let d = grid.dim;
    let up = d - 1;
    let mut k = [0usize; 3];
    for a in 0..d {
        let v = ((centroid[a] - grid.origin[a]) / grid.h).floor();
        k[a] = (v.max(0.0) as usize).min(grid.n[a] - 1);
    }
    let mut kz = (((ztop - grid.origin[up]) / grid.h).round().max(0.0)) as usize;
    // skip up to the first bridge voxel
    while kz < grid.n[up] {
        k[up] = kz;
        if bridge[grid.index(k)] {
            break;
        }
        kz += 1;
    }
    if kz >= grid.n[up] {
        return None;
    }
    let bottom = grid.origin[up] + kz as f64 * grid.h;
    while kz < grid.n[up] {
        k[up] = kz;
        if !bridge[grid.index(k)] {
            break;
        }
        kz += 1;
    }
    let top = grid.origin[up] + kz as f64 * grid.h;
    let above = if kz >= grid.n[up] {
        "top"
    } else if let Some(&o) = open.get(v.label[grid.index(k)] as usize) {
        if o {
            "pipe"
        } else {
            "cavity"
        }
    } else if v.is_metal[grid.index(k)] {
        "liquid"
    } else {
        "mold"
    };
    Some(Bridge {
        bottom,
        top,
        thickness: top - bottom,
        above: above.into(),
    })
}
