//! Mid-plane sections and montages of them.

use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::Kind;

use super::{colour, Image};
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
    /// Liquid (red), solid (blue) metal by the particles' kind.
    Kind,
}

impl Quantity {
    /// A continuous field, drawn with a colour bar; else categorical, with a legend.
    pub fn continuous(self) -> bool {
        matches!(self, Quantity::SolidFraction | Quantity::Temperature)
    }
}

#[derive(Clone, Debug)]
pub struct SectionOptions {
    pub quantity: Quantity,
    /// Size of one panel, pixels.
    pub width: usize,
    pub height: usize,
    /// Colour scale's range (K for temperature): default, solid fraction 0–1 and
    /// temperature from the coldest particle at t = 0 to the pour temperature.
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

/// The mid-plane of a 3-D frame: the centre of the metal (or of everything) along y.
pub(crate) fn plane(f: &Frame) -> f64 {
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
    // 1 metal, 2 mold, 0 other, per pixel
    let mut class = vec![0u8; opt.width * opt.height];
    for py in 0..opt.height {
        for px in 0..opt.width {
            let p = [
                cx + (px as f64 + 0.5 - 0.5 * opt.width as f64) * scale,
                cy - (py as f64 + 0.5 - 0.5 * opt.height as f64) * scale,
            ];
            let mut phi = [0.0f64; 3]; // metal, mold, air
            let mut q = 0.0;
            let mut q_mold = 0.0;
            let mut solid = 0.0;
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
                if k == 1 {
                    q_mold += w * f.temperature[r];
                }
                if k == 0 {
                    match opt.quantity {
                        Quantity::SolidFraction => q += w * f.solid_fraction[r],
                        Quantity::Temperature => q += w * f.temperature[r],
                        Quantity::Kind => {
                            if f.kind[r] == Kind::Solid {
                                solid += w;
                            }
                        }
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
                    Quantity::Kind => {
                        if solid >= 0.5 * phi[0] {
                            colour::solid_fraction(1.0)
                        } else {
                            colour::solid_fraction(0.0)
                        }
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
                if opt.quantity == Quantity::Temperature {
                    // the heat that went into the mold is seen on the same scale
                    let v = q_mold / phi[1];
                    colour::temperature((v - range.0) / (range.1 - range.0).max(1e-12))
                } else {
                    colour::MOLD
                }
            } else if phi[2] >= 0.5 {
                colour::AIR
            } else {
                colour::VOID
            };
            img.set(px, py, c);
            class[py * opt.width + px] = if phi[0] >= 0.5 && phi[0] >= phi[1] {
                1
            } else if phi[1] >= 0.5 {
                2
            } else {
                0
            };
        }
    }
    // the metal's boundary with the mold, a dark line: in a temperature view both
    // sides have the scale's colours
    for py in 0..opt.height {
        for px in 0..opt.width {
            let c = class[py * opt.width + px];
            let right = (px + 1 < opt.width).then(|| class[py * opt.width + px + 1]);
            let below = (py + 1 < opt.height).then(|| class[(py + 1) * opt.width + px]);
            if c == 1 && (right == Some(2) || below == Some(2))
                || c == 2 && (right == Some(1) || below == Some(1))
            {
                img.set(px, py, colour::BOUNDARY);
            }
        }
    }
    Ok(img)
}

/// A time for a label: four significant digits at most, trailing zeros dropped
/// (429.8 s, 85 s, 0.0125 s).
pub fn fmt_time(t: f64) -> String {
    if t == 0.0 || !t.is_finite() {
        return format!("{t}");
    }
    let digits = (3 - t.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{t:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}
