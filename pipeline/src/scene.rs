//! Builds the initial particle table from the case's regions on the r0 lattice
//! (particle centres at (i + ½) r0 on every axis), and refuses overlapping regions of
//! different materials or kinds.

use crate::config::{BoxSpec, Config, RegionSpec, Shape};
use crate::material::Materials;
use crate::table::{Particle, ParticleTable};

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
            in_box(p, &omin, &omax) && !in_box(p, min, max)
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
                && !in_cylinder(p, base, *radius, base[v], base[v] + height)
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

/// Fills the regions on the lattice. Points in several regions of the same material,
/// kind, temperature and velocity go to the first; points in regions that differ are
/// an error.
pub fn build(c: &Config, materials: &Materials) -> Result<ParticleTable, Vec<SceneError>> {
    let d = c.dimension;
    let r0 = c.r0;
    let bb = regions_bounds(c);
    let lo: Vec<i64> = bb
        .min
        .iter()
        .map(|x| (x / r0 - 0.5).floor() as i64 - 1)
        .collect();
    let hi: Vec<i64> = bb
        .max
        .iter()
        .map(|x| (x / r0 - 0.5).ceil() as i64 + 1)
        .collect();
    let mut table = ParticleTable::new(d);
    let mut errors: Vec<SceneError> = Vec::new();
    let mut reported = std::collections::BTreeSet::new();
    let index: Vec<Option<u8>> = c
        .regions
        .iter()
        .map(|r| c.material_index(&r.material))
        .collect();
    let mut ijk = lo.clone();
    let mut p = vec![0.0; d];
    'lattice: loop {
        for a in 0..d {
            p[a] = (ijk[a] as f64 + 0.5) * r0;
        }
        let mut owner: Option<usize> = None;
        for (j, r) in c.regions.iter().enumerate() {
            if !contains(&r.shape, &p) {
                continue;
            }
            match owner {
                None => owner = Some(j),
                Some(i) => {
                    let ri = &c.regions[i];
                    // the same material and kind may overlap (a melt built of two
                    // boxes) only where the two agree on the initial state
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
        }
        if let (Some(j), true) = (owner, errors.is_empty()) {
            let r = &c.regions[j];
            let Some(mi) = index[j] else { continue };
            table.push(Particle::at_temperature(
                r.kind,
                mi,
                materials.get(mi),
                r.temperature,
                p.clone(),
                r.velocity.clone().unwrap_or_else(|| vec![0.0; d]),
                r0,
            ));
        }
        // next lattice point (last axis fastest would interleave; first axis fastest
        // keeps rows of equal height together)
        for a in 0..d {
            ijk[a] += 1;
            if ijk[a] <= hi[a] {
                continue 'lattice;
            }
            ijk[a] = lo[a];
        }
        break;
    }
    for (i, r) in c.regions.iter().enumerate() {
        let any = table.len() > 0
            && (0..table.len()).any(|k| {
                Some(table.material[k]) == index[i]
                    && table.kind[k] == r.kind
                    && contains(&r.shape, table.pos(k))
            });
        if !any && errors.is_empty() {
            errors.push((
                format!("regions[{i}].shape"),
                format!("{} holds no lattice point at r0 = {r0}", region_label(i, r)),
            ));
        }
    }
    if errors.is_empty() {
        Ok(table)
    } else {
        Err(errors)
    }
}
