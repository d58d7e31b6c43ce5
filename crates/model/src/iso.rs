//! The outputs ride engineers report (docs/model.md section 9): ISO 2631-1 frequency-weighted
//! vertical acceleration (weighting Wk), the dynamic tyre load over the static wheel load,
//! and the probability that the tyre lifts off.
//!
//! The weighted acceleration is exact: the sprung-mass acceleration, a linear output of
//! the closed-loop state, drives a realization of Wk (a cascade of its four second-order
//! sections, each in controllable canonical form: well conditioned, where one eighth-order
//! transfer function would put the 100 Hz pole pair against the 0.4 Hz one), and the
//! stationary covariance of the augmented state solves one larger Lyapunov equation. For the
//! quarter car's orders the variance is computed in Wk's modes instead, its partial
//! fractions over the sections' poles (residues from the factored form, so the spread of
//! the poles costs no accuracy), and checked against that equation.
//!
//! ## Reference
//!
//! - ISO 2631-1:1997, Mechanical vibration and shock: evaluation of human exposure to
//!   whole-body vibration, Annex A (weighting Wk by its rational filters).

use nalgebra::{Complex, DMatrix};
use ridelab_solver::{lyap, LyapSettings, SolverError};

/// Standard gravity, m/s^2 (the static wheel load is (M + m) g).
pub const GRAVITY: f64 = 9.80665;

/// One second-order section `(b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub b: [f64; 3],
    pub a: [f64; 2],
}

impl Section {
    /// `H(s)` at `s`.
    pub fn at(&self, s: Complex<f64>) -> Complex<f64> {
        let [b2, b1, b0] = self.b;
        let [a1, a0] = self.a;
        (s * s * b2 + s * b1 + b0) / (s * s + s * a1 + a0)
    }
}

/// The four sections of Wk (ISO 2631-1 Annex A): band-limiting high-pass (f1 = 0.4 Hz) and
/// low-pass (f2 = 100 Hz), both Q1 = 1/sqrt(2); the acceleration-velocity transition
/// (f3 = f4 = 12.5 Hz, Q4 = 0.63); the upward step (f5 = 2.37 Hz, f6 = 3.35 Hz,
/// Q5 = Q6 = 0.91).
pub fn wk_sections() -> [Section; 4] {
    let w = |f: f64| 2.0 * std::f64::consts::PI * f;
    let (w1, w2, w3, w4, w5, w6) = (w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35));
    let q1 = std::f64::consts::FRAC_1_SQRT_2;
    let (q4, q5, q6) = (0.63, 0.91, 0.91);
    [
        Section {
            b: [1.0, 0.0, 0.0],
            a: [w1 / q1, w1 * w1],
        },
        Section {
            b: [0.0, 0.0, w2 * w2],
            a: [w2 / q1, w2 * w2],
        },
        // (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2), times w4^2 / w4^2.
        Section {
            b: [0.0, w4 * w4 / w3, w4 * w4],
            a: [w4 / q4, w4 * w4],
        },
        Section {
            b: [1.0, w5 / q5, w5 * w5],
            a: [w6 / q6, w6 * w6],
        },
    ]
}

/// |Wk| at frequency `f` in Hz.
pub fn wk_magnitude(f: f64) -> f64 {
    let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
    wk_sections()
        .iter()
        .fold(Complex::new(1.0, 0.0), |h, sec| h * sec.at(s))
        .norm()
}

/// `x' = A x + noise` augmented with the Wk cascade driven by `c x`: the augmented matrix
/// (the state first, then each section's two states) and the output row of the cascade.
fn augmented(a: &DMatrix<f64>, c: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
    let (big, _, out) = cascade(a, None, c, 0.0);
    (big, out)
}

/// The plant `x' = A x + G u` augmented with the Wk cascade driven by the output
/// `c x + d u` (frequency-shaped control, docs/model.md section 7): the augmented
/// `A`, `G` and the row of the weighted output over the augmented state. The weighted
/// output has no feedthrough from `u`: Wk's low-pass section is strictly proper.
///
/// # Panics
///
/// If `g` is not a column of `a`'s order.
pub fn shaped_plant(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &[f64],
    d: f64,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
    assert_eq!(
        (g.nrows(), g.ncols()),
        (a.nrows(), 1),
        "G is a column of A's order"
    );
    cascade(a, Some(g), c, d)
}

