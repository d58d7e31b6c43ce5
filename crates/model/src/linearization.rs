//! Equivalent (statistical) linearization of the quadratic damper and the Bouc-Wen spring
//! for a zero-mean Gaussian response (docs/model.md section 3).
//!
//! The coefficients are expectations of the derivatives of the non-linear terms over the
//! joint Gaussian of `(q', z)` (Atalik & Utku 1976):
//!
//! ```text
//! c_eq = 2 sqrt(2/pi) c1 sigma_q'
//! c_h  = E[d g / d q'] = gamma E[sgn(q') z |z|^(n-1)] + eta E[|z|^n] - A
//! k_h  = E[d g / d z]  = n gamma E[|q'| |z|^(n-1)] + n eta E[q' sgn(z) |z|^(n-1)]
//! ```
//!
//! with `g = gamma |q'| z |z|^(n-1) + eta q' |z|^n - A q'` and `z' = -g`. For n = 1 these are
//! Wen's closed forms (paper eqs. 14-15). For any n >= 1 each expectation is of a function
//! homogeneous of degree n, so in polar coordinates it factors into the radial moment
//! `E[r^n] = 2^(n/2) Gamma(1 + n/2)` and an angular mean, computed by Gauss-Legendre
//! quadrature between the kinks of the integrand (where q' or z changes sign), with an
//! end-point-clustering map that tames the `|z|^(n-1)` cusp.
//!
//! ## Reference
//!
//! - Y. K. Wen, "Equivalent linearization for hysteretic systems under random excitation",
//!   J. Appl. Mech. 47, 1980.
//! - T. T. Baber and Y. K. Wen, "Random vibration of hysteretic, degrading systems", J. Eng.
//!   Mech. Div. 107, 1981.

use std::f64::consts::{FRAC_2_PI, LN_2, PI};
use std::sync::OnceLock;

use crate::params::{Hysteresis, Vehicle};

/// The equivalent linear coefficients of one design point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equivalent {
    /// Equivalent viscous damping of the quadratic damper, N s/m.
    pub c_eq: f64,
    /// Bouc-Wen: coefficient of q' in `z' + c_h q' + k_h z = 0` (dimensionless).
    pub c_h: f64,
    /// Bouc-Wen: coefficient of z, 1/s.
    pub k_h: f64,
}

/// Second-order statistics of the suspension's relative velocity and hysteretic variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// sigma_q', m/s.
    pub sigma_rate: f64,
    /// sigma_z, m.
    pub sigma_z: f64,
    /// E[q' z], m^2/s.
    pub cross: f64,
}

/// `c_eq`, `c_h`, `k_h` from the moments.
pub fn equivalent(vehicle: &Vehicle, hysteresis: &Hysteresis, m: &Moments) -> Equivalent {
    let c_eq = 2.0 * FRAC_2_PI.sqrt() * vehicle.quadratic_damping * m.sigma_rate;
    let (c_h, k_h) = bouc_wen(hysteresis, m);
    Equivalent { c_eq, c_h, k_h }
}

