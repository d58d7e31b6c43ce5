//! Validated parameters of the quarter car, the Bouc-Wen spring, the road and the weights,
//! addressed by the dotted keys the study files and `ridelab eval --set` use.
//!
//! [`PARAMETERS`] defines each key once: its unit, default (the paper's value, docs/model.md
//! section 1), valid range, description and the field of [`Params`] it sets. The key list
//! [`KEYS`], the defaults, the range checks, get and set by key, the study files' `[base]`
//! tables, the figure labels, `ridelab keys` and the key table of docs/model.md (checked by
//! a test) all derive from it.

use std::fmt;
use std::sync::OnceLock;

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
    /// Which acceleration rho1 weights: the raw `y1''` (the paper's index) or its ISO
    /// 2631-1 Wk-weighted value `a_w` (frequency-shaped optimal control, docs/model.md
    /// section 7). Not a number, so not in [`PARAMETERS`]: study files write it
    /// `comfort = "iso2631"` in `[base.weights]`, `ridelab eval` takes `--comfort`.
    pub comfort: Comfort,
}

/// The comfort measure of the performance index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub enum Comfort {
    /// `rho1 E[y1''^2]`: the unweighted sprung-mass acceleration.
    #[default]
    Raw,
    /// `rho1 E[a_w^2]`: the acceleration weighted by ISO 2631-1 Wk; the controller runs the
    /// filter itself and its gain acts on the vehicle, road and filter states.
    Iso2631,
}

impl Comfort {
    /// `"raw"` or `"iso2631"`, as the study files and the command line spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Raw => "raw",
            Self::Iso2631 => "iso2631",
        }
    }

    /// The inverse of [`Comfort::name`].
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "raw" => Some(Self::Raw),
            "iso2631" => Some(Self::Iso2631),
            _ => None,
        }
    }
}

/// Everything that defines one design point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    pub vehicle: Vehicle,
    pub hysteresis: Hysteresis,
    pub road: Road,
    pub weights: Weights,
}

impl Params {
    /// Every field NaN: the start of [`Params::default`], which sets each field from
    /// [`PARAMETERS`] (a test checks that none stays NaN).
    const UNSET: Self = Self {
        vehicle: Vehicle {
            sprung_mass: f64::NAN,
            unsprung_mass: f64::NAN,
            stiffness: f64::NAN,
            damping: f64::NAN,
            quadratic_damping: f64::NAN,
            tyre_stiffness: f64::NAN,
        },
        hysteresis: Hysteresis {
            alpha: f64::NAN,
            gamma: f64::NAN,
            eta: f64::NAN,
            amplitude: f64::NAN,
            exponent: f64::NAN,
        },
        road: Road {
            roughness: f64::NAN,
            variance: f64::NAN,
            velocity: f64::NAN,
        },
        weights: Weights {
            rho1: f64::NAN,
            rho2: f64::NAN,
            rho3: f64::NAN,
            rho4: f64::NAN,
            comfort: Comfort::Raw,
        },
    };
}

impl Default for Params {
    /// The paper's values (Narayanan & Senthil 1998), at V = 20 m/s: the defaults of
    /// [`PARAMETERS`].
    fn default() -> Self {
        let mut params = Self::UNSET;
        for parameter in &PARAMETERS {
            *(parameter.field)(&mut params) = parameter.default;
        }
        params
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

/// The values a parameter admits. Only finite values are admitted, whatever the range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ValidRange {
    /// Greater than the bound.
    Above(f64),
    /// Greater than or equal to the bound.
    AtLeast(f64),
    /// Between the bounds, both included.
    Between(f64, f64),
}

impl ValidRange {
    /// Whether `value` is finite and in the range.
    pub fn contains(self, value: f64) -> bool {
        value.is_finite()
            && match self {
                Self::Above(bound) => value > bound,
                Self::AtLeast(bound) => value >= bound,
                Self::Between(low, high) => (low..=high).contains(&value),
            }
    }
}

impl fmt::Display for ValidRange {
    /// `> 0`, `>= 1`, `[0, 1]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Above(bound) => write!(f, "> {bound}"),
            Self::AtLeast(bound) => write!(f, ">= {bound}"),
            Self::Between(low, high) => write!(f, "[{low}, {high}]"),
        }
    }
}

