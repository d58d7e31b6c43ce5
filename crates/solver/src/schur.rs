//! The real Schur decomposition `A = U T U'` (`U` orthogonal, `T` upper quasi-triangular
//! with 1x1 and 2x2 diagonal blocks), by Householder reduction to Hessenberg form and the
//! implicit double-shift Francis QR iteration with exceptional shifts.
//!
//! nalgebra has a Schur decomposition, but its QR iteration has no exceptional shifts and
//! stalls on matrices that arise here (closed loops of the CAREX problems); this one follows
//! LAPACK's `dlahqr` in the points that make it robust.
//!
//! ## Reference
//!
//! - G. H. Golub and C. F. Van Loan, "Matrix Computations", 4th ed., algorithms 7.4.2 and
//!   7.5.1-7.5.2.
//! - E. Anderson et al., LAPACK `dlahqr` (deflation test of Ahues & Tisseur, exceptional
//!   shifts every ten sweeps).

use nalgebra::DMatrix;

/// Sweeps allowed per eigenvalue before the iteration gives up (LAPACK uses 30).
pub(crate) const SWEEPS_PER_EIGENVALUE: usize = 40;

/// The iteration limit of every iterative decomposition of an order-`n` matrix in this
/// crate: the QR sweeps of the real Schur form here and in `fixed`, and the `max_niter` of
/// nalgebra's SVD and symmetric eigen-decomposition in the diagnoses (whose own default,
/// 0, iterates until convergence, which on extremely scaled matrices never comes: a PBH
/// test on a closed loop with entries of 1e154 and 1e-78 spun for ever).
pub(crate) const fn sweep_limit(n: usize) -> usize {
    SWEEPS_PER_EIGENVALUE * if n > 10 { n } else { 10 }
}

/// Sweeps without a deflation after which the normwise deflation test is tried.
pub(crate) const STALLED_SWEEPS: usize = 30;

/// `(U, T, sweeps)`, or `None` if the iteration did not converge.
pub(crate) fn real_schur(a: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>, usize)> {
    let n = a.nrows();
    if n <= 1 {
        return Some((DMatrix::identity(n, n), a.clone(), 0));
    }
    // nalgebra's Hessenberg form can disagree with its own `q`: when a column's tail
    // underflows (entries below about 1e-154), its reflector is skipped in `h` but not in
    // `q` (A = [[-4.62, 0.03], [-1e-200, -0.83]] came back with the sign of h01 wrong).
    // `q' A q` is the Hessenberg form of this `q` by definition.
    let mut u = nalgebra::linalg::Hessenberg::new(a.clone()).q();
    let mut h = u.transpose() * a * &u;
    for c in 0..n {
        for r in (c + 2)..n {
            h[(r, c)] = 0.0;
        }
    }
    let h_norm = h.norm();
    let small = f64::MIN_POSITIVE * (n as f64 / f64::EPSILON);
    let mut hi = n - 1;
    let mut sweeps = 0;
    let mut since_deflation = 0;
    let max_sweeps = sweep_limit(n);
    loop {
        // Find the start `l` of the unreduced block ending at `hi`.
        let mut l = hi;
        while l > 0 {
            if negligible(&h, l, small) {
                h[(l, l - 1)] = 0.0;
                break;
            }
            l -= 1;
        }
        if l == hi {
            since_deflation = 0;
            if hi == 0 {
                break;
            }
            hi -= 1;
            continue;
        }
        if l + 1 == hi {
            since_deflation = 0;
            if hi < 2 {
                break;
            }
            hi -= 2;
            continue;
        }
        if since_deflation >= STALLED_SWEEPS {
            // A defective multiple eigenvalue (a Jordan block) converges so slowly under
            // the local deflation test that it stalls; a subdiagonal entry below
            // eps ||H|| is still a backward-stable place to split.
            let k = (l + 1..=hi)
                .min_by(|&x, &y| h[(x, x - 1)].abs().total_cmp(&h[(y, y - 1)].abs()))
                .expect("block has at least three rows");
            if h[(k, k - 1)].abs() <= f64::EPSILON * h_norm {
                h[(k, k - 1)] = 0.0;
                since_deflation = 0;
                continue;
            }
        }
        sweeps += 1;
        since_deflation += 1;
        if sweeps > max_sweeps {
            return None;
        }
        // The two shifts enter through the trace and determinant of a 2x2 matrix.
        let (tr, det) = if since_deflation % 10 == 0 {
            let s = h[(hi, hi - 1)].abs() + h[(hi - 1, hi - 2)].abs();
            let h11 = 0.75 * s + h[(hi, hi)];
            (2.0 * h11, h11 * h11 + 0.4375 * s * s)
        } else {
            let (p, q, r, t) = (
                h[(hi - 1, hi - 1)],
                h[(hi - 1, hi)],
                h[(hi, hi - 1)],
                h[(hi, hi)],
            );
            (p + t, p * t - q * r)
        };
        francis_sweep(&mut h, &mut u, l, hi, tr, det);
    }
    Some((u, h, sweeps))
}

