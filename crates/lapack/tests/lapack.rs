//! The LAPACK routines through their exported symbols, against closed forms: a Cholesky
//! factor chosen first, solutions chosen first, the eigenvalues 2 - 2 cos(k pi / (n + 1))
//! of tridiag(-1, 2, -1), diagonal matrices with repeated eigenvalues, and matrices
//! U diag(s) V' built from Householder reflections; plus the `info` codes and workspace
//! queries.

#![allow(clippy::needless_range_loop)] // index loops read as the equations they check

use std::f64::consts::PI;
use std::ffi::{c_char, c_int};

use lapack_sys::{dgesdd_, dgesv_, dgesvd_, dpotrf_, dpotrs_, dsyevr_, ssyevr_};
use ridelab_lapack as _;

/// Column-major `m x n` storage of `f(i, j)` with leading dimension `ld`, padding NaN.
fn matrix(m: usize, n: usize, ld: usize, f: impl Fn(usize, usize) -> f64) -> Vec<f64> {
    let mut a = vec![f64::NAN; ld * n.max(1)];
    for j in 0..n {
        for i in 0..m {
            a[i + j * ld] = f(i, j);
        }
    }
    a
}

fn c(x: u8) -> c_char {
    x as c_char
}

/// The Cholesky factor the tests start from, and `A = L L'` (exact in floating point).
fn known_factor() -> ([[f64; 4]; 4], [[f64; 4]; 4]) {
    let l = [
        [2.0, 0.0, 0.0, 0.0],
        [1.0, 3.0, 0.0, 0.0],
        [-1.0, 2.0, 1.0, 0.0],
        [0.5, 1.0, -2.0, 4.0],
    ];
    let mut a = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            a[i][j] = (0..4).map(|k| l[i][k] * l[j][k]).sum();
        }
    }
    (l, a)
}

fn potrf(uplo: u8, n: c_int, a: &mut [f64], lda: c_int) -> c_int {
    let mut info = 99;
    unsafe { dpotrf_(&c(uplo), &n, a.as_mut_ptr(), &lda, &mut info) };
    info
}

#[test]
fn potrf_recovers_a_known_factor_in_either_triangle() {
    let (l, a) = known_factor();
    for (uplo, upper) in [(b'L', false), (b'U', true)] {
        // The other triangle holds NaN: it must be neither read nor written.
        let mut s = matrix(4, 4, 6, |i, j| {
            if (i <= j) == upper || i == j {
                a[i][j]
            } else {
                f64::NAN
            }
        });
        assert_eq!(potrf(uplo, 4, &mut s, 6), 0);
        for j in 0..4 {
            for i in 0..6 {
                let x = s[i + j * 6];
                let stored = i < 4 && (i == j || (i < j) == upper);
                if stored {
                    let exact = if upper { l[j][i] } else { l[i][j] };
                    assert!((x - exact).abs() < 1e-13, "{i} {j}: {x} vs {exact}");
                } else {
                    assert!(x.is_nan(), "{i} {j} written");
                }
            }
        }
    }
}

#[test]
fn potrf_reports_the_first_minor_that_is_not_positive_definite() {
    // [[1, 2], [2, 1]] has det -3: the minor of order 2 fails.
    let mut a = matrix(2, 2, 2, |i, j| if i == j { 1.0 } else { 2.0 });
    assert_eq!(potrf(b'L', 2, &mut a, 2), 2);
    // The leading 2 x 2 block is positive definite, the 3 x 3 minor singular.
    let mut a = matrix(3, 3, 3, |i, j| {
        [[4.0, 2.0, 2.0], [2.0, 5.0, 1.0], [2.0, 1.0, 1.0]][i][j]
    });
    assert_eq!(potrf(b'U', 3, &mut a, 3), 3);
    let mut a = matrix(2, 2, 2, |i, j| if i == j { f64::NAN } else { 0.0 });
    // Reference LAPACK's `dpotrf2` refuses a NaN pivot, as this crate does; OpenBLAS's own
    // `dpotrf` (0.3.21) lets it through.
    #[cfg(not(feature = "openblas-system"))]
    assert_eq!(potrf(b'U', 2, &mut a, 2), 1);
    // Bad arguments: uplo, then the leading dimension.
    assert_eq!(potrf(b'X', 2, &mut a, 2), -1);
    assert_eq!(potrf(b'U', 2, &mut a, 1), -4);
    assert_eq!(potrf(b'U', 0, &mut [], 1), 0);
}