/// The order of the Wk cascade's realization.
pub const FILTER_STATES: usize = 8;

/// [`augmented`] and [`shaped_plant`]: the cascade's input and output tracked as rows over
/// the augmented state and a coefficient of `u` (zero without an input).
fn cascade(
    a: &DMatrix<f64>,
    g: Option<&DMatrix<f64>>,
    c: &[f64],
    d: f64,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
    let n = a.nrows();
    let sections = wk_sections();
    let m = n + 2 * sections.len();
    let mut big = DMatrix::<f64>::zeros(m, m);
    big.view_mut((0, 0), (n, n)).copy_from(a);
    let mut big_g = DMatrix::<f64>::zeros(m, 1);
    if let Some(g) = g {
        big_g.view_mut((0, 0), (n, 1)).copy_from(g);
    }
    // The input of each section as a row over the augmented state and a coefficient of u:
    // first the acceleration `c x + d u`, then each section's output `C z + D input`.
    let mut input = vec![0.0; m];
    input[..n].copy_from_slice(c);
    let mut input_u = d;
    for (k, sec) in sections.iter().enumerate() {
        let z = n + 2 * k;
        let [b2, b1, b0] = sec.b;
        let [a1, a0] = sec.a;
        // z1' = z2; z2' = -a0 z1 - a1 z2 + input.
        big[(z, z + 1)] = 1.0;
        big[(z + 1, z)] = -a0;
        big[(z + 1, z + 1)] = -a1;
        for (j, &v) in input.iter().enumerate() {
            big[(z + 1, j)] += v;
        }
        big_g[(z + 1, 0)] += input_u;
        // y = (b0 - b2 a0) z1 + (b1 - b2 a1) z2 + b2 input.
        let mut output: Vec<f64> = input.iter().map(|v| b2 * v).collect();
        output[z] += b0 - b2 * a0;
        output[z + 1] += b1 - b2 * a1;
        input = output;
        input_u *= b2;
    }
    debug_assert_eq!(input_u, 0.0, "Wk is strictly proper");
    (big, big_g, input)
}

/// The stationary variance of the output `c x` of `x' = A x + noise` (whose covariance
/// `p` solves `A P + P A' + W = 0`) passed through Wk.
///
/// Solved in Wk's modes ([`wk_modes`]): Wk is a sum of eight first-order filters
/// `r_i / (s - lambda_i)` (its poles are distinct), so the weighted output's variance needs
/// only each mode's cross-covariance with the state (one complex system of order n per
/// conjugate pair of poles) and a closed form for the modes' covariances: a small fraction
/// of the work of the augmented Lyapunov equation ([`weighted_variance_by_lyapunov`], which
/// the tests check it against). Orders up to [`MAX_MODAL_ORDER`] are solved on the stack
/// ([`weighted_variance_of`]); larger systems take the augmented Lyapunov equation.
///
/// # Errors
///
/// `SolverError::SingularLyapunov` should a mode's system be singular (a pole of Wk against
/// an eigenvalue of `-A`: never for a stable `A`).
pub fn weighted_variance(
    a: &DMatrix<f64>,
    p: &DMatrix<f64>,
    c: &[f64],
) -> Result<f64, SolverError> {
    fn on_stack<const N: usize>(
        a: &DMatrix<f64>,
        p: &DMatrix<f64>,
        c: &[f64],
    ) -> Result<f64, SolverError> {
        let a: [[f64; N]; N] = std::array::from_fn(|r| std::array::from_fn(|k| a[(r, k)]));
        let p: [[f64; N]; N] = std::array::from_fn(|r| std::array::from_fn(|k| p[(r, k)]));
        weighted_variance_of(&a, &p, &std::array::from_fn(|i| c[i]))
    }
    match a.nrows() {
        1 => on_stack::<1>(a, p, c),
        2 => on_stack::<2>(a, p, c),
        3 => on_stack::<3>(a, p, c),
        4 => on_stack::<4>(a, p, c),
        5 => on_stack::<5>(a, p, c),
        6 => on_stack::<6>(a, p, c),
        _ => weighted_variance_by_lyapunov_of(a, p, c),
    }
}

