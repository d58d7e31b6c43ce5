//! The hysteresis loop of the suspension spring: the force `alpha k q + (1 - alpha) k z`
//! against a prescribed periodic deflection `q(t) = q0 sin(w t)` (the paper's Fig. 2),
//! from the Bouc-Wen equation integrated in the deflection itself.
//!
//! Bouc-Wen is rate-independent, so along a monotone branch
//! `dz/dq = A - gamma sgn(q') z |z|^(n-1) - eta |z|^n`, integrated with RK4 in `q`
//! ([`advance`], also used to follow a measured deflection record).

use crate::params::{Hysteresis, Params};
use crate::ModelError;

/// The hysteretic displacement after the deflection moves monotonically by `dq` from a
/// state `z`: `dz/dq = A - gamma sgn(dq) z |z|^(n-1) - eta |z|^n` (docs/model.md section 2
/// divided by q'), integrated by RK4 in `substeps` equal steps of q.
pub fn advance(h: &Hysteresis, z: f64, dq: f64, substeps: usize) -> f64 {
    let slope = |z: f64, dir: f64| {
        let az = z.abs();
        h.amplitude - h.gamma * dir * z * az.powf(h.exponent - 1.0) - h.eta * az.powf(h.exponent)
    };
    let substeps = substeps.max(1);
    let dq = dq / substeps as f64;
    let dir = dq.signum();
    let mut z = z;
    for _ in 0..substeps {
        let k1 = slope(z, dir);
        let k2 = slope(z + 0.5 * dq * k1, dir);
        let k3 = slope(z + 0.5 * dq * k2, dir);
        let k4 = slope(z + dq * k3, dir);
        z += dq * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
    }
    z
}

/// One point of the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopPoint {
    /// Deflection q, m.
    pub deflection: f64,
    /// Hysteretic variable z, m.
    pub z: f64,
    /// Spring force alpha k q + (1 - alpha) k z, N.
    pub force: f64,
}

/// The steady loop for the amplitude `q0` (m), after `cycles - 1` settling cycles from
/// `z = 0`, sampled at `points` per cycle.
///
/// # Errors
///
/// `InvalidParameter` for a non-positive amplitude, fewer than 8 points or no cycle.
pub fn hysteresis_loop(
    p: &Params,
    q0: f64,
    cycles: usize,
    points: usize,
) -> Result<Vec<LoopPoint>, ModelError> {
    if !(q0 > 0.0 && q0.is_finite()) {
        return Err(ModelError::InvalidParameter {
            key: "loop.amplitude",
            value: q0,
            expected: "a deflection amplitude > 0 m",
        });
    }
    if points < 8 || cycles == 0 {
        return Err(ModelError::InvalidParameter {
            key: "loop.points",
            value: points as f64,
            expected: "at least 8 points per cycle and one cycle",
        });
    }
    let h = &p.hysteresis;
    let k = p.vehicle.stiffness;
    // Substeps per sample keep RK4 accurate even where the loop turns sharply.
    let sub = 16;
    // Sample the turning points (phase pi/2 and 3 pi/2) exactly.
    let points = points.div_ceil(4) * 4;
    let mut z = 0.0;
    let mut q_prev = 0.0;
    let mut out = Vec::with_capacity(points + 1);
    for cycle in 0..cycles {
        for i in 1..=points {
            let phase = 2.0 * std::f64::consts::PI * i as f64 / points as f64;
            let q = q0 * phase.sin();
            z = advance(h, z, q - q_prev, sub);
            q_prev = q;
            if cycle + 1 == cycles {
                out.push(LoopPoint {
                    deflection: q,
                    z,
                    force: h.alpha * k * q + (1.0 - h.alpha) * k * z,
                });
            }
        }
    }
    Ok(out)
}
