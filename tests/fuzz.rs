//! Fuzzing by mutation, inside `cargo test` on a bounded number of cases: the case
//! parser with the chain check, the checkpoint reader with the resumed step, and the
//! result reader with `report` and `render`, each fed mutations of shipped cases, the
//! golden checkpoints and the result in `tests/corpus/`. Reference: none of them panics or
//! aborts on any input; they return an error or a result. A failing case is printed
//! by proptest with the mutation that made it.

use std::path::PathBuf;

use mpscast_pipeline::budget::Limits;
use mpscast_pipeline::config::load_str;
use mpscast_pipeline::RunSetup;
use proptest::prelude::*;

mod common;

fn corpus(dir: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(common::repo().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// The cases the case parser's mutations start from: the shipped cases of each kind
/// of chain (conduction only, flow with heat, shrinkage and air, a pour, flow alone).
const CASES: &[&str] = &[
    "configs/default.yaml",
    "configs/sn_bridging_2d.yaml",
    "configs/al_pour_fast_2d.yaml",
    "configs/validation/dam_break_2d.yaml",
];

/// Small limits: a mutation that makes a case large is refused, not built.
const LIMITS: Limits = Limits {
    max_particles: 40_000,
    max_memory: 1 << 30,
    max_output: u64::MAX,
};

/// Values that break the unwary: zero, signs, extremes, non-numbers.
const NASTY: &[&str] = &[
    "0",
    "-1",
    "1e300",
    "-1e300",
    "1e-300",
    ".nan",
    ".inf",
    "-.inf",
    "2.5e9",
    "[]",
    "{}",
    "~",
    "\"x\"",
    "[1e9, 1e9, 1e9]",
    "-0.0",
];

/// One edit of a text, line by line: delete, duplicate, swap with another line, or
/// put a nasty value in place of a number.
#[derive(Clone, Debug)]
enum Edit {
    Delete(usize),
    Duplicate(usize),
    Swap(usize, usize),
    Number(usize, usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        any::<usize>().prop_map(Edit::Duplicate),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::Swap(a, b)),
        (any::<usize>(), any::<usize>(), 0..NASTY.len())
            .prop_map(|(l, k, v)| Edit::Number(l, k, v)),
    ]
}

fn mutate(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for e in edits {
        if lines.is_empty() {
            break;
        }
        let n = lines.len();
        match *e {
            Edit::Delete(i) => {
                lines.remove(i % n);
            }
            Edit::Duplicate(i) => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Edit::Swap(a, b) => lines.swap(a % n, b % n),
            Edit::Number(i, k, v) => {
                let line = &lines[i % n];
                // the numbers of the line, as byte ranges
                let mut spans = vec![];
                let b = line.as_bytes();
                let mut s = 0;
                while s < b.len() {
                    if b[s].is_ascii_digit() && (s == 0 || !b[s - 1].is_ascii_alphabetic()) {
                        let mut e = s;
                        while e < b.len() && (b[e].is_ascii_digit() || b".e-+".contains(&b[e])) {
                            e += 1;
                        }
                        spans.push((s, e));
                        s = e;
                    } else {
                        s += 1;
                    }
                }
                if !spans.is_empty() {
                    let (s, e) = spans[k % spans.len()];
                    lines[i % n] = format!("{}{}{}", &line[..s], NASTY[v], &line[e..]);
                }
            }
        }
    }
    lines.join("\n")
}

/// Loads, checks and, for small scenes, steps a case: any outcome but a panic.
fn try_case(text: &str) {
    if let Ok(dir) = std::env::var("MPSCAST_FUZZ_LAST") {
        // the input under test, for finding one that hangs
        std::fs::write(std::path::Path::new(&dir).join("last.yaml"), text).unwrap();
    }
    let registry = mpscast_stages::registry();
    let Ok(case) = load_str(text, "fuzz.yaml", &[]) else {
        return;
    };
    let Ok((setup, table)) = RunSetup::prepare_within(case, &registry, &LIMITS) else {
        return;
    };
    if table.len() <= 5_000 {
        let state = setup.initial_state(table);
        let _ = setup.advance(state, 2);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        // `MPSCAST_FUZZ_CASES=5000 cargo test --test fuzz` fuzzes longer
        cases: std::env::var("MPSCAST_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn the_case_parser_takes_any_mutation(
        which in 0usize..4,
        edits in prop::collection::vec(edit(), 1..6),
    ) {
        let text = std::fs::read_to_string(common::repo().join(CASES[which % CASES.len()])).unwrap();
        try_case(&mutate(&text, &edits));
    }

    #[test]
    fn the_checkpoint_reader_takes_any_mutation(
        which in 0usize..3,
        flips in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
        cut in prop::option::of(any::<usize>()),
    ) {
        try_checkpoint(which, &flips, cut);
    }

    #[test]
    fn the_result_reader_takes_any_mutation(
        values in prop::collection::vec((0usize..8, any::<usize>(), 0usize..6), 1..6),
        case_edits in prop::collection::vec(edit(), 0..3),
    ) {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("r.nc");
        std::fs::copy(common::repo().join("tests/corpus/result/default_20_steps.nc"), &p).unwrap();
        {
            let mut f = netcdf::append(&p).unwrap();
            let names = ["position", "r0", "temperature", "solid_fraction", "time", "mass", "freezing_time", "density"];
            let nasty = [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300, -1e-300];
            for (v, at, x) in &values {
                let mut var = f.variable_mut(names[*v]).unwrap();
                let n = var.len();
                let dims: Vec<usize> = var.dimensions().iter().map(|d| d.len()).collect();
                let mut idx = vec![0usize; dims.len()];
                let mut rest = at % n;
                for a in (0..dims.len()).rev() {
                    idx[a] = rest % dims[a];
                    rest /= dims[a];
                }
                var.put_value(nasty[*x], idx.as_slice()).unwrap();
            }
            if !case_edits.is_empty() {
                let text = std::fs::read_to_string(common::repo().join("configs/default.yaml")).unwrap();
                f.add_attribute("config_yaml", mutate(&text, &case_edits).as_str()).unwrap();
            }
            f.close().unwrap();
        }
        if let Ok(file) = mpscast_post::result::ResultFile::open(&p) {
            let _ = mpscast_post::report::analyse(&file, &Default::default());
            let opt = mpscast_post::render::FigureOptions {
                quantity: mpscast_post::render::Quantity::Temperature,
                width: 64,
                height: 64,
                range: None,
                whole: false,
                voids: vec![],
                world: None,
            };
            let frames: Vec<usize> = (0..file.times.len().min(4)).collect();
            let _ = mpscast_post::render::figure(&file, &frames, &opt);
            if let Ok(last) = file.frame(file.times.len() - 1) {
                let _ = mpscast_post::render::mesh::casting_surface(&last, file.config.r0, 0.25);
            }
        }
    }
}

/// Restores a golden checkpoint whose payload has the bytes at `flips` changed (and is
/// cut at `cut`), with its length and checksum made right again so that the decoder,
/// not the checksum, meets the damage; steps it when it restores.
fn try_checkpoint(which: usize, flips: &[(usize, u8)], cut: Option<usize>) {
    let golden: Vec<PathBuf> = corpus("checkpoints")
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "ckpt"))
        .collect();
    let bytes = std::fs::read(&golden[which % golden.len()]).unwrap();
    // mutate the payload and make its length and checksum right again, so
    // that the decoder, not the checksum, meets the damage
    let mut payload = bytes[32..].to_vec();
    for (at, x) in flips {
        let n = payload.len();
        payload[at % n] ^= x | 1;
    }
    if let Some(c) = cut {
        payload.truncate(c % payload.len());
    }
    let mut forged = bytes[..20].to_vec();
    forged.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    forged.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    forged.extend_from_slice(&payload);
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("f.ckpt");
    std::fs::write(&p, &forged).unwrap();
    if let Ok((setup, state, _)) =
        mpscast_pipeline::driver::restore(&p, &[], &mpscast_stages::registry())
    {
        if state.table.len() <= 5_000 {
            let _ = setup.advance(state, 2);
        }
    }
}

/// Inputs the fuzzer found, kept: the checkpoint whose flow state made the pressure
/// solve end with a residual far above its tolerance (a panic in a debug assertion),
/// and a material index out of range.
#[test]
fn the_fuzzers_findings_stay_fixed() {
    try_checkpoint(2, &[(5156906938368630017, 2)], None);
    try_checkpoint(0, &[(12636550728131692135, 64)], None);
    // a table whose material index is beyond the case's materials (the thermal step
    // indexed out of bounds): refused when restored
    let golden = common::repo().join("checkpoints/default.ckpt");
    let mut snap = mpscast_pipeline::checkpoint::read(&golden).unwrap();
    snap.table.material[0] = 44;
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("m.ckpt");
    std::fs::write(&p, mpscast_pipeline::checkpoint::encode(&snap)).unwrap();
    let e = mpscast_pipeline::driver::restore(&p, &[], &mpscast_stages::registry())
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("has material 44 of 2"), "{e}");
}