/// `(c_h, k_h)` of the Bouc-Wen element.
pub fn bouc_wen(h: &Hysteresis, m: &Moments) -> (f64, f64) {
    let (sx, sz) = (m.sigma_rate.max(0.0), m.sigma_z.max(0.0));
    let rho = if sx > 0.0 && sz > 0.0 {
        (m.cross / (sx * sz)).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let n = h.exponent;
    if n == 1.0 {
        let s = FRAC_2_PI.sqrt();
        // rho * sigma_z = E[q'z] / sigma_q' and rho * sigma_q' = E[q'z] / sigma_z.
        let c_h = s * (h.gamma * rho * sz + h.eta * sz) - h.amplitude;
        let k_h = s * (h.eta * rho * sx + h.gamma * sx);
        return (c_h, k_h);
    }
    let ln_radial = 0.5 * n * LN_2 + ln_gamma(1.0 + 0.5 * n);
    if ln_radial >= RADIAL_LN_LIMIT {
        return bouc_wen_in_logarithms(h, sx, sz, rho, ln_radial);
    }
    let e = standard_moments(n, rho);
    let szn1 = sz.powf(n - 1.0);
    let c_h = h.gamma * szn1 * sz * e.sgn_x_z + h.eta * szn1 * sz * e.abs_z - h.amplitude;
    let k_h = n * sx * szn1 * (h.gamma * e.abs_x_z + h.eta * e.x_sgn_z);
    (c_h, k_h)
}

/// `ln E[r^n]` above which [`bouc_wen`] forms its products in logarithms: the radial
/// moment `2^(n/2) Gamma(1 + n/2)` overflows near n = 300 (e^709), while `sigma_z^(n - 1)`
/// of a response below a metre underflows, and their product would be `inf * 0 = NaN`
/// (`hysteresis.n = 1000` gave `c_h = NaN`). Below it the direct products are exact enough
/// and unchanged.
const RADIAL_LN_LIMIT: f64 = 600.0;

/// [`bouc_wen`] for a huge exponent: each term `coefficient * E[r^n] / (2 pi) * angular
/// sum * sigma^power` as one exponential of a sum of logarithms, so that it is 0, finite or
/// infinite but never NaN.
fn bouc_wen_in_logarithms(
    h: &Hysteresis,
    sx: f64,
    sz: f64,
    rho: f64,
    ln_radial: f64,
) -> (f64, f64) {
    let n = h.exponent;
    let sums = angular_sums(n, rho);
    let term = |coefficient: f64, sum: f64, ln_rest: f64| -> f64 {
        if coefficient == 0.0 || sum == 0.0 {
            return 0.0;
        }
        let ln = coefficient.ln() + sum.abs().ln() + ln_radial - (2.0 * PI).ln() + ln_rest;
        sum.signum() * ln.exp()
    };
    let ln_c = n * sz.ln();
    let ln_k = n.ln() + sx.ln() + (n - 1.0) * sz.ln();
    let c_h = term(h.gamma, sums[0], ln_c) + term(h.eta, sums[1], ln_c) - h.amplitude;
    let k_h = term(h.gamma, sums[2], ln_k) + term(h.eta, sums[3], ln_k);
    (c_h, k_h)
}

/// `c_h` of a non-hysteretic element (gamma = 0) whose `z = -c_h q` exactly: the root of
/// `c_h = eta E[|z|^n] - A` with `sigma_z = |c_h| sigma_q`, i.e. of
/// `A - c = eta mu_n sigma_q^n c^n` for `c = -c_h` in `[0, A]`, where
/// `mu_n = E|Z|^n = 2^(n/2) Gamma((n + 1)/2) / sqrt(pi)`. The left side falls and the right
/// side rises in `c`, so the root is unique; it is what the fixed-point iteration of
/// `c_h` converges to, found without iterating a map whose slope `n eta mu_n sigma_q^n
/// c^(n-1)` is far above one when `eta sigma_q >> 1`.
pub fn algebraic_c_h(h: &Hysteresis, sigma_q: f64) -> f64 {
    let n = h.exponent;
    let mu = 2f64.powf(0.5 * n) * gamma_fn(0.5 * (n + 1.0)) / PI.sqrt();
    let k = h.eta * mu * sigma_q.max(0.0).powf(n);
    if !(k > 0.0 && k.is_finite()) {
        return -h.amplitude;
    }
    let g = |c: f64| k * c.powf(n) + c - h.amplitude;
    // Bisection on [0, A] safeguarding Newton.
    let (mut lo, mut hi) = (0.0, h.amplitude);
    let mut c = h.amplitude / (1.0 + k * h.amplitude.powf(n - 1.0));
    for _ in 0..100 {
        let gc = g(c);
        if gc > 0.0 {
            hi = c;
        } else {
            lo = c;
        }
        let dg = n * k * c.powf(n - 1.0) + 1.0;
        let mut next = c - gc / dg;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - c).abs() <= 1e-15 * h.amplitude {
            c = next;
            break;
        }
        c = next;
    }
    -c
}

/// Expectations over a standard bivariate normal `(X, Z)` with correlation `rho`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandardMoments {
    /// E[sgn(X) Z |Z|^(n-1)].
    pub sgn_x_z: f64,
    /// E[|Z|^n].
    pub abs_z: f64,
    /// E[|X| |Z|^(n-1)].
    pub abs_x_z: f64,
    /// E[X sgn(Z) |Z|^(n-1)].
    pub x_sgn_z: f64,
}

