//! Axis scales, ranges and ticks for the Cartesian figures. Everything is computed in "plot
//! space" (the value itself on a linear axis, its base-10 logarithm on a log axis), so the
//! drawing code handles both scales with one linear coordinate type and this module alone
//! knows about logarithms. Ticks carry their label text, computed once from the exact tick
//! value rather than re-derived from a rounded pixel position.

use std::ops::Range;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};

use crate::ReportError;

/// Fraction of the data span added on each side, so that markers at the extremes are not
/// cut in half by the frame.
const PAD_FRACTION: f64 = 0.05;
/// Major ticks a linear axis aims for; the 1-2-5 step nearest `span / TARGET_TICKS` wins,
/// which gives between about 3 and 8 labelled ticks.
const TARGET_TICKS: f64 = 5.0;
/// Most labelled decades on a log axis; wider ranges label every second (third, ...) one.
const MAX_DECADE_TICKS: i64 = 8;
/// A log axis spanning at most this many decades gets light grid lines at 2..9 x 10^k.
const MAX_MINOR_DECADES: f64 = 6.0;
/// Outside 10^-3 ..= 10^6 plain decimals get long; such numbers are written as m×10ᵏ.
const PLAIN_MIN_EXP: i32 = -3;
const PLAIN_MAX_EXP: i32 = 5;
/// Upper bound on the ticks of any axis, which only precision loss (a span far below the
/// magnitude of the values) could otherwise exceed.
const MAX_TICKS: i64 = 50;

/// How data values map to plot space.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scale {
    Linear,
    Log,
}

impl Scale {
    pub(crate) fn from_log(log: bool) -> Self {
        if log {
            Scale::Log
        } else {
            Scale::Linear
        }
    }

    /// The plot-space coordinate of `v`, or `None` for a value the scale cannot show
    /// (non-finite, or non-positive on a log axis).
    pub(crate) fn forward(self, v: f64) -> Option<f64> {
        match self {
            Scale::Linear => v.is_finite().then_some(v),
            Scale::Log => (v.is_finite() && v > 0.0).then(|| v.log10()),
        }
    }
}

/// A fitted axis: its plot-space range, labelled ticks and unlabelled grid lines.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Axis {
    pub(crate) scale: Scale,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) ticks: Vec<(f64, String)>,
    pub(crate) minor: Vec<f64>,
}

impl Axis {
    /// Fits an axis to the values the scale can show; the others are ignored. With no such
    /// value the axis spans 0..1 (1..10 on a log axis). `pad` widens the range by
    /// [`PAD_FRACTION`] on each side.
    pub(crate) fn fit(
        name: &'static str,
        scale: Scale,
        values: impl IntoIterator<Item = f64>,
        pad: bool,
    ) -> Result<Axis, ReportError> {
        let plot = values.into_iter().filter_map(|v| scale.forward(v));
        Axis::fit_plot_space(name, scale, plot, pad)
    }

    /// Like [`fit`](Self::fit), for values already in plot space (and all showable).
    pub(crate) fn fit_plot_space(
        name: &'static str,
        scale: Scale,
        values: impl IntoIterator<Item = f64>,
        pad: bool,
    ) -> Result<Axis, ReportError> {
        let mut range: Option<(f64, f64)> = None;
        for t in values.into_iter().filter(|t| t.is_finite()) {
            range = Some(match range {
                None => (t, t),
                Some((lo, hi)) => (lo.min(t), hi.max(t)),
            });
        }
        // Without data there is nothing to keep clear of the frame, so no padding either.
        let pad = pad && range.is_some();
        let (mut lo, mut hi) = range.unwrap_or((0.0, 1.0));
        if !(hi - lo).is_finite() {
            return Err(ReportError::RangeOverflow { axis: name, lo, hi });
        }
        if hi == lo {
            // A single value (or a constant series) still needs a non-empty range; half a
            // decade on a log axis, a tenth of the value (or one unit at zero) otherwise.
            let half = match scale {
                Scale::Log => 0.5,
                // A tenth of a subnormal value can round to zero and leave the range empty.
                Scale::Linear if lo.abs() < f64::MIN_POSITIVE => 1.0,
                Scale::Linear => 0.1 * lo.abs(),
            };
            lo -= half;
            hi += half;
        } else if pad {
            let margin = PAD_FRACTION * (hi - lo);
            lo -= margin;
            hi += margin;
        }
        if !(lo.is_finite() && hi.is_finite() && (hi - lo).is_finite()) {
            return Err(ReportError::RangeOverflow { axis: name, lo, hi });
        }
        let (ticks, minor) = match scale {
            Scale::Linear => (linear_ticks(lo, hi), Vec::new()),
            Scale::Log => log_ticks(lo, hi),
        };
        Ok(Axis {
            scale,
            lo,
            hi,
            ticks,
            minor,
        })
    }