/// The largest order [`weighted_variance`] solves in modes on the stack (the quarter car's
/// six states).
pub const MAX_MODAL_ORDER: usize = 6;

/// [`weighted_variance`] on row-major arrays of order `N <= MAX_MODAL_ORDER`.
///
/// # Errors
///
/// As [`weighted_variance`].
///
/// # Panics
///
/// If `N` is 0 or above [`MAX_MODAL_ORDER`].
pub fn weighted_variance_of<const N: usize>(
    a: &[[f64; N]; N],
    p: &[[f64; N]; N],
    c: &[f64; N],
) -> Result<f64, SolverError> {
    assert!(
        (1..=MAX_MODAL_ORDER).contains(&N),
        "the modal solution takes orders 1 to {MAX_MODAL_ORDER}, not {N}"
    );
    modal(a, p, c).ok_or(SolverError::SingularLyapunov {
        re_i: 0.0,
        im_i: 0.0,
        re_j: 0.0,
        im_j: 0.0,
    })
}

/// Wk in partial fractions, `Wk(s) = sum_i r_i / (s - lambda_i)` over its eight poles
/// (four conjugate pairs, one per section; Wk is strictly proper, relative degree 3, and its
/// poles are distinct): `(lambda_i, r_i)` for the pole of positive imaginary part of each
/// pair, the other being the conjugate. Each residue is the product of the sections'
/// numerators over the product of the pole's distances to the other seven poles, all from
/// the factored form (no polynomial is expanded).
fn wk_modes() -> &'static [(Complex<f64>, Complex<f64>); FILTER_STATES / 2] {
    static MODES: std::sync::OnceLock<[(Complex<f64>, Complex<f64>); FILTER_STATES / 2]> =
        std::sync::OnceLock::new();
    MODES.get_or_init(|| {
        let sections = wk_sections();
        let poles: Vec<Complex<f64>> = sections
            .iter()
            .flat_map(|sec| {
                let [a1, a0] = sec.a;
                // s^2 + a1 s + a0 with a1^2 < 4 a0 (every section of Wk is underdamped).
                let (re, im) = (-0.5 * a1, (a0 - 0.25 * a1 * a1).sqrt());
                [Complex::new(re, im), Complex::new(re, -im)]
            })
            .collect();
        std::array::from_fn(|k| {
            let lambda = poles[2 * k];
            let numerator = sections.iter().fold(Complex::new(1.0, 0.0), |acc, sec| {
                let [b2, b1, b0] = sec.b;
                acc * ((lambda * b2 + b1) * lambda + b0)
            });
            let distance = poles
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != 2 * k)
                .fold(Complex::new(1.0, 0.0), |acc, (_, &mu)| acc * (lambda - mu));
            (lambda, numerator / distance)
        })
    })
}

/// The weights of the variance's closed form, one per pole of [`wk_modes`]: `D_k = sum_j
/// r_k conj(r_j) / (lambda_k + conj(lambda_j))` over all eight poles j. With `h_i = g_i c`
/// the variance `sum_ij r_i conj(r_j) E[xi_i conj(xi_j)]`, `E[xi_i conj(xi_j)] = -(h_i +
/// conj(h_j)) / (lambda_i + conj(lambda_j))`, is `-2 Re sum_i h_i D_i` (the (i, j) and (j,
/// i) weights are conjugates), and as the conjugate poles have the conjugate `h` and `D`,
/// `-4 Re sum_k h_k D_k` over the four of positive imaginary part: the same sum as the 64
/// terms, rearranged, with the divisions by the poles' sums done once.
fn wk_weights() -> &'static [Complex<f64>; FILTER_STATES / 2] {
    static WEIGHTS: std::sync::OnceLock<[Complex<f64>; FILTER_STATES / 2]> =
        std::sync::OnceLock::new();
    WEIGHTS.get_or_init(|| {
        let all: Vec<(Complex<f64>, Complex<f64>)> = wk_modes()
            .iter()
            .flat_map(|&(l, r)| [(l, r), (l.conj(), r.conj())])
            .collect();
        wk_modes().map(|(l, r)| {
            all.iter()
                .map(|&(mu, q)| r * q.conj() / (l + mu.conj()))
                .sum()
        })
    })
}

