//! The sweep as a Slurm job array: `DIR/sweep.slurm`, one point per array task
//! (`SLURM_ARRAY_TASK_ID` = the point's number), each running `mpscast run` on its
//! case and `mpscast report --json` on its result, in the point's folder, as a
//! local sweep does.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::Sweep;

/// `s` quoted for the shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// `s` escaped for the inside of double quotes.
fn in_double_quotes(s: &str) -> String {
    s.chars()
        .flat_map(|c| match c {
            '\\' | '"' | '$' | '`' => vec!['\\', c],
            c => vec![c],
        })
        .collect()
}

/// The script's text, for the points' folders under `dir` (absolute) and the
/// program `exe`; each task has `threads` CPUs.
pub fn script(sw: &Sweep, dir: &Path, exe: &Path, threads: usize, force: bool) -> String {
    let name: String = sw
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let n = sw.points.len();
    let folders: Vec<String> = sw.points.iter().map(|p| p.folder.clone()).collect();
    let d = dir.display().to_string();
    let force = if force { " --force" } else { "" };
    let script = quote(&format!("{d}/sweep.slurm"));
    let out = format!("{d}/slurm-%A_%a.log");
    format!(
        r#"#!/bin/bash
# mpscast sweep `{name}`: {n} points of {base}, one a job-array task.
# Submit: sbatch {script}
# Another build of mpscast: MPSCAST=/path/to/mpscast sbatch {script}
# Gather the reports afterwards: mpscast sweep report {dq}
#SBATCH --job-name=mpscast-{name}
#SBATCH --array=0-{last}
#SBATCH --cpus-per-task={threads}
#SBATCH --output={out}
set -euo pipefail
MPSCAST="${{MPSCAST:-{exe}}}"
SWEEP_DIR={dq}
POINTS=({folders})
P="$SWEEP_DIR/${{POINTS[$SLURM_ARRAY_TASK_ID]}}"
"$MPSCAST" --threads "${{SLURM_CPUS_PER_TASK:-{threads}}}" run "$P/case.yaml" --out "$P/run"{force} > "$P/run.log" 2>&1
"$MPSCAST" report "$P/run/result.nc" --json > "$P/report.json"
"#,
        base = sw.base.display(),
        dq = quote(&d),
        last = n - 1,
        exe = in_double_quotes(&exe.display().to_string()),
        folders = folders.join(" "),
    )
}

/// Writes `DIR/sweep.slurm` (with absolute paths) and returns its path.
pub fn write(sw: &Sweep, dir: &Path, threads: usize, force: bool) -> Result<PathBuf> {
    let abs =
        std::fs::canonicalize(dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let exe = super::exe()?;
    let path = dir.join("sweep.slurm");
    std::fs::write(&path, script(sw, &abs, &exe, threads, force))
        .with_context(|| format!("cannot write {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755));
    }
    Ok(path)
}
