//! A figure of sections that reads without the code: the case's name and the field
//! as its title; one panel per time with its time, axes in mm; a colour bar with
//! range and units for a continuous field, a legend for a categorical one and for
//! what is not metal (mold, air, void). The panels share one world rectangle (the
//! casting and a margin, or the whole set of particles) and, by default, a fixed
//! colour range: solid fraction 0–1, temperature from the coldest particle at
//! t = 0 to the pour temperature, so two figures compare. Optionally the report's
//! pipe and internal cavities are outlined and numbered on the last frame's panel.
//!
//! Where each panel's picture lies, in pixels and in metres, is returned with the
//! image (and written into the PNG's text chunks), so a reader can map a point to
//! its pixel.

use plotters::prelude::*;

use super::chart::{draw_err, fonts, FAMILY};
use super::section::{fmt_time, section, Quantity, SectionOptions};
use super::{colour, Image};
use crate::result::{Frame, ResultFile};
use crate::PostError;
use mpscast_pipeline::Kind;

/// What a figure shows and how.
#[derive(Clone, Debug)]
pub struct FigureOptions {
    pub quantity: Quantity,
    /// Size of each panel's picture (inside its axes), pixels.
    pub width: usize,
    pub height: usize,
    /// Colour range; default as the module says.
    pub range: Option<(f64, f64)>,
    /// The whole set of particles instead of the casting and a margin.
    pub whole: bool,
    /// Voids to outline on the panel of the last frame.
    pub voids: Vec<Outline>,
    /// The world rectangle to draw (default: of the frames drawn, see
    /// [`world_of`]); an animation fixes it over all its frames.
    pub world: Option<([f64; 2], [f64; 2])>,
}

/// A void to outline: its cells on the section (in metres, each `cell` wide) and
/// its label; liquid shut in until it froze, or an open or enclosed void.
#[derive(Clone, Debug)]
pub struct Outline {
    pub label: String,
    pub shut_in: bool,
    /// Centres of the void's cells in the plane (horizontal, vertical), m.
    pub cells: Vec<[f64; 2]>,
    pub cell: f64,
}

/// Where a panel's picture is: pixels (x, y, width, height) and the world
/// rectangle (min, max) in metres, horizontal and vertical.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    pub frame: usize,
    pub pixels: [usize; 4],
    pub world: ([f64; 2], [f64; 2]),
}

/// A drawn figure.
pub struct Figure {
    pub image: Image,
    pub panels: Vec<Placement>,
    /// The colour bar's pixels (x, y, width, height) and its range, if it has one.
    pub colour_bar: Option<([usize; 4], (f64, f64))>,
}

