//! The golden checkpoints of `checkpoints/` hold the checkpoint format to its promise:
//! a checkpoint written by this version resumes to the same bits, one written by an
//! earlier format resumes through its migration, and one whose stage state has
//! another layout is refused, naming the stage.

use std::path::Path;

use mpscast_pipeline::config::load_str;
use mpscast_pipeline::driver::restore;
use mpscast_pipeline::stage::{factory, Figures};
use mpscast_pipeline::{
    Field, Kind, ParticleTable, RunSetup, Runner, Stage, StageError, StageRegistry, StepContext,
};

mod common;

fn golden() -> serde_json::Value {
    let p = common::repo().join("checkpoints/golden.json");
    serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap()
}

/// The digest (hex) of a checkpoint's state after `steps` more steps, in memory.
fn resumed(path: &Path, steps: u64) -> String {
    let (setup, state, _) = restore(path, &[], &mpscast_stages::registry()).unwrap_or_else(|e| {
        panic!(
            "{e}\n(if the change was deliberate, write the golden checkpoints anew with `cargo run --release -- checkpoint regenerate` and say why in the commit)"
        )
    });
    let end = setup
        .advance(state, steps)
        .unwrap_or_else(|e| panic!("{e}"));
    format!("{:016x}", end.table.digest())
}

/// Reference: the digest `mpscast checkpoint regenerate` recorded for each golden
/// checkpoint (default case at step 200, the Sn section mid-freeze at step 8000, the
/// fast Al section mid-pour at step 6000), resumed for its `resume_steps`: equal to
/// the bit. It fails on any change of a stage's state layout (refused, naming the
/// stage) or of the physics (another digest) until the files are regenerated.
#[test]
fn golden_checkpoints_resume_to_their_digests() {
    for e in golden()["golden"].as_array().unwrap() {
        let name = e["name"].as_str().unwrap();
        let path = common::repo().join(format!("checkpoints/{name}.ckpt"));
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(
            size < 400_000,
            "{name}: {size} bytes, more than a few hundred kB"
        );
        let got = resumed(&path, e["resume_steps"].as_u64().unwrap());
        assert_eq!(
            got,
            e["digest"].as_str().unwrap(),
            "{name}: resuming the golden checkpoint gives another state (regenerate on purpose: `cargo run --release -- checkpoint regenerate`)"
        );
    }
}

/// A checkpoint of format 1, written by 84cd33e before the layouts were recorded and
/// while the flow step's state still held its wall seconds, is migrated (the flow
/// state's timings dropped, the other stages' states as they were), and one of format
/// 2, written by 69def83 before the count of removed particles, is migrated (none
/// removed). Each reads to the table it was written with (`state_digest`, fixed with
/// the file) and resumes to the digest `regenerate` recorded with today's physics;
/// the two hold the same state, so they resume to the same bits.
#[test]
fn older_format_checkpoints_resume_through_their_migrations() {
    let g = golden();
    let mut reached = std::collections::BTreeMap::new();
    for m in g["migrations"].as_array().unwrap() {
        let same = m["same_as"].as_str().unwrap();
        let e = g["golden"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"] == same)
            .unwrap();
        let path = common::repo()
            .join("checkpoints")
            .join(m["file"].as_str().unwrap());
        let snap = mpscast_pipeline::checkpoint::read(&path).unwrap();
        assert_eq!(snap.format_version as u64, m["format"].as_u64().unwrap());
        assert_eq!(snap.removed, Default::default());
        let (_, state, _) = restore(&path, &[], &mpscast_stages::registry()).unwrap();
        let read = format!("{:016x}", state.table.digest());
        let want = m["state_digest"].as_str().unwrap();
        assert_eq!(read, want, "{}: the table as read", m["file"]);
        let got = resumed(&path, e["resume_steps"].as_u64().unwrap());
        assert_eq!(got, m["digest"].as_str().unwrap(), "{}", m["file"]);
        let first = reached
            .entry(want.to_string())
            .or_insert_with(|| got.clone());
        assert_eq!(
            *first, got,
            "{}: the same state resumes to another",
            m["file"]
        );
    }
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct CountA {
    steps: u64,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct CountB {
    steps: u64,
    extra: u64,
}

/// A stage that counts its steps, with its state `S`.
struct Counter<S>(std::marker::PhantomData<S>);

trait Count:
    Clone
    + std::fmt::Debug
    + Default
    + serde::Serialize
    + serde::de::DeserializeOwned
    + Send
    + Sync
    + 'static
{
    fn bump(&mut self);
}
impl Count for CountA {
    fn bump(&mut self) {
        self.steps += 1;
    }
}
impl Count for CountB {
    fn bump(&mut self) {
        self.steps += 1;
    }
}

impl<S> Stage for Counter<S>
where
    S: Count,
{
    type State = S;
    type Scratch = ();
    fn name(&self) -> &'static str {
        "counter"
    }
    fn reads(&self) -> &'static [Field] {
        &[]
    }
    fn writes(&self) -> &'static [Field] {
        &[]
    }
    fn apply(
        &self,
        _t: &mut ParticleTable,
        s: &mut S,
        _sc: &mut (),
        _c: &StepContext,
    ) -> Result<(), StageError> {
        s.bump();
        Ok(())
    }
    fn figures(&self, _s: &S, _sc: &()) -> Figures {
        Figures::new()
    }
}

