//! The Lyapunov equation `A P + P A' + W = 0` on a real Schur form `A = U T U'`: back
//! substitution on `T Y + Y T' = -U' W U` over the 1x1 and 2x2 diagonal blocks of `T`,
//! then `P = U Y U'`; and the relative residual of a solution.
//!
//! ## Reference
//!
//! - R. H. Bartels and G. W. Stewart, "Solution of the matrix equation AX + XB = C",
//!   Comm. ACM 15(9), 1972.

use nalgebra::allocator::Allocator;
use nalgebra::{ArrayStorage, Complex, DefaultAllocator, Dim, SMatrix};

use super::schur::Schur;
use super::{frobenius, gauss_solve, mul, mul_nt, mul_tn, symmetrize, Square};

/// A pivot of a block system at most this many rounding units of `max |T_ij|` counts as
/// zero: the Lyapunov operator is singular (two eigenvalues sum to zero).
const SINGULAR_PIVOT_ULPS: f64 = 8.0;

/// The pair of eigenvalues of `A` whose sum is (numerically) zero, which makes the
/// Lyapunov operator singular.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SingularPair(pub(crate) Complex<f64>, pub(crate) Complex<f64>);

impl<D: Dim> Schur<D>
where
    DefaultAllocator: Allocator<D, D> + nalgebra::allocator::Allocator<D>,
{
    /// Solves `A P + P A' + W = 0` by back substitution on `T Y + Y T' = -U' W U`; `Err`
    /// names the pair of eigenvalues that sums to zero when the operator is singular.
    pub(crate) fn solve_lyapunov(&self, w: &Square<D>) -> Result<Square<D>, SingularPair> {
        let d = self.t.shape_generic().0;
        let n = self.t.nrows();
        let c = mul(&mul_tn(&self.u, w), &self.u);
        let t = &self.t;
        let mut y = Square::<D>::zeros_generic(d, d);
        let scale = super::amax(t).max(f64::MIN_POSITIVE);
        let tiny = scale * f64::EPSILON * SINGULAR_PIVOT_ULPS;
        for bj in (0..self.nblocks).rev() {
            let (j0, q) = self.blocks[bj];
            for bi in (0..=bj).rev() {
                let (i0, p) = self.blocks[bi];
                let mut rhs = [0.0_f64; 4];
                for b in 0..q {
                    for a in 0..p {
                        let (ra, cb) = (i0 + a, j0 + b);
                        let mut s = -c[(ra, cb)];
                        for k in (i0 + p)..n {
                            s -= t[(ra, k)] * y[(k, cb)];
                        }
                        for l in (j0 + q)..n {
                            s -= y[(ra, l)] * t[(cb, l)];
                        }
                        rhs[a + p * b] = s;
                    }
                }
                // A 2x2 block whose subdiagonal entry the deflation test kept can carry a
                // pair of real eigenvalues, one of them zero to rounding (U diag(0, -1, -3)
                // U' gave the block [[-1.5e-14, -2.1e-7], [-2.1e-7, -3]]): the elimination
                // of its 4x4 system need not meet a small pivot, so the eigenvalue sums
                // themselves are tested too.
                if (self.real_pair(bi) || self.real_pair(bj))
                    && self.pair_sum((i0, p), (j0, q)) <= tiny
                {
                    return Err(self.singular_pair((i0, p), (j0, q)));
                }
                let solved = match p * q {
                    // The common 1x1 case of the elimination, without its loops.
                    1 => {
                        let m = t[(i0, i0)] + t[(j0, j0)];
                        (m.abs() > tiny).then(|| [rhs[0] / m, 0.0, 0.0, 0.0])
                    }
                    2 => block::<2>(
                        diagonal_block(t, i0, p),
                        diagonal_block(t, j0, q),
                        &rhs,
                        tiny,
                    ),
                    _ => block::<4>(
                        diagonal_block(t, i0, p),
                        diagonal_block(t, j0, q),
                        &rhs,
                        tiny,
                    ),
                };
                let Some(sol) = solved else {
                    return Err(self.singular_pair((i0, p), (j0, q)));
                };
                for b in 0..q {
                    for a in 0..p {
                        let v = sol[a + p * b];
                        y[(i0 + a, j0 + b)] = v;
                        y[(j0 + b, i0 + a)] = v;
                    }
                }
            }
        }
        let mut p = mul_nt(&mul(&self.u, &y), &self.u);
        symmetrize(&mut p);
        Ok(p)
    }

    /// The pair of the two blocks' eigenvalues that (nearly) sums to zero, not merely the
    /// first eigenvalue of each block.
    fn singular_pair(&self, (i0, p): (usize, usize), (j0, q): (usize, usize)) -> SingularPair {
        let (li, lj) = (i0..i0 + p)
            .flat_map(|x| (j0..j0 + q).map(move |y| (x, y)))
            .map(|(x, y)| (self.eigenvalues[x], self.eigenvalues[y]))
            .min_by(|a, b| (a.0 + a.1).norm().total_cmp(&(b.0 + b.1).norm()))
            .unwrap_or((self.eigenvalues[i0], self.eigenvalues[j0]));
        SingularPair(li, lj)
    }

    /// Whether diagonal block `b` is a 2x2 block with real eigenvalues.
    fn real_pair(&self, b: usize) -> bool {
        let (start, size) = self.blocks[b];
        size == 2 && self.eigenvalues[start].im == 0.0
    }

    /// `min |lambda_a + lambda_b|` over the eigenvalues of the two blocks.
    fn pair_sum(&self, i: (usize, usize), j: (usize, usize)) -> f64 {
        let SingularPair(li, lj) = self.singular_pair(i, j);
        (li + lj).norm()
    }
}

