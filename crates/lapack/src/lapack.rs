//! LAPACK: Cholesky (`potrf`, `potrs`), LU with partial pivoting (`gesv`), the symmetric
//! eigenproblem (`syevr`) and the singular value decomposition (`gesvd`, `gesdd`).
//!
//! Each routine checks its arguments in the reference implementation's order and answers a
//! bad one with `Err(-i)`, `i` the argument's position; `Err(i > 0)` is a numerical failure
//! with the reference's meaning. Workspace arguments are checked against the documented
//! minimum sizes and a query (`lwork = -1`) returns that size, which is all these routines
//! need: they allocate their own working storage. The eigen- and singular value cores are
//! nalgebra's implicit QR iterations (`SymmetricEigen`, `SVD`) limited to
//! [`ITERATIONS_PER_VALUE`] iterations per value; the rest (triangles, ranges, jobs,
//! orderings, complete bases) is done here.
//!
//! ## Reference
//!
//! Anderson et al., *LAPACK Users' Guide*, 3rd ed., SIAM 1999; Golub & Van Loan, *Matrix
//! Computations*, 4th ed. 2013: Cholesky (Alg. 4.2.2), Gaussian elimination with partial
//! pivoting (Alg. 3.4.1), Householder QR (Alg. 5.2.1), the symmetric QR algorithm (8.3) and
//! the Golub-Kahan SVD step (8.6).

#![allow(clippy::too_many_arguments)] // the LAPACK argument lists, one to one

use nalgebra::{DMatrix, SymmetricEigen, SVD};

use crate::scalar::{is, upper_arg, Real};

/// Iterations of the QR algorithm allowed per eigen- or singular value, as LAPACK's `dsteqr`
/// allows (`MAXIT = 30`); past it the routine reports a failure instead of running on.
pub const ITERATIONS_PER_VALUE: usize = 30;

/// The answer of a routine that offers a workspace query.
pub enum Answer<R> {
    /// `lwork = -1` (or `liwork = -1`): the workspace sizes to report, nothing computed.
    Query { lwork: i32, liwork: i32 },
    /// The computed result.
    Done(R),
}

/// An `i64` workspace size as LAPACK's `i32`, saturated instead of wrapped.
fn size(x: i64) -> i32 {
    x.clamp(1, i64::from(i32::MAX)) as i32
}

/// Cholesky factorization of the symmetric positive definite `n x n` matrix held in the
/// triangle `uplo` of `a`: `A = U' U` (`'U'`) or `A = L L'` (`'L'`), written over that
/// triangle. `Err(i > 0)`: the leading minor of order `i` is not positive definite.
pub fn potrf<'a, T: Real>(
    uplo: u8,
    n: i32,
    lda: i32,
    array: impl FnOnce() -> &'a mut [T],
) -> Result<(), i32> {
    let upper = upper_arg(uplo).ok_or(-1)?;
    if n < 0 {
        return Err(-2);
    }
    if lda < n.max(1) {
        return Err(-4);
    }
    let a = array();
    let (n, lda) = (n as usize, lda as usize);
    // With the index map of the factor's transpose, both triangles run the same loop:
    // element (i, j), i >= j, of L is a[i + j lda] (lower) or a[j + i lda] (upper).
    let at = |i: usize, j: usize| if upper { j + i * lda } else { i + j * lda };
    for j in 0..n {
        let djj = (0..j).fold(a[at(j, j)], |s, l| s - a[at(j, l)] * a[at(j, l)]);
        // A NaN pivot compares to nothing and must not pass for positive.
        if djj.partial_cmp(&T::zero()) != Some(std::cmp::Ordering::Greater) {
            a[at(j, j)] = djj;
            return Err(j as i32 + 1);
        }
        let ljj = djj.sqrt();
        a[at(j, j)] = ljj;
        for i in j + 1..n {
            let s = (0..j).fold(a[at(i, j)], |s, l| s - a[at(i, l)] * a[at(j, l)]);
            a[at(i, j)] = s / ljj;
        }
    }
    Ok(())
}

