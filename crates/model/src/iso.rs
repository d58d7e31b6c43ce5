//! The outputs ride engineers report (docs/model.md section 9): ISO 2631-1 frequency-weighted
//! vertical acceleration (weighting Wk), the dynamic tyre load over the static wheel load,
//! and the probability that the tyre lifts off.
//!
//! The weighted acceleration is exact: the sprung-mass acceleration, a linear output of
//! the closed-loop state, drives a realization of Wk (a cascade of its four second-order
//! sections, each in controllable canonical form: well conditioned, where one eighth-order
//! transfer function would put the 100 Hz pole pair against the 0.4 Hz one), and the
//! stationary covariance of the augmented state solves one larger Lyapunov equation.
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
/// The augmented state's covariance `[[P, X'], [X, Pf]]` is solved block by block: the
/// filter's matrix `A_f` is block lower triangular (a cascade of 2x2 sections) and driven
/// by `E x`, so `A_f X + X A' = -E P` gives `X` one section at a time (a system of 2n
/// unknowns each), and `A_f Pf + Pf A_f' = -(E X' + X E')` gives `Pf` one 2x2 block at a
/// time: a small fraction of the work of the augmented Lyapunov equation
/// ([`weighted_variance_by_lyapunov`], which the tests check it against). Orders up to
/// [`MAX_BLOCK_ORDER`] are solved on the stack ([`weighted_variance_of`]); larger systems
/// take the augmented Lyapunov equation.
///
/// # Errors
///
/// `SolverError::SingularLyapunov` should a block system be singular (an eigenvalue of a
/// section against one of `-A`: never for a stable `A`).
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

/// The largest order [`weighted_variance`] solves block by block on the stack (the
/// quarter car's six states).
pub const MAX_BLOCK_ORDER: usize = 6;

/// [`weighted_variance`] on row-major arrays of order `N <= MAX_BLOCK_ORDER`.
///
/// # Errors
///
/// As [`weighted_variance`].
///
/// # Panics
///
/// If `N` is 0 or above [`MAX_BLOCK_ORDER`].
pub fn weighted_variance_of<const N: usize>(
    a: &[[f64; N]; N],
    p: &[[f64; N]; N],
    c: &[f64; N],
) -> Result<f64, SolverError> {
    // Each section's system has U = 2N unknowns, a const generic of its own.
    let v = match N {
        1 => blocks::<N, 2>(a, p, c),
        2 => blocks::<N, 4>(a, p, c),
        3 => blocks::<N, 6>(a, p, c),
        4 => blocks::<N, 8>(a, p, c),
        5 => blocks::<N, 10>(a, p, c),
        6 => blocks::<N, 12>(a, p, c),
        _ => panic!("the block solution takes orders 1 to {MAX_BLOCK_ORDER}, not {N}"),
    };
    v.ok_or(SolverError::SingularLyapunov {
        re_i: 0.0,
        im_i: 0.0,
        re_j: 0.0,
        im_j: 0.0,
    })
}

/// The Wk cascade driven by `c x` over a state of order `N`: its coupling `E` (filter
/// rows over `x`), its matrix `A_f`, and the weighted output's rows over `x` and over the
/// filter's states; the same arithmetic as [`cascade`].
struct Cascade<const N: usize> {
    e: [[f64; N]; FILTER_STATES],
    af: [[f64; FILTER_STATES]; FILTER_STATES],
    out_x: [f64; N],
    out_f: [f64; FILTER_STATES],
}

fn cascade_of<const N: usize>(c: &[f64; N]) -> Cascade<N> {
    let mut e = [[0.0; N]; FILTER_STATES];
    let mut af = [[0.0; FILTER_STATES]; FILTER_STATES];
    let (mut in_x, mut in_f) = (*c, [0.0; FILTER_STATES]);
    for (k, sec) in wk_sections().iter().enumerate() {
        let z = 2 * k;
        let [b2, b1, b0] = sec.b;
        let [a1, a0] = sec.a;
        af[z][z + 1] = 1.0;
        af[z + 1][z] = -a0;
        af[z + 1][z + 1] = -a1;
        for (v, &i) in e[z + 1].iter_mut().zip(&in_x) {
            *v += i;
        }
        for (v, &i) in af[z + 1].iter_mut().zip(&in_f) {
            *v += i;
        }
        let mut out_f = in_f.map(|v| b2 * v);
        out_f[z] += b0 - b2 * a0;
        out_f[z + 1] += b1 - b2 * a1;
        in_x = in_x.map(|v| b2 * v);
        in_f = out_f;
    }
    Cascade {
        e,
        af,
        out_x: in_x,
        out_f: in_f,
    }
}

