//! `mpscast check` output, snapshot-tested, and the result header as ncdump reads it.

mod common;

#[test]
fn check_default_case() {
    let o = common::bin()
        .current_dir(common::repo())
        .args(["check", "configs/default.yaml"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    insta::assert_snapshot!(String::from_utf8_lossy(&o.stdout));
}

/// The numbers ncdump prints, after `name =` of the data section, up to its `;`.
fn ncdump_values(file: &std::path::Path, var: &str) -> Vec<f64> {
    let o = std::process::Command::new("ncdump")
        .args(["-p", "9,17", "-v", var])
        .arg(file)
        .output()
        .expect("ncdump (Debian netcdf-bin) runs; scripts/setup.sh installs it");
    assert!(
        o.status.success(),
        "ncdump -v {var}: {}",
        common::stderr(&o)
    );
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let data = &text[text.find("data:").expect("a data section")..];
    let body = &data[data.find(&format!(" {var} =")).expect("the variable") + var.len() + 3..];
    body[..body.find(';').unwrap()]
        .split(',')
        .map(|v| v.trim().parse::<f64>().unwrap())
        .collect()
}

/// The default case (324 tin particles at 6957 kg/m³ and 576 sand at 1600 kg/m³, r0
/// = 2 mm, frames every 10 s) run to 20 s, as ncdump reads it: the header's layout,
/// and the values: times 0, 10, 20 s; at t = 0 kinds 324 liquid (0) and 576 mold
/// (2); masses ρ r0² (0.027828 and 0.0064 kg/m, to 1e-12), adding up to the metal
/// mass `check` prints (9.016272 kg/m).
#[test]
fn ncdump_reads_the_header_and_the_values() {
    let tmp = tempfile::tempdir().unwrap();
    common::run_ok(&[
        "run",
        "--out",
        tmp.path().join("r").to_str().unwrap(),
        "--set",
        "time.end=20",
    ]);
    let nc = tmp.path().join("r/result.nc");
    let o = std::process::Command::new("ncdump")
        .arg("-h")
        .arg(&nc)
        .output()
        .expect("ncdump (Debian netcdf-bin) runs; scripts/setup.sh installs it");
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for s in [
        "time = UNLIMITED",
        "particle = 900",
        "double position(time, particle, spatial)",
        "byte kind(time, particle)",
        ":Conventions = \"CF-1.8\"",
        ":dimension = 2",
        "name: tin block freezing in sand",
    ] {
        assert!(h.contains(s), "ncdump -h lacks `{s}`:\n{h}");
    }
    assert_eq!(ncdump_values(&nc, "time"), vec![0.0, 10.0, 20.0]);
    let kind = ncdump_values(&nc, "kind");
    assert_eq!(kind.len(), 3 * 900);
    let first = &kind[..900];
    assert_eq!(
        first.iter().filter(|&&k| k == 0.0).count(),
        324,
        "liquid at t = 0"
    );
    assert_eq!(
        first.iter().filter(|&&k| k == 2.0).count(),
        576,
        "mold at t = 0"
    );
    let mass = ncdump_values(&nc, "mass");
    let (tin, sand) = (6957.0 * 0.002 * 0.002, 1600.0 * 0.002 * 0.002);
    let near = |m: f64, want: f64| (m / want - 1.0).abs() < 1e-12;
    assert_eq!(mass.iter().filter(|&&m| near(m, tin)).count(), 324);
    assert_eq!(mass.iter().filter(|&&m| near(m, sand)).count(), 576);
    let metal: f64 = mass.iter().filter(|&&m| near(m, tin)).sum();
    assert!((metal / 9.016272 - 1.0).abs() < 1e-12, "metal mass {metal}");
}

/// The log written to a pipe (a log file, a batch system's output) carries no
/// terminal colour codes.
#[test]
fn a_piped_log_has_no_colour_codes() {
    let tmp = tempfile::tempdir().unwrap();
    let o = common::bin()
        .current_dir(common::repo())
        .env("MPSCAST_LOG", "info")
        .args(["run", "configs/sn_bridging_2d.yaml"])
        .args(["--out", tmp.path().join("r").to_str().unwrap()])
        .args(["--set", "time.max_steps=3"])
        .output()
        .unwrap();
    let e = common::stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("INFO"), "{e}");
    assert!(!e.contains('\u{1b}'), "{e:?}");
}

/// `mpscast bench --after T` reaches T untimed and times the steps from there, with
/// each stage's share; a T outside the case's time is refused. (What it prints, not
/// how fast: speed is never asserted in tests.)
#[test]
fn bench_times_the_steps_after_a_given_time_by_stage() {
    let o = common::bin()
        .current_dir(common::repo())
        .args([
            "bench",
            "configs/al_pour_fast_2d.yaml",
            "--steps",
            "5",
            "--after",
            "0.5",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("5 steps from t = 0.500000 s"), "{out}");
    for stage in [
        "fill_inflow",
        "flow_step",
        "air_coupling",
        "thermal_step",
        "shrinkage_update",
    ] {
        assert!(out.contains(&format!("{stage} ")), "{stage} missing: {out}");
    }
    // metal is in the mold by then: the solves are timed and counted
    let its: f64 = out
        .split("CG iterations per solve ")
        .nth(1)
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(its > 0.0, "{out}");
    let o = common::bin()
        .current_dir(common::repo())
        .args([
            "bench",
            "configs/default.yaml",
            "--steps",
            "5",
            "--after",
            "1e6",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("--after"),
        "{}",
        common::stderr(&o)
    );
}

#[test]
fn partition_splits_a_case_and_counts_the_halo_exchanges_of_its_steps() {
    let partition_of =
        |case: &str, args: &[&str]| common::in_repo(&[&["partition", case], args].concat());
    let partition = |args: &[&str]| partition_of("configs/al_pour_fast_2d.yaml", args);
    let o = partition(&[
        "--steps", "5", "--after", "0.5", "--ranks", "1,2,3", "--json",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // the halo's depth is the widest kernel of the case (re = 2.1 r0 for both)
    assert_eq!(v["reach"], 2.1, "{v}");
    let n = v["particles"].as_f64().unwrap();
    let rates = v["exchanges"].as_array().unwrap();
    let pcg = rates
        .iter()
        .find(|r| r["stage"] == "flow_step" && r["what"] == "PCG search direction")
        .unwrap();
    // metal flows by 0.5 s: the solves iterate, two global sums an iteration
    assert!(pcg["per_step"].as_f64().unwrap() > 1.0, "{pcg}");
    assert_eq!(pcg["reductions"], 2);
    // the pour's inflow writes every column (of the rows it adds) each step, so the
    // flow's start sends all it reads, 66 B a particle in 2-D
    let start = |rates: &[serde_json::Value]| {
        let r = rates
            .iter()
            .find(|r| r["stage"] == "flow_step" && r["what"] == "the step's start");
        r.unwrap()["bytes_per_particle"].as_u64().unwrap()
    };
    assert_eq!(start(rates), 66);
    // without an inflow it sends only what changed since the halo had it: not the
    // mass (8 B) and material (1 B), which no stage changes once the heat's start
    // has them, nor the positions (16 B), sent by the heat's start after the move
    let o = partition_of("configs/sn_bridging_2d.yaml", &["--steps", "2", "--json"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let section: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        start(section["exchanges"].as_array().unwrap()),
        66 - 8 - 1 - 16
    );
    let per_byte: f64 = rates
        .iter()
        .map(|r| r["per_step"].as_f64().unwrap() * r["bytes_per_particle"].as_f64().unwrap())
        .sum();
    let splits = v["splits"].as_array().unwrap();
    assert_eq!(splits.len(), 6, "three rank counts, two methods");
    for s in splits {
        let (ranks, halo) = (
            s["ranks"].as_u64().unwrap(),
            s["halo_fraction"].as_f64().unwrap(),
        );
        if ranks == 1 {
            assert_eq!(halo, 0.0);
            assert_eq!(s["bytes"], 0.0);
            continue;
        }
        // a 2-D section split in two or three: its halo rows are a few per cent
        assert!(halo > 0.01 && halo < 0.5, "{s}");
        assert!(s["imbalance"].as_f64().unwrap() < 0.1, "{s}");
        // the split's drift over the 5 steps: the metal poured meanwhile, owned by
        // the box it lies in, leaves the balance by count within a few per cent
        let drift = s["drift"][0].as_f64().unwrap();
        assert!((0.0..0.1).contains(&drift), "{s}");
        // every exchange sends its bytes for every halo row
        let bytes = s["bytes"].as_f64().unwrap();
        assert!((bytes - halo * n * per_byte).abs() <= 1e-9 * bytes, "{s}");
    }
    // the scene alone (no step): the same split at t = 0, no exchanges counted
    let o = partition(&["--steps", "0"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("no steps taken"), "{out}");
    // a wider Laplacian widens the halo: the flow and the heat read its pairs
    let o = partition(&["--steps", "0", "--json", "--set", "kernel.re_laplacian=3.1"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["reach"], 3.1, "{v}");
    let wide = v["splits"][2]["halo_fraction"].as_f64().unwrap();
    assert!(wide > splits[2]["halo_fraction"].as_f64().unwrap(), "{v}");
    // split by work (a liquid row weighing 7), the work is nearer even than split by
    // count, which balances the rows
    let work = |by: &[&str]| {
        let mut args = vec!["--after", "0.5", "--steps", "1", "--json", "--ranks", "3"];
        args.extend_from_slice(&["--method", "bisection", "--liquid-weight", "7"]);
        args.extend_from_slice(by);
        let o = partition(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let s = &v["splits"][0];
        (
            s["work_imbalance"].as_f64().unwrap(),
            s["imbalance"].as_f64().unwrap(),
        )
    };
    let ((by_count, rows_by_count), (by_work, rows_by_work)) = (work(&[]), work(&["--by-work"]));
    assert!(
        by_work < by_count && rows_by_work > rows_by_count,
        "{by_work} {by_count}"
    );
    let o = partition(&["--ranks", "0"]);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("--ranks 0"),
        "{}",
        common::stderr(&o)
    );
}
