//! Level 2 and 3 BLAS: `gemm`, `gemv`, `symv`, `syrk` and `syr2k` on column-major storage.
//!
//! Each kernel first checks its arguments in the reference implementation's order and, on
//! a bad one, returns its position (what the reference passes to `xerbla`); only then does
//! it ask its `arrays` closure for the arrays, whose extents follow from valid arguments
//! alone. Then it makes
//! the reference's quick returns, so that `alpha = 0` reads neither `A` nor `B`, and
//! `beta = 0` sets the output without reading it (a NaN there does not propagate).
//!
//! ## Reference
//!
//! Dongarra, Du Croz, Hammarling & Duff, "A set of level 3 basic linear algebra
//! subprograms", ACM TOMS 16 (1990) 1-17; Dongarra, Du Croz, Hammarling & Hanson, "An
//! extended set of FORTRAN basic linear algebra subprograms", ACM TOMS 14 (1988) 1-17.

#![allow(clippy::too_many_arguments)] // the BLAS argument lists, one to one

use crate::scalar::{trans_arg, upper_arg, vector_index, Real};

/// `c <- beta c` over the given index range of column `j`, without reading `c` when
/// `beta = 0`.
fn scale<T: Real>(c: &mut [T], beta: T, range: std::ops::Range<usize>) {
    if beta == T::zero() {
        c[range].iter_mut().for_each(|x| *x = T::zero());
    } else if beta != T::one() {
        c[range].iter_mut().for_each(|x| *x *= beta);
    }
}

/// Rows of the triangle `uplo` in column `j` of an `n x n` matrix.
fn triangle_rows(upper: bool, j: usize, n: usize) -> std::ops::Range<usize> {
    if upper {
        0..j + 1
    } else {
        j..n
    }
}

/// `C <- alpha op(A) op(B) + beta C` with `C` `m x n`, `op(A)` `m x k`, `op(B)` `k x n`.
pub fn gemm<'a, T: Real>(
    transa: u8,
    transb: u8,
    m: i32,
    n: i32,
    k: i32,
    alpha: T,
    lda: i32,
    ldb: i32,
    beta: T,
    ldc: i32,
    arrays: impl FnOnce() -> (&'a [T], &'a [T], &'a mut [T]),
) -> Result<(), i32> {
    let ta = trans_arg(transa).ok_or(1)?;
    let tb = trans_arg(transb).ok_or(2)?;
    let nrowa = if ta { k } else { m };
    let nrowb = if tb { n } else { k };
    if m < 0 {
        return Err(3);
    }
    if n < 0 {
        return Err(4);
    }
    if k < 0 {
        return Err(5);
    }
    if lda < nrowa.max(1) {
        return Err(8);
    }
    if ldb < nrowb.max(1) {
        return Err(10);
    }
    if ldc < m.max(1) {
        return Err(13);
    }
    if m == 0 || n == 0 || ((alpha == T::zero() || k == 0) && beta == T::one()) {
        return Ok(());
    }
    let (a, b, c) = arrays();
    let (m, n, k) = (m as usize, n as usize, k as usize);
    let (lda, ldb, ldc) = (lda as usize, ldb as usize, ldc as usize);
    for j in 0..n {
        let col = j * ldc;
        scale(c, beta, col..col + m);
        if alpha == T::zero() {
            continue;
        }
        let bj = |l: usize| if tb { b[j + l * ldb] } else { b[l + j * ldb] };
        if ta {
            for i in 0..m {
                let dot = (0..k).fold(T::zero(), |s, l| s + a[l + i * lda] * bj(l));
                c[col + i] += alpha * dot;
            }
        } else {
            for l in 0..k {
                let t = alpha * bj(l);
                let al = &a[l * lda..l * lda + m];
                c[col..col + m]
                    .iter_mut()
                    .zip(al)
                    .for_each(|(ci, &ai)| *ci += t * ai);
            }
        }
    }
    Ok(())
}

/// `y <- alpha op(A) x + beta y` with `A` `m x n` and strided vectors.
pub fn gemv<'a, T: Real>(
    trans: u8,
    m: i32,
    n: i32,
    alpha: T,
    lda: i32,
    incx: i32,
    beta: T,
    incy: i32,
    arrays: impl FnOnce() -> (&'a [T], &'a [T], &'a mut [T]),
) -> Result<(), i32> {
    let t = trans_arg(trans).ok_or(1)?;
    if m < 0 {
        return Err(2);
    }
    if n < 0 {
        return Err(3);
    }
    if lda < m.max(1) {
        return Err(6);
    }
    if incx == 0 {
        return Err(8);
    }
    if incy == 0 {
        return Err(11);
    }
    if m == 0 || n == 0 || (alpha == T::zero() && beta == T::one()) {
        return Ok(());
    }
    let (a, x, y) = arrays();
    let (m, n, lda) = (m as usize, n as usize, lda as usize);
    let (lenx, leny) = if t { (m, n) } else { (n, m) };
    let xi = |i: usize| x[vector_index(i, lenx, incx)];
    for i in 0..leny {
        let yi = &mut y[vector_index(i, leny, incy)];
        if beta == T::zero() {
            *yi = T::zero();
        } else if beta != T::one() {
            *yi *= beta;
        }
    }
    if alpha == T::zero() {
        return Ok(());
    }
    for j in 0..n {
        if t {
            let dot = (0..m).fold(T::zero(), |s, i| s + a[i + j * lda] * xi(i));
            y[vector_index(j, leny, incy)] += alpha * dot;
        } else {
            let temp = alpha * xi(j);
            for i in 0..m {
                y[vector_index(i, leny, incy)] += temp * a[i + j * lda];
            }
        }
    }
    Ok(())
}

