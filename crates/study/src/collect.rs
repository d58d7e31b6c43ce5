//! What a study's figures and report draw, gathered from its result rows one at a time:
//! which rows each figure shows, how curves are grouped, which designs are drawn when there
//! are too many, the Pareto fronts and the rows on them, and the convergence counts.
//!
//! A [`Collector`] keeps only what it will draw (the curves' points, a bounded thinned
//! cloud, the current Pareto front), so a study of millions of points is gathered in
//! bounded memory. Its result does not depend on the order in which rows arrive: every
//! choice is made by the rows' point index and case (fronts and clouds sorted by them,
//! thinning by a hash of the point index), so a run, a resumed run and a merge of shards
//! draw the same figures.

use std::collections::BTreeMap;

use ridelab_model::hysteresis::hysteresis_loop;

use crate::pareto;
use crate::results::{column_label, describe_value, format_number, shorten_values, Row, METRICS};
use crate::study::{same_value, Case, Claim, Expect, FigureKind, FigureSpec, Mode, Plan, Study};
use crate::StudyError;

/// Most designs drawn as individual markers in one figure; beyond this a deterministic
/// pseudo-random subset of about this many is drawn (the Pareto front is always drawn
/// whole). Parallel coordinates draw a quarter of it.
pub const MAX_DRAWN: usize = 20_000;

/// Most points of the curves of one line figure; beyond this whole curves (on a grid) or
/// designs (otherwise) are left out, about one in the ratio, by a hash of what names them.
pub const MAX_LINE_POINTS: usize = 100_000;

/// Rows gathered before the Pareto front is recomputed with them (at least; the batch
/// grows with the front so that the work stays O(N log N) overall).
const PARETO_BATCH: usize = 4096;

/// Most passive designs marked on a Pareto figure.
const MAX_MARKED: usize = 8;

/// How a curve is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveStyle {
    Line,
    Markers,
    LineMarkers,
}

/// One curve of a line figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: CurveStyle,
    /// Half-widths of error bars (the 95% confidence intervals of Monte Carlo estimates),
    /// one per point, or empty.
    pub errors: Vec<f64>,
}

/// A design drawn in a figure: the row of results.csv it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    pub point: usize,
    pub case: Case,
    /// The swept values, in axis order.
    pub swept: Vec<f64>,
}

impl Design {
    /// The design of a kept scatter point: `((point, case index), x, y, swept)`.
    fn of_kept(study: &Study, ((point, c), _, _, swept): &(RowKey, f64, f64, Vec<f64>)) -> Self {
        Design {
            point: *point,
            case: study.cases[*c],
            swept: swept.clone(),
        }
    }

    fn of(row: &Row) -> Self {
        Design {
            point: row.point,
            case: row.case,
            swept: row.swept.clone(),
        }
    }
}

/// A point a curve of a line figure lacks because its evaluation failed or did not
/// converge: the curve's name, the x it lacks and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Gap {
    pub curve: String,
    pub x: f64,
    pub reason: String,
}

/// Rows a figure would show (of its cases, matching its filter) that it leaves out
/// because their evaluation failed or did not converge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LeftOut {
    pub failed: usize,
    pub not_converged: usize,
}

/// Most gaps of one line figure that are kept (the count of left-out rows is exact).
const MAX_GAPS: usize = 2000;

/// Results that are minimized wherever they appear: the objectives whose Pareto-optimal
/// designs a parallel-coordinates figure highlights.
/// (METRICS from `rms_acceleration` to `J`: not the speed, the coefficients or the counts;
/// a test pins the list.)
const MINIMIZED: &[&str] = METRICS.split_at(13).0.split_at(1).1;

#[test]
fn the_minimized_results_are_the_rms_values_iso_outputs_and_indices() {
    assert_eq!(
        MINIMIZED,
        [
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
        ]
    );
}

/// What one figure draws, with its axis labels.
#[derive(Debug, Clone, PartialEq)]
pub enum Drawn {
    Line {
        x_label: String,
        y_label: String,
        series: Vec<Curve>,
        log_x: bool,
        log_y: bool,
    },
    Scatter {
        x_label: String,
        y_label: String,
        colour_label: Option<String>,
        /// (x, y, colour) of the designs drawn.
        points: Vec<(f64, f64, Option<f64>)>,
        /// The two-objective front line, by increasing x.
        front: Vec<(f64, f64)>,
        /// Marked designs (label, x, y).
        marked: Vec<(String, f64, f64)>,
        log_x: bool,
        log_y: bool,
        /// The design of each point, and of each marked design.
        designs: Vec<Design>,
        marked_designs: Vec<Design>,
    },
    Parallel {
        axes: Vec<String>,
        /// Per axis, whether its key is swept on a log scale (the axis is then logarithmic).
        log: Vec<bool>,
        lines: Vec<Vec<f64>>,
        colour: Vec<f64>,
        colour_label: String,
        /// The design of each line, and whether it is Pareto-optimal among the lines drawn
        /// in `pareto_columns` (all false with fewer than two): the minimized results among
        /// the columns, or their first two where more than a quarter of the lines would be
        /// optimal in all (LQR designs all are, each for its own weights).
        designs: Vec<Design>,
        pareto: Vec<bool>,
        pareto_columns: Vec<String>,
    },
}

/// One figure ready to render: its spec, what it draws, the rows on its Pareto front (for
/// a Pareto figure, by point and case) and a note for its caption; the rows it leaves out,
/// the points its curves lack, and for a line figure each series' colour and dash group.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureData {
    pub spec: FigureSpec,
    pub drawn: Drawn,
    pub front: Option<Vec<Row>>,
    pub note: String,
    pub left_out: LeftOut,
    pub gaps: Vec<Gap>,
    /// Per series of a line figure (or empty): `(colour, dash)`, so that curves of one
    /// combination of the other swept keys share a colour and curves of one case a dash
    /// pattern (a single combination: a colour per case, no dashes).
    pub looks: Vec<(usize, usize)>,
}

/// How the evaluations of one case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaseCounts {
    pub case: Case,
    pub evaluations: usize,
    pub converged: usize,
    pub failed: usize,
}

impl CaseCounts {
    /// Evaluations that returned a result whose iteration did not converge.
    pub fn not_converged(&self) -> usize {
        self.evaluations - self.converged - self.failed
    }
}

/// Everything gathered from a study's rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Collected {
    pub figures: Vec<FigureData>,
    /// Per case of the study, in study order.
    pub counts: Vec<CaseCounts>,
    /// Equivalent linearization against Monte Carlo, for a study with `[monte_carlo]`.
    pub monte_carlo: Option<McSummary>,
    /// The verdicts on the study's claims, in study order.
    pub verdicts: Vec<Verdict>,
}

/// The verdict on one [`Claim`], with its numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub claim: Claim,
    /// Points (or simulated rows) where the claim holds, of those where it could be checked.
    pub holds: usize,
    pub of: usize,
    /// Points left out because an evaluation there did not converge.
    pub left_out: usize,
    /// One sentence: where it holds, where not, and by how much.
    pub text: String,
}

impl Verdict {
    /// `holds`, `does not hold`, `holds in part` or `not checked`.
    pub fn outcome(&self) -> &'static str {
        if self.of == 0 {
            "not checked"
        } else if self.holds == self.of {
            "holds"
        } else if self.holds == 0 {
            "does not hold"
        } else {
            "holds in part"
        }
    }
}

/// One side of a compared point: not arrived yet (`None`), or its value (`Some(None)`: the
/// evaluation did not converge).
type Side = Option<Option<f64>>;

/// The two sides of a compared point and its swept values.
type Pair = (Side, Side, Vec<f64>);

/// Gathers the evidence on one claim.
#[derive(Default)]
struct ClaimAcc {
    /// Lower/Higher: the two cases' values by point until both arrived (None: not
    /// converged), with the point's swept values.
    pending: BTreeMap<usize, Pair>,
    holds: usize,
    fails: usize,
    left_out: usize,
    /// The smallest and largest relative difference seen (A/B - 1, or |MC/EL - 1|).
    range: Option<(f64, f64)>,
    /// Per swept axis, the range of the values where the claim holds and where it fails.
    held_at: Vec<Option<(f64, f64)>>,
    failed_at: Vec<Option<(f64, f64)>>,
    /// The swept values of the first [`LISTED_FAILURES`] points (by index) where it fails.
    failures: BTreeMap<usize, Vec<f64>>,
}

/// A verdict lists the points where its claim fails when there are at most this many;
/// otherwise it gives the ranges of the swept values there.
const LISTED_FAILURES: usize = 6;

