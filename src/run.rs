//! `ridelab run`, `ridelab check` and `ridelab merge`: study files in, the results table,
//! the Pareto tables, figures, the HTML report and the manifest out; checkpoints for
//! `--resume`; shards for `--shard` and their merge.
//!
//! Every output file is written to a temporary name in the output directory and renamed
//! into place, so an interrupted run never leaves a half-written output. Progress rows go
//! to a checkpoint (`results.csv.partial`) in whole points, which `--resume` reads back.

use std::collections::BTreeMap;
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use rayon::prelude::*;
use ridelab_report::{render_html, render_png};
use ridelab_study::{
    evaluate_points, parse, read_rows, write_rows, write_table, AxisValues, Plan, Row, Study,
};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use crate::figures::{self, Provenance};

const CHECKPOINT: &str = "results.csv.partial";
const SVG_SIZE: (u32, u32) = (900, 600);
const PNG_SIZE: (u32, u32) = (1350, 900);

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The study file (TOML).
    pub study: PathBuf,
    /// Output directory [default: reports/<study name>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Evaluate only shard I of N (1 <= I <= N): every point whose index is I-1 modulo N.
    /// Combine the shard directories with `ridelab merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Continue an interrupted run in the same output directory: evaluate only the points
    /// its checkpoint does not have.
    #[arg(long)]
    pub resume: bool,
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The study file (TOML).
    pub study: PathBuf,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard directories, written by `ridelab run --shard I/N`.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Output directory of the merged study.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// A study file read and parsed, with its hash.
pub struct Loaded {
    pub study: Study,
    pub text: String,
    pub file: String,
    pub sha256: String,
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Reads and validates a study file.
pub fn load(path: &Path) -> Result<Loaded> {
    let file = path.display().to_string();
    let bytes = fs::read(path).with_context(|| format!("{file}: cannot read the study file"))?;
    let text = String::from_utf8(bytes).with_context(|| format!("{file}: not UTF-8 text"))?;
    let study = parse(&file, &text)?;
    let sha256 = sha256_hex(text.as_bytes());
    Ok(Loaded {
        study,
        text,
        file,
        sha256,
    })
}

/// Writes `bytes` to `dir/name` through a temporary file and a rename.
fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let target = dir.join(name);
    let result = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, &target)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", target.display()))
}

/// `I/N` of `--shard`, with 1 <= I <= N <= the number of points.
fn parse_shard(s: &str, points: usize) -> Result<(usize, usize)> {
    let parsed = s
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((i, n)) if n >= 1 && (1..=n).contains(&i) => {
            if n > points {
                bail!(
                    "`--shard {s}`: N = {n} is more than the study's {points} points; use at \
                     most {points} shards"
                );
            }
            Ok((i, n))
        }
        _ => bail!("`--shard {s}`: expected I/N with 1 <= I <= N, e.g. --shard 3/8"),
    }
}

fn plan_lines(study: &Study, plan: &Plan) -> String {
    let mut s = String::new();
    s.push_str(&format!("study        {}", study.name));
    if !study.title.is_empty() {
        s.push_str(&format!(" ({})", study.title));
    }
    s.push('\n');
    s.push_str(&format!(
        "sweep        {}, {} points{}\n",
        study.sweep.mode.name(),
        plan.len(),
        if study.sweep.axes.is_empty() {
            " (the base point)"
        } else {
            ""
        }
    ));
    for a in &study.sweep.axes {
        let desc = match &a.values {
            AxisValues::List(v) => format!("{} values (listed)", v.len()),
            AxisValues::Range {
                from,
                to,
                steps,
                log,
            } => format!(
                "{steps} values, {} {from} .. {to}",
                if *log { "log" } else { "linear" }
            ),
            AxisValues::Bounds { from, to, log } => format!(
                "sampled {} in [{from}, {to}]",
                if *log { "log-uniform" } else { "uniform" }
            ),
        };
        s.push_str(&format!("  {:<26} {desc}\n", a.key));
    }
    let cases: Vec<String> = study.cases.iter().map(|c| c.name()).collect();
    s.push_str(&format!("cases        {}\n", cases.join(", ")));
    s.push_str(&format!(
        "evaluations  {}\n",
        plan.len() * study.cases.len()
    ));
    s.push_str(&format!("seed         {}\n", study.seed));
    s.push_str(&format!("figures      {}\n", study.figures.len()));
    for f in &study.figures {
        let kind = match &f.kind {
            ridelab_study::FigureKind::Line { .. } => "line",
            ridelab_study::FigureKind::Pareto { .. } => "pareto",
            ridelab_study::FigureKind::Parallel { .. } => "parallel",
            ridelab_study::FigureKind::Hysteresis { .. } => "hysteresis",
        };
        s.push_str(&format!("  {:<26} {kind}: {}\n", f.name, f.title));
    }
    s
}

