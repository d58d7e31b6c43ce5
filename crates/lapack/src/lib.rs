//! The BLAS and LAPACK routines that Clarabel's semidefinite (PSD) cone calls, in pure Rust
//! on nalgebra, exported under their Fortran symbol names (`dgemm_`, `dsyevr_`, ...).
//!
//! Clarabel (`clarabel` 0.11 with its `sdp` feature) calls BLAS and LAPACK through the
//! `blas`/`lapack` crates, whose `blas-sys`/`lapack-sys` declare the routines as
//! `extern "C"` functions taking every argument by pointer, with no hidden string-length
//! arguments. Its back ends (`openblas-src`, `netlib-src`, ...) need a network, a Fortran
//! compiler or a system library. Linking this crate instead resolves those symbols with code
//! that builds from crates.io alone: a crate that uses Clarabel's PSD cone enables Clarabel's
//! features `sdp`, `blas-src` and `lapack-src` (the last two select no back end) and names
//! this crate (`use ridelab_lapack as _;`).
//!
//! Each routine is exported in double (`d`) and single (`s`) precision, because Clarabel
//! compiles its calls for both `f64` and `f32`: `?gemm`, `?gemv`, `?symv`, `?syrk`, `?syr2k`
//! (BLAS) and `?potrf`, `?potrs`, `?gesv`, `?syevr`, `?gesvd`, `?gesdd` (LAPACK). Arguments
//! have the reference implementation's full meaning (column-major storage with leading
//! dimensions, `uplo`/`trans`/`job` characters in either case, `beta = 0` not reading the
//! output, workspace queries with `lwork = -1`, `info` codes). The symmetric eigenproblem
//! and the SVD use nalgebra's `SymmetricEigen` and `SVD` (implicit QR) with an iteration
//! limit, so that no call can run unbounded.
//!
//! With the feature `openblas-system` the crate exports nothing and instead links the
//! system's OpenBLAS (`-l openblas`, which includes LAPACK), for large problems.
//!
//! Non-goals: performance beyond matrices of a few hundred rows (the loops are plain, not
//! blocked), BLAS/LAPACK routines Clarabel does not call, complex arithmetic, and
//! bit-for-bit agreement with a reference LAPACK (results agree to rounding).
//!
//! ## Reference
//!
//! Anderson et al., *LAPACK Users' Guide*, 3rd ed., SIAM 1999 (argument conventions, `info`
//! codes, documented minimum workspaces); Dongarra, Du Croz, Hammarling & Duff, "A set of
//! level 3 basic linear algebra subprograms", ACM TOMS 16 (1990); Golub & Van Loan,
//! *Matrix Computations*, 4th ed. 2013 (Cholesky 4.2, LU with partial pivoting 3.4,
//! Householder QR 5.2).

#[cfg(not(feature = "openblas-system"))]
mod blas;
#[cfg(not(feature = "openblas-system"))]
mod ffi;
#[cfg(not(feature = "openblas-system"))]
mod lapack;
#[cfg(not(feature = "openblas-system"))]
mod scalar;

#[cfg(not(feature = "openblas-system"))]
pub use ffi::*;
