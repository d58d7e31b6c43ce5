//! The variance-constrained design of one equivalent-linear system as a semidefinite
//! program (the `sdp` method of [`crate::evaluate_constrained`], beside the dual search of
//! [`crate::constrained`]), solved by Clarabel's PSD cone.
//!
//! For `x' = F x + G u + noise` (intensity `W`) and `u = -K x`, the variables are a
//! covariance bound `P` and `Y = K P`; the closed loop's covariance is at most `P` when
//!
//! ```text
//! (F P - G Y) + (F P - G Y)' + W <= 0                      (Lyapunov inequality)
//! ```
//!
//! and at the optimum it is that covariance. With the acceleration `y1'' = f x + g u`
//! (`f` the second row of F, `g = 1/M`), `E[y1''^2] = c P^-1 c'` with `c = f P - g Y`,
//! and `E[u^2] = Y P^-1 Y'`, so the epigraph `Z >= [c; Y] P^-1 [c; Y]'` is the Schur
//! complement
//!
//! ```text
//! [ Z11  Z12  c  ]
//! [ Z12  Z22  Y  ]  >= 0,     minimize rho1 Z11 + rho4 Z22,
//! [ c'   Y'   P  ]
//! ```
//!
//! subject to the linear inequalities `e_q P e_q' <= s^2`, `e_t P e_t' <= t^2` and
//! `Z22 <= u_max^2` (Nonnegative cone). The gain is `K = Y P^-1`. The multipliers of the
//! three inequalities are Clarabel's dual variables `z`: they are the dual method's
//! `rho2`, `rho3` and `rho_u`.
//!
//! **Scaling.** Covariances are of order 1e-6 m^2 and the states are strongly correlated
//! (y1, y2 and h all follow the road), so the problem is posed in the coordinates
//! `x = C xi` with `C` the Cholesky factor of a reference covariance (that of a stabilizing
//! design near the optimum): the reference is then `P = I`. The control is scaled by the
//! reference's RMS force, the acceleration by its RMS acceleration, the objective by the
//! reference objective and each limit row by its limit squared; every entry of the
//! problem is then of order one and the solver works at full accuracy. The dual variables
//! are unscaled by the same factors.
//!
//! The states the design cannot touch are reduced by the caller (`evaluate.rs`: the
//! decoupled hysteretic state at alpha = 1, and z = -c_h q at gamma = 0), so that the
//! reference covariance is positive definite.
//!
//! **Polish and check.** An interior-point solution at a gap of [`TOLERANCE`] fixes the
//! objective and the variances to about 1e-9 but the gain, in which the objective is
//! stationary, only to about 1e-6 (up to 2e-5 where the optimum is flat: along the slow
//! hysteretic direction, or in a limit whose multiplier is far below its scale), and that
//! noise kept the equivalent-linearization iteration from settling at its tolerance of
//! 1e-10 (24 passes where the dual method takes 5, or no convergence at all at rho4 = 0).
//! So the caller (`evaluate.rs`, `sdp_pass`) polishes each pass's solution: for the SDP's
//! multipliers the exact optimum is the LQR design at those weights, and Newton's method
//! on the KKT equations from them (the dual search of [`crate::constrained`]) removes the
//! multipliers' noise. The polished design is the pass's only if the SDP's own design
//! agrees with it to the SDP's accuracy ([`Check`]): within [`AGREEMENT`] (1e-6) in the
//! Lagrangian, the quantity the SDP optimizes, and in the objective, and within
//! [`NEIGHBOURHOOD`] (1e-3) in variances, gain and multipliers; otherwise the pass fails
//! (`SdpFailed`). The SDP thus
//! decides the design and the multipliers to its accuracy, independently of the dual
//! method, and the polish refines them below it; the two methods then agree to the
//! iteration's tolerance, and every pass of the `sdp` method checks the KKT point it returns
//! against an interior-point solution of the LMI form.
//!
//! ## Reference
//!
//! Boyd, El Ghaoui, Feron & Balakrishnan, *Linear Matrix Inequalities in System and
//! Control Theory*, SIAM 1994, sections 7.2 and 10.2 (state feedback with `Y = K P`, output
//! variance bounds); Goujon, Chen, Hu & Vandenberghe (Clarabel), 2024.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{NonnegativeConeT, PSDTriangleConeT},
};
use nalgebra::{DMatrix, DVector};
use ridelab_lapack as _;

