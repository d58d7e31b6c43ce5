//! The stabilizing solution of `A'X + XA - XGX + Q = 0` from the matrix sign function of
//! its Hamiltonian `H = [A, -G; -Q, -A']` (order `2n`), by the Newton iteration
//! `Z <- (c Z + Z^-1 / c) / 2` with determinant scaling `c = |det Z|^(-1/2n)`, and the
//! least-squares solution of `(S + I) [I; X] = 0` by Householder QR. The stable invariant
//! subspace comes without an ordered Schur form.
//!
//! **Isolated states.** A state whose row of `A` is zero off the diagonal and which `G`
//! does not reach (an uncontrollable mode driven by nothing else, as a road shaping
//! filter) leaves the rest of the equation alone: the sign function solves the rest, of
//! order `n - k` (a Hamiltonian of order `2 (n - k)`), and the isolated states' rows of `X`
//! follow from the Sylvester equation of the rest's closed loop, one shifted solve each,
//! and a scalar equation per pair.
//!
//! ## Reference
//!
//! - J. D. Roberts, "Linear model reduction and solution of the algebraic Riccati equation
//!   by use of the sign function", Int. J. Control 32(4), 1980.
//! - R. Byers, "Solving the algebraic Riccati equation with the matrix sign function",
//!   Linear Algebra Appl. 85, 1987 (determinant scaling).

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, DimAdd, DimSum, OMatrix, OVector, U1};

use super::{all_finite, gauss_solve, symmetrize, Square};

/// A relative change of the iterate above this keeps the determinant scaling on: far from
/// convergence (or when an eigenvalue near the imaginary axis has just been thrown far
/// out) it is what keeps the iteration from crawling; near it, it only slows the
/// quadratic phase.
const SCALING_ABOVE: f64 = 1e-2;

/// A change that is no longer falling by at least this factor per iteration is stalled
/// (see [`Settings::stall_tolerance`]).
const STALL_RATIO: f64 = 0.5;

/// The running product of pivots in the determinant is moved into its logarithm whenever
/// it leaves this range, so that it neither overflows nor underflows.
const PIVOT_PRODUCT_RANGE: std::ops::RangeInclusive<f64> = 1e-150..=1e150;

/// What the sign iteration stops at.
pub(crate) struct Settings {
    /// The relative change (1-norm) of the iterate at which it has converged.
    pub(crate) tolerance: f64,
    /// On an ill-conditioned Hamiltonian (eigenvalues near the imaginary axis) rounding
    /// stops the quadratic convergence above `tolerance`: a change below this that no
    /// longer falls fast is taken as converged, and Newton's refinement takes over.
    pub(crate) stall_tolerance: f64,
    pub(crate) max_iterations: usize,
}