/// The four expectations for exponent `n >= 1`, by polar factorization. For n above
/// about 300 the radial moment overflows, and a non-zero expectation is infinite.
pub fn standard_moments(n: f64, rho: f64) -> StandardMoments {
    let radial = 2f64.powf(0.5 * n) * gamma_fn(1.0 + 0.5 * n);
    let acc = angular_sums(n, rho);
    let f = radial / (2.0 * PI);
    // An angular sum of exactly zero (rho = 0) stays zero when the radial factor overflows.
    let scaled = |a: f64| {
        if a == 0.0 && !f.is_finite() {
            0.0
        } else {
            f * a
        }
    };
    StandardMoments {
        sgn_x_z: scaled(acc[0]),
        abs_z: scaled(acc[1]),
        abs_x_z: scaled(acc[2]),
        x_sgn_z: scaled(acc[3]),
    }
}

/// The angular integrals over `t` in `[0, 2 pi)` of `sgn(X) Z |Z|^(n-1)`, `|Z|^n`,
/// `|X| |Z|^(n-1)` and `X sgn(Z) |Z|^(n-1)` on the unit circle (`X = cos t`,
/// `Z = cos(t - phi)`); each is at most `2 pi` in magnitude.
fn angular_sums(n: f64, rho: f64) -> [f64; 4] {
    let rho = rho.clamp(-1.0, 1.0);
    let s = (1.0 - rho * rho).max(0.0).sqrt();
    // X = cos t, Z = rho cos t + s sin t = cos(t - phi) with phi = atan2(s, rho).
    let phi = s.atan2(rho);
    // Kinks: X = 0 at pi/2, 3pi/2; Z = 0 at phi +- pi/2.
    let mut cuts = vec![
        0.0,
        0.5 * PI,
        1.5 * PI,
        2.0 * PI,
        (phi + 0.5 * PI).rem_euclid(2.0 * PI),
        (phi + 1.5 * PI).rem_euclid(2.0 * PI),
    ];
    cuts.sort_by(f64::total_cmp);
    cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
    let (nodes, weights) = gauss_legendre();
    let mut acc = [0.0_f64; 4];
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b - a <= 0.0 {
            continue;
        }
        for (&x, &wt) in nodes.iter().zip(weights) {
            // u in (0, 1), mapped twice through u -> (1 - cos(pi u)) / 2, which clusters
            // nodes at both ends where |Z|^(n-1) has its cusp.
            let u = 0.5 * (x + 1.0);
            let (u1, d1) = (0.5 * (1.0 - (PI * u).cos()), 0.5 * PI * (PI * u).sin());
            let (u2, d2) = (0.5 * (1.0 - (PI * u1).cos()), 0.5 * PI * (PI * u1).sin());
            let t = a + (b - a) * u2;
            let jac = 0.5 * wt * d1 * d2 * (b - a);
            let xv = t.cos();
            let zv = (t - phi).cos();
            let az = zv.abs();
            let azn1 = az.powf(n - 1.0);
            acc[0] += jac * xv.signum() * zv * azn1;
            acc[1] += jac * az * azn1;
            acc[2] += jac * xv.abs() * azn1;
            acc[3] += jac * xv * zv.signum() * azn1;
        }
    }
    acc
}

/// Nodes and weights of 48-point Gauss-Legendre quadrature on [-1, 1], computed once.
fn gauss_legendre() -> (&'static [f64], &'static [f64]) {
    const ORDER: usize = 48;
    static RULE: OnceLock<(Vec<f64>, Vec<f64>)> = OnceLock::new();
    let (x, w) = RULE.get_or_init(|| {
        let mut x = vec![0.0; ORDER];
        let mut w = vec![0.0; ORDER];
        for i in 0..ORDER {
            // Newton's method on P_n from the Chebyshev-like initial guess.
            let mut z = (PI * (i as f64 + 0.75) / (ORDER as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, z);
                for k in 2..=ORDER {
                    let kf = k as f64;
                    let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                    p0 = p1;
                    p1 = p2;
                }
                dp = ORDER as f64 * (z * p1 - p0) / (z * z - 1.0);
                let dz = p1 / dp;
                z -= dz;
                if dz.abs() < 1e-16 {
                    break;
                }
            }
            x[i] = z;
            w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        }
        (x, w)
    });
    (x, w)
}

/// The coefficients of the Lanczos approximation (g = 7, 9 terms).
const LANCZOS_G: f64 = 7.0;
const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// The Gamma function for positive arguments (Lanczos, g = 7, 9 terms; relative error
/// below 1e-15 on the range used here); `inf` where it overflows (above x = 171.6).
pub fn gamma_fn(x: f64) -> f64 {
    if x < 0.5 {
        return PI / ((PI * x).sin() * gamma_fn(1.0 - x));
    }
    if x > LANCZOS_DIRECT_MAX {
        return ln_gamma(x).exp();
    }
    let x = x - 1.0;
    let (t, a) = lanczos(x);
    (2.0 * PI).sqrt() * t.powf(x + 0.5) * (-t).exp() * a
}

