//! The exported symbols: `dgemm_`, `dsyevr_`, ... and their single-precision twins, with
//! the signatures `blas-sys` 0.7 and `lapack-sys` 0.14 declare (Fortran convention: every
//! argument by pointer, option characters as `c_char`, no hidden string lengths).
//!
//! # Safety
//!
//! The contract is the reference BLAS/LAPACK one: every scalar pointer is valid, and every
//! array holds at least the elements its dimension and leading-dimension arguments make the
//! routine address (for `dsyevr` with `range = 'V'`, `Z` has room for the eigenvectors that
//! will be found). Arrays are addressed only after the arguments have been checked, so a
//! call with a bad argument touches no array: a BLAS routine then returns without effect
//! (where the reference calls `xerbla`), a LAPACK routine sets `info = -i`. The nalgebra
//! cores run inside `catch_unwind`, so that a panic there becomes `info > 0` instead of
//! aborting the caller.

use std::ffi::{c_char, c_int};
use std::panic::{catch_unwind, AssertUnwindSafe};

use nalgebra::DMatrix;

use crate::lapack::{Answer, SvdArgs};
use crate::scalar::{matrix_len, trans_arg, vector_len};
use crate::{blas, lapack};

/// A shared slice of `len` elements at `p`; no pointer is read for an empty one.
unsafe fn view<'a, T>(p: *const T, len: usize) -> &'a [T] {
    if len == 0 {
        &[]
    } else {
        // SAFETY: the caller's BLAS/LAPACK contract (module docs).
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// A mutable slice of `len` elements at `p`; no pointer is read for an empty one.
unsafe fn view_mut<'a, T>(p: *mut T, len: usize) -> &'a mut [T] {
    if len == 0 {
        &mut []
    } else {
        // SAFETY: the caller's BLAS/LAPACK contract (module docs).
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }
}

/// Writes the `r x c` matrix `m` at `dst` with leading dimension `ld`.
unsafe fn store<T: Copy + nalgebra::Scalar>(dst: *mut T, ld: c_int, m: &DMatrix<T>) {
    let ld = ld as usize;
    for (j, col) in m.column_iter().enumerate() {
        for (i, x) in col.iter().enumerate() {
            // SAFETY: `ld >= r` and room for `c` columns were checked or are the contract.
            unsafe { *dst.add(i + j * ld) = *x };
        }
    }
}

/// The `info` of a LAPACK kernel's result, with a panic counted as a numerical failure.
fn guarded<R>(f: impl FnOnce() -> Result<R, i32>) -> Result<R, i32> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(Err(1))
}

macro_rules! export {
    ($T:ty, $gemm:ident, $gemv:ident, $symv:ident, $syrk:ident, $syr2k:ident,
     $potrf:ident, $potrs:ident, $gesv:ident, $syevr:ident, $gesvd:ident, $gesdd:ident) => {
        /// `C <- alpha op(A) op(B) + beta C` (BLAS `?gemm`).
        ///
        /// # Safety
        ///
        /// The reference BLAS contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $gemm(
            transa: *const c_char,
            transb: *const c_char,
            m: *const c_int,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            b: *const $T,
            ldb: *const c_int,
            beta: *const $T,
            c: *mut $T,
            ldc: *const c_int,
        ) {
            unsafe {
                let (ta, tb) = (*transa as u8, *transb as u8);
                let (m, n, k, lda, ldb, ldc) = (*m, *n, *k, *lda, *ldb, *ldc);
                let _ = blas::gemm(ta, tb, m, n, k, *alpha, lda, ldb, *beta, ldc, || {
                    let (ra, ca) = if trans_arg(ta) == Some(true) {
                        (k, m)
                    } else {
                        (m, k)
                    };
                    let (rb, cb) = if trans_arg(tb) == Some(true) {
                        (n, k)
                    } else {
                        (k, n)
                    };
                    (
                        view(a, matrix_len(ra, ca, lda)),
                        view(b, matrix_len(rb, cb, ldb)),
                        view_mut(c, matrix_len(m, n, ldc)),
                    )
                });
            }
        }

        /// `y <- alpha op(A) x + beta y` (BLAS `?gemv`).
        ///
        /// # Safety
        ///
        /// The reference BLAS contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $gemv(
            trans: *const c_char,
            m: *const c_int,
            n: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            x: *const $T,
            incx: *const c_int,
            beta: *const $T,
            y: *mut $T,
            incy: *const c_int,
        ) {
            unsafe {
                let t = *trans as u8;
                let (m, n, lda, incx, incy) = (*m, *n, *lda, *incx, *incy);
                let _ = blas::gemv(t, m, n, *alpha, lda, incx, *beta, incy, || {
                    let (lx, ly) = if trans_arg(t) == Some(true) {
                        (m, n)
                    } else {
                        (n, m)
                    };
                    (
                        view(a, matrix_len(m, n, lda)),
                        view(x, vector_len(lx, incx)),
                        view_mut(y, vector_len(ly, incy)),
                    )
                });
            }
        }

        /// `y <- alpha A x + beta y`, `A` symmetric (BLAS `?symv`).
        ///
        /// # Safety
        ///
        /// The reference BLAS contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $symv(
            uplo: *const c_char,
            n: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            x: *const $T,
            incx: *const c_int,
            beta: *const $T,
            y: *mut $T,
            incy: *const c_int,
        ) {
            unsafe {
                let (n, lda, incx, incy) = (*n, *lda, *incx, *incy);
                let _ = blas::symv(*uplo as u8, n, *alpha, lda, incx, *beta, incy, || {
                    (
                        view(a, matrix_len(n, n, lda)),
                        view(x, vector_len(n, incx)),
                        view_mut(y, vector_len(n, incy)),
                    )
                });
            }
        }

        /// `C <- alpha A A' + beta C` or `alpha A' A + beta C` on one triangle (BLAS `?syrk`).
        ///
        /// # Safety
        ///
        /// The reference BLAS contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $syrk(
            uplo: *const c_char,
            trans: *const c_char,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            beta: *const $T,
            c: *mut $T,
            ldc: *const c_int,
        ) {
            unsafe {
                let t = *trans as u8;
                let (n, k, lda, ldc) = (*n, *k, *lda, *ldc);
                let _ = blas::syrk(*uplo as u8, t, n, k, *alpha, lda, *beta, ldc, || {
                    let (ra, ca) = if trans_arg(t) == Some(true) {
                        (k, n)
                    } else {
                        (n, k)
                    };
                    (
                        view(a, matrix_len(ra, ca, lda)),
                        view_mut(c, matrix_len(n, n, ldc)),
                    )
                });
            }
        }

        /// `C <- alpha (A B' + B A') + beta C` or the transposed form on one triangle
        /// (BLAS `?syr2k`).
        ///
        /// # Safety
        ///
        /// The reference BLAS contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $syr2k(
            uplo: *const c_char,
            trans: *const c_char,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $T,
            a: *const $T,
            lda: *const c_int,
            b: *const $T,
            ldb: *const c_int,
            beta: *const $T,
            c: *mut $T,
            ldc: *const c_int,
        ) {
            unsafe {
                let t = *trans as u8;
                let (n, k, lda, ldb, ldc) = (*n, *k, *lda, *ldb, *ldc);
                let _ = blas::syr2k(*uplo as u8, t, n, k, *alpha, lda, ldb, *beta, ldc, || {
                    let (r, c_) = if trans_arg(t) == Some(true) {
                        (k, n)
                    } else {
                        (n, k)
                    };
                    (
                        view(a, matrix_len(r, c_, lda)),
                        view(b, matrix_len(r, c_, ldb)),
                        view_mut(c, matrix_len(n, n, ldc)),
                    )
                });
            }
        }

        /// Cholesky factorization (LAPACK `?potrf`).
        ///
        /// # Safety
        ///
        /// The reference LAPACK contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $potrf(
            uplo: *const c_char,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            info: *mut c_int,
        ) {
            unsafe {
                let (n, lda) = (*n, *lda);
                let result =
                    lapack::potrf(*uplo as u8, n, lda, || view_mut(a, matrix_len(n, n, lda)));
                *info = result.err().unwrap_or(0);
            }
        }

        /// Solve with a Cholesky factor (LAPACK `?potrs`).
        ///
        /// # Safety
        ///
        /// The reference LAPACK contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $potrs(
            uplo: *const c_char,
            n: *const c_int,
            nrhs: *const c_int,
            a: *const $T,
            lda: *const c_int,
            b: *mut $T,
            ldb: *const c_int,
            info: *mut c_int,
        ) {
            unsafe {
                let (n, nrhs, lda, ldb) = (*n, *nrhs, *lda, *ldb);
                let result = lapack::potrs(*uplo as u8, n, nrhs, lda, ldb, || {
                    (
                        view(a, matrix_len(n, n, lda)),
                        view_mut(b, matrix_len(n, nrhs, ldb)),
                    )
                });
                *info = result.err().unwrap_or(0);
            }
        }

        /// Solve by LU with partial pivoting (LAPACK `?gesv`).
        ///
        /// # Safety
        ///
        /// The reference LAPACK contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $gesv(
            n: *const c_int,
            nrhs: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            ipiv: *mut c_int,
            b: *mut $T,
            ldb: *const c_int,
            info: *mut c_int,
        ) {
            unsafe {
                let (n, nrhs, lda, ldb) = (*n, *nrhs, *lda, *ldb);
                let result = lapack::gesv(n, nrhs, lda, ldb, || {
                    (
                        view_mut(a, matrix_len(n, n, lda)),
                        view_mut(ipiv, n.max(0) as usize),
                        view_mut(b, matrix_len(n, nrhs, ldb)),
                    )
                });
                *info = result.err().unwrap_or(0);
            }
        }

        /// Selected eigenvalues and eigenvectors of a symmetric matrix (LAPACK `?syevr`).
        ///
        /// # Safety
        ///
        /// The reference LAPACK contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $syevr(
            jobz: *const c_char,
            range: *const c_char,
            uplo: *const c_char,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            vl: *const $T,
            vu: *const $T,
            il: *const c_int,
            iu: *const c_int,
            abstol: *const $T,
            m: *mut c_int,
            w: *mut $T,
            z: *mut $T,
            ldz: *const c_int,
            isuppz: *mut c_int,
            work: *mut $T,
            lwork: *const c_int,
            iwork: *mut c_int,
            liwork: *const c_int,
            info: *mut c_int,
        ) {
            unsafe {
                // The QR core needs no absolute tolerance (see `lapack::syevr`).
                let _ = abstol;
                let (nn, ldan) = (*n, *lda);
                let result = guarded(|| {
                    lapack::syevr(
                        *jobz as u8,
                        *range as u8,
                        *uplo as u8,
                        nn,
                        ldan,
                        *vl,
                        *vu,
                        *il,
                        *iu,
                        *ldz,
                        *lwork,
                        *liwork,
                        || view(a, matrix_len(nn, nn, ldan)),
                    )
                });
                match result {
                    Err(code) => *info = code,
                    Ok(Answer::Query { lwork, liwork }) => {
                        *work = crate::scalar::Real::from_size(lwork);
                        *iwork = liwork;
                        *info = 0;
                    }
                    Ok(Answer::Done(pairs)) => {
                        *m = pairs.values.len() as c_int;
                        for (i, &x) in pairs.values.iter().enumerate() {
                            *w.add(i) = x;
                        }
                        if let Some(vectors) = &pairs.vectors {
                            store(z, *ldz, vectors);
                            for (i, &s) in pairs.support.iter().enumerate() {
                                *isuppz.add(i) = s;
                            }
                        }
                        *work = crate::scalar::Real::from_size(pairs.lwork);
                        *iwork = pairs.liwork;
                        *info = 0;
                    }
                }
            }
        }

        /// Singular value decomposition by the QR method (LAPACK `?gesvd`).
        ///
        /// # Safety
        ///
        /// The reference LAPACK contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $gesvd(
            jobu: *const c_char,
            jobvt: *const c_char,
            m: *const c_int,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            s: *mut $T,
            u: *mut $T,
            ldu: *const c_int,
            vt: *mut $T,
            ldvt: *const c_int,
            work: *mut $T,
            lwork: *const c_int,
            info: *mut c_int,
        ) {
            unsafe {
                let args = SvdArgs {
                    m: *m,
                    n: *n,
                    lda: *lda,
                    ldu: *ldu,
                    ldvt: *ldvt,
                    lwork: *lwork,
                };
                let result = guarded(|| {
                    lapack::gesvd(*jobu as u8, *jobvt as u8, &args, || {
                        view(a, matrix_len(args.m, args.n, args.lda))
                    })
                });
                finish_svd(result, &args, a, s, u, vt, work, info);
            }
        }

        /// Singular value decomposition, divide-and-conquer interface (LAPACK `?gesdd`).
        ///
        /// # Safety
        ///
        /// The reference LAPACK contract for every pointer (module docs).
        #[no_mangle]
        pub unsafe extern "C" fn $gesdd(
            jobz: *const c_char,
            m: *const c_int,
            n: *const c_int,
            a: *mut $T,
            lda: *const c_int,
            s: *mut $T,
            u: *mut $T,
            ldu: *const c_int,
            vt: *mut $T,
            ldvt: *const c_int,
            work: *mut $T,
            lwork: *const c_int,
            iwork: *mut c_int,
            info: *mut c_int,
        ) {
            unsafe {
                // The QR core needs no integer workspace.
                let _ = iwork;
                let args = SvdArgs {
                    m: *m,
                    n: *n,
                    lda: *lda,
                    ldu: *ldu,
                    ldvt: *ldvt,
                    lwork: *lwork,
                };
                let result = guarded(|| {
                    lapack::gesdd(*jobz as u8, &args, || {
                        view(a, matrix_len(args.m, args.n, args.lda))
                    })
                });
                finish_svd(result, &args, a, s, u, vt, work, info);
            }
        }
    };
}

