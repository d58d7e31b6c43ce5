//! Result rows: evaluating the points of a plan by blocks (in parallel, each block's points
//! in order, continuing from one another; independent of the thread and shard count), and
//! the results.csv format, written and read back bit for bit.

use std::collections::{BTreeMap, VecDeque};
use std::ops::Range;

use rayon::prelude::*;
use ridelab_model::{
    evaluate_from_in, Deviation, Params, System, WarmStart, CROSS_ORDER, PREDICTION_ORDER,
};

use crate::study::{Case, MonteCarlo, Plan, Study};
use crate::StudyError;

/// The numeric results of one evaluation, in column order: the names of
/// `ridelab eval --json` (the coefficients flattened out of its `equivalent` object).
pub const METRICS: [&str; 19] = [
    "velocity",
    "rms_acceleration",
    "rms_stroke",
    "rms_tyre_deflection",
    "rms_control_force",
    "rms_weighted_acceleration",
    "dynamic_load_ratio",
    "lift_off_probability",
    "J1",
    "J2",
    "J3",
    "J4",
    "J",
    "c_eq",
    "c_h",
    "k_h",
    "iterations",
    "converged",
    "last_change",
];

/// The Monte Carlo columns of a study with a `[monte_carlo]` section, after [`METRICS`]:
/// `mc_<q>` and `mc_<q>_ci95` (the half-width of its 95% confidence interval) for each
/// quantity of [`ridelab_sim::QUANTITIES`], `mc_rel_<metric>` (`MC / EL - 1`, empty where
/// EL is zero) for the four RMS values, then `mc_error` (why the simulation failed).
pub const MC_COLUMNS: [&str; 14] = [
    "mc_rms_acceleration",
    "mc_rms_acceleration_ci95",
    "mc_rms_stroke",
    "mc_rms_stroke_ci95",
    "mc_rms_tyre_deflection",
    "mc_rms_tyre_deflection_ci95",
    "mc_rms_control_force",
    "mc_rms_control_force_ci95",
    "mc_road_rms",
    "mc_road_rms_ci95",
    "mc_rel_rms_acceleration",
    "mc_rel_rms_stroke",
    "mc_rel_rms_tyre_deflection",
    "mc_rel_rms_control_force",
];

/// The number of [`METRICS`] that come from the evaluation's named values.
const NAMED: usize = 16;

/// Whether `name` is a result column a figure can show.
pub fn is_metric(name: &str) -> bool {
    METRICS.contains(&name)
}

/// Whether `name` is a Monte Carlo column a figure can show (a study with
/// `[monte_carlo]`).
pub fn is_mc_column(name: &str) -> bool {
    MC_COLUMNS.contains(&name)
}

/// A label with units for a column, for figure axes: a result's, or a parameter key's
/// from the key table.
pub fn column_label(name: &str) -> String {
    if let Some(p) = ridelab_model::parameter(name) {
        return p.axis_label();
    }
    let label = match name {
        "velocity" => "Speed V [m/s]",
        "rms_acceleration" => "RMS sprung-mass acceleration [m/s²]",
        "rms_stroke" => "RMS suspension stroke [m]",
        "rms_tyre_deflection" => "RMS tyre deflection [m]",
        "rms_control_force" => "RMS control force [N]",
        "rms_weighted_acceleration" => "ISO 2631 weighted RMS acceleration a_w [m/s²]",
        "dynamic_load_ratio" => "RMS dynamic tyre load / static load [–]",
        "lift_off_probability" => "Probability of tyre lift-off [–]",
        "J1" => "J1 = E[ÿ1²] [(m/s²)²]",
        "J2" => "J2 = E[q²] [m²]",
        "J3" => "J3 = E[(y2 − h)²] [m²]",
        "J4" => "J4 = E[u²] [N²]",
        "J" => "Performance index J [–]",
        "c_eq" => "Equivalent damping c_eq [N s/m]",
        "c_h" => "Equivalent hysteretic coefficient c_h [–]",
        "k_h" => "Equivalent hysteretic rate k_h [1/s]",
        "iterations" => "Iterations [–]",
        "converged" => "Converged [1 = yes]",
        "last_change" => "Last relative change [–]",
        "mc_rel_rms_acceleration" => "RMS acceleration, Monte Carlo / EL − 1 [–]",
        "mc_rel_rms_stroke" => "RMS stroke, Monte Carlo / EL − 1 [–]",
        "mc_rel_rms_tyre_deflection" => "RMS tyre deflection, Monte Carlo / EL − 1 [–]",
        "mc_rel_rms_control_force" => "RMS control force, Monte Carlo / EL − 1 [–]",
        other => other,
    };
    label.to_string()
}

/// Columns shown in another unit than their SI one, for reading: `(column, unit, factor
/// from the SI value)`. Stroke and tyre deflection are millimetres; results.csv, the
/// Pareto tables and the JSON stay in SI.
const DISPLAY_UNITS: [(&str, &str, f64); 6] = [
    ("rms_stroke", "mm", 1e3),
    ("rms_tyre_deflection", "mm", 1e3),
    ("mc_rms_stroke", "mm", 1e3),
    ("mc_rms_tyre_deflection", "mm", 1e3),
    ("mc_rms_stroke_ci95", "mm", 1e3),
    ("mc_rms_tyre_deflection_ci95", "mm", 1e3),
];

