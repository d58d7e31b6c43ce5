//! A direct solve of the Lyapunov equation `A P + P A' + W = 0` for small orders (n <= 6),
//! without a Schur form: the symmetric Kronecker form, n (n + 1) / 2 unknowns, by LU with
//! partial pivoting.
//!
//! - **Isolated states.** A state whose row of `A` is zero off the diagonal (`x_k' = a_kk
//!   x_k + w_k`, as a road shaping filter) is driven by nothing else. Its covariances are
//!   solved first (scalars and a shifted order-m solve for its cross-covariances), and the
//!   remaining m states have a Lyapunov equation of their own with a modified right side
//!   (block elimination on `A = [[A_RR, A_RI], [0, D]]`, `D` diagonal).
//! - **Stability certificate.** With the same LU factors, `A_RR Q + Q A_RR' = -I` is solved
//!   too. By Lyapunov's theorem `A_RR` is stable if and only if that `Q` is positive
//!   definite, and then `lambda_min(Q) >= 1 / (2 ||A_RR||_2)`. For the computed `Q` the
//!   theorem holds with the right side `-(I - E)`, `E` its residual, so the kernel asks
//!   for `||E||_F <= 1/2` and a Cholesky factorization of `Q - I / (4 ||A_RR||_F)`, which a
//!   stable `A_RR` passes with room to spare for rounding. The certificate is needed
//!   because `P` itself cannot serve: with a single noise input the controllability
//!   Gramian is singular to rounding.
//! - **Conditioning.** `||Q||` bounds the inverse of the Lyapunov operator from below, so
//!   `||Q||_F ||A_RR||_F` estimates its condition. Above `REFINE_ABOVE` (1e6, where the
//!   LU's forward error would pass 1e-10) the solve takes one step of iterative refinement
//!   with residuals summed in double-double; above the condition limit (a setting, by
//!   default `CONDITION_LIMIT` = 1e10: an eigenvalue within about 1e-10 relative of the
//!   imaginary axis, or a nearly singular operator) the kernel gives up.
//!
//! - **Kept factors.** A caller may keep the LU and the certificate of one solve
//!   ([`Factors`]) for the next solves of nearby equations (the Newton steps and the
//!   covariance of a Riccati solve, the passes of equivalent linearization): a matrix whose
//!   certificate residual with the kept `Q` is at most `REUSE_LIMIT` is solved by iterative
//!   refinement on the kept factors, of it or of its transpose ([`reuse`]); any other
//!   factors afresh and is kept in turn (ill-conditioned factors too, refined with
//!   compensated residuals). On the throughput sweep this cut the factorizations from
//!   every solve (5.3 a point) to 1.3 a point.
//!
//! It is a fast path only: it returns `None` whenever it
//! cannot certify its answer (a pivot below rounding, no certificate, an ill-conditioned
//! operator, a residual above the tolerance, a number that is not finite), and the caller
//! then runs the Schur path, which decides and diagnoses. The kernel computes no
//! eigenvalues.
//!
//! Cost at n = 6 with one isolated state (the quarter car): an LU of order 15, about 1100
//! multiply-adds, and no QR sweeps; 1.3 us against 2.7 us for the Schur path.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, SMatrix};

use super::bartels_stewart::relative_residual;
use super::{positive_definite_shifted, Square, SAFE_SQUARES};

/// A square matrix of order `N`, row-major: the kernel's own storage, whose sub-blocks and
/// Kronecker systems have orders that are functions of `N` (const generics).
pub(crate) type Mat<const N: usize> = [[f64; N]; N];

/// `m` as an nalgebra matrix, for the kernels shared with the Schur path.
fn matrix<const N: usize>(m: &Mat<N>) -> SMatrix<f64, N, N> {
    SMatrix::from_fn(|r, c| m[r][c])
}

/// The largest order the kernel takes: its Kronecker system has `n (n + 1) / 2` unknowns
/// (21 here) and costs `O(n^6)`, so it pays only for small orders. The sub-blocks it
/// solves are instantiated at every order up to this one (`rest_block::<N, M, U>` below).
pub(crate) const MAX_ORDER: usize = 6;

/// The default `||Q||_F ||A_RR||_F` above which the operator is too ill-conditioned for
/// the kernel (`LyapSettings::direct_condition_limit`). For a normal `A_RR` it is about
/// `||A|| / (2 |Re lambda|)` of its slowest eigenvalue.
/// 1e10 is as far as the model's convergence sweep (9072 points, `tests/convergence.rs`)
/// was checked to converge as often on the refined kernel as on the Schur path.
pub(crate) const CONDITION_LIMIT: f64 = 1e10;

/// `||Q||_F ||A_RR||_F` above which the solve takes a step of iterative refinement: the
/// LU's forward error, about that number times rounding, would otherwise exceed 1e-10,
/// the default tolerance of the equivalent-linearization iteration.
const REFINE_ABOVE: f64 = 1e6;

/// `A P + P A' + W = 0` for a stable `A` of order `N <= MAX_ORDER` and a symmetric `W`
/// (only its upper triangle is read), with its relative residual (that of the Schur
/// path), which must be at most `residual_tolerance`; without a tolerance the residual is
/// not formed (a Newton step's solve, whose accuracy the Riccati residual checks). `None`
/// when the kernel cannot certify the answer.
pub(crate) fn lyap<const N: usize>(
    a: &Mat<N>,
    w: &Mat<N>,
    residual_tolerance: Option<f64>,
    condition_limit: f64,
    cache: Option<Cache<'_>>,
) -> Option<(Mat<N>, Option<f64>)> {
    // AVX2 where the CPU has it (AVX-512F measured no faster than the baseline on rows of
    // at most 21 entries); the same operations in the same order on both paths, never a
    // contracted `a * b + c`. The refinement's error-free products call `mul_add`, which is
    // correctly rounded on every path: FMA3 makes it one instruction instead of the
    // software routine (3.5% of a sweep point's instructions), with the same bits.
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA, checked just above.
        return unsafe { lyap_avx2(a, w, residual_tolerance, condition_limit, cache) };
    }
    lyap_on(a, w, residual_tolerance, condition_limit, cache)
}

/// [`lyap`] compiled for AVX2 and FMA3 (for `mul_add` only).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn lyap_avx2<const N: usize>(
    a: &Mat<N>,
    w: &Mat<N>,
    residual_tolerance: Option<f64>,
    condition_limit: f64,
    cache: Option<Cache<'_>>,
) -> Option<(Mat<N>, Option<f64>)> {
    lyap_on(a, w, residual_tolerance, condition_limit, cache)
}