/// Whether the subdiagonal entry `h[k, k-1]` can be set to zero (dlahqr's test).
fn negligible(h: &DMatrix<f64>, k: usize, small: f64) -> bool {
    let sub = h[(k, k - 1)].abs();
    if sub <= small {
        return true;
    }
    let mut tst = h[(k - 1, k - 1)].abs() + h[(k, k)].abs();
    if tst == 0.0 {
        if k >= 2 {
            tst += h[(k - 1, k - 2)].abs();
        }
        if k + 1 < h.nrows() {
            tst += h[(k + 1, k)].abs();
        }
    }
    if sub > f64::EPSILON * tst {
        return false;
    }
    // Ahues & Tisseur: a more careful test that keeps small eigenvalues accurate.
    let ab = sub.max(h[(k - 1, k)].abs());
    let ba = sub.min(h[(k - 1, k)].abs());
    let aa = h[(k, k)].abs().max((h[(k - 1, k - 1)] - h[(k, k)]).abs());
    let bb = h[(k, k)].abs().min((h[(k - 1, k - 1)] - h[(k, k)]).abs());
    let s = aa + ab;
    ba * (ab / s) <= small.max(f64::EPSILON * (bb * (aa / s)))
}

/// A Householder reflector `I - beta v v'` with `v[0] = 1` that maps `w` to a multiple of
/// `e1`; `None` when `w` is already such a multiple.
pub(crate) fn householder<const K: usize>(w: [f64; K]) -> Option<([f64; K], f64)> {
    let tail: f64 = w[1..].iter().map(|x| x * x).sum();
    if tail == 0.0 {
        return None;
    }
    let norm = (w[0] * w[0] + tail).sqrt();
    let alpha = if w[0] > 0.0 { -norm } else { norm };
    let mut v = w;
    v[0] -= alpha;
    let v0 = v[0];
    for x in v.iter_mut() {
        *x /= v0;
    }
    let vtv: f64 = v.iter().map(|x| x * x).sum();
    Some((v, 2.0 / vtv))
}

/// Applies `P = I - beta v v'` to rows `k..k+K` of `h` (columns `c0..`), to its columns
/// `k..k+K` (rows `..=r1`), and to the columns `k..k+K` of `u`.
fn reflect<const K: usize>(
    h: &mut DMatrix<f64>,
    u: &mut DMatrix<f64>,
    k: usize,
    (v, beta): ([f64; K], f64),
    c0: usize,
    r1: usize,
) {
    let n = h.nrows();
    for c in c0..n {
        let s: f64 = (0..K).map(|i| v[i] * h[(k + i, c)]).sum::<f64>() * beta;
        for i in 0..K {
            h[(k + i, c)] -= s * v[i];
        }
    }
    for r in 0..=r1 {
        let s: f64 = (0..K).map(|i| v[i] * h[(r, k + i)]).sum::<f64>() * beta;
        for i in 0..K {
            h[(r, k + i)] -= s * v[i];
        }
    }
    for r in 0..n {
        let s: f64 = (0..K).map(|i| v[i] * u[(r, k + i)]).sum::<f64>() * beta;
        for i in 0..K {
            u[(r, k + i)] -= s * v[i];
        }
    }
}

