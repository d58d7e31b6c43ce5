//! The Riccati equation with cross term, `A'X + XA - (XB + N) R^-1 (B'X + N') + Q = 0`:
//! its reduction to `A_r'X + X A_r - X G X + Q_r = 0` (`A_r = A - B R^-1 N'`,
//! `Q_r = Q - N R^-1 N'`, `G = B R^-1 B'`) and the solve that combines the kernels: Newton
//! from a warm start if it refines; otherwise the sign function and Newton, and when the
//! plain problem is too badly scaled for the sign function, the same after a symplectic
//! diagonal rescaling (`X = D X_s D`); then the gain and the Schur form of the closed
//! loop.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimAdd, DimSum, OMatrix};

use super::newton::{self, Reduced};
use super::schur::Schur;
use super::{
    all_finite, direct, gauss_solve, norm1, positive_definite_shifted, sign, symmetrize, Square,
};

/// The rescaling factors `(g_ii / q_ii)^(1/4)` are clamped to this range.
const RESCALING_RANGE: (f64, f64) = (1e-150, 1e150);

/// The reduction; `b`, `n` and `r` are those of the original problem (`n` zero without a
/// cross term). `None` when `R` is not positive definite (has no Cholesky factorization).
pub(crate) fn reduce<D: Dim, M: Dim>(
    a: Square<D>,
    b: OMatrix<f64, D, M>,
    q: Square<D>,
    r: OMatrix<f64, M, M>,
    n: OMatrix<f64, D, M>,
) -> Option<Reduced<D, M>>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M>,
{
    if !positive_definite_shifted(&r, 0.0) {
        return None;
    }
    // R^-1 B' and R^-1 N'.
    let mut rinv_bt = b.transpose();
    let mut rinv_nt = n.transpose();
    gauss_solve(&mut r.clone(), &mut rinv_bt, 0.0);
    gauss_solve(&mut r.clone(), &mut rinv_nt, 0.0);
    let nu = b.ncols();
    let times = |left: &OMatrix<f64, D, M>, right: &OMatrix<f64, M, D>, i: usize, j: usize| {
        let mut s = left[(i, 0)] * right[(0, j)];
        for k in 1..nu {
            s += left[(i, k)] * right[(k, j)];
        }
        s
    };
    let d = a.shape_generic().0;
    let g = Square::<D>::from_fn_generic(d, d, |i, j| times(&b, &rinv_bt, i, j));
    let ar = Square::<D>::from_fn_generic(d, d, |i, j| a[(i, j)] - times(&b, &rinv_nt, i, j));
    let mut qr = Square::<D>::from_fn_generic(d, d, |i, j| q[(i, j)] - times(&n, &rinv_nt, i, j));
    symmetrize(&mut qr);
    Some(Reduced {
        norms: [norm1(&qr), norm1(&ar), norm1(&g)],
        a: ar,
        g,
        rinv_bt,
        q: qr,
        a0: a,
        b,
        n,
        r,
    })
}

/// `Allocators<D, M>`: the storage a Riccati solve of `D` states and `M` inputs allocates
/// (its matrices, the Hamiltonian of order `2 D` and the vectors of both orders), named
/// once for the bounds of every function generic over the two.
macro_rules! allocators {
    ($($bound:path),+ $(,)?) => {
        pub(crate) trait Allocators<D: Dim + DimAdd<D>, M: Dim>: $($bound +)+ {}

        impl<D: Dim + DimAdd<D>, M: Dim, A: $($bound +)+> Allocators<D, M> for A {}
    };
}

allocators!(
    Allocator<D, D>,
    Allocator<D>,
    Allocator<D, M>,
    Allocator<M, D>,
    Allocator<M, M>,
    Allocator<DimSum<D, D>, DimSum<D, D>>,
    Allocator<DimSum<D, D>, D>,
    Allocator<DimSum<D, D>>,
);

/// What the solve stops at.
pub(crate) struct Settings {
    pub(crate) sign: sign::Settings,
    pub(crate) newton: newton::Settings,
    /// The relative residual at or below which a cold solve needs no rescaling.
    pub(crate) residual_tolerance: f64,
}

