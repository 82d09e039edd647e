//! `mpscast new`: each template writes a commented case that checks and runs as
//! written, with material presets; the 2-D pour runs to full solidification.

mod common;

use common::*;

const TEMPLATES: [&str; 4] = ["sand-casting", "pour-2d", "pour-3d", "die-casting"];

/// Every template: written, commented, accepted by `check`, and a few steps run.
#[test]
fn every_template_checks_and_runs_as_written() {
    let tmp = tempfile::tempdir().unwrap();
    for t in TEMPLATES {
        let case = tmp.path().join(format!("{t}.yaml"));
        run_ok(&["new", t, case.to_str().unwrap()]);
        let text = std::fs::read_to_string(&case).unwrap();
        assert!(
            text.lines()
                .filter(|l| l.trim_start().starts_with('#'))
                .count()
                >= 3,
            "{t}: not commented"
        );
        assert!(text.contains("preset:"), "{t}: no presets");
        run_ok(&["check", case.to_str().unwrap()]);
        let out = tmp.path().join(format!("run_{t}"));
        let steps = if t == "pour-3d" {
            "time.max_steps=2"
        } else {
            "time.max_steps=20"
        };
        run_ok(&[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--set",
            steps,
        ]);
        assert!(out.join("probes.csv").exists(), "{t}: no probes.csv");
    }
}

