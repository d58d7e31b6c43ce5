//! Anderson acceleration of the equivalent-linearization fixed point in its three
//! coefficients (c_eq, c_h, k_h).

use crate::linearization::Equivalent;

/// The smallest magnitude a coefficient's scale takes (a coefficient that starts at zero
/// is scaled by this rather than divided by zero).
const SCALE_FLOOR: f64 = 1e-300;

/// A residual difference whose part outside the span of the newer ones is below this
/// fraction of its norm is dropped from the least-squares problem (it would make it
/// ill-conditioned without adding a direction).
const DEPENDENT: f64 = 1e-8;

/// Anderson acceleration (type II, depth [`Anderson::DEPTH`]) of the fixed point
/// `x = g(x)` in the three coefficients, each scaled by its starting magnitude: the next
/// point is `x + w f - (dX + w dF) c` with `f = g(x) - x` and `c` the least-squares
/// coefficients of `f` in the differences `dF` of the last residuals. The iteration's
/// linear rate (about 0.04 per pass at the paper's values) becomes superlinear; the
/// fixed point and the stopping test (`|g(x) - x|` relative) are unchanged.
///
/// An iteration continued from a neighbouring design's fixed point along a sweep may be
/// [seeded](Anderson::seed) with that iteration's last differences ([`Secants`]): its
/// first step, otherwise the plain one, is then a multisecant quasi-Newton step on the
/// neighbour's estimate of `g - I`, which changes little from one design to the next. The
/// neighbour's differences serve that first step only: from the second on, the history is
/// this iteration's own. On the throughput study this takes 2.5 passes a point instead of
/// 2.8. The neighbour's secants are stale by one design step, but a better first step buys
/// little: replacing it by a Newton step on this point's own finite-difference Jacobian
/// (an oracle, its passes not counted) took 2.38 passes a point instead of 2.48 on a
/// 4000-point cut of that study. What leaves 40% of its points at three passes is the
/// prediction's error (1e-7 to 1e-5), which one Newton step does not bring below 1e-10.
///
/// ## Reference
///
/// - D. G. Anderson, "Iterative procedures for nonlinear integral equations", J. ACM
///   12(4), 1965.
/// - H. F. Walker and P. Ni, "Anderson acceleration for fixed-point iterations", SIAM J.
///   Numer. Anal. 49(4), 2011.
pub(crate) struct Anderson {
    scale: [f64; 3],
    /// The last point and its residual `g(x) - x` (scaled).
    last: Option<([f64; 3], [f64; 3])>,
    /// Differences `(dX, dF)` of consecutive points and residuals (scaled), the oldest
    /// first: at most `DEPTH`, this iteration's and those it was seeded with.
    pairs: Vec<([f64; 3], [f64; 3])>,
    /// How many of the oldest pairs are a neighbour's (seeded).
    seeded: usize,
}

/// Differences of consecutive points and residuals of an iteration, unscaled (at most
/// [`Anderson::DEPTH`], the oldest first): secants of `g - I` that a neighbouring design's
/// iteration starts from (continuation along a sweep), where `g` differs little.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Secants {
    pairs: [([f64; 3], [f64; 3]); Anderson::DEPTH],
    len: usize,
}

impl Anderson {
    /// Residual differences kept (the problem has three unknowns).
    const DEPTH: usize = 3;

    pub(crate) fn new(start: &Equivalent) -> Self {
        let scale = [start.c_eq, start.c_h, start.k_h].map(|v| v.abs().max(SCALE_FLOOR));
        Self {
            scale,
            last: None,
            pairs: Vec::with_capacity(Self::DEPTH + 1),
            seeded: 0,
        }
    }

    /// Starts the history with a neighbouring iteration's secants: the first step is then
    /// accelerated too (a quasi-Newton step on the neighbour's estimate of `g - I`).
    pub(crate) fn seed(&mut self, secants: &Secants) {
        self.pairs.clear();
        for (dx, df) in &secants.pairs[..secants.len] {
            let scaled =
                |v: &[f64; 3]| -> [f64; 3] { std::array::from_fn(|i| v[i] / self.scale[i]) };
            let pair = (scaled(dx), scaled(df));
            if pair.0.iter().chain(&pair.1).all(|v| v.is_finite()) {
                self.pairs.push(pair);
            }
        }
        self.seeded = self.pairs.len();
    }

