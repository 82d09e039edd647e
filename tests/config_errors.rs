//! Bad cases are refused before anything runs, with file, line, column and key, and
//! nothing is written to the output folder.

mod common;

use common::*;

const GOOD: &str = include_str!("../configs/default.yaml");

/// Runs `mpscast run` on `yaml` (plus `--set` args) and returns the error text; checks
/// that the run failed and wrote nothing.
fn refuse(yaml: &str, set: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("case.yaml");
    std::fs::write(&case, yaml).unwrap();
    let out_dir = tmp.path().join("out");
    let mut args = vec![
        "run".to_string(),
        case.display().to_string(),
        "--out".into(),
        out_dir.display().to_string(),
    ];
    for s in set {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let o = bin().args(&args).output().unwrap();
    assert!(!o.status.success(), "a bad case ran: {yaml}");
    assert!(
        !out_dir.exists(),
        "the output folder was created for a refused case"
    );
    redact(&stderr(&o), tmp.path()).trim().to_string()
}

fn edit(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    GOOD.replacen(from, to, 1)
}

#[test]
fn unknown_key() {
    insta::assert_snapshot!(refuse(
        &edit("  dt_max: 0.5", "  dt_max: 0.5\n  dt_maxx: 2"),
        &[]
    ));
}

#[test]
fn wrong_type() {
    insta::assert_snapshot!(refuse(&edit("  end: 400", "  end: soon"), &[]));
}

#[test]
fn unknown_stage() {
    insta::assert_snapshot!(refuse(
        &edit(
            "  - thermal_step: {}",
            "  - thermal_step: {}\n  - flow_stepp: {}"
        ),
        &[]
    ));
}

#[test]
fn unknown_stage_parameter() {
    insta::assert_snapshot!(refuse(
        &edit("  - thermal_step: {}", "  - thermal_step: {safety: 2}"),
        &[]
    ));
}

/// The keys of one scheme given to the other are refused, naming the key.
#[test]
fn thermal_scheme_keys() {
    insta::assert_snapshot!(refuse(
        &edit(
            "  - thermal_step: {}",
            "  - thermal_step: {solver: {tolerance: 1.0e-9}}"
        ),
        &[]
    ));
    insta::assert_snapshot!(refuse(
        &edit(
            "  - thermal_step: {}",
            "  - thermal_step: {scheme: implicit, safety: 0.5}"
        ),
        &[]
    ));
    insta::assert_snapshot!(refuse(
        &edit(
            "  - thermal_step: {}",
            "  - thermal_step: {scheme: implicit, solver: {newton_tolerance: -1}}"
        ),
        &[]
    ));
}

/// A heat step on every 0th step is refused, naming the key; so is a heat step on
/// steps where the air it reads has not been put back on its sites.
#[test]
fn thermal_every_steps_zero() {
    insta::assert_snapshot!(refuse(
        &edit("  - thermal_step: {}", "  - thermal_step: {every_steps: 0}"),
        &[]
    ));
}

#[test]
fn air_restored_on_fewer_steps_than_the_heat_reads_it() {
    let case = std::fs::read_to_string(repo().join("configs/sn_bridging_2d.yaml")).unwrap();
    insta::assert_snapshot!(refuse(
        &case,
        &[
            "stages[1].air_coupling.every_steps=3",
            "stages[2].thermal_step.every_steps=4",
        ]
    ));
}

/// A skin threshold above the bulk one, and a skin key misspelt, are refused naming
/// the key.
#[test]
fn skin_keys() {
    insta::assert_snapshot!(refuse(
        &edit(
            "  - shrinkage_update: {}",
            "  - shrinkage_update: {solid_threshold: 0.8, skin: {threshold: 0.9}}"
        ),
        &[]
    ));
    insta::assert_snapshot!(refuse(
        &edit(
            "  - shrinkage_update: {}",
            "  - shrinkage_update: {skin: {treshold: 0.5}}"
        ),
        &[]
    ));
}

#[test]
fn unknown_material() {
    insta::assert_snapshot!(refuse(
        &edit("    material: tin", "    material: tinn"),
        &[]
    ));
}

#[test]
fn non_physical_values() {
    let y = edit("r0: 0.002", "r0: -0.002");
    let y = y.replacen("    density: 1600", "    density: 0", 1);
    insta::assert_snapshot!(refuse(&y, &["time.end=0"]));
}

#[test]
fn overlapping_regions() {
    // the melt's box reaches into the mold wall
    insta::assert_snapshot!(refuse(
        &edit(
            "box: {min: [0.0, 0.0], max: [0.036, 0.036]}}",
            "box: {min: [-0.004, 0.0], max: [0.036, 0.036]}}"
        ),
        &[]
    ));
}

#[test]
fn yaml_syntax() {
    insta::assert_snapshot!(refuse(&edit("  every: 10", "  every: [10"), &[]));
}

#[test]
fn bad_override() {
    insta::assert_snapshot!(refuse(GOOD, &["time.courant=2"]));
    let e = refuse(GOOD, &["nonsense"]);
    assert!(e.contains("key.path=value"), "{e}");
}

#[test]
fn override_is_applied_with_yaml_value() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    run_ok(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.end=0.02",
        "--set",
        "output.format=[netcdf]",
    ]);
    let t = times(&out.join("result.nc"));
    assert!((t[t.len() - 1] - 0.02).abs() < 1e-12, "{t:?}");
}

#[test]
fn chain_reading_a_field_nobody_provides() {
    // shrinkage_update reads enthalpy_rate, which only thermal_step writes
    insta::assert_snapshot!(refuse(&edit("  - thermal_step: {}\n", ""), &[]));
}

#[test]
fn chain_conducting_heat_before_the_air_has_moved_out_of_the_metal() {
    // the Sn section with air_coupling after thermal_step: the flow moves metal onto
    // air sites and the thermal step would see air on top of metal
    let sn = include_str!("../configs/sn_bridging_2d.yaml");
    let air = sn
        .lines()
        .find(|l| l.trim_start().starts_with("- air_coupling"))
        .unwrap();
    let late = sn.replacen(&format!("{air}\n"), "", 1).replacen(
        "  - shrinkage_update: {}\n",
        &format!("  - shrinkage_update: {{}}\n{air}\n"),
        1,
    );
    assert_ne!(late, sn);
    insta::assert_snapshot!(refuse(&late, &[]));
}