/// One parameter key and everything known about it. Only [`PARAMETERS`] has them.
#[derive(Debug, Clone, Copy)]
pub struct Parameter {
    /// The dotted key of study files and `--set`, e.g. `vehicle.sprung_mass`.
    pub key: &'static str,
    /// The SI unit in ASCII (`N s^2/m^2`, `1/m^n`); `-` for a dimensionless number.
    pub unit: &'static str,
    /// The value of [`Params::default`]: the paper's, with V = 20 m/s.
    pub default: f64,
    /// The values the key admits.
    pub range: ValidRange,
    /// What a value is, the start of a range error's "expected ..." (`a mass`).
    pub noun: &'static str,
    /// A short name with the paper's symbol, for figure axes (`Sprung mass M`).
    pub label: &'static str,
    /// One line: what the parameter is.
    pub description: &'static str,
    /// The field of [`Params`] the key addresses.
    field: fn(&mut Params) -> &mut f64,
}

/// The values of every parameter of `params`, in [`PARAMETERS`]' order (one copy of
/// `params`, not one per key as [`Parameter::get`]).
pub fn values(params: &Params) -> [f64; PARAMETERS.len()] {
    let mut copy = *params;
    PARAMETERS.map(|k| *(k.field)(&mut copy))
}

impl Parameter {
    /// The value of this parameter in `params`.
    pub fn get(&self, params: &Params) -> f64 {
        let mut copy = *params;
        *(self.field)(&mut copy)
    }

    /// What a range error says is expected: the noun, the range and the unit, e.g.
    /// `a mass > 0 kg`, `a share in [0, 1]`.
    pub fn expected(&self) -> &'static str {
        // Errors carry `&'static str`, so the texts are built once, in table order.
        static TEXTS: OnceLock<Vec<String>> = OnceLock::new();
        let texts = TEXTS.get_or_init(|| {
            PARAMETERS
                .iter()
                .map(|p| {
                    let range = match p.range {
                        ValidRange::Between(..) => format!("in {}", p.range),
                        _ => p.range.to_string(),
                    };
                    match p.unit {
                        "-" => format!("{} {range}", p.noun),
                        unit => format!("{} {range} {unit}", p.noun),
                    }
                })
                .collect()
        });
        // Every `Parameter` is an entry of the table (its field is private).
        let i = PARAMETERS.iter().position(|p| p.key == self.key);
        i.map_or("", |i| texts[i].as_str())
    }

    /// The label with its unit, for figure axes: `Quadratic damping c1 [N s²/m²]`.
    pub fn axis_label(&self) -> String {
        let unit = match self.unit {
            "-" => "–".to_string(),
            unit => unit.replace("^2", "²").replace("^n", "ⁿ"),
        };
        format!("{} [{unit}]", self.label)
    }

    /// `Ok` if `value` is in range, else the error that names the key.
    fn check(&self, value: f64) -> Result<(), ModelError> {
        if self.range.contains(value) {
            Ok(())
        } else {
            Err(ModelError::InvalidParameter {
                key: self.key,
                value,
                expected: self.expected(),
            })
        }
    }
}

