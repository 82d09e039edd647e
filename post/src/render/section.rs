//! Mid-plane sections and montages of them.

use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::Kind;

use super::{colour, font, Image};
use crate::field::{wendland, SMOOTHING};
use crate::result::{Frame, ResultFile};
use crate::PostError;

/// What the metal is coloured by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    SolidFraction,
    Temperature,
    /// Solid (blue), liquid open to a free surface (red), liquid cut off from every
    /// free surface (magenta; [`crate::report::isolated`]), each pixel the one of the
    /// three with the largest share of the metal's field.
    Feeding,
}

#[derive(Clone, Debug)]
pub struct SectionOptions {
    pub quantity: Quantity,
    /// Size of one panel, pixels.
    pub width: usize,
    pub height: usize,
    /// Temperature scale, K (default: the range over the frames shown).
    pub range: Option<(f64, f64)>,
}

/// Particles near the section plane, binned for the pixel lookups.
struct Bins {
    origin: [f64; 2],
    cell: f64,
    n: [usize; 2],
    start: Vec<usize>,
    items: Vec<usize>,
    /// In-plane coordinates (horizontal, vertical) of every row.
    xy: Vec<[f64; 2]>,
}

impl Bins {
    fn new(xy: Vec<[f64; 2]>, keep: &[bool], cell: f64, lo: [f64; 2], hi: [f64; 2]) -> Self {
        let n = [
            ((hi[0] - lo[0]) / cell).ceil() as usize + 1,
            ((hi[1] - lo[1]) / cell).ceil() as usize + 1,
        ];
        let cell_of = |p: &[f64; 2]| -> Option<usize> {
            let i = ((p[0] - lo[0]) / cell).floor();
            let j = ((p[1] - lo[1]) / cell).floor();
            (i >= 0.0 && j >= 0.0 && (i as usize) < n[0] && (j as usize) < n[1])
                .then(|| j as usize * n[0] + i as usize)
        };
        let mut count = vec![0usize; n[0] * n[1] + 1];
        for (r, p) in xy.iter().enumerate() {
            if keep[r] {
                if let Some(c) = cell_of(p) {
                    count[c + 1] += 1;
                }
            }
        }
        for c in 0..n[0] * n[1] {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0; count[n[0] * n[1]]];
        for (r, p) in xy.iter().enumerate() {
            if keep[r] {
                if let Some(c) = cell_of(p) {
                    items[fill[c]] = r;
                    fill[c] += 1;
                }
            }
        }
        Bins {
            origin: lo,
            cell,
            n,
            start: count,
            items,
            xy,
        }
    }

    fn near(&self, p: [f64; 2], mut f: impl FnMut(usize)) {
        let i = ((p[0] - self.origin[0]) / self.cell).floor() as i64;
        let j = ((p[1] - self.origin[1]) / self.cell).floor() as i64;
        for jj in (j - 1).max(0)..=(j + 1).min(self.n[1] as i64 - 1) {
            for ii in (i - 1).max(0)..=(i + 1).min(self.n[0] as i64 - 1) {
                let c = jj as usize * self.n[0] + ii as usize;
                for &r in &self.items[self.start[c]..self.start[c + 1]] {
                    f(r);
                }
            }
        }
    }
}

/// The world rectangle a frame is drawn in: every particle's extent in the plane.
fn extent(f: &Frame) -> ([f64; 2], [f64; 2]) {
    let d = f.dim;
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for i in 0..f.len() {
        let x = f.pos(i);
        let p = [x[0], x[d - 1]];
        for a in 0..2 {
            lo[a] = lo[a].min(p[a] - 0.5 * f.r0[i]);
            hi[a] = hi[a].max(p[a] + 0.5 * f.r0[i]);
        }
    }
    (lo, hi)
}

/// The mid-plane of a 3-D frame: the centre of the metal (or of everything) along y.
fn plane(f: &Frame) -> f64 {
    let metal: Vec<f64> = (0..f.len())
        .filter(|&i| f.kind[i].is_metal())
        .map(|i| f.pos(i)[1])
        .collect();
    let all: Vec<f64> = (0..f.len()).map(|i| f.pos(i)[1]).collect();
    let v = if metal.is_empty() { &all } else { &metal };
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lo + hi)
}

