//! The serde image of a study file (`*Spec` types) and its conversion into a validated
//! [`Study`]. Every spec struct denies unknown fields, and every value that can be wrong
//! keeps its span, so that each error names the file, line and column.

use std::collections::BTreeMap;

use rayon::prelude::*;
use ridelab_model::{Control, ModelError, Params, Settings, KEYS};
use serde::Deserialize;
use toml::Spanned;

use crate::error::Source;
use crate::study::{
    Axis, AxisValues, Case, Claim, Expect, FigureKind, FigureSpec, Mode, MonteCarlo, Study, Sweep,
    DEFAULT_BLOCK, MAX_EVALUATIONS,
};
use crate::{column_label, is_metric, StudyError};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudySpec {
    name: Spanned<String>,
    title: Option<Spanned<String>>,
    description: Option<Spanned<String>>,
    seed: Option<Spanned<i64>>,
    #[serde(default)]
    base: BaseSpec,
    #[serde(default)]
    settings: SettingsSpec,
    cases: Option<Spanned<Vec<Spanned<String>>>>,
    sweep: Option<SweepSpec>,
    #[serde(default)]
    figure: Vec<FigureSpecRaw>,
    monte_carlo: Option<MonteCarloSpec>,
    #[serde(default)]
    claim: Vec<ClaimSpec>,
}

/// A `[[claim]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClaimSpec {
    text: Spanned<String>,
    metric: Spanned<String>,
    expect: Spanned<String>,
    compare: Option<Spanned<Vec<Spanned<String>>>>,
    case: Option<Spanned<String>>,
    within: Value,
}

/// The `[monte_carlo]` section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MonteCarloSpec {
    samples: Option<Spanned<i64>>,
    duration: Value,
    burn_in: Value,
    dt: Value,
    road: Option<Spanned<String>>,
    seed: Option<Spanned<i64>>,
    every: Option<Spanned<i64>>,
    cases: Option<Spanned<Vec<Spanned<String>>>>,
}

type Value = Option<Spanned<f64>>;

/// The `[base.*]` tables: every value given, under its parameter key. The tables and their
/// fields are the groups and names of the model's key table (`vehicle.sprung_mass` is
/// `sprung_mass` in `[base.vehicle]`); anything else is an unknown field, reported where it
/// stands, as for the other spec structs.
#[derive(Debug, Default)]
struct BaseSpec {
    /// In key-table order, so that the first invalid value reported does not depend on
    /// the order of the file.
    values: Vec<(&'static str, Spanned<f64>)>,
    /// `class` in `[base.road]`: an ISO 8608 road class, which sets road.variance.
    road_class: Option<Spanned<String>>,
}

impl BaseSpec {
    /// Every value given, under its parameter key.
    fn entries(&self) -> Vec<(&'static str, &Spanned<f64>)> {
        self.values.iter().map(|(k, v)| (*k, v)).collect()
    }
}

/// The groups of the key table (`vehicle`, `hysteresis`, ...) in order.
fn base_groups() -> Vec<&'static str> {
    let mut groups: Vec<&str> = Vec::new();
    for key in KEYS {
        let (group, _) = key.split_once('.').unwrap_or((key, ""));
        if !groups.contains(&group) {
            groups.push(group);
        }
    }
    groups
}

/// serde's wording of an unknown field, so that these read like every other spec error.
fn unknown_field(field: &str, expected: &[&str]) -> String {
    let names: Vec<String> = expected.iter().map(|n| format!("`{n}`")).collect();
    match names.as_slice() {
        [] => format!("unknown field `{field}`, there are no fields"),
        [one] => format!("unknown field `{field}`, expected {one}"),
        [a, b] => format!("unknown field `{field}`, expected {a} or {b}"),
        _ => format!(
            "unknown field `{field}`, expected one of {}",
            names.join(", ")
        ),
    }
}

impl<'de> Deserialize<'de> for BaseSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::{DeserializeSeed, Error, MapAccess, Visitor};
        use std::fmt;

        /// A name that must be one of the first of `names`' pairs, read as the second;
        /// checked as the key is read, so that an unknown one is reported where it stands.
        struct Name<'a>(&'a [(&'static str, &'static str)]);
        impl<'de> DeserializeSeed<'de> for Name<'_> {
            type Value = &'static str;
            fn deserialize<D: serde::Deserializer<'de>>(
                self,
                d: D,
            ) -> Result<Self::Value, D::Error> {
                let name = String::deserialize(d)?;
                match self.0.iter().find(|(n, _)| *n == name) {
                    Some((_, value)) => Ok(value),
                    None => {
                        let names: Vec<&str> = self.0.iter().map(|(n, _)| *n).collect();
                        Err(D::Error::custom(unknown_field(&name, &names)))
                    }
                }
            }
        }

        /// The table of one group: its fields' values under their keys.
        struct Group<'a> {
            group: &'static str,
            out: &'a mut Vec<(&'static str, Spanned<f64>)>,
            road_class: &'a mut Option<Spanned<String>>,
        }
        impl<'de> DeserializeSeed<'de> for Group<'_> {
            type Value = ();
            fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
                d.deserialize_map(self)
            }
        }
        impl<'de> Visitor<'de> for Group<'_> {
            type Value = ();
            // The wording of the derived structs these tables were (`struct VehicleSpec`),
            // so that the messages stay those of earlier versions.
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                let mut chars = self.group.chars();
                let first = chars.next().map(|c| c.to_ascii_uppercase());
                write!(
                    f,
                    "struct {}{}Spec",
                    first.unwrap_or_default(),
                    chars.as_str()
                )
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
                // `vehicle.sprung_mass` is `sprung_mass` in `[base.vehicle]`.
                let mut fields: Vec<(&'static str, &'static str)> = KEYS
                    .iter()
                    .filter_map(|&k| Some((k.strip_prefix(self.group)?.strip_prefix('.')?, k)))
                    .collect();
                if self.group == "road" {
                    fields.push(("class", "road.class"));
                }
                while let Some(key) = map.next_key_seed(Name(&fields))? {
                    if key == "road.class" {
                        *self.road_class = Some(map.next_value()?);
                        continue;
                    }
                    let value: Spanned<f64> = map.next_value()?;
                    self.out.push((key, value));
                }
                Ok(())
            }
        }

        struct Groups;
        impl<'de> Visitor<'de> for Groups {
            type Value = BaseSpec;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("struct BaseSpec")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<BaseSpec, A::Error> {
                let mut values = Vec::new();
                let mut road_class = None;
                let groups: Vec<_> = base_groups().into_iter().map(|g| (g, g)).collect();
                while let Some(group) = map.next_key_seed(Name(&groups))? {
                    map.next_value_seed(Group {
                        group,
                        out: &mut values,
                        road_class: &mut road_class,
                    })?;
                }
                values.sort_by_key(|(key, _): &(&str, _)| KEYS.iter().position(|k| k == key));
                Ok(BaseSpec { values, road_class })
            }
        }

        deserializer.deserialize_map(Groups)
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SettingsSpec {
    tolerance: Value,
    max_iterations: Option<Spanned<i64>>,
    relaxation: Value,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSpec {
    mode: Option<Spanned<String>>,
    samples: Option<Spanned<i64>>,
    block: Option<Spanned<i64>>,
    #[serde(default, deserialize_with = "axis_list")]
    axis: Vec<AxisSpec>,
}

/// The `[[sweep.axis]]` tables. One table where a list belongs is almost always
/// `[sweep.axis]` written with single brackets, which gets a message that says so.
fn axis_list<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<AxisSpec>, D::Error> {
    use serde::de::{Error, MapAccess, SeqAccess, Visitor};

    struct Axes;
    impl<'de> Visitor<'de> for Axes {
        type Value = Vec<AxisSpec>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a list of axes, each a `[[sweep.axis]]` table")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut axes = Vec::new();
            while let Some(axis) = seq.next_element()? {
                axes.push(axis);
            }
            Ok(axes)
        }
        fn visit_map<A: MapAccess<'de>>(self, _: A) -> Result<Self::Value, A::Error> {
            Err(A::Error::custom(
                "`sweep.axis` is one table here, but the axes are a list: write each axis \
                 under a header of its own, `[[sweep.axis]]` (double brackets, not \
                 `[sweep.axis]`)",
            ))
        }
    }
    d.deserialize_seq(Axes)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisSpec {
    key: Spanned<String>,
    values: Option<Spanned<Vec<Spanned<f64>>>>,
    from: Value,
    to: Value,
    steps: Option<Spanned<i64>>,
    scale: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FigureSpecRaw {
    kind: Spanned<String>,
    name: Option<Spanned<String>>,
    title: Option<Spanned<String>>,
    x: Option<Spanned<String>>,
    y: Option<Spanned<String>>,
    objectives: Option<Spanned<Vec<Spanned<String>>>>,
    columns: Option<Spanned<Vec<Spanned<String>>>>,
    colour: Option<Spanned<String>>,
    cases: Option<Spanned<Vec<Spanned<String>>>>,
    mark: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(rename = "where")]
    filter: Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
    amplitudes: Option<Spanned<Vec<f64>>>,
    set: Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
    road: Option<Spanned<String>>,
    samples: Option<Spanned<i64>>,
    velocities: Option<Spanned<Vec<f64>>>,
    strokes: Option<Spanned<Vec<f64>>>,
    tyres: Option<Spanned<Vec<f64>>>,
    model: Option<Spanned<String>>,
    log_x: Option<Spanned<bool>>,
    log_y: Option<Spanned<bool>>,
    duration: Option<Spanned<f64>>,
    classes: Option<Spanned<Vec<Spanned<String>>>>,
    bands: Option<Spanned<String>>,
}

