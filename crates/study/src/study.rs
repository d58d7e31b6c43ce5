//! The validated study: base parameters, settings, cases, the sweep and the figures, and
//! the plan of points a sweep expands to.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use ridelab_model::{Control, ModelKind, Params, Settings};

/// The most evaluations (points x cases) one study may plan.
/// A run holds its rows in memory (about 1 kB each with the CSV text), so this bounds a
/// run to a few gigabytes; larger sweeps are split into several studies.
pub const MAX_EVALUATIONS: usize = 5_000_000;

/// One controller and model combination evaluated at every point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Case {
    pub control: Control,
    pub model: ModelKind,
}

impl Case {
    /// The four cases in their default order.
    pub const ALL: [Case; 4] = [
        Case {
            control: Control::Passive,
            model: ModelKind::Nonlinear,
        },
        Case {
            control: Control::Active,
            model: ModelKind::Nonlinear,
        },
        Case {
            control: Control::Passive,
            model: ModelKind::Linear,
        },
        Case {
            control: Control::Active,
            model: ModelKind::Linear,
        },
    ];

    /// `"active nonlinear"` and so on: the control and the model, as in results.csv.
    pub fn name(&self) -> String {
        format!("{} {}", self.control.name(), self.model.name())
    }

    /// The inverse of [`Case::name`].
    pub fn parse(s: &str) -> Option<Case> {
        let mut words = s.split_whitespace();
        let control = match words.next()? {
            "passive" => Control::Passive,
            "active" => Control::Active,
            _ => return None,
        };
        let model = match words.next()? {
            "nonlinear" => ModelKind::Nonlinear,
            "linear" => ModelKind::Linear,
            _ => return None,
        };
        words.next().is_none().then_some(Case { control, model })
    }
}

/// How the axes of a sweep combine into points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Every combination (the first axis varies slowest).
    Grid,
    /// The i-th values of all axes together; all axes have the same length.
    Zip,
    /// Latin hypercube sampling between each axis's bounds.
    LatinHypercube,
    /// Independent uniform sampling between each axis's bounds.
    Random,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Grid => "grid",
            Mode::Zip => "zip",
            Mode::LatinHypercube => "latin-hypercube",
            Mode::Random => "random",
        }
    }

    pub fn parse(s: &str) -> Option<Mode> {
        Some(match s {
            "grid" => Mode::Grid,
            "zip" => Mode::Zip,
            "latin-hypercube" | "lhs" => Mode::LatinHypercube,
            "random" => Mode::Random,
            _ => return None,
        })
    }
}

/// The values of one axis.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisValues {
    /// Explicit values, in the order given.
    List(Vec<f64>),
    /// `steps` values from `from` to `to` inclusive, equally spaced (in the logarithm if
    /// `log`).
    Range {
        from: f64,
        to: f64,
        steps: usize,
        log: bool,
    },
    /// Bounds of a sampled axis (uniform in the logarithm if `log`).
    Bounds { from: f64, to: f64, log: bool },
}

impl AxisValues {
    /// The number of values (0 for sampled bounds).
    pub fn len(&self) -> usize {
        match self {
            AxisValues::List(v) => v.len(),
            AxisValues::Range { steps, .. } => *steps,
            AxisValues::Bounds { .. } => 0,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `i`-th value of a list or range.
    pub fn value(&self, i: usize) -> f64 {
        match self {
            AxisValues::List(v) => v[i],
            AxisValues::Range {
                from,
                to,
                steps,
                log,
            } => {
                if *steps == 1 || i == 0 {
                    return *from;
                }
                if i + 1 == *steps {
                    // The end point exactly, not `from + (steps - 1) * h` with rounding.
                    return *to;
                }
                let t = i as f64 / (*steps - 1) as f64;
                let v = if *log {
                    // Powers of ten, so that decades land on round values.
                    10f64.powf(from.log10() + t * (to.log10() - from.log10()))
                } else {
                    from + t * (to - from)
                };
                // Inside the checked bounds whatever the rounding.
                v.clamp(*from, *to)
            }
            AxisValues::Bounds { .. } => f64::NAN,
        }
    }

    /// The value at the fraction `u` in [0, 1) between sampled bounds.
    fn at_fraction(&self, u: f64) -> f64 {
        match self {
            AxisValues::Bounds { from, to, log } => {
                let v = if *log {
                    10f64.powf(from.log10() + u * (to.log10() - from.log10()))
                } else {
                    from + u * (to - from)
                };
                // Inside the checked bounds whatever the rounding.
                v.clamp(*from, *to)
            }
            _ => f64::NAN,
        }
    }
}

/// One swept parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The parameter key (docs/model.md section 1), also the column name in results.csv.
    pub key: &'static str,
    pub values: AxisValues,
}

/// The axes and how they combine.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub mode: Mode,
    pub axes: Vec<Axis>,
    /// The number of samples of a sampled mode.
    pub samples: usize,
}

/// The points a sweep expands to: `len()` rows of one value per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    width: usize,
    len: usize,
    values: Vec<f64>,
}

impl Plan {
    /// The number of points (1 for a study without axes: the base point).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The swept values of point `i`, in axis order.
    pub fn point(&self, i: usize) -> &[f64] {
        &self.values[i * self.width..(i + 1) * self.width]
    }