    /// The label of the tick nearest to the plot-space value `t`. The mesh asks for labels
    /// by position only, so this maps each position back to the text computed with it.
    pub(crate) fn label_at(&self, t: f64) -> String {
        self.ticks
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .map(|(_, label)| label.clone())
            .unwrap_or_default()
    }

    /// An axis over `lo..hi` without ticks or grid, for frames that only place things.
    pub(crate) fn bare(lo: f64, hi: f64) -> Axis {
        Axis {
            scale: Scale::Linear,
            lo,
            hi,
            ticks: Vec::new(),
            minor: Vec::new(),
        }
    }

    pub(crate) fn tick_positions(&self) -> Vec<f64> {
        self.ticks.iter().map(|(t, _)| *t).collect()
    }

    /// Where the plot-space value `t` sits between the ends of the axis: 0 at `lo`, 1 at `hi`.
    pub(crate) fn fraction(&self, t: f64) -> f64 {
        (t - self.lo) / (self.hi - self.lo)
    }
}

/// The axis as a plotters coordinate: a linear map of plot space onto pixels, whose grid
/// lines are the ticks (bold) and the minor positions (light), and whose labels are the
/// tick texts.
impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let pixels = f64::from(limit.1 - limit.0);
        // The float-to-int cast saturates, so a far outlier lands on the edge, not in UB.
        (f64::from(limit.0) + self.fraction(*value) * pixels).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.tick_positions()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format_ext(&self, value: &f64) -> String {
        self.label_at(*value)
    }
}

/// Significant digits of values printed on their own, such as the ends of a parallel axis.
const SIGNIFICANT: i32 = 4;

/// A single value with four significant digits and no trailing zeros, in m×10ᵏ form
/// outside 10⁻³ ..= 10⁶; a dash for a value that is not finite. For tooltips and text.
pub fn format_value(v: f64) -> String {
    format_styled(v, needs_power(v))
}

/// Whether `v` is outside the range written as plain decimals.
pub(crate) fn needs_power(v: f64) -> bool {
    v.is_finite() && v != 0.0 && !(PLAIN_MIN_EXP..=PLAIN_MAX_EXP).contains(&exponent(v))
}

fn exponent(v: f64) -> i32 {
    v.abs().log10().floor() as i32
}

/// [`format_value`] in the style of the axis it labels: plain decimals, or m×10ᵏ when
/// `power` (so that all labels of one axis read alike).
pub(crate) fn format_styled(v: f64, power: bool) -> String {
    if !v.is_finite() {
        return "–".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let exp = exponent(v);
    if !power {
        let decimals = (SIGNIFICANT - 1 - exp).max(0) as usize;
        trim_zeros(format!("{v:.decimals$}"))
    } else {
        let decimals = (SIGNIFICANT - 1) as usize;
        let mut mantissa = trim_zeros(format!("{:.decimals$}", v / 10f64.powi(exp)));
        let mut exp = exp;
        // 9.99996 rounds up to 10: one decade more.
        if mantissa.trim_start_matches('-') == "10" {
            mantissa = mantissa.replace("10", "1");
            exp += 1;
        }
        match mantissa.as_str() {
            "1" => format!("10{}", superscript(exp)),
            "-1" => format!("-10{}", superscript(exp)),
            _ => format!("{mantissa}×10{}", superscript(exp)),
        }
    }
}

/// The values of one table column, written alike: whole numbers as such; values within
/// three decades of each other (and in 10⁻³ ..= 10⁵) with the decimals that give the
/// largest four significant digits; others with four significant digits in m×10ᵏ form. A
/// value that is not finite is a dash.
pub fn format_column(values: &[f64]) -> Vec<String> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let largest = finite.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let smallest = finite
        .iter()
        .filter(|v| **v != 0.0)
        .fold(f64::INFINITY, |m, v| m.min(v.abs()));
    let whole = finite.iter().all(|v| v.fract() == 0.0) && largest < 1e6;
    let fixed =
        (1e-3..1e5).contains(&largest) && (smallest.is_infinite() || largest / smallest < 1e3);
    values
        .iter()
        .map(|&v| {
            if !v.is_finite() {
                "–".to_string()
            } else if whole {
                format!("{v:.0}")
            } else if fixed {
                let decimals = (SIGNIFICANT - 1 - exponent(largest)).max(0) as usize;
                format!("{v:.decimals$}")
            } else {
                format_styled(v, v != 0.0)
            }
        })
        .collect()
}

