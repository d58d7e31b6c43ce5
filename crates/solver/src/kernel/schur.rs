//! The real Schur decomposition `A = U T U'` (`U` orthogonal, `T` upper quasi-triangular
//! with 1x1 and 2x2 diagonal blocks): eigenvalues isolated by a symmetric permutation (as
//! LAPACK's `dgebal`, job 'P'), Householder reduction of the remaining window to
//! Hessenberg form, and the implicit double-shift Francis QR iteration with exceptional
//! shifts.
//!
//! nalgebra has a Schur decomposition, but its QR iteration has no exceptional shifts and
//! stalls on matrices that arise here (closed loops of the CAREX problems), and its
//! Hessenberg form can disagree with its own `Q` when a column's tail underflows; this one
//! follows LAPACK's `dlahqr` in the points that make it robust.
//!
//! ## Reference
//!
//! - G. H. Golub and C. F. Van Loan, "Matrix Computations", 4th ed., algorithms 7.4.2 and
//!   7.5.1-7.5.2.
//! - E. Anderson et al., LAPACK `dgebal` (permutation) and `dlahqr` (deflation test of
//!   Ahues & Tisseur, exceptional shifts every ten sweeps).

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DefaultAllocator, Dim, OVector, U1};

use super::{all_finite, norm_fro, Square};

/// Sweeps allowed per eigenvalue before the iteration gives up (LAPACK uses 30).
pub(crate) const SWEEPS_PER_EIGENVALUE: usize = 40;

/// The order below which the sweep limit is that of an order-10 matrix.
const SWEEP_LIMIT_MIN_ORDER: usize = 10;

/// The iteration limit of every iterative decomposition of an order-`n` matrix in this
/// crate: the QR sweeps of the real Schur form, and the `max_niter` of nalgebra's SVD and
/// symmetric eigen-decomposition in the diagnoses (whose own default, 0, iterates until
/// convergence, which on extremely scaled matrices never comes: a PBH test on a closed
/// loop with entries of 1e154 and 1e-78 spun for ever).
pub(crate) const fn sweep_limit(n: usize) -> usize {
    SWEEPS_PER_EIGENVALUE
        * if n > SWEEP_LIMIT_MIN_ORDER {
            n
        } else {
            SWEEP_LIMIT_MIN_ORDER
        }
}

/// Sweeps without a deflation after which the normwise deflation test is tried.
pub(crate) const STALLED_SWEEPS: usize = 30;

/// Every this many sweeps without a deflation, the shifts are exceptional (dlahqr's).
const EXCEPTIONAL_EVERY: usize = 10;

/// dlahqr's exceptional shifts: the roots of `s^2 - 2 h s + h^2 + EXCEPTIONAL_DET s^2` with
/// `h = EXCEPTIONAL_SHIFT s + h_nn` and `s` the last two subdiagonal magnitudes.
const EXCEPTIONAL_SHIFT: f64 = 0.75;
const EXCEPTIONAL_DET: f64 = 0.4375;

/// A real Schur decomposition `A = U T U'` with its eigenvalues and diagonal blocks.
#[derive(Clone, Debug)]
pub(crate) struct Schur<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    pub(crate) u: Square<D>,
    pub(crate) t: Square<D>,
    /// Start index and size (1 or 2) of each diagonal block of `T`, the first `nblocks`.
    pub(crate) blocks: OVector<(usize, usize), D>,
    pub(crate) nblocks: usize,
    /// The eigenvalues of `A`, in the order of the diagonal of `T`.
    pub(crate) eigenvalues: OVector<Complex<f64>, D>,
    /// QR sweeps taken.
    pub(crate) sweeps: usize,
}

