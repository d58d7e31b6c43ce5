//! The BLAS routines through their exported symbols, against products worked out by hand:
//! transposes, `alpha`/`beta`, leading dimensions larger than the rows (padding filled
//! with NaN, which must be neither read nor written), `beta = 0` over a NaN output, and
//! only the `uplo` triangle touched by `?syrk`/`?syr2k`/`?symv`.

#![allow(clippy::needless_range_loop)] // index loops read as the equations they check

use std::ffi::{c_char, c_int};

use blas_sys::{dgemm_, dgemv_, dsymv_, dsyr2k_, dsyrk_, sgemm_};
use ridelab_lapack as _;

/// Stores the rows `rows` column-major with leading dimension `ld`, padding with NaN.
fn store(rows: &[&[f64]], ld: usize) -> Vec<f64> {
    let (m, n) = (rows.len(), rows[0].len());
    assert!(ld >= m);
    let mut a = vec![f64::NAN; ld * n];
    for (i, row) in rows.iter().enumerate() {
        for (j, &x) in row.iter().enumerate() {
            a[i + j * ld] = x;
        }
    }
    a
}

fn transpose(rows: &[&[f64]]) -> Vec<Vec<f64>> {
    (0..rows[0].len())
        .map(|j| rows.iter().map(|r| r[j]).collect())
        .collect()
}

fn refs(rows: &[Vec<f64>]) -> Vec<&[f64]> {
    rows.iter().map(|r| r.as_slice()).collect()
}

#[allow(clippy::too_many_arguments)]
fn gemm(
    ta: u8,
    tb: u8,
    (m, n, k): (c_int, c_int, c_int),
    alpha: f64,
    a: &[f64],
    lda: c_int,
    b: &[f64],
    ldb: c_int,
    beta: f64,
    c: &mut [f64],
    ldc: c_int,
) {
    let (ta, tb) = (ta as c_char, tb as c_char);
    unsafe {
        dgemm_(
            &ta,
            &tb,
            &m,
            &n,
            &k,
            &alpha,
            a.as_ptr(),
            &lda,
            b.as_ptr(),
            &ldb,
            &beta,
            c.as_mut_ptr(),
            &ldc,
        )
    };
}

const A: [&[f64]; 2] = [&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]];
const B: [&[f64]; 3] = [&[7.0, 8.0], &[9.0, 10.0], &[11.0, 12.0]];
/// A B, worked out by hand.
const AB: [[f64; 2]; 2] = [[58.0, 64.0], [139.0, 154.0]];

/// Checks the 2 x 2 result at leading dimension `ld` and that its padding is still NaN.
fn assert_result(c: &[f64], ld: usize, expected: [[f64; 2]; 2]) {
    for j in 0..2 {
        for i in 0..ld {
            let x = c[i + j * ld];
            if i < 2 {
                assert_eq!(x, expected[i][j], "C[{i}][{j}]");
            } else {
                assert!(x.is_nan(), "padding C[{i}][{j}] written");
            }
        }
    }
}

#[test]
fn gemm_all_transposes_with_padded_leading_dimensions() {
    let (at, bt) = (transpose(&A), transpose(&B));
    let c0 = [[1.0, -2.0], [3.0, 0.5]];
    let expected = [0, 1].map(|i| [0, 1].map(|j| 2.0 * AB[i][j] - c0[i][j]));
    for (ta, tb) in [(b'N', b'N'), (b'T', b'N'), (b'N', b'T'), (b't', b'c')] {
        let (a, lda) = if ta == b'N' {
            (store(&A, 4), 4)
        } else {
            (store(&refs(&at), 5), 5)
        };
        let (b, ldb) = if tb == b'N' {
            (store(&B, 3), 3)
        } else {
            (store(&refs(&bt), 6), 6)
        };
        let mut c = store(&[&c0[0], &c0[1]], 3);
        gemm(ta, tb, (2, 2, 3), 2.0, &a, lda, &b, ldb, -1.0, &mut c, 3);
        assert_result(&c, 3, expected);
    }
}

#[test]
fn gemm_beta_zero_does_not_read_c() {
    let (a, b) = (store(&A, 2), store(&B, 3));
    let mut c = vec![f64::NAN; 6];
    gemm(b'N', b'N', (2, 2, 3), 1.0, &a, 2, &b, 3, 0.0, &mut c, 3);
    assert_result(&c, 3, AB);
}

/// The reference BLAS's rule, which this crate follows; OpenBLAS (0.3.21 at least) reads
/// A and B anyway, so a NaN there propagates, and the test is for the pure-Rust back end.
#[cfg(not(feature = "openblas-system"))]
#[test]
fn gemm_alpha_zero_does_not_read_a_or_b() {
    let (a, b) = (vec![f64::NAN; 6], vec![f64::NAN; 6]);
    let mut c = store(&[&[1.0, 2.0], &[3.0, 4.0]], 2);
    gemm(b'N', b'N', (2, 2, 3), 0.0, &a, 2, &b, 3, 3.0, &mut c, 2);
    assert_result(&c, 2, [[3.0, 6.0], [9.0, 12.0]]);
    // alpha = 0 and beta = 0 set C to zero, NaN or not.
    let mut c = vec![f64::NAN; 4];
    gemm(b'N', b'N', (2, 2, 3), 0.0, &a, 2, &b, 3, 0.0, &mut c, 2);
    assert_result(&c, 2, [[0.0; 2]; 2]);
}