/// The block solution of [`weighted_variance`] at order `N` (`U = 2 N`); `None` for a
/// singular block system or a variance that is not finite.
fn blocks<const N: usize, const U: usize>(
    a: &[[f64; N]; N],
    p: &[[f64; N]; N],
    c: &[f64; N],
) -> Option<f64> {
    debug_assert_eq!(U, 2 * N);
    const M: usize = FILTER_STATES;
    let Cascade {
        e,
        af,
        out_x,
        out_f,
    } = cascade_of(c);
    // Only the first sections see x directly (E's other rows are zero).
    let driven: [bool; M] = std::array::from_fn(|i| e[i].iter().any(|&v| v != 0.0));
    // X, section by section: A_kk X_k + X_k A' = -(E P)_k - sum_{j<k} A_kj X_j.
    let mut x = [[0.0; N]; M];
    for k in 0..M / 2 {
        let r = 2 * k;
        // Unknowns X_k[i, c] at i + 2 c: (I_N (x) A_kk + A (x) I_2) vec(X_k) = vec(rhs).
        let mut lhs = [[0.0; U]; U];
        let mut b = [0.0; U];
        for col in 0..N {
            for i in 0..2 {
                let row = i + 2 * col;
                let mut s = 0.0;
                if driven[r + i] {
                    for (l, &pl) in p.iter().enumerate() {
                        s += e[r + i][l] * pl[col];
                    }
                }
                let mut rhs = -s;
                for j in 0..k {
                    for i2 in 0..2 {
                        rhs -= af[r + i][2 * j + i2] * x[2 * j + i2][col];
                    }
                }
                b[row] = rhs;
                for i2 in 0..2 {
                    lhs[row][i2 + 2 * col] += af[r + i][r + i2];
                }
                for col2 in 0..N {
                    lhs[row][i + 2 * col2] += a[col][col2];
                }
            }
        }
        if !gauss::<U>(&mut lhs, &mut b) {
            return None;
        }
        for col in 0..N {
            for i in 0..2 {
                x[r + i][col] = b[i + 2 * col];
            }
        }
    }
    // Pf, block (k, l) for l <= k: A_kk P_kl + P_kl A_ll' = -Q_kl - sum_{j<k} A_kj P_jl
    // - sum_{j<l} P_kj A_lj', with Q = E X' + X E' and P_lk = P_kl'.
    let mut q = [[0.0; M]; M];
    for i in 0..M {
        for j in 0..M {
            if !(driven[i] || driven[j]) {
                continue;
            }
            let (mut ex, mut xe) = (0.0, 0.0);
            for l in 0..N {
                ex += e[i][l] * x[j][l];
                xe += e[j][l] * x[i][l];
            }
            q[i][j] = ex + xe;
        }
    }
    let mut pf = [[0.0; M]; M];
    for k in 0..M / 2 {
        for l in 0..=k {
            let (rk, rl) = (2 * k, 2 * l);
            let mut lhs = [[0.0; 4]; 4];
            let mut b = [0.0; 4];
            for j in 0..2 {
                for i in 0..2 {
                    let row = i + 2 * j;
                    let mut rhs = -q[rk + i][rl + j];
                    for jj in 0..k {
                        for t in 0..2 {
                            rhs -= af[rk + i][2 * jj + t] * pf[2 * jj + t][rl + j];
                        }
                    }
                    for jj in 0..l {
                        for t in 0..2 {
                            rhs -= pf[rk + i][2 * jj + t] * af[rl + j][2 * jj + t];
                        }
                    }
                    b[row] = rhs;
                    for i2 in 0..2 {
                        lhs[row][i2 + 2 * j] += af[rk + i][rk + i2];
                    }
                    for j2 in 0..2 {
                        lhs[row][i + 2 * j2] += af[rl + j][rl + j2];
                    }
                }
            }
            if !gauss::<4>(&mut lhs, &mut b) {
                return None;
            }
            for j in 0..2 {
                for i in 0..2 {
                    pf[rk + i][rl + j] = b[i + 2 * j];
                    pf[rl + j][rk + i] = b[i + 2 * j];
                }
            }
        }
    }
    let quad = |u: &[f64], rows: &[&[f64]], v: &[f64]| -> f64 {
        let mut s = 0.0;
        for (ui, row) in u.iter().zip(rows) {
            for (vj, mij) in v.iter().zip(row.iter()) {
                s += ui * mij * vj;
            }
        }
        s
    };
    let rows_p: [&[f64]; N] = std::array::from_fn(|i| &p[i][..]);
    let rows_x: [&[f64]; M] = std::array::from_fn(|i| &x[i][..]);
    let rows_f: [&[f64]; M] = std::array::from_fn(|i| &pf[i][..]);
    let v = quad(&out_x, &rows_p, &out_x)
        + 2.0 * quad(&out_f, &rows_x, &out_x)
        + quad(&out_f, &rows_f, &out_f);
    v.is_finite().then_some(v.max(0.0))
}

/// Solves `m y = b` in place (`b` becomes `y`) by Gaussian elimination with partial
/// pivoting; `false` for a zero (or NaN) pivot.
fn gauss<const U: usize>(m: &mut [[f64; U]; U], b: &mut [f64; U]) -> bool {
    for c in 0..U {
        let mut piv = c;
        let mut best = m[c][c].abs();
        for (r, row) in m.iter().enumerate().skip(c + 1) {
            if row[c].abs() > best {
                best = row[c].abs();
                piv = r;
            }
        }
        if best.is_nan() || best == 0.0 {
            return false;
        }
        m.swap(c, piv);
        b.swap(c, piv);
        let pivot_row = m[c];
        let inv = 1.0 / pivot_row[c];
        for r in (c + 1)..U {
            let f = m[r][c] * inv;
            if f != 0.0 {
                for j in (c + 1)..U {
                    m[r][j] -= f * pivot_row[j];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for r in (0..U).rev() {
        let mut s = b[r];
        for j in (r + 1)..U {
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