/// One implicit double-shift sweep over the unreduced block `l..=hi` (size >= 3), with
/// shifts the roots of `s^2 - tr s + det`.
fn francis_sweep(
    h: &mut DMatrix<f64>,
    u: &mut DMatrix<f64>,
    l: usize,
    hi: usize,
    tr: f64,
    det: f64,
) {
    let (h00, h01, h10, h11, h21) = (
        h[(l, l)],
        h[(l, l + 1)],
        h[(l + 1, l)],
        h[(l + 1, l + 1)],
        h[(l + 2, l + 1)],
    );
    // First column of (H - s1 I)(H - s2 I), scaled to avoid overflow.
    let scale = (h00.abs() + h10.abs() + h11.abs()).max(f64::MIN_POSITIVE);
    let mut x = (h00 * h00 + h01 * h10 - tr * h00 + det) / scale;
    let mut y = h10 * (h00 + h11 - tr) / scale;
    let mut z = h10 * h21 / scale;
    for k in l..hi - 1 {
        if let Some(refl) = householder([x, y, z]) {
            let c0 = if k > l { k - 1 } else { l };
            reflect(h, u, k, refl, c0, (k + 3).min(hi));
            if k > l {
                h[(k + 1, k - 1)] = 0.0;
                h[(k + 2, k - 1)] = 0.0;
            }
        }
        x = h[(k + 1, k)];
        y = h[(k + 2, k)];
        if k + 3 <= hi {
            z = h[(k + 3, k)];
        }
    }
    if let Some(refl) = householder([x, y]) {
        reflect(h, u, hi - 1, refl, hi - 2, hi);
        h[(hi, hi - 2)] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(a: &DMatrix<f64>) {
        let (u, t, _) = real_schur(a).expect("converges");
        let n = a.nrows();
        let back = &u * &t * u.transpose();
        assert!((back - a).norm() <= 1e-13 * a.norm().max(1.0) * n as f64);
        assert!((u.transpose() * &u - DMatrix::identity(n, n)).norm() <= 1e-13 * n as f64);
        for c in 0..n {
            for r in (c + 2)..n {
                assert_eq!(t[(r, c)], 0.0);
            }
        }
        for c in 0..n.saturating_sub(2) {
            assert!(
                t[(c + 1, c)] == 0.0 || t[(c + 2, c + 1)] == 0.0,
                "no adjacent 2x2 blocks"
            );
        }
    }

    #[test]
    fn cyclic_permutation_needs_exceptional_shifts() {
        // The standard shifts do nothing on a cyclic shift; exceptional shifts break it.
        let n = 6;
        let a = DMatrix::from_fn(n, n, |r, c| if r == (c + 1) % n { 1.0 } else { 0.0 });
        check(&a);
    }

    #[test]
    fn defective_triple_eigenvalue() {
        // A Jordan block of order three inside a larger matrix (as in CAREX #6) stalls the
        // local deflation test.
        let n = 7;
        let j = DMatrix::from_fn(n, n, |r, c| {
            if r == c {
                if r < 3 {
                    -20.0
                } else {
                    -(r as f64)
                }
            } else if c == r + 1 {
                1.0
            } else {
                0.0
            }
        });
        let m = DMatrix::from_fn(n, n, |r, c| {
            1.0 / (1.0 + r as f64 + c as f64) + if r == c { 1.0 } else { 0.0 }
        });
        let a = &m * j * m.try_inverse().expect("invertible");
        check(&a);
    }

    #[test]
    fn random_matrices() {
        let mut s = 12345_u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for n in [2, 3, 5, 8, 13, 30, 64] {
            let a = DMatrix::from_fn(n, n, |_, _| next());
            check(&a);
        }
    }
}
