//! Runs split over ranks (`run --split N`: ranks as threads exchanging messages,
//! the same code as the `mpi` build's ranks): each gives one rank's results within
//! round-off, resumes to the same bits on as many ranks, and stops every rank with
//! the failing rank's diagnosis.

mod common;

use std::path::Path;

use common::{
    assert_last_frames_identical, bin, frame_f64, newest_checkpoint, repo, run_ok, stderr, times,
};

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

/// Positions the same bits in every frame of the results in `one` and `many` (`n`
/// ranks), temperatures within 1e-9 K (the conduction's sums go in another order).
fn assert_moves_of_one_rank(one: &Path, many: &Path, n: usize) {
    assert_eq!(largest_difference(one, many, "position"), 0.0, "{n} ranks");
    let dt = largest_difference(one, many, "temperature");
    assert!(dt < 1e-9, "{n} ranks: temperature differs by {dt:e} K");
}

/// Writes the case `text` to `dir/name` and gives its path.
fn case_file(dir: &Path, name: &str, text: &str) -> String {
    let case = dir.join(name);
    std::fs::write(&case, text).unwrap();
    case.display().to_string()
}

/// Runs `case` (a path, or a case text written to `dir`) over `ranks` ranks into
/// `dir/r<ranks>`.
fn run_split(case: &str, dir: &Path, ranks: usize, set: &[&str]) -> std::path::PathBuf {
    let out = dir.join(format!("r{ranks}"));
    let mut args = vec![
        "run",
        case,
        "--out",
        out.to_str().unwrap(),
        "--split",
        Box::leak(ranks.to_string().into_boxed_str()),
    ];
    for s in set {
        args.extend(["--set", s]);
    }
    run_ok(&args);
    out
}

/// The largest difference of `var` between two results over every frame.
fn largest_difference(a: &Path, b: &Path, var: &str) -> f64 {
    let (ra, rb) = (a.join("result.nc"), b.join("result.nc"));
    assert_eq!(times(&ra), times(&rb), "the frames' times differ");
    let mut worst: f64 = 0.0;
    for k in 0..times(&ra).len() {
        let (x, y) = (frame_f64(&ra, var, k), frame_f64(&rb, var, k));
        assert_eq!(x.len(), y.len());
        for (p, q) in x.iter().zip(&y) {
            if p.is_nan() || q.is_nan() {
                assert_eq!(
                    p.is_nan(),
                    q.is_nan(),
                    "{var}: one run has a value, one has none"
                );
                continue;
            }
            worst = worst.max((p - q).abs());
        }
    }
    worst
}

/// The conduction transient (erfc) and the Stefan problem on 2 and 3 ranks against
/// one: the same steps, temperatures within 1e-9 K (round-off: the sums over a
/// row's neighbours go in another order), solid fractions within 1e-12, the
/// probes' errors against the analytical solutions within 1e-9 of one rank's, and
/// energy to round-off (balance under 1e-12 of the energy).
#[test]
fn the_thermal_cases_over_two_and_three_ranks_give_one_ranks_results() {
    let tmp = tempfile::tempdir().unwrap();
    for (case, probe) in [
        ("configs/validation/conduction_1d.yaml", "probe_erfc"),
        ("configs/validation/stefan_sn.yaml", "probe_stefan"),
    ] {
        let dir = tmp.path().join(probe);
        let case = repo().join(case).display().to_string();
        let one = run_split(&case, &dir, 1, &[]);
        let s1 = summary(&one);
        for n in [2, 3] {
            let many = run_split(&case, &dir, n, &[]);
            let sn = summary(&many);
            assert_eq!(s1["steps"], sn["steps"], "{probe}: steps on {n} ranks");
            let dt = largest_difference(&one, &many, "temperature");
            assert!(
                dt < 1e-9,
                "{probe} on {n} ranks: temperature differs by {dt:e} K"
            );
            let df = largest_difference(&one, &many, "solid_fraction");
            assert!(
                df < 1e-12,
                "{probe} on {n} ranks: solid fraction differs by {df:e}"
            );
            assert_eq!(
                largest_difference(&one, &many, "position"),
                0.0,
                "{probe}: nothing moves"
            );
            let records = |s: &serde_json::Value| s["stages"][probe]["records"].clone();
            let (r1, rn) = (records(&s1), records(&sn));
            assert!(
                r1.as_array().is_some_and(|r| !r.is_empty()),
                "{probe}: no records"
            );
            for (a, b) in r1.as_array().unwrap().iter().zip(rn.as_array().unwrap()) {
                let (ea, eb) = (a["error"].as_f64().unwrap(), b["error"].as_f64().unwrap());
                assert!(
                    (ea - eb).abs() < 1e-9,
                    "{probe} on {n} ranks: error {eb} vs {ea}"
                );
            }
            let balance = sn["stages"]["thermal_step"]["energy_balance_relative"]
                .as_f64()
                .unwrap();
            assert!(
                balance.abs() < 1e-12,
                "{probe} on {n} ranks: energy balance {balance:e}"
            );
        }
    }
}