/// Clarabel's tolerance on the duality gap (absolute and relative, of the scaled problem):
/// tighter than its default 1e-8. The optimum is flat in the gain (the objective is
/// stationary in K), so a gap of 1e-10 leaves the gain accurate only to about 1e-6 in the
/// covariance-weighted norm (up to 2e-5 where the optimum is flat), the objective and the
/// variances to about 1e-9; the polish of `evaluate.rs` removes that noise ([`Check`]).
pub const TOLERANCE: f64 = 1e-10;

/// Clarabel's tolerance on the primal and dual residuals: its residuals stall between 1e-10
/// and 1e-8 on some limit pairs at rho4 = 0, where a tolerance of 1e-10 ended one solve in
/// eight `AlmostSolved` (its reduced tolerances); at 1e-9 one in three hundred does on the
/// paper's spring, more on strongly hysteretic ones (gamma = 50 1/m). Either status is
/// accepted as the SDP's solution, whose accuracy [`Check`] then judges.
pub const FEASIBILITY: f64 = 1e-9;

/// Interior-point iteration limit (Clarabel's default; the scaled problem takes 15-20).
pub const MAX_ITERATIONS: u32 = 200;

/// A limit takes part in an infeasibility certificate when its weight in it is above this
/// share of the largest.
const CERTIFICATE_SHARE: f64 = 1e-6;

/// One constrained design problem on `r` states (reduced by the caller).
pub(crate) struct Problem<'a> {
    /// State matrix, `r x r`.
    pub f: &'a DMatrix<f64>,
    /// Input matrix, `r x 1`.
    pub g: &'a DMatrix<f64>,
    /// Noise intensity `D Q_w D'`, `r x r`.
    pub w: &'a DMatrix<f64>,
    /// `y1'' = acc . x + acc_u u`.
    pub acc: &'a DVector<f64>,
    pub acc_u: f64,
    /// `q = e_q . x`, `y2 - h = e_t . x`.
    pub e_q: &'a DVector<f64>,
    pub e_t: &'a DVector<f64>,
    pub rho1: f64,
    pub rho4: f64,
    /// RMS limits of stroke, tyre deflection and control force (`crate::constrained::LIMITED`).
    pub limits: [Option<f64>; 3],
    /// The covariance of a stabilizing design (`r x r`, positive definite), its Riccati
    /// solution (cost to go, positive semi-definite), and its `E[y1''^2]` and `E[u^2]`:
    /// the scales.
    pub reference: &'a DMatrix<f64>,
    pub reference_riccati: &'a DMatrix<f64>,
    pub reference_j1: f64,
    pub reference_j4: f64,
}

/// The solution of a [`Problem`].
#[derive(Debug)]
pub(crate) struct Solution {
    /// `u = -gain . x`, `1 x r`.
    pub gain: DMatrix<f64>,
    /// The multipliers of the three limits in the units of the weights (`rho2`, `rho3`,
    /// `rho_u`); zero for a limit not set or not active.
    pub multipliers: [f64; 3],
    /// The largest of Clarabel's relative gap and primal and dual residuals.
    pub residual: f64,
}

/// Why a [`Problem`] has no solution.
#[derive(Debug)]
pub(crate) enum Failure {
    /// No controller meets the limits (the indices of [`Problem::limits`] the
    /// infeasibility certificate involves).
    Infeasible(Vec<usize>),
    /// The reference covariance is not positive definite.
    Reference,
    /// Clarabel ended without a solution or certificate.
    Solver(SolverStatus),
}

/// How far the SDP's own design (gain `K_sdp`, multipliers `l_sdp`) lies from the KKT
/// point it is polished to (`K*`, `l*`): relative distances, each accepted within its window
/// by [`Check::accept`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Check {
    /// The SDP design's suboptimality in the Lagrangian at `l*`, `(L(K_sdp, l*) - L(K*,
    /// l*)) / J0(K*)` with `L(K, l) = J0(K) + sum l_i (E_i(K) - limit_i^2)` and `J0 = rho1
    /// E[y1''^2] + rho4 E[u^2]`: `K*` minimizes `L(., l*)`, so this is the SDP's error in
    /// the quantity it optimizes (`L(K*, l*) = J0(K*)` by complementarity).
    pub lagrangian: f64,
    /// `|J0(K_sdp) / J0(K*) - 1|`.
    pub objective: f64,
    /// The largest `|E_i(K_sdp) / limit_i^2 - 1|` over the limits with a positive
    /// multiplier, and of `E_i(K_sdp) / limit_i^2 - 1` over the others.
    pub variances: f64,
    /// `sqrt(d P d') / sqrt(K* P K*')`, `d = K_sdp - K*`, `P` the covariance of `K*`.
    pub gain: f64,
    /// The largest `|l_sdp,i - l*_i| / max(l*_i, scale_i)`, the scale the objective over
    /// the limit squared.
    pub multipliers: f64,
}

