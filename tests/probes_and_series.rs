//! Probe points (thermocouples) and the run's time series: in the result file and
//! as CSV, checked against the conduction case's exact solution, the conservation
//! laws, and across a restart.

mod common;

use std::path::Path;

use common::*;
use mpscast_stages::probe::erf;

/// The conduction case (configs/validation/conduction_1d.yaml) with three probes:
/// two in the slab, 5 mm and 10.25 mm from its face, and one in the held wall.
fn conduction_with_probes(dir: &Path) -> std::path::PathBuf {
    let base =
        std::fs::read_to_string(repo().join("configs/validation/conduction_1d.yaml")).unwrap();
    let yaml = base.replace(
        "output: {every: 1.0}",
        "output: {every: 1.0, probes_every: 0.5}\nprobes:\n  - {name: tc5, at: [0.005, 0.01]}\n  - {name: tc10, at: [0.01025, 0.0101]}\n  - {name: wall, at: [-0.001, 0.01]}",
    );
    assert_ne!(yaml, base);
    let p = dir.join("case.yaml");
    std::fs::write(&p, yaml).unwrap();
    p
}

/// Runs `conduction_with_probes` into `dir`/r, which it returns.
fn run_conduction_with_probes(dir: &Path) -> std::path::PathBuf {
    let case = conduction_with_probes(dir);
    let out = dir.join("r");
    run_ok(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    out
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

/// A thermocouple in the slab follows T = T_w + (T_0 − T_w) erf(ξ / 2√(αt)), with
/// α = 50 / (7800 · 500) m²/s and the wall temperature at ξ = 0, r0/2 outside the
/// slab's face. Tolerance: 1 % of T_0 − T_w = 100 K at every sample from t = 1 s
/// (the bound the conduction case holds its field to; measured 0.68 K). The wall's
/// probe reads the held 400 K, and the file holds what the CSV says.
#[test]
fn a_thermocouple_in_the_slab_follows_the_exact_solution() {
    let tmp = tempfile::tempdir().unwrap();
    let out = run_conduction_with_probes(tmp.path());
    let (head, rows) = csv(&out.join("probes.csv"));
    assert_eq!(head[0], "time [s]");
    assert_eq!(head[1], "tc5 temperature [K]");
    assert_eq!(head[4], "tc10 temperature [K]");
    assert_eq!(head[7], "wall temperature [K]");
    // every 0.5 s from 0 to 12.19 s
    assert_eq!(rows.len(), 25, "{rows:?}");
    let alpha = 50.0 / (7800.0 * 500.0);
    let wall = -0.00025;
    let mut worst: f64 = 0.0;
    for r in &rows {
        let t: f64 = r[0].parse().unwrap();
        assert_eq!(r[7].parse::<f64>().unwrap(), 400.0);
        if t < 1.0 {
            continue;
        }
        for (x, col) in [(0.005, 1), (0.01025, 4)] {
            let exact = 400.0 - 100.0 * erf((x - wall) / (2.0 * (alpha * t).sqrt()));
            let got: f64 = r[col].parse().unwrap();
            worst = worst.max((got - exact).abs());
            assert!(
                (got - exact).abs() < 1.0,
                "t = {t} s, x = {x} m: {got} K, exact {exact} K"
            );
        }
    }
    eprintln!("thermocouples: largest error {worst:.3} K of 100 K");
    // the file's variables over probe_time and probe
    let f = netcdf::open(out.join("result.nc")).unwrap();
    assert_eq!(f.dimension_len("probe"), Some(3));
    assert_eq!(f.dimension_len("probe_time"), Some(25));
    let names = f.variable("probe").unwrap();
    assert_eq!(names.get_string([1]).unwrap(), "tc10");
    let temp: Vec<f64> = f
        .variable("probe_temperature")
        .unwrap()
        .get_values(..)
        .unwrap();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(temp[3 * k].to_string(), r[1]);
    }
    // the nearest particle is the slab's, within half a diagonal of the point
    let id: Vec<i32> = f
        .variable("probe_particle")
        .unwrap()
        .get_values(..)
        .unwrap();
    let pos = frame_f64(&out.join("result.nc"), "position", 0);
    let p = id[0] as usize;
    let (dx, dy) = (pos[2 * p] - 0.005, pos[2 * p + 1] - 0.01);
    assert!((dx * dx + dy * dy).sqrt() <= 0.0005 * 0.7072, "{dx} {dy}");
}

/// The time series of a closed case (the default: no inflow, no held material):
/// a row per frame; the metal's mass constant to 1e-12 and the total enthalpy to
/// 1e-10 (the heat exchange is pairwise); the last row equal to the summary's
/// figures; the solid fraction in [0, 1] and the CSV equal to the file's values.
#[test]
fn the_time_series_of_a_closed_case_conserves_mass_and_energy() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    run_ok(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.end=60",
    ]);
    let (head, rows) = csv(&out.join("series.csv"));
    let col = |name: &str| -> Vec<f64> {
        let j = head
            .iter()
            .position(|h| h.split(' ').next() == Some(name))
            .unwrap_or_else(|| panic!("no column {name} in {head:?}"));
        rows.iter().map(|r| r[j].parse().unwrap()).collect()
    };
    let nc = out.join("result.nc");
    assert_eq!(col("time"), times(&nc));
    let mass = col("metal_mass");
    let energy = col("energy");
    let held = col("held_heat");
    for k in 0..rows.len() {
        assert!((mass[k] / mass[0] - 1.0).abs() < 1e-12, "{mass:?}");
        let e = (energy[k] + held[k]) / (energy[0] + held[0]) - 1.0;
        assert!(e.abs() < 1e-10, "frame {k}: energy balance {e:e}");
    }
    let fs = col("metal_solid_fraction");
    assert!(fs.iter().all(|f| (0.0..=1.0).contains(f)), "{fs:?}");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(*mass.last().unwrap(), s["total_mass"].as_f64().unwrap());
    assert_eq!(*energy.last().unwrap(), s["total_energy"].as_f64().unwrap());
    assert_eq!(
        *col("metal_volume").last().unwrap(),
        s["metal_volume"].as_f64().unwrap()
    );
    let f = netcdf::open(&nc).unwrap();
    let v = f.variable("metal_solid_fraction").unwrap();
    assert_eq!(v.get_values::<f64, _>(..).unwrap(), fs);
    assert!(v.attribute("units").is_some());
}