/// The factor from a column's SI value to the unit figures and tables show it in (1 for
/// most).
pub fn display_scale(name: &str) -> f64 {
    DISPLAY_UNITS
        .iter()
        .find(|(c, _, _)| *c == name)
        .map_or(1.0, |&(_, _, f)| f)
}

/// [`column_label`] with the unit figures show the column in ([`display_scale`]):
/// `RMS suspension stroke [mm]`.
pub fn display_label(name: &str) -> String {
    let label = column_label(name);
    match DISPLAY_UNITS.iter().find(|(c, _, _)| *c == name) {
        Some((_, unit, _)) => match label.rfind(" [") {
            Some(i) => format!("{} [{unit}]", &label[..i]),
            None => format!("{label} [{unit}]"),
        },
        None => label,
    }
}

/// A short table header with the displayed unit: `V [m/s]`, `ρ2 [–]`, `a_rms [m/s²]`,
/// `stroke [mm]`.
pub fn column_header(name: &str) -> String {
    if let Some(p) = ridelab_model::parameter(name) {
        return format!("{} [{}]", symbol(p.label), unit_text(p.unit));
    }
    let short = match name {
        "velocity" => "V [m/s]",
        "rms_acceleration" => "a_rms [m/s²]",
        "rms_stroke" => "stroke [mm]",
        "rms_tyre_deflection" => "tyre defl. [mm]",
        "rms_control_force" => "force [N]",
        "rms_weighted_acceleration" => "a_w [m/s²]",
        "dynamic_load_ratio" => "load ratio [–]",
        "lift_off_probability" => "P(lift-off) [–]",
        "J1" => "J1 [(m/s²)²]",
        "J2" => "J2 [m²]",
        "J3" => "J3 [m²]",
        "J4" => "J4 [N²]",
        "J" => "J [–]",
        "c_eq" => "c_eq [N s/m]",
        "c_h" => "c_h [–]",
        "k_h" => "k_h [1/s]",
        other => return other.to_string(),
    };
    short.to_string()
}

/// The symbol of a parameter from its figure label: the label's last word before any
/// parenthesis (`Weight ρ3 (road holding)` gives `ρ3`, `Speed V` gives `V`).
fn symbol(label: &str) -> &str {
    let label = label.split(" (").next().unwrap_or(label).trim();
    label.rsplit(' ').next().unwrap_or(label)
}

/// A unit as figures write it: `N s²/m²`, `1/mⁿ`, `–` for a dimensionless number.
fn unit_text(unit: &str) -> String {
    match unit {
        "-" => "–".to_string(),
        unit => unit.replace("^2", "²").replace("^n", "ⁿ"),
    }
}

/// `key = value unit` with the parameter's symbol, for legends and captions: `V = 10
/// m/s`, `ρ3 = 10000`, `γ = 100 1/mⁿ`, the value as in results.csv. A key that is not a
/// parameter is written as is.
pub fn describe_value(key: &str, value: f64) -> String {
    let v = format_number(value);
    if key == "road.variance" {
        if let Some(class) = iso_8608_class_of(value) {
            return format!("σ² = {v} m² (ISO 8608 {class})");
        }
    }
    match ridelab_model::parameter(key) {
        Some(p) if p.unit == "-" => format!("{} = {v}", symbol(p.label)),
        Some(p) => format!("{} = {v} {}", symbol(p.label), unit_text(p.unit)),
        None => format!("{key} = {v}"),
    }
}

/// The ISO 8608 class whose road.variance at the default roughness `value` is (to 1e-12
/// relative: the variance `road.class` or `ridelab eval --road-class` sets, written out).
fn iso_8608_class_of(value: f64) -> Option<&'static str> {
    let a = ridelab_model::Params::default().road.roughness;
    ridelab_model::road::ISO_8608.iter().find_map(|(class, _)| {
        let v = ridelab_model::road::iso_8608_variance(class, a)?;
        ((value / v - 1.0).abs() < 1e-12).then_some(*class)
    })
}

/// Significant digits beyond which [`shorten_values`] rounds a value to four.
const LONG_DIGITS: usize = 6;