/// The SDP's design must be optimal to this in the Lagrangian and agree with the KKT point
/// to this in the objective (relative to the objective): the SDP solves to a gap of
/// [`TOLERANCE`] in its scaled objective, and both are stationary in the gain's error.
pub const AGREEMENT: f64 = 1e-6;

/// ... and agree with the KKT point to this in its limited variances, its gain (the RMS
/// force difference over the RMS force) and its multipliers (over the larger of their
/// value and their scale). These are first order in the gain's error, which the SDP's gap
/// bounds only to about its square root, and less where the optimum is flat: along the
/// slow hysteretic direction, and in a limit whose multiplier is far below its scale. Over
/// 1700 passes (a grid of limit pairs at rho4 = 0 and 1e-6, and random limits, speeds,
/// springs and force limits) the largest distances were 2e-9 (Lagrangian), 3e-9
/// (objective), 3e-7 (variances), 5e-5 (gain) and 3e-5 (multipliers).
pub const NEIGHBOURHOOD: f64 = 1e-3;

/// One design's objective, limited variances and gain.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Design<'a> {
    pub objective: f64,
    pub variances: [f64; 3],
    pub gain: &'a [f64],
    pub multipliers: [f64; 3],
}

impl Check {
    /// The distances of the SDP's design `own` from the polished one `best` (of
    /// covariance `p`), with the `limits` and the multipliers' `scale`.
    pub fn of(
        own: &Design<'_>,
        best: &Design<'_>,
        p: &DMatrix<f64>,
        limits: [Option<f64>; 3],
        scale: [f64; 3],
    ) -> Self {
        let quad = |v: &[f64]| -> f64 {
            let mut s = 0.0;
            for i in 0..v.len() {
                for j in 0..v.len() {
                    s += v[i] * p[(i, j)] * v[j];
                }
            }
            s.max(0.0)
        };
        let d: Vec<f64> = own.gain.iter().zip(best.gain).map(|(a, b)| a - b).collect();
        let mut lagrangian = own.objective - best.objective;
        let mut variances = 0.0_f64;
        let mut multipliers = 0.0_f64;
        for i in 0..3 {
            let Some(limit) = limits[i] else { continue };
            let target = limit * limit;
            let l = best.multipliers[i];
            lagrangian += l * (own.variances[i] - target) - l * (best.variances[i] - target);
            let off = own.variances[i] / target - 1.0;
            variances = variances.max(if l > 0.0 { off.abs() } else { off });
            multipliers = multipliers.max((own.multipliers[i] - l).abs() / l.max(scale[i]));
        }
        Self {
            lagrangian: lagrangian / best.objective,
            objective: (own.objective / best.objective - 1.0).abs(),
            variances,
            gain: (quad(&d) / quad(best.gain)).sqrt(),
            multipliers,
        }
    }

    /// `Err` naming the first distance out of its window ([`AGREEMENT`] for the
    /// Lagrangian and the objective, [`NEIGHBOURHOOD`] for the rest); NaN fails.
    pub fn accept(&self) -> Result<(), String> {
        for (what, value, window) in [
            ("Lagrangian", self.lagrangian.abs(), AGREEMENT),
            ("objective", self.objective, AGREEMENT),
            ("limited variances", self.variances, NEIGHBOURHOOD),
            ("gain", self.gain, NEIGHBOURHOOD),
            ("multipliers", self.multipliers, NEIGHBOURHOOD),
        ] {
            if value.is_nan() || value > window {
                return Err(format!(
                    "its design's {what} differ by {value:e} (relative) from the KKT point \
                     near it, beyond the SDP's accuracy ({window:e})"
                ));
            }
        }
        Ok(())
    }
}

