//! The validated study: base parameters, settings, cases, the sweep and the figures, and
//! the plan of points a sweep expands to.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use ridelab_model::{Comfort, Control, ModelKind, Params, Settings};

/// The most evaluations (points x cases) one study may plan. A run streams its rows to
/// disk and keeps only what its figures draw, so this bounds the size of results.csv
/// (about 2 GB at 400 bytes a row) rather than memory.
pub const MAX_EVALUATIONS: usize = 5_000_000;

/// One controller and model combination evaluated at every point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Case {
    pub control: Control,
    pub model: ModelKind,
    /// The comfort measure of an active design's index: `Raw` for the paper's LQR,
    /// `Iso2631` for frequency-shaped control (the case's control is then written
    /// `active-iso2631`). Always `Raw` for passive cases.
    pub comfort: Comfort,
}

impl Case {
    /// The four cases in their default order.
    pub const ALL: [Case; 4] = [
        Case::new(Control::Passive, ModelKind::Nonlinear),
        Case::new(Control::Active, ModelKind::Nonlinear),
        Case::new(Control::Passive, ModelKind::Linear),
        Case::new(Control::Active, ModelKind::Linear),
    ];

    /// A case with the paper's (raw) comfort measure.
    pub const fn new(control: Control, model: ModelKind) -> Self {
        Self {
            control,
            model,
            comfort: Comfort::Raw,
        }
    }

    /// `"passive"`, `"active"` or `"active-iso2631"`: the `control` column of
    /// results.csv.
    pub fn control_name(&self) -> &'static str {
        match (self.control, self.comfort) {
            (Control::Active, Comfort::Iso2631) => "active-iso2631",
            (control, _) => control.name(),
        }
    }

    /// `"active nonlinear"` and so on: the control and the model, as in results.csv.
    pub fn name(&self) -> String {
        format!("{} {}", self.control_name(), self.model.name())
    }

    /// The inverse of [`Case::name`].
    pub fn parse(s: &str) -> Option<Case> {
        let mut words = s.split_whitespace();
        let (control, comfort) = match words.next()? {
            "passive" => (Control::Passive, Comfort::Raw),
            "active" => (Control::Active, Comfort::Raw),
            "active-iso2631" => (Control::Active, Comfort::Iso2631),
            _ => return None,
        };
        let model = match words.next()? {
            "nonlinear" => ModelKind::Nonlinear,
            "linear" => ModelKind::Linear,
            _ => return None,
        };
        words.next().is_none().then_some(Case {
            control,
            model,
            comfort,
        })
    }

    /// The parameters of a point under this case (its comfort measure set).
    pub fn params(&self, point: &Params) -> Params {
        let mut p = *point;
        p.weights.comfort = self.comfort;
        p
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

/// A list of swept values counts as logarithmic from this ratio of its largest to its
/// smallest value on: two decades.
pub const LOG_LIST_RATIO: f64 = 100.0;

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

    /// Whether the values are swept on a logarithmic scale: a log range or bounds, or a
    /// list of positive values spanning at least [`LOG_LIST_RATIO`] (0.5, 10, 100, 1e4 is
    /// a sweep over decades, whatever the file calls it). Figures give such keys log axes.
    pub fn is_log(&self) -> bool {
        match self {
            AxisValues::Range { log, .. } | AxisValues::Bounds { log, .. } => *log,
            AxisValues::List(v) => {
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                        (lo.min(x), hi.max(x))
                    });
                v.len() >= 3 && lo > 0.0 && hi / lo >= LOG_LIST_RATIO
            }
        }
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
    /// The points per continuation block (`[sweep] block`, [`Sweep::default_block`] unless
    /// the study file sets it): see [`Plan::block_size`].
    pub block: usize,
}

/// The points a sweep expands to: `len()` rows of one value per axis, computed on demand
/// so that a plan of millions of points takes little memory (a grid or zipped sweep keeps
/// its axes' values, a random sweep its seed, a Latin hypercube one stratum index per
/// point and axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    len: usize,
    /// Points per block, at least 1.
    block: usize,
    source: Source,
}

#[derive(Debug, Clone, PartialEq)]
enum Source {
    /// No axes: the base point.
    Base,
    /// The mixed-radix digits of the point's index, the last axis fastest.
    Grid(Vec<Vec<f64>>),
    /// Value `i` of every axis.
    Zip(Vec<Vec<f64>>),
    /// One ChaCha8 stream: the fraction of point `i` on axis `j` is draw `i * width + j`.
    Random { axes: Vec<AxisValues>, seed: u64 },
    /// Per axis, a permutation of the strata (drawn first from the stream), then one
    /// uniform position inside each stratum (drawn next, in point order).
    Latin {
        axes: Vec<AxisValues>,
        seed: u64,
        strata: Vec<Vec<u32>>,
    },
}

