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

/// ISO 8608 road classes A to H: the geometric-mean displacement roughness Gd(n0) of the
/// one-sided spatial PSD Gd(n) = Gd(n0) (n / n0)^-2, in m^3 (m^2 per cycle/m), at
/// [`ISO_8608_N0`]. Each class is 4 times the previous (2 times in RMS).
pub const ISO_8608: [(&str, f64); 8] = [
    ("A", 16e-6),
    ("B", 64e-6),
    ("C", 256e-6),
    ("D", 1024e-6),
    ("E", 4096e-6),
    ("F", 16384e-6),
    ("G", 65536e-6),
    ("H", 262144e-6),
];

/// The reference spatial frequency of ISO 8608, cycle/m.
pub const ISO_8608_N0: f64 = 0.1;

/// The variance sigma^2 of the first-order road of roughness `a` (1/m) that matches the
/// ISO 8608 class `class` ("A" to "H"): its one-sided spatial PSD
/// `4 sigma^2 a / (a^2 + 4 pi^2 n^2)` tends to `sigma^2 a / (pi^2 n^2)` for
/// `n >> a / 2 pi`, which equals the class's `Gd(n0) (n / n0)^-2` for
/// `sigma^2 = pi^2 Gd(n0) n0^2 / a`. Below `n ~ a / 2 pi` the first-order road is flat where
/// the class keeps rising: the fit's PSD is `4 pi^2 n^2 / (a^2 + 4 pi^2 n^2)` of the class's,
/// at a = 0.15 1/m 0.81 at n = 0.05, 0.95 at n0 = 0.1 and 0.995 at 0.5 cycle/m (the band of
/// the body and wheel modes at 20 m/s). `None` for an unknown class.
pub fn iso_8608_variance(class: &str, roughness: f64) -> Option<f64> {
    let (_, gd) = ISO_8608
        .iter()
        .find(|(c, _)| c.eq_ignore_ascii_case(class))?;
    let pi = std::f64::consts::PI;
    Some(pi * pi * gd * ISO_8608_N0 * ISO_8608_N0 / roughness)
}

#[cfg(test)]
mod tests {
    use crate::Params;

    #[test]
    fn iso_8608_classes_fit_the_spatial_psd_asymptotically() {
        use super::{iso_8608_variance, ISO_8608, ISO_8608_N0};
        let pi = std::f64::consts::PI;
        let a = 0.15;
        for (class, gd) in ISO_8608 {
            let s2 = iso_8608_variance(class, a).unwrap();
            // The first-order road's one-sided spatial PSD against the class's line:
            // equal as n grows, and the ratio of docs/model.md at n0.
            let road = |n: f64| 4.0 * s2 * a / (a * a + 4.0 * pi * pi * n * n);
            let iso = |n: f64| gd * (n / ISO_8608_N0).powi(-2);
            assert!((road(100.0) / iso(100.0) - 1.0).abs() < 1e-6, "{class}");
            let at_n0 = 4.0 * pi * pi * 0.01 / (a * a + 4.0 * pi * pi * 0.01);
            assert!((road(ISO_8608_N0) / iso(ISO_8608_N0) - at_n0).abs() < 1e-12);
        }
        // docs: the paper's road (a = 0.15, sigma^2 = 9e-6) has Gd(n0) = 13.7e-6 m^3, just
        // below class A's 16e-6: class A gives a little more, class B four times that.
        let a_class = iso_8608_variance("A", a).unwrap();
        assert!((a_class / 9e-6 - 16.0 / 13.68).abs() < 0.01);
        assert_eq!(iso_8608_variance("b", a), Some(4.0 * a_class));
        assert_eq!(iso_8608_variance("Z", a), None);
    }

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