/// Position of entry `(i, j)`, `i <= j`, in the upper triangle by columns (Clarabel's
/// vectorization of a symmetric matrix, and the order of the variables of P).
fn tri(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

/// Appends Clarabel's `svec` of the symmetric `m` (upper triangle by columns, off-diagonal
/// entries times sqrt 2, so that `<X, Y> = svec X . svec Y`) times `factor`.
fn svec(m: &DMatrix<f64>, factor: f64, out: &mut Vec<f64>) {
    let n = m.nrows();
    for j in 0..n {
        for i in 0..=j {
            let s = if i == j {
                factor
            } else {
                factor * std::f64::consts::SQRT_2
            };
            out.push(s * 0.5 * (m[(i, j)] + m[(j, i)]));
        }
    }
}

/// Solves the constrained design `problem`.
pub(crate) fn solve(problem: &Problem<'_>) -> Result<Solution, Failure> {
    let r = problem.f.nrows();
    let (c, c_inv) = balancing(problem.reference, problem.reference_riccati)?;
    let u_s = problem.reference_j4.sqrt();
    let a_s = problem.reference_j1.sqrt();
    let j0 = problem.rho1 * problem.reference_j1 + problem.rho4 * problem.reference_j4;
    if !(u_s > 0.0 && a_s > 0.0 && j0 > 0.0 && u_s.is_finite() && a_s.is_finite()) {
        return Err(Failure::Reference);
    }
    // The scaled data: x = C xi, u = u_s v, y1'' = a_s a.
    let f = &c_inv * problem.f * &c;
    let g = &c_inv * problem.g * u_s;
    let w = &c_inv * problem.w * c_inv.transpose();
    let acc = (problem.acc.transpose() * &c) / a_s;
    let acc_u = problem.acc_u * u_s / a_s;
    let e_q = problem.e_q.transpose() * &c;
    let e_t = problem.e_t.transpose() * &c;

    // Variables: P (upper triangle by columns), Y (r), Z11, Z12, Z22.
    let np = r * (r + 1) / 2;
    let (iy, iz) = (np, np + r);
    let nx = np + r + 3;
    // The basis matrix of variable P_ij: ones at (i, j) and (j, i).
    let pairs: Vec<(usize, usize)> = (0..r).flat_map(|j| (0..=j).map(move |i| (i, j))).collect();
    let basis = |k: usize| -> DMatrix<f64> {
        let (i, j) = pairs[k];
        let mut e = DMatrix::zeros(r, r);
        e[(i, j)] = 1.0;
        e[(j, i)] = 1.0;
        e
    };

    // Columns of A, one per variable, in the row order: limits, Lyapunov, Schur block.
    let set: Vec<usize> = (0..3).filter(|&i| problem.limits[i].is_some()).collect();
    let lim2: Vec<f64> = set
        .iter()
        .map(|&i| problem.limits[i].map_or(1.0, |v| v * v))
        .collect();
    let nl = set.len();
    let nlyap = np;
    let nb = r + 2;
    let nschur = nb * (nb + 1) / 2;
    let m = nl + nlyap + nschur;
    let mut columns: Vec<Vec<f64>> = Vec::with_capacity(nx);
    for k in 0..nx {
        let mut col = Vec::with_capacity(m);
        // Limit rows: b - A x = 1 - (variance) / limit^2 >= 0.
        for (row, &i) in set.iter().enumerate() {
            let value = match i {
                0 | 1 if k < np => {
                    let e = if i == 0 { &e_q } else { &e_t };
                    (e * basis(k) * e.transpose())[(0, 0)]
                }
                2 if k == iz + 2 => u_s * u_s,
                _ => 0.0,
            };
            col.push(value / lim2[row]);
        }
        // Lyapunov rows: svec(-(F P + P F' - G Y - Y'G' + W)) = b - A x, b = -svec W.
        let d_lyap = if k < np {
            let e = basis(k);
            Some(&f * &e + &e * f.transpose())
        } else if k < iz {
            let mut ey = DMatrix::zeros(1, r);
            ey[(0, k - iy)] = 1.0;
            let gy = &g * ey;
            Some(-(&gy + gy.transpose()))
        } else {
            None
        };
        match d_lyap {
            Some(d) => svec(&d, 1.0, &mut col),
            None => col.extend(std::iter::repeat_n(0.0, nlyap)),
        }
        // Schur rows: svec([[Z, [c; Y]], [[c; Y]', P]]) = -A x, b = 0.
        let mut block = DMatrix::<f64>::zeros(nb, nb);
        if k < np {
            let e = basis(k);
            let ce = &acc * &e;
            for j in 0..r {
                block[(0, 2 + j)] = ce[(0, j)];
                block[(2 + j, 0)] = ce[(0, j)];
                for i in 0..r {
                    block[(2 + i, 2 + j)] = e[(i, j)];
                }
            }
        } else if k < iz {
            let j = k - iy;
            block[(0, 2 + j)] = -acc_u;
            block[(2 + j, 0)] = -acc_u;
            block[(1, 2 + j)] = 1.0;
            block[(2 + j, 1)] = 1.0;
        } else {
            let (i, j) = [(0, 0), (0, 1), (1, 1)][k - iz];
            block[(i, j)] = 1.0;
            block[(j, i)] = 1.0;
        }
        svec(&block, -1.0, &mut col);
        columns.push(col);
    }
    let mut b = vec![1.0; nl];
    svec(&w, -1.0, &mut b);
    b.extend(std::iter::repeat_n(0.0, nschur));
    let mut q = vec![0.0; nx];
    q[iz] = problem.rho1 * problem.reference_j1 / j0;
    q[iz + 2] = problem.rho4 * problem.reference_j4 / j0;

    let a = csc(&columns, m);
    let mut cones: Vec<SupportedConeT<f64>> = Vec::with_capacity(3);
    if nl > 0 {
        cones.push(NonnegativeConeT(nl));
    }
    cones.push(PSDTriangleConeT(r));
    cones.push(PSDTriangleConeT(nb));
    let settings = DefaultSettings {
        verbose: false,
        max_iter: MAX_ITERATIONS,
        tol_gap_abs: TOLERANCE,
        tol_gap_rel: TOLERANCE,
        tol_feas: FEASIBILITY,
        ..DefaultSettings::default()
    };
    let zero = CscMatrix::zeros((nx, nx));
    let mut solver = DefaultSolver::new(&zero, &q, &a, &b, &cones, settings)
        .map_err(|_| Failure::Solver(SolverStatus::NumericalError))?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            // The certificate's weights on the limit rows say which limits conflict.
            let largest = sol.z[..nl].iter().fold(0.0_f64, |a, &v| a.max(v));
            let which = set
                .iter()
                .zip(&sol.z[..nl])
                .filter(|&(_, &z)| z > CERTIFICATE_SHARE * largest)
                .map(|(&i, _)| i)
                .collect();
            return Err(Failure::Infeasible(which));
        }
        status => return Err(Failure::Solver(status)),
    }
    let x = &sol.x;
    let p = DMatrix::from_fn(r, r, |i, j| x[tri(i, j)]);
    let y = DMatrix::from_fn(1, r, |_, j| x[iy + j]);
    // K~ = Y P^-1, then K = u_s K~ C^-1.
    let p_chol = p
        .cholesky()
        .ok_or(Failure::Solver(SolverStatus::NumericalError))?;
    let k_scaled = p_chol.solve(&y.transpose()).transpose();
    let gain = (k_scaled * &c_inv) * u_s;
    if gain.iter().any(|v| !v.is_finite()) {
        return Err(Failure::Solver(SolverStatus::NumericalError));
    }
    // Multipliers: z (for the scaled objective and rows) times J0 / limit^2. A limit whose
    // slack exceeds its dual variable is not active (complementarity: one of the two is
    // at the level of the solver's tolerance).
    let mut multipliers = [0.0; 3];
    for (row, &i) in set.iter().enumerate() {
        let (z, s) = (sol.z[row], sol.s[row]);
        if z > s {
            multipliers[i] = z * j0 / lim2[row];
        }
    }
    let info = &solver.info;
    let residual = info.gap_rel.max(info.res_primal).max(info.res_dual);
    Ok(Solution {
        gain,
        multipliers,
        residual,
    })
}