#[test]
fn potrs_solves_against_a_known_solution() {
    let (_, a) = known_factor();
    let x = [[1.0, -2.0], [0.5, 3.0], [-1.0, 0.0], [2.0, 1.0]];
    for uplo in [b'L', b'U'] {
        let mut f = matrix(4, 4, 4, |i, j| a[i][j]);
        assert_eq!(potrf(uplo, 4, &mut f, 4), 0);
        let mut b = matrix(4, 2, 5, |i, r| (0..4).map(|k| a[i][k] * x[k][r]).sum());
        let (n, nrhs, lda, ldb, mut info) = (4, 2, 4, 5, 99);
        unsafe {
            dpotrs_(
                &c(uplo),
                &n,
                &nrhs,
                f.as_ptr(),
                &lda,
                b.as_mut_ptr(),
                &ldb,
                &mut info,
            )
        };
        assert_eq!(info, 0);
        for r in 0..2 {
            for i in 0..4 {
                assert!((b[i + r * 5] - x[i][r]).abs() < 1e-12);
            }
            assert!(b[4 + r * 5].is_nan());
        }
        let bad_ldb = 3;
        unsafe {
            dpotrs_(
                &c(uplo),
                &n,
                &nrhs,
                f.as_ptr(),
                &lda,
                b.as_mut_ptr(),
                &bad_ldb,
                &mut info,
            )
        };
        assert_eq!(info, -7);
    }
}

#[test]
fn gesv_pivots_and_solves_and_reports_singularity() {
    // A zero leading entry forces a row interchange.
    let a0 = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]];
    let x = [1.0, -1.0, 2.0];
    let mut a = matrix(3, 3, 3, |i, j| a0[i][j]);
    let mut b: Vec<f64> = (0..3)
        .map(|i| (0..3).map(|k| a0[i][k] * x[k]).sum())
        .collect();
    let (n, nrhs, lda, ldb, mut info) = (3, 1, 3, 3, 99);
    let mut ipiv = [0; 3];
    unsafe {
        dgesv_(
            &n,
            &nrhs,
            a.as_mut_ptr(),
            &lda,
            ipiv.as_mut_ptr(),
            b.as_mut_ptr(),
            &ldb,
            &mut info,
        )
    };
    assert_eq!(info, 0);
    assert_eq!(ipiv[0], 3, "the largest entry of column 1 is in row 3");
    for i in 0..3 {
        assert!((b[i] - x[i]).abs() < 1e-14);
    }
    // Rank 1: U(2, 2) is exactly zero.
    let mut a = matrix(2, 2, 2, |i, j| [[1.0, 2.0], [2.0, 4.0]][i][j]);
    let (n, mut b) = (2, [1.0, 1.0]);
    unsafe {
        dgesv_(
            &n,
            &nrhs,
            a.as_mut_ptr(),
            &n,
            ipiv.as_mut_ptr(),
            b.as_mut_ptr(),
            &n,
            &mut info,
        )
    };
    assert_eq!(info, 2);
}

/// What `dsyevr_` returned.
struct Eigen {
    info: c_int,
    m: c_int,
    w: Vec<f64>,
    z: Vec<f64>,
    isuppz: Vec<c_int>,
}