/// Where the study file sets `key`: its sweep axis, else its base value.
fn setter(spec: &StudySpec, key: &str) -> Option<usize> {
    let axis = spec
        .sweep
        .iter()
        .flat_map(|s| &s.axis)
        .find(|a| a.key.get_ref() == key)
        .map(|a| a.key.span().start);
    axis.or_else(|| {
        spec.base
            .entries()
            .into_iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v.span().start)
    })
}

/// Parses and validates a study file. `file` names it in error messages.
///
/// # Errors
///
/// [`StudyError::Spec`] with the line and column of the first problem found: TOML syntax,
/// an unknown key, a value of the wrong type or out of range, a lower bound above an upper
/// bound, an inconsistent sweep or figure.
pub fn parse(file: &str, text: &str) -> Result<Study, StudyError> {
    let src = Source { file, text };
    let spec: StudySpec = toml::from_str(text).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        let message = e
            .message()
            .trim_end()
            .replace("expected i64", "expected an integer")
            .replace("expected f64", "expected a number");
        match field_at(text, offset) {
            Some(field) if !message.contains(&format!("`{field}`")) => {
                src.error(offset, format!("`{field}`: {message}"))
            }
            _ => src.error(offset, message),
        }
    })?;
    convert(&src, spec)
}

/// The dotted name of the key assigned on the line of `offset` (with its table header),
/// for errors the TOML parser reports by position only.
fn field_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let (key, _) = line.split_once('=')?;
    let key = key.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') {
        return None;
    }
    let table = text[..start].lines().rev().find_map(|l| {
        let l = l.trim();
        l.starts_with('[')
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    });
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// Which check of a planned point failed: the active control's weights
/// (`Params::validate`) or the scales the solvers resolve (`check_scales`).
enum PointCheck {
    Weights,
    Scales,
}