/// The coordinates `x = C xi` of the scaled problem, and `C^-1`: with `P = L L'` (Cholesky)
/// and `L' S L = U diag(l) U'`, `C = L U D` with `D^2 = g diag(l)^-1/2` (g the geometric
/// mean of `l^1/2`), the reference's covariance and Riccati solution become the diagonal
/// `diag(l)^1/2 / g` and `g diag(l)^1/2` (balanced, as in balanced truncation). Both the
/// primal matrix (the covariance) and the dual one (the cost to go) of the Lyapunov
/// inequality are then as well conditioned as they can be together: the interior point
/// method's error in the gain along a direction grows with the inverse of either's
/// eigenvalue there. A cost to go that is not positive definite leaves `D = I`.
fn balancing(p: &DMatrix<f64>, s: &DMatrix<f64>) -> Result<(DMatrix<f64>, DMatrix<f64>), Failure> {
    let r = p.nrows();
    let l = p.clone().cholesky().ok_or(Failure::Reference)?.l();
    let l_inv = l.clone().try_inverse().ok_or(Failure::Reference)?;
    let sym = l.transpose() * s * &l;
    let sym = (&sym + sym.transpose()) * 0.5;
    let eig = sym.try_symmetric_eigen(f64::EPSILON, EIGEN_SWEEPS);
    let Some(eig) = eig.filter(|e| {
        let top = e.eigenvalues.max();
        e.eigenvalues
            .iter()
            .all(|&v| v.is_finite() && v > BALANCE_FLOOR * top)
    }) else {
        return Ok((l, l_inv));
    };
    let roots: Vec<f64> = eig.eigenvalues.iter().map(|v| v.sqrt()).collect();
    let g = (roots.iter().map(|v| v.ln()).sum::<f64>() / r as f64).exp();
    let d = DMatrix::from_fn(
        r,
        r,
        |i, j| if i == j { (g / roots[i]).sqrt() } else { 0.0 },
    );
    let d_inv = DMatrix::from_fn(
        r,
        r,
        |i, j| if i == j { (roots[i] / g).sqrt() } else { 0.0 },
    );
    let u = &eig.eigenvectors;
    Ok((&l * u * d, d_inv * u.transpose() * l_inv))
}