/// Writes what an SVD kernel answered to the caller's arrays.
#[allow(clippy::too_many_arguments)] // the LAPACK output arguments, one to one
unsafe fn finish_svd<T: crate::scalar::Real>(
    result: Result<Answer<lapack::Decomposition<T>>, i32>,
    args: &SvdArgs,
    a: *mut T,
    s: *mut T,
    u: *mut T,
    vt: *mut T,
    work: *mut T,
    info: *mut c_int,
) {
    unsafe {
        match result {
            Err(code) => *info = code,
            Ok(Answer::Query { lwork, .. }) => {
                *work = T::from_size(lwork);
                *info = 0;
            }
            Ok(Answer::Done(d)) => {
                for (i, &x) in d.s.iter().enumerate() {
                    *s.add(i) = x;
                }
                if let Some(f) = &d.u {
                    if d.u_over_a {
                        store(a, args.lda, f);
                    } else {
                        store(u, args.ldu, f);
                    }
                }
                if let Some(f) = &d.vt {
                    if d.vt_over_a {
                        store(a, args.lda, f);
                    } else {
                        store(vt, args.ldvt, f);
                    }
                }
                *work = T::from_size(d.lwork);
                *info = 0;
            }
        }
    }
}

export!(
    f64, dgemm_, dgemv_, dsymv_, dsyrk_, dsyr2k_, dpotrf_, dpotrs_, dgesv_, dsyevr_, dgesvd_,
    dgesdd_
);
export!(
    f32, sgemm_, sgemv_, ssymv_, ssyrk_, ssyr2k_, spotrf_, spotrs_, sgesv_, ssyevr_, sgesvd_,
    sgesdd_
);