fn convert(src: &Source<'_>, spec: StudySpec) -> Result<Study, StudyError> {
    let name = spec.name.get_ref().clone();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.')
        || name.starts_with('.')
    {
        return Err(src.error(
            spec.name.span().start,
            format!(
                "`name` = {name:?}: expected a file name of letters, digits, `-`, `_` and `.` \
                 (the default output directory is reports/<name>/)"
            ),
        ));
    }
    let seed = match &spec.seed {
        None => 0,
        Some(s) => u64::try_from(*s.get_ref()).map_err(|_| {
            src.error(
                s.span().start,
                format!("`seed` = {}: expected an integer >= 0", s.get_ref()),
            )
        })?,
    };

    let mut base = Params::default();
    for (key, v) in spec.base.entries() {
        base.set(key, *v.get_ref())
            .map_err(|e| src.error(v.span().start, format!("`base.{key}`: {e}")))?;
    }
    if let Some(class) = &spec.base.road_class {
        let at = class.span().start;
        if spec
            .base
            .entries()
            .iter()
            .any(|(k, _)| *k == "road.variance")
        {
            return Err(src.error(
                at,
                "`base.road.class` sets road.variance: give one of the two, not both",
            ));
        }
        let swept = spec.sweep.as_ref().and_then(|s| {
            s.axis
                .iter()
                .find(|a| matches!(a.key.get_ref().as_str(), "road.variance" | "road.roughness"))
        });
        if let Some(axis) = swept {
            return Err(src.error(
                axis.key.span().start,
                format!(
                    "`{}` is swept, but `base.road.class` fixes road.variance from the base \
                     roughness: sweep one or give the class",
                    axis.key.get_ref()
                ),
            ));
        }
        let variance = ridelab_model::road::iso_8608_variance(class.get_ref(), base.road.roughness)
            .ok_or_else(|| {
                src.error(
                    at,
                    format!(
                        "`base.road.class` = {:?}: expected an ISO 8608 class, \"A\" to \"H\"",
                        class.get_ref()
                    ),
                )
            })?;
        base.set("road.variance", variance)
            .map_err(|e| src.error(at, format!("`base.road.class`: {e}")))?;
    }
    let settings = convert_settings(src, &spec.settings)?;

    let cases = match &spec.cases {
        None => Case::ALL.to_vec(),
        Some(list) => {
            let cases = parse_cases(src, "cases", list)?;
            if cases.is_empty() {
                return Err(src.error(
                    list.span().start,
                    "`cases`: expected at least one case, e.g. \"active nonlinear\"",
                ));
            }
            cases
        }
    };

    let sweep = match &spec.sweep {
        None => Sweep {
            mode: Mode::Grid,
            axes: Vec::new(),
            samples: 0,
            block: DEFAULT_BLOCK,
        },
        Some(s) => convert_sweep(src, &base, s, spec.monte_carlo.is_some())?,
    };
    // The size first, from the axes alone: a plan too large to hold is never built.
    let points = sweep.len();
    let evaluations = points.and_then(|n| n.checked_mul(cases.len()));
    if evaluations.is_none_or(|e| e > MAX_EVALUATIONS) {
        let offset = spec
            .sweep
            .as_ref()
            .and_then(|s| s.axis.first())
            .map_or(0, |a| a.key.span().start);
        return Err(src.error(
            offset,
            match (points, evaluations) {
                (Some(p), Some(e)) => format!(
                    "the study has {p} points x {} cases = {e} evaluations; at most \
                     {MAX_EVALUATIONS} fit one run (split it into several studies)",
                    cases.len()
                ),
                // Only a grid's product of axis lengths can pass what can be counted.
                _ => {
                    let counts: Vec<String> = sweep
                        .axes
                        .iter()
                        .map(|a| format!("{} (`{}`)", a.values.len(), a.key))
                        .collect();
                    let product: f64 = sweep.axes.iter().map(|a| a.values.len() as f64).product();
                    format!(
                        "the axes give {} = {product:.1e} points x {} cases, more evaluations \
                         than can be counted (over {:.1e}); at most {MAX_EVALUATIONS} fit one \
                         run (split it into several studies)",
                        counts.join(" x "),
                        cases.len(),
                        usize::MAX as f64
                    )
                }
            },
        ));
    }
    let plan = sweep.plan(seed);
    // Cross-parameter conditions (the control weight of active control) and the scales
    // the solvers resolve (ridelab_model::check_scales) depend on the combination of
    // values (a point out of the scales would only fail when run), so every planned point
    // is checked: in parallel, and the first failure in point order is reported.
    let failed = (0..plan.len())
        .into_par_iter()
        .map_init(Vec::new, |swept, i| {
            plan.point_into(i, swept);
            let p = crate::Plan::params_at(&base, &sweep.axes, swept);
            let invalid = cases
                .iter()
                .filter(|c| c.control == Control::Active)
                .find_map(|case| {
                    case.params(&p)
                        .validate(case.control)
                        .err()
                        .map(|e| (i, case, PointCheck::Weights, e))
                });
            invalid.or_else(|| {
                cases.iter().find_map(|case| {
                    ridelab_model::check_scales(&p, case.control, case.model)
                        .err()
                        .map(|e| (i, case, PointCheck::Scales, e))
                })
            })
        })
        .find_map_first(|failure| failure);
    match failed {
        Some((i, case, PointCheck::Weights, e)) => {
            // Point at what sets the offending weight: its axis, its base value, or the
            // cases.
            let offset = ["weights.rho4", "weights.rho1", "vehicle.sprung_mass"]
                .iter()
                .find_map(|k| setter(&spec, k))
                .or_else(|| spec.cases.as_ref().map(|c| c.span().start))
                .unwrap_or(0);
            return Err(src.error(
                offset,
                format!("point {i} is invalid for the {} case: {e}", case.name()),
            ));
        }
        Some((i, case, PointCheck::Scales, e)) => {
            let offset = match &e {
                ModelError::OutOfScale { key, .. } => setter(&spec, key),
                _ => None,
            }
            .unwrap_or(0);
            return Err(src.error(
                offset,
                format!(
                    "point {i} is out of the scales the solvers resolve for the {} case: {e}",
                    case.name()
                ),
            ));
        }
        None => {}
    }

    let mut study = Study {
        name,
        title: text(src, "title", &spec.title)?,
        description: text(src, "description", &spec.description)?,
        seed,
        base,
        settings,
        cases,
        sweep,
        figures: Vec::new(),
        monte_carlo: None,
        claims: Vec::new(),
    };
    if let Some(mc) = &spec.monte_carlo {
        study.monte_carlo = Some(convert_monte_carlo(src, &study.cases, mc)?);
    }
    for c in &spec.claim {
        let claim = convert_claim(src, &study, c)?;
        study.claims.push(claim);
    }
    let mut figures = Vec::new();
    for (i, f) in spec.figure.iter().enumerate() {
        let fig = convert_figure(src, &study, &plan, i, f)?;
        if figures.iter().any(|g: &FigureSpec| g.name == fig.name) {
            let offset = f
                .name
                .as_ref()
                .map_or(f.kind.span().start, |n| n.span().start);
            return Err(src.error(offset, format!("figure name `{}` is used twice", fig.name)));
        }
        figures.push(fig);
    }
    study.figures = figures;
    Ok(study)
}

/// Free text for the report: any characters but control characters (which no SVG or
/// HTML can hold), line breaks and tabs aside.
fn text(
    src: &Source<'_>,
    field: &str,
    value: &Option<Spanned<String>>,
) -> Result<String, StudyError> {
    let Some(v) = value else {
        return Ok(String::new());
    };
    if let Some(c) = v
        .get_ref()
        .chars()
        .find(|c| c.is_control() && *c != '\n' && *c != '\t')
    {
        return Err(src.error(
            v.span().start,
            format!(
                "`{field}` contains the control character U+{:04X}; expected plain text",
                c as u32
            ),
        ));
    }
    Ok(v.get_ref().clone())
}

