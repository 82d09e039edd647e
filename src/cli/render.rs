//! `mpscast render`: section pictures, a montage and the surface mesh of a result.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use mpscast_post::render::mesh::casting_surface;
use mpscast_post::render::section::fmt_time;
use mpscast_post::render::{figure, FigureOptions, Quantity};
use mpscast_post::report::{analyse, ReportOptions};
use mpscast_post::result::ResultFile;

/// Panels of one montage at most.
const MAX_PANELS: usize = 64;

pub struct RenderArgs {
    pub result: PathBuf,
    pub out: Option<PathBuf>,
    pub times: Vec<f64>,
    pub field: String,
    pub size: Option<String>,
    pub mesh: Option<PathBuf>,
    pub no_mesh: bool,
    pub probes: bool,
    pub range: Option<Vec<f64>>,
    pub whole: bool,
    pub no_outline: bool,
    pub animate: bool,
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

fn quantity(field: &str) -> Result<Quantity> {
    Ok(match field {
        "solid_fraction" => Quantity::SolidFraction,
        "temperature" => Quantity::Temperature,
        "feeding" => Quantity::Feeding,
        "kind" => Quantity::Kind,
        f => bail!("--field `{f}`: expected solid_fraction, temperature, feeding or kind"),
    })
}

pub fn render(a: RenderArgs) -> Result<ExitCode> {
    let q = quantity(&a.field)?;
    if let Some(t) = a.times.iter().find(|t| !t.is_finite()) {
        bail!("--time {t}: not a time");
    }
    if a.times.len() > MAX_PANELS {
        bail!(
            "--time: {} times, more than the {MAX_PANELS} panels a figure holds",
            a.times.len()
        );
    }
    if let Some(r) = &a.range {
        if !(r.len() == 2 && r[0].is_finite() && r[1].is_finite() && r[1] > r[0]) {
            bail!("--range {r:?}: give two numbers, low then high");
        }
    }
    if a.probes && a.animate {
        bail!("--probes and --animate: one at a time");
    }
    let want = if a.animate { "gif" } else { "png" };
    if let Some(o) = &a.out {
        if !o.extension().is_some_and(|e| e.eq_ignore_ascii_case(want)) {
            bail!(
                "-o {}: {} written as {}; name the file *.{want}",
                o.display(),
                if a.animate {
                    "animations are"
                } else {
                    "pictures are"
                },
                want.to_uppercase()
            );
        }
    }
    let file = ResultFile::open(&a.result)?;
    if a.probes {
        return cooling_curves(&a, &file);
    }
    let (width, height) = parse_size(a.size.as_deref().unwrap_or("360x360"))?;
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
    let frames: Vec<usize> = if a.animate {
        (0..n).collect()
    } else if a.times.is_empty() {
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
    // the report's voids, outlined on the last frame's panel (a last frame with
    // no metal has none)
    let voids = if a.no_outline || !frames.contains(&(n - 1)) || a.animate {
        vec![]
    } else if !file.frame(n - 1)?.kind.iter().any(|k| k.is_metal()) {
        vec![]
    } else {
        analyse(&file, &ReportOptions::default())?.outlines
    };
    let opt = FigureOptions {
        quantity: q,
        width,
        height,
        range: a.range.as_ref().map(|r| (r[0], r[1])),
        whole: a.whole,
        voids,
        world: None,
    };
    if a.animate {
        let out = a
            .out
            .clone()
            .unwrap_or_else(|| dir.join(format!("animation_{}.gif", a.field)));
        let size = animate(&file, &frames, &opt, &out)?;
        println!(
            "wrote {} ({}×{} px, {} frames from t = {} to {} s)",
            out.display(),
            size.0,
            size.1,
            frames.len(),
            fmt_time(first),
            fmt_time(last)
        );
        return Ok(ExitCode::SUCCESS);
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| dir.join(format!("montage_{}.png", a.field)));
    let fig = figure(&file, &frames, &opt)?;
    let times: Vec<String> = frames.iter().map(|&i| fmt_time(file.times[i])).collect();
    let mut text = vec![
        ("Title", format!("mpscast {} section", a.field)),
        ("Source", a.result.display().to_string()),
        ("Times", times.join(" ")),
    ];
    for (k, v) in fig.text_chunks() {
        text.push((k, v));
    }
    fig.image.write_png(&out, &text)?;
    println!(
        "wrote {} ({}×{} px, {} panel(s) at t = {} s{})",
        out.display(),
        fig.image.width,
        fig.image.height,
        frames.len(),
        times.join(", "),
        if opt.voids.is_empty() {
            String::new()
        } else {
            format!(
                "; outlined: {}",
                opt.voids
                    .iter()
                    .map(|v| v.label.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    if !a.no_mesh {
        // beside the picture: a `-o` elsewhere takes the mesh with it
        let path = match (&a.mesh, &a.out) {
            (Some(m), _) => m.clone(),
            (None, Some(o)) => o.with_extension("ply"),
            (None, None) => dir.join("surface.ply"),
        };
        let last = file.frame(*frames.last().expect("frames"))?;
        let mesh = casting_surface(&last, file.config.r0, 0.25);
        mesh.write(&path)?;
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

/// An animated GIF of the field over `frames`, a figure each, 0.2 s apart, all in
/// the world rectangle of the whole set.
fn animate(
    file: &ResultFile,
    frames: &[usize],
    opt: &FigureOptions,
    out: &Path,
) -> Result<(u16, u16)> {
    let mut o = opt.clone();
    o.world = Some(mpscast_post::render::figure::world_of(
        file, frames, opt.whole,
    )?);
    let cannot = || format!("cannot write {}", out.display());
    let mut enc = None;
    let mut size = (0u16, 0u16);
    for &i in frames {
        let fig = figure(file, &[i], &o)?;
        let (w, h) = (fig.image.width as u16, fig.image.height as u16);
        let e = match enc.as_mut() {
            Some(e) => e,
            None => {
                size = (w, h);
                let f = std::fs::File::create(out).with_context(cannot)?;
                let mut e = gif::Encoder::new(std::io::BufWriter::new(f), w, h, &[])
                    .with_context(cannot)?;
                e.set_repeat(gif::Repeat::Infinite).with_context(cannot)?;
                enc.insert(e)
            }
        };
        let mut frame = gif::Frame::from_rgb_speed(w, h, &fig.image.rgb, 10);
        frame.delay = 20;
        e.write_frame(&frame).with_context(cannot)?;
    }
    Ok(size)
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
    let (w, h) = parse_size(a.size.as_deref().unwrap_or("900x640"))?;
    let img = mpscast_post::render::chart::cooling_curves(
        &p,
        &format!("{}: cooling curves at the probes", file.title()),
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