/// `X` from the sign function, with the iterations used and whether the iteration limit
/// ended them; `None` when an inverse or the least-squares solve fails or leaves the
/// numbers. Isolated stable states (see the module's documentation) are solved apart.
pub(crate) fn solve<D>(
    a: &Square<D>,
    g: &Square<D>,
    q: &Square<D>,
    settings: &Settings,
) -> Option<(Square<D>, usize, bool)>
where
    D: Dim + DimAdd<D>,
    DefaultAllocator: Allocator<D, D>
        + Allocator<DimSum<D, D>, DimSum<D, D>>
        + Allocator<DimSum<D, D>, D>
        + Allocator<DimSum<D, D>>,
{
    let n = a.nrows();
    let isolated = |k: usize| {
        a[(k, k)] < 0.0 && (0..n).all(|j| (j == k || a[(k, j)] == 0.0) && g[(k, j)] == 0.0)
    };
    let rest: Vec<usize> = (0..n).filter(|&k| !isolated(k)).collect();
    if rest.len() == n || rest.is_empty() {
        return sign_solve(a, g, q, settings);
    }
    let iso: Vec<usize> = (0..n).filter(|&k| isolated(k)).collect();
    // The rest's equation: at a fixed instantiation the fixed size the quarter car has
    // without its road state, at `Dyn` otherwise (the same code, the same numbers).
    let x_rr = match (D::try_to_usize(), rest.len()) {
        (Some(_), 5) => solve_part::<nalgebra::Const<5>, D>(a, g, q, &rest, settings),
        _ => solve_part::<nalgebra::Dyn, D>(a, g, q, &rest, settings),
    };
    let (x_rr, iterations, limited) = x_rr?;
    let m = rest.len();
    let d = a.shape_generic().0;
    let mut x = Square::<D>::zeros_generic(d, d);
    for (r, &i) in rest.iter().enumerate() {
        for (c, &j) in rest.iter().enumerate() {
            x[(i, j)] = x_rr[(r, c)];
        }
    }
    // (A_RR - G_RR X_RR)' X_Rk + a_kk X_Rk = -(X_RR A_Rk + Q_Rk), for each isolated k.
    let closed_t = DMatrix::from_fn(m, m, |r, c| {
        let (i, j) = (rest[c], rest[r]);
        let mut s = 0.0;
        for (l, &kl) in rest.iter().enumerate() {
            s += g[(i, kl)] * x_rr[(l, r)];
        }
        a[(i, j)] - s
    });
    for &k in &iso {
        let mut lhs = closed_t.clone();
        for r in 0..m {
            lhs[(r, r)] += a[(k, k)];
        }
        let mut rhs = DMatrix::from_fn(m, 1, |r, _| {
            let mut s = q[(rest[r], k)];
            for (l, &kl) in rest.iter().enumerate() {
                s += x_rr[(r, l)] * a[(kl, k)];
            }
            -s
        });
        if !gauss_solve(&mut lhs, &mut rhs, 0.0) {
            return None;
        }
        for (r, &i) in rest.iter().enumerate() {
            x[(i, k)] = rhs[r];
            x[(k, i)] = rhs[r];
        }
    }
    // Between isolated states k, l: (a_kk + a_ll) X_kl = -(A_Rk' X_Rl + X_kR A_Rl
    // - X_kR G_RR X_Rl + Q_kl).
    for (t, &k) in iso.iter().enumerate() {
        for &l in &iso[t..] {
            let mut s = q[(k, l)];
            for &i in &rest {
                s += a[(i, k)] * x[(i, l)] + x[(k, i)] * a[(i, l)];
                let mut gx = 0.0;
                for &j in &rest {
                    gx += g[(i, j)] * x[(j, l)];
                }
                s -= x[(k, i)] * gx;
            }
            let v = -s / (a[(k, k)] + a[(l, l)]);
            x[(k, l)] = v;
            x[(l, k)] = v;
        }
    }
    if !all_finite(&x) {
        return None;
    }
    Some((x, iterations, limited))
}

/// The sign function's `X` of the equation restricted to the states `part`, at the
/// instantiation `P`.
fn solve_part<P, D>(
    a: &Square<D>,
    g: &Square<D>,
    q: &Square<D>,
    part: &[usize],
    settings: &Settings,
) -> Option<(DMatrix<f64>, usize, bool)>
where
    P: Dim + DimAdd<P>,
    D: Dim,
    DefaultAllocator: Allocator<D, D>
        + Allocator<P, P>
        + Allocator<DimSum<P, P>, DimSum<P, P>>
        + Allocator<DimSum<P, P>, P>
        + Allocator<DimSum<P, P>>,
{
    let p = P::from_usize(part.len());
    let restrict = |m: &Square<D>| Square::<P>::from_fn_generic(p, p, |r, c| m[(part[r], part[c])]);
    let (x, iterations, limited) = sign_solve(&restrict(a), &restrict(g), &restrict(q), settings)?;
    Some((super::store(&x), iterations, limited))
}

