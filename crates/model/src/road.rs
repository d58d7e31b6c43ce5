//! The random road of docs/model.md section 4: white noise `W` through the first-order
//! filter `h' + a V h = W`, with `E[W(t1) W(t2)] = 2 sigma^2 a V delta(t2 - t1)`, so that the
//! road height is stationary with variance `sigma^2` and the two-sided PSD
//!
//! ```text
//! S_h(w) = (sigma^2 / pi) a V / (w^2 + (a V)^2),   -inf < w < inf.
//! ```

use crate::params::Road;

impl Road {
    /// The filter's pole `a V` (1/s): the road's bandwidth in rad/s.
    pub fn pole(&self) -> f64 {
        self.roughness * self.velocity
    }

    /// The intensity `Q_w = 2 sigma^2 a V` of the white noise that drives the filter
    /// (m^2/s).
    pub fn intensity(&self) -> f64 {
        2.0 * self.variance * self.pole()
    }

    /// The two-sided PSD `S_h(w)` of the road height at `w` rad/s (m^2 s/rad); its integral
    /// over the real line is `sigma^2`.
    pub fn psd(&self, w: f64) -> f64 {
        let av = self.pole();
        self.variance / std::f64::consts::PI * av / (w * w + av * av)
    }

    /// The variance of the road height band-limited to `|w| <= w_max` rad/s:
    /// `(2 / pi) atan(w_max / (a V)) sigma^2` (what a harmonic superposition up to `w_max`
    /// reproduces).
    pub fn band_limited_variance(&self, w_max: f64) -> f64 {
        2.0 / std::f64::consts::PI * (w_max / self.pole()).atan() * self.variance
    }
}

#[cfg(test)]
mod tests {
    use crate::Params;

    #[test]
    fn the_psd_integrates_to_the_variance_and_the_band_limit_to_its_closed_form() {
        let road = Params::default().road;
        // Trapezoids in w = aV tan(theta), which maps the real line onto (-pi/2, pi/2).
        let n = 200_000;
        let av = road.pole();
        let integral = |w_max: f64| {
            let top = (w_max / av).atan();
            let h = 2.0 * top / n as f64;
            (0..=n)
                .map(|i| {
                    let theta = -top + i as f64 * h;
                    let w = av * theta.tan();
                    let weight = if i == 0 || i == n { 0.5 } else { 1.0 };
                    weight * road.psd(w) * av / theta.cos().powi(2) * h
                })
                .sum::<f64>()
        };
        let whole = integral(f64::INFINITY);
        assert!((whole / road.variance - 1.0).abs() < 1e-9, "{whole}");
        let band = 2.0 * std::f64::consts::PI * 50.0;
        let limited = integral(band);
        assert!((limited / road.band_limited_variance(band) - 1.0).abs() < 1e-9);
        assert!(road.band_limited_variance(band) < road.variance);
        assert_eq!(road.intensity(), 2.0 * 9.0e-6 * 0.15 * 20.0);
    }
}