/// A text of [`describe_value`]s joined by `", "` with each value of more than
/// [`LONG_DIGITS`] significant digits (a value derived or stepped rather than typed, such
/// as a road class's variance) rounded to four: `σ² = 1.0527578027828651e-5 m²` reads
/// `σ² = 1.053e-5 m²`.
pub fn shorten_values(text: &str) -> String {
    text.split(", ")
        .map(|part| match part.split_once(" = ") {
            Some((name, rest)) => {
                let (number, unit) = rest.split_once(' ').map_or((rest, ""), |(n, u)| (n, u));
                let short = number
                    .parse::<f64>()
                    .map_or(number.to_string(), short_number);
                if unit.is_empty() {
                    format!("{name} = {short}")
                } else {
                    format!("{name} = {short} {unit}")
                }
            }
            None => part.to_string(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// [`format_number`], or four significant digits for a value it writes with more than
/// [`LONG_DIGITS`].
fn short_number(x: f64) -> String {
    let exact = format_number(x);
    let mantissa = exact.split('e').next().unwrap_or(&exact);
    let digits = mantissa
        .chars()
        .filter(char::is_ascii_digit)
        .collect::<String>()
        .trim_start_matches('0')
        .len();
    if digits <= LONG_DIGITS {
        exact
    } else {
        format_number(format!("{x:.3e}").parse().unwrap_or(x))
    }
}

/// One evaluation: a point of the plan under one case.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The point's index in the plan.
    pub point: usize,
    pub case: Case,
    /// The swept values, in axis order.
    pub swept: Vec<f64>,
    /// [`METRICS`] in order; `None` where a value does not exist (c_h and k_h of the
    /// linear model) or the evaluation failed. `converged` is 1 or 0.
    pub metrics: [Option<f64>; METRICS.len()],
    /// Why the evaluation failed, if it did (the metrics are then `None`).
    pub error: Option<String>,
    /// [`MC_COLUMNS`] in order for a study with Monte Carlo (all `None` for a row that is
    /// not simulated), empty otherwise.
    pub mc: Vec<Option<f64>>,
    /// Why the simulation of a row failed, if it did.
    pub mc_error: Option<String>,
}

impl Row {
    /// Whether the evaluation converged (a failed one did not).
    pub fn converged(&self) -> bool {
        self.metrics[NAMED + 1] == Some(1.0)
    }

    /// The value of a column by name: a swept key or a metric.
    pub fn get(&self, study_keys: &[&str], name: &str) -> Option<f64> {
        if let Some(i) = study_keys.iter().position(|k| *k == name) {
            return Some(self.swept[i]);
        }
        if let Some(i) = MC_COLUMNS.iter().position(|m| *m == name) {
            return self.mc.get(i).copied().flatten();
        }
        METRICS
            .iter()
            .position(|m| *m == name)
            .and_then(|i| self.metrics[i])
    }
}

/// Evaluates every case at point `i` of the plan from the cold start: the rows a run writes
/// for the first point of a block ([`evaluate_block`]), so for every point of a study with
/// `[sweep] block = 1`; elsewhere they agree with the run's to the iteration's tolerance.
pub fn evaluate_point(study: &Study, plan: &Plan, i: usize) -> Vec<Row> {
    evaluate_run(study, plan, i..i + 1)
}

/// Evaluates every case at the points of block `b` of the plan ([`Plan::block`], of the
/// study's `[sweep] block` points), in order: each case's evaluation starts from the same
/// case's fixed points at the points before (extrapolated from up to eight of them,
/// [`WarmStart::predicted`], and on a grid corrected by the rows before in the block,
/// [`WarmStart::corrected`]; a row's first point from the first points of the rows before
/// it) where [`ridelab_model::evaluate_from`] admits that start, from the cold start at the
/// block's first point and at a point after one that did not converge. These are the rows
/// a run writes for the block, cases in study order.
pub fn evaluate_block(study: &Study, plan: &Plan, b: usize) -> Vec<Row> {
    evaluate_run(study, plan, plan.block(b))
}

/// The rows of the consecutive `points` of one block, each case's evaluation continuing
/// from its own at the points before: along the row of a grid ([`WarmStart::predicted`]),
/// corrected by the rows before inside the block ([`WarmStart::corrected`]).
fn evaluate_run(study: &Study, plan: &Plan, points: Range<usize>) -> Vec<Row> {
    // Per case, the fixed points of the points before (the oldest first), as many as the
    // prediction uses; emptied where a point does not converge.
    let mut starts: Vec<Vec<WarmStart>> = vec![Vec::new(); study.cases.len()];
    let mut rows = Vec::with_capacity(points.len() * study.cases.len());
    // On a grid whose rows are shorter than the block, per case the deviations of the
    // points of the rows before (the oldest first; `None` at a point that did not
    // converge), as many as the correction uses.
    let row_len = plan.row_len().filter(|&l| l < points.len());
    let kept = row_len.map_or(0, |l| (CROSS_ORDER + 1) * l);
    let mut deviations: Vec<VecDeque<Option<Deviation>>> =
        vec![VecDeque::with_capacity(kept); study.cases.len()];
    // Per case, the fixed points of the first points of the rows before (the oldest
    // first), which predict the first point of a row: the point before it ends the row
    // before, the far end of the last axis.
    let mut firsts: Vec<Vec<WarmStart>> = vec![Vec::new(); study.cases.len()];
    // The last evaluation's system, whose storage the next assembles its own in.
    let mut spare: Option<System> = None;
    let mut swept = Vec::new();
    for i in points {
        plan.point_into(i, &mut swept);
        let params = Plan::params_at(&study.base, &study.sweep.axes, &swept);
        let first = row_len.is_some_and(|l| i % l == 0);
        let cases = study.cases.iter().zip(&mut starts).zip(&mut deviations);
        for (((&case, history), devs), firsts) in cases.zip(&mut firsts) {
            let case_params = case.params(&params);
            let along = WarmStart::predicted(if first { firsts } else { history }, &case_params);
            let corrected = match (row_len, &along) {
                (Some(l), Some(start)) if !first => {
                    // The points 1, 2, .. rows before, while they converged.
                    let above: Vec<&Deviation> = (1..=CROSS_ORDER + 1)
                        .map_while(|k| devs.len().checked_sub(k * l).and_then(|j| devs[j].as_ref()))
                        .collect();
                    WarmStart::corrected(start, &case_params, &above)
                }
                _ => None,
            };
            let from = corrected.as_ref().or(along.as_ref());
            let (row, next, system) =
                evaluate_case(study, i, &swept, &params, case, from, spare.take());
            spare = system;
            if row_len.is_some() {
                if devs.len() == kept {
                    devs.pop_front();
                }
                devs.push_back(next.as_ref().map(|n| n.deviation(along.as_ref())));
            }
            if first {
                keep(firsts, next.clone());
            }
            keep(history, next);
            rows.push(row);
        }
    }
    rows
}

/// Appends a point's fixed point to a `history` of as many as the prediction uses (the
/// oldest first), or empties it where the point did not converge.
fn keep(history: &mut Vec<WarmStart>, next: Option<WarmStart>) {
    match next {
        Some(next) => {
            if history.len() > PREDICTION_ORDER {
                history.remove(0);
            }
            history.push(next);
        }
        None => history.clear(),
    }
}

/// The row of `case` at point `i` (swept values `swept`, parameters `params`) evaluated
/// from `from` (its system assembled in `spare`, [`evaluate_from_in`]), the start it gives
/// the next point (`None` unless it converged) and the evaluation's system.
fn evaluate_case(
    study: &Study,
    i: usize,
    swept: &[f64],
    params: &Params,
    case: Case,
    from: Option<&WarmStart>,
    spare: Option<System>,
) -> (Row, Option<WarmStart>, Option<System>) {
    let mut metrics = [None; METRICS.len()];
    let mut mc = if study.monte_carlo.is_some() {
        vec![None; MC_COLUMNS.len()]
    } else {
        Vec::new()
    };
    let mut mc_error = None;
    let mut next = None;
    let mut system = None;
    let error = match evaluate_from_in(
        &case.params(params),
        case.control,
        case.model,
        &study.settings,
        from,
        spare,
    ) {
        Ok(e) => {
            if let Some(m) = study.monte_carlo.as_ref().filter(|m| m.covers(i, case)) {
                if e.report.converged() {
                    match simulate_row(m, i, case, &e) {
                        Ok(mut values) => {
                            let named = e.named_values();
                            for (k, q) in ridelab_sim::QUANTITIES[..4].iter().enumerate() {
                                let el = named.iter().find(|(n, _)| n == q).and_then(|v| v.1);
                                let estimate = values[2 * k];
                                values.push(match (el, estimate) {
                                    (Some(el), Some(mc)) if el != 0.0 => Some(mc / el - 1.0),
                                    _ => None,
                                });
                            }
                            mc = values;
                        }
                        Err(message) => mc_error = Some(message),
                    }
                } else {
                    mc_error = Some(
                        "not simulated: the equivalent linearization did not converge".to_string(),
                    );
                }
            }
            for (slot, (_, v)) in metrics.iter_mut().zip(e.named_values()) {
                *slot = v;
            }
            metrics[NAMED] = Some(e.report.iterations as f64);
            metrics[NAMED + 1] = Some(if e.report.converged() { 1.0 } else { 0.0 });
            let change = e.report.last_change();
            metrics[NAMED + 2] = change.is_finite().then_some(change);
            // A non-finite metric would be a defect upstream; never let it reach a table
            // (nor the next point's start).
            let error = if metrics.iter().flatten().any(|v| !v.is_finite()) {
                metrics = [None; METRICS.len()];
                Some("non-finite result".to_string())
            } else {
                next = WarmStart::of(&e);
                None
            };
            system = Some(e.system);
            error
        }
        // One line per row, whatever the message: checkpoints and merges read results.csv
        // line by line.
        Err(e) => Some(e.to_string().replace(['\n', '\r'], " ")),
    };
    if error.is_some() && metrics[NAMED + 1].is_none() {
        metrics[NAMED + 1] = Some(0.0);
    }
    let row = Row {
        point: i,
        case,
        swept: swept.to_vec(),
        metrics,
        error,
        mc,
        mc_error,
    };
    (row, next, system)
}

/// The simulated [`MC_COLUMNS`] values of one row (estimates and half-widths), or the
/// simulator's message in one line.
fn simulate_row(
    m: &MonteCarlo,
    point: usize,
    case: Case,
    e: &ridelab_model::Evaluation,
) -> Result<Vec<Option<f64>>, String> {
    let settings = ridelab_sim::Settings {
        seed: m.seed_of(point, case),
        ..m.settings.clone()
    };
    let sim = ridelab_sim::simulate(e, &settings, &|_| {})
        .map_err(|e| e.to_string().replace(['\n', '\r'], " "))?;
    let values: Vec<Option<f64>> = sim
        .statistics
        .all()
        .iter()
        .flat_map(|q| [Some(q.rms), Some(q.ci95)])
        .collect();
    if values.iter().flatten().any(|v| !v.is_finite()) {
        return Err("non-finite simulation result".to_string());
    }
    Ok(values)
}

/// The rows a run writes for the given points, in the order of `points`, cases in study
/// order, whatever the number of threads: the blocks they lie in are evaluated in parallel,
/// each from its first point up to the last of `points` in it ([`evaluate_block`]).
pub fn evaluate_points(study: &Study, plan: &Plan, points: &[usize]) -> Vec<Row> {
    let mut ends: BTreeMap<usize, usize> = BTreeMap::new();
    for &p in points {
        let end = ends.entry(plan.block_of(p)).or_insert(p);
        *end = (*end).max(p);
    }
    let ends: Vec<(usize, usize)> = ends.into_iter().collect();
    let blocks: BTreeMap<usize, Vec<Row>> = ends
        .par_iter()
        .map(|&(b, last)| (b, evaluate_run(study, plan, plan.block(b).start..last + 1)))
        .collect::<Vec<_>>()
        .into_iter()
        .collect();
    let cases = study.cases.len();
    points
        .iter()
        .flat_map(|&p| {
            let b = plan.block_of(p);
            let at = (p - plan.block(b).start) * cases;
            blocks[&b][at..at + cases].iter().cloned()
        })
        .collect()
}

/// The header of results.csv: `point`, the swept keys, `control`, `model`, the metrics,
/// `error`.
pub fn header(study: &Study) -> Vec<String> {
    let mut h = vec!["point".to_string()];
    h.extend(study.swept_keys().iter().map(|k| k.to_string()));
    h.push("control".into());
    h.push("model".into());
    h.extend(METRICS.iter().map(|m| m.to_string()));
    if study.monte_carlo.is_some() {
        h.extend(MC_COLUMNS.iter().map(|m| m.to_string()));
        h.push("mc_error".into());
    }
    h.push("error".into());
    h
}

/// A number in the shortest decimal form that reads back to the same bits.
pub fn format_number(x: f64) -> String {
    let mut s = String::new();
    write_number(&mut s, x);
    s
}

/// [`format_number`] appended to `out`: plain decimal (Rust's `Display`) for zero and
/// magnitudes in [1e-4, 1e15), else scientific (`LowerExp`). The shortest digits come from
/// zmij, laid out as Rust lays them out, where they are Rust's: zmij and Rust choose the
/// same shortest, closest digits except where two are equally close (Rust rounds such a
/// tie up), and such a tie needs an exact decimal expansion of at most 18 significant
/// digits, which [`tie_free`] rules out; other values take Rust's formatting.
fn write_number(out: &mut String, x: f64) {
    use std::fmt::Write;
    let plain = x == 0.0 || (1e-4..1e15).contains(&x.abs());
    if !x.is_finite() || !tie_free(x) {
        // Writing to a String cannot fail.
        let _ = if plain {
            write!(out, "{x}")
        } else {
            write!(out, "{x:e}")
        };
        return;
    }
    let mut buffer = zmij::Buffer::new();
    let formatted = buffer.format_finite(x);
    // Where zmij's layout is already Rust's (most numbers): zmij writes decimals for
    // magnitudes in [1e-5, 1e16), with `.0` after an integer, and `d.ddde-N` or
    // `d.ddde+N` beyond (Rust writes no `+`).
    // The exponent, when there is one, is the last two to four characters, after an `e`
    // (`e-5`, `e+16`, `e-308`): looked for there alone.
    let bytes = formatted.as_bytes();
    let marker = (bytes.len().saturating_sub(5)..bytes.len().saturating_sub(2))
        .rev()
        .find(|&i| bytes[i] == b'e');
    if plain && marker.is_none() {
        out.push_str(formatted.strip_suffix(".0").unwrap_or(formatted));
        return;
    }
    if let (false, Some(e)) = (plain, marker) {
        match bytes[e + 1] {
            b'+' => {
                out.push_str(&formatted[..=e]);
                out.push_str(&formatted[e + 2..]);
            }
            _ => out.push_str(formatted),
        }
        return;
    }
    let text = formatted.as_bytes();
    let (negative, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    // zmij writes `d.ddd`, `ddd.d`, `0.000ddd` or `d.ddde-N` (`e+N`): its digits and the
    // position of the decimal point in them.
    let (mantissa, exponent) = match text.iter().position(|&b| b == b'e') {
        Some(i) => {
            let (sign, digits) = match &text[i + 1..] {
                [b'-', rest @ ..] => (-1, rest),
                [b'+', rest @ ..] => (1, rest),
                rest => (1, rest),
            };
            let e = digits
                .iter()
                .fold(0_i32, |e, &d| 10 * e + i32::from(d - b'0'));
            (&text[..i], sign * e)
        }
        None => (text, 0),
    };
    let mut digits = [0_u8; 32];
    let (mut count, mut point) = (0, None);
    for &b in mantissa {
        if b == b'.' {
            point = Some(count);
        } else {
            digits[count] = b;
            count += 1;
        }
    }
    let mut point = point.unwrap_or(count) as i32 + exponent;
    let mut start = 0;
    while start + 1 < count && digits[start] == b'0' {
        start += 1;
        point -= 1;
    }
    let mut end = count;
    while end > start + 1 && digits[end - 1] == b'0' {
        end -= 1;
    }
    let digits = std::str::from_utf8(&digits[start..end]).unwrap_or("0");
    if negative {
        out.push('-');
    }
    if digits == "0" {
        out.push('0');
    } else if plain {
        if point <= 0 {
            out.push_str("0.");
            out.extend(std::iter::repeat_n('0', point.unsigned_abs() as usize));
            out.push_str(digits);
        } else if point as usize >= digits.len() {
            out.push_str(digits);
            out.extend(std::iter::repeat_n('0', point as usize - digits.len()));
        } else {
            out.push_str(&digits[..point as usize]);
            out.push('.');
            out.push_str(&digits[point as usize..]);
        }
    } else {
        out.push_str(&digits[..1]);
        if digits.len() > 1 {
            out.push('.');
            out.push_str(&digits[1..]);
        }
        let _ = write!(out, "e{}", point - 1);
    }
}

/// Whether no two shortest decimal forms of `x` are equally close to it: true when the
/// exact decimal expansion of `x` has at least 19 significant digits, or `x` is an integer
/// below 2^53 (whose shortest form is exact).
fn tie_free(x: f64) -> bool {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1_u64 << 52) - 1);
    let (m, e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1_u64 << 52), biased - 1075)
    };
    if m == 0 {
        return true;
    }
    let zeros = m.trailing_zeros();
    let (m, e) = (m >> zeros, e + zeros as i32);
    if e >= 0 {
        return x.abs() < 9_007_199_254_740_992.0;
    }
    // x = m 5^k / 10^k: its significant digits are those of m 5^k (m odd).
    let k = e.unsigned_abs();
    k >= 26 || u128::from(m) * 5_u128.pow(k) >= 1_000_000_000_000_000_000
}