/// A run stopped and resumed from an earlier checkpoint than its last writes the
/// same probes.csv and series.csv as a run that went through: the samples after
/// the checkpoint are dropped, then taken again.
#[test]
fn probes_and_series_are_the_same_across_a_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let case = conduction_with_probes(tmp.path());
    let whole = tmp.path().join("whole");
    let cut = tmp.path().join("cut");
    let c = case.to_str().unwrap();
    run_ok(&["run", c, "--out", whole.to_str().unwrap()]);
    run_ok(&[
        "run",
        c,
        "--out",
        cut.to_str().unwrap(),
        "--set",
        "time.max_steps=57",
        "--set",
        "checkpoint.every_steps=10",
    ]);
    // the oldest of the three kept checkpoints (step 40): the samples of 17 steps
    // after it go
    let ck = checkpoints(&cut)[0].clone();
    assert!(ck.to_str().unwrap().ends_with("40.ckpt"), "{ck:?}");
    run_ok(&[
        "resume",
        ck.to_str().unwrap(),
        "--set",
        "time.max_steps=1000000",
    ]);
    for f in ["probes.csv", "series.csv"] {
        let a = std::fs::read_to_string(whole.join(f)).unwrap();
        let b = std::fs::read_to_string(cut.join(f)).unwrap();
        assert_eq!(a, b, "{f} differs");
    }
}

/// Bad probes are refused before anything runs, naming the key.
#[test]
fn bad_probes_are_refused_by_key() {
    let tmp = tempfile::tempdir().unwrap();
    let base =
        std::fs::read_to_string(repo().join("configs/validation/conduction_1d.yaml")).unwrap();
    for (probes, key, says) in [
        (
            "[{name: a, at: [0.01, 0.01, 0.0]}]",
            "probes[0].at",
            "needs 2 components",
        ),
        (
            "[{name: a, at: [0.01, 0.01]}, {name: a, at: [0.02, 0.01]}]",
            "probes[1].name",
            "already the name",
        ),
        (
            "[{name: 'a b', at: [0.01, 0.01]}]",
            "probes[0].name",
            "letters, digits",
        ),
        (
            "[{name: a, at: [5.0, 0.01]}]",
            "probes[0].at",
            "outside the domain",
        ),
    ] {
        let case = tmp.path().join("case.yaml");
        std::fs::write(&case, format!("{base}\nprobes: {probes}\n")).unwrap();
        let out = tmp.path().join("out");
        let o = bin()
            .args([
                "run",
                case.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = stderr(&o);
        assert!(!o.status.success(), "{probes}");
        assert!(err.contains(key) && err.contains(says), "{probes}: {err}");
        assert!(err.contains("case.yaml:"), "no line: {err}");
        assert!(!out.exists());
    }
}

fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (info.width, info.height, buf)
}

/// `render --probes` draws the cooling curves: a PNG of the asked size in which each
/// probe's line colour is drawn, and the wall's probe, held at 400 K all along, is a
/// level line across most of the plot. A result without probes is refused.
#[test]
fn render_probes_draws_the_cooling_curves() {
    let tmp = tempfile::tempdir().unwrap();
    let out = run_conduction_with_probes(tmp.path());
    let nc = out.join("result.nc");
    let png = tmp.path().join("curves.png");
    run_ok(&[
        "render",
        nc.to_str().unwrap(),
        "--probes",
        "-o",
        png.to_str().unwrap(),
        "--size",
        "800x600",
    ]);
    let (w, h, px) = decode_png(&png);
    assert_eq!((w, h), (800, 600));
    let at = |x: u32, y: u32| {
        let k = 3 * (y * w + x) as usize;
        [px[k], px[k + 1], px[k + 2]]
    };
    // tab10 blue, orange, green: tc5, tc10, wall
    let colours = [[31, 119, 180], [255, 127, 14], [44, 160, 44]];
    for c in colours {
        let n = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| at(x, y) == c)
            .count();
        assert!(n > 200, "colour {c:?}: {n} pixels");
    }
    let longest_green_row = (0..h)
        .map(|y| (0..w).filter(|&x| at(x, y) == colours[2]).count())
        .max()
        .unwrap();
    assert!(
        longest_green_row as f64 > 0.7 * w as f64,
        "{longest_green_row}"
    );
    // without probes: a clear refusal
    let plain = tmp.path().join("plain");
    run_ok(&[
        "run",
        repo()
            .join("configs/validation/conduction_1d.yaml")
            .to_str()
            .unwrap(),
        "--out",
        plain.to_str().unwrap(),
        "--set",
        "time.end=1",
    ]);
    let o = bin()
        .args([
            "render",
            plain.join("result.nc").to_str().unwrap(),
            "--probes",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no probes"), "{}", stderr(&o));
}