/// [`lyap`] on the code path of its caller (every function below is inlined into it).
#[inline(always)]
fn lyap_on<const N: usize>(
    a: &Mat<N>,
    w: &Mat<N>,
    residual_tolerance: Option<f64>,
    condition_limit: f64,
    cache: Option<Cache<'_>>,
) -> Option<(Mat<N>, Option<f64>)> {
    if N > MAX_ORDER || N == 0 {
        return None;
    }
    let row_isolated = |k: usize| (0..N).all(|j| j == k || a[k][j] == 0.0);
    let column_isolated = |k: usize| (0..N).all(|j| j == k || a[j][k] == 0.0);
    // I: isolated rows; C: isolated columns (not isolated rows); R: the rest. In the order
    // [C, R, I], A is block upper triangular with diagonal blocks D_C, A_RR and D_I.
    let mut parts = Parts {
        rest: [0; N],
        iso: [0; N],
        col: [0; N],
        m: 0,
        ni: 0,
        nc: 0,
    };
    for k in 0..N {
        if row_isolated(k) {
            parts.iso[parts.ni] = k;
            parts.ni += 1;
        } else if column_isolated(k) {
            parts.col[parts.nc] = k;
            parts.nc += 1;
        } else {
            parts.rest[parts.m] = k;
            parts.m += 1;
        }
    }
    let mut p = [[0.0; N]; N];
    // The isolated diagonal entries are eigenvalues: stable iff negative.
    for &k in parts.iso().iter().chain(parts.col()) {
        if a[k][k].is_nan() || a[k][k] >= 0.0 {
            return None;
        }
    }
    // The isolated rows: x_k' = a_kk x_k + w_k.
    let iso = parts.iso();
    for (x, &k) in iso.iter().enumerate() {
        for &l in &iso[x..] {
            let v = -upper(w, k, l) / (a[k][k] + a[l][l]);
            p[k][l] = v;
            p[l][k] = v;
        }
    }
    let solved = match parts.m {
        0 => rest_block::<N, 0, 0, 0>(a, w, &parts, &mut p, condition_limit, cache),
        1 => rest_block::<N, 1, 1, 4>(a, w, &parts, &mut p, condition_limit, cache),
        2 => rest_block::<N, 2, 3, 4>(a, w, &parts, &mut p, condition_limit, cache),
        3 => rest_block::<N, 3, 6, 8>(a, w, &parts, &mut p, condition_limit, cache),
        4 => rest_block::<N, 4, 10, 12>(a, w, &parts, &mut p, condition_limit, cache),
        5 => rest_block::<N, 5, 15, 16>(a, w, &parts, &mut p, condition_limit, cache),
        _ => rest_block::<N, 6, 21, 24>(a, w, &parts, &mut p, condition_limit, cache),
    };
    solved?;
    // Every entry finite: the sum of the entries times zero is zero, and NaN otherwise
    // (inf 0 is NaN), in a loop without branches.
    if p.iter().flatten().fold(0.0, |sum, v| sum + v * 0.0) != 0.0 {
        return None;
    }
    let Some(tolerance) = residual_tolerance else {
        return Some((p, None));
    };
    let residual = residual_of(a, &p, w);
    (residual <= tolerance).then_some((p, Some(residual)))
}

/// `||A P + P A' + W||_F / (2 ||A||_F ||P||_F + ||W||_F)` (`W` from its upper triangle), the
/// Schur path's measure, on the kernel's storage; the Schur path's own function (which
/// rescales the norms) where the squares leave the safe range.
#[inline(always)]
fn residual_of<const N: usize>(a: &Mat<N>, p: &Mat<N>, w: &Mat<N>) -> f64 {
    let ap = product(a, p);
    let (mut res, mut ww) = (0.0, 0.0);
    for i in 0..N {
        for j in 0..N {
            let wij = upper(w, i, j);
            let r = ap[i][j] + ap[j][i] + wij;
            res += r * r;
            ww += wij * wij;
        }
    }
    let squares = |m: &Mat<N>| m.iter().flatten().map(|v| v * v).sum::<f64>();
    let (aa, pp) = (squares(a), squares(p));
    let safe = |v: f64| v == 0.0 || SAFE_SQUARES.contains(&v);
    if !(safe(res) && safe(ww) && safe(aa) && safe(pp)) {
        let w_sym = SMatrix::<f64, N, N>::from_fn(|i, j| upper(w, i, j));
        return relative_residual(&matrix(a), &matrix(p), &w_sym);
    }
    let scale = 2.0 * aa.sqrt() * pp.sqrt() + ww.sqrt();
    if scale == 0.0 {
        0.0
    } else {
        res.sqrt() / scale
    }
}

/// [`lyap`] for a matrix of order `n <= MAX_ORDER` at any instantiation (of `a'` when
/// `transposed`), padded to `MAX_ORDER` with decoupled stable states, which the kernel
/// eliminates first and which have no covariance with the rest; the residual is that of
/// the order-`n` equation (none without a tolerance, as [`lyap`]). `None` when the kernel
/// cannot certify the answer.
pub(crate) fn solve<D: Dim>(
    a: &Square<D>,
    w: &Square<D>,
    transposed: bool,
    residual_tolerance: Option<f64>,
    condition_limit: f64,
    factors: Option<&mut Factors>,
) -> Option<(Square<D>, Option<f64>)>
where
    DefaultAllocator: Allocator<D, D>,
{
    const N: usize = MAX_ORDER;
    let n = a.nrows();
    if n > N || n == 0 {
        return None;
    }
    let mut af = [[0.0; N]; N];
    let mut wf = [[0.0; N]; N];
    for r in 0..n {
        for c in 0..n {
            af[r][c] = if transposed { a[(c, r)] } else { a[(r, c)] };
            wf[r][c] = w[(r, c)];
        }
    }
    for (r, row) in af.iter_mut().enumerate().skip(n) {
        row[r] = -1.0;
    }
    let cache = factors.map(|factors| Cache {
        factors,
        transposed,
        accurate: residual_tolerance.is_some(),
    });
    let (p, padded_residual) = lyap(&af, &wf, residual_tolerance, condition_limit, cache)?;
    let d = a.shape_generic().0;
    let pd = Square::<D>::from_fn_generic(d, d, |r, c| p[r][c]);
    // The padding changes the residual's normalization, not the equation: the kernel's
    // check was on the padded one, so the order-n residual is checked again.
    let (Some(tolerance), Some(padded_residual)) = (residual_tolerance, padded_residual) else {
        return Some((pd, None));
    };
    let residual = if n == N {
        padded_residual
    } else {
        let w_sym =
            Square::<D>::from_fn_generic(d, d, |r, c| if r <= c { w[(r, c)] } else { w[(c, r)] });
        let at = if transposed { a.transpose() } else { a.clone() };
        relative_residual(&at, &pd, &w_sym)
    };
    if residual.is_nan() || residual > tolerance {
        return None;
    }
    Some((pd, Some(residual)))
}

