//! Validation probes: read-only stages that compare the run with an analytical
//! solution as it goes and write the error into their figures (`summary.json`).
//! They change nothing in the table.

pub mod erfc;
pub mod hydrostatic;
pub mod stefan;
pub mod surge;

use serde::{Deserialize, Serialize};

/// One comparison with the analytical solution.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct ProbeRecord {
    /// Simulated time of the comparison, s.
    pub time: f64,
    /// The probe's error measure (each probe says which).
    pub error: f64,
    /// What was measured, for the report.
    pub measured: f64,
    /// What the analytical solution gives.
    pub expected: f64,
}

/// The index of material `name` and its solid diffusivity k/(ρ c) unless `given`.
pub(crate) fn material_and_diffusivity(
    name: &str,
    given: Option<f64>,
    ctx: &mpscast_pipeline::BuildContext,
) -> Result<(u8, f64), mpscast_pipeline::stage::ParamError> {
    let m = ctx
        .config
        .material_index(name)
        .ok_or(("material".to_string(), format!("unknown material `{name}`")))?;
    let mat = ctx.materials.get(m);
    Ok((
        m,
        given.unwrap_or(mat.conductivity_solid / (mat.density_solid * mat.specific_heat_solid)),
    ))
}

/// Is row i inside the lateral band (the other axes than `axis`, each in [min, max])?
pub(crate) fn in_band(
    t: &mpscast_pipeline::ParticleTable,
    i: usize,
    axis: usize,
    band: Option<&[[f64; 2]]>,
) -> bool {
    let Some(band) = band else { return true };
    let others = (0..t.dim).filter(|&a| a != axis);
    others.zip(band).all(|(a, [lo, hi])| {
        let x = t.position[i * t.dim + a];
        *lo <= x && x <= *hi
    })
}

/// Records due at the end of a step from `time` to `time + dt`: the indices of the
/// requested times `at` passed in that step.
pub(crate) fn due(at: &[f64], done: usize, t_end_of_step: f64) -> Vec<usize> {
    (done..at.len())
        .take_while(|&k| at[k] <= t_end_of_step * (1.0 + 1e-12))
        .collect()
}

/// erf(x), from libm (musl's, within an ulp): the 1 % checks compare small
/// differences, which a coarse approximation (A&S 7.1.26, 1.5e-7) would blur.
pub fn erf(x: f64) -> f64 {
    libm::erf(x)
}

#[cfg(test)]
mod tests {
    use super::erf;

    #[test]
    fn erf_values() {
        // tabulated values
        for (x, v) in [
            (0.5, 0.520_499_877_813_046_5),
            (1.0, 0.842_700_792_949_714_9),
            (2.0, 0.995_322_265_018_952_7),
            (3.0, 0.999_977_909_503_001_4),
        ] {
            assert!((erf(x) - v).abs() < 1e-14, "erf({x}) = {}", erf(x));
        }
    }
}