/// Solves `A X = B` for `nrhs` right-hand sides with the Cholesky factor from [`potrf`];
/// `B` (`n x nrhs`) is overwritten with `X`.
pub fn potrs<'a, T: Real>(
    uplo: u8,
    n: i32,
    nrhs: i32,
    lda: i32,
    ldb: i32,
    arrays: impl FnOnce() -> (&'a [T], &'a mut [T]),
) -> Result<(), i32> {
    let upper = upper_arg(uplo).ok_or(-1)?;
    if n < 0 {
        return Err(-2);
    }
    if nrhs < 0 {
        return Err(-3);
    }
    if lda < n.max(1) {
        return Err(-5);
    }
    if ldb < n.max(1) {
        return Err(-7);
    }
    let (a, b) = arrays();
    let (n, nrhs, lda, ldb) = (n as usize, nrhs as usize, lda as usize, ldb as usize);
    // Element (i, j), i >= j, of the lower factor L (L = U' when the upper one is stored).
    let l = |i: usize, j: usize| {
        if upper {
            a[j + i * lda]
        } else {
            a[i + j * lda]
        }
    };
    for r in 0..nrhs {
        let x = &mut b[r * ldb..r * ldb + n];
        for i in 0..n {
            let s = (0..i).fold(x[i], |s, k| s - l(i, k) * x[k]);
            x[i] = s / l(i, i);
        }
        for i in (0..n).rev() {
            let s = (i + 1..n).fold(x[i], |s, k| s - l(k, i) * x[k]);
            x[i] = s / l(i, i);
        }
    }
    Ok(())
}

/// Solves `A X = B` by LU factorization with partial pivoting, `P A = L U`: `a` is
/// overwritten with `L` (unit diagonal, not stored) and `U`, `ipiv` with the 1-based row
/// interchanges, `B` with `X`. `Err(i > 0)`: `U(i, i)` is exactly zero, so `A` is singular;
/// the factors are complete but no solution is computed.
pub fn gesv<'a, T: Real>(
    n: i32,
    nrhs: i32,
    lda: i32,
    ldb: i32,
    arrays: impl FnOnce() -> (&'a mut [T], &'a mut [i32], &'a mut [T]),
) -> Result<(), i32> {
    if n < 0 {
        return Err(-1);
    }
    if nrhs < 0 {
        return Err(-2);
    }
    if lda < n.max(1) {
        return Err(-4);
    }
    if ldb < n.max(1) {
        return Err(-7);
    }
    let (a, ipiv, b) = arrays();
    let (n, nrhs, lda, ldb) = (n as usize, nrhs as usize, lda as usize, ldb as usize);
    let mut singular = 0;
    for j in 0..n {
        // The first entry of largest magnitude, as `idamax` picks it.
        let p = (j..n).fold(j, |p, i| {
            if a[i + j * lda].abs() > a[p + j * lda].abs() {
                i
            } else {
                p
            }
        });
        ipiv[j] = p as i32 + 1;
        let pivot = a[p + j * lda];
        if pivot != T::zero() {
            if p != j {
                for c in 0..n {
                    a.swap(j + c * lda, p + c * lda);
                }
            }
            for i in j + 1..n {
                a[i + j * lda] /= pivot;
            }
        } else if singular == 0 {
            singular = j as i32 + 1;
        }
        for c in j + 1..n {
            let ujc = a[j + c * lda];
            for i in j + 1..n {
                let lij = a[i + j * lda];
                a[i + c * lda] -= lij * ujc;
            }
        }
    }
    if singular != 0 {
        return Err(singular);
    }
    for r in 0..nrhs {
        let x = &mut b[r * ldb..r * ldb + n];
        for (i, &p) in ipiv.iter().enumerate().take(n) {
            x.swap(i, p as usize - 1);
        }
        for i in 0..n {
            let s = (0..i).fold(x[i], |s, k| s - a[i + k * lda] * x[k]);
            x[i] = s;
        }
        for i in (0..n).rev() {
            let s = (i + 1..n).fold(x[i], |s, k| s - a[i + k * lda] * x[k]);
            x[i] = s / a[i + i * lda];
        }
    }
    Ok(())
}