/// Calls `dsyevr_` with a workspace query first, as Clarabel does.
#[allow(clippy::too_many_arguments)]
fn syevr(
    jobz: u8,
    range: u8,
    uplo: u8,
    n: usize,
    a: &mut [f64],
    lda: usize,
    (vl, vu): (f64, f64),
    (il, iu): (c_int, c_int),
) -> Eigen {
    let ni = n as c_int;
    let (lda, ldz) = (lda as c_int, ni.max(1));
    let mut out = Eigen {
        info: 99,
        m: -1,
        w: vec![f64::NAN; n],
        z: vec![f64::NAN; (n * n).max(1)],
        isuppz: vec![0; 2 * n],
    };
    let (mut work, mut iwork) = (vec![0.0], vec![0]);
    let (mut lwork, mut liwork) = (-1, -1);
    for _ in 0..2 {
        unsafe {
            dsyevr_(
                &c(jobz),
                &c(range),
                &c(uplo),
                &ni,
                a.as_mut_ptr(),
                &lda,
                &vl,
                &vu,
                &il,
                &iu,
                &-1.0,
                &mut out.m,
                out.w.as_mut_ptr(),
                out.z.as_mut_ptr(),
                &ldz,
                out.isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut out.info,
            )
        };
        if out.info != 0 || lwork != -1 {
            break;
        }
        (lwork, liwork) = (work[0] as c_int, iwork[0]);
        assert!(
            lwork >= 26 * ni && liwork >= 10 * ni,
            "query below LAPACK's minimum"
        );
        work.resize(lwork as usize, 0.0);
        iwork.resize(liwork as usize, 0);
    }
    out
}

/// tridiag(-1, 2, -1) of order n, stored in the triangle `uplo` with NaN in the other.
fn toeplitz(n: usize, lda: usize, upper: bool) -> Vec<f64> {
    matrix(n, n, lda, |i, j| {
        if i != j && (i < j) != upper {
            f64::NAN
        } else {
            match i.abs_diff(j) {
                0 => 2.0,
                1 => -1.0,
                _ => 0.0,
            }
        }
    })
}

fn toeplitz_eigenvalue(k: usize, n: usize) -> f64 {
    2.0 - 2.0 * (k as f64 * PI / (n as f64 + 1.0)).cos()
}

/// Checks that the first `m` columns of `z` are orthonormal and satisfy A v = lambda v for
/// the symmetric matrix `full`.
fn assert_eigenpairs(full: &dyn Fn(usize, usize) -> f64, n: usize, e: &Eigen) {
    let m = e.m as usize;
    let z = |i: usize, k: usize| e.z[i + k * n];
    for k in 0..m {
        for l in 0..m {
            let dot: f64 = (0..n).map(|i| z(i, k) * z(i, l)).sum();
            let delta = if k == l { 1.0 } else { 0.0 };
            assert!((dot - delta).abs() < 1e-12, "v{k} . v{l} = {dot}");
        }
        for i in 0..n {
            let av: f64 = (0..n).map(|j| full(i, j) * z(j, k)).sum();
            assert!(
                (av - e.w[k] * z(i, k)).abs() < 1e-12,
                "residual of pair {k}"
            );
        }
    }
}

#[test]
fn syevr_finds_the_toeplitz_spectrum_from_either_triangle() {
    let n = 8;
    let full = |i: usize, j: usize| match i.abs_diff(j) {
        0 => 2.0,
        1 => -1.0,
        _ => 0.0,
    };
    for (uplo, upper) in [(b'U', true), (b'l', false)] {
        let mut a = toeplitz(n, 10, upper);
        let e = syevr(b'V', b'A', uplo, n, &mut a, 10, (0.0, 0.0), (0, 0));
        assert_eq!((e.info, e.m), (0, n as c_int));
        for k in 0..n {
            assert!(
                (e.w[k] - toeplitz_eigenvalue(k + 1, n)).abs() < 1e-13,
                "lambda {k}"
            );
        }
        assert_eigenpairs(&full, n, &e);
        // Every eigenvector of this matrix is nonzero in its first and last entry.
        assert!(e.isuppz.chunks(2).all(|s| s == [1, n as c_int]));
        // Values only, with Clarabel's one-element dummy for Z.
        let mut a = toeplitz(n, n, upper);
        let e = syevr(b'N', b'A', uplo, n, &mut a, n, (0.0, 0.0), (0, 0));
        assert_eq!((e.info, e.m), (0, n as c_int));
        assert!((e.w[0] - toeplitz_eigenvalue(1, n)).abs() < 1e-13);
    }
}