/// The sign function's `X` of the whole equation.
fn sign_solve<D>(
    a: &Square<D>,
    g: &Square<D>,
    q: &Square<D>,
    settings: &Settings,
) -> Option<(Square<D>, usize, bool)>
where
    D: Dim + DimAdd<D>,
    DefaultAllocator: Allocator<D, D>
        + Allocator<DimSum<D, D>, DimSum<D, D>>
        + Allocator<DimSum<D, D>, D>
        + Allocator<DimSum<D, D>>,
{
    // AVX2 where the CPU has it (AVX-512F measured no faster than the baseline at these
    // orders); the same operations in the same order on both paths, no FMA: the same bits.
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { sign_solve_avx2(a, g, q, settings) };
    }
    sign_solve_on(a, g, q, settings)
}

/// [`sign_solve`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sign_solve_avx2<D>(
    a: &Square<D>,
    g: &Square<D>,
    q: &Square<D>,
    settings: &Settings,
) -> Option<(Square<D>, usize, bool)>
where
    D: Dim + DimAdd<D>,
    DefaultAllocator: Allocator<D, D>
        + Allocator<DimSum<D, D>, DimSum<D, D>>
        + Allocator<DimSum<D, D>, D>
        + Allocator<DimSum<D, D>>,
{
    sign_solve_on(a, g, q, settings)
}

/// [`sign_solve`] on the code path of its caller.
#[inline(always)]
fn sign_solve_on<D>(
    a: &Square<D>,
    g: &Square<D>,
    q: &Square<D>,
    settings: &Settings,
) -> Option<(Square<D>, usize, bool)>
where
    D: Dim + DimAdd<D>,
    DefaultAllocator: Allocator<D, D>
        + Allocator<DimSum<D, D>, DimSum<D, D>>
        + Allocator<DimSum<D, D>, D>
        + Allocator<DimSum<D, D>>,
{
    let d = a.shape_generic().0;
    let n = a.nrows();
    let m = d.add(d);
    let mut z = OMatrix::<f64, DimSum<D, D>, DimSum<D, D>>::zeros_generic(m, m);
    for r in 0..n {
        for c in 0..n {
            z[(r, c)] = a[(r, c)];
            z[(r, n + c)] = -g[(r, c)];
            z[(n + r, c)] = -q[(r, c)];
            z[(n + r, n + c)] = -a[(c, r)];
        }
    }
    let n2 = 2 * n;
    let mut iterations = 0;
    let mut converged = false;
    let mut scaling = true;
    let mut last_change = f64::INFINITY;
    let mut diff_sums = OVector::<f64, DimSum<D, D>>::zeros_generic(m, U1);
    let mut next_sums = OVector::<f64, DimSum<D, D>>::zeros_generic(m, U1);
    while iterations < settings.max_iterations {
        iterations += 1;
        let mut inv = z.clone();
        let log_det = invert(&mut inv, scaling)?;
        let c = if scaling {
            let c = (-log_det / n2 as f64).exp();
            if c.is_finite() && c > 0.0 {
                c
            } else {
                1.0
            }
        } else {
            1.0
        };
        let (cz, ci) = (0.5 * c, 0.5 / c);
        // The update, and the column sums of |next - Z| and |next| for the 1-norms.
        diff_sums.fill(0.0);
        next_sums.fill(0.0);
        for col in 0..n2 {
            for r in 0..n2 {
                let old = z[(r, col)];
                let next = cz * old + ci * inv[(r, col)];
                diff_sums[col] += (next - old).abs();
                next_sums[col] += next.abs();
                z[(r, col)] = next;
            }
        }
        let next_norm = next_sums.as_slice().iter().fold(0.0_f64, |a, &b| a.max(b));
        if !next_norm.is_finite() || !all_finite(&z) {
            return None;
        }
        let change = diff_sums.as_slice().iter().fold(0.0_f64, |a, &b| a.max(b)) / next_norm;
        scaling = change > SCALING_ABOVE;
        if change <= settings.tolerance {
            converged = true;
            break;
        }
        if change <= settings.stall_tolerance && change > STALL_RATIO * last_change {
            converged = true;
            break;
        }
        last_change = change;
    }
    // (S + I) [I; X] = 0  =>  [S12; S22 + I] X = -[S11 + I; S21], by Householder QR.
    let mut lhs = OMatrix::<f64, DimSum<D, D>, D>::zeros_generic(m, d);
    let mut rhs = OMatrix::<f64, DimSum<D, D>, D>::zeros_generic(m, d);
    for r in 0..n2 {
        for c in 0..n {
            lhs[(r, c)] = z[(r, n + c)];
            rhs[(r, c)] = -z[(r, c)];
        }
    }
    for i in 0..n {
        lhs[(n + i, i)] += 1.0;
        rhs[(i, i)] -= 1.0;
    }
    let mut v = OVector::<f64, DimSum<D, D>>::zeros_generic(m, U1);
    for k in 0..n {
        let tail: f64 = ((k + 1)..n2).map(|i| lhs[(i, k)] * lhs[(i, k)]).sum();
        if tail == 0.0 {
            continue;
        }
        let x0 = lhs[(k, k)];
        let norm = (x0 * x0 + tail).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        v.fill(0.0);
        v[k] = x0 - alpha;
        for i in (k + 1)..n2 {
            v[i] = lhs[(i, k)];
        }
        let vtv: f64 = v.as_slice().iter().map(|x| x * x).sum();
        let beta = 2.0 / vtv;
        lhs[(k, k)] = alpha;
        for i in (k + 1)..n2 {
            lhs[(i, k)] = 0.0;
        }
        for c in (k + 1)..n {
            let s: f64 = (k..n2).map(|i| v[i] * lhs[(i, c)]).sum::<f64>() * beta;
            for i in k..n2 {
                lhs[(i, c)] -= s * v[i];
            }
        }
        for c in 0..n {
            let s: f64 = (k..n2).map(|i| v[i] * rhs[(i, c)]).sum::<f64>() * beta;
            for i in k..n2 {
                rhs[(i, c)] -= s * v[i];
            }
        }
    }
    let mut x = Square::<D>::zeros_generic(d, d);
    for c in 0..n {
        for r in (0..n).rev() {
            if lhs[(r, r)] == 0.0 {
                return None;
            }
            let mut s = rhs[(r, c)];
            for k in (r + 1)..n {
                s -= lhs[(r, k)] * x[(k, c)];
            }
            x[(r, c)] = s / lhs[(r, r)];
        }
    }
    if !all_finite(&x) {
        return None;
    }
    symmetrize(&mut x);
    Some((x, iterations, !converged))
}

