//! Bounded variables for unconstrained solvers: MINUIT's sine transform of a parameter's
//! logarithm.
//!
//! A parameter `p` in `[lower, upper]` (both > 0) is searched through an internal variable
//! `x` in all of R with
//!
//! ```text
//! ln p = ln lower + (ln upper - ln lower) (sin x + 1) / 2
//! ```
//!
//! so every `x` is a point inside the bounds, both bounds are reached at finite `x`
//! (`x = -pi/2`, `pi/2`), and a parameter that spans decades is searched evenly in its
//! logarithm.
//!
//! ## Reference
//!
//! James & Roos (1975), "MINUIT - a system for function minimization and analysis of the
//! parameter errors and correlations", *Computer Physics Communications* 10 (the sine
//! transform of bounded parameters).

/// One bounded positive variable in log space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LogBounds {
    ln_lower: f64,
    ln_upper: f64,
}

impl LogBounds {
    /// Bounds with `0 < lower < upper` (checked by the caller).
    pub(crate) fn new(lower: f64, upper: f64) -> Self {
        Self {
            ln_lower: lower.ln(),
            ln_upper: upper.ln(),
        }
    }

    /// The parameter of the internal variable `x`, inside the bounds.
    pub(crate) fn external(&self, x: f64) -> f64 {
        let s = (x.sin() + 1.0) / 2.0;
        let p = (self.ln_lower + (self.ln_upper - self.ln_lower) * s).exp();
        // Rounding in exp must not step outside the bounds the user gave.
        p.clamp(self.ln_lower.exp(), self.ln_upper.exp())
    }

    /// The internal variable in `[-pi/2, pi/2]` of a parameter, clamped to the bounds.
    pub(crate) fn internal(&self, p: f64) -> f64 {
        let s = (p.ln() - self.ln_lower) / (self.ln_upper - self.ln_lower);
        (2.0 * s.clamp(0.0, 1.0) - 1.0).asin()
    }
}

#[cfg(test)]
mod tests {
    use super::LogBounds;

    #[test]
    fn the_transform_round_trips_and_stays_within_the_bounds() {
        let b = LogBounds::new(139.8, 13980.0);
        for p in [139.8, 500.0, 1398.0, 13980.0] {
            let back = b.external(b.internal(p));
            assert!((back - p).abs() <= 1e-12 * p, "{p} -> {back}");
        }
        assert!(
            (b.internal(1398.0)).abs() < 1e-12,
            "the geometric centre is x = 0"
        );
        for i in -100..=100 {
            let p = b.external(i as f64 * 0.37);
            assert!((139.8..=13980.0).contains(&p), "{p}");
        }
        assert_eq!(b.internal(1.0), -std::f64::consts::FRAC_PI_2);
    }
}
