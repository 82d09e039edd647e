//! Checks of values that the schema's types cannot express: positive sizes and
//! densities, names that refer to materials, vector lengths matching the dimension.
//! Region overlap needs the lattice and is checked by the scene builder.

use super::schema::{Config, PhaseValue, Shape};
use crate::Kind;

/// Every problem found, as (key path, message).
pub fn validate(c: &Config) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    let mut bad = |k: String, m: String| out.push((k, m));
    let d = c.dimension;
    if d != 2 && d != 3 {
        bad("dimension".into(), format!("must be 2 or 3, not {d}"));
        return out;
    }
    positive(&mut bad, "r0", c.r0);
    if let Some(g) = &c.gravity {
        vector(&mut bad, "gravity", g, d);
    }
    // At or below 1 r0 a particle on the lattice has no neighbour (n0 = 0); just
    // above it has its 2d nearest ones, enough for the moment matrix and the
    // 5-/7-point Laplacian. Above 8 r0 a step costs thousands of pairs a particle.
    for (key, re) in [
        ("kernel.re_pnd", c.kernel.re_pnd),
        ("kernel.re_laplacian", c.kernel.re_laplacian),
    ] {
        if !(re > MIN_RE && re <= MAX_RE) {
            bad(
                key.into(),
                format!(
                    "must lie in ({MIN_RE}, {MAX_RE}] (in units of r0; at {MIN_RE} or less a particle has no neighbour), not {re}"
                ),
            );
        }
    }

    if c.materials.is_empty() {
        bad("materials".into(), "at least one material is needed".into());
    }
    if c.materials.len() > 127 {
        bad("materials".into(), "at most 127 materials".into());
    }
    for (name, m) in &c.materials {
        let p = format!("materials.{name}");
        phase(&mut bad, &format!("{p}.density"), &m.density, true);
        phase(
            &mut bad,
            &format!("{p}.conductivity"),
            &m.conductivity,
            false,
        );
        phase(
            &mut bad,
            &format!("{p}.specific_heat"),
            &m.specific_heat,
            true,
        );
        if !(m.latent_heat >= 0.0 && m.latent_heat.is_finite()) {
            bad(
                format!("{p}.latent_heat"),
                format!("must be >= 0, not {}", m.latent_heat),
            );
        }
        match (m.solidus, m.liquidus) {
            (Some(s), Some(l)) => {
                positive(&mut bad, &format!("{p}.solidus"), s);
                if l < s {
                    bad(
                        format!("{p}.liquidus"),
                        format!("liquidus {l} K is below solidus {s} K"),
                    );
                }
            }
            (None, None) => {
                if m.latent_heat > 0.0 {
                    bad(
                        format!("{p}.latent_heat"),
                        "a latent heat needs solidus and liquidus".into(),
                    );
                }
            }
            (Some(_), None) => bad(
                format!("{p}.liquidus"),
                "solidus is given, liquidus is missing".into(),
            ),
            (None, Some(_)) => bad(
                format!("{p}.solidus"),
                "liquidus is given, solidus is missing".into(),
            ),
        }
        if let Some(curve) = &m.freezing_curve {
            let k = format!("{p}.freezing_curve");
            if curve.len() < 2 {
                bad(k.clone(), "needs at least two [T, f_s] points".into());
            }
            for w in curve.windows(2) {
                if !(w[1][0] > w[0][0]) || w[1][1] > w[0][1] {
                    bad(
                        k.clone(),
                        "temperatures must rise and f_s must not rise with them".into(),
                    );
                    break;
                }
            }
            if curve.iter().any(|p| !(0.0..=1.0).contains(&p[1])) {
                bad(k.clone(), "solid fractions must lie in [0, 1]".into());
            }
        }
        if let Some(mu) = m.viscosity {
            if !(mu >= 0.0 && mu.is_finite()) {
                bad(format!("{p}.viscosity"), format!("must be >= 0, not {mu}"));
            }
        }
    }
    for (i, itf) in c.interfaces.iter().enumerate() {
        if itf.between[0] == itf.between[1] {
            bad(
                format!("interfaces[{i}].between"),
                format!(
                    "names `{}` twice: an interface lies between two materials",
                    itf.between[0]
                ),
            );
        }
        for (j, name) in itf.between.iter().enumerate() {
            if !c.materials.contains_key(name) {
                bad(
                    format!("interfaces[{i}].between[{j}]"),
                    unknown_material(c, name),
                );
            }
        }
        if !(itf.resistance >= 0.0 && itf.resistance.is_finite()) {
            bad(
                format!("interfaces[{i}].resistance"),
                format!("must be >= 0, not {}", itf.resistance),
            );
        }
    }
    if c.regions.is_empty() {
        bad("regions".into(), "at least one region is needed".into());
    }
    for (i, r) in c.regions.iter().enumerate() {
        let p = format!("regions[{i}]");
        if let Some(name) = &r.name {
            if let Some(j) = c.regions[..i]
                .iter()
                .position(|q| q.name.as_ref() == Some(name))
            {
                bad(
                    format!("{p}.name"),
                    format!("`{name}` is already the name of regions[{j}]"),
                );
            }
        }
        if !c.materials.contains_key(&r.material) {
            bad(format!("{p}.material"), unknown_material(c, &r.material));
        } else if r.kind.is_metal() {
            let m = &c.materials[&r.material];
            if m.solidus.is_none() {
                bad(
                    format!("{p}.kind"),
                    format!(
                        "metal needs a material with solidus and liquidus; `{}` has none",
                        r.material
                    ),
                );
            }
        }
        positive(&mut bad, &format!("{p}.temperature"), r.temperature);
        if let Some(r0) = r.r0 {
            if r.spacing_ratio(c.r0).is_none() {
                bad(format!("{p}.r0"), super::schema::spacing_error(r0, c.r0));
            }
        }
        if let Some(w) = r.wall_layer {
            positive(&mut bad, &format!("{p}.wall_layer"), w);
            if r.kind != Kind::Mold {
                bad(
                    format!("{p}.wall_layer"),
                    "applies to mold regions only (the layer of mold next to what moves)".into(),
                );
            }
        }
        if let Some(v) = &r.velocity {
            vector(&mut bad, &format!("{p}.velocity"), v, d);
        }
        let s = format!("{p}.shape");
        match &r.shape {
            Shape::Box { min, max } => {
                box_bounds(&mut bad, &format!("{s}.box"), min, max, d);
            }
            Shape::BoxShell {
                min,
                max,
                thickness,
                ..
            } => {
                box_bounds(&mut bad, &format!("{s}.box_shell"), min, max, d);
                positive(&mut bad, &format!("{s}.box_shell.thickness"), *thickness);
            }
            Shape::Cylinder {
                base,
                radius,
                height,
            } => {
                vector(&mut bad, &format!("{s}.cylinder.base"), base, d);
                positive(&mut bad, &format!("{s}.cylinder.radius"), *radius);
                positive(&mut bad, &format!("{s}.cylinder.height"), *height);
            }
            Shape::CylindricalShell {
                base,
                radius,
                height,
                thickness,
                ..
            } => {
                let s = format!("{s}.cylindrical_shell");
                vector(&mut bad, &format!("{s}.base"), base, d);
                positive(&mut bad, &format!("{s}.radius"), *radius);
                positive(&mut bad, &format!("{s}.height"), *height);
                positive(&mut bad, &format!("{s}.thickness"), *thickness);
            }
        }
    }
    if let Some(b) = &c.domain {
        box_bounds(&mut bad, "domain", &b.min, &b.max, d);
    }
    positive(&mut bad, "time.end", c.time.end);
    positive(&mut bad, "time.dt_max", c.time.dt_max);
    positive(&mut bad, "time.dt_min", c.time.dt_min);
    if c.time.dt_min >= c.time.dt_max {
        bad(
            "time.dt_min".into(),
            format!("must be below time.dt_max ({})", c.time.dt_max),
        );
    }
    if !(c.time.courant > 0.0 && c.time.courant <= 1.0) {
        bad(
            "time.courant".into(),
            format!("must lie in (0, 1], not {}", c.time.courant),
        );
    }
    let steps = c.time.end / c.time.dt_max;
    if steps > MAX_STEPS {
        bad(
            "time.end".into(),
            format!(
                "{} s at time.dt_max {} s is {steps:.3e} steps, more than a run can take ({MAX_STEPS:.0e})",
                c.time.end, c.time.dt_max
            ),
        );
    }
    let frames = c.time.end / c.output.every;
    if frames > MAX_FRAMES {
        bad(
            "output.every".into(),
            format!(
                "{} s over time.end {} s is {frames:.3e} frames, more than a result file holds ({MAX_FRAMES:.0e})",
                c.output.every, c.time.end
            ),
        );
    }
    if c.time.max_steps == Some(0) {
        bad("time.max_steps".into(), "must be at least 1".into());
    }
    if c.stages.is_empty() {
        bad(
            "stages".into(),
            "the chain is empty: name at least one stage".into(),
        );
    }
    for (i, st) in c.stages.iter().enumerate() {
        if st.len() != 1 {
            bad(
                format!("stages[{i}]"),
                format!(
                    "each stage is a one-key map `- name: {{params}}`; this item has {} keys",
                    st.len()
                ),
            );
        }
    }
    positive(&mut bad, "output.every", c.output.every);
    if c.output.format.is_empty() {
        bad(
            "output.format".into(),
            "name at least one format (netcdf, vtu)".into(),
        );
    }
    if let Some(t) = c.output.probes_every {
        positive(&mut bad, "output.probes_every", t);
    }
    for (i, pr) in c.probes.iter().enumerate() {
        let ok = !pr.name.is_empty()
            && pr
                .name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-');
        if !ok {
            bad(
                format!("probes[{i}].name"),
                format!("`{}`: use letters, digits, `_` and `-` only", pr.name),
            );
        } else if let Some(j) = c.probes[..i].iter().position(|q| q.name == pr.name) {
            bad(
                format!("probes[{i}].name"),
                format!("`{}` is already the name of probes[{j}]", pr.name),
            );
        }
        vector(&mut bad, &format!("probes[{i}].at"), &pr.at, c.dimension);
    }
    if c.checkpoint.every_steps == Some(0) {
        bad("checkpoint.every_steps".into(), "must be at least 1".into());
    }
    if let Some(t) = c.checkpoint.every_time {
        positive(&mut bad, "checkpoint.every_time", t);
    }
    out
}