/// What shows the closed loop stable.
pub(crate) enum Certificate<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    /// Its Schur form, every eigenvalue in the open left half plane.
    Schur(Box<Schur<D>>),
    /// Its covariance for the given noise intensity by the direct kernel, which certifies
    /// stability by Lyapunov's theorem (`newton::Settings::direct`), with its relative
    /// residual.
    Covariance(Square<D>, f64),
}

/// The stabilizing solution with the gain, the closed loop `A - B K` and what shows it
/// stable.
pub(crate) struct Solution<D: Dim, M: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<M, D>,
{
    pub(crate) x: Square<D>,
    pub(crate) k: OMatrix<f64, M, D>,
    pub(crate) closed: Square<D>,
    pub(crate) certificate: Certificate<D>,
    pub(crate) residual: f64,
    pub(crate) sign_iterations: usize,
    pub(crate) newton_iterations: usize,
    /// Whether an iteration limit ended the sign iteration or the refinement.
    pub(crate) limited: bool,
    pub(crate) scaled: bool,
}

/// Why the solve found no stabilizing solution; the caller diagnoses the cause.
#[derive(Debug)]
pub(crate) enum Failure {
    /// No candidate, or one that does not stabilize.
    NotStabilizing { residual: f64 },
    /// `K` or `X` left the range of the numbers.
    Overflow(&'static str),
    /// The Schur form of the closed loop did not converge.
    SchurNotConverged,
}

/// A refined candidate: `X`, sign iterations, Newton steps, whether a limit ended them,
/// and the closed loop's Schur form if the refinement left one.
struct Candidate<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    refined: newton::Refined<D>,
    sign_iterations: usize,
    sign_limited: bool,
}

/// Solves the reduced problem `p` from `warm_start` (if it refines) or cold; with a noise
/// intensity `w` and the direct kernel, the covariance of the closed loop too.
pub(crate) fn solve<D, M>(
    p: &Reduced<D, M>,
    warm_start: Option<Square<D>>,
    w: Option<&Square<D>>,
    settings: &Settings,
    factors: &mut direct::Factors,
) -> Result<Solution<D, M>, Failure>
where
    D: Dim + DimAdd<D>,
    M: Dim,
    DefaultAllocator: Allocators<D, M>,
{
    // The refinement's direct solves and the covariance at its solution refine on the
    // factors kept by the caller and by each other where they are near.
    let warm = warm_start.and_then(|x0| newton::refine(p, x0, &settings.newton, true, w, factors));
    let (chosen, scaled) = match warm {
        Some(refined) => (
            Candidate {
                refined,
                sign_iterations: 0,
                sign_limited: false,
            },
            false,
        ),
        None => {
            factors.clear();
            solve_cold(p, w, settings)?
        }
    };
    let Candidate {
        refined,
        sign_iterations,
        sign_limited,
    } = chosen;
    let x = refined.x;
    let k = p.gain(&x);
    if !all_finite(&k) {
        return Err(Failure::Overflow("the gain K"));
    }
    if !all_finite(&x) {
        return Err(Failure::Overflow("the Riccati solution X"));
    }
    // The refinement's last residual is Res(X) at this X (`Reduced::relative_residual`).
    let residual = relative_residual(p, &x, &refined.residual);
    let closed = p.closed_with(&k);
    let mut direct_covariance = || {
        let w = w.filter(|_| settings.newton.direct)?;
        let (p, residual) = direct::solve(
            &closed,
            w,
            false,
            Some(settings.newton.residual_tolerance),
            direct::CONDITION_LIMIT,
            Some(&mut *factors),
        )?;
        Some((p, residual?))
    };
    let certificate = match (refined.closed, refined.covariance) {
        (Some(s), _) => Certificate::Schur(s),
        (None, Some((p, r))) => Certificate::Covariance(p, r),
        (None, None) => match direct_covariance() {
            Some((p, r)) => Certificate::Covariance(p, r),
            None => Certificate::Schur(Box::new(
                Schur::new(&closed).ok_or(Failure::SchurNotConverged)?,
            )),
        },
    };
    if let Certificate::Schur(schur) = &certificate {
        // A Schur form that overflowed (entries above about 1e154) would carry NaN into
        // the stability test and the covariance.
        if !all_finite(&schur.t) {
            return Err(Failure::Overflow("the real Schur form"));
        }
        // An infinite residual is one whose norms overflowed (extremely scaled data), not
        // a failed solve: it is reported, with the status Inaccurate.
        if !schur.all_below(0.0) {
            return Err(Failure::NotStabilizing { residual });
        }
    }
    Ok(Solution {
        x,
        k,
        closed,
        certificate,
        residual,
        sign_iterations,
        newton_iterations: refined.steps,
        limited: sign_limited || refined.limited,
        scaled,
    })
}