/// The `[monte_carlo]` section: the paper's settings (docs/model.md section 10) unless
/// given; every value checked here, naming its field, and the whole by the simulator.
fn convert_monte_carlo(
    src: &Source<'_>,
    study_cases: &[Case],
    s: &MonteCarloSpec,
) -> Result<MonteCarlo, StudyError> {
    let mut settings = ridelab_sim::Settings::default();
    let mut offset = 0;
    let count = |field: &str, v: &Spanned<i64>, lo: i64, hi: i64| {
        let n = *v.get_ref();
        if (lo..=hi).contains(&n) {
            Ok(n)
        } else {
            Err(src.error(
                v.span().start,
                format!("`monte_carlo.{field}` = {n}: expected an integer in {lo}..={hi}"),
            ))
        }
    };
    if let Some(n) = &s.samples {
        settings.samples = count("samples", n, 2, 1_000_000)? as usize;
        offset = n.span().start;
    }
    let positive = |field: &str, v: &Spanned<f64>| {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(src.error(
                v.span().start,
                format!("`monte_carlo.{field}` = {x}: expected a finite time > 0 in s"),
            ))
        }
    };
    if let Some(v) = &s.duration {
        settings.duration = positive("duration", v)?;
        offset = v.span().start;
    }
    if let Some(v) = &s.dt {
        settings.dt = positive("dt", v)?;
        offset = v.span().start;
    }
    if let Some(v) = &s.burn_in {
        let x = *v.get_ref();
        if !(x.is_finite() && x >= 0.0 && x < settings.duration) {
            return Err(src.error(
                v.span().start,
                format!(
                    "`monte_carlo.burn_in` = {x}: expected a time >= 0 s shorter than the \
                     duration ({} s)",
                    settings.duration
                ),
            ));
        }
        settings.burn_in = x;
    }
    if let Some(r) = &s.road {
        settings.generator = ridelab_sim::Generator::from_name(r.get_ref()).ok_or_else(|| {
            src.error(
                r.span().start,
                format!(
                    "`monte_carlo.road` = {:?}: expected \"exact\", \"fft\" or \"shinozuka\"",
                    r.get_ref()
                ),
            )
        })?;
    }
    if let Some(v) = &s.seed {
        settings.seed = u64::try_from(*v.get_ref()).map_err(|_| {
            src.error(
                v.span().start,
                format!(
                    "`monte_carlo.seed` = {}: expected an integer >= 0",
                    v.get_ref()
                ),
            )
        })?;
    }
    let every = match &s.every {
        Some(v) => count("every", v, 1, i64::MAX)? as usize,
        None => 1,
    };
    let cases = match &s.cases {
        Some(list) => {
            let cases = parse_cases(src, "monte_carlo.cases", list)?;
            if let Some(c) = cases.iter().find(|c| !study_cases.contains(c)) {
                return Err(src.error(
                    list.span().start,
                    format!(
                        "`monte_carlo.cases`: case {:?} is not one of the study's cases",
                        c.name()
                    ),
                ));
            }
            if let Some(c) = cases
                .iter()
                .find(|c| c.comfort != ridelab_model::Comfort::Raw)
            {
                return Err(src.error(
                    list.span().start,
                    format!(
                        "`monte_carlo.cases`: case {:?}: {}",
                        c.name(),
                        ridelab_sim::UNSUPPORTED_SHAPED
                    ),
                ));
            }
            cases
        }
        // Frequency-shaped designs are not simulated: by default the section covers the
        // study's other cases.
        None => study_cases
            .iter()
            .copied()
            .filter(|c| c.comfort == ridelab_model::Comfort::Raw)
            .collect(),
    };
    settings
        .validate()
        .map_err(|e| src.error(offset, format!("`monte_carlo`: {e}")))?;
    Ok(MonteCarlo {
        settings,
        every,
        cases,
    })
}