/// The modal solution of [`weighted_variance`]: with `Wk = sum_i r_i / (s - lambda_i)` the
/// weighted output is `sum_i r_i xi_i`, `xi_i' = lambda_i xi_i + c x`. The cross-covariances
/// `g_i = E[xi_i x']` solve `(A + lambda_i I) g_i = -P c` (one complex system of order N per
/// conjugate pair), the modes' covariances are `E[xi_i conj(xi_j)] = -(g_i c + conj(g_j c)) /
/// (lambda_i + conj(lambda_j))`, and the variance is `sum_ij r_i conj(r_j) E[xi_i
/// conj(xi_j)]`, summed in the form of [`wk_weights`]. `None` for a singular system or a
/// variance that is not finite.
///
/// Only `h_i = g_i c` is needed, so the four systems are solved on one Hessenberg form
/// `H = U' A U` (Householder, backward stable): `h_i = -(U' c)' (H + lambda_i I)^-1 (U' P
/// c)`, each an elimination of order N^2 instead of N^3.
fn modal<const N: usize>(a: &[[f64; N]; N], p: &[[f64; N]; N], c: &[f64; N]) -> Option<f64> {
    // P c, the right side shared by every mode.
    let pc: [f64; N] = std::array::from_fn(|i| {
        let mut s = 0.0;
        for (pij, cj) in p[i].iter().zip(c) {
            s += pij * cj;
        }
        s
    });
    let (h, u, v) = hessenberg(a, *c, pc);
    // For each pole of positive imaginary part, h = g c with (A + lambda I) g = -P c, and
    // the variance -4 Re sum_k h_k D_k ([`wk_weights`]).
    let mut sum = 0.0;
    for (&(l, _), weight) in wk_modes().iter().zip(wk_weights()) {
        let mut m: [[Complex<f64>; N]; N] =
            std::array::from_fn(|i| std::array::from_fn(|j| Complex::new(h[i][j], 0.0)));
        for (i, row) in m.iter_mut().enumerate() {
            row[i] += l;
        }
        let mut g: [Complex<f64>; N] = v.map(|x| Complex::new(-x, 0.0));
        if !hessenberg_solve(&mut m, &mut g) {
            return None;
        }
        let mut hk = Complex::new(0.0, 0.0);
        for (gi, ui) in g.iter().zip(&u) {
            hk += gi * ui;
        }
        sum += (hk * weight).re;
    }
    let v = -4.0 * sum;
    v.is_finite().then_some(v.max(0.0))
}

/// The upper Hessenberg form `H = U' A U` by Householder reflections, with `U' x` and `U' y`.
fn hessenberg<const N: usize>(
    a: &[[f64; N]; N],
    mut x: [f64; N],
    mut y: [f64; N],
) -> ([[f64; N]; N], [f64; N], [f64; N]) {
    let mut h = *a;
    for k in 0..N.saturating_sub(2) {
        // The reflection I - 2 w w' / (w' w) that zeros h[k + 2..][k].
        let norm = h[k + 1..]
            .iter()
            .map(|row| row[k] * row[k])
            .sum::<f64>()
            .sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if h[k + 1][k] > 0.0 { -norm } else { norm };
        let mut w = [0.0; N];
        for i in k + 1..N {
            w[i] = h[i][k];
        }
        w[k + 1] -= alpha;
        let ww = w[k + 1..].iter().map(|v| v * v).sum::<f64>();
        if ww == 0.0 {
            continue;
        }
        let scale = 2.0 / ww;
        // From the left: rows k + 1.. of H, and the vectors.
        let mut s = [0.0; N];
        for (row, wi) in h[k + 1..].iter().zip(&w[k + 1..]) {
            for (sj, hij) in s.iter_mut().zip(row) {
                *sj += wi * hij;
            }
        }
        for (row, wi) in h[k + 1..].iter_mut().zip(&w[k + 1..]) {
            for (hij, sj) in row.iter_mut().zip(&s) {
                *hij -= scale * sj * wi;
            }
        }
        for z in [&mut x, &mut y] {
            let s = (k + 1..N).map(|i| w[i] * z[i]).sum::<f64>() * scale;
            for i in k + 1..N {
                z[i] -= s * w[i];
            }
        }
        // From the right: columns k + 1.. of H.
        for row in &mut h {
            let mut s = 0.0;
            for i in k + 1..N {
                s += row[i] * w[i];
            }
            let s = s * scale;
            for i in k + 1..N {
                row[i] -= s * w[i];
            }
        }
        h[k + 1][k] = alpha;
        for row in &mut h[k + 2..] {
            row[k] = 0.0;
        }
    }
    (h, x, y)
}