/// The cells of one row, in [`header`] order.
pub fn record(row: &Row) -> Vec<String> {
    let mut r = Vec::with_capacity(row.swept.len() + METRICS.len() + 4);
    cells(row, &mut String::new(), |cell, _| r.push(cell.to_string()));
    r
}

/// Hands each cell of `row` to `cell`, in [`header`] order, formatted in `buf`, with
/// whether it is text (a name or a message, which may need quotes) rather than a number.
fn cells(row: &Row, buf: &mut String, mut cell: impl FnMut(&str, bool)) {
    let number = |buf: &mut String, v: Option<f64>| {
        buf.clear();
        if let Some(v) = v {
            write_number(buf, v);
        }
    };
    buf.clear();
    push_integer(buf, row.point as u64);
    cell(buf, false);
    for &v in &row.swept {
        number(buf, Some(v));
        cell(buf, false);
    }
    cell(row.case.control_name(), true);
    cell(row.case.model.name(), true);
    for (i, m) in row.metrics.iter().enumerate() {
        match m {
            Some(v) if (NAMED..NAMED + 2).contains(&i) => {
                buf.clear();
                push_integer(buf, *v as u64);
            }
            _ => number(buf, *m),
        }
        cell(buf, false);
    }
    if !row.mc.is_empty() {
        for &m in &row.mc {
            number(buf, m);
            cell(buf, false);
        }
        cell(row.mc_error.as_deref().unwrap_or_default(), true);
    }
    cell(row.error.as_deref().unwrap_or_default(), true);
}