/// A `[[claim]]`: `expect = "lower"` or `"higher"` with `compare = [case A, case B]` (A
/// is expected lower or higher than B at every point), or `expect = "agrees"` with a `case`
/// of the `[monte_carlo]` section and an optional relative tolerance `within` (default 0).
fn convert_claim(src: &Source<'_>, study: &Study, c: &ClaimSpec) -> Result<Claim, StudyError> {
    let text = text(src, "claim.text", &Some(c.text.clone()))?;
    if text.trim().is_empty() {
        return Err(src.error(c.text.span().start, "`claim.text` is empty"));
    }
    let metric = c.metric.get_ref();
    if !is_metric(metric) {
        return Err(src.error(
            c.metric.span().start,
            format!(
                "`claim.metric` = {metric:?}: expected a result ({})",
                crate::results::METRICS.join(", ")
            ),
        ));
    }
    let case_in_study = |s: &Spanned<String>, field: &str| -> Result<Case, StudyError> {
        let case = Case::parse(s.get_ref())
            .filter(|c| study.cases.contains(c))
            .ok_or_else(|| {
                src.error(
                    s.span().start,
                    format!(
                        "`{field}`: {:?} is not one of the study's cases ({})",
                        s.get_ref(),
                        study
                            .cases
                            .iter()
                            .map(|c| c.name())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
        Ok(case)
    };
    let no_field = |field: &str, span: Option<usize>, kind: &str| -> Result<(), StudyError> {
        match span {
            Some(at) => Err(src.error(
                at,
                format!("`claim.{field}` does not apply to `expect = \"{kind}\"`"),
            )),
            None => Ok(()),
        }
    };
    let expect = match c.expect.get_ref().as_str() {
        kind @ ("lower" | "higher") => {
            no_field("case", span_of(&c.case), kind)?;
            no_field("within", span_of(&c.within), kind)?;
            let Some(list) = &c.compare else {
                return Err(src.error(
                    c.expect.span().start,
                    format!("`expect = \"{kind}\"` needs `compare = [case A, case B]`"),
                ));
            };
            let cases = list.get_ref();
            if cases.len() != 2 {
                return Err(src.error(
                    list.span().start,
                    "`claim.compare`: expected two cases, [case A, case B]",
                ));
            }
            let a = case_in_study(&cases[0], "claim.compare")?;
            let b = case_in_study(&cases[1], "claim.compare")?;
            if a == b {
                return Err(src.error(list.span().start, "`claim.compare`: the same case twice"));
            }
            if kind == "lower" {
                Expect::Lower(a, b)
            } else {
                Expect::Higher(a, b)
            }
        }
        "agrees" => {
            no_field("compare", span_of(&c.compare), "agrees")?;
            let Some(mc) = &study.monte_carlo else {
                return Err(src.error(
                    c.expect.span().start,
                    "`expect = \"agrees\"` compares with Monte Carlo: the study needs a \
                     [monte_carlo] section",
                ));
            };
            let Some(case) = &c.case else {
                return Err(src.error(
                    c.expect.span().start,
                    "`expect = \"agrees\"` needs `case`, a case of [monte_carlo]",
                ));
            };
            let case_value = case_in_study(case, "claim.case")?;
            if !mc.cases.contains(&case_value) {
                return Err(src.error(
                    case.span().start,
                    format!(
                        "`claim.case` = {:?} is not simulated ([monte_carlo] cases)",
                        case.get_ref()
                    ),
                ));
            }
            if !crate::results::MC_COLUMNS.contains(&format!("mc_{metric}").as_str()) {
                return Err(src.error(
                    c.metric.span().start,
                    format!(
                        "`claim.metric` = {metric:?}: Monte Carlo estimates rms_acceleration, \
                         rms_stroke, rms_tyre_deflection and rms_control_force"
                    ),
                ));
            }
            let within = match &c.within {
                None => 0.0,
                Some(w) => {
                    let v = *w.get_ref();
                    if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                        return Err(src.error(
                            w.span().start,
                            format!(
                                "`claim.within` = {v}: expected a relative tolerance in [0, 1)"
                            ),
                        ));
                    }
                    v
                }
            };
            Expect::Agrees {
                case: case_value,
                within,
            }
        }
        other => {
            return Err(src.error(
                c.expect.span().start,
                format!("`claim.expect` = {other:?}: expected \"lower\", \"higher\" or \"agrees\""),
            ))
        }
    };
    Ok(Claim {
        text,
        metric: metric.clone(),
        expect,
    })
}

fn convert_settings(src: &Source<'_>, s: &SettingsSpec) -> Result<Settings, StudyError> {
    let mut settings = Settings::default();
    if let Some(t) = &s.tolerance {
        let v = *t.get_ref();
        if !(v > 0.0 && v.is_finite()) {
            return Err(src.error(
                t.span().start,
                format!("`settings.tolerance` = {v}: expected a finite tolerance > 0"),
            ));
        }
        settings.tolerance = v;
    }
    if let Some(n) = &s.max_iterations {
        let v = *n.get_ref();
        if !(1..=1_000_000).contains(&v) {
            return Err(src.error(
                n.span().start,
                format!("`settings.max_iterations` = {v}: expected an integer in 1..=1000000"),
            ));
        }
        settings.max_iterations = v as usize;
    }
    if let Some(r) = &s.relaxation {
        let v = *r.get_ref();
        if !(v > 0.0 && v <= 1.0) {
            return Err(src.error(
                r.span().start,
                format!("`settings.relaxation` = {v}: expected a factor in (0, 1]"),
            ));
        }
        settings.relaxation = v;
    }
    Ok(settings)
}

fn parse_cases(
    src: &Source<'_>,
    field: &str,
    list: &Spanned<Vec<Spanned<String>>>,
) -> Result<Vec<Case>, StudyError> {
    let mut out: Vec<Case> = Vec::new();
    for item in list.get_ref() {
        let case = Case::parse(item.get_ref()).ok_or_else(|| {
            src.error(
                item.span().start,
                format!(
                    "`{field}`: unknown case {:?}; expected one of \"passive nonlinear\", \
                     \"active nonlinear\", \"passive linear\", \"active linear\", \
                     \"active-iso2631 nonlinear\", \"active-iso2631 linear\"",
                    item.get_ref()
                ),
            )
        })?;
        if out.contains(&case) {
            return Err(src.error(
                item.span().start,
                format!("`{field}`: case {:?} is listed twice", item.get_ref()),
            ));
        }
        out.push(case);
    }
    Ok(out)
}

fn known_key(
    src: &Source<'_>,
    field: &str,
    key: &Spanned<String>,
) -> Result<&'static str, StudyError> {
    KEYS.iter()
        .copied()
        .find(|k| *k == key.get_ref())
        .ok_or_else(|| {
            src.error(
                key.span().start,
                format!(
                    "`{field}`: unknown parameter key {:?}; expected one of {}",
                    key.get_ref(),
                    KEYS.join(", ")
                ),
            )
        })
}

fn convert_sweep(
    src: &Source<'_>,
    base: &Params,
    s: &SweepSpec,
    monte_carlo: bool,
) -> Result<Sweep, StudyError> {
    let mode = match &s.mode {
        None => Mode::Grid,
        Some(m) => Mode::parse(m.get_ref()).ok_or_else(|| {
            src.error(
                m.span().start,
                format!(
                    "`sweep.mode` = {:?}: expected \"grid\", \"zip\", \"latin-hypercube\" or \
                     \"random\"",
                    m.get_ref()
                ),
            )
        })?,
    };
    let sampled = matches!(mode, Mode::LatinHypercube | Mode::Random);
    let samples = match (&s.samples, sampled) {
        (Some(n), true) => {
            let v = *n.get_ref();
            if !(1..=MAX_EVALUATIONS as i64).contains(&v) {
                return Err(src.error(
                    n.span().start,
                    format!("`sweep.samples` = {v}: expected an integer in 1..={MAX_EVALUATIONS}"),
                ));
            }
            v as usize
        }
        (None, true) => {
            let offset = s.mode.as_ref().map_or(0, |m| m.span().start);
            return Err(src.error(
                offset,
                format!(
                    "`sweep.samples` is missing: mode {:?} needs a number of samples",
                    mode.name()
                ),
            ));
        }
        (Some(n), false) => {
            return Err(src.error(
                n.span().start,
                format!(
                "`sweep.samples` does not apply to mode {:?} (only to latin-hypercube and random)",
                mode.name()
            ),
            ))
        }
        (None, false) => 0,
    };
    // A block of more points than any plan holds is one block, as MAX_EVALUATIONS is.
    let block = match &s.block {
        None => None,
        Some(n) => {
            let v = *n.get_ref();
            if !(1..=MAX_EVALUATIONS as i64).contains(&v) {
                return Err(src.error(
                    n.span().start,
                    format!(
                        "`sweep.block` = {v}: expected a positive integer, the points per \
                         continuation block (at most {MAX_EVALUATIONS}; 1 evaluates every \
                         point from the cold start)"
                    ),
                ));
            }
            Some(v as usize)
        }
    };
    let mut axes: Vec<Axis> = Vec::new();
    for a in &s.axis {
        let key = known_key(src, "sweep.axis.key", &a.key)?;
        if axes.iter().any(|b| b.key == key) {
            return Err(src.error(a.key.span().start, format!("`{key}` is swept twice")));
        }
        let values = convert_axis(src, key, a, sampled)?;
        // Range of every value (or both bounds) against the parameter's own range.
        let check = |v: f64, offset: usize| {
            let mut p = *base;
            p.set(key, v)
                .map_err(|e| src.error(offset, format!("axis `{key}`: {e}")))
        };
        match &values {
            AxisValues::List(_) => {
                for v in a.values.iter().flat_map(|v| v.get_ref()) {
                    check(*v.get_ref(), v.span().start)?;
                }
            }
            AxisValues::Range { from, to, .. } | AxisValues::Bounds { from, to, .. } => {
                check(*from, a.from.as_ref().map_or(0, |f| f.span().start))?;
                check(*to, a.to.as_ref().map_or(0, |f| f.span().start))?;
            }
        }
        axes.push(Axis { key, values });
    }
    if mode == Mode::Zip {
        if let Some(first) = axes.first() {
            let n = first.values.len();
            for (a, spec) in axes.iter().zip(&s.axis) {
                if a.values.len() != n {
                    return Err(src.error(
                        spec.key.span().start,
                        format!(
                            "mode \"zip\" needs axes of equal length: `{}` has {} values, `{}` \
                             has {n}",
                            a.key,
                            a.values.len(),
                            first.key
                        ),
                    ));
                }
            }
        }
    }
    if sampled && axes.is_empty() {
        let offset = s.mode.as_ref().map_or(0, |m| m.span().start);
        return Err(src.error(
            offset,
            "a sampled sweep needs at least one `[[sweep.axis]]`",
        ));
    }
    let block = block.unwrap_or_else(|| Sweep::default_block(mode, &axes, monte_carlo));
    Ok(Sweep {
        mode,
        axes,
        samples,
        block,
    })
}

fn convert_axis(
    src: &Source<'_>,
    key: &str,
    a: &AxisSpec,
    sampled: bool,
) -> Result<AxisValues, StudyError> {
    let at = a.key.span().start;
    let log = match &a.scale {
        None => false,
        Some(s) => match s.get_ref().as_str() {
            "linear" => false,
            "log" => true,
            other => {
                return Err(src.error(
                    s.span().start,
                    format!("axis `{key}`: `scale` = {other:?}: expected \"linear\" or \"log\""),
                ))
            }
        },
    };
    if let Some(values) = &a.values {
        if sampled {
            return Err(src.error(
                values.span().start,
                format!(
                    "axis `{key}`: a sampled sweep draws values between `from` and `to`; \
                     `values` does not apply"
                ),
            ));
        }
        for (name, present) in [
            ("from", a.from.is_some()),
            ("to", a.to.is_some()),
            ("steps", a.steps.is_some()),
            ("scale", a.scale.is_some()),
        ] {
            if present {
                return Err(src.error(
                    values.span().start,
                    format!(
                        "axis `{key}`: give either `values` or a range (`from`, `to`, \
                         `steps`), not both (`{name}` is set)"
                    ),
                ));
            }
        }
        if values.get_ref().is_empty() {
            return Err(src.error(
                values.span().start,
                format!("axis `{key}`: `values` is empty"),
            ));
        }
        return Ok(AxisValues::List(
            values.get_ref().iter().map(|v| *v.get_ref()).collect(),
        ));
    }
    let (Some(from), Some(to)) = (&a.from, &a.to) else {
        return Err(src.error(
            at,
            format!("axis `{key}`: expected `values = [...]` or a range with `from` and `to`"),
        ));
    };
    let (lo, hi) = (*from.get_ref(), *to.get_ref());
    if !lo.is_finite() || !hi.is_finite() {
        return Err(src.error(
            from.span().start,
            format!("axis `{key}`: bounds must be finite"),
        ));
    }
    if lo > hi {
        return Err(src.error(
            from.span().start,
            format!("axis `{key}`: lower bound `from` = {lo} is above upper bound `to` = {hi}"),
        ));
    }
    if log && lo <= 0.0 {
        return Err(src.error(
            from.span().start,
            format!("axis `{key}`: a log scale needs `from` > 0, got {lo}"),
        ));
    }
    if sampled {
        if let Some(steps) = &a.steps {
            return Err(src.error(
                steps.span().start,
                format!(
                    "axis `{key}`: `steps` does not apply to a sampled sweep (use `sweep.samples`)"
                ),
            ));
        }
        return Ok(AxisValues::Bounds {
            from: lo,
            to: hi,
            log,
        });
    }
    let Some(steps) = &a.steps else {
        return Err(src.error(
            at,
            format!("axis `{key}`: a range needs `steps` (the number of values)"),
        ));
    };
    let n = *steps.get_ref();
    if !(1..=MAX_EVALUATIONS as i64).contains(&n) {
        return Err(src.error(
            steps.span().start,
            format!("axis `{key}`: `steps` = {n}: expected an integer in 1..={MAX_EVALUATIONS}"),
        ));
    }
    if n == 1 && lo != hi {
        return Err(src.error(
            steps.span().start,
            format!("axis `{key}`: `steps` = 1 needs `from` = `to`"),
        ));
    }
    Ok(AxisValues::Range {
        from: lo,
        to: hi,
        steps: n as usize,
        log,
    })
}

/// A quantity a figure can show: a swept key or a result column.
fn quantity(
    src: &Source<'_>,
    study: &Study,
    field: &str,
    name: &Spanned<String>,
    swept_only: bool,
) -> Result<String, StudyError> {
    let n = name.get_ref();
    let swept = study.sweep.axes.iter().any(|a| a.key == n);
    if swept || (!swept_only && is_metric(n)) {
        return Ok(n.clone());
    }
    if !swept_only && crate::results::is_mc_column(n) {
        if study.monte_carlo.is_none() {
            return Err(src.error(
                name.span().start,
                format!("`{field}` = {n:?}: a Monte Carlo column needs a [monte_carlo] section"),
            ));
        }
        return Ok(n.clone());
    }
    let keys: Vec<&str> = study.sweep.axes.iter().map(|a| a.key).collect();
    let expected = if swept_only {
        format!(
            "a swept key ({})",
            if keys.is_empty() {
                "none is swept".into()
            } else {
                keys.join(", ")
            }
        )
    } else {
        format!(
            "a swept key ({}) or a result ({})",
            if keys.is_empty() {
                "none is swept".into()
            } else {
                keys.join(", ")
            },
            crate::results::METRICS.join(", ")
        )
    };
    Err(src.error(
        name.span().start,
        format!("`{field}` = {n:?}: expected {expected}"),
    ))
}

fn quantities(
    src: &Source<'_>,
    study: &Study,
    field: &str,
    list: &Spanned<Vec<Spanned<String>>>,
) -> Result<Vec<String>, StudyError> {
    let mut out: Vec<String> = Vec::new();
    for item in list.get_ref() {
        let q = quantity(src, study, field, item, false)?;
        if out.contains(&q) {
            return Err(src.error(
                item.span().start,
                format!("`{field}`: {q:?} is listed twice"),
            ));
        }
        out.push(q);
    }
    Ok(out)
}

fn convert_filter(
    src: &Source<'_>,
    study: &Study,
    plan: &crate::Plan,
    filter: &Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
) -> Result<Vec<(String, f64)>, StudyError> {
    let Some(filter) = filter else {
        return Ok(Vec::new());
    };
    if matches!(study.sweep.mode, Mode::LatinHypercube | Mode::Random) {
        return Err(src.error(
            filter.span().start,
            "`where` selects points by exact swept values, which a sampled sweep does not have",
        ));
    }
    let mut out = Vec::new();
    for (key, value) in filter.get_ref() {
        let Some(axis) = study.sweep.axes.iter().position(|a| a.key == key) else {
            let keys: Vec<&str> = study.sweep.axes.iter().map(|a| a.key).collect();
            return Err(src.error(
                value.span().start,
                format!(
                    "`where`: {key:?} is not a swept key (swept: {})",
                    keys.join(", ")
                ),
            ));
        };
        let v = *value.get_ref();
        if !(0..plan.len()).any(|i| crate::study::same_value(plan.point(i)[axis], v)) {
            return Err(src.error(
                value.span().start,
                format!("`where`: {key} = {v} is not one of the swept values"),
            ));
        }
        out.push((key.clone(), v));
    }
    Ok(out)
}

/// The fields that only some kinds of figure take, where given.
fn kind_specific_fields(f: &FigureSpecRaw) -> [(&'static str, Option<usize>); 21] {
    [
        ("x", span_of(&f.x)),
        ("y", span_of(&f.y)),
        ("objectives", span_of(&f.objectives)),
        ("columns", span_of(&f.columns)),
        ("colour", span_of(&f.colour)),
        ("cases", span_of(&f.cases)),
        ("mark", span_of(&f.mark)),
        ("where", span_of(&f.filter)),
        ("amplitudes", span_of(&f.amplitudes)),
        ("set", span_of(&f.set)),
        ("road", span_of(&f.road)),
        ("samples", span_of(&f.samples)),
        ("velocities", span_of(&f.velocities)),
        ("strokes", span_of(&f.strokes)),
        ("tyres", span_of(&f.tyres)),
        ("model", span_of(&f.model)),
        ("log_x", span_of(&f.log_x)),
        ("log_y", span_of(&f.log_y)),
        ("duration", span_of(&f.duration)),
        ("classes", span_of(&f.classes)),
        ("bands", span_of(&f.bands)),
    ]
}

/// The kind-specific fields each kind of figure takes.
fn fields_of_kind(kind: &str) -> &'static [&'static str] {
    match kind {
        "line" => &["x", "y", "cases", "where", "log_x", "log_y", "bands"],
        "psd" => &["set", "y", "cases"],
        "transient" => &["set", "y", "cases", "duration"],
        "road-class" => &["set", "classes"],
        "pareto" => &["objectives", "cases", "mark", "where", "log_x", "log_y"],
        "parallel" => &["columns", "colour", "cases", "where"],
        "hysteresis" => &["amplitudes", "set"],
        "road-psd" => &["set", "road", "samples"],
        "frontier" => &["set", "strokes", "tyres", "model", "cases", "where"],
        "road-std" => &["set", "road", "samples", "velocities"],
        _ => &[],
    }
}

fn span_of<T>(v: &Option<Spanned<T>>) -> Option<usize> {
    v.as_ref().map(|s| s.span().start)
}

fn convert_figure(
    src: &Source<'_>,
    study: &Study,
    plan: &crate::Plan,
    index: usize,
    f: &FigureSpecRaw,
) -> Result<FigureSpec, StudyError> {
    let kind_name = f.kind.get_ref().as_str();
    let name = match &f.name {
        Some(n) => {
            let s = n.get_ref();
            if s.is_empty()
                || !s
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return Err(src.error(
                    n.span().start,
                    format!(
                        "figure `name` = {s:?}: expected letters, digits, `-` and `_` (it \
                         names the files)"
                    ),
                ));
            }
            s.clone()
        }
        None => format!("{kind_name}-{}", index + 1),
    };
    let at = f.kind.span().start;
    let cases_of = |list: &Option<Spanned<Vec<Spanned<String>>>>,
                    default: Vec<Case>,
                    field: &str| {
        match list {
            None => Ok(default),
            Some(l) => {
                let cases = parse_cases(src, field, l)?;
                if let Some(c) = cases.iter().find(|c| !study.cases.contains(c)) {
                    return Err(src.error(
                        l.span().start,
                        format!(
                            "`{field}`: case \"{}\" is not one of the study's `cases`",
                            c.name()
                        ),
                    ));
                }
                Ok(cases)
            }
        }
    };
    let log = |v: &Option<Spanned<bool>>| v.as_ref().is_some_and(|b| *b.get_ref());
    if !fields_of_kind(kind_name).is_empty() {
        for (field, offset) in kind_specific_fields(f) {
            if let Some(offset) = offset {
                if !fields_of_kind(kind_name).contains(&field) {
                    return Err(src.error(
                        offset,
                        format!("`{field}` does not apply to a {kind_name:?} figure"),
                    ));
                }
            }
        }
    }
    let kind = match kind_name {
        "line" => {
            let (Some(x), Some(y)) = (&f.x, &f.y) else {
                return Err(src.error(
                    at,
                    "a \"line\" figure needs `x` (a swept key) and `y` (a result)",
                ));
            };
            FigureKind::Line {
                x: quantity(src, study, "x", x, true)?,
                y: quantity(src, study, "y", y, false)?,
                cases: cases_of(&f.cases, study.cases.clone(), "cases")?,
                filter: convert_filter(src, study, plan, &f.filter)?,
                log_x: log(&f.log_x),
                log_y: log(&f.log_y),
                bands: match &f.bands {
                    None => false,
                    Some(b)
                        if b.get_ref() == "iso2631"
                            && matches!(
                                y.get_ref().as_str(),
                                "rms_weighted_acceleration"
                                    | "mc_rms_acceleration"
                                    | "rms_acceleration"
                            ) =>
                    {
                        true
                    }
                    Some(b) => {
                        return Err(src.error(
                            b.span().start,
                            format!(
                                "figure `bands` = {:?}: expected \"iso2631\" (the ISO 2631-1 \
                                 comfort bands) on a figure whose `y` is an RMS acceleration",
                                b.get_ref()
                            ),
                        ))
                    }
                },
            }
        }
        "pareto" => {
            let Some(obj) = &f.objectives else {
                return Err(src.error(
                    at,
                    "a \"pareto\" figure needs `objectives` (2 or 3 results, all minimized)",
                ));
            };
            let objectives = quantities(src, study, "objectives", obj)?;
            if !(2..=3).contains(&objectives.len()) {
                return Err(src.error(
                    obj.span().start,
                    format!("`objectives`: expected 2 or 3, got {}", objectives.len()),
                ));
            }
            let of = |control: Control| -> Vec<Case> {
                study
                    .cases
                    .iter()
                    .copied()
                    .filter(|c| c.control == control)
                    .collect()
            };
            let (active, passive) = (of(Control::Active), of(Control::Passive));
            let default = if active.is_empty() {
                study.cases.clone()
            } else {
                active
            };
            let cases = cases_of(&f.cases, default, "cases")?;
            let mark = cases_of(&f.mark, passive, "mark")?;
            FigureKind::Pareto {
                objectives,
                cases,
                mark,
                filter: convert_filter(src, study, plan, &f.filter)?,
                log_x: log(&f.log_x),
                log_y: log(&f.log_y),
            }
        }
        "parallel" => {
            let Some(cols) = &f.columns else {
                return Err(src.error(
                    at,
                    "a \"parallel\" figure needs `columns` (swept keys and results)",
                ));
            };
            let columns = quantities(src, study, "columns", cols)?;
            if columns.len() < 2 {
                return Err(src.error(cols.span().start, "`columns`: expected at least 2"));
            }
            let colour = match &f.colour {
                None => None,
                Some(c) => Some(quantity(src, study, "colour", c, false)?),
            };
            FigureKind::Parallel {
                columns,
                colour,
                cases: cases_of(&f.cases, study.cases.clone(), "cases")?,
                filter: convert_filter(src, study, plan, &f.filter)?,
            }
        }
        "frontier" => {
            let params = figure_params(src, study, &f.set)?;
            let limits = |field: &str, v: &Option<Spanned<Vec<f64>>>| match v {
                None => Err(src.error(at, format!("a frontier needs `{field}`, RMS limits in m"))),
                Some(v) => {
                    let bad = |x: &f64| !(x.is_finite() && *x > 0.0);
                    if v.get_ref().is_empty() || v.get_ref().iter().any(bad) {
                        Err(src.error(
                            v.span().start,
                            format!("`{field}`: expected one or more RMS limits > 0 in m"),
                        ))
                    } else {
                        Ok(v.get_ref().clone())
                    }
                }
            };
            let strokes = limits("strokes", &f.strokes)?;
            let tyres = limits("tyres", &f.tyres)?;
            let model = match f.model.as_ref().map(|m| m.get_ref().as_str()) {
                None | Some("nonlinear") => ridelab_model::ModelKind::Nonlinear,
                Some("linear") => ridelab_model::ModelKind::Linear,
                Some(other) => {
                    return Err(src.error(
                        f.model.as_ref().map_or(at, |m| m.span().start),
                        format!("figure `model` = {other:?}: expected \"linear\" or \"nonlinear\""),
                    ))
                }
            };
            let active: Vec<Case> = study
                .cases
                .iter()
                .copied()
                .filter(|c| c.control == ridelab_model::Control::Active)
                .collect();
            FigureKind::Frontier {
                params,
                model,
                strokes,
                tyres,
                cases: cases_of(&f.cases, active, "cases")?,
                filter: convert_filter(src, study, plan, &f.filter)?,
            }
        }
        "road-psd" | "road-std" => {
            let params = figure_params(src, study, &f.set)?;
            let generator = match &f.road {
                None => ridelab_sim::Generator::default_paper(),
                Some(r) => ridelab_sim::Generator::from_name(r.get_ref()).ok_or_else(|| {
                    src.error(
                        r.span().start,
                        format!(
                            "figure `road` = {:?}: expected \"exact\", \"fft\" or \
                             \"shinozuka\"",
                            r.get_ref()
                        ),
                    )
                })?,
            };
            let samples = match &f.samples {
                None => ROAD_FIGURE_SAMPLES,
                Some(n) => {
                    let v = *n.get_ref();
                    if !(2..=100_000).contains(&v) {
                        return Err(src.error(
                            n.span().start,
                            format!("figure `samples` = {v}: expected an integer in 2..=100000"),
                        ));
                    }
                    v as usize
                }
            };
            if kind_name == "road-psd" {
                FigureKind::RoadPsd {
                    params,
                    generator,
                    samples,
                }
            } else {
                let velocities = match &f.velocities {
                    None => (1..=8).map(|i| 5.0 * f64::from(i)).collect(),
                    Some(v) => {
                        let bad = |x: &f64| {
                            ridelab_model::parameter("road.velocity")
                                .is_none_or(|p| !p.range.contains(*x))
                        };
                        if v.get_ref().is_empty() || v.get_ref().iter().any(bad) {
                            return Err(src.error(
                                v.span().start,
                                "`velocities`: expected one or more speeds in the range of \
                                 road.velocity (m/s)",
                            ));
                        }
                        v.get_ref().clone()
                    }
                };
                FigureKind::RoadStd {
                    params,
                    generator,
                    samples,
                    velocities,
                }
            }
        }
        "psd" | "transient" => {
            let params = figure_params(src, study, &f.set)?;
            let y = match &f.y {
                None => "rms_acceleration".to_string(),
                Some(y) => {
                    if !RESPONSES.contains(&y.get_ref().as_str()) {
                        return Err(src.error(
                            y.span().start,
                            format!(
                                "figure `y` = {:?}: expected one of {}",
                                y.get_ref(),
                                RESPONSES.join(", ")
                            ),
                        ));
                    }
                    y.get_ref().clone()
                }
            };
            let cases = cases_of(&f.cases, study.cases.clone(), "cases")?;
            if kind_name == "psd" {
                FigureKind::Psd { params, y, cases }
            } else {
                let duration = match &f.duration {
                    None => 10.0,
                    Some(d) => {
                        let v = *d.get_ref();
                        if !(v > 0.0 && v <= 1e4) {
                            return Err(src.error(
                                d.span().start,
                                format!("figure `duration` = {v}: expected a time in (0, 1e4] s"),
                            ));
                        }
                        v
                    }
                };
                FigureKind::Transient {
                    params,
                    y,
                    cases,
                    duration,
                }
            }
        }
        "road-class" => {
            let params = figure_params(src, study, &f.set)?;
            let classes = match &f.classes {
                None => ["A", "B", "C", "D", "E"].map(String::from).to_vec(),
                Some(list) => {
                    let mut out = Vec::new();
                    for c in list.get_ref() {
                        if ridelab_model::road::iso_8608_variance(c.get_ref(), 1.0).is_none() {
                            return Err(src.error(
                                c.span().start,
                                format!(
                                    "figure `classes`: {:?} is not an ISO 8608 class; expected \
                                     \"A\" to \"H\"",
                                    c.get_ref()
                                ),
                            ));
                        }
                        out.push(c.get_ref().clone());
                    }
                    if out.is_empty() {
                        return Err(src.error(
                            list.span().start,
                            "figure `classes`: expected one or more ISO 8608 classes",
                        ));
                    }
                    out
                }
            };
            FigureKind::RoadClass { params, classes }
        }
        "hysteresis" => {
            let params = figure_params(src, study, &f.set)?;
            let amplitudes = match &f.amplitudes {
                None => vec![0.5, 1.0, 2.0],
                Some(a) => {
                    let bad = |q: &f64| !(*q > 0.0 && q.is_finite());
                    if a.get_ref().is_empty() || a.get_ref().iter().any(bad) {
                        return Err(src.error(
                            a.span().start,
                            "`amplitudes`: expected one or more deflection amplitudes > 0 (m)",
                        ));
                    }
                    a.get_ref().clone()
                }
            };
            FigureKind::Hysteresis { amplitudes, params }
        }
        other => {
            return Err(src.error(
                at,
                format!(
                    "figure `kind` = {other:?}: expected \"line\", \"pareto\", \"parallel\", \
                     \"hysteresis\", \"road-psd\", \"road-std\", \"frontier\", \"psd\", \
                     \"transient\" or \"road-class\""
                ),
            ))
        }
    };
    let title = match &f.title {
        Some(_) => text(src, "figure.title", &f.title)?,
        None => default_title(&kind),
    };
    Ok(FigureSpec { name, title, kind })
}

/// Road samples a road figure simulates unless it says otherwise.
const ROAD_FIGURE_SAMPLES: usize = 64;

/// The parameters of a figure: the study's base with the figure's `set`.
/// The outputs a `psd` or `transient` figure draws: result columns.
pub const RESPONSES: [&str; 5] = [
    "rms_acceleration",
    "rms_weighted_acceleration",
    "rms_stroke",
    "rms_tyre_deflection",
    "rms_control_force",
];

/// What a response column measures, in words.
pub fn response_noun(y: &str) -> &'static str {
    match y {
        "rms_weighted_acceleration" => "ISO 2631 weighted sprung-mass acceleration",
        "rms_stroke" => "suspension stroke",
        "rms_tyre_deflection" => "tyre deflection",
        "rms_control_force" => "control force",
        _ => "sprung-mass acceleration",
    }
}