/// `y <- alpha A x + beta y` with `A` `n x n` symmetric, read from its triangle `uplo`.
pub fn symv<'a, T: Real>(
    uplo: u8,
    n: i32,
    alpha: T,
    lda: i32,
    incx: i32,
    beta: T,
    incy: i32,
    arrays: impl FnOnce() -> (&'a [T], &'a [T], &'a mut [T]),
) -> Result<(), i32> {
    let upper = upper_arg(uplo).ok_or(1)?;
    if n < 0 {
        return Err(2);
    }
    if lda < n.max(1) {
        return Err(5);
    }
    if incx == 0 {
        return Err(7);
    }
    if incy == 0 {
        return Err(10);
    }
    if n == 0 || (alpha == T::zero() && beta == T::one()) {
        return Ok(());
    }
    let (a, x, y) = arrays();
    let (n, lda) = (n as usize, lda as usize);
    // Entry (i, j) of the symmetric matrix, taken from the stored triangle.
    let aij = |i: usize, j: usize| {
        let (r, c) = if (i <= j) == upper { (i, j) } else { (j, i) };
        a[r + c * lda]
    };
    for i in 0..n {
        let yi = &mut y[vector_index(i, n, incy)];
        if beta == T::zero() {
            *yi = T::zero();
        } else if beta != T::one() {
            *yi *= beta;
        }
    }
    if alpha == T::zero() {
        return Ok(());
    }
    for i in 0..n {
        let dot = (0..n).fold(T::zero(), |s, j| {
            s + aij(i, j) * x[vector_index(j, n, incx)]
        });
        y[vector_index(i, n, incy)] += alpha * dot;
    }
    Ok(())
}

/// `C <- alpha A A' + beta C` (`trans = 'N'`, `A` `n x k`) or `C <- alpha A' A + beta C`
/// (`A` `k x n`), updating only the triangle `uplo` of the `n x n` matrix `C`.
pub fn syrk<'a, T: Real>(
    uplo: u8,
    trans: u8,
    n: i32,
    k: i32,
    alpha: T,
    lda: i32,
    beta: T,
    ldc: i32,
    arrays: impl FnOnce() -> (&'a [T], &'a mut [T]),
) -> Result<(), i32> {
    let upper = upper_arg(uplo).ok_or(1)?;
    let t = trans_arg(trans).ok_or(2)?;
    if n < 0 {
        return Err(3);
    }
    if k < 0 {
        return Err(4);
    }
    if lda < (if t { k } else { n }).max(1) {
        return Err(7);
    }
    if ldc < n.max(1) {
        return Err(10);
    }
    if n == 0 || ((alpha == T::zero() || k == 0) && beta == T::one()) {
        return Ok(());
    }
    let (a, c) = arrays();
    let (n, k, lda, ldc) = (n as usize, k as usize, lda as usize, ldc as usize);
    // Entry (i, l) of op(A), the n x k factor.
    let f = |i: usize, l: usize| if t { a[l + i * lda] } else { a[i + l * lda] };
    for j in 0..n {
        let rows = triangle_rows(upper, j, n);
        let col = j * ldc;
        scale(c, beta, col + rows.start..col + rows.end);
        if alpha == T::zero() {
            continue;
        }
        for i in rows {
            let dot = (0..k).fold(T::zero(), |s, l| s + f(i, l) * f(j, l));
            c[col + i] += alpha * dot;
        }
    }
    Ok(())
}

/// `C <- alpha (A B' + B A') + beta C` (`trans = 'N'`, `A`, `B` `n x k`) or
/// `C <- alpha (A' B + B' A) + beta C` (`k x n`), updating only the triangle `uplo` of `C`.
pub fn syr2k<'a, T: Real>(
    uplo: u8,
    trans: u8,
    n: i32,
    k: i32,
    alpha: T,
    lda: i32,
    ldb: i32,
    beta: T,
    ldc: i32,
    arrays: impl FnOnce() -> (&'a [T], &'a [T], &'a mut [T]),
) -> Result<(), i32> {
    let upper = upper_arg(uplo).ok_or(1)?;
    let t = trans_arg(trans).ok_or(2)?;
    let nrow = if t { k } else { n };
    if n < 0 {
        return Err(3);
    }
    if k < 0 {
        return Err(4);
    }
    if lda < nrow.max(1) {
        return Err(7);
    }
    if ldb < nrow.max(1) {
        return Err(9);
    }
    if ldc < n.max(1) {
        return Err(12);
    }
    if n == 0 || ((alpha == T::zero() || k == 0) && beta == T::one()) {
        return Ok(());
    }
    let (a, b, c) = arrays();
    let (n, k, ldc) = (n as usize, k as usize, ldc as usize);
    let (lda, ldb) = (lda as usize, ldb as usize);
    let fa = |i: usize, l: usize| if t { a[l + i * lda] } else { a[i + l * lda] };
    let fb = |i: usize, l: usize| if t { b[l + i * ldb] } else { b[i + l * ldb] };
    for j in 0..n {
        let rows = triangle_rows(upper, j, n);
        let col = j * ldc;
        scale(c, beta, col + rows.start..col + rows.end);
        if alpha == T::zero() {
            continue;
        }
        for i in rows {
            let dot = (0..k).fold(T::zero(), |s, l| {
                s + fa(i, l) * fb(j, l) + fb(i, l) * fa(j, l)
            });
            c[col + i] += alpha * dot;
        }
    }
    Ok(())
}