/// One panel: frame `index` of `file`, drawn in the world rectangle `world`.
pub fn section(
    file: &ResultFile,
    index: usize,
    opt: &SectionOptions,
    world: ([f64; 2], [f64; 2]),
    range: (f64, f64),
) -> Result<Image, PostError> {
    let f = file.frame(index)?;
    let d = f.dim;
    let r0 = file.config.r0;
    let s = SMOOTHING * r0;
    let reach = 2.0 * s;
    let y0 = if d == 3 { plane(&f) } else { 0.0 };
    // in-plane coordinates and the out-of-plane distance
    let xy: Vec<[f64; 2]> = (0..f.len())
        .map(|i| [f.pos(i)[0], f.pos(i)[d - 1]])
        .collect();
    let off: Vec<f64> = (0..f.len())
        .map(|i| if d == 3 { f.pos(i)[1] - y0 } else { 0.0 })
        .collect();
    let keep: Vec<bool> = off.iter().map(|o| o.abs() < reach).collect();
    let cut_off = if opt.quantity == Quantity::Feeding {
        crate::report::isolated::cut_off_liquid(
            &f,
            r0,
            crate::report::ReportOptions::default().voxel,
        )
    } else {
        Vec::new()
    };
    let (lo, hi) = world;
    let bins = Bins::new(
        xy,
        &keep,
        reach,
        [lo[0] - reach, lo[1] - reach],
        [hi[0] + reach, hi[1] + reach],
    );
    // fit the world rectangle into the panel, aspect kept, centred
    let scale = ((hi[0] - lo[0]) / opt.width as f64).max((hi[1] - lo[1]) / opt.height as f64);
    let cx = 0.5 * (lo[0] + hi[0]);
    let cy = 0.5 * (lo[1] + hi[1]);
    let mut img = Image::new(opt.width, opt.height, colour::VOID);
    for py in 0..opt.height {
        for px in 0..opt.width {
            let p = [
                cx + (px as f64 + 0.5 - 0.5 * opt.width as f64) * scale,
                cy - (py as f64 + 0.5 - 0.5 * opt.height as f64) * scale,
            ];
            let mut phi = [0.0f64; 3]; // metal, mold, air
            let mut q = 0.0;
            let mut feed = [0.0f64; 3]; // solid, open liquid, cut-off liquid
            bins.near(p, |r| {
                let dx = bins.xy[r][0] - p[0];
                let dz = bins.xy[r][1] - p[1];
                let dist = (dx * dx + dz * dz + off[r] * off[r]).sqrt();
                let w = particle_volume(f.r0[r], d) * wendland(dist, s, d);
                if w == 0.0 {
                    return;
                }
                let k = match f.kind[r] {
                    Kind::Liquid | Kind::Solid => 0,
                    Kind::Mold => 1,
                    Kind::Air => 2,
                };
                phi[k] += w;
                if k == 0 {
                    match opt.quantity {
                        Quantity::SolidFraction => q += w * f.solid_fraction[r],
                        Quantity::Temperature => q += w * f.temperature[r],
                        Quantity::Feeding => {
                            let c = match (f.kind[r], cut_off[r]) {
                                (Kind::Solid, _) => 0,
                                (_, false) => 1,
                                (_, true) => 2,
                            };
                            feed[c] += w;
                        }
                    }
                }
            });
            let c = if phi[0] >= 0.5 && phi[0] >= phi[1] {
                let v = q / phi[0];
                match opt.quantity {
                    Quantity::SolidFraction => colour::solid_fraction(v),
                    Quantity::Temperature => {
                        colour::temperature((v - range.0) / (range.1 - range.0).max(1e-12))
                    }
                    Quantity::Feeding => {
                        let c = (0..3).fold(0, |b, c| if feed[c] > feed[b] { c } else { b });
                        [
                            colour::solid_fraction(1.0),
                            colour::solid_fraction(0.0),
                            colour::ISOLATED,
                        ][c]
                    }
                }
            } else if phi[1] >= 0.5 {
                colour::MOLD
            } else if phi[2] >= 0.5 {
                colour::AIR
            } else {
                colour::VOID
            };
            img.set(px, py, c);
        }
    }
    let label_scale = (opt.width / 120).max(1);
    font::draw(
        &mut img,
        &format!("t={}s", fmt_time(f.time)),
        2 * label_scale,
        2 * label_scale,
        label_scale,
        colour::TEXT,
    );
    Ok(img)
}

fn fmt_time(t: f64) -> String {
    if t >= 100.0 {
        format!("{t:.0}")
    } else if t >= 1.0 {
        format!("{t:.1}")
    } else {
        format!("{t:.3}")
    }
}

/// The world rectangle over all `frames` and the temperature range of their metal.
pub fn frame_bounds(
    file: &ResultFile,
    frames: &[usize],
) -> Result<(([f64; 2], [f64; 2]), (f64, f64)), PostError> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut tr = (f64::INFINITY, f64::NEG_INFINITY);
    for &i in frames {
        let f = file.frame(i)?;
        let (l, h) = extent(&f);
        for a in 0..2 {
            lo[a] = lo[a].min(l[a]);
            hi[a] = hi[a].max(h[a]);
        }
        for r in 0..f.len() {
            if f.kind[r].is_metal() || f.kind[r] == Kind::Mold {
                tr.0 = tr.0.min(f.temperature[r]);
                tr.1 = tr.1.max(f.temperature[r]);
            }
        }
    }
    if !lo[0].is_finite() {
        return Err(PostError::Invalid(format!(
            "{}: the frames are empty",
            file.path
        )));
    }
    if !tr.0.is_finite() {
        tr = (0.0, 1.0);
    }
    Ok(((lo, hi), tr))
}

/// Panels of `frames` side by side, up to four per row, on a common scale.
pub fn montage(
    file: &ResultFile,
    frames: &[usize],
    opt: &SectionOptions,
) -> Result<Image, PostError> {
    if frames.is_empty() {
        return Err(PostError::Invalid("no frame to draw".into()));
    }
    let (world, tr) = frame_bounds(file, frames)?;
    let range = opt.range.unwrap_or(tr);
    let cols = frames.len().min(4);
    let rows = frames.len().div_ceil(cols);
    let mut img = Image::new(cols * opt.width, rows * opt.height, colour::VOID);
    for (k, &i) in frames.iter().enumerate() {
        let panel = section(file, i, opt, world, range)?;
        img.blit(&panel, (k % cols) * opt.width, (k / cols) * opt.height);
    }
    Ok(img)
}