impl<D: Dim> Schur<D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    /// The decomposition of `a`, or `None` if the QR iteration did not converge within
    /// [`sweep_limit`].
    pub(crate) fn new(a: &Square<D>) -> Option<Self> {
        let d = a.shape_generic().0;
        let n = a.nrows();
        let (u, t, sweeps) = real_schur(a)?;
        let mut blocks = OVector::<(usize, usize), D>::from_element_generic(d, U1, (0, 0));
        let mut nblocks = 0;
        let mut eigenvalues =
            OVector::<Complex<f64>, D>::from_element_generic(d, U1, Complex::new(0.0, 0.0));
        let mut i = 0;
        while i < n {
            if i + 1 < n && t[(i + 1, i)] != 0.0 {
                let (p, q, r, s) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
                [eigenvalues[i], eigenvalues[i + 1]] = block_eigenvalues(p, q, r, s);
                blocks[nblocks] = (i, 2);
                i += 2;
            } else {
                eigenvalues[i] = Complex::new(t[(i, i)], 0.0);
                blocks[nblocks] = (i, 1);
                i += 1;
            }
            nblocks += 1;
        }
        Some(Self {
            u,
            t,
            blocks,
            nblocks,
            eigenvalues,
            sweeps,
        })
    }

    /// Whether every eigenvalue has a real part below `bound`.
    pub(crate) fn all_below(&self, bound: f64) -> bool {
        self.eigenvalues.as_slice().iter().all(|l| l.re < bound)
    }

    /// The first eigenvalue whose real part is at least `bound` or NaN (not below it).
    pub(crate) fn first_at_or_above(&self, bound: f64) -> Option<Complex<f64>> {
        self.eigenvalues
            .as_slice()
            .iter()
            .find(|l| l.re >= bound || l.re.is_nan())
            .copied()
    }

    /// The Schur form of `A'`: with the reversal permutation `J`,
    /// `A' = (U J) (J T' J) (U J)'`, and `J T' J` is upper quasi-triangular again.
    pub(crate) fn transposed(&self) -> Self {
        let d = self.t.shape_generic().0;
        let n = self.t.nrows();
        let u = Square::<D>::from_fn_generic(d, d, |r, c| self.u[(r, n - 1 - c)]);
        let t = Square::<D>::from_fn_generic(d, d, |r, c| self.t[(n - 1 - c, n - 1 - r)]);
        let mut blocks = OVector::<(usize, usize), D>::from_element_generic(d, U1, (0, 0));
        for k in 0..self.nblocks {
            let (s, size) = self.blocks[self.nblocks - 1 - k];
            blocks[k] = (n - s - size, size);
        }
        let eigenvalues =
            OVector::<Complex<f64>, D>::from_fn_generic(d, U1, |i, _| self.eigenvalues[n - 1 - i]);
        Self {
            u,
            t,
            blocks,
            nblocks: self.nblocks,
            eigenvalues,
            sweeps: self.sweeps,
        }
    }
}

/// The eigenvalues of a 2x2 diagonal block `[[p, q], [r, s]]` of a real Schur form: a real
/// pair (the larger first) or a complex-conjugate pair (positive imaginary part first). A
/// block whose discriminant overflows (entries above about 1e154) is scaled by its largest
/// entry first; any other block's eigenvalues are computed exactly as without scaling.
pub(crate) fn block_eigenvalues(p: f64, q: f64, r: f64, s: f64) -> [Complex<f64>; 2] {
    let pair = |mean: f64, disc: f64, scale: f64| {
        if disc >= 0.0 {
            let d = disc.sqrt() * scale;
            [Complex::new(mean + d, 0.0), Complex::new(mean - d, 0.0)]
        } else {
            let d = (-disc).sqrt() * scale;
            [Complex::new(mean, d), Complex::new(mean, -d)]
        }
    };
    let disc = 0.25 * (p - s) * (p - s) + q * r;
    if disc.is_finite() {
        return pair(0.5 * (p + s), disc, 1.0);
    }
    let c = p.abs().max(q.abs()).max(r.abs()).max(s.abs());
    let (p, q, r, s) = (p / c, q / c, r / c, s / c);
    pair(0.5 * (p + s) * c, 0.25 * (p - s) * (p - s) + q * r, c)
}

/// `(U, T, sweeps)` of `A = U T U'`, or `None` if the QR iteration did not converge.
fn real_schur<D: Dim>(a: &Square<D>) -> Option<(Square<D>, Square<D>, usize)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let d = a.shape_generic().0;
    let n = a.nrows();
    let mut h = a.clone();
    let mut v = Square::<D>::identity_generic(d, d);
    if n <= 1 {
        return Some((v, h, 0));
    }
    let (perm, lo, window_hi) = isolate(&mut h);
    hessenberg(&mut h, &mut v, lo, window_hi);
    let h_norm = norm_fro(&h);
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
                .min_by(|&x, &y| h[(x, x - 1)].abs().total_cmp(&h[(y, y - 1)].abs()))?;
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
        let (tr, det) = if since_deflation % EXCEPTIONAL_EVERY == 0 {
            let s = h[(hi, hi - 1)].abs() + h[(hi - 1, hi - 2)].abs();
            let h11 = EXCEPTIONAL_SHIFT * s + h[(hi, hi)];
            (2.0 * h11, h11 * h11 + EXCEPTIONAL_DET * s * s)
        } else {
            let (p, q, r, t) = (
                h[(hi - 1, hi - 1)],
                h[(hi - 1, hi)],
                h[(hi, hi - 1)],
                h[(hi, hi)],
            );
            (p + t, p * t - q * r)
        };
        francis_sweep(&mut h, &mut v, (lo, window_hi), l, hi, tr, det);
    }
    if !all_finite(&h) || !all_finite(&v) {
        return None;
    }
    // P A P' = V T V' with (P A P')[r][c] = A[perm[r]][perm[c]], so A = (P'V) T (P'V)'.
    let mut u = Square::<D>::zeros_generic(d, d);
    for r in 0..n {
        for c in 0..n {
            u[(perm[r], c)] = v[(r, c)];
        }
    }
    Some((u, h, sweeps))
}