impl Figure {
    /// The placements and colour bar as PNG text chunks.
    pub fn text_chunks(&self) -> Vec<(&'static str, String)> {
        let mut v = vec![(
            "Panels",
            self.panels
                .iter()
                .map(|p| {
                    format!(
                        "frame={} px={},{},{},{} world={},{},{},{}",
                        p.frame,
                        p.pixels[0],
                        p.pixels[1],
                        p.pixels[2],
                        p.pixels[3],
                        p.world.0[0],
                        p.world.0[1],
                        p.world.1[0],
                        p.world.1[1]
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
        )];
        if let Some((px, (lo, hi))) = self.colour_bar {
            v.push((
                "ColourBar",
                format!("px={},{},{},{} range={lo},{hi}", px[0], px[1], px[2], px[3]),
            ));
        }
        v
    }
}

const TITLE_H: usize = 36;
const CAPTION_H: usize = 24;
const MARGIN: usize = 8;
const Y_LABELS: usize = 62;
const X_LABELS: usize = 44;
const SIDE_W: usize = 190;

/// Columns and rows for `n` panels: at most four columns, the fewest empty cells,
/// then the squarest grid.
pub fn grid_for(n: usize) -> (usize, usize) {
    (1..=n.clamp(1, 4))
        .map(|c| (c, n.div_ceil(c)))
        .min_by_key(|&(c, r)| (c * r - n, c.abs_diff(r), std::cmp::Reverse(c)))
        .unwrap_or((1, 1))
}

/// The in-plane rectangle (horizontal, vertical) of the particles of `f` that
/// `take` keeps, each with its half-spacing.
fn bounds(f: &Frame, take: impl Fn(Kind) -> bool) -> Option<([f64; 2], [f64; 2])> {
    let d = f.dim;
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for i in (0..f.len()).filter(|&i| take(f.kind[i])) {
        let x = f.pos(i);
        let p = [x[0], x[d - 1]];
        for a in 0..2 {
            lo[a] = lo[a].min(p[a] - 0.5 * f.r0[i]);
            hi[a] = hi[a].max(p[a] + 0.5 * f.r0[i]);
        }
    }
    lo[0].is_finite().then_some((lo, hi))
}

fn union(
    a: Option<([f64; 2], [f64; 2])>,
    b: Option<([f64; 2], [f64; 2])>,
) -> Option<([f64; 2], [f64; 2])> {
    match (a, b) {
        (Some(a), Some(b)) => Some((
            [a.0[0].min(b.0[0]), a.0[1].min(b.0[1])],
            [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])],
        )),
        (a, b) => a.or(b),
    }
}

/// The default colour range of `q` for `file`: solid fraction 0–1; temperature
/// from the coldest particle at t = 0 to the hottest of the metal at t = 0 and
/// the inflows' temperatures.
pub fn default_range(file: &ResultFile, q: Quantity) -> Result<(f64, f64), PostError> {
    if q != Quantity::Temperature {
        return Ok((0.0, 1.0));
    }
    let f0 = file.frame(0)?;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for i in 0..f0.len() {
        lo = lo.min(f0.temperature[i]);
        if f0.kind[i].is_metal() {
            hi = hi.max(f0.temperature[i]);
        }
    }
    for t in file
        .config
        .stage_params("fill_inflow")
        .filter_map(|p| p.get("temperature").and_then(|t| t.as_f64()))
    {
        hi = hi.max(t);
    }
    if !hi.is_finite() {
        hi = (0..f0.len())
            .map(|i| f0.temperature[i])
            .fold(f64::NEG_INFINITY, f64::max);
    }
    if !(lo.is_finite() && hi > lo) {
        return Ok((lo.min(hi), lo.min(hi) + 1.0));
    }
    Ok((lo, hi))
}

/// The world rectangle of `frames`: the casting (the metal over the frames, and
/// the mold cavity's walls within a margin of a fifth of its size, at least 4 r0),
/// or every particle with `whole`.
pub fn world_of(
    file: &ResultFile,
    frames: &[usize],
    whole: bool,
) -> Result<([f64; 2], [f64; 2]), PostError> {
    let mut all = None;
    let mut metal = None;
    for &i in frames {
        let f = file.frame(i)?;
        all = union(all, bounds(&f, |_| true));
        metal = union(metal, bounds(&f, |k| k.is_metal()));
    }
    let all =
        all.ok_or_else(|| PostError::Invalid(format!("{}: the frames are empty", file.path)))?;
    let Some(m) = metal.filter(|_| !whole) else {
        return Ok(all);
    };
    let r0 = file.config.r0;
    let mut lo = m.0;
    let mut hi = m.1;
    for a in 0..2 {
        let pad = (0.2 * (hi[a] - lo[a])).max(4.0 * r0);
        lo[a] = (lo[a] - pad).max(all.0[a]);
        hi[a] = (hi[a] + pad).min(all.1[a]);
    }
    Ok((lo, hi))
}

/// Widens `w` about its centre to the aspect of `px_w × px_h`.
fn fit(w: ([f64; 2], [f64; 2]), px_w: usize, px_h: usize) -> ([f64; 2], [f64; 2]) {
    let (lo, hi) = w;
    let scale = ((hi[0] - lo[0]) / px_w as f64).max((hi[1] - lo[1]) / px_h as f64);
    let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let half = [0.5 * scale * px_w as f64, 0.5 * scale * px_h as f64];
    (
        [c[0] - half[0], c[1] - half[1]],
        [c[0] + half[0], c[1] + half[1]],
    )
}

fn field_name(q: Quantity) -> &'static str {
    match q {
        Quantity::SolidFraction => "solid fraction",
        Quantity::Temperature => "temperature",
        Quantity::Feeding => "feeding",
        Quantity::Kind => "phase (particle kind)",
    }
}