/// The partition of the states of [`lyap`]: the first `m` of `rest`, `ni` of `iso`
/// (isolated rows) and `nc` of `col` (isolated columns).
struct Parts<const N: usize> {
    rest: [usize; N],
    iso: [usize; N],
    col: [usize; N],
    m: usize,
    ni: usize,
    nc: usize,
}

impl<const N: usize> Parts<N> {
    fn rest(&self) -> &[usize] {
        &self.rest[..self.m]
    }
    fn iso(&self) -> &[usize] {
        &self.iso[..self.ni]
    }
    fn col(&self) -> &[usize] {
        &self.col[..self.nc]
    }
}

/// The covariances of the `M` states `R` of `parts` given those of the isolated rows `I`
/// (already in `p`), then those of the isolated columns `C`, written into `p`;
/// `U = M (M + 1) / 2`, and `W` is `U` rounded up to a multiple of 4: the width of the
/// Kronecker operator's rows, padded with zeros (which stay zero) so that its LU's row
/// updates are whole AVX2 vectors (15 columns took three vectors and three scalars).
#[inline(always)]
fn rest_block<const N: usize, const M: usize, const U: usize, const W: usize>(
    a: &Mat<N>,
    w: &Mat<N>,
    parts: &Parts<N>,
    p: &mut Mat<N>,
    condition_limit: f64,
    cache: Option<Cache<'_>>,
) -> Option<()> {
    let (rest, iso, col) = (parts.rest(), parts.iso(), parts.col());
    debug_assert!(rest.len() == M && U == M * (M + 1) / 2 && W >= U && W % 4 == 0);
    let a_rr: Mat<M> = std::array::from_fn(|r| std::array::from_fn(|c| a[rest[r]][rest[c]]));
    let largest = super::amax(&matrix(&a_rr));
    // (A_RR + d I) y = rhs, for the shifts d of the isolated states.
    let shifted = |d: f64, rhs: [[f64; 1]; M]| -> Option<[[f64; 1]; M]> {
        let mut s = a_rr;
        for (r, row) in s.iter_mut().enumerate() {
            row[r] += d;
        }
        let pivots = lu(&mut s, largest + d.abs())?;
        Some(lu_solve(&s, &pivots, rhs))
    };
    if M > 0 {
        // Cross-covariances P_Rk: (A_RR + a_kk I) P_Rk = -(W_Rk + A_RI P_Ik).
        for &k in iso {
            let mut rhs = [[0.0; 1]; M];
            for (r, &i) in rest.iter().enumerate() {
                let mut v = upper(w, i, k);
                for &l in iso {
                    v += a[i][l] * p[l][k];
                }
                rhs[r] = [-v];
            }
            let x = shifted(a[k][k], rhs)?;
            for (r, &i) in rest.iter().enumerate() {
                p[i][k] = x[r][0];
                p[k][i] = x[r][0];
            }
        }
        // The reduced right side W_RR + A_RI P_IR + P_RI A_RI' (upper triangle).
        let mut w_rr = [[0.0; M]; M];
        for (r, &i) in rest.iter().enumerate() {
            for (c, &j) in rest.iter().enumerate().skip(r) {
                let mut v = upper(w, i, j);
                for &l in iso {
                    v += a[i][l] * p[l][j] + p[i][l] * a[j][l];
                }
                w_rr[r][c] = v;
            }
        }
        // Every entry of the Kronecker operator is a sum of at most two entries of `A_RR`.
        let cached = cache.map(|cache| (cache, rest));
        let p_rr = reduced::<M, U, W>(&a_rr, &w_rr, 2.0 * largest, condition_limit, cached)?;
        for (r, &i) in rest.iter().enumerate() {
            for (c, &j) in rest.iter().enumerate() {
                p[i][j] = p_rr[r][c];
            }
        }
    }
    // The isolated columns, on J = R + I: (A_JJ + d_k I) P_Jk = -(W_Jk + P_JJ A_kJ'), the I
    // part (diagonal in A_JJ) first, then A_RR's.
    let joined = || rest.iter().chain(iso);
    let row_k = |k: usize, p: &Mat<N>, j: usize| -> f64 {
        let mut v = upper(w, k, j);
        for &l in joined() {
            v += a[k][l] * p[l][j];
        }
        v
    };
    for &k in col {
        let d = a[k][k];
        for &j in iso {
            let v = -row_k(k, p, j) / (a[j][j] + d);
            p[k][j] = v;
            p[j][k] = v;
        }
        if M > 0 {
            let mut rhs = [[0.0; 1]; M];
            for (r, &i) in rest.iter().enumerate() {
                let mut v = row_k(k, p, i);
                for &l in iso {
                    v += a[i][l] * p[l][k];
                }
                rhs[r] = [-v];
            }
            let x = shifted(d, rhs)?;
            for (r, &i) in rest.iter().enumerate() {
                p[i][k] = x[r][0];
                p[k][i] = x[r][0];
            }
        }
    }
    // Among the isolated columns: (d_k + d_l) P_kl = -(W_kl + A_kJ P_Jl + P_kJ A_lJ').
    for (x, &k) in col.iter().enumerate() {
        for &l in &col[x..] {
            let mut v = upper(w, k, l);
            for &j in joined() {
                v += a[k][j] * p[j][l] + p[k][j] * a[l][j];
            }
            let v = -v / (a[k][k] + a[l][l]);
            p[k][l] = v;
            p[l][k] = v;
        }
    }
    Some(())
}

/// `w[i][j]` from the upper triangle.
#[inline(always)]
fn upper<const N: usize>(w: &Mat<N>, i: usize, j: usize) -> f64 {
    if i <= j {
        w[i][j]
    } else {
        w[j][i]
    }
}

/// Index of the unknown `P_ij` (`i <= j`) of an order-`m` symmetric matrix, row by row of
/// the upper triangle.
#[inline(always)]
fn index(m: usize, i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * m - i * (i + 1) / 2 + j
}

