//! The sweep file and its points: `base: CASE.yaml`, optional `name` and `set` (the
//! overrides every point shares), and either `grid: {KEY: [values]}` (every
//! combination, the last key varying fastest) or `points: [{KEY: value, ...}]`. Each
//! key is a `--set` path of the base case, each value YAML. Every point's case is
//! loaded and checked as a run checks it before anything is written.

use std::fmt;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::de::{Deserializer, MapAccess, Visitor};
use serde::Deserialize;

use mpscast_pipeline::config::{
    deserialize_with_path, first_line, load_tree, overridden_tree, Override,
};

/// A map that keeps the order of its keys as written.
#[derive(Clone, Debug, Default)]
pub struct Ordered<V>(pub Vec<(String, V)>);

impl<'de, V: Deserialize<'de>> Deserialize<'de> for Ordered<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct OrderedVisitor<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for OrderedVisitor<V> {
            type Value = Ordered<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping of `--set` keys")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, V>()? {
                    if out.iter().any(|(o, _): &(String, V)| *o == k) {
                        return Err(serde::de::Error::custom(format!("key `{k}` twice")));
                    }
                    out.push((k, v));
                }
                Ok(Ordered(out))
            }
        }
        d.deserialize_map(OrderedVisitor(std::marker::PhantomData))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    base: PathBuf,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    set: Ordered<serde_json::Value>,
    #[serde(default)]
    grid: Option<Ordered<Vec<serde_json::Value>>>,
    #[serde(default)]
    points: Option<Vec<Ordered<serde_json::Value>>>,
}

/// One point: its overrides of the base case (the shared ones first) and the case
/// they make, as YAML text.
pub struct Point {
    pub index: usize,
    pub folder: String,
    /// The point's own keys and values (without the shared `set`).
    pub own: Vec<(String, serde_json::Value)>,
    pub case_text: String,
}

/// A sweep read and expanded: every point validated.
pub struct Sweep {
    pub file: PathBuf,
    pub name: String,
    pub base: PathBuf,
    /// The keys the points vary, in order.
    pub keys: Vec<String>,
    pub points: Vec<Point>,
}

/// The line of the first mention of `key` in the sweep file's text (for messages
/// about a key whose path the YAML locator cannot name: it holds dots and brackets).
fn line_of(text: &str, key: &str) -> Option<usize> {
    text.lines().position(|l| l.contains(key)).map(|n| n + 1)
}