/// Implicit heat (backward Euler, Newton on h(T), the δT system solved over every
/// rank's rows) on the erfc transient at Δt 0.5 s, 53 × the explicit limit, over 2
/// and 3 ranks: temperatures within 1e-9 K of one rank's (the solves stop at 1e-10),
/// the probe's error within 1e-9 of one rank's, energy to round-off (balance under
/// 1e-12), the same Newton iterations.
#[test]
fn implicit_heat_over_two_and_three_ranks_gives_one_ranks_results() {
    let tmp = tempfile::tempdir().unwrap();
    let case = repo()
        .join("configs/validation/conduction_1d.yaml")
        .display()
        .to_string();
    let set = ["stages[0].thermal_step.scheme=implicit", "time.dt_max=0.5"];
    let one = run_split(&case, tmp.path(), 1, &set);
    let s1 = summary(&one);
    for n in [2, 3] {
        let many = run_split(&case, tmp.path(), n, &set);
        let sn = summary(&many);
        let dt = largest_difference(&one, &many, "temperature");
        assert!(dt < 1e-9, "{n} ranks: temperature differs by {dt:e} K");
        let e = |s: &serde_json::Value| {
            s["stages"]["probe_erfc"]["max_error_relative"]
                .as_f64()
                .unwrap()
        };
        assert!(
            (e(&s1) - e(&sn)).abs() < 1e-9,
            "{n} ranks: erfc error {} vs {}",
            e(&sn),
            e(&s1)
        );
        let th = |s: &serde_json::Value| s["stages"]["thermal_step"].clone();
        let newton = |s: &serde_json::Value| s["newton_iterations_per_step"].as_f64().unwrap();
        assert_eq!(
            newton(&th(&s1)),
            newton(&th(&sn)),
            "{n} ranks: Newton iterations"
        );
        let balance = th(&sn)["energy_balance_relative"].as_f64().unwrap();
        assert!(
            balance.abs() < 1e-12,
            "{n} ranks: energy balance {balance:e}"
        );
    }
}

/// The Stefan problem with `shrinkage_update` in place of its probe, for 5 s, on 2
/// ranks: the same particles freeze (kinds the same bits, freezing times within
/// 1e-9 s), as many are solid, and the metal's mass is kept to round-off (1e-12).
#[test]
fn the_freezing_over_two_ranks_freezes_the_same_particles() {
    let tmp = tempfile::tempdir().unwrap();
    let case = repo()
        .join("configs/validation/stefan_sn.yaml")
        .display()
        .to_string();
    let set = ["stages[1]={shrinkage_update: {}}", "time.end=5"];
    let one = run_split(&case, tmp.path(), 1, &set);
    let two = run_split(&case, tmp.path(), 2, &set);
    let (r1, r2) = (one.join("result.nc"), two.join("result.nc"));
    let last = times(&r1).len() - 1;
    assert_eq!(
        common::frame_i8(&r1, "kind", last),
        common::frame_i8(&r2, "kind", last),
        "kinds"
    );
    let dt = largest_difference(&one, &two, "freezing_time");
    assert!(dt < 1e-9, "freezing times differ by {dt:e} s");
    let f = |d: &Path| summary(d)["stages"]["shrinkage_update"].clone();
    let (f1, f2) = (f(&one), f(&two));
    assert!(f1["solid_particles"].as_u64().unwrap() > 1000, "{f1}");
    assert_eq!(f1["solid_particles"], f2["solid_particles"]);
    let dm = f2["metal_mass_change_relative"].as_f64().unwrap();
    assert!(dm.abs() < 1e-12, "2 ranks: metal mass changes by {dm:e}");
}