/// The 2-D pour as `mpscast new pour-2d` writes it (an Al plate 60 × 20 mm in a steel
/// mold 16 mm thick, poured from the top) runs to full solidification: status
/// `solidified`, the poured metal all in the domain, the report's voids within 10 %
/// of the shrinkage deficit (the bound the article's castings are held to; measured
/// −6.3 %).
#[test]
fn the_2d_pour_template_runs_to_full_solidification() {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("plate.yaml");
    run_ok(&["new", "pour-2d", case.to_str().unwrap()]);
    let out = tmp.path().join("r");
    run_ok(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "solidified", "{s}");
    // 1.2 s × 0.25 m/s × 4 mm of Al at 2377 kg/m³ (the preset's liquid density)
    let poured = 1.2 * 0.25 * 0.004 * 2377.0;
    let mass = s["total_mass"].as_f64().unwrap() + s["removed"]["mass"].as_f64().unwrap();
    assert!(
        (mass / poured - 1.0).abs() < 0.02,
        "mass {mass} against {poured}"
    );
    let rep = run_ok(&["report", out.join("result.nc").to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    let e = r["balance"]["relative_error"].as_f64().unwrap();
    assert!(e.abs() < 0.10, "voids {:.1} % from the deficit", 100.0 * e);
}

/// An unknown template lists the templates; an existing file is kept unless
/// `--force`.
#[test]
fn new_refuses_an_unknown_template_and_an_existing_file() {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("c.yaml");
    let o = bin()
        .args(["new", "sandcast", case.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(TEMPLATES.iter().all(|t| err.contains(t)), "{err}");
    std::fs::write(&case, "mine").unwrap();
    let o = bin()
        .args(["new", "pour-2d", case.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&case).unwrap(), "mine");
    run_ok(&["new", "pour-2d", case.to_str().unwrap(), "--force"]);
    assert_ne!(std::fs::read_to_string(&case).unwrap(), "mine");
}

/// An unknown preset is refused at its line, with the presets named (a key beside
/// a preset replacing its value: the unit test `config::presets`).
#[test]
fn an_unknown_preset_is_refused_at_its_line() {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("c.yaml");
    run_ok(&["new", "pour-2d", case.to_str().unwrap()]);
    let text = std::fs::read_to_string(&case).unwrap();
    let bad = text.replace("{preset: Al}", "{preset: Aluminium}");
    std::fs::write(&case, &bad).unwrap();
    let o = bin()
        .args(["check", case.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    let line = bad.lines().position(|l| l.contains("Aluminium")).unwrap() + 1;
    assert!(err.contains(&format!("c.yaml:{line}:")), "{err}");
    assert!(
        err.contains("materials.aluminium.preset") && err.contains("A356"),
        "{err}"
    );
}

/// `check` prints the planned pour against the mold's cavity and a first-order heat
/// budget, and warns when the mold cannot take the heat the metal must give to
/// freeze. References for the 2-D pour template: 1.2 s × 0.25 m/s × 4 mm = 1.2e-3 m²
/// poured into a cavity of 60 × 28 mm below the mold's top (1.68e-3 m²); the heat
/// m (c_l · 40 K + L) = 1.2e-3 m² × 2377 kg/m³ × (1180 · 40 + 396 000) J/kg, within
/// 1 % (the inflow's density is at its own temperature). A 2 mm wall takes less than
/// that warming to the solidus: a warning; 16 mm takes more: none.
#[test]
fn check_weighs_the_pour_and_the_heat() {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("plate.yaml");
    run_ok(&["new", "pour-2d", case.to_str().unwrap()]);
    let o = run_ok(&["check", case.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let number_after = |what: &str| -> f64 {
        let i = text
            .find(what)
            .unwrap_or_else(|| panic!("no `{what}` in {text}"))
            + what.len();
        text[i..]
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(
        (number_after("pour: ") / 1.2e-3 - 1.0).abs() < 1e-9,
        "{text}"
    );
    assert!(
        (number_after("below its top ") / 1.68e-3 - 1.0).abs() < 1e-9,
        "{text}"
    );
    let heat = 1.2e-3 * 2377.0 * (1180.0 * 40.0 + 396_000.0);
    let got = number_after("the metal gives ");
    assert!((got / heat - 1.0).abs() < 0.01, "{got} against {heat}");
    assert!(!text.contains("warning"), "{text}");
    let thin = std::fs::read_to_string(&case)
        .unwrap()
        .replace("thickness: 0.016", "thickness: 0.002");
    std::fs::write(&case, thin).unwrap();
    let o = run_ok(&["check", case.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(text.contains("warning: the mold can take only"), "{text}");
}

/// The issue's plain top pour: the 2-D Al plate of `pour-2d` (60 × 20 mm, steel mold
/// 16 mm thick) with every flow option left at its default (no `kernel` line, the
/// inlet's `nozzle` unset, `flow_step: {}`): the pour defaults take over, and it
/// runs to full solidification with the poured mass kept (metal in the domain plus
/// what left it, to 1e-9 of the 300 particles' emitted mass) and the voids within 10 % of
/// the shrinkage deficit (measured −6.0 %).
#[test]
fn a_plain_top_pour_runs_to_full_solidification_on_the_defaults() {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("plate.yaml");
    run_ok(&["new", "pour-2d", case.to_str().unwrap()]);
    let t = std::fs::read_to_string(&case).unwrap();
    let kernel = t.lines().find(|l| l.starts_with("kernel:")).unwrap();
    let i = t.find("  - flow_step: {").unwrap();
    let j = t.find("  - air_coupling").unwrap();
    let plain = format!("{}  - flow_step: {{}}\n{}", &t[..i], &t[j..])
        .replace(&format!("{kernel}\n"), "")
        .replace(", nozzle: 0}", "}");
    let code: String = plain
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    for k in [
        "nozzle",
        "re_laplacian",
        "creep",
        "ppe_source",
        "relaxation",
    ] {
        assert!(!code.contains(k), "{k} is set");
    }
    std::fs::write(&case, &plain).unwrap();
    let out = tmp.path().join("r");
    run_ok(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "solidified", "{s}");
    // each emitted particle: r0² of the preset's liquid Al, 2377 kg/m³
    let n = s["stages"]["fill_inflow"]["particles_emitted"]
        .as_f64()
        .unwrap();
    assert_eq!(n, 300.0, "1.2e-3 m² at r0 = 2 mm");
    let emitted = n * 2377.0 * 0.002 * 0.002;
    let mass = s["total_mass"].as_f64().unwrap() + s["removed"]["mass"].as_f64().unwrap();
    assert!(
        (mass / emitted - 1.0).abs() < 1e-9,
        "mass {mass} against {emitted}"
    );
    // the series' poured mass rises to it, the metal's solid fraction to 1
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let head: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = series
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let col = |name: &str| last[head.iter().position(|h| h.starts_with(name)).unwrap()];
    assert!((col("poured_mass [") / emitted - 1.0).abs() < 1e-9);
    assert_eq!(col("metal_solid_fraction ["), 1.0);
    let rep = run_ok(&["report", out.join("result.nc").to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    let e = r["balance"]["relative_error"].as_f64().unwrap();
    assert!(e.abs() < 0.10, "voids {:.1} % from the deficit", 100.0 * e);
}
