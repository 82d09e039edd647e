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

#[test]
fn ncdump_reads_the_header() {
    let Ok(o) = std::process::Command::new("ncdump")
        .arg("-h")
        .arg(common::repo().join("Cargo.toml"))
        .output()
    else {
        panic!("ncdump (Debian netcdf-bin) is not installed; .ci/run installs it");
    };
    let _ = o;
    let tmp = tempfile::tempdir().unwrap();
    common::run_ok(&[
        "run",
        "--out",
        tmp.path().join("r").to_str().unwrap(),
        "--set",
        "time.end=20",
    ]);
    let o = std::process::Command::new("ncdump")
        .arg("-h")
        .arg(tmp.path().join("r/result.nc"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for s in [
        "time = UNLIMITED",
        "double position(time, particle, spatial)",
        "byte kind(time, particle)",
        ":Conventions = \"CF-1.8\"",
    ] {
        assert!(h.contains(s), "ncdump -h lacks `{s}`:\n{h}");
    }
}