/// Appends the decimal digits of `n` (as `Display` writes them), without a formatter.
fn push_integer(out: &mut String, mut n: u64) {
    let mut digits = [0_u8; 20];
    let mut start = digits.len();
    loop {
        start -= 1;
        digits[start] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    for &d in &digits[start..] {
        out.push(char::from(d));
    }
}

/// CSV text of rows without the header, one line each, as the `csv` crate writes them by
/// default (a cell is quoted, its quotes doubled, when it holds a comma, a quote or a line
/// break; `\n` ends a line), without its writer: this runs once per design point, where
/// the writer's buffering and per-byte state machine cost more than the point's numbers.
pub fn write_rows(rows: &[Row]) -> Vec<u8> {
    let mut out = Vec::with_capacity(512 * rows.len());
    let mut buf = String::new();
    for row in rows {
        let mut first = true;
        cells(row, &mut buf, |cell, text| {
            if !first {
                out.push(b',');
            }
            first = false;
            // A number never needs quotes.
            if text {
                push_cell(&mut out, cell);
            } else {
                out.extend_from_slice(cell.as_bytes());
            }
        });
        out.push(b'\n');
    }
    out
}

/// Appends one cell, quoted where the `csv` crate's writer quotes it
/// (`QuoteStyle::Necessary`).
fn push_cell(out: &mut Vec<u8>, cell: &str) {
    let bytes = cell.as_bytes();
    if !bytes
        .iter()
        .any(|b| matches!(b, b',' | b'"' | b'\n' | b'\r'))
    {
        out.extend_from_slice(bytes);
        return;
    }
    out.push(b'"');
    for &b in bytes {
        if b == b'"' {
            out.push(b'"');
        }
        out.push(b);
    }
    out.push(b'"');
}

/// The complete results.csv: header and rows.
pub fn write_table(study: &Study, rows: &[Row]) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let _ = w.write_record(header(study));
    let mut out = w.into_inner().unwrap_or_default();
    out.extend(write_rows(rows));
    out
}