pub fn check(args: &CheckArgs) -> Result<ExitCode> {
    let loaded = load(&args.study)?;
    let plan = loaded.study.plan();
    out!("{}: ok", loaded.file);
    out!("{}", plan_lines(&loaded.study, &plan).trim_end());
    out!("output       reports/{}/ (default)", loaded.study.name);
    Ok(ExitCode::SUCCESS)
}

/// Progress on stderr: a bar on a terminal, plain lines every few seconds otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: usize,
    start: Instant,
    last_line: Instant,
}

impl Progress {
    fn new(total: usize, already: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {human_pos}/{human_len} points (eta {eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar.set_position(already as u64);
            bar
        });
        let now = Instant::now();
        Self {
            bar,
            total,
            done: already,
            start: now,
            last_line: now,
        }
    }

    fn advance(&mut self, n: usize) {
        self.done += n;
        match &self.bar {
            Some(bar) => bar.set_position(self.done as u64),
            None => {
                if self.last_line.elapsed().as_secs_f64() >= 5.0 || self.done == self.total {
                    self.last_line = Instant::now();
                    say!(
                        "ridelab: {}/{} points ({:.0}%), {:.1} s",
                        self.done,
                        self.total,
                        100.0 * self.done as f64 / self.total.max(1) as f64,
                        self.start.elapsed().as_secs_f64()
                    );
                }
            }
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

fn checkpoint_tag(sha256: &str, shard: Option<(usize, usize)>) -> String {
    let shard = shard.map_or("all".to_string(), |(i, n)| format!("{i}/{n}"));
    let version = env!("CARGO_PKG_VERSION");
    format!("# ridelab {version} checkpoint study_sha256={sha256} shard={shard}\n")
}

/// Groups rows by point and keeps the points that have every case, in study order.
fn whole_points(study: &Study, rows: Vec<Row>) -> BTreeMap<usize, Vec<Row>> {
    let mut by_point: BTreeMap<usize, Vec<Row>> = BTreeMap::new();
    for r in rows {
        by_point.entry(r.point).or_default().push(r);
    }
    let cases = &study.cases;
    by_point.retain(|_, rows| {
        rows.len() == cases.len() && rows.iter().zip(cases).all(|(r, c)| r.case == *c)
    });
    by_point
}

/// For `--resume` without a checkpoint: the rows of a finished run of the same study file
/// and shard in `dir` (so that a requeued job that had finished does no work), or none.
fn read_finished(
    loaded: &Loaded,
    plan: &Plan,
    dir: &Path,
    shard: Option<(usize, usize)>,
) -> Result<BTreeMap<usize, Vec<Row>>> {
    let Ok(text) = fs::read_to_string(dir.join("manifest.json")) else {
        return Ok(BTreeMap::new());
    };
    let Ok(m) = serde_json::from_str::<Value>(&text) else {
        return Ok(BTreeMap::new());
    };
    let same_shard = match (shard, m.get("shard")) {
        (None, Some(Value::Null)) => true,
        (Some((i, n)), Some(s)) => {
            s.get("index").and_then(Value::as_u64) == Some(i as u64)
                && s.get("count").and_then(Value::as_u64) == Some(n as u64)
        }
        _ => false,
    };
    if !same_shard || m.get("study_sha256").and_then(Value::as_str) != Some(&loaded.sha256) {
        return Ok(BTreeMap::new());
    }
    let path = dir.join("results.csv");
    let Ok(bytes) = fs::read(&path) else {
        return Ok(BTreeMap::new());
    };
    let rows = read_rows(
        &loaded.study,
        plan,
        &path.display().to_string(),
        &bytes,
        true,
        false,
    )?;
    Ok(whole_points(&loaded.study, rows))
}

/// The rows of whole points in a checkpoint (a point cut short by a kill is dropped), or
/// `None` without a checkpoint.
fn read_checkpoint(
    loaded: &Loaded,
    plan: &Plan,
    dir: &Path,
    tag: &str,
) -> Result<Option<BTreeMap<usize, Vec<Row>>>> {
    let path = dir.join(CHECKPOINT);
    let bytes = match fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let Some(body) = bytes.strip_prefix(tag.as_bytes()) else {
        bail!(
            "{}: the checkpoint belongs to another study file or shard; run without --resume \
             to start over",
            path.display()
        );
    };
    let rows = read_rows(
        &loaded.study,
        plan,
        &path.display().to_string(),
        body,
        false,
        true,
    )?;
    Ok(Some(whole_points(&loaded.study, rows)))
}

/// Runs (part of) a study into `dir`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let loaded = load(&args.study)?;
    let study = &loaded.study;
    let plan = study.plan();
    let shard = args
        .shard
        .as_deref()
        .map(|s| parse_shard(s, plan.len()))
        .transpose()?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("reports").join(&study.name));
    fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;

    let selected: Vec<usize> = match shard {
        None => (0..plan.len()).collect(),
        Some((i, n)) => (0..plan.len()).filter(|p| p % n == i - 1).collect(),
    };
    let tag = checkpoint_tag(&loaded.sha256, shard);
    let mut done = if args.resume {
        match read_checkpoint(&loaded, &plan, &dir, &tag)? {
            Some(done) => done,
            None => read_finished(&loaded, &plan, &dir, shard)?,
        }
    } else {
        BTreeMap::new()
    };
    done.retain(|p, _| shard.is_none_or(|(i, n)| p % n == i - 1));
    let todo: Vec<usize> = selected
        .iter()
        .copied()
        .filter(|p| !done.contains_key(p))
        .collect();
    if args.resume {
        say!(
            "ridelab: resuming: {} of {} points already evaluated",
            done.len(),
            selected.len()
        );
    }
    // A fresh checkpoint with the whole points kept (dropping a line cut short), then
    // appends, one chunk of whole points at a time.
    let kept: Vec<Row> = done.values().flatten().cloned().collect();
    let mut content = tag.clone().into_bytes();
    content.extend(write_rows(&kept));
    write_atomic(&dir, CHECKPOINT, &content)?;
    let checkpoint_path = dir.join(CHECKPOINT);
    let mut checkpoint = fs::OpenOptions::new()
        .append(true)
        .open(&checkpoint_path)
        .with_context(|| format!("cannot open {}", checkpoint_path.display()))?;

    let mut progress = Progress::new(selected.len(), done.len());
    let chunk = (todo.len() / 50).clamp(64, 4096);
    for points in todo.chunks(chunk) {
        let rows = evaluate_points(study, &plan, points);
        checkpoint
            .write_all(&write_rows(&rows))
            .and_then(|()| checkpoint.flush())
            .with_context(|| format!("cannot write {}", checkpoint_path.display()))?;
        let mut rows = rows.into_iter().peekable();
        for &p in points {
            let mut of_point = Vec::with_capacity(study.cases.len());
            while let Some(r) = rows.next_if(|r| r.point == p) {
                of_point.push(r);
            }
            done.insert(p, of_point);
        }
        progress.advance(points.len());
    }
    progress.finish();
    drop(checkpoint);

    let rows: Vec<Row> = done.into_values().flatten().collect();
    let written = match shard {
        None => write_outputs(&loaded, &plan, &rows, &dir, 0.0, start)?,
        Some(s) => write_shard(&loaded, &plan, &rows, &dir, s, start)?,
    };
    fs::remove_file(&checkpoint_path)
        .with_context(|| format!("cannot remove {}", checkpoint_path.display()))?;
    summary(study, &rows, &dir, written, start);
    Ok(ExitCode::SUCCESS)
}

fn summary(study: &Study, rows: &[Row], dir: &Path, files: usize, start: Instant) {
    let failed = rows.iter().filter(|r| r.error.is_some()).count();
    let converged = rows.iter().filter(|r| r.converged()).count();
    say!(
        "ridelab: {}: {} evaluations in {:.2} s ({} converged, {} not converged, {} failed); \
         {} files in {}",
        study.name,
        rows.len(),
        start.elapsed().as_secs_f64(),
        converged,
        rows.len() - converged - failed,
        failed,
        files,
        dir.display()
    );
    if converged < rows.len() {
        say!(
            "warning: {} evaluations did not converge or failed: see the `converged` and \
             `error` columns of results.csv",
            rows.len() - converged
        );
    }
}

fn manifest(
    loaded: &Loaded,
    plan: &Plan,
    rows: &[Row],
    shard: Option<(usize, usize)>,
    seconds: f64,
    files: &[String],
    results: &[u8],
) -> Vec<u8> {
    let failed = rows.iter().filter(|r| r.error.is_some()).count();
    let converged = rows.iter().filter(|r| r.converged()).count();
    let m = json!({
        "ridelab_version": env!("CARGO_PKG_VERSION"),
        "study": loaded.study.name,
        "study_file": loaded.file,
        "results_sha256": sha256_hex(results),
        "study_sha256": loaded.sha256,
        "seed": loaded.study.seed,
        "points": plan.len(),
        "cases": loaded.study.cases.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "evaluations": rows.len(),
        "converged": converged,
        "not_converged": rows.len() - converged - failed,
        "failed": failed,
        "shard": shard.map_or(Value::Null, |(i, n)| json!({"index": i, "count": n})),
        "time_seconds": (seconds * 1e3).round() / 1e3,
        "files": files,
    });
    let mut s = serde_json::to_string_pretty(&m).unwrap_or_default();
    s.push('\n');
    s.into_bytes()
}

fn write_shard(
    loaded: &Loaded,
    plan: &Plan,
    rows: &[Row],
    dir: &Path,
    shard: (usize, usize),
    start: Instant,
) -> Result<usize> {
    let files = vec!["results.csv".to_string(), "study.toml".to_string()];
    let table = write_table(&loaded.study, rows);
    write_atomic(dir, "results.csv", &table)?;
    write_atomic(dir, "study.toml", loaded.text.as_bytes())?;
    let seconds = start.elapsed().as_secs_f64();
    write_atomic(
        dir,
        "manifest.json",
        &manifest(loaded, plan, rows, Some(shard), seconds, &files, &table),
    )?;
    Ok(files.len() + 1)
}

/// Writes everything a complete run writes; returns the number of files. The manifest's
/// time is `earlier` seconds (of the shards, for a merge) plus the time since `start`.
fn write_outputs(
    loaded: &Loaded,
    plan: &Plan,
    rows: &[Row],
    dir: &Path,
    earlier: f64,
    start: Instant,
) -> Result<usize> {
    let study = &loaded.study;
    let built = figures::build(study, rows)?;
    let svgs = figures::svgs(&built, SVG_SIZE.0, SVG_SIZE.1)?;
    let pngs: Vec<Vec<u8>> = built
        .par_iter()
        .map(|b| render_png(&b.figure, PNG_SIZE.0, PNG_SIZE.1))
        .collect::<Result<_, _>>()?;
    let prov = Provenance {
        version: env!("CARGO_PKG_VERSION"),
        sha256: &loaded.sha256,
        points: plan.len(),
    };
    let html = render_html(&figures::page(study, rows, &built, &svgs, &prov));

    let mut files = vec!["results.csv".to_string()];
    let table = write_table(study, rows);
    write_atomic(dir, "results.csv", &table)?;
    for ((b, svg), png) in built.iter().zip(&svgs).zip(&pngs) {
        if let Some(front) = &b.front {
            let name = format!("pareto-{}.csv", b.spec.name);
            write_atomic(dir, &name, &write_table(study, front))?;
            files.push(name);
        }
        let svg_name = format!("{}.svg", b.spec.name);
        write_atomic(dir, &svg_name, svg.as_bytes())?;
        let png_name = format!("{}.png", b.spec.name);
        write_atomic(dir, &png_name, png)?;
        files.push(svg_name);
        files.push(png_name);
    }
    write_atomic(dir, "index.html", html.as_bytes())?;
    write_atomic(dir, "study.toml", loaded.text.as_bytes())?;
    files.push("index.html".into());
    files.push("study.toml".into());
    let seconds = earlier + start.elapsed().as_secs_f64();
    write_atomic(
        dir,
        "manifest.json",
        &manifest(loaded, plan, rows, None, seconds, &files, &table),
    )?;
    Ok(files.len() + 1)
}

/// The parts of a shard directory merge needs.
struct ShardDir {
    dir: PathBuf,
    index: usize,
    count: usize,
    seconds: f64,
    results_sha256: String,
    loaded: Loaded,
}

fn read_shard_dir(dir: &Path) -> Result<ShardDir> {
    let mpath = dir.join("manifest.json");
    let text = fs::read_to_string(&mpath).with_context(|| {
        format!(
            "{}: cannot read the manifest (is this a shard directory?)",
            mpath.display()
        )
    })?;
    let m: Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", mpath.display()))?;
    let shard = m.get("shard").filter(|s| !s.is_null()).with_context(|| {
        format!(
            "{}: not a shard (written by `ridelab run` without --shard)",
            dir.display()
        )
    })?;
    let field = |v: &Value, k: &str| v.get(k).and_then(Value::as_u64).map(|x| x as usize);
    let (Some(index), Some(count)) = (field(shard, "index"), field(shard, "count")) else {
        bail!("{}: `shard` must have `index` and `count`", mpath.display());
    };
    let version = m
        .get("ridelab_version")
        .and_then(Value::as_str)
        .unwrap_or("?");
    if version != env!("CARGO_PKG_VERSION") {
        bail!(
            "{}: written by ridelab {version}, this is ridelab {}; rerun the shard with this \
             version",
            dir.display(),
            env!("CARGO_PKG_VERSION")
        );
    }
    let results_sha256 = m
        .get("results_sha256")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string();
    let sha = m
        .get("study_sha256")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string();
    let mut loaded = load(&dir.join("study.toml"))?;
    let points = loaded.study.plan().len();
    if !(1..=count).contains(&index) || count > points {
        bail!(
            "{}: shard {index}/{count} is not a shard of a study of {points} points",
            mpath.display()
        );
    }
    if let Some(file) = m.get("study_file").and_then(Value::as_str) {
        // The merged manifest names the study file the shards were run from.
        loaded.file = file.to_string();
    }
    if loaded.sha256 != sha {
        bail!(
            "{}: study.toml does not match the manifest's study_sha256 (the directory was \
             modified)",
            dir.display()
        );
    }
    let seconds = m.get("time_seconds").and_then(Value::as_f64).unwrap_or(0.0);
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        index,
        count,
        seconds,
        results_sha256,
        loaded,
    })
}

