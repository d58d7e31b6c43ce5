//! Fixed-size kernels: the real Schur form, Bartels-Stewart, the Hamiltonian sign function
//! and Newton-Kleinman on stack arrays `[[f64; N]; N]` (row-major) whose order is a
//! compile-time constant, so that nothing is allocated and the loops are unrolled.
//!
//! They are the same algorithms as the general (dynamic-size) path in `schur`, `lyap` and
//! `care`, step for step, and serve the order of the quarter car (`N = 6`, Hamiltonian of
//! order `M = 12`). They are a fast path only: every kernel returns `None` when it cannot
//! finish cleanly (a singular pivot, an unconverged sweep, a closed loop that is not
//! stable, a residual above the tolerance), and the caller then runs the general path,
//! which decides, diagnoses and reports. So the fast path never changes what is an error.

use nalgebra::{Complex, DMatrix};

use crate::care::{line_search_coefficients, NEWTON_STEP_FLOOR};
use crate::schur::{sweep_limit, STALLED_SWEEPS};
use crate::CareSettings;

/// A square matrix of order `N`, row-major.
pub(crate) type Mat<const N: usize> = [[f64; N]; N];

/// The order of the quarter car, for which the fixed-size path is compiled.
pub(crate) const ORDER: usize = 6;

pub(crate) fn load<const N: usize>(m: &DMatrix<f64>) -> Mat<N> {
    let mut a = [[0.0; N]; N];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    a
}

pub(crate) fn store<const N: usize>(a: &Mat<N>) -> DMatrix<f64> {
    DMatrix::from_fn(N, N, |r, c| a[r][c])
}

fn identity<const N: usize>() -> Mat<N> {
    let mut a = [[0.0; N]; N];
    for (i, row) in a.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    a
}

/// `a b`; zero entries of `a` are skipped (the noise intensity of the quarter car has one
/// non-zero entry), which changes nothing but possibly the sign of a zero.
fn mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            if aik == 0.0 {
                continue;
            }
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

/// `a' b`.
fn mul_tn<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for k in 0..N {
        // A zero row of `b` adds nothing (as in `mul`).
        if b[k].iter().all(|v| *v == 0.0) {
            continue;
        }
        for i in 0..N {
            let aki = a[k][i];
            for j in 0..N {
                c[i][j] += aki * b[k][j];
            }
        }
    }
    c
}

/// `a b'`.
fn mul_nt<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            let mut s = 0.0;
            for k in 0..N {
                s += a[i][k] * b[j][k];
            }
            c[i][j] = s;
        }
    }
    c
}

pub(crate) fn symmetrize<const N: usize>(m: &mut Mat<N>) {
    for c in 0..N {
        for r in 0..c {
            let v = 0.5 * (m[r][c] + m[c][r]);
            m[r][c] = v;
            m[c][r] = v;
        }
    }
}