/// Reads rows written by [`write_rows`] / [`write_table`] back. With `header`, the first
/// line must be the study's header. With `lenient`, a last line without its newline (a
/// write cut short) is dropped instead of being an error.
///
/// # Errors
///
/// [`StudyError::Results`] naming the line for a header of another study, a cell that does
/// not parse or a point outside the plan.
pub fn read_rows(
    study: &Study,
    plan: &Plan,
    file: &str,
    bytes: &[u8],
    has_header: bool,
    lenient: bool,
) -> Result<Vec<Row>, StudyError> {
    read_rows_from_line(study, plan, file, bytes, has_header, lenient, 1)
}

/// [`read_rows`] of text that starts at line `first_line` of `file` (for messages).
pub(crate) fn read_rows_from_line(
    study: &Study,
    plan: &Plan,
    file: &str,
    bytes: &[u8],
    has_header: bool,
    lenient: bool,
    first_line: usize,
) -> Result<Vec<Row>, StudyError> {
    let err = |line: usize, message: String| StudyError::Results {
        file: file.to_string(),
        message: format!("line {line}: {message}"),
    };
    let mut bytes = bytes;
    if lenient {
        if let Some(end) = bytes.iter().rposition(|&b| b == b'\n') {
            bytes = &bytes[..=end];
        } else {
            bytes = &[];
        }
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(bytes);
    let expected = header(study);
    let width = expected.len();
    let keys = study.swept_keys();
    let mut rows = Vec::new();
    for (n, record) in reader.records().enumerate() {
        let line = n + first_line;
        let record = record.map_err(|e| err(line, e.to_string()))?;
        if has_header && n == 0 {
            let got: Vec<&str> = record.iter().collect();
            if got != expected.iter().map(String::as_str).collect::<Vec<_>>() {
                return Err(err(line, "the columns are not those of this study".into()));
            }
            continue;
        }
        if record.len() != width {
            return Err(err(
                line,
                format!("expected {width} cells, got {}", record.len()),
            ));
        }
        let num = |j: usize| -> Result<f64, StudyError> {
            record[j]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(
                        line,
                        format!("column `{}`: {:?} is not a number", expected[j], &record[j]),
                    )
                })
        };
        let point: usize = record[0]
            .parse()
            .ok()
            .filter(|&p| p < plan.len())
            .ok_or_else(|| {
                err(
                    line,
                    format!("point {:?} is not a point of the plan", &record[0]),
                )
            })?;
        let mut swept = Vec::with_capacity(keys.len());
        for j in 0..keys.len() {
            swept.push(num(1 + j)?);
        }
        if swept != plan.point(point) {
            return Err(err(
                line,
                format!("the swept values of point {point} differ from the plan"),
            ));
        }
        let c = 1 + keys.len();
        let case = Case::parse(&format!("{} {}", &record[c], &record[c + 1]))
            .filter(|case| study.cases.contains(case))
            .ok_or_else(|| {
                err(
                    line,
                    format!("unknown case {:?} {:?}", &record[c], &record[c + 1]),
                )
            })?;
        let mut metrics = [None; METRICS.len()];
        for (i, slot) in metrics.iter_mut().enumerate() {
            let j = c + 2 + i;
            if !record[j].is_empty() {
                *slot = Some(num(j)?);
            }
        }
        let mut mc = Vec::new();
        let mut mc_error = None;
        if study.monte_carlo.is_some() {
            let first = c + 2 + METRICS.len();
            for j in first..first + MC_COLUMNS.len() {
                mc.push(if record[j].is_empty() {
                    None
                } else {
                    Some(num(j)?)
                });
            }
            let j = first + MC_COLUMNS.len();
            mc_error = (!record[j].is_empty()).then(|| record[j].to_string());
        }
        let error = (!record[width - 1].is_empty()).then(|| record[width - 1].to_string());
        rows.push(Row {
            point,
            case,
            swept,
            metrics,
            error,
            mc,
            mc_error,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod display_tests {
    use super::*;

    #[test]
    fn values_in_legends_have_symbols_units_and_few_digits() {
        assert_eq!(describe_value("road.velocity", 10.0), "V = 10 m/s");
        assert_eq!(describe_value("weights.rho3", 1e4), "ρ3 = 10000");
        assert_eq!(describe_value("hysteresis.gamma", 0.5), "γ = 0.5 1/mⁿ");
        // For reading, a derived value is rounded; a typed one is kept whole.
        let derived = describe_value("road.variance", 1.0527578027828651e-5);
        assert_eq!(derived, "σ² = 1.0527578027828651e-5 m² (ISO 8608 A)");
        assert_eq!(
            shorten_values(&format!(
                "{derived}, {}",
                describe_value("weights.rho2", 1e3)
            )),
            "σ² = 1.053e-5 m² (ISO 8608 A), ρ2 = 1000"
        );
        // The class a variance is (at the default roughness), and only that.
        let c = ridelab_model::road::iso_8608_variance("C", 0.15).unwrap();
        assert!(describe_value("road.variance", c).ends_with("(ISO 8608 C)"));
        assert_eq!(describe_value("road.variance", 9e-6), "σ² = 9e-6 m²");
        assert_eq!(
            describe_value("vehicle.damping", 1398.25),
            "c = 1398.25 N s/m"
        );
        assert_eq!(column_header("rms_stroke"), "stroke [mm]");
        assert_eq!(column_header("weights.rho2"), "ρ2 [–]");
        assert_eq!(
            display_label("rms_tyre_deflection"),
            "RMS tyre deflection [mm]"
        );
        assert_eq!(display_scale("mc_rms_stroke_ci95"), 1e3);
        assert_eq!(display_scale("rms_acceleration"), 1.0);
    }
}

#[cfg(test)]
mod row_tests {
    use super::*;
    use ridelab_model::{Comfort, Control, ModelKind};

    #[test]
    fn integers_are_written_as_display_writes_them() {
        for n in [
            0,
            1,
            9,
            10,
            99,
            100,
            12_345,
            4_000_000_007,
            u64::MAX - 1,
            u64::MAX,
        ] {
            let mut s = String::from("x");
            push_integer(&mut s, n);
            assert_eq!(s, format!("x{n}"));
        }
    }

    /// The lines are the `csv` crate's writer's, byte for byte: plain cells, cells with
    /// commas, quotes and line breaks (an error text), empty cells and Monte Carlo columns.
    #[test]
    fn rows_are_written_as_the_csv_writer_writes_them() {
        let texts = [
            None,
            Some(String::new()),
            Some("plain".to_string()),
            Some("a, b".to_string()),
            Some("say \"no\"".to_string()),
            Some("two\nlines\r\n".to_string()),
            Some("\"".to_string()),
        ];
        let mut rows = Vec::new();
        for (i, error) in texts.iter().enumerate() {
            for mc in [Vec::new(), vec![Some(0.25), None, Some(-1e-7)]] {
                let mut metrics = [None; METRICS.len()];
                for (j, m) in metrics.iter_mut().enumerate() {
                    if (i + j) % 3 != 0 {
                        *m = Some((j as f64 - 7.5) * 10f64.powi(j as i32 - 12));
                    }
                }
                metrics[NAMED] = Some(i as f64);
                metrics[NAMED + 1] = Some(1.0);
                rows.push(Row {
                    point: 1000 * i,
                    case: Case {
                        control: Control::Active,
                        model: ModelKind::Nonlinear,
                        comfort: Comfort::Raw,
                    },
                    swept: vec![0.1 * i as f64, -3e20],
                    metrics,
                    error: error.clone(),
                    mc_error: (!mc.is_empty()).then(|| error.clone()).flatten(),
                    mc,
                });
            }
        }
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .flexible(true)
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        for row in &rows {
            w.write_record(record(row)).unwrap();
        }
        let expected = w.into_inner().unwrap();
        let written = write_rows(&rows);
        assert_eq!(
            String::from_utf8(written).unwrap(),
            String::from_utf8(expected).unwrap()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::format_number;

    /// Rust's own layout of the shortest digits, which results.csv has always used.
    fn rust(x: f64) -> String {
        if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
            format!("{x}")
        } else {
            format!("{x:e}")
        }
    }

    /// The same bytes as Rust's formatting: edge values, random bit patterns, values of
    /// the results' range, and dyadic values with few significant bits, where two shortest
    /// forms can be equally close (Rust rounds those ties up, a shortest-digit algorithm
    /// may not). Checked once on 40 million values when zmij replaced ryu.
    #[test]
    fn numbers_are_formatted_as_rust_formats_them() {
        let edges = [
            0.0,
            -0.0,
            1e-4,
            -1e-4,
            0.000_099_999_999_999_999_99,
            1e15,
            999_999_999_999_999.9,
            1.0,
            100.0,
            1e-5,
            5e-324,
            -5e-324,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            123_456_789_012_345.6,
            0.1,
            1.5e-7,
            -2.5,
            1e21,
            1e22,
            28_413_593_792_411.0 + 0.0625, // a tie at 17 digits
            9_007_199_254_740_993.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for x in edges {
            assert_eq!(format_number(x), rust(x), "{x:?}");
        }
        let mut state = 0x9E37_79B9_7F4A_7C15_u64;
        for i in 0..400_000_u64 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let bits = match i % 4 {
                0 => state,
                1 => {
                    let e = (state >> 52) % 200;
                    ((e + 1023 - 100) << 52) | (state & ((1 << 52) - 1)) | (state >> 63 << 63)
                }
                2 => {
                    let e = (state >> 52) % 120;
                    let keep = ((1_u64 << 52) - 1) ^ ((1_u64 << ((state >> 40) % 52)) - 1);
                    ((e + 1023 - 60) << 52) | (state & keep)
                }
                _ => (((state >> 20) as f64) * 0.0625).to_bits(),
            };
            let x = f64::from_bits(bits);
            assert_eq!(format_number(x), rust(x), "{x:?}");
        }
    }
}