/// Which eigenvalues [`syevr`] returns.
#[derive(Clone, Copy)]
pub enum Range<T> {
    /// All of them (`'A'`).
    All,
    /// Those in the half-open interval `(vl, vu]` (`'V'`).
    Values(T, T),
    /// The `il`-th to the `iu`-th in ascending order, counted from 1 (`'I'`).
    Indices(usize, usize),
}

/// Selected eigenpairs of a symmetric matrix, eigenvalues ascending.
pub struct Eigenpairs<T> {
    pub values: Vec<T>,
    /// `n x m`, orthonormal columns, present when `jobz = 'V'`.
    pub vectors: Option<DMatrix<T>>,
    /// For each vector, the 1-based first and last index of its nonzero entries.
    pub support: Vec<i32>,
    /// The workspace sizes to report in `work[0]` and `iwork[0]`.
    pub lwork: i32,
    pub liwork: i32,
}

/// Selected eigenvalues and optionally eigenvectors of the symmetric `n x n` matrix held in
/// the triangle `uplo` of `a`, in ascending order. `abstol` is accepted and not used: the
/// QR iteration converges to machine precision relative to the matrix's largest entry,
/// at least as tight as LAPACK's default tolerance. `a` is left unchanged (LAPACK leaves it
/// undefined). `Err(1)`: the iteration did not converge, or `a` has a non-finite entry.
pub fn syevr<'a, T: Real>(
    jobz: u8,
    range: u8,
    uplo: u8,
    n: i32,
    lda: i32,
    vl: T,
    vu: T,
    il: i32,
    iu: i32,
    ldz: i32,
    lwork: i32,
    liwork: i32,
    array: impl FnOnce() -> &'a [T],
) -> Result<Answer<Eigenpairs<T>>, i32> {
    let wantz = is(jobz, b'V');
    if !(wantz || is(jobz, b'N')) {
        return Err(-1);
    }
    let (all, by_value, by_index) = (is(range, b'A'), is(range, b'V'), is(range, b'I'));
    if !(all || by_value || by_index) {
        return Err(-2);
    }
    let upper = upper_arg(uplo).ok_or(-3)?;
    if n < 0 {
        return Err(-4);
    }
    if lda < n.max(1) {
        return Err(-6);
    }
    if by_value && n > 0 && vu <= vl {
        return Err(-8);
    }
    if by_index {
        if il < 1 || il > n.max(1) {
            return Err(-9);
        }
        if iu < n.min(il) || iu > n {
            return Err(-10);
        }
    }
    if ldz < 1 || (wantz && ldz < n) {
        return Err(-15);
    }
    let lwmin = size(26 * i64::from(n));
    let liwmin = size(10 * i64::from(n));
    if lwork == -1 || liwork == -1 {
        return Ok(Answer::Query {
            lwork: lwmin,
            liwork: liwmin,
        });
    }
    if lwork < lwmin {
        return Err(-18);
    }
    if liwork < liwmin {
        return Err(-20);
    }
    let selection = if by_value {
        Range::Values(vl, vu)
    } else if by_index {
        Range::Indices(il as usize, iu as usize)
    } else {
        Range::All
    };
    let n = n as usize;
    if n == 0 || (by_index && iu < il) {
        return Ok(Answer::Done(Eigenpairs {
            values: Vec::new(),
            vectors: wantz.then(|| DMatrix::zeros(n, 0)),
            support: Vec::new(),
            lwork: lwmin,
            liwork: liwmin,
        }));
    }
    let (a, lda) = (array(), lda as usize);
    let full = DMatrix::from_fn(n, n, |i, j| {
        let (r, c) = if (i <= j) == upper { (i, j) } else { (j, i) };
        a[r + c * lda]
    });
    if full.iter().any(|x| !x.is_finite()) {
        return Err(1);
    }
    let eigen =
        SymmetricEigen::try_new(full, T::default_epsilon(), ITERATIONS_PER_VALUE * n).ok_or(1)?;
    let mut order: Vec<usize> = (0..n).collect();
    // The values are finite (the input is), so the order is total.
    order.sort_by(|&i, &j| {
        let (x, y) = (eigen.eigenvalues[i], eigen.eigenvalues[j]);
        x.partial_cmp(&y).unwrap_or(std::cmp::Ordering::Equal)
    });
    let chosen: Vec<usize> = match selection {
        Range::All => order,
        Range::Indices(il, iu) => order[il - 1..iu].to_vec(),
        Range::Values(vl, vu) => order
            .into_iter()
            .filter(|&i| vl < eigen.eigenvalues[i] && eigen.eigenvalues[i] <= vu)
            .collect(),
    };
    let values = chosen.iter().map(|&i| eigen.eigenvalues[i]).collect();
    let vectors =
        wantz.then(|| DMatrix::from_fn(n, chosen.len(), |r, c| eigen.eigenvectors[(r, chosen[c])]));
    let support = match &vectors {
        Some(z) => z.column_iter().flat_map(support_of).collect(),
        None => Vec::new(),
    };
    Ok(Answer::Done(Eigenpairs {
        values,
        vectors,
        support,
        lwork: lwmin,
        liwork: liwmin,
    }))
}