    /// This iteration's secants after its last residual `g(x) - x` at `x` (which no step
    /// follows), for a neighbour to start from: its own and, while it has fewer than
    /// `DEPTH`, the newest of those it was seeded with (passing them on measured better
    /// than its own alone: 2.48 against 2.50 passes a point on the throughput study's
    /// first 4000 points).
    pub(crate) fn secants(&mut self, x: &Equivalent, g: &Equivalent) -> Secants {
        self.record(x, g);
        let mut out = Secants::default();
        for (slot, (dx, df)) in out.pairs.iter_mut().zip(&self.pairs) {
            let unscaled =
                |v: &[f64; 3]| -> [f64; 3] { std::array::from_fn(|i| v[i] * self.scale[i]) };
            *slot = (unscaled(dx), unscaled(df));
        }
        out.len = self.pairs.len();
        out
    }

    pub(crate) fn reset(&mut self) {
        self.last = None;
        self.pairs.clear();
        self.seeded = 0;
    }

    /// Takes the residual at `x` into the history; returns it and `x`, scaled.
    fn record(&mut self, x: &Equivalent, g: &Equivalent) -> ([f64; 3], [f64; 3]) {
        let xv = [x.c_eq, x.c_h, x.k_h];
        let gv = [g.c_eq, g.c_h, g.k_h];
        let xs: [f64; 3] = std::array::from_fn(|i| xv[i] / self.scale[i]);
        let fs: [f64; 3] = std::array::from_fn(|i| (gv[i] - xv[i]) / self.scale[i]);
        if let Some((lx, lf)) = self.last {
            if self.pairs.len() == Self::DEPTH {
                self.pairs.remove(0);
                self.seeded = self.seeded.saturating_sub(1);
            }
            self.pairs.push((
                std::array::from_fn(|i| xs[i] - lx[i]),
                std::array::from_fn(|i| fs[i] - lf[i]),
            ));
        }
        self.last = Some((xs, fs));
        (xs, fs)
    }