/// Kernel radii allowed, in units of r0 (above the first, up to the second).
const MIN_RE: f64 = 1.0;
const MAX_RE: f64 = 8.0;
/// Steps a run may take at dt_max: 10^12 steps at a microsecond each is ten days of
/// wall time, and time sums in f64 still resolve Δt well below it.
const MAX_STEPS: f64 = 1e12;
/// Frames a result may hold: even at one particle, 10^9 frames are tens of GB of
/// result and days of writing.
const MAX_FRAMES: f64 = 1e9;

fn unknown_material(c: &Config, name: &str) -> String {
    format!(
        "unknown material `{name}` (materials: {})",
        c.materials.keys().cloned().collect::<Vec<_>>().join(", ")
    )
}

fn positive(bad: &mut impl FnMut(String, String), key: &str, v: f64) {
    if !(v > 0.0 && v.is_finite()) {
        bad(
            key.to_string(),
            format!("must be a positive number, not {v}"),
        );
    }
}

fn phase(bad: &mut impl FnMut(String, String), key: &str, v: &PhaseValue, strictly: bool) {
    for (which, x) in [("liquid", v.liquid()), ("solid", v.solid())] {
        let ok = x.is_finite() && if strictly { x > 0.0 } else { x >= 0.0 };
        if !ok {
            let k = match v {
                PhaseValue::Same(_) => key.to_string(),
                PhaseValue::Phases { .. } => format!("{key}.{which}"),
            };
            let need = if strictly { "> 0" } else { ">= 0" };
            bad(k, format!("must be {need}, not {x}"));
            if matches!(v, PhaseValue::Same(_)) {
                break;
            }
        }
    }
}

fn vector(bad: &mut impl FnMut(String, String), key: &str, v: &[f64], d: usize) {
    if v.len() != d {
        bad(
            key.to_string(),
            format!("needs {d} components (dimension {d}), has {}", v.len()),
        );
    } else if v.iter().any(|x| !x.is_finite()) {
        bad(key.to_string(), "components must be finite".into());
    }
}

fn box_bounds(bad: &mut impl FnMut(String, String), key: &str, min: &[f64], max: &[f64], d: usize) {
    vector(bad, &format!("{key}.min"), min, d);
    vector(bad, &format!("{key}.max"), max, d);
    if min.len() == d && max.len() == d && min.iter().zip(max).any(|(a, b)| !(b > a)) {
        bad(
            format!("{key}.max"),
            "every component of max must exceed min".into(),
        );
    }
}
