//! The numerical kernels, each written once over the dimension: nalgebra's
//! `OMatrix<f64, D, D>` with `D = Const<N>` (stack storage, no allocation, loops of a
//! length the compiler knows) or `D = Dyn`, as nalgebra writes its own decompositions.
//! The same source gives the fixed-size and the dynamic-size solve, so a fix reaches both
//! and the two give the same numbers to the last bit.
//!
//! - [`schur`]: the real Schur form (permutation, Hessenberg reduction, Francis QR);
//! - [`bartels_stewart`]: the Lyapunov equation on a Schur form, and its residual;
//! - [`sign`]: the matrix sign function of the Hamiltonian and the Riccati solution from it;
//! - [`newton`]: Newton-Kleinman refinement with exact line search;
//! - [`riccati`]: the reduction of the Riccati equation with cross term and the solve that
//!   combines the two (warm start, sign function, rescaling);
//! - [`direct`]: the Lyapunov equation by its symmetric Kronecker form, for small orders.
//!
//! The API modules (`lyap`, `care`) validate, choose the instantiation with
//! [`dispatch!`](crate::kernel::dispatch), and report. Kernels import only this module and
//! each other in the order above (`newton` uses `schur` and `bartels_stewart`, `riccati`
//! uses `sign` and `newton`); none imports an API module.

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, OMatrix};

pub(crate) mod bartels_stewart;
pub(crate) mod direct;
pub(crate) mod newton;
pub(crate) mod riccati;
pub(crate) mod schur;
pub(crate) mod sign;

/// Which instantiation of the kernels a solve runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Kernel {
    /// A fixed-size instantiation when the problem has one of the sizes compiled for
    /// speed (see [`dispatch!`](crate::kernel::dispatch)), the dynamic-size one otherwise
    /// (default). Both are the same code and give the same numbers.
    #[default]
    Auto,
    /// Always the dynamic-size instantiation (`Dyn`), which the fixed-size ones are
    /// checked and benchmarked against.
    Dynamic,
    /// For orders up to 6, a direct solve of the symmetric Kronecker form without a Schur
    /// form, its stability certified by Lyapunov's theorem; states driven by nothing else
    /// (a row of `A` zero off the diagonal) or driving nothing else (a column) are
    /// eliminated first. No eigenvalues are computed
    /// ([`Lyap::eigenvalues`](crate::Lyap::eigenvalues) is empty). Whenever it cannot
    /// certify its answer, `Auto` decides, so what it refuses is refused with `Auto`'s
    /// error; it solves some extremely scaled stable problems (entries near the limits of
    /// the numbers) that the Schur path refuses. For the Riccati solvers it solves the
    /// Lyapunov equation of each Newton-Kleinman step and, in
    /// [`care_lyap`](crate::care_lyap()), the closed loop's covariance, which certifies the
    /// closed loop stable: then no Schur form is computed and
    /// [`Care::closed_loop_eigenvalues`](crate::Care::closed_loop_eigenvalues) is empty
    /// (the sign function is unchanged; every step it cannot certify runs on a Schur form,
    /// as with `Auto`).
    Direct,
}

/// Runs `$body` with the type `$d` (states) and, for the Riccati form, `$m` (inputs) bound
/// to the fixed-size instantiation the problem's size has, or to `Dyn`.
///
/// **Sizes instantiated for speed** (the only place they are named, with the sign
/// function's isolated-state reduction in [`sign`], which runs the rest of a fixed-size
/// problem at 5 states): Lyapunov kernels at order 6, Riccati kernels at 6 states with 1
/// input. These are the sizes that dominate ridelab's run time; any other size runs the
/// same code at `Dyn`.
macro_rules! dispatch {
    ($kernel:expr, $n:expr, |$d:ident| $body:expr) => {
        match ($kernel, $n) {
            ($crate::kernel::Kernel::Auto | $crate::kernel::Kernel::Direct, 6) => {
                type $d = nalgebra::Const<6>;
                $body
            }
            _ => {
                type $d = nalgebra::Dyn;
                $body
            }
        }
    };
    ($kernel:expr, $n:expr, $m:expr, |$d:ident, $i:ident| $body:expr) => {
        match ($kernel, $n, $m) {
            ($crate::kernel::Kernel::Auto | $crate::kernel::Kernel::Direct, 6, 1) => {
                type $d = nalgebra::Const<6>;
                type $i = nalgebra::Const<1>;
                $body
            }
            _ => {
                type $d = nalgebra::Dyn;
                type $i = nalgebra::Dyn;
                $body
            }
        }
    };
}
pub(crate) use dispatch;

/// A square matrix of order `D`.
pub(crate) type Square<D> = OMatrix<f64, D, D>;

/// `m` at the instantiation `R x C` (which must have its shape).
pub(crate) fn load<R: Dim, C: Dim>(m: &DMatrix<f64>) -> OMatrix<f64, R, C>
where
    DefaultAllocator: Allocator<R, C>,
{
    OMatrix::from_fn_generic(
        R::from_usize(m.nrows()),
        C::from_usize(m.ncols()),
        |r, c| m[(r, c)],
    )
}