/// The sealed core of tests/casting.rs (a pocket from the first step: its top is
/// held at p = 0, found over the ranks) for 2 s on 2 ranks. The creeping pocket
/// amplifies a difference at the solver's tolerance (to 7e-5 m by 1 s), as a
/// preconditioner of 2 blocks on one rank does: the 2-rank run is held within twice
/// that run's distance from one rank (and 1e-9 m), with a pocket in every solve.
#[test]
fn a_sealed_pocket_over_two_ranks_keeps_one_ranks_course() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(
        tmp.path(),
        "core.yaml",
        include_str!("fixtures/sealed_core.yaml"),
    );
    let set = ["time.end=2", "output.every=0.5"];
    let one = run_split(&case, tmp.path(), 1, &set);
    let two = run_split(&case, tmp.path(), 2, &set);
    let blocks = tmp.path().join("blocks");
    let mut args = vec!["run", &case, "--out", blocks.to_str().unwrap()];
    for s in set
        .iter()
        .chain(&["stages[0].flow_step.preconditioner_blocks=2"])
    {
        args.extend(["--set", s]);
    }
    run_ok(&args);
    let split = largest_difference(&one, &two, "position");
    let preconditioner = largest_difference(&one, &blocks, "position");
    assert!(
        split <= 2.0 * preconditioner + 1e-9,
        "2 ranks {split:e} m from one rank, 2 blocks {preconditioner:e} m"
    );
    let f = |d: &Path| summary(d)["stages"]["flow_step"].clone();
    let (f1, f2) = (f(&one), f(&two));
    assert!(f1["sealed_pocket_solves"].as_u64().unwrap() > 0);
    assert_eq!(f1["sealed_pocket_solves"], f2["sealed_pocket_solves"]);
}

