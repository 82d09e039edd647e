//! `mpscast sweep report DIR`: one CSV row per point of a sweep's manifest, with the
//! point's values and its report (`report.json`, as `mpscast report --json` writes
//! it) flattened to columns: nested keys joined by `.`, a list as its length
//! (`internal_cavities.count`) or, of numbers, its values joined by `;`. A point with
//! no report yet (not run, running or failed) has `status` `no report` and empty
//! report columns.

use std::fmt::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};

/// Scalars of a report as (column, text), in the report's order.
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    use serde_json::Value as V;
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        V::Object(m) => {
            for (k, x) in m {
                flatten(&key(k), x, out);
            }
        }
        V::Array(a) if !a.is_empty() && a.iter().all(|x| x.is_number()) => out.push((
            prefix.to_string(),
            a.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(";"),
        )),
        V::Array(a) => out.push((key("count"), a.len().to_string())),
        V::String(s) => out.push((prefix.to_string(), s.clone())),
        V::Null => out.push((prefix.to_string(), String::new())),
        x => out.push((prefix.to_string(), x.to_string())),
    }
}

/// A CSV field, quoted where it must be.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes the table to `out` (default DIR/sweep.csv).
pub fn report(dir: &Path, out: Option<&Path>) -> Result<ExitCode> {
    let mpath = dir.join(super::MANIFEST);
    let m: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&mpath).with_context(|| format!("cannot read {}", mpath.display()))?,
    )
    .with_context(|| format!("{}: not a sweep manifest", mpath.display()))?;
    let keys: Vec<String> = m["keys"]
        .as_array()
        .with_context(|| format!("{}: no `keys`", mpath.display()))?
        .iter()
        .filter_map(|k| k.as_str().map(String::from))
        .collect();
    let points = m["points"]
        .as_array()
        .with_context(|| format!("{}: no `points`", mpath.display()))?;
    let mut rows = vec![];
    let mut columns: Vec<String> = vec![];
    let mut done = 0;
    for p in points {
        let folder = p["folder"].as_str().unwrap_or_default().to_string();
        let set: Vec<(String, String)> = p["set"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|kv| {
                        (
                            kv[0].as_str().unwrap_or_default().to_string(),
                            kv[1].to_string(),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        let rpath = dir.join(&folder).join("report.json");
        let report: Option<serde_json::Value> = std::fs::read(&rpath)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        let mut flat = vec![];
        if let Some(r) = &report {
            flatten("", r, &mut flat);
            done += 1;
        }
        for (c, _) in &flat {
            if !columns.contains(c) {
                columns.push(c.clone());
            }
        }
        rows.push((p["point"].to_string(), folder, set, report.is_some(), flat));
    }
    let mut s = String::new();
    let head: Vec<String> = ["point", "folder"]
        .iter()
        .map(|x| x.to_string())
        .chain(keys.iter().cloned())
        .chain(std::iter::once("status".to_string()))
        .chain(columns.iter().cloned())
        .map(|c| field(&c))
        .collect();
    let _ = writeln!(s, "{}", head.join(","));
    for (point, folder, set, ok, flat) in rows {
        let mut line = vec![point, field(&folder)];
        for k in &keys {
            let v = set.iter().find(|(s, _)| s == k).map(|(_, v)| v.as_str());
            line.push(field(v.unwrap_or("")));
        }
        line.push(if ok { "ok" } else { "no report" }.to_string());
        for c in &columns {
            let v = flat.iter().find(|(k, _)| k == c).map(|(_, v)| v.as_str());
            line.push(field(v.unwrap_or("")));
        }
        let _ = writeln!(s, "{}", line.join(","));
    }
    let default = dir.join("sweep.csv");
    let path = out.unwrap_or(&default);
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!(
        "{}: {} of {} points reported",
        path.display(),
        done,
        points.len()
    );
    Ok(ExitCode::SUCCESS)
}