/// 1-based first and last index of the nonzero entries of a vector.
fn support_of<T: Real>(v: nalgebra::DVectorView<'_, T>) -> [i32; 2] {
    let first = v.iter().position(|x| *x != T::zero()).unwrap_or(0);
    let last = v.iter().rposition(|x| *x != T::zero()).unwrap_or(0);
    [first as i32 + 1, last as i32 + 1]
}

/// How much of one side of an SVD to compute (LAPACK's `jobu`, `jobvt`, `jobz`).
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Job {
    /// `'A'`: the full square orthogonal factor.
    All,
    /// `'S'`: the leading `min(m, n)` vectors, into the output array.
    Some,
    /// `'O'`: the leading `min(m, n)` vectors, written over `A`.
    Overwrite,
    /// `'N'`: no vectors.
    None,
}

impl Job {
    fn parse(c: u8) -> Option<Job> {
        [
            (b'A', Job::All),
            (b'S', Job::Some),
            (b'O', Job::Overwrite),
            (b'N', Job::None),
        ]
        .into_iter()
        .find(|&(k, _)| is(c, k))
        .map(|(_, job)| job)
    }
}

/// A singular value decomposition `A = U diag(s) V'`, values descending, with the factors
/// the jobs asked for: `u` is `m x m` (`All`) or `m x min(m, n)`, `vt` `n x n` or
/// `min(m, n) x n`. Where they go (`u`, `vt` or over `A`) is the caller's job.
pub struct Decomposition<T> {
    pub s: Vec<T>,
    pub u: Option<DMatrix<T>>,
    pub vt: Option<DMatrix<T>>,
    /// Whether `u` (or `vt`) goes over `A` rather than into its own array (job `'O'`).
    pub u_over_a: bool,
    pub vt_over_a: bool,
    /// The workspace size to report in `work[0]`.
    pub lwork: i32,
}

/// Arguments common to [`gesvd`] and [`gesdd`], checked by each in its own order.
pub struct SvdArgs {
    pub m: i32,
    pub n: i32,
    pub lda: i32,
    pub ldu: i32,
    pub ldvt: i32,
    pub lwork: i32,
}