fn norm1<const N: usize>(m: &Mat<N>) -> f64 {
    (0..N)
        .map(|c| (0..N).map(|r| m[r][c].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn norm_fro<const N: usize>(m: &Mat<N>) -> f64 {
    m.iter().flatten().map(|v| v * v).sum::<f64>().sqrt()
}

fn amax<const N: usize>(m: &Mat<N>) -> f64 {
    m.iter().flatten().fold(0.0, |acc, v| acc.max(v.abs()))
}

fn dot<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| x * y)
        .sum()
}

fn all_finite<const N: usize>(m: &Mat<N>) -> bool {
    m.iter().flatten().all(|v| v.is_finite())
}

/// A real Schur decomposition `A = U T U'` of a fixed-size matrix (see `schur.rs` for the
/// algorithm; this is the same one on arrays).
#[derive(Clone)]
pub(crate) struct Schur<const N: usize> {
    u: Mat<N>,
    t: Mat<N>,
    /// Start index and size (1 or 2) of each diagonal block of `T`, the first `nblocks`.
    blocks: [(usize, usize); N],
    nblocks: usize,
    pub(crate) eigenvalues: [Complex<f64>; N],
    pub(crate) sweeps: usize,
}

impl<const N: usize> Schur<N> {
    pub(crate) fn new(a: &Mat<N>) -> Option<Self> {
        let (u, t, sweeps) = real_schur(a)?;
        let mut blocks = [(0, 0); N];
        let mut nblocks = 0;
        let mut eigenvalues = [Complex::new(0.0, 0.0); N];
        let mut i = 0;
        while i < N {
            if i + 1 < N && t[i + 1][i] != 0.0 {
                let (p, q, r, s) = (t[i][i], t[i][i + 1], t[i + 1][i], t[i + 1][i + 1]);
                let mean = 0.5 * (p + s);
                let disc = 0.25 * (p - s) * (p - s) + q * r;
                if disc >= 0.0 {
                    let d = disc.sqrt();
                    eigenvalues[i] = Complex::new(mean + d, 0.0);
                    eigenvalues[i + 1] = Complex::new(mean - d, 0.0);
                } else {
                    let d = (-disc).sqrt();
                    eigenvalues[i] = Complex::new(mean, d);
                    eigenvalues[i + 1] = Complex::new(mean, -d);
                }
                blocks[nblocks] = (i, 2);
                i += 2;
            } else {
                eigenvalues[i] = Complex::new(t[i][i], 0.0);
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
        self.eigenvalues.iter().all(|l| l.re < bound)
    }

    /// The Schur form of `A'`: with the reversal permutation `J`,
    /// `A' = (U J) (J T' J) (U J)'`, and `J T' J` is upper quasi-triangular again.
    pub(crate) fn transposed(&self) -> Self {
        let mut u = [[0.0; N]; N];
        let mut t = [[0.0; N]; N];
        for r in 0..N {
            for c in 0..N {
                u[r][c] = self.u[r][N - 1 - c];
                t[r][c] = self.t[N - 1 - c][N - 1 - r];
            }
        }
        let mut blocks = [(0, 0); N];
        for (k, &(s, size)) in self.blocks[..self.nblocks].iter().rev().enumerate() {
            blocks[k] = (N - s - size, size);
        }
        let mut eigenvalues = self.eigenvalues;
        eigenvalues.reverse();
        Self {
            u,
            t,
            blocks,
            nblocks: self.nblocks,
            eigenvalues,
            sweeps: self.sweeps,
        }
    }

    /// Solves `A P + P A' + W = 0` by back substitution on `T Y + Y T' = -U' W U`; `None`
    /// when the operator is (numerically) singular.
    pub(crate) fn solve_lyapunov(&self, w: &Mat<N>) -> Option<Mat<N>> {
        let c = mul(&mul_tn(&self.u, w), &self.u);
        let t = &self.t;
        let mut y = [[0.0; N]; N];
        let scale = amax(t).max(f64::MIN_POSITIVE);
        let blocks = &self.blocks[..self.nblocks];
        for (bj, &(j0, q)) in blocks.iter().enumerate().rev() {
            for &(i0, p) in blocks[..=bj].iter().rev() {
                let mut rhs = [0.0_f64; 4];
                for b in 0..q {
                    for a in 0..p {
                        let (ra, cb) = (i0 + a, j0 + b);
                        let mut s = -c[ra][cb];
                        for k in (i0 + p)..N {
                            s -= t[ra][k] * y[k][cb];
                        }
                        for l in (j0 + q)..N {
                            s -= y[ra][l] * t[cb][l];
                        }
                        rhs[a + p * b] = s;
                    }
                }
                if p == 1 && q == 1 {
                    // The common 1x1 case of `solve_small`, without its generic loops.
                    let d = t[i0][i0] + t[j0][j0];
                    if d.abs() <= scale * f64::EPSILON * 8.0 {
                        return None;
                    }
                    let v = rhs[0] / d;
                    y[i0][j0] = v;
                    y[j0][i0] = v;
                    continue;
                }
                if p * q == 2 {
                    // A 1x1 against a 2x2 block: `solve_small`'s elimination with partial
                    // pivoting, written out.
                    let (s0, s1) = if p == 2 { (i0, j0) } else { (j0, i0) };
                    let d = t[s1][s1];
                    let (m00, m01, m10, m11) = (
                        t[s0][s0] + d,
                        t[s0][s0 + 1],
                        t[s0 + 1][s0],
                        t[s0 + 1][s0 + 1] + d,
                    );
                    let tiny = scale * f64::EPSILON * 8.0;
                    let (mut a, mut b, mut c2, mut e, mut r0, mut r1) =
                        (m00, m01, m10, m11, rhs[0], rhs[1]);
                    if c2.abs() >= a.abs() {
                        std::mem::swap(&mut a, &mut c2);
                        std::mem::swap(&mut b, &mut e);
                        std::mem::swap(&mut r0, &mut r1);
                    }
                    if a.abs() <= tiny {
                        return None;
                    }
                    let f = c2 / a;
                    if f != 0.0 {
                        e -= f * b;
                        r1 -= f * r0;
                    }
                    if e.abs() <= tiny {
                        return None;
                    }
                    let x1 = r1 / e;
                    let x0 = (r0 - b * x1) / a;
                    for (k, v) in [x0, x1].into_iter().enumerate() {
                        let (r, c) = if p == 2 { (i0 + k, j0) } else { (i0, j0 + k) };
                        y[r][c] = v;
                        y[c][r] = v;
                    }
                    continue;
                }
                let mut m = [[0.0_f64; 4]; 4];
                for b in 0..q {
                    for a in 0..p {
                        let row = a + p * b;
                        for cc in 0..p {
                            m[row][cc + p * b] += t[i0 + a][i0 + cc];
                        }
                        for d in 0..q {
                            m[row][a + p * d] += t[j0 + b][j0 + d];
                        }
                    }
                }
                let sol = crate::lyap::solve_small(&mut m, &mut rhs, p * q, scale)?;
                for b in 0..q {
                    for a in 0..p {
                        let v = sol[a + p * b];
                        y[i0 + a][j0 + b] = v;
                        y[j0 + b][i0 + a] = v;
                    }
                }
            }
        }
        let mut p = mul_nt(&mul(&self.u, &y), &self.u);
        symmetrize(&mut p);
        Some(p)
    }
}

/// `(U, T, sweeps)` of `A = U T U'`, or `None` if the QR iteration did not converge.
fn real_schur<const N: usize>(a: &Mat<N>) -> Option<(Mat<N>, Mat<N>, usize)> {
    let mut h = *a;
    let mut v = identity::<N>();
    if N <= 1 {
        return Some((v, h, 0));
    }
    let (perm, lo, window_hi) = isolate(&mut h);
    hessenberg(&mut h, &mut v, lo, window_hi);
    let h_norm = norm_fro(&h);
    let small = f64::MIN_POSITIVE * (N as f64 / f64::EPSILON);
    let mut hi = N - 1;
    let mut sweeps = 0;
    let mut since_deflation = 0;
    let max_sweeps = sweep_limit(N);
    loop {
        let mut l = hi;
        while l > 0 {
            if negligible(&h, l, small) {
                h[l][l - 1] = 0.0;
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
            let k =
                (l + 1..=hi).min_by(|&x, &y| h[x][x - 1].abs().total_cmp(&h[y][y - 1].abs()))?;
            if h[k][k - 1].abs() <= f64::EPSILON * h_norm {
                h[k][k - 1] = 0.0;
                since_deflation = 0;
                continue;
            }
        }
        sweeps += 1;
        since_deflation += 1;
        if sweeps > max_sweeps {
            return None;
        }
        let (tr, det) = if since_deflation % 10 == 0 {
            let s = h[hi][hi - 1].abs() + h[hi - 1][hi - 2].abs();
            let h11 = 0.75 * s + h[hi][hi];
            (2.0 * h11, h11 * h11 + 0.4375 * s * s)
        } else {
            let (p, q, r, t) = (h[hi - 1][hi - 1], h[hi - 1][hi], h[hi][hi - 1], h[hi][hi]);
            (p + t, p * t - q * r)
        };
        francis_sweep(&mut h, &mut v, (lo, window_hi), l, hi, tr, det);
    }
    if !all_finite(&h) || !all_finite(&v) {
        return None;
    }
    // P A P' = V T V' with (P A P')[r][c] = A[perm[r]][perm[c]], so A = (P'V) T (P'V)'.
    let mut u = [[0.0; N]; N];
    for (r, row) in v.iter().enumerate() {
        u[perm[r]] = *row;
    }
    Some((u, h, sweeps))
}

/// Isolates eigenvalues by a symmetric permutation, as LAPACK's `dgebal` (job 'P'): rows
/// whose off-diagonal entries in the active window are zero go to the bottom, columns
/// likewise to the top, so that `P A P'` is block upper triangular with a window
/// `lo..=hi` in the middle and triangular ends. The eigenvalues it isolates are exact
/// (the quarter car's road pole is one: its row of `F - G K` is `-aV e_6'`), and the QR
/// iteration is left with a smaller window. Returns `perm` with
/// `(P A P')[r][c] = A[perm[r]][perm[c]]`, and `lo`, `hi`.
fn isolate<const N: usize>(h: &mut Mat<N>) -> ([usize; N], usize, usize) {
    let mut perm = [0usize; N];
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    let swap = |h: &mut Mat<N>, perm: &mut [usize; N], i: usize, j: usize| {
        if i != j {
            h.swap(i, j);
            for row in h.iter_mut() {
                row.swap(i, j);
            }
            perm.swap(i, j);
        }
    };
    let (mut lo, mut hi) = (0, N - 1);
    while lo < hi {
        let (l, u) = (lo, hi);
        match (l..=u)
            .rev()
            .find(|&j| (l..=u).all(|c| c == j || h[j][c] == 0.0))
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
        match (l..=u).find(|&j| (l..=u).all(|r| r == j || h[r][j] == 0.0)) {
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
fn hessenberg<const N: usize>(h: &mut Mat<N>, u: &mut Mat<N>, lo: usize, hi: usize) {
    for k in lo..hi.saturating_sub(1) {
        let tail: f64 = ((k + 2)..=hi).map(|i| h[i][k] * h[i][k]).sum();
        if tail == 0.0 {
            continue;
        }
        let x0 = h[k + 1][k];
        let norm = (x0 * x0 + tail).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        let mut v = [0.0; N];
        v[k + 1] = 1.0;
        let v0 = x0 - alpha;
        for i in (k + 2)..=hi {
            v[i] = h[i][k] / v0;
        }
        let vtv: f64 = v.iter().map(|x| x * x).sum();
        let beta = 2.0 / vtv;
        // Left: rows k+1..=hi, columns k+1.. (column k is set below).
        for c in (k + 1)..N {
            let s: f64 = ((k + 1)..=hi).map(|i| v[i] * h[i][c]).sum::<f64>() * beta;
            for i in (k + 1)..=hi {
                h[i][c] -= s * v[i];
            }
        }
        h[k + 1][k] = alpha;
        for i in (k + 2)..=hi {
            h[i][k] = 0.0;
        }
        // Right: columns k+1..=hi of the rows that have entries there, and of U.
        for r in 0..N {
            if r <= hi {
                let s: f64 = ((k + 1)..=hi).map(|i| v[i] * h[r][i]).sum::<f64>() * beta;
                for i in (k + 1)..=hi {
                    h[r][i] -= s * v[i];
                }
            }
            let s: f64 = ((k + 1)..=hi).map(|i| v[i] * u[r][i]).sum::<f64>() * beta;
            for i in (k + 1)..=hi {
                u[r][i] -= s * v[i];
            }
        }
    }
}

fn negligible<const N: usize>(h: &Mat<N>, k: usize, small: f64) -> bool {
    let sub = h[k][k - 1].abs();
    if sub <= small {
        return true;
    }
    let mut tst = h[k - 1][k - 1].abs() + h[k][k].abs();
    if tst == 0.0 {
        if k >= 2 {
            tst += h[k - 1][k - 2].abs();
        }
        if k + 1 < N {
            tst += h[k + 1][k].abs();
        }
    }
    if sub > f64::EPSILON * tst {
        return false;
    }
    let ab = sub.max(h[k - 1][k].abs());
    let ba = sub.min(h[k - 1][k].abs());
    let aa = h[k][k].abs().max((h[k - 1][k - 1] - h[k][k]).abs());
    let bb = h[k][k].abs().min((h[k - 1][k - 1] - h[k][k]).abs());
    let s = aa + ab;
    ba * (ab / s) <= small.max(f64::EPSILON * (bb * (aa / s)))
}

/// A Householder reflector `I - beta v v'` with `v[0] = 1` mapping `w` to a multiple of
/// `e1` (as `schur.rs`'s, with one division instead of `K`); `None` when `w` already is.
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
fn reflect<const N: usize, const K: usize>(
    h: &mut Mat<N>,
    u: &mut Mat<N>,
    urows: (usize, usize),
    k: usize,
    (v, beta): ([f64; K], f64),
    c0: usize,
    r1: usize,
) {
    // Slices of length K, taken once, let the compiler drop the bounds checks inside.
    let rows = &mut h[k..k + K];
    for c in c0..N {
        let mut s = 0.0;
        for i in 0..K {
            s += v[i] * rows[i][c];
        }
        s *= beta;
        for i in 0..K {
            rows[i][c] -= s * v[i];
        }
    }
    let columns = |m: &mut [[f64; N]]| {
        for row in m.iter_mut() {
            let seg: &mut [f64; K] = (&mut row[k..k + K]).try_into().expect("K columns");
            let mut s = 0.0;
            for i in 0..K {
                s += v[i] * seg[i];
            }
            s *= beta;
            for i in 0..K {
                seg[i] -= s * v[i];
            }
        }
    };
    columns(&mut h[..=r1]);
    columns(&mut u[urows.0..=urows.1]);
}

fn francis_sweep<const N: usize>(
    h: &mut Mat<N>,
    u: &mut Mat<N>,
    urows: (usize, usize),
    l: usize,
    hi: usize,
    tr: f64,
    det: f64,
) {
    let (h00, h01, h10, h11, h21) = (
        h[l][l],
        h[l][l + 1],
        h[l + 1][l],
        h[l + 1][l + 1],
        h[l + 2][l + 1],
    );
    let scale = (h00.abs() + h10.abs() + h11.abs()).max(f64::MIN_POSITIVE);
    let mut x = (h00 * h00 + h01 * h10 - tr * h00 + det) / scale;
    let mut y = h10 * (h00 + h11 - tr) / scale;
    let mut z = h10 * h21 / scale;
    for k in l..hi - 1 {
        if let Some(refl) = householder([x, y, z]) {
            let c0 = if k > l { k - 1 } else { l };
            reflect(h, u, urows, k, refl, c0, (k + 3).min(hi));
            if k > l {
                h[k + 1][k - 1] = 0.0;
                h[k + 2][k - 1] = 0.0;
            }
        }
        x = h[k + 1][k];
        y = h[k + 2][k];
        if k + 3 <= hi {
            z = h[k + 3][k];
        }
    }
    if let Some(refl) = householder([x, y]) {
        reflect(h, u, urows, hi - 1, refl, hi - 2, hi);
        h[hi][hi - 2] = 0.0;
    }
}

/// The Riccati equation without cross term, `A'X + XA - XGX + Q = 0`, on arrays.
///
/// The closed loop is formed from the original data of a single-input problem as
/// `A - b k(X)`, `k(X) = (b'X + n') / r`, exactly as the reported gain is computed, not as
/// `A_r - G X`: the two are equal in exact arithmetic, but their roundings differ where
/// `A - B R^-1 N'` cancels, and the Schur form at the solution must be that of the
/// reported closed loop, whose covariance it gives.
pub(crate) struct Reduced<const N: usize> {
    pub(crate) a: Mat<N>,
    pub(crate) g: Mat<N>,
    pub(crate) q: Mat<N>,
    /// The original `A`, `b` (the only column of `B`), `n` (of `N`, zero without a cross
    /// term) and `r` (`R`, 1x1).
    pub(crate) a0: Mat<N>,
    pub(crate) b: [f64; N],
    pub(crate) n: [f64; N],
    pub(crate) r: f64,
}

impl<const N: usize> Reduced<N> {
    fn residual(&self, x: &Mat<N>) -> Mat<N> {
        let xa = mul(x, &self.a);
        let xgx = mul(&mul(x, &self.g), x);
        let mut res = [[0.0; N]; N];
        for r in 0..N {
            for c in 0..N {
                res[r][c] = xa[r][c] + xa[c][r] - xgx[r][c] + self.q[r][c];
            }
        }
        symmetrize(&mut res);
        res
    }

    fn scale(&self, x: &Mat<N>) -> f64 {
        let nx = norm1(x);
        norm1(&self.q) + 2.0 * norm1(&self.a) * nx + norm1(&self.g) * nx * nx
    }

    /// The CAREX relative residual of `crate::care`.
    pub(crate) fn relative_residual(&self, x: &Mat<N>) -> f64 {
        let scale = self.scale(x);
        let res = norm1(&self.residual(x));
        if scale == 0.0 {
            res
        } else {
            res / scale
        }
    }

    /// The gain `k(X) = (b'X + n') / r`.
    pub(crate) fn gain(&self, x: &Mat<N>) -> [f64; N] {
        let mut k = [0.0; N];
        for (c, kc) in k.iter_mut().enumerate() {
            let mut s = self.n[c];
            for r in 0..N {
                s += self.b[r] * x[r][c];
            }
            *kc = s / self.r;
        }
        k
    }

    /// `A - b k(X)`, the closed loop of the Newton step.
    fn closed(&self, x: &Mat<N>) -> Mat<N> {
        let k = self.gain(x);
        let mut m = [[0.0; N]; N];
        for r in 0..N {
            for c in 0..N {
                m[r][c] = self.a0[r][c] - self.b[r] * k[c];
            }
        }
        m
    }
}

/// A refined solution: `X`, the Newton steps taken and the Schur form of the closed loop
/// `A - b k(X)` at the returned `X`, when the last step left one that is still valid.
pub(crate) struct Refined<const N: usize> {
    pub(crate) x: Mat<N>,
    pub(crate) steps: usize,
    pub(crate) closed: Option<Schur<N>>,
}

/// Newton-Kleinman with exact line search from a stabilizing `x` (as `crate::care`'s
/// `refine`, which it mirrors); `None` when `x` does not stabilize or a kernel fails.
pub(crate) fn refine<const N: usize>(
    p: &Reduced<N>,
    mut x: Mat<N>,
    settings: &CareSettings,
    warm: bool,
) -> Option<Refined<N>> {
    let mut res = p.residual(&x);
    let mut res_norm = norm_fro(&res);
    let mut steps = 0;
    let floor = 4.0 * f64::EPSILON;
    let mut current: Option<Schur<N>> = None;
    let mut last_step = if warm { f64::INFINITY } else { 0.0 };
    while steps < settings.newton_max_iterations {
        let closed = p.closed(&x);
        let schur = Schur::new(&closed)?;
        let axis = 1e-6 * norm_fro(&closed);
        if !schur.all_below(axis) {
            return None;
        }
        let scale = p.scale(&x);
        let rel = if scale == 0.0 {
            norm1(&res)
        } else {
            norm1(&res) / scale
        };
        if rel <= floor && last_step <= NEWTON_STEP_FLOOR {
            current = Some(schur);
            break;
        }
        // (A - b k)' D + D (A - b k) + Res(X) = 0, on the Schur form of the transpose; the
        // closed loop's own form is kept for its covariance.
        let delta = schur.transposed().solve_lyapunov(&res)?;
        let v = mul(&mul(&delta, &p.g), &delta);
        let t =
            line_search_coefficients(norm_fro(&res).powi(2), dot(&res, &v), norm_fro(&v).powi(2));
        let mut x_new = x;
        for r in 0..N {
            for c in 0..N {
                x_new[r][c] += t * delta[r][c];
            }
        }
        symmetrize(&mut x_new);
        let res_new = p.residual(&x_new);
        let new_norm = norm_fro(&res_new);
        if new_norm.is_nan() || new_norm >= res_norm {
            current = Some(schur);
            break;
        }
        steps += 1;
        let slow = new_norm > 0.5 * res_norm;
        last_step = t * norm_fro(&delta) / norm_fro(&x_new).max(f64::MIN_POSITIVE);
        x = x_new;
        res = res_new;
        res_norm = new_norm;
        if slow && steps > 3 && p.relative_residual(&x) <= settings.residual_tolerance {
            break;
        }
    }
    Some(Refined {
        x,
        steps,
        closed: current,
    })
}

/// In-place Gauss-Jordan inverse with partial pivoting; returns `log |det|` (if `want_det`,
/// else 0), or `None` for an exactly singular (or non-finite) matrix.
fn invert<const M: usize>(a: &mut Mat<M>, want_det: bool) -> Option<f64> {
    let mut pivots = [0usize; M];
    // log |det| = log of the product of the pivots, taken in pieces that stay in range.
    let mut log_det = 0.0;
    let mut product = 1.0_f64;
    for k in 0..M {
        let mut p = k;
        let mut best = a[k][k].abs();
        for i in (k + 1)..M {
            if a[i][k].abs() > best {
                best = a[i][k].abs();
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return None;
        }
        a.swap(k, p);
        pivots[k] = p;
        if want_det {
            product *= best;
            if !(1e-150..=1e150).contains(&product) {
                log_det += product.ln();
                product = 1.0;
            }
        }
        let inv = 1.0 / a[k][k];
        a[k][k] = 1.0;
        for v in a[k].iter_mut() {
            *v *= inv;
        }
        let pivot_row = a[k];
        for (i, row) in a.iter_mut().enumerate() {
            if i == k {
                continue;
            }
            let f = row[k];
            if f != 0.0 {
                row[k] = 0.0;
                for (v, pv) in row.iter_mut().zip(pivot_row.iter()) {
                    *v -= f * pv;
                }
            }
        }
    }
    for k in (0..M).rev() {
        let p = pivots[k];
        if p != k {
            for row in a.iter_mut() {
                row.swap(k, p);
            }
        }
    }
    Some(if want_det {
        log_det + product.ln()
    } else {
        0.0
    })
}

/// `X` from the sign of the Hamiltonian (order `M = 2 N`) and the iterations used, as
/// `crate::care`'s `sign_solve`.
pub(crate) fn sign_solve<const N: usize, const M: usize>(
    p: &Reduced<N>,
    settings: &CareSettings,
) -> Option<(Mat<N>, usize)> {
    assert_eq!(
        M,
        2 * N,
        "the Hamiltonian has twice the order of the problem"
    );
    let mut z = [[0.0; M]; M];
    for r in 0..N {
        for c in 0..N {
            z[r][c] = p.a[r][c];
            z[r][N + c] = -p.g[r][c];
            z[N + r][c] = -p.q[r][c];
            z[N + r][N + c] = -p.a[c][r];
        }
    }
    let mut iterations = 0;
    let mut scaling = true;
    let mut last_change = f64::INFINITY;
    while iterations < settings.sign_max_iterations {
        iterations += 1;
        let mut inv = z;
        let log_det = invert(&mut inv, scaling)?;
        let c = if scaling {
            let c = (-log_det / M as f64).exp();
            if c.is_finite() && c > 0.0 {
                c
            } else {
                1.0
            }
        } else {
            1.0
        };
        let (cz, ci) = (0.5 * c, 0.5 / c);
        // The update, and the column sums of |next - Z| and |next| for the 1-norms.
        let mut diff_sums = [0.0_f64; M];
        let mut next_sums = [0.0_f64; M];
        for (zr, ir) in z.iter_mut().zip(inv.iter()) {
            for col in 0..M {
                let next = cz * zr[col] + ci * ir[col];
                diff_sums[col] += (next - zr[col]).abs();
                next_sums[col] += next.abs();
                zr[col] = next;
            }
        }
        let next_norm = next_sums.iter().fold(0.0_f64, |a, &b| a.max(b));
        if !next_norm.is_finite() || !all_finite(&z) {
            return None;
        }
        let change = diff_sums.iter().fold(0.0_f64, |a, &b| a.max(b)) / next_norm;
        scaling = change > 1e-2;
        if change <= settings.sign_tolerance {
            break;
        }
        if change <= 1e-6 && change > 0.5 * last_change {
            break;
        }
        last_change = change;
    }
    // (S + I) [I; X] = 0  =>  [S12; S22 + I] X = -[S11 + I; S21], by Householder QR.
    let mut lhs = [[0.0; N]; M];
    let mut rhs = [[0.0; N]; M];
    for r in 0..M {
        for c in 0..N {
            lhs[r][c] = z[r][N + c];
            rhs[r][c] = -z[r][c];
        }
    }
    for i in 0..N {
        lhs[N + i][i] += 1.0;
        rhs[i][i] -= 1.0;
    }
    for k in 0..N {
        let tail: f64 = ((k + 1)..M).map(|i| lhs[i][k] * lhs[i][k]).sum();
        if tail == 0.0 {
            continue;
        }
        let x0 = lhs[k][k];
        let norm = (x0 * x0 + tail).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        let mut v = [0.0; M];
        v[k] = x0 - alpha;
        for i in (k + 1)..M {
            v[i] = lhs[i][k];
        }
        let vtv: f64 = v.iter().map(|x| x * x).sum();
        let beta = 2.0 / vtv;
        lhs[k][k] = alpha;
        for i in (k + 1)..M {
            lhs[i][k] = 0.0;
        }
        for c in (k + 1)..N {
            let s: f64 = (k..M).map(|i| v[i] * lhs[i][c]).sum::<f64>() * beta;
            for i in k..M {
                lhs[i][c] -= s * v[i];
            }
        }
        for c in 0..N {
            let s: f64 = (k..M).map(|i| v[i] * rhs[i][c]).sum::<f64>() * beta;
            for i in k..M {
                rhs[i][c] -= s * v[i];
            }
        }
    }
    let mut x = [[0.0; N]; N];
    for c in 0..N {
        for r in (0..N).rev() {
            if lhs[r][r] == 0.0 {
                return None;
            }
            let mut s = rhs[r][c];
            for k in (r + 1)..N {
                s -= lhs[r][k] * x[k][c];
            }
            x[r][c] = s / lhs[r][r];
        }
    }
    if !all_finite(&x) {
        return None;
    }
    symmetrize(&mut x);
    Some((x, iterations))
}

/// The outcome of the fixed-size Riccati path: `X`, the Schur form of the closed loop at
/// it and the iteration counts.
pub(crate) struct FixedCare<const N: usize> {
    pub(crate) x: Mat<N>,
    pub(crate) closed: Schur<N>,
    pub(crate) sign_iterations: usize,
    pub(crate) newton_iterations: usize,
    pub(crate) residual: f64,
}

/// The Riccati solve of `crate::care` on arrays: Newton from a warm start if it refines,
/// else the sign function and Newton; `None` whenever the general path has to decide
/// (no convergence, not stabilizing, a cold residual above the tolerance).
pub(crate) fn care<const N: usize, const M: usize>(
    p: &Reduced<N>,
    settings: &CareSettings,
    initial: Option<&DMatrix<f64>>,
) -> Option<FixedCare<N>> {
    let warm = initial.and_then(|x0| refine(p, load::<N>(x0), settings, true));
    let (refined, sign_iterations) = match warm {
        Some(r) => (r, 0),
        None => {
            let (x, its) = sign_solve::<N, M>(p, settings)?;
            (refine(p, x, settings, false)?, its)
        }
    };
    let residual = p.relative_residual(&refined.x);
    if !residual.is_finite() || !all_finite(&refined.x) {
        return None;
    }
    if sign_iterations > 0 && residual > settings.residual_tolerance {
        // The general path retries a badly scaled problem after rescaling it.
        return None;
    }
    let closed = match refined.closed {
        Some(s) => s,
        None => Schur::new(&p.closed(&refined.x))?,
    };
    if !closed.all_below(0.0) {
        return None;
    }
    Some(FixedCare {
        x: refined.x,
        closed,
        sign_iterations,
        newton_iterations: refined.steps,
        residual,
    })
}

/// `||A P + P A' + W||_F / (2 ||A||_F ||P||_F + ||W||_F)` on arrays.
pub(crate) fn lyap_relative_residual<const N: usize>(a: &Mat<N>, p: &Mat<N>, w: &Mat<N>) -> f64 {
    let ap = mul(a, p);
    let mut res = [[0.0; N]; N];
    for r in 0..N {
        for c in 0..N {
            res[r][c] = ap[r][c] + ap[c][r] + w[r][c];
        }
    }
    let norm = |m: &Mat<N>| crate::check::frobenius(m.iter().flatten().copied());
    let scale = 2.0 * norm(a) * norm(p) + norm(w);
    if scale == 0.0 {
        0.0
    } else {
        norm(&res) / scale
    }
}

/// Whether `m + shift I` (symmetric) has a Cholesky factorization: `m` has no eigenvalue
/// below `-shift` (the cheap test of `crate::care`'s `check_psd`).
pub(crate) fn positive_definite_shifted<const N: usize>(m: &Mat<N>, shift: f64) -> bool {
    let mut l = [[0.0; N]; N];
    for j in 0..N {
        let mut d = m[j][j] + shift;
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        l[j][j] = d;
        for i in (j + 1)..N {
            let mut v = m[i][j];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v / d;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        }
    }

    fn schur_backward_error<const N: usize>(a: &Mat<N>) -> (f64, f64) {
        let s = Schur::new(a).expect("converges");
        let back = mul_nt(&mul(&s.u, &s.t), &s.u);
        let mut d = [[0.0; N]; N];
        let mut o = mul_tn(&s.u, &s.u);
        for r in 0..N {
            o[r][r] -= 1.0;
            for c in 0..N {
                d[r][c] = back[r][c] - a[r][c];
            }
        }
        (norm_fro(&d) / norm_fro(a), norm_fro(&o))
    }

    #[test]
    fn schur_of_random_matrices() {
        let mut next = lcg(7);
        let mut worst = (0.0_f64, 0.0_f64);
        let mut dyn_worst = 0.0_f64;
        for _ in 0..200 {
            let mut a = [[0.0; 6]; 6];
            for row in a.iter_mut() {
                for v in row.iter_mut() {
                    *v = next();
                }
            }
            let (e, o) = schur_backward_error(&a);
            worst = (worst.0.max(e), worst.1.max(o));
            let ad = store(&a);
            let (u, t, _) = crate::schur::real_schur(&ad).expect("converges");
            let ed = (&u * &t * u.transpose() - &ad).norm() / ad.norm();
            dyn_worst = dyn_worst.max(ed);
        }
        println!(
            "worst backward error {:e}, orthogonality {:e}; dynamic {dyn_worst:e}",
            worst.0, worst.1
        );
        assert!(worst.0 < 1e-14 && worst.1 < 1e-14, "{worst:?}");
    }
}