#[test]
fn syevr_orders_repeated_eigenvalues_of_a_diagonal_matrix() {
    let d = [3.0, 1.0, 3.0, 2.0, 1.0];
    let full = |i: usize, j: usize| if i == j { d[i] } else { 0.0 };
    let mut a = matrix(5, 5, 5, full);
    let e = syevr(b'V', b'A', b'U', 5, &mut a, 5, (0.0, 0.0), (0, 0));
    assert_eq!(e.info, 0);
    assert_eq!(e.w, [1.0, 1.0, 2.0, 3.0, 3.0]);
    assert_eigenpairs(&full, 5, &e);
}

#[test]
fn syevr_selects_by_index_and_by_interval() {
    let n = 7;
    let lambda: Vec<f64> = (1..=n).map(|k| toeplitz_eigenvalue(k, n)).collect();
    let full = |i: usize, j: usize| match i.abs_diff(j) {
        0 => 2.0,
        1 => -1.0,
        _ => 0.0,
    };
    let mut a = toeplitz(n, n, true);
    let e = syevr(b'V', b'I', b'U', n, &mut a, n, (0.0, 0.0), (2, 4));
    assert_eq!((e.info, e.m), (0, 3));
    for k in 0..3 {
        assert!((e.w[k] - lambda[k + 1]).abs() < 1e-13);
    }
    assert_eigenpairs(&full, n, &e);
    // (vl, vu] between the 2nd and 3rd and between the 5th and 6th eigenvalues.
    let bounds = ((lambda[1] + lambda[2]) / 2.0, (lambda[4] + lambda[5]) / 2.0);
    let e = syevr(b'V', b'V', b'U', n, &mut a, n, bounds, (0, 0));
    assert_eq!((e.info, e.m), (0, 3));
    for k in 0..3 {
        assert!((e.w[k] - lambda[k + 2]).abs() < 1e-13);
    }
    assert_eigenpairs(&full, n, &e);
    // An interval with no eigenvalue in it.
    let e = syevr(b'N', b'V', b'U', n, &mut a, n, (10.0, 11.0), (0, 0));
    assert_eq!((e.info, e.m), (0, 0));
}

#[test]
fn syevr_argument_errors() {
    let mut a = toeplitz(4, 4, true);
    let run =
        |jobz, range, vlu, ilu, a: &mut [f64]| syevr(jobz, range, b'U', 4, a, 4, vlu, ilu).info;
    assert_eq!(run(b'X', b'A', (0.0, 0.0), (0, 0), &mut a), -1);
    assert_eq!(run(b'N', b'X', (0.0, 0.0), (0, 0), &mut a), -2);
    assert_eq!(run(b'N', b'V', (1.0, 1.0), (0, 0), &mut a), -8);
    assert_eq!(run(b'N', b'I', (0.0, 0.0), (0, 2), &mut a), -9);
    assert_eq!(run(b'N', b'I', (0.0, 0.0), (2, 5), &mut a), -10);
    let e = syevr(b'N', b'A', b'U', 4, &mut a, 3, (0.0, 0.0), (0, 0));
    assert_eq!(e.info, -6);
    let e = syevr(b'N', b'A', b'U', 0, &mut [], 1, (0.0, 0.0), (0, 0));
    assert_eq!((e.info, e.m), (0, 0));
    // A workspace below the documented minimum, and a non-finite matrix.
    let (n, mut m, mut info) = (4, 0, 0);
    let (mut w, mut z, mut isuppz) = ([0.0; 4], [0.0; 16], [0; 8]);
    let (mut work, mut iwork) = (vec![0.0; 104], vec![0; 40]);
    for (lwork, liwork, expected) in [(103, 40, -18), (104, 39, -20), (104, 40, 0)] {
        unsafe {
            dsyevr_(
                &c(b'V'),
                &c(b'A'),
                &c(b'U'),
                &n,
                a.as_mut_ptr(),
                &n,
                &0.0,
                &0.0,
                &0,
                &0,
                &0.0,
                &mut m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &n,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut info,
            )
        };
        assert_eq!(info, expected);
    }
    // This crate refuses a non-finite matrix; LAPACK returns info = 0 and NaN values.
    #[cfg(not(feature = "openblas-system"))]
    {
        a[0] = f64::INFINITY;
        assert!(run(b'N', b'A', (0.0, 0.0), (0, 0), &mut a) > 0);
    }
}