/// In-place Gauss-Jordan inverse with partial pivoting; returns `log |det|` (if `want_det`,
/// else 0), or `None` for an exactly singular (or non-finite) matrix.
#[inline(always)]
fn invert<M: Dim>(a: &mut OMatrix<f64, M, M>, want_det: bool) -> Option<f64>
where
    DefaultAllocator: Allocator<M, M> + Allocator<M>,
{
    let m = a.shape_generic().0;
    let size = a.nrows();
    let mut pivots = OVector::<usize, M>::from_element_generic(m, U1, 0);
    let mut pivot_row = OVector::<f64, M>::zeros_generic(m, U1);
    let mut factors = OVector::<f64, M>::zeros_generic(m, U1);
    // log |det| = log of the product of the pivots, taken in pieces that stay in range.
    let mut log_det = 0.0;
    let mut product = 1.0_f64;
    for k in 0..size {
        let mut p = k;
        let mut best = a[(k, k)].abs();
        for i in (k + 1)..size {
            if a[(i, k)].abs() > best {
                best = a[(i, k)].abs();
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return None;
        }
        a.swap_rows(k, p);
        pivots[k] = p;
        if want_det {
            product *= best;
            if !PIVOT_PRODUCT_RANGE.contains(&product) {
                log_det += product.ln();
                product = 1.0;
            }
        }
        let inv = 1.0 / a[(k, k)];
        a[(k, k)] = 1.0;
        for c in 0..size {
            a[(k, c)] *= inv;
            pivot_row[c] = a[(k, c)];
        }
        // Every other row i loses f_i times the pivot row (f_i its entry in column k, which
        // becomes -f_i / pivot); each entry changes once, so the columns can be swept one
        // after the other down the column-major storage.
        for i in 0..size {
            factors[i] = if i == k { 0.0 } else { a[(i, k)] };
            if factors[i] != 0.0 {
                a[(i, k)] = 0.0;
            }
        }
        // A zero factor (the pivot row's own, and rows already zero in column k) subtracts
        // an exact +0.0, selected rather than multiplied: `v - 0.0 == v` for every `v`, -0.0
        // included, so the sweep needs no branch and changes what skipping would.
        let data = a.as_mut_slice();
        for (c, column) in data.chunks_exact_mut(size).enumerate() {
            let pc = pivot_row[c];
            for (v, &f) in column.iter_mut().zip(factors.as_slice()) {
                *v -= if f != 0.0 { f * pc } else { 0.0 };
            }
        }
    }
    for k in (0..size).rev() {
        let p = pivots[k];
        if p != k {
            a.swap_columns(k, p);
        }
    }
    Some(if want_det {
        log_det + product.ln()
    } else {
        0.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    /// The quarter car's reduced Riccati equation (docs/model.md sections 5-7 at the paper's
    /// point, 20 m/s): the road state is isolated, and the solution without it agrees with
    /// the sign function of the whole Hamiltonian.
    #[test]
    fn isolated_states_are_solved_apart_to_the_same_solution() {
        let (bm, m, k, c, kt, alpha) = (1000.0, 100.0, 36e3, 1518.0, 360e3, 0.2);
        let (c_h, k_h, av) = (-1.4986, 0.030021, 3.0);
        let (ak, hk) = (alpha * k, (1.0 - alpha) * k);
        #[rustfmt::skip]
        let f = SMatrix::<f64, 6, 6>::from_row_slice(&[
            0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
            -ak / bm, -c / bm, ak / bm, c / bm, -hk / bm, 0.0,
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
            ak / m, c / m, -(ak + kt) / m, -c / m, hk / m, kt / m,
            0.0, -c_h, 0.0, c_h, -k_h, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, -av,
        ]);
        let b = SMatrix::<f64, 6, 1>::from_column_slice(&[0.0, 1.0 / bm, 0.0, -1.0 / m, 0.0, 0.0]);
        let e_q = SMatrix::<f64, 6, 1>::from_column_slice(&[1.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
        let e_t = SMatrix::<f64, 6, 1>::from_column_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, -1.0]);
        // No cross term: rho1 = 0, rho4 = 1e-6.
        let q = e_q * e_q.transpose() * 1e3 + e_t * e_t.transpose() * 1e4;
        let g = b * b.transpose() / 1e-6;
        let settings = Settings {
            tolerance: 1e-12,
            stall_tolerance: 1e-6,
            max_iterations: 100,
        };
        let (apart, _, limited) = solve(&f, &g, &q, &settings).expect("solves");
        assert!(!limited);
        let (whole, _, _) = sign_solve(&f, &g, &q, &settings).expect("solves");
        let err = (apart - whole).amax() / whole.amax();
        assert!(err < 1e-10, "relative difference {err:e}");
        let res = f.transpose() * apart + apart * f - apart * g * apart + q;
        assert!(res.amax() / q.amax() < 1e-9, "residual {:e}", res.amax());
        // Both code paths give the same bits (no FMA, the same operations in order).
        let base = sign_solve_on(&f, &g, &q, &settings).expect("solves");
        #[cfg(target_arch = "x86_64")]
        {
            let same = |other: (SMatrix<f64, 6, 6>, usize, bool)| {
                other.1 == base.1
                    && other
                        .0
                        .iter()
                        .zip(base.0.iter())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            };
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                let avx2 = unsafe { sign_solve_avx2(&f, &g, &q, &settings) }.expect("solves");
                assert!(same(avx2), "AVX2 differs");
            }
        }
    }
}
