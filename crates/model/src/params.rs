//! Validated parameters of the quarter car, the Bouc-Wen spring, the road and the weights,
//! with the paper's values as defaults (MODEL.md section 1), addressed by the same dotted
//! keys the study files and `ridelab eval --set` use.

use crate::ModelError;

/// The two masses, the linear and quadratic suspension elements and the tyre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// M, kg.
    pub sprung_mass: f64,
    /// m, kg.
    pub unsprung_mass: f64,
    /// k, N/m: the suspension spring, shared between the elastic and hysteretic parts.
    pub stiffness: f64,
    /// c, N s/m.
    pub damping: f64,
    /// c1, N s^2/m^2: the quadratic damper `c1 |q'| q'`.
    pub quadratic_damping: f64,
    /// kt, N/m.
    pub tyre_stiffness: f64,
}

/// The Bouc-Wen hysteretic spring `z' = A q' - gamma |q'| z |z|^(n-1) - eta q' |z|^n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hysteresis {
    /// Share of k that is elastic (1 = no hysteresis).
    pub alpha: f64,
    /// 1/m^n.
    pub gamma: f64,
    /// 1/m^n.
    pub eta: f64,
    /// Amplitude A (dimensionless).
    pub amplitude: f64,
    /// Smoothness n >= 1.
    pub exponent: f64,
}

/// White noise through the first-order filter `h' + a V h = W`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Road {
    /// a, 1/m.
    pub roughness: f64,
    /// sigma^2, m^2.
    pub variance: f64,
    /// V, m/s.
    pub velocity: f64,
}

/// The weights of `J = rho1 E[y1''^2] + rho2 E[q^2] + rho3 E[(y2-h)^2] + rho4 E[u^2]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    pub rho1: f64,
    pub rho2: f64,
    pub rho3: f64,
    pub rho4: f64,
}

/// Everything that defines one design point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    pub vehicle: Vehicle,
    pub hysteresis: Hysteresis,
    pub road: Road,
    pub weights: Weights,
}

impl Default for Params {
    /// The paper's values (Narayanan & Senthil 1998), at V = 20 m/s.
    fn default() -> Self {
        Self {
            vehicle: Vehicle {
                sprung_mass: 1000.0,
                unsprung_mass: 100.0,
                stiffness: 36e3,
                damping: 1398.0,
                quadratic_damping: 1000.0,
                tyre_stiffness: 360e3,
            },
            hysteresis: Hysteresis {
                alpha: 0.2,
                gamma: 0.5,
                eta: 0.5,
                amplitude: 1.5,
                exponent: 1.0,
            },
            road: Road {
                roughness: 0.15,
                variance: 9.0e-6,
                velocity: 20.0,
            },
            weights: Weights {
                rho1: 1.0,
                rho2: 1e3,
                rho3: 1e4,
                rho4: 1e-6,
            },
        }
    }
}

/// Passive suspension (`u = 0`) or optimal full-state feedback (`u = -K x`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Control {
    Passive,
    Active,
}

/// The full non-linear suspension, or its linear baseline (alpha = 1, c1 = 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ModelKind {
    Linear,
    Nonlinear,
}

impl Control {
    pub fn name(self) -> &'static str {
        match self {
            Self::Passive => "passive",
            Self::Active => "active",
        }
    }
}

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Nonlinear => "nonlinear",
        }
    }
}

/// What a key admits: its check and the words of the error that names it.
struct KeySpec {
    key: &'static str,
    expected: &'static str,
    ok: fn(f64) -> bool,
}

fn positive(v: f64) -> bool {
    v > 0.0
}
fn non_negative(v: f64) -> bool {
    v >= 0.0
}

/// Every parameter key, in the order of MODEL.md section 1.
pub const KEYS: [&str; 18] = [
    "vehicle.sprung_mass",
    "vehicle.unsprung_mass",
    "vehicle.stiffness",
    "vehicle.damping",
    "vehicle.quadratic_damping",
    "vehicle.tyre_stiffness",
    "hysteresis.alpha",
    "hysteresis.gamma",
    "hysteresis.eta",
    "hysteresis.A",
    "hysteresis.n",
    "road.roughness",
    "road.variance",
    "road.velocity",
    "weights.rho1",
    "weights.rho2",
    "weights.rho3",
    "weights.rho4",
];

