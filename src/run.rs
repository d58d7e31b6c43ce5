//! `ridelab run`, `ridelab check` and `ridelab merge`: study files in, the results table,
//! the Pareto tables, figures, the HTML report and the manifest out; checkpoints for
//! `--resume`; shards for `--shard` and their merge.
//!
//! Rows stream: each evaluated block of points is appended to the checkpoint
//! (`results.csv.partial`, every line behind its checksum) and taken into the figures'
//! [`Collector`], which keeps only what it draws, and in a run that resumed nothing
//! written to results.csv as it comes (blocks are taken in point order, [`map_in_order`]);
//! after a resume results.csv is assembled from the checkpoint in point order instead.
//! Blocks are taken in on the calling thread while the worker threads evaluate the blocks
//! after them. A merge streams its shards the same way. Memory is bounded by
//! [`WINDOW_PER_THREAD`] blocks a thread, the figures and the Pareto fronts (every
//! non-dominated row is kept for its table), not by the number of points.

use std::fs;
use std::io::{BufRead, BufReader, IsTerminal, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use rayon::prelude::*;
use ridelab_report::{render_html, render_png};
use ridelab_study::{
    checkpoint, evaluate_block, figure_data_csv, map_in_order, parse, write_rows, write_table,
    AxisValues, Collected, Collector, Manifest, Plan, Row, Shard, ShardSetError, Study, VERSION,
};
use sha2::{Digest, Sha256};

use crate::figures::{self, Provenance};
use crate::outdir::{self, AtomicFile, Identity, MANIFEST, TIMING};

pub(crate) const SVG_SIZE: (u32, u32) = (900, 600);
pub(crate) const PNG_SIZE: (u32, u32) = (1350, 900);

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The study file (TOML).
    pub study: PathBuf,
    /// Output directory [default: reports/<study name>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Evaluate only shard I of N (1 <= I <= N): the blocks of the study's block size
    /// (`[sweep] block`; by default 40 points, or whole rows of up to 1000 points on a large
    /// grid: `ridelab check` prints it) whose index is I-1 modulo N, so N is at most the
    /// number of blocks. Combine the shard directories with `ridelab merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Continue an interrupted run in the same output directory: evaluate only the points
    /// its checkpoint does not have.
    #[arg(long)]
    pub resume: bool,
    /// Write into a directory that holds another run's outputs (another study file or
    /// shard), removing that run's files first.
    #[arg(long)]
    pub force: bool,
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
    /// Output directory of the merged study (never one of the shard directories).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Write into a directory that holds another run's outputs, removing them first.
    #[arg(long)]
    pub force: bool,
}