/// SVD by the QR method (`dgesvd`): `jobu` for `U`, `jobvt` for `V'`; they may not both be
/// `'O'`. `Err(i > 0)`: the QR iteration did not converge (also for a non-finite entry).
pub fn gesvd<'a, T: Real>(
    jobu: u8,
    jobvt: u8,
    args: &SvdArgs,
    array: impl FnOnce() -> &'a [T],
) -> Result<Answer<Decomposition<T>>, i32> {
    let SvdArgs {
        m,
        n,
        lda,
        ldu,
        ldvt,
        lwork,
    } = *args;
    let ju = Job::parse(jobu).ok_or(-1)?;
    let jv = Job::parse(jobvt).ok_or(-2)?;
    if ju == Job::Overwrite && jv == Job::Overwrite {
        return Err(-2);
    }
    if m < 0 {
        return Err(-3);
    }
    if n < 0 {
        return Err(-4);
    }
    if lda < m.max(1) {
        return Err(-6);
    }
    let mn = m.min(n);
    if ldu < 1 || (matches!(ju, Job::All | Job::Some) && ldu < m) {
        return Err(-9);
    }
    if ldvt < 1 || (jv == Job::All && ldvt < n) || (jv == Job::Some && ldvt < mn) {
        return Err(-11);
    }
    let (mn64, mx64) = (i64::from(mn), i64::from(m.max(n)));
    let minwrk = if mn == 0 {
        1
    } else {
        size((3 * mn64 + mx64).max(5 * mn64))
    };
    decompose(ju, jv, m, n, array, lda, lwork, minwrk, -13, false)
}

/// SVD by divide and conquer (`dgesdd`), here the same QR core as [`gesvd`]: `jobz` applies
/// to both factors; with `'O'`, `U` goes over `A` when `m >= n` and `V'` otherwise.
/// `Err(-4)`: `A` has a NaN entry (as LAPACK reports it); `Err(i > 0)`: no convergence.
pub fn gesdd<'a, T: Real>(
    jobz: u8,
    args: &SvdArgs,
    array: impl FnOnce() -> &'a [T],
) -> Result<Answer<Decomposition<T>>, i32> {
    let SvdArgs {
        m,
        n,
        lda,
        ldu,
        ldvt,
        lwork,
    } = *args;
    let job = Job::parse(jobz).ok_or(-1)?;
    if m < 0 {
        return Err(-2);
    }
    if n < 0 {
        return Err(-3);
    }
    if lda < m.max(1) {
        return Err(-5);
    }
    let mn = m.min(n);
    let o = job == Job::Overwrite;
    if ldu < 1 || (matches!(job, Job::All | Job::Some) || (o && m < n)) && ldu < m {
        return Err(-8);
    }
    if ldvt < 1
        || (job == Job::All && ldvt < n)
        || (job == Job::Some && ldvt < mn)
        || (o && m >= n && ldvt < n)
    {
        return Err(-10);
    }
    let (mn64, mx64) = (i64::from(mn), i64::from(m.max(n)));
    let minwrk = if mn == 0 {
        1
    } else {
        size(match job {
            Job::None => 3 * mn64 + mx64.max(7 * mn64),
            Job::Overwrite => 3 * mn64 + mx64.max(5 * mn64 * mn64 + 4 * mn64),
            Job::Some => 4 * mn64 * mn64 + 7 * mn64,
            Job::All => 4 * mn64 * mn64 + 6 * mn64 + mx64,
        })
    };
    // With 'O', the factor that does not go over A goes to its output array.
    let (ju, jv) = match job {
        Job::Overwrite if m >= n => (Job::Overwrite, Job::Some),
        Job::Overwrite => (Job::Some, Job::Overwrite),
        job => (job, job),
    };
    decompose(ju, jv, m, n, array, lda, lwork, minwrk, -12, true)
}