impl ClaimAcc {
    fn record(&mut self, point: usize, holds: bool, difference: f64, swept: &[f64]) {
        if !holds {
            self.failures.insert(point, swept.to_vec());
            if self.failures.len() > LISTED_FAILURES {
                self.failures.pop_last();
            }
        }
        let widen = |r: &mut Vec<Option<(f64, f64)>>| {
            r.resize(swept.len(), None);
            for (slot, &v) in r.iter_mut().zip(swept) {
                *slot = Some(slot.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
            }
        };
        if holds {
            self.holds += 1;
            widen(&mut self.held_at);
        } else {
            self.fails += 1;
            widen(&mut self.failed_at);
        }
        self.range = Some(self.range.map_or((difference, difference), |(lo, hi)| {
            (lo.min(difference), hi.max(difference))
        }));
    }
}

/// `key from a to b` (or `key = a`) for each swept axis, joined.
fn describe_ranges(keys: &[&str], ranges: &[Option<(f64, f64)>]) -> String {
    keys.iter()
        .zip(ranges)
        .filter_map(|(k, r)| {
            r.map(|(lo, hi)| {
                if lo == hi {
                    format!("{k} = {}", format_number(lo))
                } else {
                    format!("{k} from {} to {}", format_number(lo), format_number(hi))
                }
            })
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A relative difference in percent, two decimals.
fn percent(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

/// The sentence of a claim's verdict.
fn verdict_text(claim: &Claim, acc: &ClaimAcc, keys: &[&str]) -> String {
    let of = acc.holds + acc.fails;
    let unit = match claim.expect {
        Expect::Agrees { .. } => "simulated rows",
        _ => "points",
    };
    if of == 0 {
        return format!("no {unit} to check it at");
    }
    let (lo, hi) = acc.range.unwrap_or((0.0, 0.0));
    let span = |a: f64, b: f64| {
        if percent(a) == percent(b) {
            percent(a)
        } else {
            format!("{} to {}", percent(a), percent(b))
        }
    };
    let how = match claim.expect {
        Expect::Lower(a, b) | Expect::Higher(a, b) => {
            // lo..hi of A/B - 1: say it as reduction or increase.
            let (an, bn) = (a.name(), b.name());
            if hi < 0.0 {
                format!(
                    "{} is {} lower with {an} than with {bn}",
                    claim.metric,
                    span(-hi, -lo)
                )
            } else if lo > 0.0 {
                format!(
                    "{} is {} higher with {an} than with {bn}",
                    claim.metric,
                    span(lo, hi)
                )
            } else {
                format!(
                    "{} with {an} ranges from {} lower to {} higher than with {bn}",
                    claim.metric,
                    percent(-lo),
                    percent(hi)
                )
            }
        }
        Expect::Agrees { within, .. } => format!(
            "the largest difference of {} between Monte Carlo and equivalent linearization is \
             {} (allowed: {} plus the 95% confidence interval)",
            claim.metric,
            percent(hi),
            percent(within)
        ),
    };
    let mut t = if acc.fails == 0 {
        format!("holds at all {of} {unit}: {how}")
    } else if acc.holds == 0 {
        format!("does not hold at any of the {of} {unit}: {how}")
    } else {
        let where_not = if acc.fails <= LISTED_FAILURES {
            acc.failures
                .values()
                .map(|swept| {
                    let exact: Vec<Option<(f64, f64)>> =
                        swept.iter().map(|&v| Some((v, v))).collect();
                    describe_ranges(keys, &exact)
                })
                .collect::<Vec<_>>()
                .join("; ")
        } else {
            describe_ranges(keys, &acc.failed_at)
        };
        format!(
            "holds at {} of {of} {unit} ({}); does not hold at {} ({where_not}): {how}",
            acc.holds,
            describe_ranges(keys, &acc.held_at),
            acc.fails,
        )
    };
    if acc.left_out > 0 {
        t.push_str(&format!(
            "; {} points left out (an evaluation did not converge)",
            acc.left_out
        ));
    }
    t
}

/// The four metrics Monte Carlo checks, in the order of [`McRow`]'s arrays.
pub const MC_METRICS: [&str; 4] = [
    "rms_acceleration",
    "rms_stroke",
    "rms_tyre_deflection",
    "rms_control_force",
];

/// Most simulated rows listed in the report's table (those of the lowest points).
pub const MAX_MC_ROWS: usize = 40;

/// One simulated row: the equivalent-linear value, the Monte Carlo estimate and the
/// half-width of its 95% confidence interval of each of [`MC_METRICS`].
#[derive(Debug, Clone, PartialEq)]
pub struct McRow {
    pub point: usize,
    pub case: Case,
    pub swept: Vec<f64>,
    pub el: [f64; 4],
    pub mc: [f64; 4],
    pub ci95: [f64; 4],
}

/// Equivalent linearization against Monte Carlo over all simulated rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct McSummary {
    /// Rows simulated, and rows whose simulation failed (`mc_error`).
    pub simulated: usize,
    pub failed: usize,
    /// Per metric: the largest `|MC / EL - 1|` (over rows where EL is not zero), and the
    /// rows where the EL value lies inside the 95% confidence interval of MC.
    pub largest_difference: [f64; 4],
    pub within_ci: [usize; 4],
    /// Per metric, the rows where EL is not zero (the denominators of the above).
    pub compared: [usize; 4],
    /// The rows of the lowest (point, case), at most [`MAX_MC_ROWS`].
    pub rows: Vec<McRow>,
}

impl Collected {
    /// The counts of all cases together.
    pub fn total(&self) -> CaseCounts {
        let mut t = CaseCounts {
            case: Case::ALL[0],
            evaluations: 0,
            converged: 0,
            failed: 0,
        };
        for c in &self.counts {
            t.evaluations += c.evaluations;
            t.converged += c.converged;
            t.failed += c.failed;
        }
        t
    }
}

/// The order of rows: by point, then by case in study order.
type RowKey = (usize, usize);

/// A line figure's curves: by case and the other swept values, the points (x, y, point).
type Groups = BTreeMap<(usize, String), Vec<(f64, f64, usize)>>;

/// The x values a line figure's curves lack, by curve (case, other swept values), with why.
type Lacking = BTreeMap<(usize, String), Vec<(f64, String)>>;

/// A line figure's Monte Carlo markers, grouped as its curves: (x, estimate, ci95, point).
type McGroups = BTreeMap<(usize, String), Vec<(f64, f64, f64, usize)>>;

/// The Monte Carlo columns `(estimate, ci95)` of a result column, if it has them.
fn mc_columns_of(name: &str) -> Option<(String, String)> {
    let estimate = format!("mc_{name}");
    crate::results::MC_COLUMNS
        .contains(&estimate.as_str())
        .then(|| (estimate.clone(), format!("{estimate}_ci95")))
}

enum Acc {
    Line {
        groups: Groups,
        mc: McGroups,
        /// 1, or about one in `stride` curves (on a grid) or points (otherwise) is drawn.
        stride: u64,
    },
    Pareto {
        chosen: usize,
        front: Vec<Row>,
        pending: Vec<Row>,
        /// Two objectives only: the thinned cloud (key, x, y, swept).
        cloud: Vec<(RowKey, f64, f64, Vec<f64>)>,
        stride: u64,
        /// The first distinct marked designs by key (key, x, y, swept), at most
        /// [`MAX_MARKED`].
        marked: Vec<(RowKey, f64, f64, Vec<f64>)>,
    },
    Parallel {
        chosen: usize,
        stride: u64,
        drawn: Vec<(RowKey, Vec<f64>, f64, Vec<f64>)>,
    },
    Hysteresis,
    Frontier {
        /// The LQR designs drawn (key, stroke, acceleration), thinned like a cloud.
        cloud: Vec<(RowKey, f64, f64)>,
        stride: u64,
    },
}

/// Gathers rows into figure data and counts; see the module documentation.
pub struct Collector<'a> {
    study: &'a Study,
    keys: Vec<&'static str>,
    accs: Vec<Acc>,
    /// Per figure: the rows it leaves out, and for a line figure the x values its curves
    /// lack by curve (case, other swept values) with the reason.
    left: Vec<(LeftOut, Lacking)>,
    counts: Vec<CaseCounts>,
    mc: Option<(McSummary, BTreeMap<RowKey, McRow>)>,
    claims: Vec<ClaimAcc>,
}

/// A well-mixed hash of a point index (SplitMix64's finalizer), for thinning that neither
/// depends on the order of rows nor aliases with the structure of a grid.
fn mix(p: usize) -> u64 {
    let mut z = (p as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Every `len / max`-th index, so that at most about `max` remain.
pub fn thin(len: usize, max: usize) -> impl Iterator<Item = usize> {
    let step = len.div_ceil(max.max(1)).max(1);
    (0..len).step_by(step)
}

fn matches_filter(keys: &[&str], swept: &[f64], filter: &[(String, f64)]) -> bool {
    filter.iter().all(|(k, v)| {
        keys.iter()
            .position(|key| key == k)
            .is_some_and(|i| same_value(swept[i], *v))
    })
}

/// The thinning stride for a figure over `cases` and `filter`: 1 when at most `max`
/// evaluations can be shown, otherwise about the ratio (counted over the plan).
fn stride(study: &Study, plan: &Plan, cases: &[Case], filter: &[(String, f64)], max: usize) -> u64 {
    let n_cases = study.cases.iter().filter(|c| cases.contains(c)).count();
    if plan.len().saturating_mul(n_cases) <= max {
        return 1;
    }
    let keys = study.swept_keys();
    let mut buf = Vec::new();
    let points = (0..plan.len())
        .filter(|&i| {
            plan.point_into(i, &mut buf);
            matches_filter(&keys, &buf, filter)
        })
        .count();
    (points * n_cases).div_ceil(max).max(1) as u64
}

/// The swept values but those of `skip`, with their symbols and units: `V = 10 m/s, ρ3 =
/// 10000`.
fn describe(keys: &[&str], swept: &[f64], skip: &[&str]) -> String {
    keys.iter()
        .zip(swept)
        .filter(|(k, _)| !skip.contains(k))
        .map(|(k, v)| describe_value(k, *v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The name of a line figure's curve and whether a row belongs to a drawn curve: the other
/// swept values (on a grid), and whether the curve survives thinning by `stride`.
fn curve_of(
    study: &Study,
    keys: &[&str],
    row: &Row,
    x: &str,
    filter: &[(String, f64)],
    case_index: usize,
    stride: u64,
) -> Option<String> {
    let grid = study.sweep.mode == Mode::Grid;
    if !grid && mix(row.point) % stride != 0 {
        return None;
    }
    // Curves follow x along the other swept keys only on a grid: zipped keys move
    // together with x, sampled ones are all different.
    let rest = if grid {
        let mut skip: Vec<&str> = filter.iter().map(|(k, _)| k.as_str()).collect();
        skip.push(x);
        describe(keys, &row.swept, &skip)
    } else {
        String::new()
    };
    // Whole curves are left out, chosen by a hash of what names them.
    let curve = u64::from(crc32fast::hash(rest.as_bytes())) ^ case_index as u64;
    if grid && mix(curve as usize) % stride != 0 {
        return None;
    }
    Some(rest)
}

/// Per line, whether no other line is at least as good in every objective column and
/// better in one (non-finite values never dominate); all false with fewer than two
/// objectives. O(n² k), for the few thousand lines a figure draws.
fn non_dominated(lines: &[Vec<f64>], objectives: &[usize]) -> Vec<bool> {
    if objectives.len() < 2 {
        return vec![false; lines.len()];
    }
    let finite = |l: &Vec<f64>| objectives.iter().all(|&j| l[j].is_finite());
    let dominates = |a: &Vec<f64>, b: &Vec<f64>| {
        objectives.iter().all(|&j| a[j] <= b[j]) && objectives.iter().any(|&j| a[j] < b[j])
    };
    lines
        .iter()
        .map(|b| finite(b) && !lines.iter().any(|a| finite(a) && dominates(a, b)))
        .collect()
}

impl<'a> Collector<'a> {
    /// A collector for the figures of `study` over `plan`.
    pub fn new(study: &'a Study, plan: &Plan) -> Self {
        let accs = study
            .figures
            .iter()
            .map(|spec| match &spec.kind {
                FigureKind::Line { cases, filter, .. } => Acc::Line {
                    groups: BTreeMap::new(),
                    mc: BTreeMap::new(),
                    stride: stride(study, plan, cases, filter, MAX_LINE_POINTS),
                },
                FigureKind::Pareto {
                    objectives,
                    cases,
                    filter,
                    ..
                } => Acc::Pareto {
                    chosen: 0,
                    front: Vec::new(),
                    pending: Vec::new(),
                    cloud: Vec::new(),
                    stride: if objectives.len() == 2 {
                        stride(study, plan, cases, filter, MAX_DRAWN)
                    } else {
                        1
                    },
                    marked: Vec::new(),
                },
                FigureKind::Parallel { cases, filter, .. } => Acc::Parallel {
                    chosen: 0,
                    stride: stride(study, plan, cases, filter, MAX_DRAWN / 4),
                    drawn: Vec::new(),
                },
                FigureKind::Hysteresis { .. }
                | FigureKind::Psd { .. }
                | FigureKind::Transient { .. }
                | FigureKind::RoadClass { .. }
                | FigureKind::RoadPsd { .. }
                | FigureKind::RoadStd { .. } => Acc::Hysteresis,
                FigureKind::Frontier { cases, filter, .. } => Acc::Frontier {
                    cloud: Vec::new(),
                    stride: stride(study, plan, cases, filter, MAX_DRAWN),
                },
            })
            .collect();
        Self {
            accs,
            left: study
                .figures
                .iter()
                .map(|_| (LeftOut::default(), BTreeMap::new()))
                .collect(),
            ..Self::counts_only(study)
        }
    }

    /// Takes a row that did not converge into the counts of the figures that would show
    /// it, and into the gaps of the line figures' curves.
    fn push_left_out(&mut self, row: &Row, case_index: usize) {
        let keys = &self.keys;
        for ((spec, acc), (left, gaps)) in self
            .study
            .figures
            .iter()
            .zip(&self.accs)
            .zip(&mut self.left)
        {
            let (cases, filter) = match &spec.kind {
                FigureKind::Line { cases, filter, .. }
                | FigureKind::Pareto { cases, filter, .. }
                | FigureKind::Parallel { cases, filter, .. }
                | FigureKind::Frontier { cases, filter, .. } => (cases, filter),
                _ => continue,
            };
            if !cases.contains(&row.case) || !matches_filter(keys, &row.swept, filter) {
                continue;
            }
            if row.error.is_some() {
                left.failed += 1;
            } else {
                left.not_converged += 1;
            }
            let (FigureKind::Line { x, .. }, Acc::Line { stride, .. }) = (&spec.kind, acc) else {
                continue;
            };
            // A curve lacks an x only if x is swept (a result has no value here).
            let Some(i) = keys.iter().position(|k| k == x) else {
                continue;
            };
            let Some(rest) = curve_of(self.study, keys, row, x, filter, case_index, *stride) else {
                continue;
            };
            let reason = match &row.error {
                Some(e) => format!("failed: {e}"),
                None => {
                    let get = |n: &str| row.get(keys, n).map_or("?".into(), format_number);
                    format!(
                        "did not converge (relative change {} after {} iterations)",
                        get("last_change"),
                        get("iterations")
                    )
                }
            };
            let kept: usize = gaps.values().map(Vec::len).sum();
            if kept < MAX_GAPS {
                gaps.entry((case_index, rest))
                    .or_default()
                    .push((row.swept[i], reason));
            }
        }
    }

    /// A collector of the counts only, for a shard (whose figures the merge draws);
    /// [`Collector::finish`] then has no figures.
    pub fn counts_only(study: &'a Study) -> Self {
        Self {
            study,
            keys: study.swept_keys(),
            accs: Vec::new(),
            left: Vec::new(),
            counts: study
                .cases
                .iter()
                .map(|&case| CaseCounts {
                    case,
                    evaluations: 0,
                    converged: 0,
                    failed: 0,
                })
                .collect(),
            mc: study
                .monte_carlo
                .as_ref()
                .map(|_| (McSummary::default(), BTreeMap::new())),
            claims: study.claims.iter().map(|_| ClaimAcc::default()).collect(),
        }
    }

    /// Takes a row into the evidence on each claim.
    fn push_claims(&mut self, row: &Row) {
        let keys = &self.keys;
        for (claim, acc) in self.study.claims.iter().zip(&mut self.claims) {
            let value = row
                .converged()
                .then(|| row.get(keys, &claim.metric))
                .flatten();
            match claim.expect {
                Expect::Lower(a, b) | Expect::Higher(a, b) => {
                    let side = if row.case == a {
                        0
                    } else if row.case == b {
                        1
                    } else {
                        continue;
                    };
                    let entry = acc
                        .pending
                        .entry(row.point)
                        .or_insert_with(|| (None, None, row.swept.clone()));
                    if side == 0 {
                        entry.0 = Some(value);
                    } else {
                        entry.1 = Some(value);
                    }
                    if let (Some(va), Some(vb)) = (entry.0, entry.1) {
                        let (_, _, swept) = acc.pending.remove(&row.point).expect("just looked at");
                        match (va, vb) {
                            (Some(va), Some(vb)) if vb != 0.0 => {
                                let d = va / vb - 1.0;
                                let holds = match claim.expect {
                                    Expect::Lower(..) => va < vb,
                                    _ => va > vb,
                                };
                                acc.record(row.point, holds, d, &swept);
                            }
                            _ => acc.left_out += 1,
                        }
                    }
                }
                Expect::Agrees { case, within } => {
                    if row.case != case || !row.converged() {
                        continue;
                    }
                    let mc = row.get(keys, &format!("mc_{}", claim.metric));
                    let ci = row.get(keys, &format!("mc_{}_ci95", claim.metric));
                    if let (Some(el), Some(mc), Some(ci)) = (value, mc, ci) {
                        if el != 0.0 {
                            let d = (mc / el - 1.0).abs();
                            let holds = (mc - el).abs() <= within * el.abs() + ci;
                            acc.record(row.point, holds, d, &row.swept);
                        }
                    }
                }
            }
        }
    }

    /// Takes a simulated row into the Monte Carlo summary.
    fn push_mc(&mut self, row: &Row, case_index: usize) {
        let Some((summary, rows)) = &mut self.mc else {
            return;
        };
        if row.mc_error.is_some() {
            summary.failed += 1;
            return;
        }
        let keys = &self.keys;
        let get = |name: &str| row.get(keys, name);
        let mut el = [0.0; 4];
        let mut mc = [0.0; 4];
        let mut ci = [0.0; 4];
        for (i, m) in MC_METRICS.iter().enumerate() {
            let (Some(e), Some(v), Some(c)) = (
                get(m),
                get(&format!("mc_{m}")),
                get(&format!("mc_{m}_ci95")),
            ) else {
                return;
            };
            el[i] = e;
            mc[i] = v;
            ci[i] = c;
        }
        summary.simulated += 1;
        for i in 0..4 {
            if el[i] != 0.0 {
                summary.compared[i] += 1;
                let d = (mc[i] / el[i] - 1.0).abs();
                if d > summary.largest_difference[i] {
                    summary.largest_difference[i] = d;
                }
                if (mc[i] - el[i]).abs() <= ci[i] {
                    summary.within_ci[i] += 1;
                }
            }
        }
        rows.insert(
            (row.point, case_index),
            McRow {
                point: row.point,
                case: row.case,
                swept: row.swept.clone(),
                el,
                mc,
                ci95: ci,
            },
        );
        if rows.len() > MAX_MC_ROWS {
            rows.pop_last();
        }
    }

    /// Takes one row into account.
    pub fn push(&mut self, row: &Row) {
        let Some(case_index) = self.study.cases.iter().position(|c| *c == row.case) else {
            return;
        };
        let counts = &mut self.counts[case_index];
        counts.evaluations += 1;
        counts.converged += usize::from(row.converged());
        counts.failed += usize::from(row.error.is_some());
        self.push_claims(row);
        if !row.converged() {
            self.push_left_out(row, case_index);
            return;
        }
        if row.mc.iter().any(Option::is_some) || row.mc_error.is_some() {
            self.push_mc(row, case_index);
        }
        let key = (row.point, case_index);
        let keys = &self.keys;
        let value = |name: &str| row.get(keys, name);
        for (spec, acc) in self.study.figures.iter().zip(&mut self.accs) {
            match (&spec.kind, acc) {
                (
                    FigureKind::Line {
                        x,
                        y,
                        cases,
                        filter,
                        ..
                    },
                    Acc::Line { groups, mc, stride },
                ) => {
                    if !cases.contains(&row.case) || !matches_filter(keys, &row.swept, filter) {
                        continue;
                    }
                    let Some(rest) =
                        curve_of(self.study, keys, row, x, filter, case_index, *stride)
                    else {
                        continue;
                    };
                    let (Some(xv), Some(yv)) = (value(x), value(y)) else {
                        continue;
                    };
                    if let Some((estimate, ci)) = mc_columns_of(y) {
                        if let (Some(m), Some(c)) = (value(&estimate), value(&ci)) {
                            mc.entry((case_index, rest.clone()))
                                .or_default()
                                .push((xv, m, c, row.point));
                        }
                    }
                    groups
                        .entry((case_index, rest))
                        .or_default()
                        .push((xv, yv, row.point));
                }
                (
                    FigureKind::Pareto {
                        objectives,
                        cases,
                        mark,
                        filter,
                        ..
                    },
                    Acc::Pareto {
                        chosen,
                        front,
                        pending,
                        cloud,
                        stride,
                        marked,
                    },
                ) => {
                    if !matches_filter(keys, &row.swept, filter) {
                        continue;
                    }
                    let x = value(&objectives[0]).unwrap_or(f64::NAN);
                    let y = value(&objectives[1]).unwrap_or(f64::NAN);
                    if mark.contains(&row.case) {
                        mark_design(marked, key, x, y, &row.swept);
                    }
                    if !cases.contains(&row.case) {
                        continue;
                    }
                    *chosen += 1;
                    if objectives.len() == 2 && mix(row.point) % *stride == 0 {
                        cloud.push((key, x, y, row.swept.clone()));
                    }
                    pending.push(row.clone());
                    if pending.len() >= PARETO_BATCH.max(front.len()) {
                        reduce_front(front, pending, keys, objectives, &self.study.cases);
                    }
                }
                (
                    FigureKind::Parallel {
                        columns,
                        colour,
                        cases,
                        filter,
                    },
                    Acc::Parallel {
                        chosen,
                        stride,
                        drawn,
                    },
                ) => {
                    if !cases.contains(&row.case) || !matches_filter(keys, &row.swept, filter) {
                        continue;
                    }
                    *chosen += 1;
                    if mix(row.point) % *stride == 0 {
                        let line = columns
                            .iter()
                            .map(|c| value(c).unwrap_or(f64::NAN))
                            .collect();
                        let c = colour
                            .as_ref()
                            .map_or(f64::NAN, |c| value(c).unwrap_or(f64::NAN));
                        drawn.push((key, line, c, row.swept.clone()));
                    }
                }
                (FigureKind::Frontier { cases, filter, .. }, Acc::Frontier { cloud, stride }) => {
                    if !cases.contains(&row.case) || !matches_filter(keys, &row.swept, filter) {
                        continue;
                    }
                    if mix(row.point) % *stride == 0 {
                        if let (Some(q), Some(a)) = (value("rms_stroke"), value("rms_acceleration"))
                        {
                            cloud.push((key, q, a));
                        }
                    }
                }
                _ => {}
            }
        }
    }

    /// The figure data and counts.
    ///
    /// # Errors
    ///
    /// [`StudyError`] from the model for a hysteresis figure whose loop cannot be traced.
    pub fn finish(self) -> Result<Collected, StudyError> {
        let study = self.study;
        let keys = &self.keys;
        let mut figures = Vec::with_capacity(study.figures.len());
        let lefts = self.left.into_iter().chain(std::iter::repeat_with(|| {
            (LeftOut::default(), BTreeMap::new())
        }));
        for ((spec, acc), (left_out, mut lacking)) in study.figures.iter().zip(self.accs).zip(lefts)
        {
            let mut note = String::new();
            let mut front_rows = None;
            let mut gaps = Vec::new();
            let mut looks = Vec::new();
            let drawn = match (&spec.kind, acc) {
                (
                    FigureKind::Line {
                        x,
                        y,
                        log_x,
                        log_y,
                        bands,
                        ..
                    },
                    Acc::Line {
                        groups,
                        mut mc,
                        stride,
                    },
                ) => {
                    if stride > 1 {
                        note = format!(
                            "too many points to draw: about one in {stride} {} is drawn",
                            if study.sweep.mode == Mode::Grid {
                                "curve"
                            } else {
                                "design"
                            }
                        );
                    }
                    let sampled = matches!(study.sweep.mode, Mode::LatinHypercube | Mode::Random);
                    let mut series: Vec<Curve> = Vec::new();
                    // Colour by the other swept values, dash by case; with one combination,
                    // colour by case.
                    let mut rests: Vec<String> = Vec::new();
                    let mut curve_cases: Vec<usize> = Vec::new();
                    for (c, rest) in groups.keys() {
                        if !rests.contains(rest) {
                            rests.push(rest.clone());
                        }
                        if !curve_cases.contains(c) {
                            curve_cases.push(*c);
                        }
                    }
                    rests.sort_by(|a, b| natural_order(a, b));
                    let look = |c: usize, rest: &str| {
                        let case = curve_cases.iter().position(|&k| k == c).unwrap_or(0);
                        if rests.len() > 1 {
                            (rests.iter().position(|r| r == rest).unwrap_or(0), case)
                        } else {
                            (case, 0)
                        }
                    };
                    let looks_of: Vec<((usize, String), (usize, usize))> = groups
                        .keys()
                        .map(|(c, rest)| ((*c, rest.clone()), look(*c, rest)))
                        .collect();
                    let mut groups: Vec<_> = groups.into_iter().collect();
                    // Curves in legend order: by case, then by the other values as numbers.
                    groups.sort_by(|((c1, r1), _), ((c2, r2), _)| {
                        c1.cmp(c2).then_with(|| natural_order(r1, r2))
                    });
                    // Curve names for reading (long values rounded), unless that would give
                    // two curves one name.
                    let mut shown: Vec<(&str, String)> = rests
                        .iter()
                        .map(|r| (r.as_str(), shorten_values(r)))
                        .collect();
                    let mut names: Vec<&String> = shown.iter().map(|(_, s)| s).collect();
                    names.sort();
                    names.dedup();
                    if names.len() < shown.len() {
                        shown = rests.iter().map(|r| (r.as_str(), r.clone())).collect();
                    }
                    let shown: BTreeMap<String, String> =
                        shown.into_iter().map(|(r, s)| (r.to_string(), s)).collect();
                    for ((c, rest), mut points) in groups {
                        let this_look = looks_of
                            .iter()
                            .find(|(k, _)| k.0 == c && k.1 == rest)
                            .map_or((0, 0), |(_, l)| *l);
                        let key = (c, rest.clone());
                        points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
                        let name = if rest.is_empty() {
                            study.cases[c].name()
                        } else {
                            format!("{}, {}", study.cases[c].name(), shown[&rest])
                        };
                        let style = if sampled {
                            CurveStyle::Markers
                        } else if points.len() <= 40 {
                            CurveStyle::LineMarkers
                        } else {
                            CurveStyle::Line
                        };
                        if let Some(lacks) = lacking.remove(&key) {
                            gaps.extend(lacks.into_iter().map(|(x, reason)| Gap {
                                curve: name.clone(),
                                x,
                                reason,
                            }));
                        }
                        series.push(Curve {
                            name: name.clone(),
                            points: points.into_iter().map(|(x, y, _)| (x, y)).collect(),
                            style,
                            errors: Vec::new(),
                        });
                        looks.push(this_look);
                        // Monte Carlo estimates of the same rows, with their 95%
                        // confidence intervals, right after their curve.
                        if let Some(mut m) = mc.remove(&key) {
                            m.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.3.cmp(&b.3)));
                            series.push(Curve {
                                name: format!("{name} (Monte Carlo, 95% CI)"),
                                points: m.iter().map(|&(x, y, _, _)| (x, y)).collect(),
                                style: CurveStyle::Markers,
                                errors: m.iter().map(|&(_, _, e, _)| e).collect(),
                            });
                            looks.push(this_look);
                        }
                    }
                    gaps.sort_by(|a, b| a.curve.cmp(&b.curve).then(a.x.total_cmp(&b.x)));
                    if *bands {
                        let (lo, hi) = series
                            .iter()
                            .flat_map(|c| c.points.iter().map(|p| p.0))
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                                (a.min(v), b.max(v))
                            });
                        if lo <= hi {
                            // In grey (the palette's eighth colour), told apart by dashes.
                            looks.resize(series.len(), (0, 0));
                            looks.extend((1..=COMFORT_BANDS.len()).map(|dash| (7, dash)));
                            series.extend(comfort_bands(lo, hi));
                            note_push(
                                &mut note,
                                "the horizontal lines are where ISO 2631-1 Annex C's comfort \
                                 bands begin (overlapping bands: 0.315, 0.5, 0.8, 1.25, 2 m/s²)",
                            );
                        }
                    }
                    Drawn::Line {
                        x_label: column_label(x),
                        y_label: column_label(y),
                        series,
                        // A key swept over decades gets a log axis, whatever the figure says.
                        log_x: *log_x || study.log_swept(x),
                        log_y: *log_y,
                    }
                }
                (FigureKind::Psd { params, y, cases }, _) => {
                    let (drawn, text) = psd_figure(&spec.name, study, params, y, cases)?;
                    note = text;
                    drawn
                }
                (
                    FigureKind::Transient {
                        params,
                        y,
                        cases,
                        duration,
                    },
                    _,
                ) => {
                    let (drawn, text) =
                        transient_figure(&spec.name, study, params, y, cases, *duration)?;
                    note = text;
                    drawn
                }
                (FigureKind::RoadClass { params, classes }, _) => {
                    let (drawn, text) = road_class_figure(params, classes);
                    note = text;
                    drawn
                }
                (
                    FigureKind::Pareto {
                        objectives,
                        cases,
                        log_x,
                        log_y,
                        ..
                    },
                    Acc::Pareto {
                        chosen,
                        mut front,
                        mut pending,
                        mut cloud,
                        stride,
                        marked,
                    },
                ) => {
                    reduce_front(&mut front, &mut pending, keys, objectives, &study.cases);
                    let value = |r: &Row, k: usize| r.get(keys, &objectives[k]).unwrap_or(f64::NAN);
                    // The line: the two-objective front of the front's members, by x.
                    let members: Vec<[f64; 2]> =
                        front.iter().map(|r| [value(r, 0), value(r, 1)]).collect();
                    let mut line: Vec<(f64, f64)> = pareto::front(&members)
                        .into_iter()
                        .map(|i| (members[i][0], members[i][1]))
                        .collect();
                    line.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
                    line.dedup();
                    let three = objectives.len() == 3;
                    let colour = |r: &Row| three.then(|| value(r, 2));
                    let mut points: Vec<(f64, f64, Option<f64>)>;
                    let mut designs: Vec<Design>;
                    let thinned;
                    if three {
                        points = thin(front.len(), MAX_DRAWN)
                            .map(|i| (value(&front[i], 0), value(&front[i], 1), colour(&front[i])))
                            .collect();
                        designs = thin(front.len(), MAX_DRAWN)
                            .map(|i| Design::of(&front[i]))
                            .collect();
                        thinned = front.len() > MAX_DRAWN;
                        if thinned {
                            note = format!("{} of {} designs drawn; ", points.len(), front.len());
                        }
                    } else {
                        cloud.sort_by_key(|c| c.0);
                        points = cloud.iter().map(|&(_, x, y, _)| (x, y, None)).collect();
                        designs = cloud.iter().map(|k| Design::of_kept(study, k)).collect();
                        thinned = stride > 1;
                        if thinned {
                            note = format!("{} of {} designs drawn; ", points.len(), chosen);
                        }
                    }
                    if thinned {
                        points.extend(front.iter().map(|r| (value(r, 0), value(r, 1), colour(r))));
                        designs.extend(front.iter().map(Design::of));
                    }
                    note.push_str(&format!(
                        "{} of {} designs ({}) on the front",
                        front.len(),
                        chosen,
                        cases.iter().map(Case::name).collect::<Vec<_>>().join(", ")
                    ));
                    if three {
                        note.push_str(&format!(
                            "; the points are the three-objective front, coloured by {}, the \
                             line its two-objective envelope",
                            objectives[2]
                        ));
                    }
                    let marked_designs = marked.iter().map(|k| Design::of_kept(study, k)).collect();
                    let marked = marked
                        .into_iter()
                        .map(|((_, c), x, y, _)| (study.cases[c].name(), x, y))
                        .collect();
                    let drawn = Drawn::Scatter {
                        x_label: column_label(&objectives[0]),
                        y_label: column_label(&objectives[1]),
                        colour_label: objectives.get(2).map(|o| column_label(o)),
                        points,
                        front: line,
                        marked,
                        log_x: *log_x,
                        log_y: *log_y,
                        designs,
                        marked_designs,
                    };
                    front_rows = Some(front);
                    drawn
                }
                (
                    FigureKind::Parallel {
                        columns, colour, ..
                    },
                    Acc::Parallel {
                        chosen, mut drawn, ..
                    },
                ) => {
                    drawn.sort_by_key(|d| d.0);
                    if drawn.len() < chosen {
                        note = format!("{} of {} designs drawn", drawn.len(), chosen);
                    }
                    // Keys swept on a log scale get a log axis.
                    let log: Vec<bool> = columns.iter().map(|c| study.log_swept(c)).collect();
                    let objectives: Vec<usize> = columns
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| MINIMIZED.contains(&c.as_str()))
                        .map(|(j, _)| j)
                        .collect();
                    let lines: Vec<Vec<f64>> = drawn.iter().map(|d| d.1.clone()).collect();
                    let mut objectives = objectives;
                    let mut pareto = non_dominated(&lines, &objectives);
                    if objectives.len() > 2
                        && 4 * pareto.iter().filter(|p| **p).count() > lines.len()
                    {
                        objectives.truncate(2);
                        pareto = non_dominated(&lines, &objectives);
                    }
                    let pareto_columns = objectives.iter().map(|&j| columns[j].clone()).collect();
                    Drawn::Parallel {
                        axes: columns.iter().map(|c| column_label(c)).collect(),
                        log,
                        colour: if colour.is_some() {
                            drawn.iter().map(|d| d.2).collect()
                        } else {
                            Vec::new()
                        },
                        designs: drawn
                            .iter()
                            .map(|((point, c), _, _, swept)| Design {
                                point: *point,
                                case: study.cases[*c],
                                swept: swept.clone(),
                            })
                            .collect(),
                        lines,
                        colour_label: colour.as_ref().map(|c| column_label(c)).unwrap_or_default(),
                        pareto,
                        pareto_columns,
                    }
                }
                (FigureKind::Hysteresis { amplitudes, params }, _) => {
                    let mut series = Vec::new();
                    for &q0 in amplitudes {
                        let mut points: Vec<(f64, f64)> = hysteresis_loop(params, q0, 3, 2000)
                            .map_err(|source| StudyError::Figure {
                                figure: spec.name.clone(),
                                source: Box::new(source),
                            })?
                            .into_iter()
                            .map(|p| (p.deflection, p.force / 1e3))
                            .collect();
                        // Close the steady loop: its last sample precedes the first.
                        if let Some(&first) = points.first() {
                            points.push(first);
                        }
                        series.push(Curve {
                            name: format!("q0 = {} m", format_number(q0)),
                            points,
                            style: CurveStyle::Line,
                            errors: Vec::new(),
                        });
                    }
                    let h = &params.hysteresis;
                    note = format!(
                        "alpha = {}, gamma = {} 1/m^n, eta = {} 1/m^n, A = {}, n = {}, k = {} N/m",
                        format_number(h.alpha),
                        format_number(h.gamma),
                        format_number(h.eta),
                        format_number(h.amplitude),
                        format_number(h.exponent),
                        format_number(params.vehicle.stiffness)
                    );
                    Drawn::Line {
                        x_label: "Suspension deflection q [m]".into(),
                        y_label: "Spring force αkq + (1 − α)kz [kN]".into(),
                        series,
                        log_x: false,
                        log_y: false,
                    }
                }
                (
                    FigureKind::RoadPsd {
                        params,
                        generator,
                        samples,
                    },
                    _,
                ) => {
                    let sim =
                        road_simulation(&spec.name, study.seed, params, generator, *samples, true)?;
                    let psd = sim.psd.expect("asked for");
                    let curve = |name: &str, values: &[f64], style| Curve {
                        name: name.to_string(),
                        points: psd
                            .frequency
                            .iter()
                            .copied()
                            .zip(values.iter().copied())
                            .collect(),
                        style,
                        errors: Vec::new(),
                    };
                    note = format!(
                        "Welch estimate over {} samples of {} s of the `{}` road at V = {} m/s \
                         (segments of {} steps of {} s), against the first-order road's S_h and \
                         what a road sampled every dt has (S_h folded into |ω| <= π/dt{})",
                        psd.samples,
                        format_number(sim.settings.duration - sim.settings.burn_in),
                        generator.name(),
                        format_number(params.road.velocity),
                        psd.segment,
                        format_number(sim.settings.dt),
                        if matches!(generator, ridelab_sim::Generator::Shinozuka(_)) {
                            ", limited to the harmonics' band"
                        } else {
                            ""
                        }
                    );
                    Drawn::Line {
                        x_label: "Circular frequency ω [rad/s]".into(),
                        y_label: "Road PSD S_h(ω) [m² s/rad]".into(),
                        series: vec![
                            curve("simulated (Welch)", &psd.estimate, CurveStyle::Line),
                            curve("target S_h", &psd.target, CurveStyle::Line),
                            curve("target as sampled", &psd.sampled_target, CurveStyle::Line),
                        ],
                        log_x: true,
                        log_y: true,
                    }
                }
                (
                    FigureKind::RoadStd {
                        params,
                        generator,
                        samples,
                        velocities,
                    },
                    _,
                ) => {
                    let mut simulated = Vec::new();
                    let mut errors = Vec::new();
                    let mut predicted = Vec::new();
                    let sigma = params.road.variance.sqrt();
                    for (i, &v) in velocities.iter().enumerate() {
                        let mut p = *params;
                        p.road.velocity = v;
                        // Independent samples at each speed: a stream per speed.
                        let seed = study.seed.wrapping_add(i as u64 + 1);
                        let sim =
                            road_simulation(&spec.name, seed, &p, generator, *samples, false)?;
                        simulated.push((v, sim.statistics.road.rms));
                        errors.push(sim.statistics.road.ci95);
                        predicted.push((v, sim.road_variance.sqrt()));
                    }
                    note = format!(
                        "{} samples of the `{}` road at each speed, 95% confidence intervals; \
                         the prediction is the generator's variance (docs/model.md section 10: \
                         (2/π) atan(ω_u/(aV)) σ² for the band-limited shinozuka road)",
                        samples,
                        generator.name()
                    );
                    let (lo, hi) = velocities
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                            (a.min(v), b.max(v))
                        });
                    Drawn::Line {
                        x_label: column_label("road.velocity"),
                        y_label: "Road standard deviation [m]".into(),
                        series: vec![
                            Curve {
                                name: format!("simulated ({}), 95% CI", generator.name()),
                                points: simulated,
                                style: CurveStyle::Markers,
                                errors,
                            },
                            Curve {
                                name: "prediction for the generator".into(),
                                points: predicted,
                                style: CurveStyle::LineMarkers,
                                errors: Vec::new(),
                            },
                            Curve {
                                name: "σ of the first-order road".into(),
                                points: vec![(lo, sigma), (hi, sigma)],
                                style: CurveStyle::Line,
                                errors: Vec::new(),
                            },
                        ],
                        log_x: false,
                        log_y: false,
                    }
                }
                (
                    FigureKind::Frontier {
                        params,
                        model,
                        strokes,
                        tyres,
                        ..
                    },
                    Acc::Frontier { mut cloud, stride },
                ) => {
                    let (series, frontier_note) = frontier(params, *model, strokes, tyres);
                    let mut series = series;
                    cloud.sort_by_key(|c| c.0);
                    if !cloud.is_empty() {
                        series.push(Curve {
                            name: "LQR designs of this study".into(),
                            points: cloud.iter().map(|&(_, q, a)| (q, a)).collect(),
                            style: CurveStyle::Markers,
                            errors: Vec::new(),
                        });
                    }
                    note = frontier_note;
                    if stride > 1 {
                        note.push_str(&format!("; about one LQR design in {stride} is drawn"));
                    }
                    Drawn::Line {
                        x_label: column_label("rms_stroke"),
                        y_label: column_label("rms_acceleration"),
                        series,
                        log_x: false,
                        log_y: false,
                    }
                }
                _ => unreachable!("each figure's accumulator is made from its kind"),
            };
            figures.push(FigureData {
                spec: spec.clone(),
                drawn,
                front: front_rows,
                note,
                left_out,
                gaps,
                looks,
            });
        }
        Ok(Collected {
            figures,
            counts: self.counts,
            monte_carlo: self.mc.map(|(mut summary, rows)| {
                summary.rows = rows.into_values().collect();
                summary
            }),
            verdicts: study
                .claims
                .iter()
                .zip(self.claims)
                .map(|(claim, mut acc)| {
                    // A point whose other case never came (a row without its pair) is left
                    // out too.
                    acc.left_out += acc.pending.len();
                    Verdict {
                        claim: claim.clone(),
                        holds: acc.holds,
                        of: acc.holds + acc.fails,
                        left_out: acc.left_out,
                        text: verdict_text(claim, &acc, keys),
                    }
                })
                .collect(),
        })
    }
}

/// Orders texts with numbers in them by the numbers: "V = 9 m/s" before "V = 10 m/s".
fn natural_order(a: &str, b: &str) -> std::cmp::Ordering {
    fn parts(s: &str) -> Vec<Result<f64, &str>> {
        let mut out = Vec::new();
        let mut rest = s;
        while !rest.is_empty() {
            let numeric = |c: char| c.is_ascii_digit() || matches!(c, '.' | 'e' | '-' | '+');
            let starts_number = rest.starts_with(|c: char| c.is_ascii_digit());
            let end = if starts_number {
                rest.find(|c: char| !numeric(c)).unwrap_or(rest.len())
            } else {
                rest.find(|c: char| c.is_ascii_digit())
                    .unwrap_or(rest.len())
            };
            let (head, tail) = rest.split_at(end);
            out.push(if starts_number {
                head.parse::<f64>().map_err(|_| head)
            } else {
                Err(head)
            });
            rest = tail;
        }
        out
    }
    let (pa, pb) = (parts(a), parts(b));
    for (x, y) in pa.iter().zip(&pb) {
        let o = match (x, y) {
            (Ok(x), Ok(y)) => x.total_cmp(y),
            (Err(x), Err(y)) => x.cmp(y),
            (Ok(_), Err(_)) => std::cmp::Ordering::Less,
            (Err(_), Ok(_)) => std::cmp::Ordering::Greater,
        };
        if o.is_ne() {
            return o;
        }
    }
    pa.len().cmp(&pb.len())
}

/// Keeps the first [`MAX_MARKED`] distinct designs by key, whatever the order they come in:
/// a design already marked keeps its smallest key, and the largest key drops out.
fn mark_design(
    marked: &mut Vec<(RowKey, f64, f64, Vec<f64>)>,
    key: RowKey,
    x: f64,
    y: f64,
    swept: &[f64],
) {
    if let Some(m) = marked
        .iter_mut()
        .find(|(_, a, b, _)| same_value(*a, x) && same_value(*b, y))
    {
        if key < m.0 {
            *m = (key, x, y, swept.to_vec());
        }
    } else {
        marked.push((key, x, y, swept.to_vec()));
    }
    marked.sort_by_key(|m| m.0);
    marked.truncate(MAX_MARKED);
}

/// Replaces `front` by the non-dominated rows of `front` and `pending`, by key. Dominance
/// is transitive, so the front of the union of fronts is the front of all rows seen; two
/// objectives are the three-objective case with a constant third.
fn reduce_front(
    front: &mut Vec<Row>,
    pending: &mut Vec<Row>,
    keys: &[&str],
    objectives: &[String],
    cases: &[Case],
) {
    front.append(pending);
    let value = |r: &Row, k: usize| {
        objectives
            .get(k)
            .map_or(0.0, |o| r.get(keys, o).unwrap_or(f64::NAN))
    };
    let pts: Vec<[f64; 3]> = front
        .iter()
        .map(|r| [value(r, 0), value(r, 1), value(r, 2)])
        .collect();
    let keep = pareto::front(&pts);
    let mut on = vec![false; front.len()];
    for i in keep {
        on[i] = true;
    }
    let mut i = 0;
    front.retain(|_| {
        i += 1;
        on[i - 1]
    });
    front.sort_by_key(|r| (r.point, cases.iter().position(|c| *c == r.case)));
}

/// A Monte Carlo run for a road figure: the passive linear car at `params` (its vehicle
/// costs little beside the road), `samples` samples of the `generator` road from `seed`;
/// with the road PSD for `psd`.
fn road_simulation(
    figure: &str,
    seed: u64,
    params: &ridelab_model::Params,
    generator: &ridelab_sim::Generator,
    samples: usize,
    psd: bool,
) -> Result<ridelab_sim::Simulation, StudyError> {
    let settings = ridelab_sim::Settings {
        samples,
        duration: ROAD_DURATION,
        burn_in: ROAD_BURN_IN,
        generator: *generator,
        seed,
        psd: ridelab_sim::PsdSettings {
            samples: if psd { samples } else { 0 },
            ..ridelab_sim::PsdSettings::default()
        },
        ..ridelab_sim::Settings::default()
    };
    ridelab_sim::simulate_point(
        params,
        ridelab_model::Control::Passive,
        ridelab_model::ModelKind::Linear,
        &ridelab_model::Settings::default(),
        &settings,
        &|_| {},
    )
    .map(|(_, sim)| sim)
    .map_err(|e| StudyError::Simulation {
        figure: figure.to_string(),
        source: Box::new(e),
    })
}

/// Simulated time of a road figure's samples, and the part left out, s.
const ROAD_DURATION: f64 = 60.0;
const ROAD_BURN_IN: f64 = 2.0;

/// The curves of a frontier figure: per tyre limit, the least RMS acceleration of the
/// constrained optimal controller at each stroke limit (infeasible limits left out), and of
/// the best passive design (damping and stiffness within a decade of the base) under the
/// same limits; with a note of what was left out.
fn frontier(
    params: &ridelab_model::Params,
    model: ridelab_model::ModelKind,
    strokes: &[f64],
    tyres: &[f64],
) -> (Vec<Curve>, String) {
    use ridelab_model::constrained::{Limits, Method};
    use ridelab_optimize::{Limit, Metric, Objective, PassiveProblem};
    let mut series = Vec::new();
    let mut infeasible = 0;
    let mut unsolved = 0;
    let mut passive_failed = 0;
    let settings = ridelab_model::Settings::default();
    for &t in tyres {
        let mut active = Vec::new();
        let mut passive = Vec::new();
        for &s in strokes {
            let limits = Limits {
                stroke: Some(s),
                tyre_deflection: Some(t),
                control_force: None,
            };
            match ridelab_model::evaluate_constrained(
                params,
                model,
                &limits,
                Method::Dual,
                &settings,
            ) {
                Ok(c) if c.evaluation.report.converged() => {
                    active.push((s, c.evaluation.metrics.rms_acceleration()));
                }
                Ok(_) | Err(ridelab_model::ModelError::Infeasible { .. }) => infeasible += 1,
                // A search that fails otherwise is counted, not hidden (none does at the
                // shipped studies' pairs, rho4 = 0 included: crates/model/tests/constrained.rs).
                Err(_) => unsolved += 1,
            }
            let problem = PassiveProblem::new(*params).map(|mut p| {
                p.model = model;
                p.objective = Objective::RmsAcceleration;
                p.limits = vec![
                    Limit {
                        metric: Metric::RmsStroke,
                        value: s,
                    },
                    Limit {
                        metric: Metric::RmsTyreDeflection,
                        value: t,
                    },
                ];
                p
            });
            match problem.and_then(|p| {
                ridelab_optimize::optimize_passive(&p, &ridelab_optimize::Settings::default())
            }) {
                Ok(o) if o.report.status == ridelab_optimize::Status::Converged => {
                    passive.push((s, o.evaluation.metrics.rms_acceleration()));
                }
                _ => passive_failed += 1,
            }
        }
        let mm = format_number(1e3 * t);
        series.push(Curve {
            name: format!("optimal control, tyre deflection <= {mm} mm"),
            points: active,
            style: CurveStyle::LineMarkers,
            errors: Vec::new(),
        });
        series.push(Curve {
            name: format!("best passive, tyre deflection <= {mm} mm"),
            points: passive,
            style: CurveStyle::LineMarkers,
            errors: Vec::new(),
        });
    }
    let mut note = format!(
        "at V = {} m/s, {} model; the optimal controllers minimize rho1 E[y1''^2] + rho4 \
         E[u^2] with rho4 = {}{} under the limits (by duality, docs/model.md section 7), the \
         passive designs the RMS acceleration over damping and stiffness within a decade of \
         the base",
        format_number(params.road.velocity),
        model.name(),
        format_number(params.weights.rho4),
        if params.weights.rho4 == 0.0 {
            " (the least RMS acceleration)"
        } else {
            ""
        }
    );
    if infeasible > 0 {
        note.push_str(&format!(
            "; {infeasible} stroke and tyre limit pairs no controller meets are left out"
        ));
    }
    if unsolved > 0 {
        note.push_str(&format!(
            "; at {unsolved} limit pairs the constrained design was not found (ridelab eval \
             --control constrained says why) and is left out"
        ));
    }
    if passive_failed > 0 {
        note.push_str(&format!(
            "; {passive_failed} limit pairs no passive design within the bounds meets are left out"
        ));
    }
    (series, note)
}

/// Appends `text` to a caption note, separated by "; ".
fn note_push(note: &mut String, text: &str) {
    if !note.is_empty() {
        note.push_str("; ");
    }
    note.push_str(text);
}

/// The lower limits of ISO 2631-1 Annex C's comfort bands (m/s^2), with their names.
const COMFORT_BANDS: [(f64, &str); 5] = [
    (0.315, "a little uncomfortable"),
    (0.5, "fairly uncomfortable"),
    (0.8, "uncomfortable"),
    (1.25, "very uncomfortable"),
    (2.0, "extremely uncomfortable"),
];

/// Horizontal lines from `lo` to `hi` at the comfort bands' lower limits.
fn comfort_bands(lo: f64, hi: f64) -> Vec<Curve> {
    COMFORT_BANDS
        .iter()
        .map(|&(a, name)| Curve {
            name: format!("ISO 2631: {name} from {} m/s²", format_number(a)),
            points: vec![(lo, a), (hi, a)],
            style: CurveStyle::Line,
            errors: Vec::new(),
        })
        .collect()
}

/// The designs of `cases` at `params`, each evaluated once (failures named in the note).
fn figure_designs(
    study: &Study,
    params: &ridelab_model::Params,
    cases: &[Case],
    note: &mut String,
) -> Vec<(Case, ridelab_model::Evaluation)> {
    let mut out = Vec::new();
    for case in cases {
        match ridelab_model::evaluate(
            &case.params(params),
            case.control,
            case.model,
            &study.settings,
        ) {
            Ok(e) if e.report.converged() => out.push((*case, e)),
            Ok(_) => note_push(note, &format!("{} left out: not converged", case.name())),
            Err(e) => note_push(note, &format!("{} left out: {e}", case.name())),
        }
    }
    out
}

/// How a response column is drawn: its scale to display units, the unit, and the label.
fn response_axis(y: &str) -> (f64, &'static str, &'static str) {
    match y {
        "rms_weighted_acceleration" => (1.0, "m/s²", "Wk-weighted acceleration"),
        "rms_stroke" => (1e3, "mm", "suspension stroke"),
        "rms_tyre_deflection" => (1e3, "mm", "tyre deflection"),
        "rms_control_force" => (1.0, "N", "control force"),
        _ => (1.0, "m/s²", "sprung-mass acceleration"),
    }
}

fn psd_figure(
    figure: &str,
    study: &Study,
    params: &ridelab_model::Params,
    y: &str,
    cases: &[Case],
) -> Result<(Drawn, String), StudyError> {
    let mut note = format!(
        "one-sided PSDs of the equivalent-linear closed loop at V = {} m/s (its transfer \
         function from the road noise, docs/model.md section 9; each curve's integral is the \
         variance)",
        format_number(params.road.velocity)
    );
    let designs = figure_designs(study, params, cases, &mut note);
    // 0.1 to 100 Hz, 60 points per decade.
    let freqs: Vec<f64> = (0..=180)
        .map(|i| 0.1 * 10f64.powf(i as f64 / 60.0))
        .collect();
    let (scale, unit, noun) = response_axis(y);
    let mut series = Vec::new();
    let mut peak: f64 = 0.0;
    for (case, e) in &designs {
        let spectrum =
            ridelab_model::response::psd(e, &freqs).map_err(|source| StudyError::Figure {
                figure: figure.to_string(),
                source: Box::new(source),
            })?;
        let pick = |p: &ridelab_model::response::PsdPoint| match y {
            "rms_weighted_acceleration" => p.weighted_acceleration,
            "rms_stroke" => p.stroke,
            "rms_tyre_deflection" => p.tyre_deflection,
            "rms_control_force" => p.control_force,
            _ => p.acceleration,
        };
        let points: Vec<(f64, f64)> = spectrum
            .iter()
            .map(|p| (p.frequency, scale * scale * pick(p)))
            .collect();
        peak = points.iter().fold(peak, |m, p| m.max(p.1));
        series.push(Curve {
            name: case.name(),
            points,
            style: CurveStyle::Line,
            errors: Vec::new(),
        });
        if y == "rms_acceleration" {
            series.push(Curve {
                name: format!("{}, Wk-weighted", case.name()),
                points: spectrum
                    .iter()
                    .map(|p| (p.frequency, p.weighted_acceleration))
                    .collect(),
                style: CurveStyle::Line,
                errors: Vec::new(),
            });
        }
    }
    if matches!(y, "rms_acceleration" | "rms_weighted_acceleration") && peak > 0.0 {
        // The weighting's shape on the same axes: |Wk|^2 scaled to the largest PSD.
        series.push(Curve {
            name: "|Wk|² (ISO 2631-1), scaled to the largest PSD".into(),
            points: freqs
                .iter()
                .map(|&f| (f, peak * ridelab_model::iso::wk_magnitude(f).powi(2)))
                .collect(),
            style: CurveStyle::Line,
            errors: Vec::new(),
        });
        note_push(
            &mut note,
            "the weighted PSD is |Wk|² times the raw one; |Wk|² is drawn scaled so that its \
             largest value meets the largest PSD",
        );
    }
    Ok((
        Drawn::Line {
            x_label: "Frequency f [Hz]".into(),
            y_label: format!("PSD of the {noun} [{unit}²/Hz]"),
            series,
            log_x: true,
            log_y: true,
        },
        note,
    ))
}

fn transient_figure(
    figure: &str,
    study: &Study,
    params: &ridelab_model::Params,
    y: &str,
    cases: &[Case],
    duration: f64,
) -> Result<(Drawn, String), StudyError> {
    let mut note = format!(
        "RMS values of the equivalent-linear closed loop at V = {} m/s driving from a smooth \
         road onto the rough one at t = 0 (vehicle, Wk filter and road states all zero; the \
         transient covariance under the stationary gains and coefficients); the flat lines \
         are the stationary values",
        format_number(params.road.velocity)
    );
    let designs = figure_designs(study, params, cases, &mut note);
    let times: Vec<f64> = (0..=1000).map(|i| duration * i as f64 / 1000.0).collect();
    let (scale, unit, noun) = response_axis(y);
    let mut series = Vec::new();
    let mut reached = Vec::new();
    for (case, e) in &designs {
        let zero = ridelab_model::response::at_rest_on_smooth_road(e);
        let points =
            ridelab_model::response::transient(e, Some(&zero), &times).map_err(|source| {
                StudyError::Figure {
                    figure: figure.to_string(),
                    source: Box::new(source),
                }
            })?;
        let pick = |p: &ridelab_model::response::TransientPoint| match y {
            "rms_weighted_acceleration" => p.rms_weighted_acceleration,
            "rms_stroke" => p.rms_stroke,
            "rms_tyre_deflection" => p.rms_tyre_deflection,
            "rms_control_force" => p.rms_control_force,
            _ => p.rms_acceleration,
        };
        let stationary = e
            .named_values()
            .into_iter()
            .find(|(n, _)| *n == y)
            .and_then(|(_, v)| v)
            .unwrap_or(f64::NAN);
        let curve: Vec<(f64, f64)> = points.iter().map(|p| (p.time, scale * pick(p))).collect();
        // The first time the value reaches 95% of the stationary one, interpolated.
        let target = 0.95 * scale * stationary;
        let t95 = curve.windows(2).find_map(|w| {
            (w[0].1 < target && w[1].1 >= target)
                .then(|| w[0].0 + (target - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
        });
        let t95 = if curve.first().is_some_and(|p| p.1 >= target) {
            Some(0.0)
        } else {
            t95
        };
        reached.push(match t95 {
            Some(t) => format!(
                "{} reaches 95% at {} s",
                case.name(),
                format_number(round3(t))
            ),
            None => format!(
                "{} does not reach 95% within {} s",
                case.name(),
                format_number(duration)
            ),
        });
        series.push(Curve {
            name: case.name(),
            points: curve,
            style: CurveStyle::Line,
            errors: Vec::new(),
        });
        series.push(Curve {
            name: format!("{}, stationary", case.name()),
            points: vec![(0.0, scale * stationary), (duration, scale * stationary)],
            style: CurveStyle::Line,
            errors: Vec::new(),
        });
    }
    if !reached.is_empty() {
        note_push(&mut note, &reached.join(", "));
    }
    Ok((
        Drawn::Line {
            x_label: "Time t [s]".into(),
            y_label: format!("RMS {noun} [{unit}]"),
            series,
            log_x: false,
            log_y: false,
        },
        note,
    ))
}

/// `x` to three significant digits.
fn round3(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = 10f64.powi(2 - x.abs().log10().floor() as i32);
    (x * e).round() / e
}

fn road_class_figure(params: &ridelab_model::Params, classes: &[String]) -> (Drawn, String) {
    use ridelab_model::road::{iso_8608_variance, ISO_8608, ISO_8608_N0};
    let a = params.road.roughness;
    // 0.01 to 10 cycle/m, 40 points per decade.
    let n: Vec<f64> = (0..=120)
        .map(|i| 0.01 * 10f64.powf(i as f64 / 40.0))
        .collect();
    let mut series = Vec::new();
    for class in classes {
        let gd = ISO_8608
            .iter()
            .find(|(c, _)| c == class)
            .map_or(f64::NAN, |c| c.1);
        let variance = iso_8608_variance(class, a).unwrap_or(f64::NAN);
        series.push(Curve {
            name: format!(
                "class {class}: Gd(n0) = {} × 10⁻⁶ m³",
                format_number(gd * 1e6)
            ),
            points: n
                .iter()
                .map(|&x| (x, gd * (x / ISO_8608_N0).powi(-2)))
                .collect(),
            style: CurveStyle::Line,
            errors: Vec::new(),
        });
        let pi2 = 4.0 * std::f64::consts::PI * std::f64::consts::PI;
        series.push(Curve {
            name: format!(
                "first-order road fitted to {class}: σ = {} mm",
                format_number(round3(1e3 * variance.sqrt()))
            ),
            points: n
                .iter()
                .map(|&x| (x, 4.0 * variance * a / (a * a + pi2 * x * x)))
                .collect(),
            style: CurveStyle::LineMarkers,
            errors: Vec::new(),
        });
    }
    let ratio = |x: f64| {
        let pi2 = 4.0 * std::f64::consts::PI * std::f64::consts::PI;
        pi2 * x * x / (a * a + pi2 * x * x)
    };
    let note = format!(
        "one-sided displacement PSDs in spatial frequency; the first-order road of roughness \
         a = {} 1/m has σ² = π² Gd(n0) n0² / a, which matches each class asymptotically \
         (docs/model.md section 4): its PSD is {} of the class's at 0.05 cycle/m, {} at n0 = \
         0.1 and {} at 0.5 cycle/m, and flat below a / 2π = {} cycle/m where the class keeps \
         rising",
        format_number(a),
        format_number(round3(ratio(0.05))),
        format_number(round3(ratio(0.1))),
        format_number(round3(ratio(0.5))),
        format_number(round3(a / (2.0 * std::f64::consts::PI)))
    );
    (
        Drawn::Line {
            x_label: "Spatial frequency n [cycle/m]".into(),
            y_label: "Displacement PSD Gd(n) [m³]".into(),
            series,
            log_x: true,
            log_y: true,
        },
        note,
    )
}