fn trim_zeros(text: String) -> String {
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// The 1-2-5 multiple of a power of ten nearest to `raw` (geometrically).
fn nice_step(raw: f64) -> f64 {
    let base = 10f64.powf(raw.log10().floor());
    let m = raw / base;
    let nice = if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * base
}

/// Multiples of a 1-2-5 step between `lo` and `hi`, labelled with as many decimals as the
/// step needs.
fn linear_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let step = nice_step((hi - lo) / TARGET_TICKS);
    let first = (lo / step).ceil();
    let count = (hi / step).floor() - first;
    if !(step.is_normal() && count.is_finite()) {
        // A span at the very bottom of the f64 range has no representable 1-2-5 step;
        // labelling just the ends still tells the reader where the data are.
        return vec![(lo, format_value(lo)), (hi, format_value(hi))];
    }
    let count = count as i64;
    let magnitude = lo.abs().max(hi.abs());
    let mut ticks: Vec<(f64, String)> = Vec::new();
    for i in 0..=count.clamp(0, MAX_TICKS) {
        let t = (first + i as f64) * step;
        // Multiples of the step that should be zero come out as tiny residues of rounding.
        let t = if t.abs() < 1e-9 * step { 0.0 } else { t };
        let label = format_linear(t, step, magnitude);
        if ticks.last().is_none_or(|(_, last)| *last != label) {
            ticks.push((t, label));
        }
    }
    ticks
}

/// Ticks of a log axis between the plot-space bounds `lo` and `hi` (exponents): whole
/// decades when at least three fit, else 1-2-5 multiples of decades, else (a range of less
/// than about half a decade) linear ticks in value space.
fn log_ticks(lo: f64, hi: f64) -> (Vec<(f64, String)>, Vec<f64>) {
    let k_lo = lo.ceil() as i64;
    let k_hi = hi.floor() as i64;
    let decades = k_hi - k_lo + 1;
    // One style per axis: powers of ten for all ticks as soon as one needs it.
    let plain = |k: i64| (i64::from(PLAIN_MIN_EXP)..=i64::from(PLAIN_MAX_EXP)).contains(&k);
    if decades >= 3 {
        let stride = (decades + MAX_DECADE_TICKS - 1) / MAX_DECADE_TICKS;
        let kept: Vec<i64> = (k_lo..=k_hi)
            .filter(|k| k.rem_euclid(stride) == 0)
            .collect();
        let power = !kept.iter().all(|&k| plain(k));
        let ticks = kept
            .into_iter()
            .map(|k| (k as f64, format_power(1, k as i32, power)))
            .collect();
        let minor = if stride == 1 && hi - lo <= MAX_MINOR_DECADES {
            multiples(lo, hi, &[2, 3, 4, 5, 6, 7, 8, 9])
                .into_iter()
                .map(|(t, _, _)| t)
                .collect()
        } else {
            Vec::new()
        };
        return (ticks, minor);
    }
    let found = multiples(lo, hi, &[1, 2, 5]);
    let power = !found.iter().all(|&(_, _, k)| plain(i64::from(k)));
    let ticks: Vec<(f64, String)> = found
        .into_iter()
        .map(|(t, m, k)| (t, format_power(m, k, power)))
        .collect();
    if ticks.len() >= 3 {
        let minor = multiples(lo, hi, &[3, 4, 6, 7, 8, 9])
            .into_iter()
            .map(|(t, _, _)| t)
            .collect();
        return (ticks, minor);
    }
    let (v_lo, v_hi) = (10f64.powf(lo), 10f64.powf(hi));
    let ticks = linear_ticks(v_lo, v_hi)
        .into_iter()
        .filter(|(v, _)| *v > 0.0)
        .map(|(v, label)| (v.log10(), label))
        .collect();
    (ticks, Vec::new())
}

