//! The scales a design point must keep for double precision to resolve it, each a validated
//! range with the reason for its bounds.
//!
//! The solvers resolve an eigenvalue of the state matrix F to about `eps ||F||` in absolute
//! terms; a mode whose decay is below that is indistinguishable from an unstable one, and
//! squares of entries above about 1e154 overflow. Which parameter values get there depends
//! on the others, so the ranges are on dimensionless groups of the parameters (the mass,
//! stiffness and damping ratios, the road's bandwidth against the body's frequency) plus the
//! two absolute scales F mixes with its unit entries (the body's natural frequency, in 1/s)
//! and the covariance carries (the road variance). They are checked before the first solve
//! ([`check_scales`], a few divisions). Quantities that depend on the response (the
//! hysteretic rate k_h, the quadratic damper's c_eq) or whose limit is not sharp (the weights'
//! balance, the elastic share, the slowest damping against the fastest rate) are checked
//! only when a solve has failed ([`check_equivalent`]), to name the cause: a point the
//! solvers handle is never refused for them.
//!
//! The bounds were found along one-parameter sweeps from the paper's point (a factor of 10
//! per step, all four cases): each range lies a decade or more inside the span over which
//! every case still evaluates, and covers any physical suspension by many decades.
//!
//! An out-of-range group is reported as [`ModelError::OutOfScale`] naming the parameter that
//! moves it out the most: the largest `power * log10(value / paper value)` in the offending
//! direction, `power` being the parameter's exponent in the group.

use crate::params::{Control, ModelKind, Params};
use crate::system::{state, System, STATES};
use crate::{Equivalent, ModelError};

/// `m / M`. The sweeps evaluate for 1e-10..1e3 (m from 1e-7 to 1e6 kg at M = 1000 kg).
pub const MASS_RATIO: (f64, f64) = (1e-6, 1e2);

/// `kt / (s k)`, `s = alpha + (1 - alpha) A` the share of k that acts as a spring while the
/// hysteresis is weak (1 for the linear model and the iteration's start, checked before any
/// solve; the equivalent spring's only when a pass fails, like the next three). The sweeps
/// evaluate for 1e-2..1e7 (kt from 360 to 3.6e11 N/m); above, the wheel's entries of F
/// (kt / m) swamp the body's modes.
pub const STIFFNESS_RATIO: (f64, f64) = (1e-2, 1e6);

/// `sqrt(s k / M)` in 1/s. F has unit entries (position' = velocity), so the absolute time
/// scale matters: a body frequency of 1e-5 1/s has eigenvalues far below them. Within the
/// other ranges the sweeps evaluate for 6e-6..190 1/s; physical bodies have 3..15 1/s.
pub const BODY_FREQUENCY: (f64, f64) = (1e-3, 1e3);

/// `c / (2 sqrt(s k M))`. Below the floor the body's and the wheel's modes decay at
/// rounding level of F (the sweeps evaluate down to 1.2e-10); it applies wherever the
/// linear damper is the only damping: the passive linear model and the linear passive
/// start of the iteration (active linear control adds its own). Above the ceiling the
/// damper locks the masses together and their common mode on the tyre is barely damped (the
/// active non-linear iteration stops converging at 1.2e3, and all four cases fail at 1.2e4).
pub const DAMPING_RATIO: (f64, f64) = (1e-8, 1e3);

/// `a V / sqrt(s k / M)`, the road filter's pole against the body's frequency. The sweeps
/// evaluate for 5e-7..5e8 (V from 2e-5 to 2e10 m/s at the paper's values); beyond, the road
/// pole (or, at low speed, the response and with it the hysteretic rate k_h) is at rounding
/// level of the suspension's, and at 1e154 1/s its square overflows.
pub const ROAD_RATIO: (f64, f64) = (1e-6, 1e6);

/// `sigma^2` in m^2: the covariance is proportional to it in the linear model, so only the
/// floating-point range limits it (products with the squared rates must neither overflow nor
/// fall into subnormal numbers).
pub const ROAD_VARIANCE: (f64, f64) = (1e-100, 1e100);

/// The Bouc-Wen exponent n of the non-linear model with hysteresis (alpha < 1): the
/// Gauss-Legendre quadrature of its moments is accurate to 4e-12 at n = 20 (5e-10 at 30,
/// 2e-5 at 100), below the iteration's default tolerance of 1e-10 only up to about 20.
pub const EXPONENT: (f64, f64) = (1.0, 20.0);