    /// The parameters of point `i`: the base with the swept values set. The values were
    /// range-checked when the study was parsed, so setting them cannot fail.
    pub fn params(&self, base: &Params, axes: &[Axis], i: usize) -> Params {
        let mut p = *base;
        for (axis, &v) in axes.iter().zip(self.point(i)) {
            // Every listed value and both bounds of a range were checked when the study
            // was parsed, and values between the bounds are clamped to them; a key's range
            // is an interval, so this cannot fail.
            let set = p.set(axis.key, v);
            debug_assert!(set.is_ok(), "{}: {v}", axis.key);
        }
        p
    }
}

/// Uniform in [0, 1) from the top 53 bits of a 64-bit draw.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl Sweep {
    /// The number of points, from the axes alone (`None` if it overflows).
    pub fn len(&self) -> Option<usize> {
        if self.axes.is_empty() {
            return Some(1);
        }
        match self.mode {
            Mode::Grid => self
                .axes
                .iter()
                .try_fold(1usize, |n, a| n.checked_mul(a.values.len())),
            Mode::Zip => Some(self.axes[0].values.len()),
            Mode::LatinHypercube | Mode::Random => Some(self.samples),
        }
    }

    /// Whether the sweep has no point (never: without axes it is the base point).
    pub fn is_empty(&self) -> bool {
        self.len() == Some(0)
    }

    /// Expands the sweep. Sampled modes draw from one ChaCha8 stream seeded with `seed`,
    /// sequentially, so the plan depends on the seed only.
    pub fn plan(&self, seed: u64) -> Plan {
        let width = self.axes.len();
        if width == 0 {
            return Plan {
                width,
                len: 1,
                values: Vec::new(),
            };
        }
        let mut values = Vec::new();
        let len = match self.mode {
            Mode::Grid => {
                let len = self
                    .axes
                    .iter()
                    .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
                    .unwrap_or(usize::MAX);
                if len > MAX_EVALUATIONS {
                    return Plan {
                        width,
                        len,
                        values: Vec::new(),
                    };
                }
                values.reserve(len * width);
                for i in 0..len {
                    let mut rest = i;
                    let mut idx = vec![0; width];
                    for (j, a) in self.axes.iter().enumerate().rev() {
                        idx[j] = rest % a.values.len();
                        rest /= a.values.len();
                    }
                    for (j, a) in self.axes.iter().enumerate() {
                        values.push(a.values.value(idx[j]));
                    }
                }
                len
            }
            Mode::Zip => {
                let len = self.axes[0].values.len();
                for i in 0..len {
                    for a in &self.axes {
                        values.push(a.values.value(i));
                    }
                }
                len
            }
            Mode::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                for _ in 0..self.samples {
                    for a in &self.axes {
                        values.push(a.values.at_fraction(unit(&mut rng)));
                    }
                }
                self.samples
            }
            Mode::LatinHypercube => {
                let n = self.samples;
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                values.resize(n * width, 0.0);
                for (j, a) in self.axes.iter().enumerate() {
                    // A random permutation of the strata (Fisher-Yates), then a uniform
                    // position inside each stratum.
                    let mut strata: Vec<usize> = (0..n).collect();
                    for i in (1..n).rev() {
                        let k = (rng.next_u64() % (i as u64 + 1)) as usize;
                        strata.swap(i, k);
                    }
                    for (i, &s) in strata.iter().enumerate() {
                        let u = (s as f64 + unit(&mut rng)) / n as f64;
                        values[i * width + j] = a.values.at_fraction(u.min(1.0));
                    }
                }
                n
            }
        };
        Plan { width, len, values }
    }
}

/// Equality of swept values up to rounding of their decimal form.
pub fn same_value(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

/// One figure of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSpec {
    /// File stem of the figure's SVG and PNG (and of its pareto CSV).
    pub name: String,
    pub title: String,
    pub kind: FigureKind,
}

/// What a figure shows. Quantities are column names of results.csv.
#[derive(Debug, Clone, PartialEq)]
pub enum FigureKind {
    /// A result against a swept key, one curve per case and combination of the other
    /// swept keys (restricted by `filter`).
    Line {
        x: String,
        y: String,
        cases: Vec<Case>,
        filter: Vec<(String, f64)>,
        log_x: bool,
        log_y: bool,
    },
    /// The non-dominated set of 2 or 3 minimized objectives over the rows of `cases`,
    /// with the rows of `mark` marked (deduplicated).
    Pareto {
        objectives: Vec<String>,
        cases: Vec<Case>,
        mark: Vec<Case>,
        filter: Vec<(String, f64)>,
        log_x: bool,
        log_y: bool,
    },
    /// One polyline per row over the given columns.
    Parallel {
        columns: Vec<String>,
        colour: Option<String>,
        cases: Vec<Case>,
        filter: Vec<(String, f64)>,
    },
    /// The Bouc-Wen loop of `params` at the given deflection amplitudes (m).
    Hysteresis {
        amplitudes: Vec<f64>,
        params: Params,
    },
}

/// A validated study file.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    pub name: String,
    pub title: String,
    pub description: String,
    pub seed: u64,
    pub base: Params,
    pub settings: Settings,
    pub cases: Vec<Case>,
    pub sweep: Sweep,
    pub figures: Vec<FigureSpec>,
}

impl Study {
    /// The plan of points.
    pub fn plan(&self) -> Plan {
        self.sweep.plan(self.seed)
    }

    /// The swept keys, in axis order (the first columns of results.csv after `point`).
    pub fn swept_keys(&self) -> Vec<&'static str> {
        self.sweep.axes.iter().map(|a| a.key).collect()
    }
}