/// The values `m × 10^k` (for the given mantissas) whose exponent lies in `lo..=hi`, as
/// `(log10 value, m, k)`.
fn multiples(lo: f64, hi: f64, mantissas: &[u8]) -> Vec<(f64, u8, i32)> {
    let mut out = Vec::new();
    for k in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for &m in mantissas {
            let t = f64::from(m).log10() + f64::from(k);
            if (lo..=hi).contains(&t) {
                out.push((t, m, k));
            }
        }
    }
    out
}

/// A tick value of a linear axis, with the decimals its step needs; in m×10ᵏ form when the
/// axis's magnitude is outside the plain range.
fn format_linear(t: f64, step: f64, magnitude: f64) -> String {
    let step_exp = step.log10().floor() as i32;
    let mag_exp = magnitude.log10().floor() as i32;
    if magnitude > 0.0 && !(PLAIN_MIN_EXP..=PLAIN_MAX_EXP).contains(&mag_exp) {
        if t == 0.0 {
            return "0".to_string();
        }
        // One exponent for the whole axis, so that the mantissas compare at a glance.
        let decimals = (mag_exp - step_exp).clamp(0, 12) as usize;
        let mantissa = t / 10f64.powi(mag_exp);
        let text = format!("{mantissa:.decimals$}");
        return format!("{text}×10{}", superscript(mag_exp));
    }
    let decimals = (-step_exp).max(0) as usize;
    format!("{t:.decimals$}")
}

/// `m × 10^k` written plainly, or with `power` as "m×10ᵏ" (just "10ᵏ" for m = 1).
fn format_power(m: u8, k: i32, power: bool) -> String {
    if !power {
        let decimals = (-k).max(0) as usize;
        format!("{:.decimals$}", f64::from(m) * 10f64.powi(k))
    } else if m == 1 {
        format!("10{}", superscript(k))
    } else {
        format!("{m}×10{}", superscript(k))
    }
}

