//! The result file has the layout of design §7, read back with the
//! netcdf library; a user-defined stage (examples/custom_stage.rs) runs from YAML.

mod common;

#[path = "../examples/custom_stage.rs"]
mod example;

use mpscast_pipeline::config::load_str;
use mpscast_pipeline::sink::netcdf::{FILL_F64, FILL_I8};
use mpscast_pipeline::{RunSetup, Runner};

#[test]
fn custom_stage_runs_and_unborn_particles_hold_fill_values() {
    let tmp = tempfile::tempdir().unwrap();
    let case = load_str(example::CASE, "example", &[]).unwrap();
    let (setup, table) = RunSetup::prepare(case, &example::registry()).unwrap();
    let initial = table.len();
    let mut runner = Runner::start(setup, table, tmp.path(), false).unwrap();
    let s = runner
        .run(&std::sync::atomic::AtomicBool::new(false), &mut |_| {})
        .unwrap();
    assert_eq!(s.particles_total, initial + 3);
    assert_eq!(s.capacity, initial + 3);
    assert_eq!(s.stages["drip"]["emitted"], 3);

    let path = tmp.path().join("result.nc");
    let f = netcdf::open(&path).unwrap();
    assert_eq!(f.dimension_len("particle"), Some(initial + 3));
    assert_eq!(f.dimension_len("spatial"), Some(2));
    assert!(f.dimension("time").unwrap().is_unlimited());
    let str_attr = |name: &str| match f.attribute(name).unwrap().value().unwrap() {
        netcdf::AttributeValue::Str(s) => s,
        v => panic!("{name}: {v:?}"),
    };
    assert_eq!(str_attr("Conventions"), "CF-1.8");
    assert_eq!(str_attr("config_yaml"), example::CASE);
    assert_eq!(str_attr("mpscast_version"), env!("CARGO_PKG_VERSION"));
    for (var, units) in [
        ("position", "m"),
        ("velocity", "m s-1"),
        ("pressure", "Pa"),
        ("temperature", "K"),
        ("r0", "m"),
        ("time", "s"),
    ] {
        let v = f.variable(var).unwrap();
        match v.attribute("units").unwrap().value().unwrap() {
            netcdf::AttributeValue::Str(s) => assert_eq!(s, units, "{var}"),
            x => panic!("{x:?}"),
        }
        assert!(v.attribute("long_name").is_some(), "{var}");
    }
    let dims: Vec<String> = f
        .variable("position")
        .unwrap()
        .dimensions()
        .iter()
        .map(|d| d.name())
        .collect();
    assert_eq!(dims, ["time", "particle", "spatial"]);
    let kind = f.variable("kind").unwrap();
    assert!(matches!(
        kind.vartype(),
        netcdf::types::NcVariableType::Int(netcdf::types::IntType::I8)
    ));
    match kind.attribute("flag_meanings").unwrap().value().unwrap() {
        netcdf::AttributeValue::Str(s) => assert_eq!(s, "liquid solid mold air"),
        x => panic!("{x:?}"),
    }
    let ids: Vec<i32> = f.variable("id").unwrap().get_values(..).unwrap();
    assert_eq!(ids, (0..(initial + 3) as i32).collect::<Vec<_>>());

    // frame 0: the drops are not born yet; the last frame: all are
    let t0 = common::frame_f64(&path, "temperature", 0);
    let k0 = common::frame_i8(&path, "kind", 0);
    for id in initial..initial + 3 {
        assert_eq!(t0[id], FILL_F64);
        assert_eq!(k0[id], FILL_I8);
    }
    let last = common::times(&path).len() - 1;
    let tl = common::frame_f64(&path, "temperature", last);
    let kl = common::frame_i8(&path, "kind", last);
    for id in initial..initial + 3 {
        assert!((tl[id] - 540.0).abs() < 1e-9, "{}", tl[id]);
        assert_eq!(kl[id], 0);
    }
}

/// Frames sit at the output grid's times, as the case writes them: the steps land on
/// them, so `ds.sel(time=0.3)` finds a frame (a time like 0.29999999999999724,
/// the sum of the steps, would not).
#[test]
fn frame_times_are_the_output_grid_s_decimals() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    common::run_ok(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.end=0.5",
        "--set",
        "output.every=0.1",
    ]);
    let t = common::times(&out.join("result.nc"));
    assert_eq!(t, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
}