const SPECS: [KeySpec; 18] = [
    KeySpec {
        key: "vehicle.sprung_mass",
        expected: "a mass > 0 kg",
        ok: positive,
    },
    KeySpec {
        key: "vehicle.unsprung_mass",
        expected: "a mass > 0 kg",
        ok: positive,
    },
    KeySpec {
        key: "vehicle.stiffness",
        expected: "a stiffness > 0 N/m",
        ok: positive,
    },
    KeySpec {
        key: "vehicle.damping",
        expected: "a damping >= 0 N s/m",
        ok: non_negative,
    },
    KeySpec {
        key: "vehicle.quadratic_damping",
        expected: "a quadratic damping >= 0 N s^2/m^2",
        ok: non_negative,
    },
    KeySpec {
        key: "vehicle.tyre_stiffness",
        expected: "a stiffness > 0 N/m",
        ok: positive,
    },
    KeySpec {
        key: "hysteresis.alpha",
        expected: "a share in [0, 1]",
        ok: |v| (0.0..=1.0).contains(&v),
    },
    KeySpec {
        key: "hysteresis.gamma",
        expected: "a value >= 0 1/m^n",
        ok: non_negative,
    },
    KeySpec {
        key: "hysteresis.eta",
        expected: "a value >= 0 1/m^n",
        ok: non_negative,
    },
    KeySpec {
        key: "hysteresis.A",
        expected: "an amplitude > 0",
        ok: positive,
    },
    KeySpec {
        key: "hysteresis.n",
        expected: "an exponent >= 1",
        ok: |v| v >= 1.0,
    },
    KeySpec {
        key: "road.roughness",
        expected: "a roughness > 0 1/m",
        ok: positive,
    },
    KeySpec {
        key: "road.variance",
        expected: "a variance > 0 m^2",
        ok: positive,
    },
    KeySpec {
        key: "road.velocity",
        expected: "a speed > 0 m/s",
        ok: positive,
    },
    KeySpec {
        key: "weights.rho1",
        expected: "a weight >= 0",
        ok: non_negative,
    },
    KeySpec {
        key: "weights.rho2",
        expected: "a weight >= 0",
        ok: non_negative,
    },
    KeySpec {
        key: "weights.rho3",
        expected: "a weight >= 0",
        ok: non_negative,
    },
    KeySpec {
        key: "weights.rho4",
        expected: "a weight >= 0",
        ok: non_negative,
    },
];

impl Params {
    /// Sets one parameter by its key, checking its range.
    ///
    /// # Errors
    ///
    /// `UnknownKey` for a key not in [`KEYS`]; `InvalidParameter` for a value out of range
    /// or not finite.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ModelError> {
        let spec = SPECS
            .iter()
            .find(|s| s.key == key)
            .ok_or_else(|| ModelError::UnknownKey {
                key: key.to_string(),
            })?;
        if !value.is_finite() || !(spec.ok)(value) {
            return Err(ModelError::InvalidParameter {
                key: spec.key,
                value,
                expected: spec.expected,
            });
        }
        if let Some(slot) = self.slot(spec.key) {
            *slot = value;
        }
        Ok(())
    }

    /// The value of a parameter by its key.
    ///
    /// # Errors
    ///
    /// `UnknownKey` for a key not in [`KEYS`].
    pub fn get(&self, key: &str) -> Result<f64, ModelError> {
        let mut copy = *self;
        copy.slot(key)
            .map(|v| *v)
            .ok_or_else(|| ModelError::UnknownKey {
                key: key.to_string(),
            })
    }

    fn slot(&mut self, key: &str) -> Option<&mut f64> {
        Some(match key {
            "vehicle.sprung_mass" => &mut self.vehicle.sprung_mass,
            "vehicle.unsprung_mass" => &mut self.vehicle.unsprung_mass,
            "vehicle.stiffness" => &mut self.vehicle.stiffness,
            "vehicle.damping" => &mut self.vehicle.damping,
            "vehicle.quadratic_damping" => &mut self.vehicle.quadratic_damping,
            "vehicle.tyre_stiffness" => &mut self.vehicle.tyre_stiffness,
            "hysteresis.alpha" => &mut self.hysteresis.alpha,
            "hysteresis.gamma" => &mut self.hysteresis.gamma,
            "hysteresis.eta" => &mut self.hysteresis.eta,
            "hysteresis.A" => &mut self.hysteresis.amplitude,
            "hysteresis.n" => &mut self.hysteresis.exponent,
            "road.roughness" => &mut self.road.roughness,
            "road.variance" => &mut self.road.variance,
            "road.velocity" => &mut self.road.velocity,
            "weights.rho1" => &mut self.weights.rho1,
            "weights.rho2" => &mut self.weights.rho2,
            "weights.rho3" => &mut self.weights.rho3,
            "weights.rho4" => &mut self.weights.rho4,
            _ => return None,
        })
    }

    /// Checks every field (for parameters built as structs rather than through `set`) and
    /// what the control needs: `rho1 / M^2 + rho4 > 0` for active control.
    ///
    /// # Errors
    ///
    /// `InvalidParameter` naming the first offending key.
    pub fn validate(&self, control: Control) -> Result<(), ModelError> {
        for spec in &SPECS {
            let value = self.get(spec.key)?;
            if !value.is_finite() || !(spec.ok)(value) {
                return Err(ModelError::InvalidParameter {
                    key: spec.key,
                    value,
                    expected: spec.expected,
                });
            }
        }
        if control == Control::Active {
            let m = self.vehicle.sprung_mass;
            let b = self.weights.rho1 / (m * m) + self.weights.rho4;
            if b <= 0.0 {
                return Err(ModelError::InvalidParameter {
                    key: "weights.rho4",
                    value: self.weights.rho4,
                    expected: "rho1 / M^2 + rho4 > 0 for active control (a control weight)",
                });
            }
        }
        Ok(())
    }

    /// The linear baseline of these parameters: alpha = 1 and c1 = 0.
    pub fn linear(&self) -> Self {
        let mut p = *self;
        p.hysteresis.alpha = 1.0;
        p.vehicle.quadratic_damping = 0.0;
        p
    }
}