/// ChaCha8 words per 64-bit draw.
const WORDS_PER_DRAW: u128 = 2;

impl Plan {
    /// The number of points (1 for a study without axes: the base point).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The swept values of point `i`, in axis order.
    pub fn point(&self, i: usize) -> Vec<f64> {
        let mut out = Vec::new();
        self.point_into(i, &mut out);
        out
    }

    /// The swept values of point `i`, in axis order, into `out` (cleared first).
    pub fn point_into(&self, i: usize, out: &mut Vec<f64>) {
        out.clear();
        match &self.source {
            Source::Base => {}
            Source::Grid(axes) => {
                out.resize(axes.len(), 0.0);
                let mut rest = i;
                for (slot, values) in out.iter_mut().zip(axes).rev() {
                    *slot = values[rest % values.len()];
                    rest /= values.len();
                }
            }
            Source::Zip(axes) => out.extend(axes.iter().map(|v| v[i])),
            Source::Random { axes, seed } => {
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                rng.set_word_pos(WORDS_PER_DRAW * (i as u128) * (axes.len() as u128));
                out.extend(axes.iter().map(|a| a.at_fraction(unit(&mut rng))));
            }
            Source::Latin { axes, seed, strata } => {
                let n = self.len as u128;
                // Per axis: n - 1 draws of the shuffle, then n positions.
                let per_axis = WORDS_PER_DRAW * (2 * n - 1);
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                for (j, (a, s)) in axes.iter().zip(strata).enumerate() {
                    rng.set_word_pos(per_axis * j as u128 + WORDS_PER_DRAW * (n - 1 + i as u128));
                    let u = (f64::from(s[i]) + unit(&mut rng)) / self.len as f64;
                    out.push(a.at_fraction(u.min(1.0)));
                }
            }
        }
    }

    /// The parameters of point `i`: the base with the swept values set. The values were
    /// range-checked when the study was parsed, so setting them cannot fail.
    pub fn params(&self, base: &Params, axes: &[Axis], i: usize) -> Params {
        Self::params_at(base, axes, &self.point(i))
    }

    /// [`Self::params`] from the point's swept values ([`Self::point`]).
    pub fn params_at(base: &Params, axes: &[Axis], swept: &[f64]) -> Params {
        let mut p = *base;
        for (axis, &v) in axes.iter().zip(swept) {
            // Every listed value and both bounds of a range were checked when the study
            // was parsed, and values between the bounds are clamped to them; a key's range
            // is an interval, so this cannot fail.
            let set = p.set(axis.key, v);
            debug_assert!(set.is_ok(), "{}: {v}", axis.key);
        }
        p
    }
}

/// The points per continuation block of a study that does not set `[sweep] block`, but for
/// a grid ([`GRID_BLOCK`]).
///
/// The points of a plan are evaluated in blocks of [`Plan::block_size`] consecutive points
/// (block `b` holds points `b * size ..`, the last block the rest): inside a block each
/// point starts from its predecessors' fixed points where [`ridelab_model::evaluate_from`]
/// admits it, and a block's first point starts cold. The blocks are fixed by the study file
/// alone, so a point's result does not depend on the thread or shard count; shards take
/// whole blocks. A block of 40 is a few milliseconds of work, small enough to share among
/// threads and shards (in blocks of 40 a plan of `len` points has at most `len / 40`,
/// rounded up, shards). A study whose points are expensive for another reason (every point
/// simulated by Monte Carlo, where continuation saves nothing) sets `block = 1`: every
/// point cold, exactly as [`ridelab_model::evaluate`], and up to one shard a point.
pub const DEFAULT_BLOCK: usize = 40;

/// The most points per block of a large grid (of two or more axes whose last axis has two
/// values or more) whose study file sets no `[sweep] block` and has no `[monte_carlo]`:
/// whole rows of the last axis ([`Plan::row_len`]), as many as fit in `GRID_BLOCK` points
/// while the plan keeps at least [`GRID_MIN_BLOCKS`] blocks; where that is fewer than two
/// rows, the default is [`DEFAULT_BLOCK`]. Inside a block a point's start along its row is
/// corrected by the rows before it ([`ridelab_model::WarmStart::corrected`]), so the more
/// rows a block holds, the fewer passes. On throughput.toml (rows of 40 points, 25 to a
/// block) a point takes 2.23 passes against 2.48 in blocks of one row (40 points) and 2.29
/// in blocks of 5 rows; a block is then about 30 ms of work.
pub const GRID_BLOCK: usize = 1000;