/// The legend's entries: the field's categories, then what is not metal.
fn legend(q: Quantity) -> Vec<([u8; 3], &'static str)> {
    let mut v = match q {
        Quantity::Feeding => vec![
            (colour::solid_fraction(1.0), "solid metal"),
            (
                colour::solid_fraction(0.0),
                "liquid, fed from a free surface",
            ),
            (colour::ISOLATED, "liquid shut in"),
        ],
        Quantity::Kind => vec![
            (colour::solid_fraction(1.0), "solid metal"),
            (colour::solid_fraction(0.0), "liquid metal"),
        ],
        _ => vec![],
    };
    if q != Quantity::Temperature {
        v.push((colour::MOLD, "mold"));
    }
    v.push((colour::AIR, "air"));
    v.push((colour::VOID, "void (pipe, cavity)"));
    v
}

/// Draws the figure of `frames` of `file`.
pub fn figure(
    file: &ResultFile,
    frames: &[usize],
    opt: &FigureOptions,
) -> Result<Figure, PostError> {
    if frames.is_empty() {
        return Err(PostError::Invalid("no frame to draw".into()));
    }
    fonts();
    let q = opt.quantity;
    let range = match opt.range {
        Some(r) => r,
        None => default_range(file, q)?,
    };
    let (cols, rows) = grid_for(frames.len());
    let cell_w = opt.width + Y_LABELS + 2 * MARGIN;
    let cell_h = opt.height + CAPTION_H + X_LABELS + 2 * MARGIN;
    let width = cols * cell_w + SIDE_W;
    let height = (TITLE_H + rows * cell_h).max(TITLE_H + 360);
    let world = match opt.world {
        Some(w) => w,
        None => world_of(file, frames, opt.whole)?,
    };
    let world = fit(world, opt.width, opt.height);
    let vertical = if file.dim == 2 { "y" } else { "z" };
    let name = file.title();
    let mut buf = vec![255u8; width * height * 3];
    let mut panels = vec![];
    let mut bar = None;
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (width as u32, height as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let section_note = if file.dim == 3 {
            ", mid-plane x–z section"
        } else {
            ""
        };
        let title = format!("{name}: {}{section_note}", field_name(q));
        // a long title in a smaller size, so that it fits one line
        let size = (20.0f64).min((width as f64 - 24.0) / (0.56 * title.chars().count() as f64));
        root.draw_text(
            &title,
            &(FAMILY, size.max(9.0)).into_font().color(&BLACK),
            (12, 8),
        )
        .map_err(draw_err)?;
        let mm = |x: f64| 1e3 * x;
        for (k, &fi) in frames.iter().enumerate() {
            let (c, r) = (k % cols, k / cols);
            let cell = root.clone().shrink(
                ((c * cell_w) as u32, (TITLE_H + r * cell_h) as u32),
                (cell_w as u32, cell_h as u32),
            );
            let (cap, body) = cell.split_vertically(CAPTION_H as u32);
            cap.draw_text(
                &format!("t = {} s", fmt_time(file.times[fi])),
                &(FAMILY, 16).into_font().color(&BLACK),
                ((Y_LABELS + MARGIN) as i32, 4),
            )
            .map_err(draw_err)?;
            let mut chart = ChartBuilder::on(&body)
                .margin(MARGIN as u32)
                .x_label_area_size(X_LABELS as u32)
                .y_label_area_size(Y_LABELS as u32)
                .build_cartesian_2d(
                    mm(world.0[0])..mm(world.1[0]),
                    mm(world.0[1])..mm(world.1[1]),
                )
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x (mm)")
                .y_desc(format!("{vertical} (mm)"))
                .x_labels(5)
                .y_labels(5)
                .label_style((FAMILY, 13))
                .axis_desc_style((FAMILY, 14))
                .draw()
                .map_err(draw_err)?;
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            panels.push(Placement {
                frame: fi,
                pixels: [
                    xr.start.max(0) as usize,
                    yr.start.max(0) as usize,
                    (xr.end - xr.start).max(1) as usize,
                    (yr.end - yr.start).max(1) as usize,
                ],
                world,
            });
        }
        // the side: colour bar and legend
        let side_x = cols * cell_w;
        let mut y = TITLE_H + 10;
        if q.continuous() {
            let (bar_w, bar_h) = (24usize, 220usize);
            let bx = side_x + 16;
            let units = if q == Quantity::Temperature {
                "temperature (K)"
            } else {
                "solid fraction"
            };
            root.draw_text(
                units,
                &(FAMILY, 14).into_font().color(&BLACK),
                (bx as i32, y as i32),
            )
            .map_err(draw_err)?;
            y += 24;
            for j in 0..bar_h {
                let v = 1.0 - (j as f64 + 0.5) / bar_h as f64;
                let c = match q {
                    Quantity::Temperature => colour::temperature(v),
                    _ => colour::solid_fraction(v),
                };
                root.draw(&Rectangle::new(
                    [
                        (bx as i32, (y + j) as i32),
                        ((bx + bar_w) as i32, (y + j + 1) as i32),
                    ],
                    RGBColor(c[0], c[1], c[2]).filled(),
                ))
                .map_err(draw_err)?;
            }
            root.draw(&Rectangle::new(
                [
                    (bx as i32 - 1, y as i32 - 1),
                    ((bx + bar_w) as i32, (y + bar_h) as i32),
                ],
                BLACK.stroke_width(1),
            ))
            .map_err(draw_err)?;
            for t in 0..=4 {
                let v = range.0 + (range.1 - range.0) * t as f64 / 4.0;
                let ty = y + bar_h - (bar_h * t) / 4;
                root.draw(&PathElement::new(
                    vec![
                        ((bx + bar_w) as i32, ty as i32),
                        ((bx + bar_w + 5) as i32, ty as i32),
                    ],
                    BLACK,
                ))
                .map_err(draw_err)?;
                let label = if q == Quantity::Temperature {
                    format!("{v:.0}")
                } else {
                    format!("{v:.2}")
                };
                root.draw_text(
                    &label,
                    &(FAMILY, 13).into_font().color(&BLACK),
                    ((bx + bar_w + 8) as i32, ty as i32 - 7),
                )
                .map_err(draw_err)?;
            }
            bar = Some(([bx, y, bar_w, bar_h], range));
            y += bar_h + 24;
        }
        for (c, label) in legend(q) {
            let bx = side_x + 16;
            root.draw(&Rectangle::new(
                [(bx as i32, y as i32), ((bx + 18) as i32, (y + 14) as i32)],
                RGBColor(c[0], c[1], c[2]).filled(),
            ))
            .map_err(draw_err)?;
            root.draw(&Rectangle::new(
                [(bx as i32, y as i32), ((bx + 18) as i32, (y + 14) as i32)],
                BLACK.stroke_width(1),
            ))
            .map_err(draw_err)?;
            // long labels on two lines
            let (a, b) = match label.split_once(", ") {
                Some((a, b)) if label.len() > 20 => (a.to_string() + ",", Some(b)),
                _ => (label.to_string(), None),
            };
            root.draw_text(
                &a,
                &(FAMILY, 13).into_font().color(&BLACK),
                ((bx + 24) as i32, y as i32),
            )
            .map_err(draw_err)?;
            if let Some(b) = b {
                y += 16;
                root.draw_text(
                    b,
                    &(FAMILY, 13).into_font().color(&BLACK),
                    ((bx + 24) as i32, y as i32),
                )
                .map_err(draw_err)?;
            }
            y += 22;
        }
        if !opt.voids.is_empty() {
            for (k, line) in [
                "outlined (last frame):",
                "pipe, cavities: dark",
                "liquid shut in until",
                "it froze: magenta",
            ]
            .iter()
            .enumerate()
            {
                root.draw_text(
                    line,
                    &(FAMILY, 12).into_font().color(&BLACK),
                    ((side_x + 16) as i32, (y + 6 + 15 * k) as i32),
                )
                .map_err(draw_err)?;
            }
        }
        root.present().map_err(draw_err)?;
    }
    let mut image = Image {
        width,
        height,
        rgb: buf,
    };
    let last = *frames.iter().max().expect("frames");
    for p in &panels {
        let [x0, y0, w, h] = p.pixels;
        let sopt = SectionOptions {
            quantity: q,
            width: w,
            height: h,
            range: Some(range),
        };
        let pic = section(file, p.frame, &sopt, p.world, range)?;
        image.blit(&pic, x0, y0);
        if p.frame == last {
            outline_voids(&mut image, p, &opt.voids)?;
        }
    }
    Ok(Figure {
        image,
        panels,
        colour_bar: bar,
    })
}