/// Isolates eigenvalues by a symmetric permutation, as LAPACK's `dgebal` (job 'P'): rows
/// whose off-diagonal entries in the active window are zero go to the bottom, columns
/// likewise to the top, so that `P A P'` is block upper triangular with a window
/// `lo..=hi` in the middle and triangular ends. The eigenvalues it isolates are exact (a
/// state driven by nothing else is one), and the QR iteration is left with a smaller
/// window. Returns `perm` with `(P A P')[r][c] = A[perm[r]][perm[c]]`, and `lo`, `hi`.
fn isolate<D: Dim>(h: &mut Square<D>) -> (OVector<usize, D>, usize, usize)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let d = h.shape_generic().0;
    let n = h.nrows();
    let mut perm = OVector::<usize, D>::from_fn_generic(d, U1, |i, _| i);
    let swap = |h: &mut Square<D>, perm: &mut OVector<usize, D>, i: usize, j: usize| {
        if i != j {
            h.swap_rows(i, j);
            h.swap_columns(i, j);
            perm.swap_rows(i, j);
        }
    };
    let (mut lo, mut hi) = (0, n - 1);
    while lo < hi {
        let (l, u) = (lo, hi);
        match (l..=u)
            .rev()
            .find(|&j| (l..=u).all(|c| c == j || h[(j, c)] == 0.0))
        {
            Some(j) => {
                swap(h, &mut perm, j, hi);
                hi -= 1;
            }
            None => break,
        }
    }
    while lo < hi {
        let (l, u) = (lo, hi);
        match (l..=u).find(|&j| (l..=u).all(|r| r == j || h[(r, j)] == 0.0)) {
            Some(j) => {
                swap(h, &mut perm, j, lo);
                lo += 1;
            }
            None => break,
        }
    }
    (perm, lo, hi)
}

/// Householder reduction of the window `lo..=hi` to upper Hessenberg form, `A = U H U'`,
/// in place (`u` accumulates the reflectors); outside the window `h` is already triangular.
fn hessenberg<D: Dim>(h: &mut Square<D>, u: &mut Square<D>, lo: usize, hi: usize)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let d = h.shape_generic().0;
    let n = h.nrows();
    let mut v = OVector::<f64, D>::zeros_generic(d, U1);
    for k in lo..hi.saturating_sub(1) {
        let tail: f64 = ((k + 2)..=hi).map(|i| h[(i, k)] * h[(i, k)]).sum();
        if tail == 0.0 {
            continue;
        }
        let x0 = h[(k + 1, k)];
        let norm = (x0 * x0 + tail).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        v.fill(0.0);
        v[k + 1] = 1.0;
        let v0 = x0 - alpha;
        for i in (k + 2)..=hi {
            v[i] = h[(i, k)] / v0;
        }
        let vtv: f64 = v.as_slice().iter().map(|x| x * x).sum();
        let beta = 2.0 / vtv;
        // Left: rows k+1..=hi, columns k+1.. (column k is set below).
        for c in (k + 1)..n {
            let s: f64 = ((k + 1)..=hi).map(|i| v[i] * h[(i, c)]).sum::<f64>() * beta;
            for i in (k + 1)..=hi {
                h[(i, c)] -= s * v[i];
            }
        }
        h[(k + 1, k)] = alpha;
        for i in (k + 2)..=hi {
            h[(i, k)] = 0.0;
        }
        // Right: columns k+1..=hi of the rows that have entries there, and of U.
        for r in 0..n {
            if r <= hi {
                let s: f64 = ((k + 1)..=hi).map(|i| v[i] * h[(r, i)]).sum::<f64>() * beta;
                for i in (k + 1)..=hi {
                    h[(r, i)] -= s * v[i];
                }
            }
            let s: f64 = ((k + 1)..=hi).map(|i| v[i] * u[(r, i)]).sum::<f64>() * beta;
            for i in (k + 1)..=hi {
                u[(r, i)] -= s * v[i];
            }
        }
    }
}