/// Solves `m y = b` in place (`b` becomes `y`) for an upper Hessenberg `m` by Gaussian
/// elimination with partial pivoting (by the larger modulus of the two rows that have an
/// entry in the column); `false` for a zero (or NaN) pivot.
fn hessenberg_solve<const U: usize>(
    m: &mut [[Complex<f64>; U]; U],
    b: &mut [Complex<f64>; U],
) -> bool {
    for c in 0..U {
        if c + 1 < U && m[c + 1][c].norm_sqr() > m[c][c].norm_sqr() {
            m.swap(c, c + 1);
            b.swap(c, c + 1);
        }
        let size = m[c][c].norm_sqr();
        if size.is_nan() || size == 0.0 {
            return false;
        }
        if c + 1 < U {
            let f = m[c + 1][c] / m[c][c];
            if f != Complex::new(0.0, 0.0) {
                let pivot_row = m[c];
                for j in c + 1..U {
                    let d = f * pivot_row[j];
                    m[c + 1][j] -= d;
                }
                let d = f * b[c];
                b[c + 1] -= d;
            }
        }
    }
    for r in (0..U).rev() {
        let mut s = b[r];
        for j in r + 1..U {
            s -= m[r][j] * b[j];
        }
        b[r] = s / m[r][r];
    }
    true
}

/// [`weighted_variance`] for a system larger than the block solution takes: the noise
/// intensity recovered from `P` (`W = -(A P + P A')`) and the augmented equation.
fn weighted_variance_by_lyapunov_of(
    a: &DMatrix<f64>,
    p: &DMatrix<f64>,
    c: &[f64],
) -> Result<f64, SolverError> {
    let ap = a * p;
    let w = -(&ap + ap.transpose());
    weighted_variance_by_lyapunov(a, &w, c)
}

/// [`weighted_variance`] by the Lyapunov equation of the whole augmented state (order
/// n + 8, noise intensity `w` on the state): the straightforward method, for checks.
///
/// # Errors
///
/// The Lyapunov solver's ([`SolverError`]); `A` must be stable.
pub fn weighted_variance_by_lyapunov(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    c: &[f64],
) -> Result<f64, SolverError> {
    let n = a.nrows();
    let (big, out) = augmented(a, c);
    let m = big.nrows();
    let mut big_w = DMatrix::<f64>::zeros(m, m);
    big_w.view_mut((0, 0), (n, n)).copy_from(w);
    let p = lyap(&big, &big_w, &LyapSettings::default())?.p;
    let mut v = 0.0;
    for i in 0..m {
        for j in 0..m {
            v += out[i] * p[(i, j)] * out[j];
        }
    }
    Ok(v.max(0.0))
}