/// `m` as a `DMatrix`.
pub(crate) fn store<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> DMatrix<f64>
where
    DefaultAllocator: Allocator<R, C>,
{
    // Both storages are column-major and contiguous: one allocation and one copy.
    DMatrix::from_column_slice(m.nrows(), m.ncols(), m.as_slice())
}

/// `sum f(m_ij)` over the entries row by row (the order of every sum over all entries in
/// the kernels), from `-0.0` as `Iterator::sum` does.
fn sum_by_rows<D: Dim>(m: &Square<D>, f: impl Fn(f64) -> f64) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    let (n, data) = (m.nrows(), m.as_slice());
    let mut s = -0.0;
    for r in 0..n {
        for column in data.chunks_exact(n) {
            s += f(column[r]);
        }
    }
    s
}

// The products below keep the order of every sum of the textbook loops (each entry summed
// over `k` ascending from zero), with loops arranged for column-major storage: the inner
// loop runs down a column.

/// `a b`; zero entries of `a` add nothing (a noise intensity often has one non-zero entry,
/// and a zero times an infinite entry of `b` is no NaN), and columns of zeros are skipped.
pub(crate) fn mul<D: Dim>(a: &Square<D>, b: &Square<D>) -> Square<D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, n) = (a.shape_generic().0, a.nrows());
    let mut c = Square::<D>::zeros_generic(d, d);
    let (ad, bd, cd) = (a.as_slice(), b.as_slice(), c.as_mut_slice());
    if 2 * ad.iter().filter(|&&x| x == 0.0).count() <= ad.len() {
        dense_product(n, ad, cd, |k, j| bd[j * n + k]);
    } else {
        // Mostly zeros (a system matrix, a noise intensity): row by row of `a`, only its
        // non-zero entries, each adding its multiple of a row of `b` (the same sums), on
        // the transposes, whose columns are those rows.
        let bt = b.transpose();
        let mut ct = Square::<D>::zeros_generic(d, d);
        let (btd, ctd) = (bt.as_slice(), ct.as_mut_slice());
        for (i, c_row) in ctd.chunks_exact_mut(n).enumerate() {
            for (k, b_row) in btd.chunks_exact(n).enumerate() {
                let aik = ad[k * n + i];
                if aik != 0.0 {
                    for (cij, bkj) in c_row.iter_mut().zip(b_row) {
                        *cij += aik * bkj;
                    }
                }
            }
        }
        return ct.transpose();
    }
    c
}

/// `a' b`; zero rows of `b` are skipped (as in [`mul`]).
pub(crate) fn mul_tn<D: Dim>(a: &Square<D>, b: &Square<D>) -> Square<D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, n) = (a.shape_generic().0, a.nrows());
    let mut c = Square::<D>::zeros_generic(d, d);
    let (ad, bd, cd) = (a.as_slice(), b.as_slice(), c.as_mut_slice());
    for k in 0..n {
        if (0..n).all(|j| bd[j * n + k] == 0.0) {
            continue;
        }
        for (j, ccol) in cd.chunks_exact_mut(n).enumerate() {
            let bkj = bd[j * n + k];
            for (i, ci) in ccol.iter_mut().enumerate() {
                *ci += ad[i * n + k] * bkj;
            }
        }
    }
    c
}

/// `a b'`.
pub(crate) fn mul_nt<D: Dim>(a: &Square<D>, b: &Square<D>) -> Square<D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, n) = (a.shape_generic().0, a.nrows());
    let mut c = Square::<D>::zeros_generic(d, d);
    let (ad, bd) = (a.as_slice(), b.as_slice());
    dense_product(n, ad, c.as_mut_slice(), |k, j| bd[k * n + j]);
    c
}

/// `c += a B` for column-major order-`n` matrices, down the columns, with `B_kj = b(k, j)`.
/// A zero `a_ik` adds an exact `+0.0` (selected, not multiplied), which leaves every sum
/// as skipping the term would: a sum that starts at `+0.0` is never `-0.0`. So the loop
/// has no branch, and all-zero columns of `a` are skipped whole.
fn dense_product(n: usize, ad: &[f64], cd: &mut [f64], b: impl Fn(usize, usize) -> f64) {
    for k in 0..n {
        let acol = &ad[k * n..(k + 1) * n];
        if acol.iter().all(|&x| x == 0.0) {
            continue;
        }
        for (j, ccol) in cd.chunks_exact_mut(n).enumerate() {
            let bkj = b(k, j);
            for (ci, &ai) in ccol.iter_mut().zip(acol) {
                *ci += if ai != 0.0 { ai * bkj } else { 0.0 };
            }
        }
    }
}

/// `(m + m') / 2`, in place.
pub(crate) fn symmetrize<D: Dim>(m: &mut Square<D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = m.nrows();
    for c in 0..n {
        for r in 0..c {
            let v = 0.5 * (m[(r, c)] + m[(c, r)]);
            m[(r, c)] = v;
            m[(c, r)] = v;
        }
    }
}