/// Sign function, then Newton refinement; rescales and tries again when the plain problem
/// is too badly scaled for the sign function. Returns the better candidate and whether it
/// is the rescaled one.
fn solve_cold<D, M>(
    p: &Reduced<D, M>,
    w: Option<&Square<D>>,
    settings: &Settings,
) -> Result<(Candidate<D>, bool), Failure>
where
    D: Dim + DimAdd<D>,
    M: Dim,
    DefaultAllocator: Allocators<D, M>,
{
    let candidate = |x: Square<D>, sign_iterations: usize, sign_limited: bool| {
        let mut factors = direct::Factors::default();
        newton::refine(p, x, &settings.newton, false, w, &mut factors).map(|refined| Candidate {
            refined,
            sign_iterations,
            sign_limited,
        })
    };
    let plain = sign::solve(&p.a, &p.g, &p.q, &settings.sign)
        .and_then(|(x, its, limited)| candidate(x, its, limited));
    let residual = |c: &Candidate<D>| relative_residual(p, &c.refined.x, &c.refined.residual);
    if let Some(c) = &plain {
        if residual(c) <= settings.residual_tolerance {
            return Ok((plain.expect("matched just above"), false));
        }
    }
    // A symplectic diagonal scaling that equilibrates G and Q (X_s = D^-1 X D^-1): the
    // problem in X_s is D^-1 A D, D^-1 G D^-1, D Q D.
    let n = p.a.nrows();
    let scale: Vec<f64> = (0..n)
        .map(|i| {
            let gi = p.g[(i, i)].abs();
            let qi = p.q[(i, i)].abs();
            if gi > 0.0 && qi > 0.0 {
                (gi / qi)
                    .powf(0.25)
                    .clamp(RESCALING_RANGE.0, RESCALING_RANGE.1)
            } else {
                1.0
            }
        })
        .collect();
    let d = p.a.shape_generic().0;
    let a = Square::<D>::from_fn_generic(d, d, |r, c| p.a[(r, c)] * (scale[c] / scale[r]));
    let g = Square::<D>::from_fn_generic(d, d, |r, c| p.g[(r, c)] / (scale[r] * scale[c]));
    let q = Square::<D>::from_fn_generic(d, d, |r, c| p.q[(r, c)] * (scale[r] * scale[c]));
    let rescaled = sign::solve(&a, &g, &q, &settings.sign).and_then(|(xs, its, limited)| {
        let x = Square::<D>::from_fn_generic(d, d, |r, c| xs[(r, c)] * (scale[r] * scale[c]));
        candidate(x, its, limited)
    });
    match (plain, rescaled) {
        (Some(f), Some(s)) => {
            if residual(&s) < residual(&f) {
                Ok((s, true))
            } else {
                Ok((f, false))
            }
        }
        (Some(f), None) => Ok((f, false)),
        (None, Some(s)) => Ok((s, true)),
        (None, None) => Err(Failure::NotStabilizing {
            residual: f64::INFINITY,
        }),
    }
}

/// [`Reduced::relative_residual`] of `x` from its residual `res = Res(x)`, already formed.
fn relative_residual<D: Dim, M: Dim>(p: &Reduced<D, M>, x: &Square<D>, res: &Square<D>) -> f64
where
    DefaultAllocator: Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M>,
{
    p.relative_residual_of(x, norm1(res))
}