fn superscript(k: i32) -> String {
    k.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(axis: &Axis) -> Vec<&str> {
        axis.ticks.iter().map(|(_, l)| l.as_str()).collect()
    }

    #[test]
    fn nice_steps_are_one_two_five() {
        assert_eq!(nice_step(0.23), 0.2);
        assert_eq!(nice_step(4.0), 5.0);
        assert_eq!(nice_step(0.009), 0.01);
        assert_eq!(nice_step(120.0), 100.0);
    }

    #[test]
    fn linear_ticks_lie_inside_and_read_cleanly() {
        let axis = Axis::fit("x", Scale::Linear, [0.0, 1.0], false).unwrap();
        assert_eq!(labels(&axis), ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let axis = Axis::fit("x", Scale::Linear, [-3.0, 17.0], true).unwrap();
        assert!(axis
            .ticks
            .iter()
            .all(|(t, _)| (axis.lo..=axis.hi).contains(t)));
        assert_eq!(labels(&axis), ["0", "5", "10", "15"]);
    }

    #[test]
    fn large_and_small_magnitudes_use_powers_of_ten() {
        let axis = Axis::fit("x", Scale::Linear, [1.0e7, 5.0e7], false).unwrap();
        assert_eq!(labels(&axis)[0], "1×10⁷");
        let axis = Axis::fit("x", Scale::Linear, [1.0e-5, 3.0e-5], false).unwrap();
        assert!(labels(&axis).contains(&"2.0×10⁻⁵"), "{:?}", labels(&axis));
    }

    #[test]
    fn log_axis_labels_decades() {
        let axis = Axis::fit("x", Scale::Log, [0.1, 1000.0], false).unwrap();
        assert_eq!(labels(&axis), ["0.1", "1", "10", "100", "1000"]);
        assert!(!axis.minor.is_empty());
        let axis = Axis::fit("x", Scale::Log, [1e-9, 1e9], false).unwrap();
        assert!(axis.ticks.len() <= MAX_DECADE_TICKS as usize + 1);
        // One style for the whole axis, not "0.001, 1, 1000, 10⁶".
        assert_eq!(
            labels(&axis),
            ["10⁻⁹", "10⁻⁶", "10⁻³", "10⁰", "10³", "10⁶", "10⁹"]
        );
        let axis = Axis::fit("x", Scale::Log, [100.0, 1e6], false).unwrap();
        assert_eq!(labels(&axis), ["10²", "10³", "10⁴", "10⁵", "10⁶"]);
    }

    #[test]
    fn narrow_log_axis_falls_back_to_finer_ticks() {
        let axis = Axis::fit("x", Scale::Log, [1.5, 12.0], false).unwrap();
        assert_eq!(labels(&axis), ["2", "5", "10"]);
        let axis = Axis::fit("x", Scale::Log, [3.0, 4.0], false).unwrap();
        assert!(axis.ticks.len() >= 3, "{:?}", labels(&axis));
    }

    #[test]
    fn log_axis_ignores_non_positive_values() {
        let axis = Axis::fit("x", Scale::Log, [-1.0, 0.0, 10.0, 100.0], false).unwrap();
        assert_eq!((axis.lo, axis.hi), (1.0, 2.0));
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        let axis = Axis::fit("x", Scale::Linear, [2.0, 2.0], true).unwrap();
        assert!(axis.lo < 2.0 && axis.hi > 2.0);
        let axis = Axis::fit("x", Scale::Linear, [f64::NAN], true).unwrap();
        assert_eq!((axis.lo, axis.hi), (0.0, 1.0));
    }

    #[test]
    fn subnormal_data_still_give_a_usable_axis() {
        for values in [[5e-324, 5e-324], [0.0, 1e-315]] {
            let axis = Axis::fit("x", Scale::Linear, values, true).unwrap();
            assert!(axis.hi > axis.lo, "{values:?}");
            assert!(axis
                .ticks
                .iter()
                .all(|(t, l)| t.is_finite() && !l.contains("NaN")));
        }
    }

    #[test]
    fn overflowing_range_is_an_error() {
        let err = Axis::fit("y", Scale::Linear, [-f64::MAX, f64::MAX], true).unwrap_err();
        assert!(matches!(err, ReportError::RangeOverflow { axis: "y", .. }));
    }

    #[test]
    fn single_values_keep_four_significant_digits() {
        assert_eq!(format_value(1234.5678), "1235");
        assert_eq!(format_value(0.012345), "0.01235");
        assert_eq!(format_value(2.5), "2.5");
        assert_eq!(format_value(-3.0e-7), "-3×10⁻⁷");
        assert_eq!(format_value(f64::NAN), "–");
    }

    #[test]
    fn table_columns_read_alike() {
        assert_eq!(format_column(&[10.0, 20.0, 30.0]), ["10", "20", "30"]);
        // Stroke in mm: the decimals of the largest value's four digits, for all.
        assert_eq!(
            format_column(&[1.2345, 2.5, 12.0]),
            ["1.23", "2.50", "12.00"]
        );
        // Decades apart: four significant digits with powers of ten, for all.
        assert_eq!(
            format_column(&[1e2, 1778.279, 1e6]),
            ["10²", "1.778×10³", "10⁶"]
        );
        assert_eq!(format_column(&[f64::NAN, 1.0]), ["–", "1"]);
    }

    #[test]
    fn label_at_finds_the_nearest_tick() {
        let axis = Axis::fit("x", Scale::Linear, [0.0, 1.0], false).unwrap();
        assert_eq!(axis.label_at(0.4000001), "0.4");
    }
}