fn registry<S>() -> StageRegistry
where
    S: Count,
{
    let mut r = StageRegistry::new();
    r.register(
        "counter",
        factory(|_: serde_json::Value, _| Ok(Counter::<S>(Default::default()))),
    );
    r
}

/// Reference: a checkpoint written while a stage's state had one layout (one field),
/// read by a build whose state has another (a field added): refused before anything
/// runs, with the stage's name and both layouts in the message.
#[test]
fn a_changed_state_layout_is_refused_naming_the_stage() {
    let yaml = r#"
dimension: 2
r0: 0.01
materials:
  m: {density: 1000, conductivity: 1, specific_heat: 1000}
regions:
  - {material: m, kind: mold, temperature: 300, shape: {box: {min: [0, 0], max: [0.02, 0.02]}}}
time: {end: 1, dt_max: 0.1, max_steps: 3}
output: {every: 1}
stages:
  - counter: {}
"#;
    let tmp = tempfile::tempdir().unwrap();
    let case = load_str(yaml, "counter.yaml", &[]).unwrap();
    let (setup, table) = RunSetup::prepare(case, &registry::<CountA>()).unwrap();
    let mut runner = Runner::start(setup, table, tmp.path(), true).unwrap();
    let s = runner
        .run(&std::sync::atomic::AtomicBool::new(false), &mut |_| {})
        .unwrap();
    let ckpt = s.last_checkpoint.unwrap();
    assert!(restore(&ckpt, &[], &registry::<CountA>()).is_ok());
    let e = restore(&ckpt, &[], &registry::<CountB>())
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("state of stage `counter`"), "{e}");
    assert!(e.contains("written with state layout"), "{e}");
}

/// `mpscast checkpoint info` on the format-1, the format-2 and a format-3 golden
/// checkpoint: its
/// format, step, time, particle count, stages with their state sizes and layouts, and
/// that this build can resume it.
#[test]
fn checkpoint_info_says_what_a_checkpoint_holds() {
    let v1 = common::repo().join("checkpoints/v1/sn_bridging_2d.ckpt");
    let o = common::run_ok(&["checkpoint", "info", v1.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    for s in [
        "format 1 (this build writes 3)",
        "case Sn cylinder in sand, bridging (2-D section)",
        "step 8000, t = 160.00000000000804 s, 1234 particles (capacity 2044)",
        "flow_step                  62 B  (format 1)",
        "this build can resume it",
    ] {
        assert!(out.contains(s), "`{s}` missing in\n{out}");
    }
    let v2 = common::repo().join("checkpoints/v2/sn_bridging_2d.ckpt");
    let o = common::run_ok(&["checkpoint", "info", v2.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("format 2 (this build writes 3)"), "{out}");
    assert!(out.contains("this build can resume it"), "{out}");
    let v3 = common::repo().join("checkpoints/al_pour_fast_2d.ckpt");
    let o = common::run_ok(&["checkpoint", "info", v3.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("format 3 (this build writes 3)"), "{out}");
    assert!(out.contains("fill_inflow"), "{out}");
    assert!(out.contains("this build can resume it"), "{out}");
}

/// The thermal step and the shrinkage stage of a step use one neighbour grid, binned
/// once (the air stage, whose cells are smaller, and the flow step, before the
/// particles move, bin their own). Reference: the same bits as each stage binning
/// its own grid, over 500 steps of the Sn section mid-freeze (the golden checkpoint
/// of step 8000) in which particles freeze, so the shrinkage stage's gradient reads
/// the shared grid; and exactly one shared grid per step.
#[test]
fn the_shared_neighbour_grid_changes_no_bits() {
    let path = common::repo().join("checkpoints/sn_bridging_2d.ckpt");
    // a Laplacian radius above the number-density one, so the shared grid's cells
    // (binned by the thermal step) are wider than the shrinkage stage's own would be
    let wider = mpscast_pipeline::config::parse_override("kernel.re_laplacian=3.1").unwrap();
    let (setup, start, _) = restore(&path, &[wider], &mpscast_stages::registry()).unwrap();
    let steps = 500;
    let run = |share: bool| {
        let mut ws = setup.workspace();
        ws.share_neighbours(share);
        let mut s = mpscast_pipeline::RunState {
            step: start.step,
            time: start.time,
            table: start.table.clone(),
            stage_states: setup
                .stages
                .iter()
                .zip(&start.stage_states)
                .map(|(st, ss)| st.clone_state(ss))
                .collect(),
            removed: start.removed,
        };
        let mut next = mpscast_pipeline::RunState {
            step: 0,
            time: 0.0,
            table: ParticleTable::new(s.table.dim),
            stage_states: vec![],
            removed: Default::default(),
        };
        for _ in 0..steps {
            setup.step(&s, &mut next, &mut ws).unwrap();
            std::mem::swap(&mut s, &mut next);
        }
        (s.table, ws.shared_builds())
    };
    let (shared, builds) = run(true);
    let (own, none) = run(false);
    let solid = |t: &ParticleTable| t.kind.iter().filter(|k| **k == Kind::Solid).count();
    assert!(
        solid(&shared) > solid(&start.table),
        "no particle froze in the steps compared"
    );
    assert_eq!(shared.digest(), own.digest());
    let bits =
        |t: &ParticleTable| -> Vec<u64> { t.freeze_gradient.iter().map(|g| g.to_bits()).collect() };
    assert_eq!(bits(&shared), bits(&own), "the freezing gradients differ");
    assert_eq!((builds, none), (steps, 0));
}