/// The fewest blocks a plan keeps in blocks of [`GRID_BLOCK`]: enough to share among the
/// threads of a large machine (a plan of fewer blocks than threads leaves threads idle,
/// and one of 2 blocks of costly points runs at half speed on 2 cores).
pub const GRID_MIN_BLOCKS: usize = 64;

impl Plan {
    /// The points per block (`[sweep] block`, at least 1; 1 is every point cold).
    pub fn block_size(&self) -> usize {
        self.block
    }

    /// The number of blocks of [`Plan::block_size`] points.
    pub fn blocks(&self) -> usize {
        self.len.div_ceil(self.block)
    }

    /// The points of block `b`, in increasing order.
    pub fn block(&self, b: usize) -> std::ops::Range<usize> {
        block_range(b, self.len, self.block)
    }

    /// The points of one row of a grid of two or more axes whose last axis has two values or
    /// more (the values of that axis): point `i` and point `i - row` differ in the axes
    /// before the last one only.
    pub fn row_len(&self) -> Option<usize> {
        match &self.source {
            Source::Grid(axes) if axes.len() >= 2 => axes.last().map(Vec::len).filter(|&l| l >= 2),
            _ => None,
        }
    }

    /// The block that point `p` lies in.
    pub fn block_of(&self, p: usize) -> usize {
        p / self.block
    }
}

/// The points of block `b` of a plan of `len` points in blocks of `block`.
fn block_range(b: usize, len: usize, block: usize) -> std::ops::Range<usize> {
    b.saturating_mul(block).min(len)..(b + 1).saturating_mul(block).min(len)
}

/// Part `index` of `count` (1-based) of a plan: the points of the blocks
/// ([`Plan::block_size`] points each) whose index is `index - 1` modulo `count`. Shards of
/// one plan are disjoint and together hold every point once. The methods that place points
/// take the plan's block size, `block` (at least 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole plan as one shard.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// `I/N` with 1 <= I <= N <= the number of blocks of `block` points of a plan of
    /// `points` points (every shard has work).
    ///
    /// # Errors
    ///
    /// A message naming the text and what was expected.
    pub fn parse(s: &str, points: usize, block: usize) -> Result<Shard, String> {
        let parsed = s
            .split_once('/')
            .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
        match parsed {
            Some((index, count)) if count >= 1 && (1..=count).contains(&index) => {
                let blocks = points.div_ceil(block);
                if count > blocks {
                    return Err(format!(
                        "`--shard {s}`: N = {count} is more than the study's {blocks} block(s) \
                         ({points} points in blocks of `[sweep] block` = {block}); use at most \
                         {blocks} shard(s)"
                    ));
                }
                Ok(Shard { index, count })
            }
            _ => Err(format!(
                "`--shard {s}`: expected I/N with 1 <= I <= N, e.g. --shard 3/8"
            )),
        }
    }

    /// Whether point `p` belongs to this shard (blocks of `block` points).
    pub fn contains(self, p: usize, block: usize) -> bool {
        (p / block) % self.count == self.index - 1
    }

    /// The shard that point `p` belongs to among `count` shards (blocks of `block` points).
    pub fn of(p: usize, count: usize, block: usize) -> Shard {
        Shard {
            index: (p / block) % count + 1,
            count,
        }
    }

    /// The blocks of this shard of a plan of `len` points in blocks of `block`, in
    /// increasing order.
    pub fn blocks(self, len: usize, block: usize) -> impl Iterator<Item = usize> + Clone {
        (self.index - 1..len.div_ceil(block)).step_by(self.count)
    }

    /// The points of this shard of a plan of `len` points in blocks of `block`, in
    /// increasing order.
    pub fn points(self, len: usize, block: usize) -> impl Iterator<Item = usize> + Clone {
        self.blocks(len, block)
            .flat_map(move |b| block_range(b, len, block))
    }

    /// The number of points of this shard of a plan of `len` points in blocks of `block`.
    pub fn len(self, len: usize, block: usize) -> usize {
        let blocks = len.div_ceil(block);
        let mine = (blocks + self.count - self.index) / self.count;
        // Every block of the shard is whole but possibly the plan's last.
        let short = if blocks > 0 && (blocks - 1) % self.count == self.index - 1 {
            blocks * block - len
        } else {
            0
        };
        mine * block - short
    }

    /// Whether this is the whole plan.
    pub fn is_all(self) -> bool {
        self.count == 1
    }
}