/// A study file read and parsed, with its hash.
pub struct Loaded {
    pub study: Study,
    pub text: String,
    pub file: String,
    pub sha256: String,
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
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
    s.push_str(&format!(
        "blocks       {} of {} point{} (`[sweep] block` = {}: {}); --shard I/N up to N = {}\n",
        plan.blocks(),
        plan.block_size(),
        if plan.block_size() == 1 { "" } else { "s" },
        plan.block_size(),
        match plan.row_len().filter(|&l| l < plan.block_size()) {
            _ if plan.block_size() == 1 => "every point from the cold start".to_string(),
            Some(l) => format!(
                "continuation inside each, along rows of {l} points and across up to {} rows",
                plan.block_size().div_ceil(l)
            ),
            None => "continuation inside each".to_string(),
        },
        plan.blocks()
    ));
    let cases: Vec<String> = study.cases.iter().map(|c| c.name()).collect();
    s.push_str(&format!("cases        {}\n", cases.join(", ")));
    s.push_str(&format!(
        "evaluations  {}\n",
        plan.len() * study.cases.len()
    ));
    s.push_str(&format!("seed         {}\n", study.seed));
    if let Some(m) = &study.monte_carlo {
        let st = &m.settings;
        s.push_str(&format!(
            "monte carlo  {} samples x {} s (dt {} s, burn-in {} s, road {}), every {} point(s), \
             cases: {}\n",
            st.samples,
            st.duration,
            st.dt,
            st.burn_in,
            st.generator.name(),
            m.every,
            m.cases
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s.push_str(&format!("figures      {}\n", study.figures.len()));
    for f in &study.figures {
        let kind = match &f.kind {
            ridelab_study::FigureKind::Line { .. } => "line",
            ridelab_study::FigureKind::Pareto { .. } => "pareto",
            ridelab_study::FigureKind::Parallel { .. } => "parallel",
            ridelab_study::FigureKind::Hysteresis { .. } => "hysteresis",
            ridelab_study::FigureKind::RoadPsd { .. } => "road-psd",
            ridelab_study::FigureKind::RoadStd { .. } => "road-std",
            ridelab_study::FigureKind::Frontier { .. } => "frontier",
            ridelab_study::FigureKind::Psd { .. } => "psd",
            ridelab_study::FigureKind::Transient { .. } => "transient",
            ridelab_study::FigureKind::RoadClass { .. } => "road-class",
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

/// A writer that hashes what passes through it.
struct Hashing<W> {
    inner: W,
    hash: Sha256,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The checkpoint being built: its file, the byte offset (after the tag) where each of
/// its sorted runs starts, and the last point written.
struct CheckpointWriter {
    /// Open while the kept rows of a resume are written; then committed.
    file: Option<AtomicFile>,
    tag_len: u64,
    offset: u64,
    runs: Vec<u64>,
    last: Option<usize>,
}

impl CheckpointWriter {
    fn push(&mut self, point: usize, lines: &[u8]) -> Result<()> {
        if self.last.is_none_or(|l| point < l) {
            self.runs.push(self.offset);
        }
        self.last = Some(point);
        self.offset += lines.len() as u64;
        match &mut self.file {
            Some(f) => f.write_all(lines),
            None => bail!("the checkpoint was already committed"),
        }
    }
}

/// An evaluated block: its rows, their results.csv lines and the same lines behind their
/// checksums (the checkpoint's), and the number of its points (each point has a row per
/// case).
struct Evaluated {
    rows: Vec<Row>,
    plain: Vec<u8>,
    lines: Vec<u8>,
    points: usize,
}

/// Evaluates block `b` of `plan`, formatting and protecting its lines.
fn evaluate_one(study: &Study, plan: &Plan, b: usize) -> Evaluated {
    let rows = evaluate_block(study, plan, b);
    let plain = write_rows(&rows);
    let mut lines = Vec::with_capacity(plain.len() + 16 * rows.len());
    checkpoint::protect(&plain, &mut lines);
    Evaluated {
        rows,
        plain,
        lines,
        points: plan.block(b).len(),
    }
}

/// The blocks per thread that may wait, evaluated, to be taken in: the memory of a run is
/// bounded by this many blocks a thread.
const WINDOW_PER_THREAD: usize = 4;

/// Takes a block in: its rows into the collector, its protected lines onto the checkpoint
/// (flushed, so that a resume finds them) and, when results.csv is written as the rows
/// come, its lines into the table; returns the bytes appended to the checkpoint.
fn take_in(
    evaluated: &Evaluated,
    collector: &mut Collector,
    appender: &mut fs::File,
    ck_path: &Path,
    table: Option<&mut Table>,
) -> Result<usize> {
    for r in &evaluated.rows {
        collector.push(r);
    }
    appender
        .write_all(&evaluated.lines)
        .and_then(|()| appender.flush())
        .with_context(|| format!("cannot write {}", ck_path.display()))?;
    if let Some(table) = table {
        table.write_all(&evaluated.plain)?;
    }
    Ok(evaluated.lines.len())
}

/// The bytes of results.csv written between two syncs to disk while a run writes it
/// ([`AtomicFile::sync_behind`]).
const SYNC_BEHIND: u64 = 8 << 20;

/// results.csv written in point order as the rows come, hashed on the way.
struct Table {
    file: AtomicFile,
    hash: Sha256,
}

impl Table {
    /// The file under its temporary name, with the header written.
    fn create(study: &Study, dir: &Path) -> Result<Self> {
        let mut table = Self {
            file: AtomicFile::create(dir, "results.csv")?.sync_behind(SYNC_BEHIND),
            hash: Sha256::new(),
        };
        table.write_all(&write_table(study, &[]))?;
        Ok(table)
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        self.hash.update(bytes);
        self.file.write_all(bytes)
    }

    /// Renames the file into place; returns its SHA-256.
    fn commit(self) -> Result<String> {
        let sha = hex(&self.hash.finalize());
        self.file.commit()?;
        Ok(sha)
    }
}

/// What a resume found, for its message.
fn resume_message(kept: usize, of: usize, scan: &checkpoint::Scan, source: &str) -> String {
    let mut s = format!("ridelab: resuming: {kept} of {of} points already evaluated ({source})");
    if scan.damaged > 0 {
        s.push_str(&format!(
            "; {} damaged or cut-short lines failed their checksum",
            scan.damaged
        ));
    }
    if scan.dropped > 0 {
        s.push_str(&format!(
            "; {} rows of incomplete blocks are evaluated again",
            scan.dropped
        ));
    }
    s
}

/// Runs (part of) a study into `dir`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let loaded = load(&args.study)?;
    let study = &loaded.study;
    let plan = study.plan();
    let shard = match &args.shard {
        Some(s) => Shard::parse(s, plan.len(), plan.block_size()).map_err(|e| anyhow!(e))?,
        None => Shard::ALL,
    };
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("reports").join(&study.name));
    fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    outdir::remove_leftovers(&dir)?;
    if args.resume && !args.force {
        // A checkpoint to resume must be this study file's and shard's, whatever else the
        // directory holds.
        if let Some(first) = outdir::checkpoint_tag_line(&dir)?.filter(|l| !l.is_empty()) {
            let file = dir.join(checkpoint::CHECKPOINT).display().to_string();
            checkpoint::check_tag(&file, &first, &loaded.sha256, shard)
                .map_err(|e| anyhow!("{e}; run without --resume to start over"))?;
        }
    }
    outdir::claim(
        &dir,
        Identity {
            study: &study.name,
            study_sha256: &loaded.sha256,
            shard,
        },
        args.force,
    )?;
    let previous = outdir::read_manifest(&dir)?;

    let mut collector = if shard.is_all() {
        Collector::new(study, &plan)
    } else {
        Collector::counts_only(study)
    };
    let mut done = vec![false; plan.len()];
    let tag = checkpoint::tag(&study.name, &loaded.sha256, shard);
    let mut file = AtomicFile::create(&dir, checkpoint::CHECKPOINT)?;
    file.write_all(tag.as_bytes())?;
    let mut ck = CheckpointWriter {
        file: Some(file),
        tag_len: tag.len() as u64,
        offset: 0,
        runs: Vec::new(),
        last: None,
    };
    if args.resume {
        resume(
            &loaded,
            &plan,
            shard,
            &dir,
            &mut done,
            &mut collector,
            &mut ck,
        )?;
    }
    ck.file.take().expect("still open").commit()?;
    let ck_path = dir.join(checkpoint::CHECKPOINT);
    let mut appender = fs::OpenOptions::new()
        .append(true)
        .open(&ck_path)
        .with_context(|| format!("cannot open {}", ck_path.display()))?;

    // Whole blocks: a resume keeps a block whole or not at all.
    let todo: Vec<usize> = shard
        .blocks(plan.len(), plan.block_size())
        .filter(|&b| plan.block(b).any(|p| !done[p]))
        .collect();
    let selected = shard.len(plan.len(), plan.block_size());
    let remaining: usize = todo.iter().map(|&b| plan.block(b).len()).sum();
    let mut progress = Progress::new(selected, selected - remaining);
    // A run that kept no rows evaluates its blocks in point order, so results.csv is
    // written (and hashed) as they come; after a resume it is assembled from the
    // checkpoint's sorted runs at the end.
    let mut table = if ck.runs.is_empty() {
        Some(Table::create(&loaded.study, &dir)?)
    } else {
        None
    };
    if !todo.is_empty() {
        ck.runs.push(ck.offset);
    }
    // The blocks are evaluated on the threads and taken in (the collector, the checkpoint,
    // the table) on this one, in order, each as soon as it and the blocks before it are
    // done: the serial work overlaps the parallel one, and no thread waits for another.
    let threads = rayon::current_num_threads();
    map_in_order(
        &todo,
        threads,
        WINDOW_PER_THREAD * threads,
        |&b| evaluate_one(study, &plan, b),
        |evaluated| -> Result<()> {
            let appended = take_in(
                &evaluated,
                &mut collector,
                &mut appender,
                &ck_path,
                table.as_mut(),
            )?;
            ck.offset += appended as u64;
            progress.advance(evaluated.points);
            Ok(())
        },
    )?;
    progress.finish();
    drop(appender);

    // results.csv is committed (synced to disk, or assembled after a resume) on a thread
    // of its own while the figures and the page are made on rayon's.
    let (results_sha256, report) = std::thread::scope(|scope| {
        let results = scope.spawn(|| match table {
            Some(t) => t.commit(),
            None => assemble(&loaded, &dir, &ck),
        });
        let report = (|| -> Result<_> {
            let collected = collector.finish()?;
            let files = if shard.is_all() {
                write_report(&loaded, &plan, &collected, &dir)?
            } else {
                outdir::write_atomic(&dir, "study.toml", loaded.text.as_bytes())?;
                vec!["results.csv".to_string(), "study.toml".to_string()]
            };
            Ok((collected, files))
        })();
        let results = results
            .join()
            .unwrap_or_else(|payload| std::panic::resume_unwind(payload));
        (results, report)
    });
    let results_sha256 = results_sha256?;
    let (collected, files) = report?;
    finish(
        &loaded,
        &plan,
        &collected,
        &dir,
        shard,
        &results_sha256,
        files,
        previous,
        start.elapsed().as_secs_f64(),
    )?;
    fs::remove_file(&ck_path).with_context(|| format!("cannot remove {}", ck_path.display()))?;
    summary(study, &collected, &dir, start);
    Ok(ExitCode::SUCCESS)
}

/// Takes the whole points of the checkpoint in `dir` (or, without one, of a finished run of
/// the same study file and shard, so that a requeued job that had finished does no work)
/// into the new checkpoint and the collector.
fn resume(
    loaded: &Loaded,
    plan: &Plan,
    shard: Shard,
    dir: &Path,
    done: &mut [bool],
    collector: &mut Collector,
    ck: &mut CheckpointWriter,
) -> Result<()> {
    let study = &loaded.study;
    let selected = shard.len(plan.len(), plan.block_size());
    let path = dir.join(checkpoint::CHECKPOINT);
    let file = path.display().to_string();
    let (reader, protected, source) = match fs::File::open(&path) {
        Ok(f) => {
            let mut reader = BufReader::with_capacity(1 << 20, f);
            let mut first = Vec::new();
            reader
                .read_until(b'\n', &mut first)
                .with_context(|| format!("cannot read {file}"))?;
            if first.is_empty() {
                say!(
                    "ridelab: resuming: the checkpoint is empty (the run was stopped before its \
                     first point); starting from the first point"
                );
                return Ok(());
            }
            checkpoint::check_tag(&file, &first, &loaded.sha256, shard)
                .map_err(|e| anyhow!("{e}; run without --resume to start over"))?;
            (reader, true, "from the checkpoint")
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let finished = outdir::read_manifest(dir)?
                .filter(|m| m.study_sha256 == loaded.sha256 && m.shard() == shard);
            let table = dir.join("results.csv");
            let Some(manifest) = finished.filter(|_| table.exists()) else {
                say!(
                    "ridelab: resuming: no checkpoint in {}; starting from the first point",
                    dir.display()
                );
                return Ok(());
            };
            // A finished table is trusted only as its manifest recorded it.
            if file_sha256(&table)? != manifest.results_sha256 {
                say!(
                    "ridelab: resuming: {} does not match its manifest's results_sha256 (it was \
                     modified); starting from the first point",
                    table.display()
                );
                return Ok(());
            }
            let reader = open_table(study, &table)?;
            (reader, false, "from the finished run's results.csv")
        }
        Err(e) => return Err(e).with_context(|| format!("cannot read {file}")),
    };
    let mut protected_lines = Vec::new();
    let lines_in = checkpoint::Lines {
        file: &file,
        protected,
        reader,
    };
    let scan = checkpoint::scan(study, plan, shard, lines_in, done, |rows, lines| {
        for r in rows {
            collector.push(r);
        }
        let lines = if protected {
            lines
        } else {
            protected_lines.clear();
            checkpoint::protect(lines, &mut protected_lines);
            &protected_lines
        };
        ck.push(rows[0].point, lines)
            .map_err(|e| ridelab_study::StudyError::Results {
                file: file.clone(),
                message: e.to_string(),
            })
    })?;
    say!("{}", resume_message(scan.points, selected, &scan, source));
    Ok(())
}

/// Writes results.csv from the checkpoint's sorted runs, in point order; returns its
/// SHA-256.
fn assemble(loaded: &Loaded, dir: &Path, ck: &CheckpointWriter) -> Result<String> {
    let path = dir.join(checkpoint::CHECKPOINT);
    let file = path.display().to_string();
    let mut sources: Vec<Box<dyn BufRead>> = Vec::new();
    let mut ends: Vec<u64> = ck.runs[1.min(ck.runs.len())..].to_vec();
    ends.push(ck.offset);
    for (&from, &to) in ck.runs.iter().zip(&ends) {
        let mut f = fs::File::open(&path).with_context(|| format!("cannot read {file}"))?;
        f.seek(SeekFrom::Start(ck.tag_len + from))?;
        sources.push(Box::new(BufReader::with_capacity(
            1 << 20,
            f.take(to - from),
        )));
    }
    let mut out = AtomicFile::create(dir, "results.csv")?.sync_behind(SYNC_BEHIND);
    let header = write_table(&loaded.study, &[]);
    let mut hashing = Hashing {
        inner: &mut out,
        hash: Sha256::new(),
    };
    hashing.write_all(&header)?;
    checkpoint::merge_sorted(sources, true, &file, &mut hashing)?;
    let sha = hex(&hashing.hash.finalize());
    out.commit()?;
    Ok(sha)
}

/// Writes the figures, Pareto tables, index.html and study.toml; returns the files written.
fn write_report(
    loaded: &Loaded,
    plan: &Plan,
    collected: &Collected,
    dir: &Path,
) -> Result<Vec<String>> {
    let study = &loaded.study;
    let report: Vec<ridelab_report::Figure> = collected
        .figures
        .iter()
        .map(|f| figures::figure(study, f))
        .collect();
    let (svgs, (page_svgs, pngs)) = rayon::join(
        || figures::svgs(&report, SVG_SIZE.0, SVG_SIZE.1),
        || {
            rayon::join(
                || figures::page_svgs(&report, SVG_SIZE.0, SVG_SIZE.1),
                || {
                    report
                        .par_iter()
                        .map(|f| render_png(f, PNG_SIZE.0, PNG_SIZE.1))
                        .collect::<Result<Vec<Vec<u8>>, _>>()
                },
            )
        },
    );
    let (svgs, page_svgs, pngs) = (svgs?, page_svgs?, pngs?);
    let prov = Provenance {
        version: VERSION,
        sha256: &loaded.sha256,
        points: plan.len(),
    };
    let html = render_html(&figures::page(study, collected, &report, &page_svgs, &prov));
    // The files in the manifest's order, written and synced in parallel, each on a thread
    // of its own (a sync waits for the disk, not for a core).
    let mut outputs: Vec<(String, Vec<u8>)> = Vec::new();
    for ((data, svg), png) in collected.figures.iter().zip(svgs).zip(pngs) {
        if let Some(front) = &data.front {
            let name = format!("pareto-{}.csv", data.spec.name);
            outputs.push((name, write_table(study, front)));
        }
        let data_name = format!("{}.data.csv", data.spec.name);
        outputs.push((data_name, figure_data_csv(study, data)));
        outputs.push((format!("{}.svg", data.spec.name), svg.into_bytes()));
        outputs.push((format!("{}.png", data.spec.name), png));
    }
    outputs.push(("index.html".into(), html.into_bytes()));
    outputs.push(("study.toml".into(), loaded.text.clone().into_bytes()));
    std::thread::scope(|scope| {
        let writes: Vec<_> = outputs
            .iter()
            .map(|(name, bytes)| scope.spawn(move || outdir::write_atomic(dir, name, bytes)))
            .collect();
        writes.into_iter().try_for_each(|w| {
            w.join()
                .unwrap_or_else(|payload| std::panic::resume_unwind(payload))
        })
    })?;
    let mut files = vec!["results.csv".to_string()];
    files.extend(outputs.into_iter().map(|(name, _)| name));
    Ok(files)
}

/// Writes the manifest and the timing, and removes the files of an earlier run of the same
/// study that this one no longer writes.
#[allow(clippy::too_many_arguments)]
fn finish(
    loaded: &Loaded,
    plan: &Plan,
    collected: &Collected,
    dir: &Path,
    shard: Shard,
    results_sha256: &str,
    files: Vec<String>,
    previous: Option<Manifest>,
    seconds: f64,
) -> Result<()> {
    let manifest = Manifest::new(
        &loaded.study,
        &loaded.file,
        &loaded.sha256,
        plan.len(),
        collected.total(),
        shard,
        results_sha256,
        files,
    );
    outdir::write_atomic(dir, MANIFEST, &manifest.to_json())?;
    let timing = format!(
        "{{\n  \"time_seconds\": {:.3},\n  \"threads\": {}\n}}\n",
        seconds,
        rayon::current_num_threads()
    );
    outdir::write_atomic(dir, TIMING, timing.as_bytes())?;
    if let Some(old) = previous {
        let stale: Vec<String> = old
            .files
            .into_iter()
            .filter(|f| !manifest.files.contains(f))
            .collect();
        outdir::remove_files(dir, &stale)?;
    }
    Ok(())
}

fn summary(study: &Study, collected: &Collected, dir: &Path, start: Instant) {
    let t = collected.total();
    say!(
        "ridelab: {}: {} evaluations in {:.2} s ({} converged, {} not converged, {} failed); \
         outputs in {}",
        study.name,
        t.evaluations,
        start.elapsed().as_secs_f64(),
        t.converged,
        t.not_converged(),
        t.failed,
        dir.display()
    );
    if t.converged < t.evaluations {
        say!(
            "warning: {} evaluations did not converge or failed: see the `converged` and \
             `error` columns of results.csv",
            t.evaluations - t.converged
        );
    }
}

/// The parts of a shard directory merge needs.
struct ShardDir {
    dir: PathBuf,
    shard: Shard,
    seconds: f64,
    manifest: Manifest,
    loaded: Loaded,
}

fn read_shard_dir(dir: &Path) -> Result<ShardDir> {
    let mpath = dir.join(MANIFEST);
    let text = fs::read_to_string(&mpath).with_context(|| {
        format!(
            "{}: cannot read the manifest (is this a shard directory?)",
            mpath.display()
        )
    })?;
    let manifest = Manifest::from_json(&mpath.display().to_string(), &text)?;
    if manifest.shard.is_none() {
        bail!(
            "{}: not a shard (written by `ridelab run` without --shard)",
            dir.display()
        );
    }
    if manifest.ridelab_version != VERSION {
        bail!(
            "{}: written by ridelab {}, this is ridelab {VERSION}; rerun the shard with this \
             version",
            dir.display(),
            manifest.ridelab_version
        );
    }
    let mut loaded = load(&dir.join("study.toml"))?;
    let plan = loaded.study.plan();
    let (points, block, blocks) = (plan.len(), plan.block_size(), plan.blocks());
    let shard = manifest.shard();
    if !(1..=shard.count).contains(&shard.index) || shard.count > blocks {
        bail!(
            "{}: shard {shard} is not a shard of a study of {points} points ({blocks} block(s) \
             of `[sweep] block` = {block} points)",
            mpath.display()
        );
    }
    // The merged manifest names the study file the shards were run from.
    loaded.file = manifest.study_file.clone();
    if loaded.sha256 != manifest.study_sha256 {
        bail!(
            "{}: study.toml does not match the manifest's study_sha256 (the directory was \
             modified)",
            dir.display()
        );
    }
    let seconds = fs::read_to_string(dir.join(TIMING))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("time_seconds").and_then(serde_json::Value::as_f64))
        .unwrap_or(0.0);
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        shard,
        seconds,
        manifest,
        loaded,
    })
}

/// The SHA-256 of a file, read in blocks.
fn file_sha256(path: &Path) -> Result<String> {
    let mut f = fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut hash = Sha256::new();
    let mut buf = vec![0; 1 << 20];
    loop {
        let n = f
            .read(&mut buf)
            .with_context(|| format!("cannot read {}", path.display()))?;
        if n == 0 {
            break;
        }
        hash.update(&buf[..n]);
    }
    Ok(hex(&hash.finalize()))
}

/// A shard's results.csv opened after its header (checked against the study's).
fn open_table(study: &Study, path: &Path) -> Result<BufReader<fs::File>> {
    let f = fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut reader = BufReader::with_capacity(1 << 20, f);
    let mut first = Vec::new();
    reader.read_until(b'\n', &mut first)?;
    if first != write_table(study, &[]) {
        bail!(
            "{}: line 1: the columns are not those of this study",
            path.display()
        );
    }
    Ok(reader)
}

pub fn merge(args: &MergeArgs) -> Result<ExitCode> {
    let start = Instant::now();
    let shards: Vec<ShardDir> = args
        .dirs
        .iter()
        .map(|d| read_shard_dir(d))
        .collect::<Result<_>>()?;
    if let Ok(out) = fs::canonicalize(&args.out) {
        for s in &shards {
            if fs::canonicalize(&s.dir).is_ok_and(|d| d == out) {
                bail!(
                    "--out {} is one of the shard directories; merge writes into a directory of \
                     its own",
                    args.out.display()
                );
            }
        }
    }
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
    }
    let set: Vec<Shard> = shards.iter().map(|s| s.shard).collect();
    let n = first.shard.count;
    match Shard::check_set(&set) {
        Ok(()) => {}
        Err(ShardSetError::Counts(i, j)) => bail!(
            "{} is shard {} but {} is shard {}: different shard counts",
            shards[i].dir.display(),
            shards[i].shard,
            shards[j].dir.display(),
            shards[j].shard
        ),
        Err(ShardSetError::Twice(i, j)) => bail!(
            "shard {} is given twice: {} and {}",
            shards[j].shard,
            shards[j].dir.display(),
            shards[i].dir.display()
        ),
        Err(ShardSetError::Missing(missing)) => bail!(
            "missing shards {} of the {n}; refusing to merge",
            missing
                .iter()
                .map(|i| format!("{i}/{n}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
    // The shards in shard order, for the merge of their tables.
    let mut by_index: Vec<&ShardDir> = shards.iter().collect();
    by_index.sort_by_key(|s| s.shard.index);

    let loaded = &first.loaded;
    let study = &loaded.study;
    let plan = study.plan();
    let mut collector = Collector::new(study, &plan);
    let mut done = vec![false; plan.len()];
    for s in &shards {
        let path = s.dir.join("results.csv");
        if file_sha256(&path)? != s.manifest.results_sha256 {
            bail!(
                "{}: does not match the manifest's results_sha256 (the file was modified); \
                 rerun shard {}",
                path.display(),
                s.shard
            );
        }
        let file = path.display().to_string();
        let scan = checkpoint::scan(
            study,
            &plan,
            s.shard,
            checkpoint::Lines {
                file: &file,
                protected: false,
                reader: open_table(study, &path)?,
            },
            &mut done,
            |rows, _| {
                for r in rows {
                    collector.push(r);
                }
                Ok(())
            },
        )?;
        if scan.dropped > 0 || scan.damaged > 0 {
            bail!(
                "{file}: {} rows are not whole points of shard {}; rerun that shard",
                scan.dropped + scan.damaged,
                s.shard
            );
        }
    }
    if let Some(p) = done.iter().position(|d| !d) {
        bail!(
            "point {p} is missing or incomplete in shard {}; rerun that shard",
            Shard::of(p, n, plan.block_size())
        );
    }

    fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    outdir::remove_leftovers(&args.out)?;
    outdir::claim(
        &args.out,
        Identity {
            study: &study.name,
            study_sha256: &loaded.sha256,
            shard: Shard::ALL,
        },
        args.force,
    )?;
    let previous = outdir::read_manifest(&args.out)?;
    let sources = by_index
        .iter()
        .map(|s| -> Result<Box<dyn BufRead>> {
            Ok(Box::new(open_table(study, &s.dir.join("results.csv"))?))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut out = AtomicFile::create(&args.out, "results.csv")?.sync_behind(SYNC_BEHIND);
    let mut hashing = Hashing {
        inner: &mut out,
        hash: Sha256::new(),
    };
    hashing.write_all(&write_table(study, &[]))?;
    checkpoint::merge_sorted(sources, false, "results.csv", &mut hashing)?;
    let results_sha256 = hex(&hashing.hash.finalize());
    out.commit()?;

    let collected = collector.finish()?;
    let files = write_report(loaded, &plan, &collected, &args.out)?;
    let earlier = shards.iter().map(|s| s.seconds).sum::<f64>();
    finish(
        loaded,
        &plan,
        &collected,
        &args.out,
        Shard::ALL,
        &results_sha256,
        files,
        previous,
        earlier + start.elapsed().as_secs_f64(),
    )?;
    summary(study, &collected, &args.out, start);
    Ok(ExitCode::SUCCESS)
}
