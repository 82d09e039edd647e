//! `mpscast check`: validates a case and prints what it would run.

use std::fmt::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use mpscast_pipeline::budget::Estimate;
use mpscast_pipeline::config::Case;
use mpscast_pipeline::{Kind, ParticleTable, RunSetup};
use mpscast_stages::kernel::{lattice_constants, Weight};

use super::run::{default_dir, load_case};
use super::Caps;

pub fn check(config: &Path, set: &[String], caps: &Caps) -> Result<ExitCode> {
    let case = load_case(Some(config), set)?;
    let registry = mpscast_stages::registry();
    let limits = caps.limits(Some(&default_dir(Some(config))));
    let (setup, table) = RunSetup::prepare_within(case, &registry, &limits)?;
    print!("{}", report(&setup, &table));
    Ok(ExitCode::SUCCESS)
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
    let e = Estimate::of(c, capacity - table.len());
    let frames = e.frames;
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
    let mib = |b: f64| b / (1024.0 * 1024.0);
    let _ = writeln!(
        s,
        "estimates: memory {:.1} MiB, output {:.1} MiB (results {:.1}, {} checkpoints {:.1})",
        mib(e.memory),
        mib(e.output_bytes()),
        mib(e.result_bytes),
        mpscast_pipeline::driver::KEEP_CHECKPOINTS,
        mib(e.checkpoint_bytes),
    );
    s
}
