//! Result rows: evaluating the points of a plan (in parallel, independent of the thread
//! count), and the results.csv format, written and read back bit for bit.

use rayon::prelude::*;
use ridelab_model::{evaluate, Params};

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

/// Evaluates every case at point `i` of the plan.
pub fn evaluate_point(study: &Study, plan: &Plan, i: usize) -> Vec<Row> {
    let params: Params = plan.params(&study.base, &study.sweep.axes, i);
    study
        .cases
        .iter()
        .map(|&case| {
            let mut metrics = [None; METRICS.len()];
            let mut mc = if study.monte_carlo.is_some() {
                vec![None; MC_COLUMNS.len()]
            } else {
                Vec::new()
            };
            let mut mc_error = None;
            let error = match evaluate(
                &case.params(&params),
                case.control,
                case.model,
                &study.settings,
            ) {
                Ok(e) => {
                    if let Some(m) = study.monte_carlo.as_ref().filter(|m| m.covers(i, case)) {
                        if e.report.converged() {
                            match simulate_row(m, i, case, &e) {
                                Ok(mut values) => {
                                    let named = e.named_values();
                                    for (k, q) in ridelab_sim::QUANTITIES[..4].iter().enumerate() {
                                        let el =
                                            named.iter().find(|(n, _)| n == q).and_then(|v| v.1);
                                        let estimate = values[2 * k];
                                        values.push(match (el, estimate) {
                                            (Some(el), Some(mc)) if el != 0.0 => {
                                                Some(mc / el - 1.0)
                                            }
                                            _ => None,
                                        });
                                    }
                                    mc = values;
                                }
                                Err(message) => mc_error = Some(message),
                            }
                        } else {
                            mc_error = Some(
                                "not simulated: the equivalent linearization did not converge"
                                    .to_string(),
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
                    // A non-finite metric would be a defect upstream; never let it
                    // reach a table.
                    if metrics.iter().flatten().any(|v| !v.is_finite()) {
                        metrics = [None; METRICS.len()];
                        Some("non-finite result".to_string())
                    } else {
                        None
                    }
                }
                // One line per row, whatever the message: checkpoints and merges read
                // results.csv line by line.
                Err(e) => Some(e.to_string().replace(['\n', '\r'], " ")),
            };
            if error.is_some() && metrics[NAMED + 1].is_none() {
                metrics[NAMED + 1] = Some(0.0);
            }
            Row {
                point: i,
                case,
                swept: plan.point(i),
                metrics,
                error,
                mc,
                mc_error,
            }
        })
        .collect()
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

/// Evaluates the given points in parallel; the rows come back in the order of `points`,
/// cases in study order, whatever the number of threads.
pub fn evaluate_points(study: &Study, plan: &Plan, points: &[usize]) -> Vec<Row> {
    points
        .par_iter()
        .map(|&i| evaluate_point(study, plan, i))
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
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
/// ryu, laid out as Rust lays them out, where they are Rust's: ryu and Rust choose the
/// same shortest, closest digits except where two are equally close (Rust rounds such a
/// tie up, ryu to even), and such a tie needs an exact decimal expansion of at most 18
/// significant digits, which [`tie_free`] rules out; other values take Rust's formatting.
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
    let mut buffer = ryu::Buffer::new();
    let text = buffer.format_finite(x).as_bytes();
    let (negative, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    // ryu writes `d.ddd`, `ddd.d`, `0.000ddd` or `d.ddde-N`: its digits and the position
    // of the decimal point in them.
    let (mantissa, exponent) = match text.iter().position(|&b| b == b'e') {
        Some(i) => {
            let (sign, digits) = match &text[i + 1..] {
                [b'-', rest @ ..] => (-1, rest),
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
    cells(row, &mut String::new(), |cell| r.push(cell.to_string()));
    r
}

/// Hands each cell of `row` to `cell`, in [`header`] order, formatted in `buf`.
fn cells(row: &Row, buf: &mut String, mut cell: impl FnMut(&str)) {
    use std::fmt::Write;
    let number = |buf: &mut String, v: Option<f64>| {
        buf.clear();
        if let Some(v) = v {
            write_number(buf, v);
        }
    };
    buf.clear();
    // Writing to a String cannot fail.
    let _ = write!(buf, "{}", row.point);
    cell(buf);
    for &v in &row.swept {
        number(buf, Some(v));
        cell(buf);
    }
    cell(row.case.control_name());
    cell(row.case.model.name());
    for (i, m) in row.metrics.iter().enumerate() {
        match m {
            Some(v) if (NAMED..NAMED + 2).contains(&i) => {
                buf.clear();
                let _ = write!(buf, "{}", *v as u64);
            }
            _ => number(buf, *m),
        }
        cell(buf);
    }
    if !row.mc.is_empty() {
        for &m in &row.mc {
            number(buf, m);
            cell(buf);
        }
        cell(row.mc_error.as_deref().unwrap_or_default());
    }
    cell(row.error.as_deref().unwrap_or_default());
}

/// CSV text of rows without the header, one line each.
pub fn write_rows(rows: &[Row]) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let mut buf = String::new();
    for row in rows {
        // Writing to a Vec cannot fail.
        cells(row, &mut buf, |cell| {
            let _ = w.write_field(cell);
        });
        let _ = w.write_record(None::<&[u8]>);
    }
    w.into_inner().unwrap_or_default()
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
    /// forms can be equally close (Rust rounds those ties up, ryu to even).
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