/// `A P + P A' + W = 0` of order `M` (upper triangle of `W`) for an `A` certified stable
/// by `A Q + Q A' + I = 0`, both with one LU factorization of the symmetric Kronecker
/// operator of `U = M (M + 1) / 2` unknowns; `None` without the certificate or when the
/// operator is too ill-conditioned; `scale` bounds the operator's entries.
#[inline(always)]
fn reduced<const M: usize, const U: usize, const W: usize>(
    a: &Mat<M>,
    w: &Mat<M>,
    scale: f64,
    condition_limit: f64,
    mut cache: Option<(Cache<'_>, &[usize])>,
) -> Option<Mat<M>> {
    if let Some((cache, rest)) = &mut cache {
        let factors = &mut *cache.factors;
        if let Some(kept) = factors.of(rest) {
            let flip = kept.transposed != cache.transposed;
            if let Some(p) = reuse::<M, U>(kept, flip, cache.accurate, a, w) {
                return Some(p);
            }
        }
        factors.clear();
    }
    let at: [[usize; M]; M] = std::array::from_fn(|i| std::array::from_fn(|j| index(M, i, j)));
    let mut k = [[0.0; W]; U];
    let mut rhs_p = [0.0; U];
    let mut rhs_q = [0.0; U];
    for i in 0..M {
        for j in i..M {
            let r = at[i][j];
            // Equation (i, j): sum_l A_il P_lj + sum_l A_jl P_il = -W_ij. The two sums meet
            // only in the unknown P_ij (and everywhere when i = j): every other entry is
            // stored once, not accumulated (no load waiting on the store before it).
            let row = &mut k[r];
            if i == j {
                for l in 0..M {
                    row[at[l][j]] = a[i][l] + a[i][l];
                }
            } else {
                for l in 0..M {
                    row[at[l][j]] = a[i][l];
                }
                for l in 0..M {
                    if l != j {
                        row[at[i][l]] = a[j][l];
                    }
                }
                row[r] = a[i][i] + a[j][j];
            }
            rhs_p[r] = -w[i][j];
            rhs_q[r] = if i == j { -1.0 } else { 0.0 };
        }
    }
    let pivots = lu(&mut k, scale)?;
    let mut xy = lu_solve(&k, &pivots, std::array::from_fn(|r| [rhs_p[r], rhs_q[r]]));
    let unpack = |xy: &[[f64; 2]; U], lane: usize| -> Mat<M> {
        std::array::from_fn(|i| std::array::from_fn(|j| xy[index(M, i, j)][lane]))
    };
    let norm = |m: &Mat<M>| m.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
    let norm_a = norm(a);
    let (mut p, q) = (unpack(&xy, 0), unpack(&xy, 1));
    let condition = norm(&q) * norm_a;
    if condition.is_nan() || condition > condition_limit {
        return None;
    }
    // Lyapunov's theorem for the computed Q: with E = A Q + Q A' + I, A Q + Q A' = -(I - E)
    // and ||E||_2 < 1 makes the right side negative definite, so Q > 0 proves A stable.
    // E in working precision is off by about (2 M + 1) u ||A|| ||Q||, below 1e-4 at the
    // largest condition the kernel takes (1e10), far inside the margin of 1/2.
    let e_norm = identity_residual_norm(a, &q);
    // Above REFINE_ABOVE the residual of P is compensated (double-double) and refines P:
    // a residual in working precision cannot bring the forward error below the condition
    // times rounding.
    // (A Newton step's solve is refined too: its error is corrected by the next step only
    // while it is small, and without refinement the hysteresis study's iterations at
    // eta = 1e4, gamma = 1e3 no longer converged.)
    let refine = condition > REFINE_ABOVE;
    if e_norm.is_nan() || e_norm > 0.5 || !positive_definite_shifted(&matrix(&q), -0.25 / norm_a) {
        return None;
    }
    if refine {
        let e_p = compensated_residual(a, &p, w);
        let mut rhs = [[0.0; 2]; U];
        for i in 0..M {
            for j in i..M {
                rhs[index(M, i, j)] = [-e_p[i][j], 0.0];
            }
        }
        let correction = lu_solve(&k, &pivots, rhs);
        for r in 0..U {
            xy[r][0] += correction[r][0];
        }
        p = unpack(&xy, 0);
    }
    if let Some((cache, rest)) = cache {
        cache
            .factors
            .keep(rest, cache.transposed, refine, &k, &pivots, &q);
    }
    Some(p)
}

/// `A X + X A' + W` (`W` from its upper triangle), each entry summed in double-double
/// (error-free products by `mul_add` and error-free sums).
#[inline(always)]
fn compensated_residual<const M: usize>(a: &Mat<M>, x: &Mat<M>, w: &Mat<M>) -> Mat<M> {
    let mut r = [[0.0; M]; M];
    for i in 0..M {
        for j in i..M {
            let (mut sum, mut error) = (w[i][j], 0.0);
            for l in 0..M {
                for (f, g) in [(a[i][l], x[l][j]), (a[j][l], x[i][l])] {
                    let product = f * g;
                    let product_error = f.mul_add(g, -product);
                    let total = sum + product;
                    let back = total - sum;
                    error += (sum - (total - back)) + (product - back) + product_error;
                    sum = total;
                }
            }
            let v = sum + error;
            r[i][j] = v;
            r[j][i] = v;
        }
    }
    r
}

/// `A P`, skipping the zeros of `A` (the products of the residuals: `A P + P A'` is `A P`
/// plus its transpose for a symmetric `P`).
#[inline(always)]
fn product<const M: usize>(a: &Mat<M>, p: &Mat<M>) -> Mat<M> {
    let mut ap = [[0.0; M]; M];
    for (row, a_row) in ap.iter_mut().zip(a) {
        for (&ail, p_row) in a_row.iter().zip(p) {
            if ail != 0.0 {
                for (x, &y) in row.iter_mut().zip(p_row) {
                    *x += ail * y;
                }
            }
        }
    }
    ap
}

/// `||A Q + Q A' + I||_F`, skipping the zeros of `A` (the certificate's cheap case).
#[inline(always)]
fn identity_residual_norm<const M: usize>(a: &Mat<M>, q: &Mat<M>) -> f64 {
    let aq = product(a, q);
    let mut sum = 0.0;
    for i in 0..M {
        for j in 0..M {
            let e = aq[i][j] + aq[j][i] + f64::from(i == j);
            sum += e * e;
        }
    }
    sum.sqrt()
}

/// The factors of [`lu`] besides the matrix: the row permutation and the reciprocals of
/// the pivots.
struct Pivots<const U: usize> {
    perm: [usize; U],
    inverse: [f64; U],
}

/// LU with partial pivoting in place: `U` on and above the diagonal, the multipliers of
/// `L` (unit diagonal) below it; `None` for a pivot at rounding level of `scale`, a bound
/// on the entries. Rows may be wider than `U` (`W`): the columns past `U` must be zero,
/// and stay zero.
///
/// Each row update runs over the whole row, a loop of fixed length that vectorizes: it
/// subtracts a copy of the pivot's row with zeros left of the pivot, so the multipliers
/// stored there are unchanged (`x - f 0`), and the entry under the pivot then takes its
/// multiplier. The entries right of the pivot get the operations of the textbook loop over
/// them alone, so the factors are the same bits.
#[inline(always)]
fn lu<const U: usize, const W: usize>(k: &mut [[f64; W]; U], scale: f64) -> Option<Pivots<U>> {
    let tiny = scale * f64::EPSILON * U as f64;
    let mut perm = [0usize; U];
    let mut inverses = [0.0; U];
    for c in 0..U {
        let mut best = c;
        let mut largest = k[c][c].abs();
        for r in (c + 1)..U {
            let v = k[r][c].abs();
            if v > largest {
                best = r;
                largest = v;
            }
        }
        if largest.is_nan() || largest <= tiny {
            return None;
        }
        perm[c] = best;
        if best != c {
            k.swap(c, best);
        }
        let inverse = 1.0 / k[c][c];
        inverses[c] = inverse;
        // (A select a column, not `fill`, which is a call to memset at a variable length.)
        let pivot: [f64; W] = std::array::from_fn(|j| if j < c { 0.0 } else { k[c][j] });
        for row in &mut k[c + 1..] {
            let f = row[c] * inverse;
            if f == 0.0 {
                row[c] = 0.0;
                continue;
            }
            for (x, &y) in row.iter_mut().zip(&pivot) {
                *x -= f * y;
            }
            row[c] = f;
        }
    }
    Some(Pivots {
        perm,
        inverse: inverses,
    })
}

/// Solves for `L` right sides with the factors of [`lu`]: every row swap first, then both
/// substitutions (the right sides side by side, for instruction-level parallelism).
#[inline(always)]
fn lu_solve<const U: usize, const W: usize, const L: usize>(
    k: &[[f64; W]; U],
    pivots: &Pivots<U>,
    mut b: [[f64; L]; U],
) -> [[f64; L]; U] {
    for c in 0..U {
        if pivots.perm[c] != c {
            b.swap(c, pivots.perm[c]);
        }
    }
    for r in 1..U {
        let mut v = b[r];
        for j in 0..r {
            for (x, y) in v.iter_mut().zip(&b[j]) {
                *x -= k[r][j] * y;
            }
        }
        b[r] = v;
    }
    for r in (0..U).rev() {
        let mut v = b[r];
        for j in (r + 1)..U {
            for (x, y) in v.iter_mut().zip(&b[j]) {
                *x -= k[r][j] * y;
            }
        }
        b[r] = v.map(|x| x * pivots.inverse[r]);
    }
    b
}

/// The unknowns of the largest Kronecker system ([`MAX_ORDER`]) and its padded row width.
const MAX_UNKNOWNS: usize = MAX_ORDER * (MAX_ORDER + 1) / 2;
const MAX_WIDTH: usize = MAX_UNKNOWNS.next_multiple_of(4);

/// Refinement steps that a solve on earlier factors may take ([`reuse`]).
const REUSE_STEPS: usize = 6;

/// The largest `||E||_F` of [`reuse`] at which kept factors are used: each step of its
/// refinement gains about three digits there (five steps to rounding, about the cost of a
/// fresh factorization). It matters for more than speed: an equivalent-linearization
/// iteration that wanders far from its fixed point for a hundred passes before it settles
/// (the hysteresis study at alpha = 0.1, gamma = 1e3, eta = 1e4) follows its rounding, and
/// with factors used up to `||E|| = 1/2` that point no longer converged within the pass
/// limit; at 1e-3 every point of that study converges as with fresh solves, to 1e-10.
const REUSE_LIMIT: f64 = 1e-3;

/// The LU factors of one solve's Kronecker operator and its stability certificate `Q`,
/// kept by a caller whose next equations are near (the Newton steps of one Riccati solve
/// and the covariance of its closed loop): a later solve of the same partition refines on
/// them instead of factoring again ([`reuse`]), and factors afresh when that does not
/// converge fast. Factors of a condition above `REFINE_ABOVE` are kept too: the
/// refinement on them forms its residuals compensated, as the fresh solve forms its one
/// step's.
#[derive(Clone, Default)]
pub(crate) struct Factors {
    /// Whether `kept` holds factors that may be used.
    valid: bool,
    /// Written at the first factorization kept (`None` costs no writes: a caller may make
    /// a `Factors` per solve).
    kept: Option<Kept>,
}

/// The factors of [`Factors`].
#[derive(Clone)]
struct Kept {
    /// The states of the rest block that was factored.
    rest: [usize; MAX_ORDER],
    m: usize,
    /// The `transposed` of the [`solve`] that factored it.
    transposed: bool,
    /// Whether its condition was above `REFINE_ABOVE`: the residuals of the refinement on
    /// it are then compensated, as the fresh solve's was.
    compensated: bool,
    /// The LU's matrix and pivots ([`lu`]).
    lu: [[f64; MAX_WIDTH]; MAX_UNKNOWNS],
    perm: [usize; MAX_UNKNOWNS],
    inverse: [f64; MAX_UNKNOWNS],
    /// `A Q + Q A' + I = 0` for the factored `A`, proven positive definite.
    q: [[f64; MAX_ORDER]; MAX_ORDER],
}

impl Factors {
    /// Forgets the factors.
    pub(crate) fn clear(&mut self) {
        self.valid = false;
    }

    /// The factors, if they are of a rest block of these states.
    fn of(&self, rest: &[usize]) -> Option<&Kept> {
        let kept = self.kept.as_ref().filter(|_| self.valid)?;
        (kept.rest[..kept.m] == *rest).then_some(kept)
    }

    /// Keeps a fresh factorization.
    fn keep<const M: usize, const U: usize, const W: usize>(
        &mut self,
        rest: &[usize],
        transposed: bool,
        compensated: bool,
        k: &[[f64; W]; U],
        pivots: &Pivots<U>,
        q: &Mat<M>,
    ) {
        self.valid = true;
        let Some(kept) = &mut self.kept else {
            // Built from the factors (a zeroed array then a copy would write it twice).
            let pad = |r: usize, c: usize| if r < U && c < W { k[r][c] } else { 0.0 };
            self.kept = Some(Kept {
                rest: std::array::from_fn(|i| rest.get(i).copied().unwrap_or(0)),
                m: M,
                transposed,
                compensated,
                lu: std::array::from_fn(|r| std::array::from_fn(|c| pad(r, c))),
                perm: std::array::from_fn(|i| pivots.perm.get(i).copied().unwrap_or(0)),
                inverse: std::array::from_fn(|i| pivots.inverse.get(i).copied().unwrap_or(0.0)),
                q: std::array::from_fn(|i| {
                    std::array::from_fn(|j| if i < M && j < M { q[i][j] } else { 0.0 })
                }),
            });
            return;
        };
        kept.m = M;
        kept.rest[..M].copy_from_slice(rest);
        kept.transposed = transposed;
        kept.compensated = compensated;
        for (kept, row) in kept.lu.iter_mut().zip(k) {
            kept[..W].copy_from_slice(row);
        }
        kept.perm[..U].copy_from_slice(&pivots.perm);
        kept.inverse[..U].copy_from_slice(&pivots.inverse);
        for (kept, row) in kept.q.iter_mut().zip(q) {
            kept[..M].copy_from_slice(row);
        }
    }
}

/// A solve's access to kept [`Factors`]: the `transposed` of the solve (whether its `A` is
/// the caller's matrix or its transpose) and whether it must be accurate.
pub(crate) struct Cache<'a> {
    pub(crate) factors: &'a mut Factors,
    pub(crate) transposed: bool,
    /// Whether the solve must be accurate to rounding (it has a residual tolerance).
    pub(crate) accurate: bool,
}

