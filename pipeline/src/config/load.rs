//! Loading a case: YAML text → generic tree (syntax errors positioned by serde-saphyr)
//! → `--set` overrides applied on the tree → typed [`Config`] (errors positioned by
//! their key path through [`LocationIndex`]) → validation of values.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::locate::{LocationIndex, Position};
use super::schema::Config;
use super::validate::validate;

/// Where a configuration value came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// The YAML file, at this position (None if the key is absent from the file).
    File(Option<Position>),
    /// A `--set key=value` argument.
    Override(String),
}

/// One configuration error, naming file, line, column and key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    pub file: String,
    pub origin: Origin,
    /// Key path such as `time.end` or `regions[1].shape`; empty for the whole document.
    pub key: String,
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.origin {
            Origin::File(Some(p)) => write!(f, "{}:{}:{}", self.file, p.line, p.column)?,
            Origin::File(None) => write!(f, "{}", self.file)?,
            Origin::Override(arg) => write!(f, "{} (--set {arg})", self.file)?,
        }
        if !self.key.is_empty() {
            write!(f, ": key `{}`", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

/// All errors found in a case (validation reports every bad value, not just the first).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

/// A `--set key.path=value` override; the value is YAML.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Override {
    pub path: String,
    pub value: String,
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.path, self.value)
    }
}

/// Parses `key.path=value`.
pub fn parse_override(arg: &str) -> Result<Override, String> {
    let (path, value) = arg
        .split_once('=')
        .ok_or_else(|| format!("`{arg}` is not of the form key.path=value"))?;
    if path.is_empty() || path.split('.').any(str::is_empty) {
        return Err(format!("`{arg}`: empty key in the path"));
    }
    Ok(Override {
        path: path.to_string(),
        value: value.to_string(),
    })
}

/// A loaded case: the typed config with the text and overrides it came from.
#[derive(Clone, Debug)]
pub struct Case {
    pub config: Config,
    /// File name used in messages.
    pub file: String,
    /// The YAML text as written by the user.
    pub text: String,
    pub overrides: Vec<Override>,
    pub index: LocationIndex,
}

impl Case {
    /// An error at a key path of this case, positioned in the file or at its override.
    pub fn error_at(&self, key: &str, message: impl Into<String>) -> ConfigError {
        error_at(
            &self.file,
            &self.index,
            &self.overrides,
            key,
            message.into(),
        )
    }
}

fn error_at(
    file: &str,
    index: &LocationIndex,
    overrides: &[Override],
    key: &str,
    message: String,
) -> ConfigError {
    let under = |a: &str, b: &str| {
        a == b || a.starts_with(&format!("{b}.")) || a.starts_with(&format!("{b}["))
    };
    // the key an override set, one inside it, or one the override created (a key
    // above its path that the file does not have: `--set foo.bar=1` made `foo`)
    let origin = overrides
        .iter()
        .rev()
        .find(|o| under(key, &o.path) || (!index.holds(key) && under(&o.path, key)))
        .map(|o| Origin::Override(o.to_string()))
        .unwrap_or_else(|| Origin::File(index.locate(key)));
    ConfigError {
        file: file.to_string(),
        origin,
        key: key.to_string(),
        message,
    }
}

/// The case's tree (YAML text → generic tree) with the `--set` overrides applied,
/// before presets are expanded: what a case written out with its overrides holds.
pub fn overridden_tree(
    text: &str,
    file: &str,
    overrides: &[Override],
) -> Result<serde_json::Value, ConfigErrors> {
    let one = |origin, key: &str, message: String| {
        ConfigErrors(vec![ConfigError {
            file: file.to_string(),
            origin,
            key: key.to_string(),
            message,
        }])
    };
    let mut tree: serde_json::Value = serde_saphyr::from_str(text).map_err(|e| {
        let pos = e.location().map(|l| Position {
            line: l.line() as usize,
            column: l.column() as usize,
        });
        one(Origin::File(pos), "", first_line(&e.to_string()))
    })?;
    if tree.is_null() {
        return Err(one(Origin::File(None), "", "the case is empty".into()));
    }
    for o in overrides {
        let value: serde_json::Value = serde_saphyr::from_str(&o.value).map_err(|e| {
            one(
                Origin::Override(o.to_string()),
                &o.path,
                format!("the value is not YAML: {}", first_line(&e.to_string())),
            )
        })?;
        set_path(&mut tree, &o.path, value)
            .map_err(|m| one(Origin::Override(o.to_string()), &o.path, m))?;
    }
    Ok(tree)
}

