//! `mpscast render`: section pictures, a montage and the surface mesh of a result.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use mpscast_post::render::mesh::casting_surface;
use mpscast_post::render::{montage, Quantity, SectionOptions};
use mpscast_post::result::ResultFile;

/// `--size`'s default (a section panel's size).
pub const DEFAULT_SIZE: &str = "360x360";

/// Panels of one montage at most.
const MAX_PANELS: usize = 64;

pub struct RenderArgs {
    pub result: PathBuf,
    pub out: Option<PathBuf>,
    pub times: Vec<f64>,
    pub field: String,
    pub size: String,
    pub mesh: Option<PathBuf>,
    pub no_mesh: bool,
    pub probes: bool,
}

fn parse_size(s: &str) -> Result<(usize, usize)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size `{s}`: expected WIDTHxHEIGHT, e.g. 400x400"))?;
    let w: usize = w
        .parse()
        .with_context(|| format!("--size `{s}`: bad width"))?;
    let h: usize = h
        .parse()
        .with_context(|| format!("--size `{s}`: bad height"))?;
    if w < 16 || h < 16 || w > 8192 || h > 8192 {
        bail!("--size `{s}`: each side must lie in 16..=8192 pixels");
    }
    Ok((w, h))
}

pub fn render(a: RenderArgs) -> Result<ExitCode> {
    let quantity = match a.field.as_str() {
        "solid_fraction" => Quantity::SolidFraction,
        "temperature" => Quantity::Temperature,
        "feeding" => Quantity::Feeding,
        f => bail!("--field `{f}`: expected solid_fraction, temperature or feeding"),
    };
    let (width, height) = parse_size(&a.size)?;
    if let Some(t) = a.times.iter().find(|t| !t.is_finite()) {
        bail!("--time {t}: not a time");
    }
    if a.times.len() > MAX_PANELS {
        bail!(
            "--time: {} times, more than the {MAX_PANELS} panels a montage holds",
            a.times.len()
        );
    }
    if let Some(o) = &a.out {
        if !o.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
            bail!(
                "-o {}: montages are written as PNG; name the file *.png",
                o.display()
            );
        }
    }
    let file = ResultFile::open(&a.result)?;
    if a.probes {
        return cooling_curves(&a, &file);
    }
    let n = file.times.len();
    // a time outside the frames by more than a frame's spacing is a mistake, not a
    // request for the nearest end frame
    let (first, last) = (file.times[0], file.times[n - 1]);
    let slack = if n > 1 {
        (last - first) / (n - 1) as f64
    } else {
        0.0
    };
    if let Some(t) = a
        .times
        .iter()
        .find(|&&t| t < first - slack || t > last + slack)
    {
        bail!("--time {t}: the result's frames run from t = {first} to {last} s");
    }
    let frames: Vec<usize> = if a.times.is_empty() {
        // six times from the first frame to the last
        let k = n.min(6);
        let mut v: Vec<usize> = (0..k)
            .map(|i| if k == 1 { 0 } else { i * (n - 1) / (k - 1) })
            .collect();
        v.dedup();
        v
    } else {
        a.times.iter().map(|&t| file.nearest_frame(t)).collect()
    };
    let dir = a.result.parent().unwrap_or(Path::new(".")).to_path_buf();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| dir.join(format!("montage_{}.png", a.field)));
    let opt = SectionOptions {
        quantity,
        width,
        height,
        range: None,
    };
    let img = montage(&file, &frames, &opt)?;
    let times: Vec<String> = frames
        .iter()
        .map(|&i| format!("{:.4}", file.times[i]))
        .collect();
    img.write_png(
        &out,
        &[
            ("Title", format!("mpscast {} section", a.field)),
            ("Source", a.result.display().to_string()),
            ("Times", times.join(" ")),
        ],
    )?;
    println!(
        "wrote {} ({}×{} px, {} panel(s) at t = {} s)",
        out.display(),
        img.width,
        img.height,
        frames.len(),
        times.join(", ")
    );
    if !a.no_mesh {
        let path = a.mesh.clone().unwrap_or_else(|| dir.join("surface.ply"));
        let last = file.frame(*frames.last().expect("frames"))?;
        let mesh = casting_surface(&last, file.config.r0, 0.25);
        mesh.write_ply(&path)?;
        println!(
            "wrote {} ({} vertices, {} triangles, t = {} s)",
            path.display(),
            mesh.vertices.len(),
            mesh.triangles.len(),
            last.time
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `render --probes`: the cooling curves at the case's probes.
fn cooling_curves(a: &RenderArgs, file: &ResultFile) -> Result<ExitCode> {
    let Some(p) = file.probes()? else {
        bail!(
            "{}: the run had no probes; add `probes: [{{name: tc1, at: [x, y(, z)]}}]` to its case",
            a.result.display()
        );
    };
    let dir = a.result.parent().unwrap_or(Path::new(".")).to_path_buf();
    let out = a.out.clone().unwrap_or_else(|| dir.join("probes.png"));
    let (w, h) = if a.size == DEFAULT_SIZE {
        (900, 640)
    } else {
        parse_size(&a.size)?
    };
    let name = if file.config.name.is_empty() {
        "mpscast".to_string()
    } else {
        file.config.name.clone()
    };
    let img = mpscast_post::render::chart::cooling_curves(
        &p,
        &format!("{name}: cooling curves at the probes"),
        w,
        h,
    )?;
    img.write_png(
        &out,
        &[
            ("Title", "mpscast cooling curves".to_string()),
            ("Source", a.result.display().to_string()),
            ("Probes", p.names.join(" ")),
        ],
    )?;
    println!(
        "wrote {} ({}×{} px, {} probe(s), {} samples from t = {} to {} s)",
        out.display(),
        w,
        h,
        p.names.len(),
        p.time.len(),
        p.time.first().copied().unwrap_or(0.0),
        p.time.last().copied().unwrap_or(0.0)
    );
    Ok(ExitCode::SUCCESS)
}