/// The 1-norm (largest absolute column sum).
pub(crate) fn norm1<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> f64
where
    DefaultAllocator: Allocator<R, C>,
{
    (0..m.ncols())
        .map(|c| (0..m.nrows()).map(|r| m[(r, c)].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// The Frobenius norm, summed row by row (for data well inside the range of the numbers;
/// [`frobenius`] is the safe one).
pub(crate) fn norm_fro<D: Dim>(m: &Square<D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    sum_by_rows(m, |v| v * v).sqrt()
}

/// The largest absolute entry.
pub(crate) fn amax<D: Dim>(m: &Square<D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    m.as_slice().iter().fold(0.0, |acc, v| acc.max(v.abs()))
}

/// `sum_ij a_ij b_ij`, row by row.
pub(crate) fn dot<D: Dim>(a: &Square<D>, b: &Square<D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    let (n, bd) = (b.nrows(), b.as_slice());
    let (ad, mut s) = (a.as_slice(), -0.0);
    for r in 0..n {
        for c in 0..n {
            s += ad[c * n + r] * bd[c * n + r];
        }
    }
    s
}

/// Whether every entry is finite.
pub(crate) fn all_finite<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> bool
where
    DefaultAllocator: Allocator<R, C>,
{
    m.as_slice().iter().all(|v| v.is_finite())
}

/// Whether `m` is exactly symmetric.
fn is_symmetric<D: Dim>(m: &Square<D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let (n, data) = (m.nrows(), m.as_slice());
    (0..n).all(|c| (0..c).all(|r| data[c * n + r] == data[r * n + c]))
}

/// Sums of squares in this range are formed directly by [`frobenius`]; outside it they are
/// rescaled by the largest magnitude (the squares would overflow or underflow).
pub(crate) const SAFE_SQUARES: std::ops::Range<f64> = 1e-280..1e280;

/// The Frobenius norm without overflow or underflow in the squares: the plain sum when it
/// is safely inside the range, otherwise scaled by the largest magnitude.
pub(crate) fn frobenius<D: Dim>(m: &Square<D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    let plain = if is_symmetric(m) {
        // Row by row is then column by column: the same sum, down the storage.
        m.as_slice().iter().map(|v| v * v).sum::<f64>()
    } else {
        sum_by_rows(m, |v| v * v)
    };
    if plain == 0.0 && m.as_slice().iter().all(|&v| v == 0.0) || SAFE_SQUARES.contains(&plain) {
        return plain.sqrt();
    }
    let largest = m.as_slice().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    if largest == 0.0 || !largest.is_finite() {
        return largest;
    }
    largest * sum_by_rows(m, |v| (v / largest) * (v / largest)).sqrt()
}

/// Whether `m + shift I` (symmetric) has a Cholesky factorization, i.e. `m` has no
/// eigenvalue below `-shift`.
pub(crate) fn positive_definite_shifted<D: Dim>(m: &Square<D>, shift: f64) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, n) = (m.shape_generic().0, m.nrows());
    let mut l = Square::<D>::zeros_generic(d, d);
    for j in 0..n {
        let mut d = m[(j, j)] + shift;
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in (j + 1)..n {
            let mut v = m[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / d;
        }
    }
    true
}

/// Solves `m x = rhs` in place (`rhs` becomes `x`, one column per right side) by Gaussian
/// elimination with partial pivoting; `false` when a pivot is at most `tiny` (a singular
/// system). The Bartels-Stewart blocks (orders 1, 2 and 4) and the control weight `R` use
/// it.
pub(crate) fn gauss_solve<K: Dim, C: Dim>(
    m: &mut OMatrix<f64, K, K>,
    rhs: &mut OMatrix<f64, K, C>,
    tiny: f64,
) -> bool
where
    DefaultAllocator: Allocator<K, K> + Allocator<K, C>,
{
    let k = m.nrows();
    for col in 0..k {
        let Some(piv) = (col..k).max_by(|&x, &y| m[(x, col)].abs().total_cmp(&m[(y, col)].abs()))
        else {
            return false;
        };
        if m[(piv, col)].abs() <= tiny {
            return false;
        }
        m.swap_rows(col, piv);
        rhs.swap_rows(col, piv);
        for row in (col + 1)..k {
            let f = m[(row, col)] / m[(col, col)];
            if f != 0.0 {
                for cc in col..k {
                    m[(row, cc)] -= f * m[(col, cc)];
                }
                for j in 0..rhs.ncols() {
                    rhs[(row, j)] -= f * rhs[(col, j)];
                }
            }
        }
    }
    for j in 0..rhs.ncols() {
        for row in (0..k).rev() {
            let mut s = rhs[(row, j)];
            for cc in (row + 1)..k {
                s -= m[(row, cc)] * rhs[(cc, j)];
            }
            rhs[(row, j)] = s / m[(row, row)];
        }
    }
    true
}
