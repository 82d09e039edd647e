//! Building scenes from YAML and stepping them without files.
#![allow(dead_code)]

use mpscast_pipeline::config::load_str;
use mpscast_pipeline::{RunSetup, RunState};

pub fn setup(yaml: &str) -> (RunSetup, RunState) {
    let case = load_str(yaml, "test", &[]).unwrap_or_else(|e| panic!("{e}"));
    let (setup, table) =
        RunSetup::prepare(case, &mpscast_stages::registry()).unwrap_or_else(|e| panic!("{e}"));
    let state = setup.initial_state(table);
    (setup, state)
}

/// Advances `n` steps (or to the end time), with a fresh workspace (the stages'
/// results do not depend on their scratch).
pub fn advance(setup: &RunSetup, s: &mut RunState, n: usize) {
    let mut next = setup.initial_state(mpscast_pipeline::ParticleTable::new(s.table.dim));
    let mut ws = setup.workspace();
    for _ in 0..n {
        if s.time >= setup.case.config.time.end * (1.0 - 1e-12) {
            break;
        }
        setup
            .step(s, &mut next, &mut ws)
            .unwrap_or_else(|e| panic!("{e}"));
        std::mem::swap(s, &mut next);
    }
}

/// Index of the stage named `name`.
pub fn stage(setup: &RunSetup, name: &str) -> usize {
    setup
        .stages
        .iter()
        .position(|s| s.name() == name)
        .expect("stage")
}

pub fn figures(setup: &RunSetup, s: &RunState, name: &str) -> mpscast_pipeline::stage::Figures {
    let i = stage(setup, name);
    setup.stages[i].figures(&s.stage_states[i], setup.workspace().scratch(i))
}
