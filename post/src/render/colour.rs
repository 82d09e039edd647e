//! Colour scales, from colorous (d3-scale-chromatic's schemes): solid fraction on the
//! diverging red–blue scheme (red liquid, blue solid, pale at one half), temperature
//! on the perceptually uniform "inferno" (dark cold, bright hot). Categories: mold
//! grey, air pale blue, void white, liquid shut in magenta.

fn rgb(c: colorous::Color) -> [u8; 3] {
    [c.r, c.g, c.b]
}

fn unit(v: f64) -> f64 {
    if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Solid fraction 0 (liquid, red) … 1 (solid, blue).
pub fn solid_fraction(fs: f64) -> [u8; 3] {
    rgb(colorous::RED_BLUE.eval_continuous(unit(fs)))
}

/// Normalised temperature 0 (cold) … 1 (hot).
pub fn temperature(v: f64) -> [u8; 3] {
    rgb(colorous::INFERNO.eval_continuous(unit(v)))
}

pub const MOLD: [u8; 3] = [150, 150, 150];
/// Liquid cut off from every free surface (the `feeding` field).
pub const ISOLATED: [u8; 3] = [200, 40, 200];
pub const AIR: [u8; 3] = [220, 236, 248];
pub const VOID: [u8; 3] = [255, 255, 255];
pub const TEXT: [u8; 3] = [0, 0, 0];
/// The line between metal and mold.
pub const BOUNDARY: [u8; 3] = [40, 40, 40];