#[test]
fn ssyevr_is_exported_too() {
    let a: Vec<f32> = toeplitz(5, 5, true).iter().map(|&x| x as f32).collect();
    let mut a = a;
    let (n, mut m, mut info) = (5, 0, 0);
    let (mut w, mut z, mut isuppz) = ([0f32; 5], [0f32; 1], [0; 10]);
    let (mut work, mut iwork) = ([0f32; 130], [0; 50]);
    unsafe {
        ssyevr_(
            &c(b'N'),
            &c(b'A'),
            &c(b'U'),
            &n,
            a.as_mut_ptr(),
            &n,
            &0.0,
            &0.0,
            &0,
            &0,
            &-1.0,
            &mut m,
            w.as_mut_ptr(),
            z.as_mut_ptr(),
            &n,
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &130,
            iwork.as_mut_ptr(),
            &50,
            &mut info,
        )
    };
    assert_eq!((info, m), (0, 5));
    for k in 0..5 {
        assert!((f64::from(w[k]) - toeplitz_eigenvalue(k + 1, 5)).abs() < 1e-5);
    }
}

/// The Householder reflection I - 2 u u' / (u' u): orthogonal and symmetric.
fn householder(u: &[f64]) -> Vec<Vec<f64>> {
    let uu: f64 = u.iter().map(|x| x * x).sum();
    (0..u.len())
        .map(|i| {
            (0..u.len())
                .map(|j| f64::from(u8::from(i == j)) - 2.0 * u[i] * u[j] / uu)
                .collect()
        })
        .collect()
}

/// `A = U[:, :k] diag(s) V[:, :k]'` with U, V Householder reflections of orders m and n.
fn known_svd(m: usize, n: usize, s: &[f64]) -> Vec<Vec<f64>> {
    let u = householder(&(0..m).map(|i| 1.0 + i as f64).collect::<Vec<_>>());
    let v = householder(
        &(0..n)
            .map(|i| (i as f64 - 1.5).powi(2) + 0.5)
            .collect::<Vec<_>>(),
    );
    (0..m)
        .map(|i| {
            (0..n)
                .map(|j| (0..s.len()).map(|k| u[i][k] * s[k] * v[j][k]).sum())
                .collect()
        })
        .collect()
}

/// What an SVD call returned: `info`, s, U (`ldu` = m, `ucols` columns), V' (`ldvt` rows),
/// A afterwards, work[0].
struct Svd {
    info: c_int,
    s: Vec<f64>,
    u: Vec<f64>,
    vt: Vec<f64>,
    a: Vec<f64>,
    work0: f64,
}

