//! Figures drawn with plotters and an embedded font (DejaVu Sans, its licence in
//! `post/assets/`): the cooling curves at the probes, and the frame of a section
//! figure (`figure.rs`). Everything is drawn into an RGB [`Image`] in memory.

use std::sync::Once;

use plotters::prelude::*;

use super::Image;
use crate::result::Probes;
use crate::PostError;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The family every text of a figure uses.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font once, so no system font is needed.
pub fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the bytes are a valid TrueType font, checked by the tests
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

pub(crate) fn draw_err<E: std::fmt::Debug>(e: E) -> PostError {
    PostError::Invalid(format!("cannot draw the figure: {e:?}"))
}

/// Ten distinct line colours (the "tab10" set), cycled.
pub const LINES: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// A padded range around the finite values of `v` (a flat range widened by one).
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 * hi.abs().max(1.0) {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The runs of finite samples of probe `p` as (t, value) lines: a gap where it read
/// nothing.
fn segments(p: &Probes, values: &[f64], probe: usize) -> Vec<Vec<(f64, f64)>> {
    let n = p.names.len();
    let mut out = vec![];
    let mut cur = vec![];
    for (k, &t) in p.time.iter().enumerate() {
        let v = values[k * n + probe];
        if v.is_finite() {
            cur.push((t, v));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The cooling curves: temperature (K) over time above, solid fraction below, a
/// line and a legend entry per probe, titled with the case's name.
pub fn cooling_curves(
    p: &Probes,
    title: &str,
    width: usize,
    height: usize,
) -> Result<Image, PostError> {
    fonts();
    let mut buf = vec![255u8; width * height * 3];
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (width as u32, height as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let root = root
            .titled(title, (FAMILY, 20).into_font().color(&BLACK))
            .map_err(draw_err)?;
        let (upper, lower) = root.split_vertically((root.dim_in_pixel().1 as f64 * 0.64) as u32);
        let (t0, t1) = match (p.time.first(), p.time.last()) {
            (Some(&a), Some(&b)) if b > a => (a, b),
            (Some(&a), _) => (a, a + 1.0),
            _ => (0.0, 1.0),
        };
        let (y0, y1) = span(p.temperature.iter().copied());
        let mut top = ChartBuilder::on(&upper)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(draw_err)?;
        top.configure_mesh()
            .x_desc("time (s)")
            .y_desc("temperature (K)")
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 15))
            .draw()
            .map_err(draw_err)?;
        let mut bottom = ChartBuilder::on(&lower)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(t0..t1, -0.05..1.05)
            .map_err(draw_err)?;
        bottom
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("solid fraction")
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 15))
            .draw()
            .map_err(draw_err)?;
        for (i, name) in p.names.iter().enumerate() {
            let [r, g, b] = LINES[i % LINES.len()];
            let c = RGBColor(r, g, b);
            let mut first = true;
            for seg in segments(p, &p.temperature, i) {
                let s = top
                    .draw_series(LineSeries::new(seg, c.stroke_width(2)))
                    .map_err(draw_err)?;
                if first {
                    s.label(name.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                    first = false;
                }
            }
            for seg in segments(p, &p.solid_fraction, i) {
                bottom
                    .draw_series(LineSeries::new(seg, c.stroke_width(2)))
                    .map_err(draw_err)?;
            }
        }
        top.configure_series_labels()
            .label_font((FAMILY, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(Image {
        width,
        height,
        rgb: buf,
    })
}