/// Every parameter key, in the order of docs/model.md section 1: the one definition of
/// each key's unit, default, valid range and meaning.
pub const PARAMETERS: [Parameter; 18] = [
    Parameter {
        key: "vehicle.sprung_mass",
        unit: "kg",
        default: 1000.0,
        range: ValidRange::Above(0.0),
        noun: "a mass",
        label: "Sprung mass M",
        description: "sprung mass M: the share of the body carried by one wheel",
        field: |p| &mut p.vehicle.sprung_mass,
    },
    Parameter {
        key: "vehicle.unsprung_mass",
        unit: "kg",
        default: 100.0,
        range: ValidRange::Above(0.0),
        noun: "a mass",
        label: "Unsprung mass m",
        description: "unsprung mass m: wheel, tyre, hub and brake",
        field: |p| &mut p.vehicle.unsprung_mass,
    },
    Parameter {
        key: "vehicle.stiffness",
        unit: "N/m",
        default: 36e3,
        range: ValidRange::Above(0.0),
        noun: "a stiffness",
        label: "Spring stiffness k",
        description: "suspension spring stiffness k, split into elastic and hysteretic parts",
        field: |p| &mut p.vehicle.stiffness,
    },
    Parameter {
        key: "vehicle.damping",
        unit: "N s/m",
        default: 1398.0,
        range: ValidRange::AtLeast(0.0),
        noun: "a damping",
        label: "Linear damping c",
        description: "linear viscous damping c of the damper",
        field: |p| &mut p.vehicle.damping,
    },
    Parameter {
        key: "vehicle.quadratic_damping",
        unit: "N s^2/m^2",
        default: 1000.0,
        range: ValidRange::AtLeast(0.0),
        noun: "a quadratic damping",
        label: "Quadratic damping c1",
        description: "quadratic damping c1 of the force c1 |q'| q' (0 in the linear model)",
        field: |p| &mut p.vehicle.quadratic_damping,
    },
    Parameter {
        key: "vehicle.tyre_stiffness",
        unit: "N/m",
        default: 360e3,
        range: ValidRange::Above(0.0),
        noun: "a stiffness",
        label: "Tyre stiffness kt",
        description: "tyre stiffness kt (the tyre never leaves the road)",
        field: |p| &mut p.vehicle.tyre_stiffness,
    },
    Parameter {
        key: "hysteresis.alpha",
        unit: "-",
        default: 0.2,
        range: ValidRange::Between(0.0, 1.0),
        noun: "a share",
        label: "Elastic share α",
        description: "share alpha of k that is elastic, the rest hysteretic (1 = no hysteresis)",
        field: |p| &mut p.hysteresis.alpha,
    },
    Parameter {
        key: "hysteresis.gamma",
        unit: "1/m^n",
        default: 0.5,
        range: ValidRange::AtLeast(0.0),
        noun: "a value",
        label: "Bouc-Wen γ",
        description: "Bouc-Wen gamma, on |q'| z |z|^(n-1): loop shape",
        field: |p| &mut p.hysteresis.gamma,
    },
    Parameter {
        key: "hysteresis.eta",
        unit: "1/m^n",
        default: 0.5,
        range: ValidRange::AtLeast(0.0),
        noun: "a value",
        label: "Bouc-Wen η",
        description: "Bouc-Wen eta, on q' |z|^n: loop shape",
        field: |p| &mut p.hysteresis.eta,
    },
    Parameter {
        key: "hysteresis.A",
        unit: "-",
        default: 1.5,
        range: ValidRange::Above(0.0),
        noun: "an amplitude",
        label: "Bouc-Wen A",
        description: "Bouc-Wen amplitude A: z' = A q' while z is small",
        field: |p| &mut p.hysteresis.amplitude,
    },
    Parameter {
        key: "hysteresis.n",
        unit: "-",
        default: 1.0,
        range: ValidRange::AtLeast(1.0),
        noun: "an exponent",
        label: "Bouc-Wen n",
        description: "Bouc-Wen smoothness n of the elastic-to-plastic transition",
        field: |p| &mut p.hysteresis.exponent,
    },
    Parameter {
        key: "road.roughness",
        unit: "1/m",
        default: 0.15,
        range: ValidRange::Above(0.0),
        noun: "a roughness",
        label: "Road roughness a",
        description: "road roughness coefficient a: the road filter's pole is -a V",
        field: |p| &mut p.road.roughness,
    },
    Parameter {
        key: "road.variance",
        unit: "m^2",
        default: 9.0e-6,
        range: ValidRange::Above(0.0),
        noun: "a variance",
        label: "Road variance σ²",
        description: "variance sigma^2 of the road height",
        field: |p| &mut p.road.variance,
    },
    Parameter {
        key: "road.velocity",
        unit: "m/s",
        default: 20.0,
        range: ValidRange::Above(0.0),
        noun: "a speed",
        label: "Speed V",
        description: "forward speed V",
        field: |p| &mut p.road.velocity,
    },
    Parameter {
        key: "weights.rho1",
        unit: "-",
        default: 1.0,
        range: ValidRange::AtLeast(0.0),
        noun: "a weight",
        label: "Weight ρ1 (ride)",
        description: "weight rho1 of ride comfort E[y1''^2] in J",
        field: |p| &mut p.weights.rho1,
    },
    Parameter {
        key: "weights.rho2",
        unit: "-",
        default: 1e3,
        range: ValidRange::AtLeast(0.0),
        noun: "a weight",
        label: "Weight ρ2 (stroke)",
        description: "weight rho2 of suspension stroke E[q^2] in J",
        field: |p| &mut p.weights.rho2,
    },
    Parameter {
        key: "weights.rho3",
        unit: "-",
        default: 1e4,
        range: ValidRange::AtLeast(0.0),
        noun: "a weight",
        label: "Weight ρ3 (road holding)",
        description: "weight rho3 of road holding E[(y2-h)^2] in J",
        field: |p| &mut p.weights.rho3,
    },
    Parameter {
        key: "weights.rho4",
        unit: "-",
        default: 1e-6,
        range: ValidRange::AtLeast(0.0),
        noun: "a weight",
        label: "Weight ρ4 (control)",
        description: "weight rho4 of control effort E[u^2] in J",
        field: |p| &mut p.weights.rho4,
    },
];