    /// The accelerated next point, or `None` while there is no history (or the history
    /// is degenerate): then the plain relaxed step is the next point.
    pub(crate) fn next(&mut self, x: &Equivalent, g: &Equivalent, w: f64) -> Option<Equivalent> {
        let (xs, fs) = self.record(x, g);
        if self.seeded > 0 && self.pairs.len() > self.seeded {
            // A neighbour's secants serve the first step only.
            self.pairs.drain(..self.seeded);
            self.seeded = 0;
        }
        let m = self.pairs.len();
        if m == 0 {
            return None;
        }
        // Fixed-size arrays (m <= DEPTH): nothing is allocated per pass.
        let df: [[f64; 3]; Self::DEPTH] =
            std::array::from_fn(|j| if j < m { self.pairs[j].1 } else { [0.0; 3] });
        let dx: [[f64; 3]; Self::DEPTH] =
            std::array::from_fn(|j| if j < m { self.pairs[j].0 } else { [0.0; 3] });
        // min |f - dF c| by modified Gram-Schmidt on the columns of dF, newest first; a
        // column (nearly) in the span of the newer ones is dropped.
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let mut q = [[0.0_f64; 3]; Self::DEPTH];
        let mut r = [[0.0_f64; 3]; 3];
        let mut kept = [0usize; Self::DEPTH];
        let mut kk = 0;
        for j in (0..m).rev() {
            let mut v = df[j];
            let norm0 = dot(&v, &v).sqrt();
            let mut coeffs = [0.0; 3];
            for (k, qk) in q[..kk].iter().enumerate() {
                let h = dot(qk, &v);
                coeffs[k] = h;
                for i in 0..3 {
                    v[i] -= h * qk[i];
                }
            }
            let norm = dot(&v, &v).sqrt();
            if norm0 == 0.0 || norm <= DEPENDENT * norm0 {
                continue;
            }
            let col = kk;
            for (k, c) in coeffs.iter().enumerate().take(col) {
                r[k][col] = *c;
            }
            r[col][col] = norm;
            q[col] = v.map(|x| x / norm);
            kept[col] = j;
            kk += 1;
        }
        if kk == 0 {
            return None;
        }
        let mut c_kept = [0.0; 3];
        for row in (0..kk).rev() {
            let mut v = dot(&q[row], &fs);
            for col in (row + 1)..kk {
                v -= r[row][col] * c_kept[col];
            }
            c_kept[row] = v / r[row][row];
        }
        let mut c = [0.0; Self::DEPTH];
        for (k, &j) in kept[..kk].iter().enumerate() {
            c[j] = c_kept[k];
        }
        let mut next = [0.0; 3];
        for i in 0..3 {
            let mut v = xs[i] + w * fs[i];
            for j in 0..m {
                v -= (dx[j][i] + w * df[j][i]) * c[j];
            }
            next[i] = v * self.scale[i];
        }
        if !next.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Equivalent {
            c_eq: next[0],
            c_h: next[1],
            k_h: next[2],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `g(x) = J x + b`, a contraction with the rate of the equivalent linearization.
    fn affine(j: &[[f64; 3]; 3], b: [f64; 3]) -> impl Fn(&Equivalent) -> Equivalent + '_ {
        move |x| {
            let v = [x.c_eq, x.c_h, x.k_h];
            let g: [f64; 3] =
                std::array::from_fn(|i| b[i] + (0..3).map(|k| j[i][k] * v[k]).sum::<f64>());
            Equivalent {
                c_eq: g[0],
                c_h: g[1],
                k_h: g[2],
            }
        }
    }

    fn distance(x: &Equivalent, y: [f64; 3]) -> f64 {
        let v = [x.c_eq, x.c_h, x.k_h];
        (0..3)
            .map(|i| ((v[i] - y[i]) / y[i]).abs())
            .fold(0.0, f64::max)
    }

    /// The fixed point of `x = J x + b`.
    fn fixed(j: &[[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
        let mut x = [0.0; 3];
        for _ in 0..200 {
            x = std::array::from_fn(|i| b[i] + (0..3).map(|k| j[i][k] * x[k]).sum::<f64>());
        }
        x
    }

    /// A neighbour's secants make the first step a quasi-Newton step: on an affine map
    /// whose Jacobian the neighbour's iteration explored, it lands on the new fixed point
    /// (to rounding), where the unseeded first step (the plain one) only contracts by the
    /// map's rate; a map whose Jacobian moved lands within the Jacobian's change.
    #[test]
    fn a_neighbours_secants_accelerate_the_first_step() {
        let j = [
            [0.02, -0.01, 0.005],
            [0.003, 0.015, -0.002],
            [-0.004, 0.006, 0.03],
        ];
        let (b_old, b_new) = ([100.0, -1.5, 0.02], [101.0, -1.49, 0.0201]);
        // The neighbour: three accelerated passes from a start off its fixed point.
        let g_old = affine(&j, b_old);
        let mut x = Equivalent {
            c_eq: 90.0,
            c_h: -1.6,
            k_h: 0.03,
        };
        let mut neighbour = Anderson::new(&x);
        for _ in 0..3 {
            let g = g_old(&x);
            x = neighbour.next(&x, &g, 1.0).unwrap_or(g);
        }
        let secants = neighbour.secants(&x, &g_old(&x));
        assert_eq!(secants.len, 3);
        // This design: from the neighbour's fixed point, one step.
        let target = fixed(&j, b_new);
        let g_new = affine(&j, b_new);
        let start = x;
        let mut unseeded = Anderson::new(&start);
        assert!(unseeded.next(&start, &g_new(&start), 1.0).is_none());
        let plain = distance(&g_new(&start), target);
        let mut seeded = Anderson::new(&start);
        seeded.seed(&secants);
        let step = seeded
            .next(&start, &g_new(&start), 1.0)
            .expect("a seeded step");
        assert!(distance(&start, target) > 1e-3 && plain > 1e-5);
        assert!(
            distance(&step, target) < 1e-12,
            "{}",
            distance(&step, target)
        );
        // A Jacobian 10% off: the step's error is about that fraction of the plain one's.
        let moved = j.map(|row| row.map(|v| 1.1 * v));
        let target = fixed(&moved, b_new);
        let g_moved = affine(&moved, b_new);
        let mut seeded = Anderson::new(&start);
        seeded.seed(&secants);
        let step = seeded
            .next(&start, &g_moved(&start), 1.0)
            .expect("a seeded step");
        assert!(distance(&step, target) < 0.2 * distance(&g_moved(&start), target));
        // After a reset the neighbour's secants are gone: the plain step again.
        seeded.reset();
        assert!(seeded.next(&start, &g_moved(&start), 1.0).is_none());
    }
}