/// `A P + P A' + W = 0` of order `M` on the kept factors of a nearby operator `F` (`F`
/// near `A`, or near `A'` when `flip`): iterative refinement, each step's correction
/// solved with `F`'s factors and its residual formed with `A`, so the error shrinks by a
/// factor `rho` of about `||A - F|| ||Q||` per step. `None` (the caller factors afresh)
/// when `A` is too far from `F` for the certificate or for `REUSE_LIMIT`, or when the
/// steps do not converge fast within `REUSE_STEPS`.
///
/// - **Stability.** `F Q + Q F' = -I` with `Q` proven positive definite when it was
///   factored; `A Q + Q A' = -(I - E)` (of `A'` when `flip`, which has the eigenvalues of
///   `A`) with `||E||_F < 1` proves `A` stable by the same theorem as a fresh solve, and
///   `REUSE_LIMIT` is far below 1.
/// - **The transpose.** The symmetric Kronecker operators of `F` and `F'` are related by
///   `K(F') = D^-1 K(F)' D`, `D` = 2 at the unknowns off the diagonal and 1 on it (both
///   are `L (F (+) F) D_n` for the duplication `D_n`, and `D_n' D_n = D`), so `K(F')` is
///   solved with the transposed factors of `K(F)`.
/// - **Accuracy.** `E = (A - F) Q + Q (A - F)'` is of the size of `rho` (the inverse
///   operator's norm is `||Q||_2`), and so is the ratio of successive corrections; the
///   steps stop when the larger of the two times the last correction is within 16
///   rounding units of the solution; steps that stagnate above it give up (a fresh LU is
///   then more accurate). Without `accurate` (a Newton step, whose error the next step
///   corrects) one step is taken: its error is `rho^2` of the step.
/// - **Ill-conditioned factors.** Where `F`'s condition was above `REFINE_ABOVE`, each
///   residual is summed in double-double ([`compensated_residual`]): a residual in working
///   precision would leave a forward error of the condition times rounding, and the
///   refinement then converges to rounding as a fresh solve's compensated step does.
#[inline(always)]
fn reuse<const M: usize, const U: usize>(
    f: &Kept,
    flip: bool,
    accurate: bool,
    a: &Mat<M>,
    w: &Mat<M>,
) -> Option<Mat<M>> {
    let q: Mat<M> = std::array::from_fn(|i| std::array::from_fn(|j| f.q[i][j]));
    let e_norm = if flip {
        let at: Mat<M> = std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]));
        identity_residual_norm(&at, &q)
    } else {
        identity_residual_norm(a, &q)
    };
    if e_norm.is_nan() || e_norm > REUSE_LIMIT {
        return None;
    }
    let at: [[usize; M]; M] = std::array::from_fn(|i| std::array::from_fn(|j| index(M, i, j)));
    let weight: [f64; U] = {
        let mut d = [2.0; U];
        for i in 0..M {
            d[at[i][i]] = 1.0;
        }
        d
    };
    let mut b = [0.0; U];
    for i in 0..M {
        for j in i..M {
            b[at[i][j]] = -w[i][j];
        }
    }
    let unpack =
        |x: &[f64; U]| -> Mat<M> { std::array::from_fn(|i| std::array::from_fn(|j| x[at[i][j]])) };
    let squares = |v: &[f64; U]| v.iter().map(|x| x * x).sum::<f64>();
    let mut x = apply::<U>(f, flip, &weight, b);
    let tight = 16.0 * f64::EPSILON;
    let mut last = squares(&x);
    for _ in 0..REUSE_STEPS {
        let p = unpack(&x);
        let mut r = [0.0; U];
        if f.compensated {
            let e = compensated_residual(a, &p, w);
            for i in 0..M {
                for j in i..M {
                    r[at[i][j]] = -e[i][j];
                }
            }
        } else {
            let ap = product(a, &p);
            for i in 0..M {
                for j in i..M {
                    r[at[i][j]] = -(w[i][j] + ap[i][j] + ap[j][i]);
                }
            }
        }
        let c = apply::<U>(f, flip, &weight, r);
        let (cc, xx) = (squares(&c), squares(&x));
        for (x, c) in x.iter_mut().zip(&c) {
            *x += c;
        }
        if cc.is_nan() {
            return None;
        }
        // The error left is about rho times this correction (squared norms here).
        let rho = (cc / last).max(e_norm * e_norm);
        if !accurate || cc * rho <= tight * tight * xx {
            return Some(unpack(&x));
        }
        // Slower than a factor of 2 a step: rounding stops it above 16 units (a fresh LU
        // does better) or the operator is too far from the factored one.
        if cc > 0.25 * last {
            return None;
        }
        last = cc;
    }
    None
}