/// A tin block 10 × 20 spacings falls freely while it conducts: the bisection cuts
/// it across its height, rows migrate down into the lower rank's box and the split
/// is made again as they pile up there.
const FALLING: &str = r#"
name: a tin block falling while it conducts
dimension: 2
r0: 0.001
materials:
  tin: {density: 7157, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
regions:
  - {material: tin, kind: liquid, temperature: 700, shape: {box: {min: [0, 0.02], max: [0.01, 0.03]}}}
  - {material: tin, kind: liquid, temperature: 600, shape: {box: {min: [0, 0.03], max: [0.01, 0.04]}}}
domain: {min: [-0.01, -0.05], max: [0.02, 0.05]}
gravity: [0, -9.81]
time: {end: 0.1, dt_max: 0.002}
stages:
  - ballistic_motion: {}
  - thermal_step: {}
output: {every: 0.02}
"#;

/// Positions the same bits on 1, 2 and 3 ranks (free fall is each particle's own),
/// temperatures within 1e-9 K; rows changed ranks (the log says the split was made
/// again) and the particle-steps counted once each.
#[test]
fn a_falling_block_migrates_between_ranks_and_keeps_one_ranks_results() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(tmp.path(), "falling.yaml", FALLING);
    let one = run_split(&case, tmp.path(), 1, &[]);
    for n in [2, 3] {
        let many = run_split(&case, tmp.path(), n, &[]);
        assert_moves_of_one_rank(&one, &many, n);
        let steps = |d: &Path| summary(d)["stages"]["ballistic_motion"]["particle_steps"].clone();
        assert_eq!(steps(&one), steps(&many), "{n} ranks: particle-steps");
    }
    // the split is made again once a tenth more than the mean sits on one rank
    let out = tmp.path().join("logged");
    let o = bin()
        .env("MPSCAST_LOG", "info")
        .args(["run", &case, "--out", out.to_str().unwrap(), "--split", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("rows split over the ranks again"),
        "no new split logged: {}",
        stderr(&o)
    );
}

/// A run on 2 ranks stopped at step 30 writes its checkpoint as a manifest and a
/// piece a rank (each rank's rows), with the split; resumed on 2 ranks it ends with
/// the same bits as the run that went through; resumed on 3 ranks (split anew) or
/// in one process, within 1e-9 K.
#[test]
fn a_split_run_resumes_to_the_same_bits_on_as_many_ranks() {
    use mpscast_pipeline::checkpoint;
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(tmp.path(), "falling.yaml", FALLING);
    let whole = run_split(&case, &tmp.path().join("whole"), 2, &[]);
    for n in ["2", "3", "1"] {
        let part = run_split(&case, &tmp.path().join(n), 2, &["time.max_steps=30"]);
        let ck = newest_checkpoint(&part);
        let m = checkpoint::read_manifest(&ck)
            .unwrap()
            .unwrap_or_else(|| panic!("{} is no manifest", ck.display()));
        assert_eq!(m.pieces.len(), 2, "a piece a rank");
        let rows: Vec<usize> = (0..2)
            .map(|k| checkpoint::read_piece(&ck, &m, k).unwrap().len())
            .collect();
        assert!(rows.iter().all(|&r| r > 0), "each rank's rows: {rows:?}");
        let whole_ck = checkpoint::read(&ck).unwrap();
        assert_eq!(whole_ck.table.len(), rows.iter().sum::<usize>());
        assert!(
            whole_ck.table.id.windows(2).all(|w| w[0] < w[1]),
            "the pieces read back in id order"
        );
        assert_eq!(
            mpscast_stages::decompose::split::saved_split(&ck).map(|s| s.regions.len()),
            Some(2),
            "the split is in the manifest"
        );
        // the checkpoints before it, with their pieces, are kept as for one rank
        let pieces = std::fs::read_dir(ck.parent().unwrap())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_str().unwrap().contains(".ckpt.rank"))
            .count();
        assert_eq!(pieces, 2 * checkpoint::list(ck.parent().unwrap()).len());
        run_ok(&[
            "resume",
            ck.to_str().unwrap(),
            "--split",
            n,
            "--set",
            "time.max_steps=100000",
        ]);
        if n == "2" {
            assert_last_frames_identical(&whole.join("result.nc"), &part.join("result.nc"));
        } else {
            let dt = largest_difference(&whole, &part, "temperature");
            assert!(
                dt < 1e-9,
                "resumed on {n} ranks: temperature differs by {dt:e} K"
            );
            assert_eq!(largest_difference(&whole, &part, "position"), 0.0);
        }
    }
}

/// Conduction through a 1:2 spacing jump on 3 ranks, the first rank's piece all of
/// the fine spacing: stopped at step 10 and resumed on 3 ranks (each its own piece),
/// it ends with the same bits as the run that went through. The ghosts keep the width
/// the split was made with (from the coarse spacing), kept in the manifest.
#[test]
fn a_split_run_of_two_spacings_resumes_to_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let case = repo()
        .join("configs/validation/conduction_jump.yaml")
        .display()
        .to_string();
    let whole = run_split(&case, &tmp.path().join("whole"), 3, &["time.end=3"]);
    let part = run_split(&case, tmp.path(), 3, &["time.end=3", "time.max_steps=10"]);
    let ck = newest_checkpoint(&part);
    let m = mpscast_pipeline::checkpoint::read_manifest(&ck)
        .unwrap()
        .unwrap();
    let first = mpscast_pipeline::checkpoint::read_piece(&ck, &m, 0).unwrap();
    assert!(
        first.r0.iter().all(|&r| r == 0.0005),
        "rank 0 holds the fine rows alone"
    );
    let saved = mpscast_stages::decompose::split::saved_split(&ck).unwrap();
    assert!(
        saved.width > 2.0 * 0.001,
        "the width is the coarse spacing's: {}",
        saved.width
    );
    run_ok(&[
        "resume",
        ck.to_str().unwrap(),
        "--split",
        "3",
        "--set",
        "time.max_steps=100000",
    ]);
    assert_last_frames_identical(&whole.join("result.nc"), &part.join("result.nc"));
}

