//! The equivalent-linear state space of the quarter car (docs/model.md section 5) and its
//! performance index built from the general formula (section 6).
//!
//! State `x = [y1, y1', y2, y2', z, h]`; `x' = F x + G u + D W` with white noise `W` of
//! intensity `Q_w = 2 sigma^2 a V`.

use nalgebra::{DMatrix, DVector};

use crate::linearization::Equivalent;
use crate::params::Params;

/// Number of states.
pub const STATES: usize = 6;

/// Indices of the states, 0-based.
pub mod state {
    pub const Y1: usize = 0;
    pub const Y1_RATE: usize = 1;
    pub const Y2: usize = 2;
    pub const Y2_RATE: usize = 3;
    pub const Z: usize = 4;
    pub const H: usize = 5;
}

/// The matrices of one equivalent-linear design point.
#[derive(Debug, Clone, PartialEq)]
pub struct System {
    pub f: DMatrix<f64>,
    pub g: DMatrix<f64>,
    pub d: DMatrix<f64>,
    /// Noise intensity `2 sigma^2 a V`.
    pub q_w: f64,
    /// State weight `A` of the performance index.
    pub a: DMatrix<f64>,
    /// Cross weight `N` (6 x 1).
    pub n: DMatrix<f64>,
    /// Control weight `B = rho1 / M^2 + rho4` (1 x 1).
    pub b: DMatrix<f64>,
    /// Row 2 of F: `y1'' = f x + u / M`.
    pub f_row: DVector<f64>,
    /// `e_q`: suspension deflection `q = e_q x`.
    pub e_q: DVector<f64>,
    /// `e_t`: tyre deflection `y2 - h = e_t x`.
    pub e_t: DVector<f64>,
}

impl System {
    /// The state matrix F for the given coefficients (what a passive pass needs).
    pub fn dynamics(p: &Params, eq: &Equivalent) -> DMatrix<f64> {
        let mut f = DMatrix::<f64>::zeros(STATES, STATES);
        Self::write_dynamics(&mut f, p, eq);
        f
    }

    /// Writes the entries of [`Self::dynamics`] that are not structurally zero into `f`
    /// (6 x 6, its other entries zero).
    fn write_dynamics(f: &mut DMatrix<f64>, p: &Params, eq: &Equivalent) {
        let v = &p.vehicle;
        let (big_m, small_m) = (v.sprung_mass, v.unsprung_mass);
        let alpha = p.hysteresis.alpha;
        let ak = alpha * v.stiffness;
        let hk = (1.0 - alpha) * v.stiffness;
        let c2 = v.damping + eq.c_eq;
        f[(0, 1)] = 1.0;
        f[(1, 0)] = -ak / big_m;
        f[(1, 1)] = -c2 / big_m;
        f[(1, 2)] = ak / big_m;
        f[(1, 3)] = c2 / big_m;
        f[(1, 4)] = -hk / big_m;
        f[(2, 3)] = 1.0;
        f[(3, 0)] = ak / small_m;
        f[(3, 1)] = c2 / small_m;
        f[(3, 2)] = -(ak + v.tyre_stiffness) / small_m;
        f[(3, 3)] = -c2 / small_m;
        f[(3, 4)] = hk / small_m;
        f[(3, 5)] = v.tyre_stiffness / small_m;
        f[(4, 1)] = -eq.c_h;
        f[(4, 3)] = eq.c_h;
        f[(4, 4)] = -eq.k_h;
        f[(5, 5)] = -p.road.pole();
    }

    /// `D Q_w D'`, the noise intensity matrix of the state equation (its only non-zero
    /// entry is the road state's `Q_w = 2 sigma^2 a V`).
    pub fn noise_of(p: &Params) -> DMatrix<f64> {
        let mut w = DMatrix::<f64>::zeros(STATES, STATES);
        w[(state::H, state::H)] = p.road.intensity();
        w
    }

