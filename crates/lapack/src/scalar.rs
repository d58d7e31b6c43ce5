//! The two floating-point types the routines are written for, and the column-major
//! addressing and argument conventions that BLAS and LAPACK share.

use nalgebra::RealField;

/// `f32` or `f64`: every routine is written once over this trait and exported twice.
pub trait Real: RealField + Copy {
    /// Converts a workspace size into the floating-point value LAPACK returns in `work[0]`.
    fn from_size(size: i32) -> Self {
        nalgebra::convert(f64::from(size))
    }
}

impl Real for f32 {}
impl Real for f64 {}

/// Whether a BLAS/LAPACK option character is `expected`, in either case (LAPACK's `lsame`).
pub fn is(c: u8, expected: u8) -> bool {
    c.eq_ignore_ascii_case(&expected)
}

/// Whether `trans` asks for the matrix itself (`'N'`) rather than its transpose (`'T'`, or
/// `'C'`, the conjugate transpose, which is the transpose for real data).
pub fn trans_arg(trans: u8) -> Option<bool> {
    if is(trans, b'N') {
        Some(false)
    } else if is(trans, b'T') || is(trans, b'C') {
        Some(true)
    } else {
        None
    }
}

/// Whether `uplo` names the upper (`'U'`) or lower (`'L'`) triangle.
pub fn upper_arg(uplo: u8) -> Option<bool> {
    if is(uplo, b'U') {
        Some(true)
    } else if is(uplo, b'L') {
        Some(false)
    } else {
        None
    }
}

/// Number of elements a column-major `rows x cols` matrix with leading dimension `ld`
/// spans: `ld (cols - 1) + rows`, or none when it is empty.
pub fn matrix_len(rows: i32, cols: i32, ld: i32) -> usize {
    if rows <= 0 || cols <= 0 {
        0
    } else {
        ld as usize * (cols as usize - 1) + rows as usize
    }
}

/// Number of elements a vector of `n` entries with increment `inc` spans.
pub fn vector_len(n: i32, inc: i32) -> usize {
    if n <= 0 {
        0
    } else {
        (n as usize - 1) * inc.unsigned_abs() as usize + 1
    }
}

/// Position of entry `i` (from 0) of a vector of `n` entries with increment `inc`: BLAS
/// walks a vector with a negative increment from its last stored element backwards.
pub fn vector_index(i: usize, n: usize, inc: i32) -> usize {
    let step = inc.unsigned_abs() as usize;
    if inc > 0 {
        i * step
    } else {
        (n - 1 - i) * step
    }
}