fn figure_params(
    src: &Source<'_>,
    study: &Study,
    set: &Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
) -> Result<ridelab_model::Params, StudyError> {
    let mut params = study.base;
    if let Some(set) = set {
        for (key, v) in set.get_ref() {
            params
                .set(key, *v.get_ref())
                .map_err(|e| src.error(v.span().start, format!("`set`: {e}")))?;
        }
    }
    Ok(params)
}

fn default_title(kind: &FigureKind) -> String {
    match kind {
        FigureKind::Line { x, y, .. } => format!("{} vs {}", column_label(y), column_label(x)),
        FigureKind::Pareto { objectives, .. } => {
            let names: Vec<String> = objectives.iter().map(|o| column_label(o)).collect();
            format!("Pareto front: {}", names.join(" vs "))
        }
        FigureKind::Parallel { .. } => "Parallel coordinates".into(),
        FigureKind::Hysteresis { .. } => "Hysteresis loop of the suspension spring".into(),
        FigureKind::RoadPsd { .. } => "Road PSD: simulated against the target".into(),
        FigureKind::Frontier { .. } => {
            "Least RMS acceleration under stroke and tyre-deflection limits".into()
        }
        FigureKind::RoadStd { .. } => "Road standard deviation vs speed".into(),
        FigureKind::Psd { y, .. } => format!("PSD of the {}", response_noun(y)),
        FigureKind::Transient { y, .. } => {
            format!("Build-up of the {} from rest", response_noun(y))
        }
        FigureKind::RoadClass { .. } => {
            "ISO 8608 road classes and the first-order road fitted to each".into()
        }
    }
}