/// `k_h / max |F_ij|` over the entries of F outside the hysteretic row and column, checked
/// when a pass fails. Below 1e-12 the hysteretic mode is at rounding level of F (the gamma
/// sweep fails at 1e-13, when the Bouc-Wen terms vanish at the response amplitude: small
/// gamma, eta or road variance, a large n); above 1e8 the hysteretic mode swamps the rest.
pub const HYSTERETIC_RATE: (f64, f64) = (1e-12, 1e8);

/// `(rho2 + rho3 + rho4 k^2) / (rho1 (k / M)^2)`, checked when an active pass fails: the
/// weights in common units (per m^2 of stroke: the acceleration is about (k / M) q, the
/// force k q). Below the floor the ride weight dominates, and the state weight less the cross
/// term, `A - N B^-1 N'`, is the difference of nearly equal numbers (the rho1 sweep fails
/// from 8.5e-9, rho1 = 1e9).
pub const RIDE_WEIGHT: (f64, f64) = (1e-7, f64::INFINITY);

/// `max(rho1 (k / M)^2, rho2, rho3) / ((rho1 / M^2 + rho4) k^2)`, checked when an active pass
/// fails: above the ceiling control is so cheap against the state weights that the gains
/// and the closed loop's poles run away from the suspension's (the rho2 sweep fails from
/// 3.9e10, rho2 = 1e14).
pub const CHEAP_CONTROL: (f64, f64) = (0.0, 1e9);

/// `alpha / (alpha + (1 - alpha) A)`, the elastic share of the spring, checked when a pass
/// fails: the hysteretic part has no static stiffness (z relaxes at the rate k_h), and
/// without an elastic part the passive suspension drifts at a rate at rounding level (the
/// alpha sweep fails in the passive case from 1.7e-11).
pub const ELASTIC_SHARE: (f64, f64) = (1e-9, 1.0);

/// `(c + c_eq) / (2 max(M, m)) / max |F_ij|`, checked when a pass (or the start) fails: the
/// damper's rate on the heavier mass, an estimate of the slowest decay of the suspension's
/// modes, against the largest entry of F outside the hysteretic row and column. Below the
/// floor that decay is at rounding level of F, and the solvers cannot tell the mode from an
/// undamped one (random draws fail from 8e-11: a stiff tyre under a lightly damped body).
pub const DAMPING_RESOLUTION: (f64, f64) = (1e-10, f64::INFINITY);

/// The parameters' exponents in a group and their paper values.
struct Factor {
    key: &'static str,
    /// The parameter's value, as reported.
    value: f64,
    /// The quantity that enters the group (the value itself, or `s` for `hysteresis.A`).
    x: f64,
    /// `x` at the paper's point.
    x0: f64,
    power: f64,
}

impl Factor {
    fn of(key: &'static str, p: &Params, power: f64) -> Self {
        let value = p.get(key).unwrap_or(f64::NAN);
        let x0 = Params::default().get(key).unwrap_or(1.0);
        Self {
            key,
            value,
            x: value,
            x0,
            power,
        }
    }

    /// `s = alpha + (1 - alpha) A` attributed to `hysteresis.A`.
    fn share(p: &Params, power: f64) -> Self {
        let d = Params::default().hysteresis;
        let h = &p.hysteresis;
        Self {
            key: "hysteresis.A",
            value: h.amplitude,
            x: spring_share(p),
            x0: d.alpha + (1.0 - d.alpha) * d.amplitude,
            power,
        }
    }

    /// How far (in decades of the group) this parameter moves the group from the paper's.
    fn pull(&self) -> f64 {
        self.power * (self.x / self.x0).log10()
    }
}

/// `alpha + (1 - alpha) A`: the share of k that acts as a spring while the hysteresis is
/// weak (z = A q).
fn spring_share(p: &Params) -> f64 {
    let h = &p.hysteresis;
    h.alpha + (1.0 - h.alpha) * h.amplitude
}

/// `OutOfScale` unless `value` is in `range`; `factors` (built only then) are the
/// parameters of the group.
fn within(
    quantity: &'static str,
    value: f64,
    range: (f64, f64),
    why: &'static str,
    factors: impl FnOnce() -> Vec<Factor>,
) -> Result<(), ModelError> {
    let (lo, hi) = range;
    if value >= lo && value <= hi {
        return Ok(());
    }
    let factors = factors();
    // Too high: the parameter that pulls the group up the most; too low: down; NaN (a 0/0 or
    // inf/inf of extreme values): the one that pulls it the furthest either way.
    let score = |f: &Factor| {
        let pull = f.pull();
        if value > hi {
            pull
        } else if value < lo {
            -pull
        } else {
            pull.abs()
        }
    };
    let culprit = factors
        .iter()
        .max_by(|a, b| score(a).total_cmp(&score(b)))
        .expect("every group has a parameter");
    Err(ModelError::OutOfScale {
        key: culprit.key,
        value: culprit.value,
        quantity,
        ratio: value,
        lo,
        hi,
        why,
        set_by: set_by(&factors),
        failed: None,
    })
}

