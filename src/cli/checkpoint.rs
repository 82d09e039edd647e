//! `mpscast checkpoint info CKPT` (what a checkpoint holds, the pieces of a run over
//! ranks', and whether this build can resume it) and `mpscast checkpoint regenerate` (the golden checkpoints of
//! `checkpoints/`, written anew on purpose after a change of a state's layout or of
//! the physics).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::{bail, Context, Result};
use mpscast_pipeline::checkpoint::{self, snapshot_layout, FORMAT_VERSION};
use mpscast_pipeline::driver::restore;
use mpscast_pipeline::{RunSetup, Runner};
use serde::{Deserialize, Serialize};

use super::run::load_case;

pub fn info(path: &Path) -> Result<ExitCode> {
    let snap = checkpoint::read(path)?;
    println!("checkpoint {}", path.display());
    println!(
        "format {} (this build writes {FORMAT_VERSION}); run layout {:016x}",
        snap.format_version,
        snapshot_layout()
    );
    let name = snap
        .config_text
        .lines()
        .find_map(|l| l.strip_prefix("name:"))
        .map(str::trim)
        .unwrap_or("(unnamed)");
    println!("case {name} ({}), run {}", snap.config_file, snap.run_id);
    println!(
        "step {}, t = {} s, {} particles (capacity {})",
        snap.step,
        snap.time,
        snap.table.len(),
        snap.capacity
    );
    if let Some(m) = checkpoint::read_manifest(path)? {
        let rows: Vec<String> = m.pieces.iter().map(|p| p.rows.to_string()).collect();
        println!(
            "written over {} ranks: {} pieces ({}.rank0 ...) of {} rows",
            m.pieces.len(),
            m.pieces.len(),
            path.display(),
            rows.join(", ")
        );
    }
    println!("stages (state bytes, layout written / this build's):");
    let registry = mpscast_stages::registry();
    let built = load_case_of(&snap).and_then(|c| {
        RunSetup::prepare(c, &registry)
            .map(|(s, _)| s)
            .map_err(anyhow::Error::from)
    });
    for (i, bytes) in snap.stage_states.iter().enumerate() {
        let written = snap.stage_layouts.get(i);
        let ours = built.as_ref().ok().and_then(|s| s.stages.get(i));
        println!(
            "  {:<20} {:>8} B  {} / {}",
            written
                .map(|w| w.0.as_str())
                .or(ours.map(|s| s.name()))
                .unwrap_or("?"),
            bytes.len(),
            written.map_or("(format 1)".into(), |w| format!("{:016x}", w.1)),
            ours.map_or("?".into(), |s| format!("{:016x}", s.layout())),
        );
    }
    match restore(path, &[], &registry) {
        Ok(_) => println!("this build can resume it"),
        Err(e) => println!("this build cannot resume it: {e}"),
    }
    Ok(ExitCode::SUCCESS)
}

fn load_case_of(snap: &checkpoint::Snapshot) -> Result<mpscast_pipeline::config::Case> {
    Ok(mpscast_pipeline::config::load_str(
        &snap.config_text,
        &snap.config_file,
        &snap.overrides,
    )?)
}

/// `checkpoints/golden.json`: the golden checkpoints and what resuming them gives.
#[derive(Serialize, Deserialize)]
pub struct Golden {
    pub about: String,
    pub golden: Vec<Entry>,
    /// Checkpoints of earlier formats, each read by this build's migration and
    /// resumed like the golden checkpoint it names.
    pub migrations: Vec<Migration>,
}

#[derive(Serialize, Deserialize)]
pub struct Entry {
    pub name: String,
    /// The case (repository path) and its overrides.
    pub case: String,
    pub set: Vec<String>,
    /// The checkpoint is the run's state after this many steps...
    pub steps: u64,
    /// ... and the digest (`ParticleTable::digest`, hex) is that of its state after
    /// resuming it for this many more.
    pub resume_steps: u64,
    pub digest: String,
}

#[derive(Serialize, Deserialize)]
pub struct Migration {
    pub file: String,
    /// The checkpoint format it was written in.
    pub format: u32,
    /// The golden entry whose case and step it holds (written by the version named in
    /// `written_by`); it is resumed for that entry's `resume_steps`.
    pub same_as: String,
    pub written_by: String,
    /// `ParticleTable::digest` (hex) of its table as this build reads it: the file
    /// does not change, so neither may this. `regenerate` fills it in for a new
    /// entry (empty) and leaves it alone after.
    #[serde(default)]
    pub state_digest: String,
    /// The digest of its state after the `resume_steps`, recorded by `regenerate`
    /// with the physics of the day. Files that hold the same state (the same
    /// `state_digest`) must reach the same one.
    pub digest: String,
}

/// Writes every golden checkpoint of `dir` anew from its case and records its digest.
pub fn regenerate(dir: &Path) -> Result<ExitCode> {
    let list = dir.join("golden.json");
    let mut golden: Golden = serde_json::from_slice(
        &std::fs::read(&list).with_context(|| format!("cannot read {}", list.display()))?,
    )
    .with_context(|| format!("{} is not a golden-checkpoint list", list.display()))?;
    let registry = mpscast_stages::registry();
    for e in &mut golden.golden {
        let mut set = e.set.clone();
        set.push(format!("time.max_steps={}", e.steps));
        let case = load_case(Some(Path::new(&e.case)), &set)?;
        let (setup, table) = RunSetup::prepare(case, &registry)?;
        let tmp =
            std::env::temp_dir().join(format!("mpscast-golden-{}-{}", e.name, std::process::id()));
        let mut runner = Runner::start(setup, table, &tmp, true)?;
        let s = runner.run(&AtomicBool::new(false), &mut |_| {})?;
        if s.steps != e.steps {
            bail!(
                "{}: the run stopped after {} steps, not {}",
                e.name,
                s.steps,
                e.steps
            );
        }
        let from: PathBuf = s.last_checkpoint.context("the run left no checkpoint")?;
        let to = dir.join(format!("{}.ckpt", e.name));
        std::fs::copy(&from, &to).with_context(|| format!("cannot write {}", to.display()))?;
        let _ = std::fs::remove_dir_all(&tmp);
        e.digest = resumed_digest(&to, e.resume_steps)?;
        println!(
            "{}: {} ({} bytes), digest {}",
            e.name,
            to.display(),
            std::fs::metadata(&to)?.len(),
            e.digest
        );
    }
    for m in &mut golden.migrations {
        let e = golden
            .golden
            .iter()
            .find(|e| e.name == m.same_as)
            .with_context(|| format!("{}: no golden entry `{}`", m.file, m.same_as))?;
        let file = dir.join(&m.file);
        if m.state_digest.is_empty() {
            m.state_digest = resumed_digest(&file, 0)?;
        }
        m.digest = resumed_digest(&file, e.resume_steps)?;
        println!("{}: digest {}", m.file, m.digest);
    }
    let text = serde_json::to_string_pretty(&golden)? + "\n";
    std::fs::write(&list, text).with_context(|| format!("cannot write {}", list.display()))?;
    Ok(ExitCode::SUCCESS)
}

/// The digest of the state a checkpoint reaches after `steps` more steps.
pub fn resumed_digest(path: &Path, steps: u64) -> Result<String> {
    let (setup, state, _) = restore(path, &[], &mpscast_stages::registry())?;
    let end = setup.advance(state, steps)?;
    Ok(format!("{:016x}", end.table.digest()))
}