/// Whether the subdiagonal entry `h[k, k-1]` can be set to zero (dlahqr's test).
fn negligible<D: Dim>(h: &Square<D>, k: usize, small: f64) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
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

/// A Householder reflector `I - beta v v'` with `v[0] = 1` mapping `w` to a multiple of
/// `e1`; `None` when `w` already is one.
#[inline(always)]
fn householder<const K: usize>(w: [f64; K]) -> Option<([f64; K], f64)> {
    let tail: f64 = w[1..].iter().map(|x| x * x).sum();
    if tail == 0.0 {
        return None;
    }
    let norm = (w[0] * w[0] + tail).sqrt();
    let alpha = if w[0] > 0.0 { -norm } else { norm };
    let v0 = w[0] - alpha;
    let inv = 1.0 / v0;
    let mut v = w;
    v[0] = 1.0;
    for x in v[1..].iter_mut() {
        *x *= inv;
    }
    // v'v = 1 + tail / v0^2.
    let vtv = 1.0 + tail * inv * inv;
    Some((v, 2.0 / vtv))
}

/// Applies `P = I - beta v v'` to rows `k..k+K` of `h` (columns `c0..`), to its columns
/// `k..k+K` (rows `..=r1`), and to the columns `k..k+K` of `u` in its rows `urows` (the
/// others are zero there: the isolated part of the permuted matrix is never rotated).
#[inline(always)]
fn reflect<D: Dim, const K: usize>(
    h: &mut Square<D>,
    u: &mut Square<D>,
    urows: (usize, usize),
    k: usize,
    (v, beta): ([f64; K], f64),
    c0: usize,
    r1: usize,
) where
    DefaultAllocator: Allocator<D, D>,
{
    let n = h.nrows();
    let data = h.as_mut_slice();
    // Column-major storage: rows k..k+K of a column are contiguous, and so is each of the
    // columns k..k+K; slices of known length let the compiler drop the bounds checks.
    for c in c0..n {
        let seg: &mut [f64; K] = (&mut data[c * n + k..c * n + k + K])
            .try_into()
            .expect("K rows");
        let mut s = 0.0;
        for i in 0..K {
            s += v[i] * seg[i];
        }
        s *= beta;
        for i in 0..K {
            seg[i] -= s * v[i];
        }
    }
    reflect_columns(data, n, k, (v, beta), 0, r1 + 1);
    reflect_columns(u.as_mut_slice(), n, k, (v, beta), urows.0, urows.1 + 1);
}

/// `M <- M P` on the columns `k..k+K` of a column-major order-`n` matrix `data`, in its
/// rows `r0..r1`.
#[inline(always)]
fn reflect_columns<const K: usize>(
    data: &mut [f64],
    n: usize,
    k: usize,
    (v, beta): ([f64; K], f64),
    r0: usize,
    r1: usize,
) {
    let mut columns = data[k * n..(k + K) * n].chunks_exact_mut(n);
    let cols: [&mut [f64]; K] =
        std::array::from_fn(|_| &mut columns.next().expect("K columns")[r0..r1]);
    for r in 0..r1 - r0 {
        let mut s = 0.0;
        for i in 0..K {
            s += v[i] * cols[i][r];
        }
        s *= beta;
        for i in 0..K {
            cols[i][r] -= s * v[i];
        }
    }
}

/// One implicit double-shift sweep over the unreduced block `l..=hi` (size >= 3), with
/// shifts the roots of `s^2 - tr s + det`.
fn francis_sweep<D: Dim>(
    h: &mut Square<D>,
    u: &mut Square<D>,
    urows: (usize, usize),
    l: usize,
    hi: usize,
    tr: f64,
    det: f64,
) where
    DefaultAllocator: Allocator<D, D>,
{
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
            reflect(h, u, urows, k, refl, c0, (k + 3).min(hi));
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
        reflect(h, u, urows, hi - 1, refl, hi - 2, hi);
        h[(hi, hi - 2)] = 0.0;
    }
}

#[cfg(test)]
mod tests;
