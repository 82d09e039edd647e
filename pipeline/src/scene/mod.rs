//! Builds the initial particle table from the case's regions on the r0 lattice
//! (particle centres at (i + ½) r0 on every axis; a region of spacing s r0 at
//! (i + ½) s r0 where it owns the whole block), and refuses overlapping regions of
//! different materials or kinds.

use crate::config::{BoxSpec, Config, RegionSpec, Shape};
use crate::material::Materials;
use crate::table::{Kind, Particle, ParticleTable};

mod blocks;

use blocks::{Lattice, NONE};

/// Blocks of the middle size between a fine and a twice coarser size (2:1 balance,
/// [`blocks::balance`]).
const BALANCE_MARGIN: usize = 1;

/// An error at a key path of the case: (path, message).
pub type SceneError = (String, String);

fn vertical(d: usize) -> usize {
    d - 1
}

fn horizontal_radius(p: &[f64], base: &[f64]) -> f64 {
    let d = p.len();
    (0..d - 1)
        .map(|a| (p[a] - base[a]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The height of a shell's outer top: the cavity's top `top`, plus the wall's
/// `thickness` unless the top is open.
fn outer_top(top: f64, thickness: f64, open_top: bool) -> f64 {
    if open_top {
        top
    } else {
        top + thickness
    }
}

fn in_box(p: &[f64], min: &[f64], max: &[f64]) -> bool {
    p.iter()
        .zip(min.iter().zip(max))
        .all(|(x, (a, b))| *a <= *x && *x < *b)
}

fn in_cylinder(p: &[f64], base: &[f64], radius: f64, z0: f64, z1: f64) -> bool {
    let z = p[vertical(p.len())];
    horizontal_radius(p, base) < radius && z0 <= z && z < z1
}

/// Is the point inside the shape (half-open bounds, so that shapes sharing a face
/// take disjoint lattice points)?
pub fn contains(shape: &Shape, p: &[f64]) -> bool {
    let v = vertical(p.len());
    match shape {
        Shape::Box { min, max } => in_box(p, min, max),
        Shape::BoxShell {
            min,
            max,
            thickness,
            open_top,
        } => {
            let omin: Vec<f64> = min.iter().map(|x| x - thickness).collect();
            let mut omax: Vec<f64> = max.iter().map(|x| x + thickness).collect();
            omax[v] = outer_top(max[v], *thickness, *open_top);
            in_box(p, &omin, &omax) && !in_cavity(shape, p)
        }
        Shape::Cylinder {
            base,
            radius,
            height,
        } => in_cylinder(p, base, *radius, base[v], base[v] + height),
        Shape::CylindricalShell {
            base,
            radius,
            height,
            thickness,
            open_top,
        } => {
            let top = outer_top(base[v] + height, *thickness, *open_top);
            in_cylinder(p, base, radius + thickness, base[v] - thickness, top)
                && !in_cavity(shape, p)
        }
    }
}

/// Axis-aligned bounds of a shape.
pub fn bounds(shape: &Shape, d: usize) -> (Vec<f64>, Vec<f64>) {
    let v = vertical(d);
    match shape {
        Shape::Box { min, max } => (min.clone(), max.clone()),
        Shape::BoxShell {
            min,
            max,
            thickness,
            open_top,
        } => {
            let mut hi: Vec<f64> = max.iter().map(|x| x + thickness).collect();
            hi[v] = outer_top(max[v], *thickness, *open_top);
            (min.iter().map(|x| x - thickness).collect(), hi)
        }
        Shape::Cylinder {
            base,
            radius,
            height,
        } => {
            let mut lo: Vec<f64> = base.iter().map(|x| x - radius).collect();
            let mut hi: Vec<f64> = base.iter().map(|x| x + radius).collect();
            lo[v] = base[v];
            hi[v] = base[v] + height;
            (lo, hi)
        }
        Shape::CylindricalShell {
            base,
            radius,
            height,
            thickness,
            open_top,
        } => {
            let r = radius + thickness;
            let mut lo: Vec<f64> = base.iter().map(|x| x - r).collect();
            let mut hi: Vec<f64> = base.iter().map(|x| x + r).collect();
            lo[v] = base[v] - thickness;
            hi[v] = outer_top(base[v] + height, *thickness, *open_top);
            (lo, hi)
        }
    }
}

/// The box that contains every region.
pub fn regions_bounds(c: &Config) -> BoxSpec {
    let d = c.dimension;
    let mut min = vec![f64::INFINITY; d];
    let mut max = vec![f64::NEG_INFINITY; d];
    for r in &c.regions {
        let (lo, hi) = bounds(&r.shape, d);
        for a in 0..d {
            min[a] = min[a].min(lo[a]);
            max[a] = max[a].max(hi[a]);
        }
    }
    BoxSpec { min, max }
}

fn region_label(i: usize, r: &RegionSpec) -> String {
    match &r.name {
        Some(n) => format!("regions[{i}] (`{n}`)"),
        None => format!("regions[{i}]"),
    }
}

/// The cells next to which the mold keeps the case's r0: cells of a region that is
/// not mold (metal, air), and the cavities of the mold's shells (which a pour
/// fills).
fn contact_cells(c: &Config, lat: &Lattice, owner: &[u16]) -> Vec<bool> {
    let d = c.dimension;
    let mut ijk = vec![0i64; d];
    let mut p = vec![0.0; d];
    (0..lat.len())
        .map(|lin| {
            let o = owner[lin];
            if o != NONE {
                return c.regions[o as usize].kind != Kind::Mold;
            }
            lat.centre(lin, c.r0, &mut ijk, &mut p);
            c.regions
                .iter()
                .any(|r| r.kind == Kind::Mold && in_cavity(&r.shape, &p))
        })
        .collect()
}

/// The width of the mold's wall layer at the case's r0, in cells: the reach of a
/// particle of twice that spacing (2 c_k r0, the larger kernel), so that no
/// coarser particle is within reach of one that moves.
fn contact_reach(c: &Config) -> usize {
    (2.0 * c.kernel.re_pnd.max(c.kernel.re_laplacian)).ceil() as usize
}

/// Is the point in the cavity of a shell shape (its inner box or cylinder)?
fn in_cavity(shape: &Shape, p: &[f64]) -> bool {
    let v = vertical(p.len());
    match shape {
        Shape::BoxShell { min, max, .. } => in_box(p, min, max),
        Shape::CylindricalShell {
            base,
            radius,
            height,
            ..
        } => in_cylinder(p, base, *radius, base[v], base[v] + height),
        Shape::Box { .. } | Shape::Cylinder { .. } => false,
    }
}

/// Which region owns each fine lattice point, and the errors of points claimed by
/// regions that differ.
fn owners(c: &Config, lat: &Lattice, errors: &mut Vec<SceneError>) -> Vec<u16> {
    let d = c.dimension;
    let mut reported = std::collections::BTreeSet::new();
    let mut owner = vec![NONE; lat.len()];
    let mut ijk = vec![0i64; d];
    let mut p = vec![0.0; d];
    for (lin, o) in owner.iter_mut().enumerate() {
        lat.centre(lin, c.r0, &mut ijk, &mut p);
        for (j, r) in c.regions.iter().enumerate() {
            if !contains(&r.shape, &p) {
                continue;
            }
            if *o == NONE {
                *o = j as u16;
                continue;
            }
            let i = *o as usize;
            let ri = &c.regions[i];
            // the same material and kind may overlap (a melt built of two boxes) only
            // where the two agree on the initial state
            let differs = if ri.material != r.material || ri.kind != r.kind {
                Some("another material or kind")
            } else if ri.temperature != r.temperature || ri.velocity != r.velocity {
                Some("another temperature or velocity")
            } else {
                None
            };
            if let (Some(what), true) = (differs, reported.insert((i, j))) {
                errors.push((
                    format!("regions[{j}]"),
                    format!(
                        "overlaps {} of {what} at {:?}; regions must not overlap",
                        region_label(i, ri),
                        p
                    ),
                ));
            }
        }
    }
    owner
}

/// Fills the regions. Each fine lattice point of the case's r0 goes to the first
/// region containing it (points in several regions of the same material, kind,
/// temperature and velocity; points in regions that differ are an error). A region
/// of spacing s r0 then takes, for each of its cells, the largest aligned block of
/// at most s fine cells a side that it owns whole, and puts one particle of that
/// spacing at the block's centre: the coarse particles tile exactly the space the
/// fine lattice gives the region, and split where another region cuts their block.
pub fn build(c: &Config, materials: &Materials) -> Result<ParticleTable, Vec<SceneError>> {
    build_with_regions(c, materials).map(|(t, _)| t)
}

/// [`build`], with the index of the region each particle belongs to.
pub fn build_with_regions(
    c: &Config,
    materials: &Materials,
) -> Result<(ParticleTable, Vec<u16>), Vec<SceneError>> {
    let d = c.dimension;
    let r0 = c.r0;
    let ratios: Vec<u32> = c
        .regions
        .iter()
        .map(|r| r.spacing_ratio(r0).unwrap_or(1))
        .collect();
    let largest = ratios.iter().copied().max().unwrap_or(1);
    let lat = Lattice::new(c, largest as i64);
    let mut table = ParticleTable::new(d);
    let mut errors: Vec<SceneError> = Vec::new();
    let index: Vec<Option<u8>> = c
        .regions
        .iter()
        .map(|r| c.material_index(&r.material))
        .collect();
    let owner = owners(c, &lat, &mut errors);
    if !errors.is_empty() {
        return Err(errors);
    }
    let (owner, mut level) = blocks::cell_levels(&lat, owner, &ratios);
    if largest > 1 {
        let contact = contact_cells(c, &lat, &owner);
        // each region's wall layer in fine cells: the least reach, or its own
        let least = contact_reach(c);
        let reach: Vec<usize> = c
            .regions
            .iter()
            .map(|r| {
                r.wall_layer
                    .map_or(least, |w| least.max((w / r0 - 1e-9).ceil() as usize))
            })
            .collect();
        blocks::cap_near(&lat, &mut level, &contact, |lin| reach[owner[lin] as usize]);
        blocks::balance(&lat, &mut level, BALANCE_MARGIN);
    }
    let mut ijk = vec![0i64; d];
    let mut p = vec![0.0; d];
    let mut region = Vec::new();
    for lin in 0..lat.len() {
        let o = owner[lin];
        if o == NONE {
            continue;
        }
        let j = o as usize;
        lat.ijk(lin, &mut ijk);
        let level = level[lin];
        let s = 1i64 << level;
        // one particle a block, placed when the block's first corner comes
        if ijk.iter().any(|&x| x.rem_euclid(s) != 0) {
            continue;
        }
        for a in 0..d {
            p[a] = (ijk[a] as f64 + 0.5 * s as f64) * r0;
        }
        let r = &c.regions[j];
        let Some(mi) = index[j] else { continue };
        table.push(Particle::at_temperature(
            r.kind,
            mi,
            materials.get(mi),
            r.temperature,
            p.clone(),
            r.velocity.clone().unwrap_or_else(|| vec![0.0; d]),
            s as f64 * r0,
        ));
        region.push(o);
    }
    for (i, r) in c.regions.iter().enumerate() {
        // a region wholly inside an earlier one of the same material and kind is fine
        let any = (0..table.len()).any(|k| {
            region[k] as usize == i
                || (Some(table.material[k]) == index[i]
                    && table.kind[k] == r.kind
                    && contains(&r.shape, table.pos(k)))
        });
        if !any && errors.is_empty() {
            errors.push((
                format!("regions[{i}].shape"),
                format!("{} holds no lattice point at r0 = {r0}", region_label(i, r)),
            ));
        }
    }
    if errors.is_empty() {
        Ok((table, region))
    } else {
        Err(errors)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::config::{load_str, parse_override};
    use crate::material::Materials;

    /// The Sn section at r0 = 0.5 mm with its sand at `sand` m.
    fn section(sand: Option<f64>) -> Config {
        let text = include_str!("../../../configs/sn_bridging_2d.yaml");
        let mut ov = vec![parse_override("r0=0.0005").unwrap()];
        if let Some(s) = sand {
            ov.push(parse_override(&format!("regions[0].r0={s}")).unwrap());
        }
        load_str(text, "sn_bridging_2d.yaml", &ov).unwrap().config
    }

    /// The fine cells (lattice indices at the case's r0) each particle's block covers,
    /// with the particle's row.
    fn cells(c: &Config, t: &ParticleTable) -> BTreeMap<Vec<i64>, usize> {
        let d = c.dimension;
        let mut out = BTreeMap::new();
        for i in 0..t.len() {
            let s = (t.r0[i] / c.r0).round() as i64;
            let corner: Vec<i64> = (0..d)
                .map(|a| ((t.pos(i)[a] / c.r0) - 0.5 * s as f64).round() as i64)
                .collect();
            for k in 0..s.pow(d as u32) {
                let cell: Vec<i64> = (0..d)
                    .map(|a| corner[a] + (k / s.pow(a as u32)) % s)
                    .collect();
                assert!(out.insert(cell, i).is_none(), "two particles on one cell");
            }
        }
        out
    }

    /// Reference: the scene at one spacing. With the sand at 8 r0 the particles'
    /// blocks cover each fine cell once, the same cells with the same materials and
    /// kinds as at one spacing; touching blocks differ at most twofold in size; the
    /// sand within 2 c_k r0 of metal or air keeps r0.
    #[test]
    fn coarse_blocks_tile_the_fine_lattice_with_a_fine_wall_layer() {
        let fine = section(None);
        let coarse = section(Some(0.004));
        let t_fine = build(&fine, &Materials::from_config(&fine)).unwrap();
        let t = build(&coarse, &Materials::from_config(&coarse)).unwrap();
        assert!(
            t.len() * 2 < t_fine.len(),
            "{} against {}",
            t.len(),
            t_fine.len()
        );
        let (a, b) = (cells(&fine, &t_fine), cells(&coarse, &t));
        assert_eq!(a.len(), b.len());
        for ((ca, ia), (cb, ib)) in a.iter().zip(&b) {
            assert_eq!(ca, cb);
            assert_eq!(t_fine.material[*ia], t.material[*ib]);
            assert_eq!(t_fine.kind[*ia], t.kind[*ib]);
        }
        let reach = 2.0 * coarse.kernel.re_pnd.max(coarse.kernel.re_laplacian) * coarse.r0;
        assert!(t.r0.iter().any(|&s| s > 0.0035), "no particle at 8 r0");
        check_layers(&coarse, &t, reach);
    }

    /// `regions[0].wall_layer` = 6 mm: the sand within 6 mm of metal or air keeps r0
    /// (12 fine cells, against the least reach's 5), the blocks still tile and
    /// balance, and there are more fine particles than with the least layer.
    #[test]
    fn a_wall_layer_keeps_the_mold_fine_as_deep_as_asked() {
        let least = section(Some(0.004));
        let mut thick = least.clone();
        thick.regions[0].wall_layer = Some(0.006);
        let t_least = build(&least, &Materials::from_config(&least)).unwrap();
        let t = build(&thick, &Materials::from_config(&thick)).unwrap();
        let fine = |t: &ParticleTable| t.r0.iter().filter(|&&s| s < 0.0006).count();
        assert!(
            fine(&t) > fine(&t_least),
            "{} fine against {}",
            fine(&t),
            fine(&t_least)
        );
        assert!(t.r0.iter().any(|&s| s > 0.0035), "no particle at 8 r0");
        assert_eq!(cells(&thick, &t).len(), cells(&least, &t_least).len());
        check_layers(&thick, &t, 0.006);
    }

    /// Touching blocks differ at most twofold, and the mold within `reach` of what
    /// is not mold is at the case's r0.
    fn check_layers(c: &Config, t: &ParticleTable, reach: f64) {
        let d = c.dimension;
        for i in 0..t.len() {
            for j in 0..t.len() {
                let gap = (0..d)
                    .map(|k| (t.pos(i)[k] - t.pos(j)[k]).abs() - 0.5 * (t.r0[i] + t.r0[j]))
                    .fold(f64::NEG_INFINITY, f64::max);
                if gap < 1e-9 {
                    let ratio = t.r0[i].max(t.r0[j]) / t.r0[i].min(t.r0[j]);
                    assert!(ratio < 2.0 + 1e-9, "touching blocks of ratio {ratio}");
                }
                if t.kind[i] == Kind::Mold && t.kind[j] != Kind::Mold && gap < reach - 1e-9 {
                    assert!(
                        (t.r0[i] - c.r0).abs() < 1e-12,
                        "mold of r0 {} within {gap} of {:?}",
                        t.r0[i],
                        t.kind[j]
                    );
                }
            }
        }
    }

    #[test]
    fn a_spacing_that_is_not_a_power_of_two_of_r0_is_refused() {
        let text = include_str!("../../../configs/sn_bridging_2d.yaml");
        let ov = [parse_override("regions[0].r0=0.006").unwrap()];
        let errors = load_str(text, "sn_bridging_2d.yaml", &ov).unwrap_err();
        let e = &errors.0[0];
        assert_eq!(e.key, "regions[0].r0");
        assert!(e.message.contains("1, 2, 4 or 8"), "{}", e.message);
    }
}