/// The standard normal distribution function, from the complementary error function
/// (`std` has neither): the Taylor series of erf below 2, the continued fraction of erfc
/// (modified Lentz) above, about 1e-15 relative.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// The dynamic load ratio at which a Gaussian dynamic tyre load lifts the tyre off with
/// probability `p` (the inverse of `Phi(-1 / ratio)`), by bisection on [`normal_cdf`] to
/// rounding level; `None` unless `0 < p < 1/2` (a ratio must be positive and finite).
pub fn load_ratio_of_lift_off(p: f64) -> Option<f64> {
    if !(p > 0.0 && p < 0.5) {
        return None;
    }
    // Phi(x) = p for x in [-40, 0]: Phi(-40) is below every positive double's cdf.
    let (mut lo, mut hi) = (-40.0_f64, 0.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if normal_cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(-1.0 / (0.5 * (lo + hi)))
}

/// The complementary error function.
fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.0 {
        // erf by its Taylor series, then 1 - erf.
        let mut term = x;
        let mut sum = x;
        let x2 = x * x;
        for k in 1..200 {
            term *= -x2 / k as f64;
            let add = term / (2 * k + 1) as f64;
            sum += add;
            if add.abs() < 1e-17 * sum.abs() {
                break;
            }
        }
        return 1.0 - 2.0 / std::f64::consts::PI.sqrt() * sum;
    }
    // Continued fraction erfc(x) = exp(-x^2)/sqrt(pi) * 1/(x + 1/2/(x + 1/(x + 3/2/(x + ...)))),
    // evaluated by the modified Lentz method.
    let tiny = 1e-300;
    let mut f = x;
    let mut c = x;
    let mut d = 0.0;
    for k in 1..500 {
        let a = k as f64 / 2.0;
        d = x + a * d;
        d = if d == 0.0 { tiny } else { d };
        c = x + a / c;
        c = if c == 0.0 { tiny } else { c };
        d = 1.0 / d;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x * x).exp() / std::f64::consts::PI.sqrt() / f
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The modes sum back to the product of the sections, from 0.01 Hz to 1 kHz, to
    /// rounding of the sum's terms (far below 0.4 Hz and above 100 Hz, where |Wk| is small,
    /// the terms cancel; the sum is then good to about 1e-15 of its largest term).
    #[test]
    fn wk_modes_are_its_partial_fractions() {
        for f in [0.01, 0.1, 0.4, 1.0, 2.37, 5.0, 12.5, 30.0, 100.0, 1000.0] {
            let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
            let product = wk_sections()
                .iter()
                .fold(Complex::new(1.0, 0.0), |h, sec| h * sec.at(s));
            let terms: Vec<Complex<f64>> = wk_modes()
                .iter()
                .flat_map(|&(l, r)| [r / (s - l), r.conj() / (s - l.conj())])
                .collect();
            let sum: Complex<f64> = terms.iter().sum();
            let size: f64 = terms.iter().map(|t| t.norm()).sum();
            assert!(
                (sum - product).norm() <= 1e-14 * size,
                "{f} Hz: {sum} vs {product} (terms of total size {size})"
            );
            // Where the acceleration's power lies, the sum is accurate relative to Wk.
            if (0.4..=100.0).contains(&f) {
                assert!((sum - product).norm() <= 1e-13 * product.norm(), "{f} Hz");
            }
        }
    }

    /// The weights' closed form is the sum over the 64 pairs of modes it rearranges, for
    /// any cross-covariances h (the conjugate poles' h being the conjugates).
    #[test]
    fn the_weighted_sum_is_the_sum_over_all_pairs_of_modes() {
        for seed in 0..5u32 {
            let h: Vec<Complex<f64>> = (0..FILTER_STATES / 2)
                .map(|k| {
                    let x = f64::from(seed * 7 + k as u32);
                    Complex::new((0.3 * x).sin() * 1e-3, (1.1 * x).cos() * 2e-3)
                })
                .collect();
            let modes: Vec<(Complex<f64>, Complex<f64>, Complex<f64>)> = wk_modes()
                .iter()
                .zip(&h)
                .flat_map(|(&(l, r), &h)| [(l, r, h), (l.conj(), r.conj(), h.conj())])
                .collect();
            let mut pairs = 0.0;
            for &(li, ri, hi) in &modes {
                for &(lj, rj, hj) in &modes {
                    pairs += (ri * rj.conj() * (-(hi + hj.conj()) / (li + lj.conj()))).re;
                }
            }
            let weighted: f64 = -4.0
                * h.iter()
                    .zip(wk_weights())
                    .map(|(h, d)| (h * d).re)
                    .sum::<f64>();
            assert!(
                (weighted - pairs).abs() <= 1e-12 * pairs.abs(),
                "{weighted} vs {pairs}"
            );
        }
    }

    /// ISO 2631-1 Table 3's |Wk| (x 1000) at one-third-octave frequencies, to the
    /// printed digits.
    #[test]
    fn wk_reproduces_the_standards_table() {
        let table = [
            (0.1, 31.2),
            (0.2, 121.0),
            (0.5, 418.0),
            (1.0, 482.0),
            (2.0, 531.0),
            (4.0, 967.0),
            (5.0, 1039.0),
            (6.3, 1054.0),
            (8.0, 1036.0),
            (10.0, 988.0),
            (16.0, 768.0),
            (31.5, 405.0),
            (80.0, 132.0),
        ];
        for (f, printed) in table {
            let got = 1000.0 * wk_magnitude(f);
            let unit = if printed < 100.0 { 0.1 } else { 1.0 };
            assert!((got - printed).abs() <= unit, "{f} Hz: {got} vs {printed}");
        }
    }

    /// The lift-off limit's load ratio inverts the lift-off probability.
    #[test]
    fn load_ratio_of_lift_off_inverts_phi() {
        for r in [0.1, 0.25, 0.5, 1.0, 3.0] {
            let p = normal_cdf(-1.0 / r);
            let back = load_ratio_of_lift_off(p).unwrap();
            assert!((back / r - 1.0).abs() < 1e-12, "{r}: {back}");
        }
        assert_eq!(load_ratio_of_lift_off(0.0), None);
        assert_eq!(load_ratio_of_lift_off(0.5), None);
        assert_eq!(load_ratio_of_lift_off(f64::NAN), None);
    }

    /// The Hessenberg form's shifted solves against nalgebra's dense complex LU of
    /// `A + lambda I` itself: `c' (A + lambda I)^-1 y` for random matrices of order 6 and
    /// 5 (one with a zero column below the diagonal, which the reduction skips) at the
    /// poles of Wk.
    #[test]
    fn hessenberg_solves_equal_dense_ones() {
        fn check<const N: usize>(uniform: &mut impl FnMut() -> f64, zero_column: bool) {
            let mut a: [[f64; N]; N] = std::array::from_fn(|_| std::array::from_fn(|_| uniform()));
            if zero_column {
                for row in a.iter_mut().skip(1) {
                    row[0] = 0.0;
                }
            }
            let c: [f64; N] = std::array::from_fn(|_| uniform());
            let y: [f64; N] = std::array::from_fn(|_| uniform());
            let (h, u, v) = hessenberg(&a, c, y);
            for (i, row) in h.iter().enumerate() {
                for &x in &row[..i.saturating_sub(1)] {
                    assert_eq!(x, 0.0, "below the subdiagonal");
                }
            }
            for &(l, _) in wk_modes() {
                let dense = nalgebra::DMatrix::<Complex<f64>>::from_fn(N, N, |i, j| {
                    Complex::new(a[i][j], 0.0) + if i == j { l } else { Complex::new(0.0, 0.0) }
                });
                let rhs =
                    nalgebra::DVector::<Complex<f64>>::from_fn(N, |i, _| Complex::new(y[i], 0.0));
                let x = dense.lu().solve(&rhs).expect("regular");
                let want: Complex<f64> = (0..N).map(|i| x[i] * c[i]).sum();
                let mut m: [[Complex<f64>; N]; N] =
                    std::array::from_fn(|i| std::array::from_fn(|j| Complex::new(h[i][j], 0.0)));
                for (i, row) in m.iter_mut().enumerate() {
                    row[i] += l;
                }
                let mut g = v.map(|x| Complex::new(x, 0.0));
                assert!(hessenberg_solve(&mut m, &mut g));
                let got: Complex<f64> = g.iter().zip(&u).map(|(g, u)| g * u).sum();
                assert!(
                    (got - want).norm() <= 1e-12 * want.norm(),
                    "{got} vs {want}"
                );
            }
        }
        let mut state = 0x4e55_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for case in 0..20 {
            check::<6>(&mut uniform, case % 4 == 0);
            check::<5>(&mut uniform, case % 4 == 1);
        }
    }

    /// Phi against values of the standard normal distribution (Abramowitz & Stegun,
    /// table 26.1) and its symmetry.
    #[test]
    fn normal_cdf_matches_tabulated_values() {
        for (x, p) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_543),
            (-1.0, 0.158_655_253_931_457),
            (2.0, 0.977_249_868_051_821),
            (-3.0, 0.001_349_898_031_630),
            (-5.0, 2.866_515_718_791_94e-7),
            (-8.0, 6.220_960_574_271_78e-16),
        ] {
            let got = normal_cdf(x);
            assert!((got / p - 1.0).abs() < 1e-12, "{x}: {got} vs {p}");
        }
    }
}