/// A run over 2 ranks stopped by `time.max_steps` says how to go on over 2 ranks. Its
/// checkpoint with a piece gone, or damaged, is refused when resumed (on 2 ranks or
/// in one process) with an error that names the piece, and the run's result is left
/// as it was.
#[test]
fn a_missing_or_damaged_piece_is_refused_and_the_result_kept() {
    use mpscast_pipeline::checkpoint::piece_path;
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(tmp.path(), "falling.yaml", FALLING);
    let part = tmp.path().join("r2");
    let o = bin()
        .args([
            "run",
            &case,
            "--out",
            part.to_str().unwrap(),
            "--split",
            "2",
        ])
        .args(["--set", "time.max_steps=30"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let ck = newest_checkpoint(&part);
    // the way on is over as many ranks
    let again = format!("to go on: mpscast resume {} --split 2 --set", ck.display());
    assert!(stderr(&o).contains(&again), "{}", stderr(&o));
    let result = std::fs::read(part.join("result.nc")).unwrap();
    let piece = piece_path(&ck, 1);
    let good = std::fs::read(&piece).unwrap();
    let mut damaged = good.clone();
    let mid = damaged.len() / 2;
    damaged[mid] ^= 0x10;
    for (what, bytes) in [("missing", None), ("damaged", Some(damaged))] {
        match &bytes {
            None => std::fs::remove_file(&piece).unwrap(),
            Some(b) => std::fs::write(&piece, b).unwrap(),
        }
        for split in ["2", "1"] {
            let o = bin()
                .args(["resume", ck.to_str().unwrap(), "--split", split])
                .output()
                .unwrap();
            assert!(
                !o.status.success(),
                "{what} piece, --split {split}: resumed"
            );
            let e = stderr(&o);
            assert!(
                e.contains(&format!("{}", piece.display())) && e.contains("piece 1"),
                "{what} piece, --split {split}: {e}"
            );
            assert_eq!(
                std::fs::read(part.join("result.nc")).unwrap(),
                result,
                "{what} piece: the result changed"
            );
        }
    }
    std::fs::write(&piece, &good).unwrap();
    run_ok(&["resume", ck.to_str().unwrap(), "--split", "2"]);
}

/// The block falls out of the domain's bottom (y = −0.05 m) at 0.119 s: on 2 ranks
/// the run stops at the step one rank stops, with the same diagnosis (the same
/// particles) as on one rank, and leaves a checkpoint of its last good step that
/// resumes.
#[test]
fn a_particle_leaving_one_ranks_box_stops_every_rank_with_its_diagnosis() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(tmp.path(), "falling.yaml", FALLING);
    let mut messages = vec![];
    for n in ["1", "2"] {
        let out = tmp.path().join(format!("r{n}"));
        let o = bin()
            .args(["run", &case, "--out", out.to_str().unwrap(), "--split", n])
            .args(["--set", "time.end=0.2"])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{n} ranks: the run should fail");
        let e = stderr(&o);
        let line = e
            .lines()
            .find(|l| l.contains("left the domain"))
            .unwrap_or_else(|| panic!("{n} ranks: no diagnosis in {e}"))
            .to_string();
        messages.push(line);
        let ck = newest_checkpoint(&out);
        assert!(
            times(&out.join("result.nc")).last().unwrap() < &0.12,
            "{n} ranks: frames past the failure"
        );
        let o = bin()
            .args(["checkpoint", "info", ck.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{n} ranks: the checkpoint reads: {}",
            stderr(&o)
        );
        // it is the last good step: resumed on one rank, the next step fails the same way
        let o = bin()
            .args(["resume", ck.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(
            stderr(&o).lines().any(|l| l == messages.last().unwrap()),
            "{n} ranks: resumed from {}: {}",
            ck.display(),
            stderr(&o)
        );
    }
    assert_eq!(
        messages[0], messages[1],
        "the same diagnosis on 1 and 2 ranks"
    );
}

/// The hydrostatic column (creep flow) over 2 and 3 ranks for 0.5 s: positions within
/// 1e-9 m of one rank's (1e-7 r0; the solves stop at 1e-8 of ‖b‖ from other
/// preconditioners: each rank's own block), pressures within 1e-6 of ρgH.
#[test]
fn the_hydrostatic_column_over_two_and_three_ranks_keeps_one_ranks_column() {
    let tmp = tempfile::tempdir().unwrap();
    let case = repo()
        .join("configs/validation/hydrostatic_2d.yaml")
        .display()
        .to_string();
    let set = ["time.end=0.5"];
    let one = run_split(&case, tmp.path(), 1, &set);
    for n in [2, 3] {
        let many = run_split(&case, tmp.path(), n, &set);
        let dx = largest_difference(&one, &many, "position");
        assert!(dx < 1e-9, "{n} ranks: positions differ by {dx:e} m");
        // ρ g H = 1000 × 9.81 × 0.5
        let dp = largest_difference(&one, &many, "pressure");
        assert!(
            dp < 1e-6 * 4905.0,
            "{n} ranks: pressures differ by {dp:e} Pa"
        );
    }
}

/// The dam break (Martin & Moyce) over 2 ranks, held to its validation's bounds:
/// the clock offset no larger than the reference MPS code's 0.267 and the front
/// within 3 % after it. The splash amplifies a difference at the solver's tolerance
/// (1e-11 m at 0.02 s, 1e-3 m by 0.06 s; as much with a 2-block preconditioner on
/// one rank), so the comparison is with the experiment, not one rank's bits.
#[test]
fn the_dam_break_over_two_ranks_keeps_its_front() {
    let tmp = tempfile::tempdir().unwrap();
    let case = repo()
        .join("configs/validation/dam_break_2d.yaml")
        .display()
        .to_string();
    let many = run_split(&case, tmp.path(), 2, &[]);
    let p = &summary(&many)["stages"]["probe_surge_front"];
    let off = p["clock_offset"]["offset_T"].as_f64().unwrap();
    let e = p["clock_offset"]["max_error_relative"].as_f64().unwrap();
    assert!(p["points_compared"].as_u64().unwrap() >= 12);
    assert!(off <= 0.267, "2 ranks: clock offset {off}");
    assert!(e < 0.03, "2 ranks: front error {e} after ΔT = {off}");
}

/// A pour falling freely: `fill_inflow` runs on each rank's own rows (the first rank
/// gives the new particles their ids, every rank drives the nozzle particles it
/// holds), and the rows it moves out of their box go to their new rank;
/// `ballistic_motion` runs over the ranks. On 2 and 3 ranks the result is one
/// rank's, bit for bit, and as many particles are poured.
#[test]
fn a_pour_over_ranks_keeps_one_ranks_bits() {
    const POUR: &str = r#"
name: a pour falling freely
dimension: 2
r0: 0.002
materials:
  aluminium: {density: 2500, conductivity: 100, specific_heat: 1100, latent_heat: 397000, solidus: 933.47, liquidus: 933.47}
regions:
  - {material: aluminium, kind: solid, temperature: 300, shape: {box: {min: [0.1, 0.0], max: [0.104, 0.004]}}}
domain: {min: [-0.1, -1.0], max: [0.2, 0.3]}
gravity: [0, -9.81]
time: {end: 0.2, dt_max: 0.001}
stages:
  - fill_inflow: {material: aluminium, centre: [0.0, 0.2], normal: [0.0, -1.0], patch: {disk: {area: 0.02}}, velocity: 0.2, temperature: 973.15, end: 0.2}
  - ballistic_motion: {}
output: {every: 0.05}
"#;
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(tmp.path(), "pour.yaml", POUR);
    let one = run_split(&case, tmp.path(), 1, &[]);
    let poured = |d: &Path| summary(d)["stages"]["fill_inflow"]["particles_emitted"].clone();
    assert!(poured(&one).as_u64().unwrap() > 50, "{}", poured(&one));
    for n in [2, 3] {
        let many = run_split(&case, tmp.path(), n, &[]);
        assert_last_frames_identical(&one.join("result.nc"), &many.join("result.nc"));
        assert_eq!(poured(&one), poured(&many), "{n} ranks");
    }
}

/// A tin block falls through air, on 1, 2 and 3 ranks: the air (`air_coupling` on
/// each rank's own rows, the blocked sites and the air's sites taken over every
/// rank) fills the space the block leaves, level by level, and the air pushed out
/// under it leaves through the full top. Every air decision is one rank's: the same sites, moves,
/// removals, positions the same bits; temperatures within 1e-9 K (the conduction's
/// sums go in another order), the heat's energy balance one rank's to 1e-12.
#[test]
fn air_over_ranks_makes_one_ranks_moves() {
    const AIR: &str = r#"
name: a tin block falling through air
dimension: 2
r0: 0.001
materials:
  tin: {density: 7157, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  air: {density: 1.2, conductivity: 0.026, specific_heat: 1005}
regions:
  - {material: tin, kind: liquid, temperature: 700, shape: {box: {min: [0.004, 0.02], max: [0.012, 0.03]}}}
  - {material: air, kind: air, temperature: 300, shape: {box: {min: [0, 0], max: [0.016, 0.02]}}}
  - {material: air, kind: air, temperature: 300, shape: {box: {min: [0, 0.02], max: [0.004, 0.03]}}}
  - {material: air, kind: air, temperature: 300, shape: {box: {min: [0.012, 0.02], max: [0.016, 0.03]}}}
  - {material: air, kind: air, temperature: 300, shape: {box: {min: [0, 0.03], max: [0.016, 0.04]}}}
domain: {min: [0, -0.02], max: [0.016, 0.04]}
gravity: [0, -4.0]
time: {end: 0.1, dt_max: 0.002}
stages:
  - ballistic_motion: {}
  - air_coupling: {material: air, temperature: 300, region: {min: [0, 0], max: [0.016, 0.04]}}
  - thermal_step: {}
output: {every: 0.02}
"#;
    let tmp = tempfile::tempdir().unwrap();
    let case = case_file(tmp.path(), "air.yaml", AIR);
    let one = run_split(&case, tmp.path(), 1, &[]);
    let air = |d: &Path| summary(d)["stages"]["air_coupling"].clone();
    let a = air(&one);
    assert!(a["moves"].as_u64().unwrap() > 100, "the air moves: {a}");
    assert!(
        a["vented"].as_u64().unwrap() + a["removed"].as_u64().unwrap() > 0,
        "{a}"
    );
    for n in [2, 3] {
        let many = run_split(&case, tmp.path(), n, &[]);
        let b = air(&many);
        for k in ["moves", "vented", "removed", "seeded", "seeds_skipped"] {
            assert_eq!(a[k], b[k], "{n} ranks: air {k}");
        }
        assert_moves_of_one_rank(&one, &many, n);
        // the heat's balance holds the air's removed energy too: one rank's, to
        // round-off
        let balance = |d: &Path| {
            summary(d)["stages"]["thermal_step"]["energy_balance_relative"]
                .as_f64()
                .unwrap()
        };
        let (e1, en) = (balance(&one), balance(&many));
        assert!(
            (e1 - en).abs() < 1e-12,
            "{n} ranks: energy balance {en} vs {e1}"
        );
    }
}

/// A probe ahead of a stage that writes is refused before anything is written,
/// naming it: over ranks it would read the step's end, not the middle.
#[test]
fn a_probe_ahead_of_a_stage_that_writes_is_refused_over_ranks() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let o = bin()
        .current_dir(repo())
        .args(["run", "configs/validation/conduction_1d.yaml", "--out"])
        .arg(&out)
        .args(["--split", "2"])
        .args(["--set", "stages=[{probe_erfc: {material: slab, wall: -0.00025, wall_temperature: 400, initial_temperature: 300, lateral: [[0.009, 0.011]], at: [1.0]}}, {thermal_step: {held: [wall]}}]"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("probe `probe_erfc` (stages[0]) comes before a stage that writes"),
        "{e}"
    );
    assert!(!out.exists(), "nothing is written");
}