/// Loads and validates a case from its YAML text.
pub fn load_str(text: &str, file: &str, overrides: &[Override]) -> Result<Case, ConfigErrors> {
    load_tree(
        overridden_tree(text, file, overrides)?,
        text,
        file,
        overrides,
    )
}

/// [`load_str`] from the tree [`overridden_tree`] gave for the same text and
/// overrides.
pub fn load_tree(
    mut tree: serde_json::Value,
    text: &str,
    file: &str,
    overrides: &[Override],
) -> Result<Case, ConfigErrors> {
    let index = LocationIndex::build(text);
    super::presets::expand(&mut tree).map_err(|(key, message)| {
        ConfigErrors(vec![error_at(file, &index, overrides, &key, message)])
    })?;
    let config: Config = deserialize_with_path(&tree).map_err(|(key, message)| {
        ConfigErrors(vec![error_at(file, &index, overrides, &key, message)])
    })?;
    let case = Case {
        config,
        file: file.to_string(),
        text: text.to_string(),
        overrides: overrides.to_vec(),
        index,
    };
    let problems = validate(&case.config);
    if !problems.is_empty() {
        return Err(ConfigErrors(
            problems
                .into_iter()
                .map(|(k, m)| case.error_at(&k, m))
                .collect(),
        ));
    }
    Ok(case)
}

/// Deserialises a tree, giving a failure as (key path, message); an unknown key is
/// reported at the key itself, not at the map that holds it.
pub fn deserialize_with_path<T: serde::de::DeserializeOwned>(
    tree: &serde_json::Value,
) -> Result<T, (String, String)> {
    serde_path_to_error::deserialize(tree).map_err(|e| {
        let mut key = e.path().to_string();
        if key == "." {
            key.clear();
        }
        let message = e.inner().to_string();
        if let Some(name) = message
            .strip_prefix("unknown field `")
            .and_then(|r| r.split('`').next())
        {
            if !key.ends_with(name) {
                key = if key.is_empty() {
                    name.to_string()
                } else {
                    format!("{key}.{name}")
                };
            }
        }
        (key, message)
    })
}

/// The first line of a parser message, without the parser's own "error: line L
/// column C:" prefix (the position is printed in front already).
pub fn first_line(s: &str) -> String {
    let line = s.lines().next().unwrap_or("").trim();
    let line = line.strip_prefix("error: ").unwrap_or(line);
    if line.starts_with("line ") {
        if let Some((_, rest)) = line.split_once(": ") {
            return rest.to_string();
        }
    }
    line.to_string()
}

/// Sets `path` (dotted keys, `name[i]` for list items) in a tree, creating maps.
fn set_path(
    tree: &mut serde_json::Value,
    path: &str,
    value: serde_json::Value,
) -> Result<(), String> {
    let mut node = tree;
    let parts: Vec<&str> = path.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let (key, indices) = split_indices(part)?;
        let obj = node
            .as_object_mut()
            .ok_or_else(|| format!("`{key}` is set inside a value that is not a mapping"))?;
        let last = n + 1 == parts.len();
        if last && indices.is_empty() {
            obj.insert(key.to_string(), value);
            return Ok(());
        }
        node = obj
            .entry(key.to_string())
            .or_insert_with(|| serde_json::Value::Object(Default::default()));
        for (j, &i) in indices.iter().enumerate() {
            let arr = node
                .as_array_mut()
                .ok_or_else(|| format!("`{key}` is not a list"))?;
            let len = arr.len();
            let item = arr
                .get_mut(i)
                .ok_or_else(|| format!("`{key}` has {len} items, no item {i}"))?;
            if last && j + 1 == indices.len() {
                *item = value;
                return Ok(());
            }
            node = item;
        }
    }
    Ok(())
}

fn split_indices(part: &str) -> Result<(&str, Vec<usize>), String> {
    let Some(open) = part.find('[') else {
        return Ok((part, vec![]));
    };
    let key = &part[..open];
    let mut idx = vec![];
    for piece in part[open..].split('[').skip(1) {
        let num = piece
            .strip_suffix(']')
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| format!("`{part}`: bad list index"))?;
        idx.push(num);
    }
    Ok((key, idx))
}