/// Sweeps of the symmetric eigen-decomposition of the balancing.
const EIGEN_SWEEPS: usize = 100;

/// Eigenvalues of the cost to go (in the covariance's coordinates) below this share of the
/// largest leave the problem unbalanced (scaled by the covariance alone).
const BALANCE_FLOOR: f64 = 1e-14;

/// Dense columns (each of length `m`) as Clarabel's compressed sparse columns, zeros left
/// out.
fn csc(columns: &[Vec<f64>], m: usize) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for col in columns {
        for (i, &v) in col.iter().enumerate() {
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, columns.len(), colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two designs on two states with `P = I`: the distances have their closed forms, and
    /// the first one out of its window is named.
    #[test]
    fn the_check_measures_the_sdps_design_against_the_kkt_point() {
        let p = DMatrix::identity(2, 2);
        let limits = [Some(1.0), Some(2.0), None];
        let best = Design {
            objective: 1.0,
            variances: [1.0, 3.0, 0.0],
            gain: &[3.0, 4.0],
            multipliers: [0.5, 0.0, 0.0],
        };
        let own = Design {
            objective: 1.0 + 1e-7,
            variances: [1.0 - 2e-7, 3.0, 0.0],
            gain: &[3.0, 4.0 + 5e-4],
            multipliers: [0.5 + 1e-4, 0.0, 0.0],
        };
        let check = Check::of(&own, &best, &p, limits, [1.0; 3]);
        // L(K_sdp, l*) - J0(K*) = 1e-7 + 0.5 (-2e-7).
        assert!(check.lagrangian.abs() < 1e-15, "{check:?}");
        assert!((check.objective - 1e-7).abs() < 1e-15);
        assert!((check.variances - 2e-7).abs() < 1e-15);
        assert!((check.gain - 1e-4).abs() < 1e-12);
        // Relative to the larger of the multiplier (0.5) and its scale (1).
        assert!((check.multipliers - 1e-4).abs() < 1e-12);
        assert_eq!(check.accept(), Ok(()));
        let off = Check {
            gain: 2.0 * NEIGHBOURHOOD,
            ..check
        };
        let reason = off.accept().unwrap_err();
        assert!(reason.contains("gain"), "{reason}");
        let nan = Check {
            lagrangian: f64::NAN,
            ..check
        };
        assert!(nan.accept().unwrap_err().contains("Lagrangian"));
    }
}