/// Why a list of shards does not make up a whole plan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShardSetError {
    /// Shards `.0` and `.1` (indices into the list) have different shard counts.
    Counts(usize, usize),
    /// Shards `.0` and `.1` (indices into the list) are the same shard.
    Twice(usize, usize),
    /// These shard numbers (1-based) of the count are missing.
    Missing(Vec<usize>),
}

impl Shard {
    /// Checks that `shards` are every shard of one count exactly once, in any order.
    ///
    /// # Errors
    ///
    /// The first [`ShardSetError`] found, in the order: counts, duplicates, missing.
    pub fn check_set(shards: &[Shard]) -> Result<(), ShardSetError> {
        let Some(first) = shards.first() else {
            return Err(ShardSetError::Missing(vec![1]));
        };
        if let Some(j) = shards.iter().position(|s| s.count != first.count) {
            return Err(ShardSetError::Counts(0, j));
        }
        let mut seen: Vec<Option<usize>> = vec![None; first.count];
        for (j, s) in shards.iter().enumerate() {
            if let Some(i) = seen[s.index - 1] {
                return Err(ShardSetError::Twice(i, j));
            }
            seen[s.index - 1] = Some(j);
        }
        let missing: Vec<usize> = (1..=first.count)
            .filter(|i| seen[i - 1].is_none())
            .collect();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(ShardSetError::Missing(missing))
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Uniform in [0, 1) from the top 53 bits of a 64-bit draw.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl Sweep {
    /// The points per block of a sweep whose study file sets no `[sweep] block`: for a large
    /// grid, whole rows of its last axis ([`GRID_BLOCK`]) unless the study has a
    /// `[monte_carlo]` section; [`DEFAULT_BLOCK`] otherwise.
    pub fn default_block(mode: Mode, axes: &[Axis], monte_carlo: bool) -> usize {
        let (Mode::Grid, [.., last], false) = (mode, axes, monte_carlo) else {
            return DEFAULT_BLOCK;
        };
        let row = last.values.len();
        let points = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .unwrap_or(usize::MAX);
        let rows = (GRID_BLOCK / row.max(1)).min(points / GRID_MIN_BLOCKS / row.max(1));
        if axes.len() >= 2 && row >= 2 && rows >= 2 && rows * row >= DEFAULT_BLOCK {
            rows * row
        } else {
            DEFAULT_BLOCK
        }
    }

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
    /// so the plan depends on the seed only. A plan larger than [`MAX_EVALUATIONS`] (which
    /// validation refuses) keeps its length but no values.
    pub fn plan(&self, seed: u64) -> Plan {
        let len = self.len().unwrap_or(usize::MAX);
        if self.axes.is_empty() {
            return Plan {
                len: 1,
                block: self.block.max(1),
                source: Source::Base,
            };
        }
        let tables = || -> Vec<Vec<f64>> {
            self.axes
                .iter()
                .map(|a| (0..a.values.len()).map(|i| a.values.value(i)).collect())
                .collect()
        };
        let axes = || self.axes.iter().map(|a| a.values.clone()).collect();
        let source = match self.mode {
            _ if len > MAX_EVALUATIONS => Source::Base,
            Mode::Grid => Source::Grid(tables()),
            Mode::Zip => Source::Zip(tables()),
            Mode::Random => Source::Random { axes: axes(), seed },
            Mode::LatinHypercube => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let per_axis = WORDS_PER_DRAW * (2 * len as u128 - 1);
                let strata = (0..self.axes.len())
                    .map(|j| {
                        rng.set_word_pos(per_axis * j as u128);
                        // A random permutation of the strata (Fisher-Yates); the positions
                        // inside them are the next `len` draws, taken on demand.
                        let mut strata: Vec<u32> = (0..len as u32).collect();
                        for i in (1..len).rev() {
                            let k = (rng.next_u64() % (i as u64 + 1)) as usize;
                            strata.swap(i, k);
                        }
                        strata
                    })
                    .collect();
                Source::Latin {
                    axes: axes(),
                    seed,
                    strata,
                }
            }
        };
        Plan {
            len,
            block: self.block.max(1),
            source,
        }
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
        /// Mark the ISO 2631-1 Annex C comfort bands on the (acceleration) y axis.
        bands: bool,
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
    /// The constrained frontier: for each tyre-deflection limit, the least RMS acceleration
    /// of an optimal controller as the RMS stroke limit varies (docs/model.md section 7,
    /// `dual`), with the study's LQR designs (rows of `cases` matching `filter`) and the
    /// best passive design under the same limits (damping and stiffness within a decade of
    /// the base), at `params`.
    Frontier {
        params: Params,
        model: ridelab_model::ModelKind,
        strokes: Vec<f64>,
        tyres: Vec<f64>,
        cases: Vec<Case>,
        filter: Vec<(String, f64)>,
    },
    /// Response PSDs of the designs of `cases` at `params` against frequency (the
    /// closed loop's transfer functions, docs/model.md section 9), one output `y` (a
    /// result column: rms_acceleration, rms_weighted_acceleration, rms_stroke,
    /// rms_tyre_deflection or rms_control_force); the acceleration's figure also draws
    /// each design's Wk-weighted PSD.
    Psd {
        params: Params,
        y: String,
        cases: Vec<Case>,
    },
    /// The build-up of the RMS value `y` from rest onto the road over `duration` s (the
    /// transient covariance under the stationary gains), with the time to 95% of the
    /// stationary value.
    Transient {
        params: Params,
        y: String,
        cases: Vec<Case>,
        duration: f64,
    },
    /// The ISO 8608 classes' displacement PSD against the first-order road of `params`'
    /// roughness fitted to each (docs/model.md section 4).
    RoadClass {
        params: Params,
        classes: Vec<String>,
    },
    /// The paper's Fig. 3: the Welch PSD of `samples` simulated road samples of `generator`
    /// at `params`' speed against the target S_h (docs/model.md sections 4 and 10).
    RoadPsd {
        params: Params,
        generator: ridelab_sim::Generator,
        samples: usize,
    },
    /// The paper's Fig. 5: the standard deviation of simulated road samples against speed,
    /// with the generator's prediction (band-limited for `shinozuka`) and sigma.
    RoadStd {
        params: Params,
        generator: ridelab_sim::Generator,
        samples: usize,
        velocities: Vec<f64>,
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
    /// The `[monte_carlo]` section: which rows are also simulated, and how.
    pub monte_carlo: Option<MonteCarlo>,
    /// The `[[claim]]`s the report checks against the results.
    pub claims: Vec<Claim>,
}

/// A statement about the results that the report checks and gives a verdict on, with its
/// numbers; nothing of a verdict is written by hand.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub text: String,
    /// A result column of results.csv.
    pub metric: String,
    pub expect: Expect,
}

/// What a [`Claim`] expects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expect {
    /// At every point where both converged, `metric` of the first case is lower (or
    /// higher) than that of the second.
    Lower(Case, Case),
    Higher(Case, Case),
    /// At every simulated row of the case, the equivalent-linear `metric` lies within
    /// `within` (relative) plus the 95% confidence interval of its Monte Carlo estimate.
    Agrees {
        case: Case,
        within: f64,
    },
}

/// Monte Carlo simulation of some of a study's rows (docs/model.md section 10): every
/// `every`-th point of the plan, for the listed cases, is simulated with `settings` after
/// its equivalent linearization, and its row gains the `mc_*` columns.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    /// The settings of each point's run; its `seed` is the section's, from which each
    /// row's own seed is derived ([`MonteCarlo::seed_of`]).
    pub settings: ridelab_sim::Settings,
    pub every: usize,
    pub cases: Vec<Case>,
}

impl MonteCarlo {
    /// Whether the row of point `point` under `case` is simulated.
    pub fn covers(&self, point: usize, case: Case) -> bool {
        point % self.every == 0 && self.cases.contains(&case)
    }

    /// The seed of the run of one row: the section's seed mixed with the point index and
    /// the case (SplitMix64), so that every row has its own streams and a row's result
    /// does not depend on which other rows are simulated, or in which order.
    pub fn seed_of(&self, point: usize, case: Case) -> u64 {
        let case_index = Case::ALL.iter().position(|c| *c == case).unwrap_or(0) as u64;
        let mut z = self.settings.seed
            ^ (point as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ case_index.wrapping_mul(0xd1b5_4a32_d192_ed03);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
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

    /// Whether `key` is swept on a logarithmic scale ([`AxisValues::is_log`]).
    pub fn log_swept(&self, key: &str) -> bool {
        self.sweep
            .axes
            .iter()
            .any(|a| a.key == key && a.values.is_log())
    }
}
