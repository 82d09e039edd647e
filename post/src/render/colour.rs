//! Colour scales: a blue–white–red diverging scale for solid fraction (red liquid,
//! blue solid) and a dark-to-bright sequential scale for temperature.

fn lerp(stops: &[[f64; 3]], v: f64) -> [u8; 3] {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = v * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let mut c = [0u8; 3];
    for k in 0..3 {
        c[k] = ((stops[i][k] * (1.0 - f) + stops[i + 1][k] * f) * 255.0).round() as u8;
    }
    c
}

/// Solid fraction 0 (liquid, red) … 1 (solid, blue).
pub fn solid_fraction(fs: f64) -> [u8; 3] {
    lerp(
        &[
            [0.75, 0.10, 0.10],
            [0.95, 0.55, 0.35],
            [0.92, 0.92, 0.88],
            [0.45, 0.62, 0.90],
            [0.12, 0.22, 0.62],
        ],
        fs,
    )
}

/// Normalised temperature 0 (cold) … 1 (hot).
pub fn temperature(v: f64) -> [u8; 3] {
    lerp(
        &[
            [0.05, 0.03, 0.20],
            [0.40, 0.08, 0.45],
            [0.80, 0.25, 0.25],
            [0.97, 0.60, 0.10],
            [0.99, 0.95, 0.55],
        ],
        v,
    )
}

pub const MOLD: [u8; 3] = [150, 150, 150];
/// Liquid cut off from every free surface (the `feeding` field).
pub const ISOLATED: [u8; 3] = [200, 40, 200];
pub const AIR: [u8; 3] = [220, 236, 248];
pub const VOID: [u8; 3] = [255, 255, 255];
pub const TEXT: [u8; 3] = [0, 0, 0];
/// The line between metal and mold.
pub const BOUNDARY: [u8; 3] = [40, 40, 40];