/// Every parameter key, in table order: the keys of [`PARAMETERS`].
pub const KEYS: [&str; PARAMETERS.len()] = {
    let mut keys = [""; PARAMETERS.len()];
    let mut i = 0;
    while i < keys.len() {
        keys[i] = PARAMETERS[i].key;
        i += 1;
    }
    keys
};

/// The parameter of a key, if it is one.
pub fn parameter(key: &str) -> Option<&'static Parameter> {
    let all: &'static [Parameter] = &PARAMETERS;
    all.iter().find(|p| p.key == key)
}

impl Params {
    /// Sets one parameter by its key, checking its range.
    ///
    /// # Errors
    ///
    /// `UnknownKey` for a key not in [`KEYS`]; `InvalidParameter` for a value out of range
    /// or not finite.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ModelError> {
        let parameter = parameter(key).ok_or_else(|| ModelError::UnknownKey {
            key: key.to_string(),
        })?;
        parameter.check(value)?;
        *(parameter.field)(self) = value;
        Ok(())
    }

    /// The value of a parameter by its key.
    ///
    /// # Errors
    ///
    /// `UnknownKey` for a key not in [`KEYS`].
    pub fn get(&self, key: &str) -> Result<f64, ModelError> {
        parameter(key)
            .map(|p| p.get(self))
            .ok_or_else(|| ModelError::UnknownKey {
                key: key.to_string(),
            })
    }

    /// Checks every field (for parameters built as structs rather than through `set`) and
    /// what the control needs: `rho1 / M^2 + rho4 > 0` for active control.
    ///
    /// # Errors
    ///
    /// `InvalidParameter` naming the first offending key.
    pub fn validate(&self, control: Control) -> Result<(), ModelError> {
        for (parameter, value) in PARAMETERS.iter().zip(values(self)) {
            parameter.check(value)?;
        }
        if control == Control::Active && self.weights.comfort == Comfort::Iso2631 {
            // The weighted acceleration has no feedthrough from u (Wk's low-pass section
            // is strictly proper): rho4 alone weights the control.
            if self.weights.rho4 <= 0.0 {
                return Err(ModelError::InvalidParameter {
                    key: "weights.rho4",
                    value: self.weights.rho4,
                    expected: "rho4 > 0 for active control with weights.comfort = iso2631 (the \
                               Wk-weighted acceleration does not weight u directly)",
                });
            }
        } else if control == Control::Active {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_values() {
        // Narayanan & Senthil (1998), section 10, and V = 20 m/s, written out independently
        // of the table.
        let paper = Params {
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
                comfort: Comfort::Raw,
            },
        };
        assert_eq!(Params::default(), paper);
    }

    #[test]
    fn every_field_has_exactly_one_key() {
        // No field is left unset by the table...
        let defaults = format!("{:?}", Params::default());
        assert!(!defaults.contains("NaN"), "{defaults}");
        // ... and no two keys share a field: distinct values all read back.
        let value = |i: usize| match PARAMETERS[i].range {
            ValidRange::Between(low, high) => (low + high) / 2.0,
            ValidRange::Above(bound) | ValidRange::AtLeast(bound) => bound + 1.0 + i as f64 / 100.0,
        };
        let mut p = Params::default();
        for (i, key) in KEYS.iter().enumerate() {
            p.set(key, value(i)).unwrap();
        }
        for (i, key) in KEYS.iter().enumerate() {
            assert_eq!(p.get(key).unwrap(), value(i), "{key}");
        }
        let mut keys = KEYS.to_vec();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), KEYS.len());
    }

    #[test]
    fn every_default_is_in_its_range() {
        for p in &PARAMETERS {
            assert!(p.range.contains(p.default), "{}", p.key);
        }
    }

    #[test]
    fn ranges_include_and_exclude_their_ends() {
        assert!(!ValidRange::Above(0.0).contains(0.0));
        assert!(ValidRange::Above(0.0).contains(1e-300));
        assert!(ValidRange::AtLeast(0.0).contains(0.0));
        assert!(!ValidRange::AtLeast(1.0).contains(0.999));
        assert!(ValidRange::Between(0.0, 1.0).contains(0.0));
        assert!(ValidRange::Between(0.0, 1.0).contains(1.0));
        assert!(!ValidRange::Between(0.0, 1.0).contains(1.0 + 1e-15));
        for r in [ValidRange::Above(0.0), ValidRange::AtLeast(0.0)] {
            assert!(!r.contains(f64::INFINITY) && !r.contains(f64::NAN));
        }
        assert_eq!(ValidRange::Between(0.0, 1.0).to_string(), "[0, 1]");
        assert_eq!(ValidRange::AtLeast(1.0).to_string(), ">= 1");
    }

    #[test]
    fn error_texts_and_labels_read_as_written() {
        let expected = |key: &str| parameter(key).unwrap().expected();
        assert_eq!(expected("vehicle.sprung_mass"), "a mass > 0 kg");
        assert_eq!(
            expected("vehicle.quadratic_damping"),
            "a quadratic damping >= 0 N s^2/m^2"
        );
        assert_eq!(expected("hysteresis.alpha"), "a share in [0, 1]");
        assert_eq!(expected("hysteresis.A"), "an amplitude > 0");
        assert_eq!(expected("hysteresis.gamma"), "a value >= 0 1/m^n");
        let label = |key: &str| parameter(key).unwrap().axis_label();
        assert_eq!(
            label("vehicle.quadratic_damping"),
            "Quadratic damping c1 [N s²/m²]"
        );
        assert_eq!(label("hysteresis.eta"), "Bouc-Wen η [1/mⁿ]");
        assert_eq!(label("road.variance"), "Road variance σ² [m²]");
        assert_eq!(label("weights.rho3"), "Weight ρ3 (road holding) [–]");
        assert!(parameter("vehicle.mass").is_none());
    }
}