/// The colour of the outlines of voids (pipe, cavities) and their labels.
pub const OUTLINE: [u8; 3] = [20, 20, 20];

/// Draws each void's boundary (cells of it next to a cell that is not) on panel `p`,
/// and its label beside its highest cell.
fn outline_voids(image: &mut Image, p: &Placement, voids: &[Outline]) -> Result<(), PostError> {
    let [x0, y0, w, h] = p.pixels;
    let (lo, hi) = p.world;
    let sx = w as f64 / (hi[0] - lo[0]);
    let sy = h as f64 / (hi[1] - lo[1]);
    let to_px = |x: f64, z: f64| -> (f64, f64) { ((x - lo[0]) * sx, (hi[1] - z) * sy) };
    for v in voids {
        let colour = if v.shut_in { colour::ISOLATED } else { OUTLINE };
        // the void's cells as a pixel mask of the panel
        let mut mask = vec![false; w * h];
        let half = 0.5 * v.cell;
        for c in &v.cells {
            let (a0, b0) = to_px(c[0] - half, c[1] + half);
            let (a1, b1) = to_px(c[0] + half, c[1] - half);
            for py in (b0.round().max(0.0) as usize)..(b1.round().min(h as f64) as usize) {
                for px in (a0.round().max(0.0) as usize)..(a1.round().min(w as f64) as usize) {
                    mask[py * w + px] = true;
                }
            }
        }
        let inside = |px: i64, py: i64| {
            px >= 0
                && py >= 0
                && (px as usize) < w
                && (py as usize) < h
                && mask[py as usize * w + px as usize]
        };
        let mut top: Option<(usize, usize)> = None;
        for py in 0..h {
            for px in 0..w {
                if !mask[py * w + px] {
                    continue;
                }
                let (a, b) = (px as i64, py as i64);
                if !(inside(a - 1, b) && inside(a + 1, b) && inside(a, b - 1) && inside(a, b + 1)) {
                    image.set(x0 + px, y0 + py, colour);
                    if top.is_none() {
                        top = Some((px, py));
                    }
                }
            }
        }
        if let Some((px, py)) = top {
            label(
                image,
                &v.label,
                colour,
                x0 + px + 4,
                (y0 + py).saturating_sub(16),
            )?;
        }
    }
    Ok(())
}

/// Text drawn onto an image already made (a void's number).
fn label(image: &mut Image, text: &str, c: [u8; 3], x: usize, y: usize) -> Result<(), PostError> {
    let (w, h) = (image.width, image.height);
    let root = BitMapBackend::with_buffer(&mut image.rgb, (w as u32, h as u32)).into_drawing_area();
    root.draw_text(
        text,
        &(FAMILY, 14).into_font().color(&RGBColor(c[0], c[1], c[2])),
        (x as i32, y as i32),
    )
    .map_err(draw_err)?;
    root.present().map_err(draw_err)?;
    Ok(())
}