#[test]
fn gemm_with_k_zero_scales_c() {
    let mut c = store(&[&[1.0, 2.0], &[3.0, 4.0]], 2);
    gemm(b'N', b'N', (2, 2, 0), 1.0, &[], 2, &[], 1, -2.0, &mut c, 2);
    assert_result(&c, 2, [[-2.0, -4.0], [-6.0, -8.0]]);
}

#[test]
fn gemm_with_a_bad_argument_changes_nothing() {
    let (a, b) = (store(&A, 2), store(&B, 3));
    let mut c = store(&[&[1.0, 2.0], &[3.0, 4.0]], 2);
    // A bad option character, then a leading dimension below the rows of A.
    gemm(b'X', b'N', (2, 2, 3), 1.0, &a, 2, &b, 3, 0.0, &mut c, 2);
    assert_result(&c, 2, [[1.0, 2.0], [3.0, 4.0]]);
    gemm(b'N', b'N', (2, 2, 3), 1.0, &a, 1, &b, 3, 0.0, &mut c, 2);
    assert_result(&c, 2, [[1.0, 2.0], [3.0, 4.0]]);
}

#[test]
fn sgemm_is_exported_too() {
    let a: Vec<f32> = store(&A, 2).iter().map(|&x| x as f32).collect();
    let b: Vec<f32> = store(&B, 3).iter().map(|&x| x as f32).collect();
    let mut c = vec![f32::NAN; 4];
    let (t, m, n, k, lda, ldb, ldc, one, zero) = (b'N' as c_char, 2, 2, 3, 2, 3, 2, 1f32, 0f32);
    unsafe {
        sgemm_(
            &t,
            &t,
            &m,
            &n,
            &k,
            &one,
            a.as_ptr(),
            &lda,
            b.as_ptr(),
            &ldb,
            &zero,
            c.as_mut_ptr(),
            &ldc,
        )
    };
    assert_eq!(c, [58.0, 139.0, 64.0, 154.0]);
}

#[allow(clippy::too_many_arguments)]
fn gemv(
    t: u8,
    (m, n): (c_int, c_int),
    alpha: f64,
    a: &[f64],
    lda: c_int,
    x: &[f64],
    incx: c_int,
    beta: f64,
    y: &mut [f64],
    incy: c_int,
) {
    let t = t as c_char;
    unsafe {
        dgemv_(
            &t,
            &m,
            &n,
            &alpha,
            a.as_ptr(),
            &lda,
            x.as_ptr(),
            &incx,
            &beta,
            y.as_mut_ptr(),
            &incy,
        )
    };
}

#[test]
fn gemv_plain_transposed_and_strided() {
    let a = store(&A, 3);
    // 2 A (1, 2, 3) + 3 (-1, -2) = (25, 58).
    let mut y = [-1.0, -2.0];
    gemv(
        b'N',
        (2, 3),
        2.0,
        &a,
        3,
        &[1.0, 2.0, 3.0],
        1,
        3.0,
        &mut y,
        1,
    );
    assert_eq!(y, [25.0, 58.0]);
    // 2 A' (1, 2) + 3 (-1, -2, -3) = (15, 18, 21).
    let mut y = [-1.0, -2.0, -3.0];
    gemv(b'T', (2, 3), 2.0, &a, 3, &[1.0, 2.0], 1, 3.0, &mut y, 1);
    assert_eq!(y, [15.0, 18.0, 21.0]);
    // x = (1, 2, 3) stored backwards (incx = -1), y every other element, beta = 0 over NaN.
    let mut y = [f64::NAN, 7.0, f64::NAN];
    gemv(
        b'N',
        (2, 3),
        1.0,
        &a,
        3,
        &[3.0, 2.0, 1.0],
        -1,
        0.0,
        &mut y,
        2,
    );
    assert_eq!(y[..2], [14.0, 7.0]);
    assert_eq!(y[2], 32.0);
}

#[test]
fn symv_reads_only_its_triangle() {
    // The symmetric matrix [[1, 2, 4], [2, 3, 5], [4, 5, 6]] times (1, -2, 3) is (9, 11, 12).
    let upper = store(
        &[
            &[1.0, 2.0, 4.0],
            &[f64::NAN, 3.0, 5.0],
            &[f64::NAN, f64::NAN, 6.0],
        ],
        4,
    );
    let lower = store(
        &[
            &[1.0, f64::NAN, f64::NAN],
            &[2.0, 3.0, f64::NAN],
            &[4.0, 5.0, 6.0],
        ],
        3,
    );
    for (uplo, a, lda) in [(b'U', &upper, 4), (b'l', &lower, 3)] {
        let mut y = [1.0, 1.0, 1.0];
        let (u, n, alpha, beta, inc) = (uplo as c_char, 3, 2.0, -1.0, 1);
        let x = [1.0, -2.0, 3.0];
        unsafe {
            dsymv_(
                &u,
                &n,
                &alpha,
                a.as_ptr(),
                &lda,
                x.as_ptr(),
                &inc,
                &beta,
                y.as_mut_ptr(),
                &inc,
            )
        };
        assert_eq!(y, [17.0, 21.0, 23.0]);
    }
}