/// The largest argument at which [`gamma_fn`] evaluates the Lanczos form directly: above
/// it `t^(x - 1/2)` overflows before `e^-t` brings it back (inf * 0 = NaN from x = 143).
const LANCZOS_DIRECT_MAX: f64 = 140.0;

/// `ln Gamma(x)` for `x >= 0.5`, finite where `Gamma(x)` overflows (above x = 171).
pub fn ln_gamma(x: f64) -> f64 {
    let (t, a) = lanczos(x - 1.0);
    0.5 * (2.0 * PI).ln() + (x - 0.5) * t.ln() - t + a.ln()
}

/// `t = x + g + 1/2` and the Lanczos series at `x` (for `Gamma(x + 1)`).
fn lanczos(x: f64) -> (f64, f64) {
    let mut a = LANCZOS[0];
    let t = x + LANCZOS_G + 0.5;
    for (i, c) in LANCZOS.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    (t, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algebraic_c_h_solves_its_equation() {
        for n in [1.0, 2.0, 3.0] {
            for (eta, sq) in [(0.0, 1e-3), (0.5, 4e-3), (1e4, 4e-3), (1e4, 1e-1)] {
                let h = Hysteresis {
                    alpha: 0.2,
                    gamma: 0.0,
                    eta,
                    amplitude: 1.5,
                    exponent: n,
                };
                let c_h = algebraic_c_h(&h, sq);
                // c_h = eta E|z|^n - A with sigma_z = |c_h| sigma_q (bouc_wen at gamma = 0).
                let m = Moments {
                    sigma_rate: 0.1,
                    sigma_z: c_h.abs() * sq,
                    cross: 0.0,
                };
                let (back, k_h) = bouc_wen(&h, &m);
                assert!(
                    (back - c_h).abs() <= 1e-12 * h.amplitude,
                    "n {n} eta {eta}: {c_h} vs {back}"
                );
                assert!(k_h.abs() <= 1e-12, "k_h {k_h}");
                assert!(c_h < 0.0 && c_h >= -h.amplitude);
            }
        }
    }

    #[test]
    fn gamma_function_known_values() {
        // 170! = 7.257415615307998e306 (C99 tgamma), past the direct form's range.
        assert!((gamma_fn(171.0) / 7.257_415_615_307_998e306 - 1.0).abs() < 1e-12);
        assert_eq!(gamma_fn(172.0), f64::INFINITY);
        assert_eq!(gamma_fn(1e6), f64::INFINITY);
        assert!((gamma_fn(1.0) - 1.0).abs() < 1e-14);
        assert!((gamma_fn(0.5) - PI.sqrt()).abs() < 1e-14);
        assert!((gamma_fn(5.0) - 24.0).abs() < 1e-12);
        assert!((gamma_fn(2.5) - 1.329_340_388_179_137).abs() < 1e-14);
    }

    #[test]
    fn quadrature_matches_closed_forms_at_n_1() {
        for rho in [-0.99, -0.5, 0.0, 0.3, 0.9, 1.0] {
            let e = standard_moments(1.0, rho);
            let s = FRAC_2_PI.sqrt();
            // E[sgn X Z] = sqrt(2/pi) rho, E|Z| = sqrt(2/pi), E|X| = sqrt(2/pi),
            // E[X sgn Z] = sqrt(2/pi) rho.
            assert!((e.sgn_x_z - s * rho).abs() < 1e-12, "rho {rho}: {e:?}");
            assert!((e.abs_z - s).abs() < 1e-12);
            assert!((e.abs_x_z - s).abs() < 1e-12);
            assert!((e.x_sgn_z - s * rho).abs() < 1e-12);
        }
    }

    #[test]
    fn quadrature_matches_absolute_moments_at_any_n() {
        // E|Z|^n = 2^(n/2) Gamma((n+1)/2) / sqrt(pi); at rho = 0, E[|X||Z|^(n-1)] factors.
        for n in [1.0, 1.3, 1.5, 2.0, 2.7, 3.0] {
            let e = standard_moments(n, 0.4);
            let exact = 2f64.powf(0.5 * n) * gamma_fn(0.5 * (n + 1.0)) / PI.sqrt();
            assert!(
                (e.abs_z - exact).abs() < 1e-9 * exact,
                "n {n}: {} vs {exact}",
                e.abs_z
            );
            let e0 = standard_moments(n, 0.0);
            let m1 = FRAC_2_PI.sqrt();
            let mn1 = 2f64.powf(0.5 * (n - 1.0)) * gamma_fn(0.5 * n) / PI.sqrt();
            assert!((e0.abs_x_z - m1 * mn1).abs() < 1e-9, "n {n}");
            assert!(e0.sgn_x_z.abs() < 1e-12 && e0.x_sgn_z.abs() < 1e-12);
        }
    }

    #[test]
    fn ln_gamma_matches_the_gamma_function_and_a_known_value() {
        for x in [0.5, 1.0, 1.5, 2.5, 7.3, 40.0, 170.5] {
            let direct = gamma_fn(x).ln();
            assert!(
                (ln_gamma(x) - direct).abs() <= 1e-13 * direct.abs().max(1.0),
                "x {x}"
            );
        }
        // ln(1000!) = 5912.128178488163 (C99 lgamma; Gamma(1001) itself overflows).
        assert!((ln_gamma(1001.0) - 5_912.128_178_488_163).abs() <= 1e-9);
    }

    #[test]
    fn huge_exponents_give_no_nan() {
        // hysteresis.n = 1000 gave c_h = NaN: E[r^n] overflowed while sigma_z^(n-1)
        // underflowed. Now the products are 0 or inf as the numbers dictate.
        let m = Moments {
            sigma_rate: 0.05,
            sigma_z: 6e-3,
            cross: 1e-4,
        };
        for n in [300.0, 1000.0, 1e6] {
            let h = Hysteresis {
                alpha: 0.2,
                gamma: 0.5,
                eta: 0.5,
                amplitude: 1.5,
                exponent: n,
            };
            let (c_h, k_h) = bouc_wen(&h, &m);
            assert!(!c_h.is_nan() && !k_h.is_nan(), "n {n}: {c_h} {k_h}");
            let e = standard_moments(n, 0.3);
            let all = [e.sgn_x_z, e.abs_z, e.abs_x_z, e.x_sgn_z];
            assert!(all.iter().all(|v| !v.is_nan()), "n {n}: {e:?}");
        }
        // n = 1000 at sigma_z = 6 mm: the Bouc-Wen terms vanish, z' = A q'.
        let h = Hysteresis {
            alpha: 0.2,
            gamma: 0.5,
            eta: 0.5,
            amplitude: 1.5,
            exponent: 1000.0,
        };
        assert_eq!(bouc_wen(&h, &m), (-1.5, 0.0));
    }

    #[test]
    fn products_in_logarithms_match_the_direct_ones() {
        // Below the limit both forms are valid; they agree to rounding.
        let m = Moments {
            sigma_rate: 0.05,
            sigma_z: 2.0,
            cross: -0.03,
        };
        for n in [1.5, 3.0, 20.0, 200.0] {
            let h = Hysteresis {
                alpha: 0.2,
                gamma: 0.7,
                eta: 0.4,
                amplitude: 1.5,
                exponent: n,
            };
            let (c_h, k_h) = bouc_wen(&h, &m);
            let rho = m.cross / (m.sigma_rate * m.sigma_z);
            let ln_radial = 0.5 * n * LN_2 + ln_gamma(1.0 + 0.5 * n);
            let (c_log, k_log) =
                bouc_wen_in_logarithms(&h, m.sigma_rate, m.sigma_z, rho, ln_radial);
            assert!(
                (c_h - c_log).abs() <= 1e-12 * c_h.abs(),
                "n {n}: {c_h} {c_log}"
            );
            assert!(
                (k_h - k_log).abs() <= 1e-12 * k_h.abs(),
                "n {n}: {k_h} {k_log}"
            );
        }
    }

    #[test]
    fn n_2_moment_by_conditioning() {
        // X = rho Z + s W with W independent of Z, so E[X sgn(Z) |Z|] = E[X Z] = rho.
        for rho in [-0.7, 0.0, 0.5, 0.95] {
            let e = standard_moments(2.0, rho);
            assert!((e.x_sgn_z - rho).abs() < 1e-10, "rho {rho}: {}", e.x_sgn_z);
        }
    }
}
