//! The run's time series (design §7): whole-run quantities at every output frame,
//! written beside the frame into the result (variables over `time`) and, at the
//! end of a run, to `series.csv`. The built-in columns are sums over the table;
//! a stage adds its own through [`crate::Stage::series`] (the heat step: the heat
//! its boundaries took and the energy balance).

use crate::chain::{RunSetup, RunState};
use crate::table::{Kind, ParticleTable};

/// One column's value at one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesValue {
    /// The NetCDF variable's name and the CSV column's.
    pub name: &'static str,
    pub units: String,
    pub long_name: &'static str,
    pub value: f64,
}

impl SeriesValue {
    pub fn new(
        name: &'static str,
        units: impl Into<String>,
        long_name: &'static str,
        value: f64,
    ) -> Self {
        SeriesValue {
            name,
            units: units.into(),
            long_name,
            value,
        }
    }
}

/// Units of a quantity per unit depth in 2-D: "kg" becomes "kg m-1".
pub fn per_depth(units: &str, dim: usize) -> String {
    if dim == 2 {
        format!("{units} m-1")
    } else {
        units.to_string()
    }
}

/// The columns at the state `s`: the table's sums, then each stage's.
pub fn sample(setup: &RunSetup, s: &RunState) -> Vec<SeriesValue> {
    let mut out = table_series(&s.table);
    out.push(SeriesValue::new(
        "removed_mass",
        per_depth("kg", s.table.dim),
        "mass of the particles removed for leaving the domain",
        s.removed.mass,
    ));
    out.push(SeriesValue::new(
        "poured_mass",
        per_depth("kg", s.table.dim),
        "metal placed at the start or poured since: in the domain and removed from it",
        s.table.metal_mass() + s.removed.mass,
    ));
    for (st, ss) in setup.stages.iter().zip(&s.stage_states) {
        out.extend(st.series(ss));
    }
    out
}

/// Σ m f_s / Σ m over the metal; None with no metal.
pub fn metal_solid_fraction(t: &ParticleTable) -> Option<f64> {
    let (mut m, mut ms) = (0.0, 0.0);
    for i in (0..t.len()).filter(|&i| t.kind[i].is_metal()) {
        m += t.mass[i];
        ms += t.mass[i] * t.solid_fraction[i];
    }
    (m > 0.0).then(|| ms / m)
}

/// The sums over the table: metal mass, volume, liquid volume and solid fraction,
/// its temperature range, the mold's peak temperature and the total enthalpy (the
/// table's own sums, as the summary has them). Sums run in row order, so the
/// figures are the same bits on any thread count.
pub fn table_series(t: &ParticleTable) -> Vec<SeriesValue> {
    let d = t.dim;
    let (mut liquid, mut tmin, mut tmax, mut mold_max) =
        (0.0, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for i in 0..t.len() {
        if t.kind[i].is_metal() {
            liquid += (1.0 - t.solid_fraction[i]) * t.r0[i].powi(d as i32);
            tmin = tmin.min(t.temperature[i]);
            tmax = tmax.max(t.temperature[i]);
        } else if t.kind[i] == Kind::Mold {
            mold_max = mold_max.max(t.temperature[i]);
        }
    }
    let (mass, volume, energy) = (t.metal_mass(), t.metal_volume(), t.total_energy());
    let none = |x: f64| if x.is_finite() { x } else { f64::NAN };
    let volume_units = if d == 2 { "m2" } else { "m3" };
    vec![
        SeriesValue::new(
            "metal_mass",
            per_depth("kg", d),
            "mass of the metal in the domain",
            mass,
        ),
        SeriesValue::new(
            "metal_volume",
            volume_units,
            "metal volume (sum of r0^d)",
            volume,
        ),
        SeriesValue::new(
            "liquid_volume",
            volume_units,
            "liquid metal volume (sum of (1 - f_s) r0^d)",
            liquid,
        ),
        SeriesValue::new(
            "metal_solid_fraction",
            "1",
            "mass-weighted solid fraction of the metal",
            metal_solid_fraction(t).unwrap_or(f64::NAN),
        ),
        SeriesValue::new(
            "metal_temperature_min",
            "K",
            "lowest metal temperature",
            none(tmin),
        ),
        SeriesValue::new(
            "metal_temperature_max",
            "K",
            "highest metal temperature",
            none(tmax),
        ),
        SeriesValue::new(
            "mold_temperature_max",
            "K",
            "highest mold temperature",
            none(mold_max),
        ),
        SeriesValue::new(
            "energy",
            per_depth("J", d),
            "total enthalpy (sum of m h over all particles)",
            energy,
        ),
    ]
}

/// The CSV text of a series: a header of `name [units]`, then a row per frame.
pub fn to_csv(columns: &[(String, String, Vec<f64>)]) -> String {
    let mut s = columns
        .iter()
        .map(|(n, u, _)| format!("{n} [{u}]"))
        .collect::<Vec<_>>()
        .join(",");
    s.push('\n');
    let rows = columns.iter().map(|c| c.2.len()).min().unwrap_or(0);
    for r in 0..rows {
        let row: Vec<String> = columns.iter().map(|c| format!("{}", c.2[r])).collect();
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}