pub fn merge(args: &MergeArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let shards: Vec<ShardDir> = args
        .dirs
        .iter()
        .map(|d| read_shard_dir(d))
        .collect::<Result<_>>()?;
    let first = &shards[0];
    for s in &shards[1..] {
        if s.loaded.sha256 != first.loaded.sha256 {
            bail!(
                "{} and {} are shards of different study files (SHA-256 {} and {}); refusing \
                 to merge",
                first.dir.display(),
                s.dir.display(),
                first.loaded.sha256,
                s.loaded.sha256
            );
        }
        if s.count != first.count {
            bail!(
                "{} is shard {}/{} but {} is shard {}/{}: different shard counts",
                first.dir.display(),
                first.index,
                first.count,
                s.dir.display(),
                s.index,
                s.count
            );
        }
    }
    let n = first.count;
    let mut seen = vec![None; n + 1];
    for s in &shards {
        if let Some(other) = &seen[s.index] {
            bail!(
                "shard {}/{n} is given twice: {} and {}",
                s.index,
                s.dir.display(),
                other
            );
        }
        seen[s.index] = Some(s.dir.display().to_string());
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| seen[*i].is_none())
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        bail!(
            "missing shards {} of the {n}; refusing to merge",
            missing.join(", ")
        );
    }

    let loaded = &first.loaded;
    let study = &loaded.study;
    let plan = study.plan();
    let mut by_point: BTreeMap<usize, Vec<Row>> = BTreeMap::new();
    for s in &shards {
        let path = s.dir.join("results.csv");
        let bytes = fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
        if sha256_hex(&bytes) != s.results_sha256 {
            bail!(
                "{}: does not match the manifest's results_sha256 (the file was modified); \
                 rerun shard {}/{n}",
                path.display(),
                s.index
            );
        }
        let rows = read_rows(
            study,
            &plan,
            &path.display().to_string(),
            &bytes,
            true,
            false,
        )?;
        for r in rows {
            if r.point % n != s.index - 1 {
                bail!(
                    "{}: point {} does not belong to shard {}/{n}",
                    path.display(),
                    r.point,
                    s.index
                );
            }
            by_point.entry(r.point).or_default().push(r);
        }
    }
    for p in 0..plan.len() {
        let ok = by_point.get(&p).is_some_and(|rows| {
            rows.len() == study.cases.len()
                && rows.iter().zip(&study.cases).all(|(r, c)| r.case == *c)
        });
        if !ok {
            bail!(
                "point {p} is missing or incomplete in shard {}/{n}; rerun that shard",
                p % n + 1
            );
        }
    }
    let rows: Vec<Row> = by_point.into_values().flatten().collect();
    fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let earlier = shards.iter().map(|s| s.seconds).sum::<f64>();
    let written = write_outputs(loaded, &plan, &rows, &args.out, earlier, start)?;
    summary(study, &rows, &args.out, written, start);
    Ok(ExitCode::SUCCESS)
}