/// The part of [`gesvd`] and [`gesdd`] after their argument checks.
fn decompose<'a, T: Real>(
    ju: Job,
    jv: Job,
    m: i32,
    n: i32,
    array: impl FnOnce() -> &'a [T],
    lda: i32,
    lwork: i32,
    minwrk: i32,
    lwork_position: i32,
    nan_is_argument_error: bool,
) -> Result<Answer<Decomposition<T>>, i32> {
    if lwork == -1 {
        return Ok(Answer::Query {
            lwork: minwrk,
            liwork: 1,
        });
    }
    if lwork < minwrk {
        return Err(lwork_position);
    }
    let (m, n, lda) = (m as usize, n as usize, lda as usize);
    // LAPACK's quick return: nothing to compute, no output touched.
    if m == 0 || n == 0 {
        return Ok(Answer::Done(Decomposition {
            s: Vec::new(),
            u: None,
            vt: None,
            u_over_a: false,
            vt_over_a: false,
            lwork: minwrk,
        }));
    }
    let a = array();
    let matrix = DMatrix::from_fn(m, n, |i, j| a[i + j * lda]);
    if nan_is_argument_error && matrix.iter().any(|x| x.partial_cmp(x).is_none()) {
        return Err(-4);
    }
    if matrix.iter().any(|x| !x.is_finite()) {
        return Err(1);
    }
    let mn = m.min(n);
    let (want_u, want_v) = (ju != Job::None, jv != Job::None);
    let svd = SVD::try_new(
        matrix,
        want_u,
        want_v,
        T::default_epsilon(),
        ITERATIONS_PER_VALUE * mn,
    )
    .ok_or(1)?;
    let u = match (ju, svd.u) {
        (Job::None, _) | (_, None) => None,
        (Job::All, Some(u)) => Some(complete_basis(u)),
        (_, Some(u)) => Some(u),
    };
    let vt = match (jv, svd.v_t) {
        (Job::None, _) | (_, None) => None,
        (Job::All, Some(vt)) => Some(complete_basis(vt.transpose()).transpose()),
        (_, Some(vt)) => Some(vt),
    };
    if (want_u && u.is_none()) || (want_v && vt.is_none()) {
        return Err(1);
    }
    Ok(Answer::Done(Decomposition {
        s: svd.singular_values.iter().copied().collect(),
        u,
        vt,
        u_over_a: ju == Job::Overwrite,
        vt_over_a: jv == Job::Overwrite,
        lwork: minwrk,
    }))
}

/// Extends the orthonormal columns of `q` (`m x k`) to an orthonormal basis of `R^m`,
/// keeping `q` as the leading columns: the trailing `m - k` columns of the orthogonal
/// factor of the Householder QR factorization of `q` span the orthogonal complement of its
/// range (Golub & Van Loan, Alg. 5.2.1).
pub fn complete_basis<T: Real>(q: DMatrix<T>) -> DMatrix<T> {
    let (m, k) = q.shape();
    if k >= m {
        return q;
    }
    let mut r = q.clone();
    let mut reflectors = Vec::with_capacity(k);
    for j in 0..k {
        let mut v = r.view((j, j), (m - j, 1)).clone_owned();
        let norm = v.norm();
        let alpha = if v[0] >= T::zero() { -norm } else { norm };
        v[0] -= alpha;
        let vnorm = v.norm();
        if vnorm > T::zero() {
            v /= vnorm;
            let mut block = r.view_mut((j, j), (m - j, k - j));
            let w = v.transpose() * &block;
            block -= &v * w * nalgebra::convert::<f64, T>(2.0);
        }
        reflectors.push(v);
    }
    // Q = H_0 H_1 ... H_{k-1}: applied to the identity from the last reflector back.
    let mut full = DMatrix::<T>::identity(m, m);
    for (j, v) in reflectors.iter().enumerate().rev() {
        if v.norm() > T::zero() {
            let mut block = full.view_mut((j, 0), (m - j, m));
            let w = v.transpose() * &block;
            block -= v * w * nalgebra::convert::<f64, T>(2.0);
        }
    }
    let mut basis = full;
    basis.view_mut((0, 0), (m, k)).copy_from(&q);
    basis
}
