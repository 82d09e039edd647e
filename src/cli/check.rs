//! `mpscast check`: validates a case and prints what it would run.

use std::fmt::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use mpscast_pipeline::config::Case;
use mpscast_pipeline::{Kind, ParticleTable, RunSetup};
use mpscast_stages::kernel::{lattice_constants, Weight};

use super::run::load_case;

pub fn check(config: &Path, set: &[String]) -> Result<ExitCode> {
    let case = load_case(Some(config), set)?;
    let registry = mpscast_stages::registry();
    let (setup, table) = RunSetup::prepare(case, &registry)?;
    print!("{}", report(&setup, &table));
    Ok(ExitCode::SUCCESS)
}

/// Bytes per particle of the table (one copy).
fn table_bytes_per_particle(d: usize) -> usize {
    // id u32, kind u8, material u8, position and velocity d×f64, 11 f64 columns
    4 + 1 + 1 + 2 * d * 8 + 11 * 8
}

/// The text `check` prints (also snapshot-tested).
pub fn report(setup: &RunSetup, table: &ParticleTable) -> String {
    let c = &setup.case.config;
    let case: &Case = &setup.case;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "case {}: {}",
        case.file,
        if c.name.is_empty() {
            "(no name)"
        } else {
            &c.name
        }
    );
    let _ = writeln!(
        s,
        "dimension {}, r0 = {} m, gravity {:?} m/s²",
        c.dimension, c.r0, setup.gravity
    );
    let _ = writeln!(
        s,
        "stages: {}",
        setup
            .stages
            .iter()
            .map(|st| st.name())
            .collect::<Vec<_>>()
            .join(" → ")
    );
    let _ = writeln!(s, "particles:");
    let names: Vec<&str> = c.material_names();
    for k in Kind::ALL {
        for (mi, m) in names.iter().enumerate() {
            let n = (0..table.len())
                .filter(|&i| table.kind[i] == k && table.material[i] as usize == mi)
                .count();
            if n > 0 {
                let _ = writeln!(s, "  {:<7} {:<16} {n:>9}", k.name(), m);
            }
        }
    }
    let capacity = setup.capacity(table.len());
    let _ = writeln!(
        s,
        "  total                    {:>9} (result capacity {capacity})",
        table.len()
    );
    let _ = writeln!(
        s,
        "metal mass {:.6e} {}",
        table.metal_mass(),
        if c.dimension == 2 { "kg/m" } else { "kg" }
    );
    for (what, ratio) in [
        ("PND/gradient", c.kernel.re_pnd),
        ("Laplacian", c.kernel.re_laplacian),
    ] {
        let w = Weight::new(c.kernel.weight, ratio * c.r0, c.dimension);
        let lc = lattice_constants(&w, c.r0);
        let _ = writeln!(
            s,
            "{what}: re = {ratio} r0, n0 = {:.6}, lambda = {:.6e} m², {} lattice neighbours",
            lc.n0, lc.lambda, lc.neighbours
        );
    }
    let steps = (c.time.end / c.time.dt_max).ceil() as u64;
    let _ = writeln!(
        s,
        "time: end {} s, dt_max {} s → at least {steps} steps{}",
        c.time.end,
        c.time.dt_max,
        c.time
            .max_steps
            .map(|m| format!(" (stops after {m})"))
            .unwrap_or_default()
    );
    let frames = (c.time.end / c.output.every).floor() as u64 + 1;
    let lap = lattice_constants(
        &Weight::new(c.kernel.weight, c.kernel.re_laplacian * c.r0, c.dimension),
        c.r0,
    );
    let per = table_bytes_per_particle(c.dimension);
    // two table copies (state and step buffer), neighbour lists (index + distance)
    // and one frame buffer of the result file
    let mem = capacity * (2 * per + lap.neighbours * 12 + c.dimension * 8);
    let formats: Vec<&str> = c
        .output
        .format
        .iter()
        .map(|f| match f {
            mpscast_pipeline::config::Format::Netcdf => "netcdf",
            mpscast_pipeline::config::Format::Vtu => "vtu",
        })
        .collect();
    let _ = writeln!(
        s,
        "output: {frames} frames, every {} s, formats {}",
        c.output.every,
        formats.join(", ")
    );
    let _ = writeln!(
        s,
        "memory estimate: {:.1} MiB",
        mem as f64 / (1024.0 * 1024.0)
    );
    s
}