/// `K(F) x = b` on the kept factors of `K(F)`, or `K(F') x = b` when `flip` (`weight` the
/// diagonal `D` of [`reuse`]).
#[inline(always)]
fn apply<const U: usize>(f: &Kept, flip: bool, weight: &[f64; U], mut b: [f64; U]) -> [f64; U] {
    let k = &f.lu;
    if !flip {
        for c in 0..U {
            b.swap(c, f.perm[c]);
        }
        for r in 1..U {
            let mut v = b[r];
            for j in 0..r {
                v -= k[r][j] * b[j];
            }
            b[r] = v;
        }
        for r in (0..U).rev() {
            let mut v = b[r];
            for j in (r + 1)..U {
                v -= k[r][j] * b[j];
            }
            b[r] = v * f.inverse[r];
        }
        return b;
    }
    // P K = L U, so K' = U' L' P: U' (forward), L' (backward), then the swaps undone in
    // reverse order.
    for (x, d) in b.iter_mut().zip(weight) {
        *x *= d;
    }
    for r in 0..U {
        let mut v = b[r];
        for j in 0..r {
            v -= k[j][r] * b[j];
        }
        b[r] = v * f.inverse[r];
    }
    for r in (0..U).rev() {
        let mut v = b[r];
        for j in (r + 1)..U {
            v -= k[j][r] * b[j];
        }
        b[r] = v;
    }
    for c in (0..U).rev() {
        b.swap(c, f.perm[c]);
    }
    for (x, d) in b.iter_mut().zip(weight) {
        *x /= d;
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [-1/2, 1/2) from a xorshift generator seeded with `state`.
    fn uniform_from(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    fn transpose(m: &Mat<6>) -> Mat<6> {
        std::array::from_fn(|i| std::array::from_fn(|j| m[j][i]))
    }

    /// A random matrix with a dominant negative diagonal (stable) and an isolated last row
    /// (a road filter), as the quarter car's.
    fn road_filtered(uniform: &mut impl FnMut() -> f64) -> Mat<6> {
        let mut a: Mat<6> = std::array::from_fn(|_| std::array::from_fn(|_| uniform()));
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = -(3.0 + uniform());
        }
        for j in 0..5 {
            a[5][j] = 0.0;
        }
        a
    }

    #[test]
    fn unknowns_are_numbered_row_by_row_of_the_upper_triangle() {
        for m in 1..=MAX_ORDER {
            let mut expected = 0;
            for i in 0..m {
                for j in i..m {
                    assert_eq!(index(m, i, j), expected, "m = {m}, ({i}, {j})");
                    assert_eq!(index(m, j, i), expected);
                    expected += 1;
                }
            }
        }
    }

    /// A covariance that overflows is refused, not returned with infinities in it.
    #[test]
    fn an_overflowing_solution_is_refused() {
        // A slow coupled pair (the kernel's Kronecker path) and four decoupled states.
        let mut a: Mat<6> = [[0.0; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = -1e-3;
        }
        (a[0][1], a[1][0]) = (1e-3, -1e-3);
        let mut w: Mat<6> = [[0.0; 6]; 6];
        for (i, row) in w.iter_mut().enumerate() {
            row[i] = 1e308;
        }
        let finite = lyap_on(&a, &[[0.0; 6]; 6], None, CONDITION_LIMIT, None);
        assert!(finite.is_some_and(|(p, _)| p.iter().flatten().all(|v| *v == 0.0)));
        assert!(lyap_on(&a, &w, None, CONDITION_LIMIT, None).is_none());
    }

    /// A solve on kept factors (of the same matrix's neighbour, in either orientation)
    /// agrees with a fresh solve to rounding, takes the kept factors only when they
    /// converge, and refuses a matrix that the certificate does not carry over to.
    #[test]
    fn a_solve_on_kept_factors_agrees_with_a_fresh_one() {
        let mut uniform = uniform_from(0x1dea_u64);
        let relative = |p: &Mat<6>, q: &Mat<6>| {
            let (mut d, mut n) = (0.0_f64, 0.0_f64);
            for (x, y) in p.iter().flatten().zip(q.iter().flatten()) {
                d = d.max((x - y).abs());
                n = n.max(x.abs());
            }
            d / n
        };
        let (mut reused, mut refused) = (0, 0);
        for case in 0..100 {
            let a = road_filtered(&mut uniform);
            let w: Mat<6> = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j)));
            // A neighbour 1e-7 away, and one far enough to be unstable.
            let size = if case % 10 == 9 { 10.0 } else { 1e-7 };
            let mut near = a;
            for row in near.iter_mut().take(5) {
                for v in row.iter_mut() {
                    *v += size * uniform();
                }
            }
            if case % 10 == 9 {
                near[0][0] = 50.0;
            }
            for kept_transposed in [false, true] {
                for transposed in [false, true] {
                    let mut factors = Factors::default();
                    let kept_a = if kept_transposed { transpose(&a) } else { a };
                    let cache = Cache {
                        factors: &mut factors,
                        transposed: kept_transposed,
                        accurate: true,
                    };
                    lyap_on(&kept_a, &w, Some(1e-10), CONDITION_LIMIT, Some(cache))
                        .expect("solves");
                    assert!(factors.valid, "case {case}: factors kept");
                    let kept = factors.kept.as_ref().expect("kept").lu;
                    let near_a = if transposed { transpose(&near) } else { near };
                    let fresh = lyap_on(&near_a, &w, Some(1e-10), CONDITION_LIMIT, None);
                    let cache = Cache {
                        factors: &mut factors,
                        transposed,
                        accurate: true,
                    };
                    let on_kept = lyap_on(&near_a, &w, Some(1e-10), CONDITION_LIMIT, Some(cache));
                    match (fresh, on_kept) {
                        (Some((p, _)), Some((q, _))) => {
                            assert!(
                                relative(&p, &q) < 1e-13,
                                "case {case}: {:e}",
                                relative(&p, &q)
                            );
                            // A matrix 1e-7 away converges on the kept factors, which
                            // stay (a solve that factored would have kept its own).
                            let now = factors.kept.as_ref().filter(|_| factors.valid);
                            assert!(now.is_some_and(|f| f.transposed == kept_transposed));
                            assert!(
                                now.is_some_and(|f| f.lu == kept),
                                "case {case}: factored again"
                            );
                            reused += 1;
                        }
                        (None, None) => refused += 1,
                        (p, q) => panic!(
                            "case {case}: fresh {:?}, on kept factors {:?}",
                            p.is_some(),
                            q.is_some()
                        ),
                    }
                }
            }
        }
        assert_eq!(reused, 360);
        assert_eq!(refused, 40);
    }

    #[test]
    fn ill_conditioned_kept_factors_refine_with_compensated_residuals() {
        let mut uniform = uniform_from(0x51_0e_u64);
        // Entry by entry: the small entries are where a residual in working precision
        // loses its digits.
        let relative = |p: &Mat<6>, q: &Mat<6>| {
            p.iter()
                .flatten()
                .zip(q.iter().flatten())
                .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(f64::MIN_POSITIVE))
                .fold(0.0_f64, f64::max)
        };
        for case in 0..40 {
            // And a slow mode (state 4, as the hysteretic state with a small stiffness):
            // a condition near 1e7.
            let mut a = road_filtered(&mut uniform);
            for j in 0..5 {
                a[4][j] *= 1e-6;
            }
            a[4][4] = -1e-6 * (1.0 + uniform());
            let w: Mat<6> = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j)));
            let mut near = a;
            for row in near.iter_mut().take(4) {
                for v in row.iter_mut() {
                    *v += 1e-9 * uniform();
                }
            }
            let transposed = case % 2 == 1;
            let mut factors = Factors::default();
            let cache = Cache {
                factors: &mut factors,
                transposed: false,
                accurate: true,
            };
            lyap_on(&a, &w, Some(1e-10), CONDITION_LIMIT, Some(cache)).expect("solves");
            let kept = factors
                .kept
                .as_ref()
                .filter(|_| factors.valid)
                .expect("kept");
            assert!(
                kept.compensated,
                "case {case}: condition above REFINE_ABOVE"
            );
            let kept_lu = kept.lu;
            let near_a = if transposed { transpose(&near) } else { near };
            let (fresh, _) =
                lyap_on(&near_a, &w, Some(1e-10), CONDITION_LIMIT, None).expect("solves");
            let cache = Cache {
                factors: &mut factors,
                transposed,
                accurate: true,
            };
            let (on_kept, _) = lyap_on(&near_a, &w, Some(1e-10), CONDITION_LIMIT, Some(cache))
                .expect("solves on the kept factors");
            assert!(
                factors.kept.as_ref().is_some_and(|f| f.lu == kept_lu),
                "case {case}: factored again"
            );
            // Both are accurate to rounding, entry by entry (a fresh solve's compensated
            // step leaves the condition times rounding squared); with residuals in working
            // precision the refinement on the kept factors left entries up to 2.5e-14
            // apart here.
            let d = relative(&fresh, &on_kept);
            assert!(d < 2e-15, "case {case}: {d:e}");
        }
    }

    /// Both code paths (baseline, and AVX2 where the CPU has it) give the same bits: the
    /// same operations in the same order, no FMA.
    #[test]
    fn code_paths_give_the_same_bits() {
        let mut uniform = uniform_from(0x5eed_u64);
        let (mut solved, mut reused) = (0, 0);
        for case in 0..200 {
            // Stable by a dominant negative diagonal; some states isolated (rows or
            // columns), and some operators ill-conditioned enough to take the refinement.
            let mut a: Mat<6> = std::array::from_fn(|_| std::array::from_fn(|_| uniform()));
            let slow = if case % 3 == 0 { 1e-7 } else { 1.0 };
            for (i, row) in a.iter_mut().enumerate() {
                row[i] = -(3.0 + uniform()) * if i == 4 { slow } else { 1.0 };
            }
            if case % 4 == 1 {
                for j in 0..5 {
                    a[5][j] = 0.0;
                }
            }
            if case % 4 == 2 {
                for i in 0..5 {
                    a[i][5] = 0.0;
                }
            }
            let w: Mat<6> = std::array::from_fn(|i| {
                std::array::from_fn(|j| f64::from(i == j) + 0.1 * f64::from(i + j == 5))
            });
            let base = lyap_on(&a, &w, Some(1e-10), CONDITION_LIMIT, None);
            solved += usize::from(base.is_some());
            #[cfg(target_arch = "x86_64")]
            {
                let same = |other: Option<(Mat<6>, Option<f64>)>| match (&base, &other) {
                    (Some((p, r)), Some((q, s))) => {
                        p.iter()
                            .flatten()
                            .zip(q.iter().flatten())
                            .all(|(x, y)| x.to_bits() == y.to_bits())
                            && r.map(f64::to_bits) == s.map(f64::to_bits)
                    }
                    (None, None) => true,
                    _ => false,
                };
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU has AVX2 and FMA, checked just above.
                    let avx2 = unsafe { lyap_avx2(&a, &w, Some(1e-10), CONDITION_LIMIT, None) };
                    assert!(same(avx2), "case {case}: AVX2 differs");
                    // A solve on the kept factors of `a`, of a matrix near it.
                    let mut factors = Factors::default();
                    let cache = Cache {
                        factors: &mut factors,
                        transposed: false,
                        accurate: true,
                    };
                    lyap_on(&a, &w, Some(1e-10), CONDITION_LIMIT, Some(cache));
                    // (Its transpose: the solve takes the transposed factors.)
                    let mut near: Mat<6> =
                        std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]));
                    near[0][1] += 1e-8;
                    let mut copy = factors.clone();
                    let cache = Cache {
                        factors: &mut factors,
                        transposed: true,
                        accurate: true,
                    };
                    let baseline = lyap_on(&near, &w, Some(1e-10), CONDITION_LIMIT, Some(cache));
                    let cache = Cache {
                        factors: &mut copy,
                        transposed: true,
                        accurate: true,
                    };
                    // SAFETY: as above.
                    let avx2 =
                        unsafe { lyap_avx2(&near, &w, Some(1e-10), CONDITION_LIMIT, Some(cache)) };
                    let bits = |r: &Option<(Mat<6>, Option<f64>)>| {
                        r.map(|(p, _)| p.map(|row| row.map(f64::to_bits)))
                    };
                    assert_eq!(bits(&baseline), bits(&avx2), "case {case}: on kept factors");
                    reused += usize::from(
                        baseline.is_some()
                            && factors
                                .kept
                                .as_ref()
                                .filter(|_| factors.valid)
                                .is_some_and(|f| !f.transposed),
                    );
                }
            }
        }
        assert!(solved > 150, "{solved} of 200 solved");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            assert!(reused > 100, "{reused} of 200 solved on kept factors");
        }
    }
}