/// The diagonal block of `T` of size `size` (1 or 2) at `start`, with its size.
fn diagonal_block<D: Dim>(t: &Square<D>, start: usize, size: usize) -> ([[f64; 2]; 2], usize)
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut b = [[0.0; 2]; 2];
    for r in 0..size {
        for c in 0..size {
            b[r][c] = t[(start + r, start + c)];
        }
    }
    (b, size)
}

/// The `K = p q` equations of a pair of diagonal blocks `T_ii` (order `p`) and `T_jj`
/// (order `q`): their Kronecker sum, solved by elimination; `None` for a singular system.
fn block<const K: usize>(
    (ti, p): ([[f64; 2]; 2], usize),
    (tj, q): ([[f64; 2]; 2], usize),
    rhs: &[f64; 4],
    tiny: f64,
) -> Option<[f64; 4]> {
    let mut m = SMatrix::<f64, K, K>::from_array_storage(ArrayStorage([[0.0; K]; K]));
    let mut r = SMatrix::<f64, K, 1>::from_array_storage(ArrayStorage([[0.0; K]; 1]));
    for b in 0..q {
        for a in 0..p {
            let row = a + p * b;
            for cc in 0..p {
                m[(row, cc + p * b)] += ti[a][cc];
            }
            for d in 0..q {
                m[(row, a + p * d)] += tj[b][d];
            }
            r[row] = rhs[row];
        }
    }
    if !gauss_solve(&mut m, &mut r, tiny) {
        return None;
    }
    let mut out = [0.0; 4];
    out[..K].copy_from_slice(r.as_slice());
    Some(out)
}

/// `||A P + P A' + W||_F / (2 ||A||_F ||P||_F + ||W||_F)`, without overflow in the norms.
pub(crate) fn relative_residual<D: Dim>(a: &Square<D>, p: &Square<D>, w: &Square<D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    let ap = mul(a, p);
    let d = a.shape_generic().0;
    let res = Square::<D>::from_fn_generic(d, d, |r, c| ap[(r, c)] + ap[(c, r)] + w[(r, c)]);
    let norm = |m: &Square<D>| frobenius(m);
    let scale = 2.0 * norm(a) * norm(p) + norm(w);
    if scale == 0.0 {
        0.0
    } else {
        norm(&res) / scale
    }
}
