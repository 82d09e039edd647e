//! Weight functions of design §2 (the article's eqs. 1 and 2), for 0 < r < re.
//!
//! The spline is used without its normalisation A: every operator divides by n0, so
//! a constant factor cancels, and A ∝ re^-d would not be constant once particles
//! have their own sizes (eq. 14). Without it both weights depend on r/re only, so
//! n0 is the same for any lattice spacing and shrinking particles keep their n0.

use mpscast_pipeline::config::WeightKind;

/// A weight function with its effective radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weight {
    pub kind: WeightKind,
    /// Effective radius re, m.
    pub re: f64,
    pub dim: usize,
}

/// Anything that weights a distance.
pub trait WeightFn {
    fn w(&self, r: f64) -> f64;
}

impl Weight {
    pub fn new(kind: WeightKind, re: f64, dim: usize) -> Self {
        Weight { kind, re, dim }
    }
}

impl WeightFn for Weight {
    #[inline]
    fn w(&self, r: f64) -> f64 {
        if !(r > 0.0 && r < self.re) {
            return 0.0;
        }
        match self.kind {
            WeightKind::Mps => self.re / r - 1.0,
            WeightKind::Spline => {
                let q = r / self.re;
                if q < 0.5 {
                    1.0 - 6.0 * q * q + 6.0 * q * q * q
                } else {
                    2.0 * (1.0 - q).powi(3)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mps_weight_values() {
        let w = Weight::new(WeightKind::Mps, 2.1, 2);
        assert_eq!(w.w(1.0), 1.1);
        assert_eq!(w.w(2.1), 0.0);
        assert_eq!(w.w(0.0), 0.0);
    }

    #[test]
    fn spline_is_continuous_at_half() {
        let w = Weight::new(WeightKind::Spline, 1.0, 3);
        let (a, b) = (w.w(0.5 - 1e-12), w.w(0.5 + 1e-12));
        assert!((a - b).abs() < 1e-9 * a);
        assert!(w.w(0.999999) > 0.0 && w.w(1.0) == 0.0);
    }
}