fn set_by(factors: &[Factor]) -> String {
    factors
        .iter()
        .map(|f| format!("{} = {}", f.key, crate::error::number(f.value)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Checks, before any solve, that the parameters keep the scales the solvers resolve
/// (the ranges of this module) for `control` and `model`: the road variance, the mass
/// ratio, and for the linear suspension (the model, or the non-linear model's start) the
/// stiffness ratio, the body's frequency, the damping ratio and the road's bandwidth; and the
/// Bouc-Wen exponent. A few divisions and square roots; `evaluate` calls it, and a study can
/// call it to refuse a point up front.
///
/// # Errors
///
/// [`ModelError::OutOfScale`] for the first group out of its range, naming the parameter
/// that moves it out the most.
pub fn check_scales(p: &Params, control: Control, model: ModelKind) -> Result<(), ModelError> {
    let p = match model {
        ModelKind::Linear => p.linear(),
        ModelKind::Nonlinear => *p,
    };
    let v = &p.vehicle;
    within(
        "the road variance sigma^2 (m^2)",
        p.road.variance,
        ROAD_VARIANCE,
        "the covariance is proportional to it, and its products with the squared rates must \
         stay inside the floating-point range",
        || vec![Factor::of("road.variance", &p, 1.0)],
    )?;
    within(
        "the mass ratio m / M",
        v.unsprung_mass / v.sprung_mass,
        MASS_RATIO,
        "the solvers cannot resolve the body's and the wheel's modes together in double \
         precision",
        || {
            vec![
                Factor::of("vehicle.unsprung_mass", &p, 1.0),
                Factor::of("vehicle.sprung_mass", &p, -1.0),
            ]
        },
    )?;
    // The linear suspension: the model itself, or the linear passive start of the
    // non-linear iteration. Active linear control brings its own damping.
    let damper_alone = !(control == Control::Active && model == ModelKind::Linear);
    suspension(&p, false, damper_alone)?;
    let h = &p.hysteresis;
    if model == ModelKind::Nonlinear && h.alpha < 1.0 {
        within(
            "the Bouc-Wen exponent n",
            h.exponent,
            EXPONENT,
            "the quadrature of the Bouc-Wen moments is accurate to 4e-12 up to n = 20",
            || vec![Factor::of("hysteresis.n", &p, 1.0)],
        )?;
    }
    Ok(())
}

/// The stiffness ratio, the body's frequency, the damping ratio (its floor only if the
/// damper is the only damping) and the road's bandwidth, for the spring `k` (`equivalent`:
/// `s k`, with `s` attributed to `hysteresis.A`).
fn suspension(p: &Params, equivalent: bool, damper_alone: bool) -> Result<(), ModelError> {
    let v = &p.vehicle;
    let s = if equivalent { spring_share(p) } else { 1.0 };
    let k = s * v.stiffness;
    // sqrt(k) sqrt(M) rather than sqrt(k M): no overflow unless the group is far out anyway.
    let (root_k, root_m) = (k.sqrt(), v.sprung_mass.sqrt());
    let frequency = root_k / root_m;
    let with_share = |mut factors: Vec<Factor>, power: f64| {
        if equivalent {
            factors.push(Factor::share(p, power));
        }
        factors
    };
    let (ratio_name, frequency_name, damping_name, road_name) = if equivalent {
        (
            "the stiffness ratio kt / ((alpha + (1 - alpha) A) k)",
            "the body's natural frequency sqrt((alpha + (1 - alpha) A) k / M) (1/s)",
            "the damping ratio c / (2 sqrt((alpha + (1 - alpha) A) k M))",
            "the road's bandwidth against the body's frequency a V / sqrt((alpha + (1 - \
             alpha) A) k / M)",
        )
    } else {
        (
            "the stiffness ratio kt / k",
            "the body's natural frequency sqrt(k / M) (1/s)",
            "the damping ratio c / (2 sqrt(k M))",
            "the road's bandwidth against the body's frequency a V / sqrt(k / M)",
        )
    };
    within(
        ratio_name,
        v.tyre_stiffness / k,
        STIFFNESS_RATIO,
        "the solvers cannot resolve the wheel's and the body's modes together in double \
         precision",
        || {
            with_share(
                vec![
                    Factor::of("vehicle.tyre_stiffness", p, 1.0),
                    Factor::of("vehicle.stiffness", p, -1.0),
                ],
                -1.0,
            )
        },
    )?;
    within(
        frequency_name,
        frequency,
        BODY_FREQUENCY,
        "the state matrix's unit entries make the absolute time scale matter: its modes would \
         be at rounding level of them, or they of its modes",
        || {
            with_share(
                vec![
                    Factor::of("vehicle.stiffness", p, 0.5),
                    Factor::of("vehicle.sprung_mass", p, -0.5),
                ],
                0.5,
            )
        },
    )?;
    let damping = v.damping / (2.0 * root_k * root_m);
    let damping_range = if damper_alone {
        DAMPING_RATIO
    } else {
        (0.0, DAMPING_RATIO.1)
    };
    within(
        damping_name,
        damping,
        damping_range,
        if damping < DAMPING_RATIO.0 {
            "with no other damping the suspension's modes decay at rounding level of the state \
             matrix, and the iteration starts from the linear passive suspension"
        } else {
            "the damper locks the masses together and their common mode on the tyre is \
             undamped"
        },
        || {
            with_share(
                vec![
                    Factor::of("vehicle.damping", p, 1.0),
                    Factor::of("vehicle.stiffness", p, -0.5),
                    Factor::of("vehicle.sprung_mass", p, -0.5),
                ],
                -0.5,
            )
        },
    )?;
    within(
        road_name,
        p.road.pole() / frequency,
        ROAD_RATIO,
        "the solvers cannot resolve the road filter's pole and the suspension's modes together \
         in double precision",
        || {
            with_share(
                vec![
                    Factor::of("road.roughness", p, 1.0),
                    Factor::of("road.velocity", p, 1.0),
                    Factor::of("vehicle.stiffness", p, -0.5),
                    Factor::of("vehicle.sprung_mass", p, 0.5),
                ],
                -0.5,
            )
        },
    )
}

/// After a pass's solve failed (or the start's, with the linear passive parameters and
/// `c_eq = 0`): whether the coefficients it was given are out of the scales the solvers
/// resolve, which then is the reason. With hysteresis the groups of [`check_scales`] are
/// checked again for the equivalent spring `(alpha + (1 - alpha) A) k` (a large A stiffens
/// it), then the weights' balance, the elastic share, the total damping, the slowest
/// damping against the fastest rate and the hysteretic rate. `Ok` leaves the solver's error
/// standing. The coefficients depend on the response, so this names every parameter that
/// sets them and, as the culprit, the one farthest from the paper's value in decades (the
/// stroke and road-holding weights count for active control: a stroke weight of 1e15 locks
/// the suspension, the response vanishes, and k_h with it).
pub(crate) fn check_equivalent(
    p: &Params,
    eq: &Equivalent,
    control: Control,
) -> Result<(), ModelError> {
    let v = &p.vehicle;
    let h = &p.hysteresis;
    // The suspension with the equivalent spring of weak hysteresis, (alpha + (1 - alpha) A) k.
    if h.alpha < 1.0 && spring_share(p) != 1.0 {
        suspension(p, true, false)?;
    }
    if control == Control::Active {
        let w = &p.weights;
        let k = v.stiffness;
        let ride = w.rho1 * (k / v.sprung_mass).powi(2);
        let rest = w.rho2 + w.rho3 + w.rho4 * k * k;
        let weights = |powers: [f64; 4]| {
            [
                "weights.rho1",
                "weights.rho2",
                "weights.rho3",
                "weights.rho4",
            ]
            .iter()
            .zip(powers)
            .map(|(key, power)| Factor::of(key, p, power))
            .collect::<Vec<_>>()
        };
        within(
            "the state weights against the ride weight, (rho2 + rho3 + rho4 k^2) / (rho1 (k / \
             M)^2)",
            rest / ride,
            RIDE_WEIGHT,
            "the state weight less the cross term is the difference of nearly equal numbers",
            || weights([-1.0, 1.0, 1.0, 1.0]),
        )?;
        within(
            "the state weights against the control weight, max(rho1 (k / M)^2, rho2, rho3) / \
             ((rho1 / M^2 + rho4) k^2)",
            ride.max(w.rho2).max(w.rho3) / ((w.rho1 / v.sprung_mass.powi(2) + w.rho4) * k * k),
            CHEAP_CONTROL,
            "control this cheap drives the gains and the closed loop's poles away from the \
             suspension's",
            || weights([1.0, 1.0, 1.0, -1.0]),
        )?;
    }
    if h.alpha < 1.0 {
        within(
            "the elastic share of the spring alpha / (alpha + (1 - alpha) A)",
            h.alpha / spring_share(p),
            ELASTIC_SHARE,
            "the hysteretic part has no static stiffness, and without an elastic part the \
             suspension drifts at a rate at rounding level",
            || {
                vec![
                    Factor::of("hysteresis.alpha", p, 1.0),
                    Factor::share(p, -1.0),
                ]
            },
        )?;
    }
    let total = (v.damping + eq.c_eq)
        / (2.0 * (spring_share(p) * v.stiffness).sqrt() * v.sprung_mass.sqrt());
    if total > DAMPING_RATIO.1 && eq.c_eq > v.damping {
        let factors = [
            Factor::of("vehicle.quadratic_damping", p, 1.0),
            Factor::of("road.variance", p, 0.5),
            Factor::of("vehicle.damping", p, 1.0),
        ];
        return Err(ModelError::OutOfScale {
            key: "vehicle.quadratic_damping",
            value: v.quadratic_damping,
            quantity: "the total damping ratio (c + c_eq) / (2 sqrt((alpha + (1 - alpha) A) k M))",
            ratio: total,
            lo: 0.0,
            hi: DAMPING_RATIO.1,
            why: "the quadratic damper's equivalent c_eq locks the masses together and their \
                  common mode on the tyre is undamped",
            set_by: format!("c_eq = {:e} N s/m; {}", eq.c_eq, set_by(&factors)),
            failed: None,
        });
    }
    let f = System::dynamics(p, eq);
    let mut largest = 0.0_f64;
    for r in (0..STATES).filter(|&r| r != state::Z) {
        for c in (0..STATES).filter(|&c| c != state::Z) {
            largest = largest.max(f[(r, c)].abs());
        }
    }
    within(
        "the damper's rate on the heavier mass against the largest entry of the state \
         matrix, (c + c_eq) / (2 max(M, m)) / max |F_ij|",
        (v.damping + eq.c_eq) / (2.0 * v.sprung_mass.max(v.unsprung_mass)) / largest,
        DAMPING_RESOLUTION,
        "the suspension's slowest modes decay at rounding level of its fastest rates, and \
         cannot be told from undamped ones",
        || {
            vec![
                Factor::of("vehicle.damping", p, 1.0),
                Factor::of("vehicle.sprung_mass", p, -1.0),
                Factor::of("vehicle.tyre_stiffness", p, -1.0),
                Factor::of("vehicle.stiffness", p, -1.0),
            ]
        },
    )?;
    if !(h.alpha < 1.0 && h.gamma > 0.0 && eq.k_h >= 0.0) {
        return Ok(());
    }
    let mut keys = vec![
        "hysteresis.gamma",
        "hysteresis.eta",
        "hysteresis.n",
        "hysteresis.A",
        "road.variance",
        "road.velocity",
        "road.roughness",
    ];
    if control == Control::Active {
        keys.extend(["weights.rho2", "weights.rho3"]);
    }
    let ratio = eq.k_h / largest;
    if ratio >= HYSTERETIC_RATE.0 && ratio <= HYSTERETIC_RATE.1 {
        return Ok(());
    }
    // One factor per key with the same power, so that the culprit is the farthest one.
    let factors: Vec<Factor> = keys.iter().map(|k| Factor::of(k, p, 1.0)).collect();
    let culprit = factors
        .iter()
        .max_by(|a, b| a.pull().abs().total_cmp(&b.pull().abs()))
        .expect("factors");
    Err(ModelError::OutOfScale {
        key: culprit.key,
        value: culprit.value,
        quantity: "the hysteretic rate against the largest entry of the state matrix, k_h / \
                   max |F_ij|",
        ratio,
        lo: HYSTERETIC_RATE.0,
        hi: HYSTERETIC_RATE.1,
        why: if ratio < HYSTERETIC_RATE.0 {
            "the hysteretic mode is at rounding level of the others: the Bouc-Wen terms vanish \
             at this response amplitude"
        } else {
            "the hysteretic mode swamps the others"
        },
        set_by: format!("k_h = {:e} 1/s; {}", eq.k_h, set_by(&factors)),
        failed: None,
    })
}