/// Calls `dsyrk_` on an `n x n` output held at leading dimension `ld`.
#[allow(clippy::too_many_arguments)]
fn syrk(
    uplo: u8,
    t: u8,
    (n, k): (c_int, c_int),
    alpha: f64,
    a: &[f64],
    lda: c_int,
    beta: f64,
    c: &mut [f64],
    ldc: c_int,
) {
    let (u, t) = (uplo as c_char, t as c_char);
    unsafe {
        dsyrk_(
            &u,
            &t,
            &n,
            &k,
            &alpha,
            a.as_ptr(),
            &lda,
            &beta,
            c.as_mut_ptr(),
            &ldc,
        )
    };
}

/// Checks the `uplo` triangle of the `n x n` matrix at `ld` against `expected` and that
/// every other stored element (the other triangle and the padding) is still NaN.
fn assert_triangle(c: &[f64], ld: usize, upper: bool, expected: &[&[f64]]) {
    let n = expected.len();
    for j in 0..n {
        for i in 0..ld {
            let inside = i < n && if upper { i <= j } else { i >= j };
            let x = c[i + j * ld];
            if inside {
                assert_eq!(x, expected[i][j], "C[{i}][{j}]");
            } else {
                assert!(x.is_nan(), "C[{i}][{j}] outside the triangle written");
            }
        }
    }
}

#[test]
fn syrk_touches_only_its_triangle() {
    // A A' and A' A for A = [[1, 2, 3], [4, 5, 6]], by hand.
    let aat: [&[f64]; 2] = [&[14.0, 32.0], &[32.0, 77.0]];
    let ata: [&[f64]; 3] = [
        &[17.0, 22.0, 27.0],
        &[22.0, 29.0, 36.0],
        &[27.0, 36.0, 45.0],
    ];
    let a = store(&A, 3);
    for (uplo, upper) in [(b'U', true), (b'L', false)] {
        let mut c = vec![f64::NAN; 3 * 2];
        syrk(uplo, b'N', (2, 3), 1.0, &a, 3, 0.0, &mut c, 3);
        assert_triangle(&c, 3, upper, &aat);
        let mut c = vec![f64::NAN; 4 * 3];
        syrk(uplo, b'T', (3, 2), 1.0, &a, 3, 0.0, &mut c, 4);
        assert_triangle(&c, 4, upper, &ata);
    }
    // alpha and beta: 2 A A' - C0 on the upper triangle.
    let mut c = store(&[&[1.0, 1.0], &[f64::NAN, 2.0]], 2);
    syrk(b'U', b'N', (2, 3), 2.0, &a, 3, -1.0, &mut c, 2);
    assert_triangle(&c, 2, true, &[&[27.0, 63.0], &[63.0, 152.0]]);
}

#[test]
fn syr2k_touches_only_its_triangle() {
    // A = [[1, 0], [0, 1], [1, 1]], B = [[1, 2], [3, 4], [5, 6]]: A B' + B A', by hand,
    // times alpha = 1/2 (as Clarabel calls it).
    let a: [&[f64]; 3] = [&[1.0, 0.0], &[0.0, 1.0], &[1.0, 1.0]];
    let b: [&[f64]; 3] = [&[1.0, 2.0], &[3.0, 4.0], &[5.0, 6.0]];
    let expected: [&[f64]; 3] = [&[1.0, 2.5, 4.0], &[2.5, 4.0, 6.5], &[4.0, 6.5, 11.0]];
    let (at, bt) = (transpose(&a), transpose(&b));
    for (uplo, upper) in [(b'U', true), (b'L', false)] {
        for t in [b'N', b'T'] {
            let (sa, sb, ld) = if t == b'N' {
                (store(&a, 4), store(&b, 4), 4)
            } else {
                (store(&refs(&at), 2), store(&refs(&bt), 2), 2)
            };
            let mut c = vec![f64::NAN; 5 * 3];
            let (u, tc, n, k, alpha, beta, ldc) =
                (uplo as c_char, t as c_char, 3, 2, 0.5, 0.0, 5 as c_int);
            unsafe {
                dsyr2k_(
                    &u,
                    &tc,
                    &n,
                    &k,
                    &alpha,
                    sa.as_ptr(),
                    &ld,
                    sb.as_ptr(),
                    &ld,
                    &beta,
                    c.as_mut_ptr(),
                    &ldc,
                )
            };
            assert_triangle(&c, 5, upper, &expected);
        }
    }
}