/// Calls `dgesdd_` (`jobu = None`) or `dgesvd_` with a workspace query first.
fn svd(jobs: (u8, Option<u8>), a0: &[Vec<f64>], ldvt: usize, lwork_override: Option<c_int>) -> Svd {
    let (m, n) = (a0.len(), a0[0].len());
    let mn = m.min(n);
    let (mi, ni, lda, ldu, ldvt_i) = (
        m as c_int,
        n as c_int,
        m as c_int,
        m as c_int,
        ldvt as c_int,
    );
    let mut out = Svd {
        info: 99,
        s: vec![f64::NAN; mn],
        u: vec![f64::NAN; m * m],
        vt: vec![f64::NAN; ldvt * n],
        a: matrix(m, n, m, |i, j| a0[i][j]),
        work0: 0.0,
    };
    let mut work = vec![0.0];
    let mut iwork = vec![0; 8 * mn];
    let mut lwork = -1;
    for _ in 0..2 {
        unsafe {
            match jobs {
                (jobz, None) => dgesdd_(
                    &c(jobz),
                    &mi,
                    &ni,
                    out.a.as_mut_ptr(),
                    &lda,
                    out.s.as_mut_ptr(),
                    out.u.as_mut_ptr(),
                    &ldu,
                    out.vt.as_mut_ptr(),
                    &ldvt_i,
                    work.as_mut_ptr(),
                    &lwork,
                    iwork.as_mut_ptr(),
                    &mut out.info,
                ),
                (jobu, Some(jobvt)) => dgesvd_(
                    &c(jobu),
                    &c(jobvt),
                    &mi,
                    &ni,
                    out.a.as_mut_ptr(),
                    &lda,
                    out.s.as_mut_ptr(),
                    out.u.as_mut_ptr(),
                    &ldu,
                    out.vt.as_mut_ptr(),
                    &ldvt_i,
                    work.as_mut_ptr(),
                    &lwork,
                    &mut out.info,
                ),
            }
        }
        if out.info != 0 || lwork != -1 {
            break;
        }
        lwork = lwork_override.unwrap_or(work[0] as c_int);
        work.resize(work[0] as usize, 0.0);
    }
    out.work0 = work[0];
    out
}

/// Checks orthonormal columns of the `rows x cols` matrix `f`.
fn assert_orthonormal_columns(f: impl Fn(usize, usize) -> f64, rows: usize, cols: usize) {
    for k in 0..cols {
        for l in 0..cols {
            let dot: f64 = (0..rows).map(|i| f(i, k) * f(i, l)).sum();
            assert!(
                (dot - f64::from(u8::from(k == l))).abs() < 1e-12,
                "{k} . {l}: {dot}"
            );
        }
    }
}

/// Checks s against the known values and A = U diag(s) V' with orthonormal factors.
fn assert_svd(
    a0: &[Vec<f64>],
    s: &[f64],
    out: &Svd,
    u: &dyn Fn(usize, usize) -> f64,
    ucols: usize,
    vt: &dyn Fn(usize, usize) -> f64,
    vrows: usize,
) {
    let (m, n) = (a0.len(), a0[0].len());
    assert_eq!(out.info, 0);
    for k in 0..s.len() {
        assert!(
            (out.s[k] - s[k]).abs() < 1e-12,
            "s{k}: {} vs {}",
            out.s[k],
            s[k]
        );
    }
    assert_orthonormal_columns(u, m, ucols);
    assert_orthonormal_columns(|j, k| vt(k, j), n, vrows);
    for i in 0..m {
        for j in 0..n {
            let x: f64 = (0..s.len()).map(|k| u(i, k) * out.s[k] * vt(k, j)).sum();
            assert!((x - a0[i][j]).abs() < 1e-12, "A[{i}][{j}]");
        }
    }
}

