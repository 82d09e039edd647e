//! `mpscast new TEMPLATE FILE.yaml`: writes a commented case that runs as written.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};

/// The templates, by name: configs/templates/*.yaml, embedded.
pub const TEMPLATES: &[(&str, &str, &str)] = &[
    (
        "sand-casting",
        "tin cylinder freezing in sand, 2-D section (creep flow, pipe)",
        include_str!("../../configs/templates/sand-casting.yaml"),
    ),
    (
        "pour-2d",
        "Al plate poured from the top into a steel mold, 2-D section",
        include_str!("../../configs/templates/pour-2d.yaml"),
    ),
    (
        "pour-3d",
        "Al poured into a cast-iron cup, 3-D",
        include_str!("../../configs/templates/pour-3d.yaml"),
    ),
    (
        "die-casting",
        "A356 plate poured into a preheated H13 die, 2-D section",
        include_str!("../../configs/templates/die-casting.yaml"),
    ),
];

pub fn new(template: &str, path: &Path, force: bool) -> Result<ExitCode> {
    let Some((_, _, text)) = TEMPLATES.iter().find(|(n, _, _)| *n == template) else {
        let list: Vec<String> = TEMPLATES
            .iter()
            .map(|(n, what, _)| format!("  {n}: {what}"))
            .collect();
        bail!(
            "no template `{template}`; the templates are:\n{}",
            list.join("\n")
        );
    };
    if path.exists() && !force {
        bail!("{} exists; pass --force to write over it", path.display());
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("case");
    println!("wrote {} (template {template})", path.display());
    println!("next: mpscast check {}", path.display());
    println!("      mpscast run {} --out runs/{stem}", path.display());
    Ok(ExitCode::SUCCESS)
}