    /// Assembles F, G, D and the weights for the given coefficients.
    pub fn new(p: &Params, eq: &Equivalent) -> Self {
        let mut sys = Self {
            f: DMatrix::zeros(STATES, STATES),
            g: DMatrix::zeros(STATES, 1),
            d: DMatrix::zeros(STATES, 1),
            q_w: 0.0,
            a: DMatrix::zeros(STATES, STATES),
            n: DMatrix::zeros(STATES, 1),
            b: DMatrix::zeros(1, 1),
            f_row: DVector::zeros(STATES),
            e_q: DVector::from_row_slice(&[1.0, 0.0, -1.0, 0.0, 0.0, 0.0]),
            e_t: DVector::from_row_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, -1.0]),
        };
        sys.write(p, eq);
        sys
    }

    /// [`Self::new`] in the storage of `spare` (a system of earlier coefficients, as the
    /// passes of one evaluation make) where there is one: the same entries, without
    /// allocating.
    pub(crate) fn reassembled(spare: Option<Self>, p: &Params, eq: &Equivalent) -> Self {
        match spare {
            Some(mut sys) => {
                sys.write(p, eq);
                sys
            }
            None => Self::new(p, eq),
        }
    }

    /// Writes every entry that depends on the parameters or the coefficients.
    fn write(&mut self, p: &Params, eq: &Equivalent) {
        let big_m = p.vehicle.sprung_mass;
        let small_m = p.vehicle.unsprung_mass;
        Self::write_dynamics(&mut self.f, p, eq);
        self.g[(1, 0)] = 1.0 / big_m;
        self.g[(3, 0)] = -1.0 / small_m;
        self.d[(5, 0)] = 1.0;
        self.q_w = p.road.intensity();
        let f_row: [f64; STATES] = std::array::from_fn(|i| self.f[(1, i)]);
        self.f_row.as_mut_slice().copy_from_slice(&f_row);
        let e_q: [f64; STATES] = std::array::from_fn(|i| self.e_q[i]);
        let e_t: [f64; STATES] = std::array::from_fn(|i| self.e_t[i]);
        let w = &p.weights;
        // rho1 f'f + rho2 e_q'e_q + rho3 e_t'e_t, entry by entry (the same operations as the
        // matrix expression, without its temporaries), column by column. With a weight of
        // zero its term is left out, also where the product it would multiply has
        // overflowed (0 * inf is NaN); the common case keeps the branch-free form.
        let a = self.a.as_mut_slice();
        if w.rho1 == 0.0 || w.rho2 == 0.0 || w.rho3 == 0.0 {
            let weighted = |product: f64, weight: f64| {
                if weight == 0.0 {
                    0.0
                } else {
                    product * weight
                }
            };
            for (j, column) in a.chunks_exact_mut(STATES).enumerate() {
                for (i, x) in column.iter_mut().enumerate() {
                    *x = weighted(f_row[i] * f_row[j], w.rho1)
                        + weighted(e_q[i] * e_q[j], w.rho2)
                        + weighted(e_t[i] * e_t[j], w.rho3);
                }
            }
        } else {
            for (j, column) in a.chunks_exact_mut(STATES).enumerate() {
                for (i, x) in column.iter_mut().enumerate() {
                    *x = f_row[i] * f_row[j] * w.rho1
                        + e_q[i] * e_q[j] * w.rho2
                        + e_t[i] * e_t[j] * w.rho3;
                }
            }
        }
        // F is finite (the solvers refuse it otherwise before N is read): N needs no guard.
        for (x, fi) in self.n.iter_mut().zip(&f_row) {
            *x = fi * (w.rho1 / big_m);
        }
        self.b[(0, 0)] = w.rho1 / (big_m * big_m) + w.rho4;
    }

    /// `D Q_w D'`, the noise intensity matrix of the state equation.
    pub fn noise(&self) -> DMatrix<f64> {
        DMatrix::from_fn(STATES, STATES, |i, j| {
            self.d[(i, 0)] * self.d[(j, 0)] * self.q_w
        })
    }
}