#[test]
fn gesdd_and_gesvd_recover_known_singular_values_tall_and_wide() {
    let s = [5.0, 3.0, 2.0, 0.5];
    for wide in [false, true] {
        let tall = known_svd(6, 4, &s);
        let a0 = if wide {
            (0..4)
                .map(|j| (0..6).map(|i| tall[i][j]).collect())
                .collect()
        } else {
            tall
        };
        let (m, n) = (a0.len(), a0[0].len());
        let mn = m.min(n);
        // Clarabel's call ('S', compact), then the full factors ('A').
        for jobs in [(b'S', None), (b'S', Some(b'S'))] {
            let out = svd(jobs, &a0, mn, None);
            let (u, vt) = (|i, k| out.u[i + k * m], |k, j| out.vt[k + j * mn]);
            assert_svd(&a0, &s, &out, &u, mn, &vt, mn);
        }
        for jobs in [(b'A', None), (b'a', Some(b'A'))] {
            let out = svd(jobs, &a0, n, None);
            let (u, vt) = (|i, k| out.u[i + k * m], |k, j| out.vt[k + j * n]);
            assert_svd(&a0, &s, &out, &u, m, &vt, n);
            assert_orthonormal_columns(u, m, m);
            assert_orthonormal_columns(|j, k| vt(k, j), n, n);
        }
        // No vectors: only the values, U and V' untouched.
        for jobs in [(b'N', None), (b'N', Some(b'N'))] {
            let out = svd(jobs, &a0, 1, None);
            assert_eq!(out.info, 0);
            for k in 0..4 {
                assert!((out.s[k] - s[k]).abs() < 1e-12);
            }
            assert!(out.u.iter().all(|x| x.is_nan()));
        }
        // 'O': gesdd writes U over A when m >= n and V' otherwise; gesvd as asked.
        let out = svd((b'O', None), &a0, n, None);
        let a = out.a.clone();
        if wide {
            let (u, vt) = (|i, k| out.u[i + k * m], |k, j| a[k + j * m]);
            assert_svd(&a0, &s, &out, &u, mn, &vt, mn);
        } else {
            let (u, vt) = (|i, k| a[i + k * m], |k, j| out.vt[k + j * n]);
            assert_svd(&a0, &s, &out, &u, mn, &vt, mn);
        }
        let out = svd((b'O', Some(b'S')), &a0, mn, None);
        let a = out.a.clone();
        let (u, vt) = (|i, k| a[i + k * m], |k, j| out.vt[k + j * mn]);
        assert_svd(&a0, &s, &out, &u, mn, &vt, mn);
    }
}

#[test]
fn svd_workspace_queries_and_argument_errors() {
    let a0 = known_svd(6, 4, &[5.0, 3.0, 2.0, 0.5]);
    // At least the documented minimum workspaces, for m = 6, n = 4 (this crate returns
    // exactly that; LAPACK a larger optimum for its blocked code).
    assert!(svd((b'S', None), &a0, 4, None).work0 >= (4 * 16 + 7 * 4) as f64);
    // max(3 mn + mx, 5 mn) = max(18, 20).
    assert!(svd((b'S', Some(b'S')), &a0, 4, None).work0 >= 20.0);
    // This crate enforces dgesdd's documented bound; LAPACK checks a smaller minimum that
    // depends on its internal path (76 here).
    #[cfg(not(feature = "openblas-system"))]
    assert_eq!(
        svd((b'S', None), &a0, 4, Some(4 * 16 + 7 * 4 - 1)).info,
        -12
    );
    assert_eq!(svd((b'S', Some(b'S')), &a0, 4, Some(19)).info, -13);
    assert_eq!(svd((b'X', None), &a0, 4, None).info, -1);
    assert_eq!(svd((b'S', Some(b'X')), &a0, 4, None).info, -2);
    assert_eq!(svd((b'O', Some(b'O')), &a0, 4, None).info, -2);
    assert_eq!(svd((b'A', None), &a0, 3, None).info, -10);
    assert_eq!(svd((b'S', Some(b'S')), &a0, 3, None).info, -11);
    let mut nan = a0.clone();
    nan[2][1] = f64::NAN;
    assert_eq!(svd((b'S', None), &nan, 4, None).info, -4);
    assert!(svd((b'S', Some(b'S')), &nan, 4, None).info > 0);
}
