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
/// ## Reference
///
/// - D. G. Anderson, "Iterative procedures for nonlinear integral equations", J. ACM
///   12(4), 1965.
/// - H. F. Walker and P. Ni, "Anderson acceleration for fixed-point iterations", SIAM J.
///   Numer. Anal. 49(4), 2011.
pub(crate) struct Anderson {
    scale: [f64; 3],
    x: Vec<[f64; 3]>,
    f: Vec<[f64; 3]>,
}

impl Anderson {
    /// Residual differences kept (the problem has three unknowns).
    const DEPTH: usize = 3;

    pub(crate) fn new(start: &Equivalent) -> Self {
        let scale = [start.c_eq, start.c_h, start.k_h].map(|v| v.abs().max(SCALE_FLOOR));
        Self {
            scale,
            x: Vec::with_capacity(Self::DEPTH + 1),
            f: Vec::with_capacity(Self::DEPTH + 1),
        }
    }

    pub(crate) fn reset(&mut self) {
        self.x.clear();
        self.f.clear();
    }

    /// The accelerated next point, or `None` while there is no history (or the history
    /// is degenerate): then the plain relaxed step is the next point.
    pub(crate) fn next(&mut self, x: &Equivalent, g: &Equivalent, w: f64) -> Option<Equivalent> {
        let xv = [x.c_eq, x.c_h, x.k_h];
        let gv = [g.c_eq, g.c_h, g.k_h];
        let xs: [f64; 3] = std::array::from_fn(|i| xv[i] / self.scale[i]);
        let fs: [f64; 3] = std::array::from_fn(|i| (gv[i] - xv[i]) / self.scale[i]);
        if self.x.len() > Self::DEPTH {
            self.x.remove(0);
            self.f.remove(0);
        }
        self.x.push(xs);
        self.f.push(fs);
        let m = self.x.len() - 1;
        if m == 0 {
            return None;
        }
        // Fixed-size arrays (m <= DEPTH): nothing is allocated per pass.
        let differences = |v: &[[f64; 3]]| -> [[f64; 3]; Self::DEPTH] {
            std::array::from_fn(|j| {
                std::array::from_fn(|i| if j < m { v[j + 1][i] - v[j][i] } else { 0.0 })
            })
        };
        let df = differences(&self.f);
        let dx = differences(&self.x);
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