impl Sweep {
    pub fn read(file: &Path) -> Result<Sweep> {
        let text = super::super::run::read_case(file)?;
        let shown = file.display().to_string();
        let syntax = |e: serde_saphyr::Error| {
            let at = e
                .location()
                .map(|l| format!(":{}:{}", l.line(), l.column()))
                .unwrap_or_default();
            anyhow::anyhow!("{shown}{at}: {}", first_line(&e.to_string()))
        };
        // the types checked on the generic tree, for the key path of a bad value;
        // then read again from the text, which keeps the order of the keys
        let tree: serde_json::Value = serde_saphyr::from_str(&text).map_err(syntax)?;
        if let Err((key, msg)) = deserialize_with_path::<SpecFile>(&tree) {
            // a `--set` key holds dots: find its own line
            let literal = ["grid.", "set."]
                .iter()
                .find_map(|p| key.strip_prefix(p))
                .or_else(|| key.split_once("].").map(|(_, k)| k))
                .unwrap_or(&key);
            let line = line_of(&text, literal)
                .or_else(|| line_of(&text, key.split(['.', '[']).next().unwrap_or("")));
            let at = line.map(|n| format!(":{n}")).unwrap_or_default();
            bail!("{shown}{at}: key `{key}`: {msg}");
        }
        let spec: SpecFile = serde_saphyr::from_str(&text).map_err(syntax)?;
        let at = |key: &str| match line_of(&text, key) {
            Some(n) => format!("{shown}:{n}: key `{key}`"),
            None => format!("{shown}: key `{key}`"),
        };
        let own: Vec<Vec<(String, serde_json::Value)>> = match (&spec.grid, &spec.points) {
            (Some(_), Some(_)) => bail!("{}: give `grid` or `points`, not both", at("points")),
            (None, None) => bail!("{shown}: no `grid` and no `points`: nothing to sweep"),
            (Some(grid), None) => {
                if grid.0.is_empty() {
                    bail!("{}: empty", at("grid"));
                }
                for (k, vs) in &grid.0 {
                    if vs.is_empty() {
                        bail!("{}: no values", at(k));
                    }
                }
                combinations(&grid.0)
            }
            (None, Some(points)) => {
                if points.is_empty() {
                    bail!("{}: empty", at("points"));
                }
                if let Some(n) = points.iter().position(|p| p.0.is_empty()) {
                    bail!("{}: point {n} sets nothing", at("points"));
                }
                points.iter().map(|p| p.0.clone()).collect()
            }
        };
        let mut keys: Vec<String> = vec![];
        for p in &own {
            for (k, _) in p {
                if !keys.contains(k) {
                    keys.push(k.clone());
                }
            }
        }
        // the base case, relative to the sweep file's folder
        let base = match file.parent() {
            Some(dir) if spec.base.is_relative() => dir.join(&spec.base),
            _ => spec.base.clone(),
        };
        let base = std::fs::canonicalize(&base).unwrap_or(base);
        let base_text = super::super::run::read_case(&base)
            .with_context(|| format!("{}: the base case", at("base")))?;
        let base_name = base.display().to_string();
        let name = spec.name.clone().unwrap_or_else(|| {
            file.file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("sweep")
                .to_string()
        });
        let registry = mpscast_stages::registry();
        let mut points = Vec::with_capacity(own.len());
        for (index, own) in own.into_iter().enumerate() {
            let all: Vec<Override> = spec
                .set
                .0
                .iter()
                .chain(own.iter())
                .map(|(k, v)| Override {
                    path: k.clone(),
                    value: serde_json::to_string(v).expect("a JSON value"),
                })
                .collect();
            let label = describe(&own);
            let bad =
                |e: &dyn fmt::Display| anyhow::anyhow!("{shown}: point {index} ({label}):\n{e}");
            // what a run checks before its first step: the case, its stages'
            // parameters, the chain's fields and the scene
            let tree = overridden_tree(&base_text, &base_name, &all).map_err(|e| bad(&e))?;
            let case =
                load_tree(tree.clone(), &base_text, &base_name, &all).map_err(|e| bad(&e))?;
            mpscast_pipeline::RunSetup::prepare(case, &registry).map_err(|e| bad(&e))?;
            let case_text = write_case(&tree, &shown, &base_name, index, &all)?;
            // the written case is the case: it loads to the same tree
            let back: serde_json::Value = serde_saphyr::from_str(&case_text)
                .with_context(|| format!("point {index}: the case written does not read back"))?;
            if back != tree {
                bail!("point {index}: the case written does not read back as the same values");
            }
            points.push(Point {
                index,
                folder: format!("point_{index:03}"),
                own,
                case_text,
            });
        }
        Ok(Sweep {
            file: file.to_path_buf(),
            name,
            base,
            keys,
            points,
        })
    }
}

/// Every combination of the grid's values, the last key varying fastest.
fn combinations(
    grid: &[(String, Vec<serde_json::Value>)],
) -> Vec<Vec<(String, serde_json::Value)>> {
    let mut out: Vec<Vec<(String, serde_json::Value)>> = vec![vec![]];
    for (k, vs) in grid {
        out = out
            .into_iter()
            .flat_map(|p| {
                vs.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push((k.clone(), v.clone()));
                    q
                })
            })
            .collect();
    }
    out
}

/// `key=value, key=value` of a point.
pub fn describe(own: &[(String, serde_json::Value)]) -> String {
    own.iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The point's case: a header naming where it came from, then the base case's values
/// with the overrides applied (the base's comments are in the base).
fn write_case(
    tree: &serde_json::Value,
    sweep: &str,
    base: &str,
    index: usize,
    all: &[Override],
) -> Result<String> {
    let body = serde_saphyr::to_string(tree).context("writing a point's case")?;
    let mut s = format!("# point {index} of the sweep {sweep}: the case {base} with\n");
    for o in all {
        s.push_str(&format!("#   {o}\n"));
    }
    s.push_str(&body);
    Ok(s)
}
