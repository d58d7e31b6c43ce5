//! End-to-end tests of `ridelab run`, `check` and `merge`: the shipped study against the
//! reference values of docs/model.md, determinism across thread counts, shards and their merge,
//! resume after an interruption, Pareto tables against the definition, and bad input.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{files, ridelab, s};

use sha2::{Digest, Sha256};

fn ok(args: &[&str]) -> Output {
    let out = ridelab(args, None);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn fails(args: &[&str]) -> String {
    let out = ridelab(args, None);
    assert_eq!(out.status.code(), Some(1), "{args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A checkpoint line: the CRC-32 of a results.csv line, a space, the line.
fn protected(line: &str) -> String {
    format!("{:08x} {line}\n", crc32fast::hash(line.as_bytes()))
}

/// results.csv as header and rows of cells (no cell of ours needs quoting when no
/// evaluation failed).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

const SMALL: &str = r#"
name = "small"
seed = 7
cases = ["passive nonlinear", "active nonlinear"]

[sweep]
mode = "grid"

[[sweep.axis]]
key = "road.velocity"
values = [10.0, 20.0]

[[sweep.axis]]
key = "weights.rho3"
from = 1e2
to = 1e6
steps = 5
scale = "log"

[[sweep.axis]]
key = "weights.rho2"
values = [1e2, 1e3, 1e4]

[[figure]]
kind = "pareto"
name = "two"
objectives = ["rms_acceleration", "rms_tyre_deflection"]
where = { "road.velocity" = 20.0 }

[[figure]]
kind = "pareto"
name = "three"
objectives = ["rms_acceleration", "rms_tyre_deflection", "rms_stroke"]

[[figure]]
kind = "line"
name = "line"
x = "weights.rho3"
y = "rms_tyre_deflection"
log_x = true

[[figure]]
kind = "parallel"
name = "parallel"
columns = ["weights.rho2", "weights.rho3", "rms_acceleration", "rms_stroke"]
colour = "J"
"#;

/// Shards 1/2 and 2/2 of `study`, run into `dir/s1` and `dir/s2`.
fn two_shards(dir: &Path, study: &Path) -> Vec<PathBuf> {
    (1..=2)
        .map(|i| {
            let out = dir.join(format!("s{i}"));
            ok(&[
                "run",
                s(study),
                "--shard",
                &format!("{i}/2"),
                "--out",
                s(&out),
            ]);
            out
        })
        .collect()
}

fn small_study(dir: &Path) -> PathBuf {
    let path = dir.join("small.toml");
    fs::write(&path, SMALL).unwrap();
    path
}

/// SMALL with rho2 in 13 steps of 21% (close enough for each point to start from the one
/// before): 130 points, three whole blocks of 40 and a last one of 10.
fn blocks_text() -> String {
    SMALL.replace(
        "values = [1e2, 1e3, 1e4]",
        "from = 1e2\nto = 1e3\nsteps = 13\nscale = \"log\"",
    )
}

fn blocks_study(dir: &Path) -> PathBuf {
    let path = dir.join("blocks.toml");
    fs::write(&path, blocks_text()).unwrap();
    path
}

#[test]
fn the_paper_study_reproduces_the_reference_values() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("n98");
    ok(&["run", "studies/narayanan1998.toml", "--out", s(&out)]);
    let (header, rows) = table(&out.join("results.csv"));
    assert_eq!(
        &header[..4],
        &["point", "road.velocity", "control", "model"]
    );
    assert_eq!(rows.len(), 36 * 4);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    // docs/model.md section 11: V = 20 m/s; stroke and tyre deflection in mm.
    let reference = [
        (
            "passive",
            "linear",
            [0.18901, 4.1610, 1.3582, 0.0, 0.071485],
        ),
        (
            "passive",
            "nonlinear",
            [0.23619, 4.0373, 1.3255, 0.0, 0.089658],
        ),
        (
            "active",
            "linear",
            [0.13361, 2.4414, 1.2950, 57.690, 0.043908],
        ),
        (
            "active",
            "nonlinear",
            [0.14273, 2.3770, 1.2547, 75.903, 0.047527],
        ),
    ];
    for (control, model, values) in reference {
        let row = rows
            .iter()
            .find(|r| {
                r[col("road.velocity")] == "20"
                    && r[col("control")] == control
                    && r[col("model")] == model
            })
            .unwrap();
        assert_eq!(row[col("converged")], "1");
        let got = [
            row[col("rms_acceleration")].parse::<f64>().unwrap(),
            1e3 * row[col("rms_stroke")].parse::<f64>().unwrap(),
            1e3 * row[col("rms_tyre_deflection")].parse::<f64>().unwrap(),
            row[col("rms_control_force")].parse::<f64>().unwrap(),
            row[col("J")].parse::<f64>().unwrap(),
        ];
        for (g, r) in got.iter().zip(values) {
            // The printed digits: five significant figures.
            assert!(
                (g - r).abs() <= 5e-5 * r.abs().max(1e-12) + 1e-12,
                "{control} {model}: {g} vs {r}"
            );
        }
        // And exactly what `ridelab eval --json` prints for that point: the study's blocks are
        // of one point (`block = 1`), so every point starts cold, as eval does.
        let e: serde_json::Value = serde_json::from_slice(
            &ok(&[
                "eval",
                "--json",
                "--velocity",
                "20",
                "--control",
                control,
                "--model",
                model,
            ])
            .stdout,
        )
        .unwrap();
        for name in ["rms_acceleration", "rms_stroke", "J1", "J", "iterations"] {
            let v: f64 = row[col(name)].parse().unwrap();
            assert_eq!(v, e[name].as_f64().unwrap(), "{name}");
        }
        let c_eq: f64 = row[col("c_eq")].parse().unwrap();
        assert_eq!(c_eq, e["equivalent"]["c_eq"].as_f64().unwrap());
        assert_eq!(row[col("c_h")].is_empty(), e["equivalent"]["c_h"].is_null());
    }

    let manifest: serde_json::Value =
        serde_json::from_slice(&fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let sha: String = Sha256::digest(fs::read("studies/narayanan1998.toml").unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(manifest["study_sha256"], sha.as_str());
    assert_eq!(manifest["points"], 36);
    assert_eq!(manifest["evaluations"], 144);
    assert_eq!(manifest["seed"], 0);
    assert_eq!(manifest["ridelab_version"], env!("CARGO_PKG_VERSION"));
    // No clock time in the manifest (a rerun leaves it unchanged); timing.json has it.
    assert!(manifest.get("time_seconds").is_none());
    let timing: serde_json::Value =
        serde_json::from_slice(&fs::read(out.join("timing.json")).unwrap()).unwrap();
    assert!(timing["time_seconds"].as_f64().unwrap() >= 0.0);
    let listed = manifest["files"].as_array().unwrap();
    for f in listed {
        let name = f.as_str().unwrap();
        let bytes = fs::read(out.join(name)).unwrap();
        if name.ends_with(".png") {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}");
        }
        if name.ends_with(".svg") {
            assert!(String::from_utf8(bytes).unwrap().contains("<svg"), "{name}");
        }
    }
    for fig in [
        "fig2-hysteresis-loop",
        "fig3-road-psd",
        "fig4-acceleration",
        "fig5-road-std",
        "fig6-stroke",
        "fig7-tyre-deflection",
        "fig8-performance-index",
    ] {
        assert!(listed.iter().any(|f| f == &format!("{fig}.png")), "{fig}");
    }
    let html = fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(html.matches("<svg").count(), 10, "every figure inline");
    // The paper's validation: Monte Carlo of the non-linear model within about 1% of
    // equivalent linearization at every simulated speed (docs/model.md section 10).
    let mut simulated = 0;
    for r in &rows {
        let mc = r[col("mc_rms_acceleration")].as_str();
        if mc.is_empty() {
            continue;
        }
        simulated += 1;
        for q in ["rms_acceleration", "rms_stroke", "rms_tyre_deflection"] {
            let el: f64 = r[col(q)].parse().unwrap();
            let mc: f64 = r[col(&format!("mc_{q}"))].parse().unwrap();
            assert!((mc / el - 1.0).abs() < 0.01, "{q}: MC {mc}, EL {el}");
        }
    }
    assert_eq!(simulated, 16, "8 speeds, passive and active non-linear");
    assert!(!html.contains("<script") && !html.contains("https://") && !html.contains(" src="));
    assert!(html.contains(&sha));
    // Nothing temporary is left behind.
    assert!(fs::read_dir(&out).unwrap().all(|e| {
        let n = e.unwrap().file_name().into_string().unwrap();
        !n.starts_with('.') && !n.ends_with(".partial")
    }));
}

/// The progress counts points, not rows: a study of two cases reports 130 of 130 points
/// at its end, and never more points done than it has.
#[test]
fn progress_counts_points_up_to_the_total() {
    let tmp = tempfile::tempdir().unwrap();
    let study = blocks_study(tmp.path());
    let out = ok(&["run", s(&study), "--out", s(&tmp.path().join("out"))]);
    let err = String::from_utf8_lossy(&out.stderr);
    let counts: Vec<(usize, usize)> = err
        .lines()
        .filter_map(|l| {
            l.strip_prefix("ridelab: ")?
                .split_once(" points (")?
                .0
                .split_once('/')
        })
        .map(|(done, total)| (done.parse().unwrap(), total.parse().unwrap()))
        .collect();
    assert!(!counts.is_empty(), "{err}");
    assert!(
        counts
            .iter()
            .all(|&(done, total)| total == 130 && done <= total),
        "{err}"
    );
    assert_eq!(counts.last(), Some(&(130, 130)), "{err}");
}

#[test]
fn the_thread_count_does_not_change_a_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let study = blocks_study(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (dir, n) in [(&a, 1), (&b, 2)] {
        let out = ridelab(&["run", s(&study), "--out", s(dir)], Some(n));
        assert!(out.status.success());
    }
    let fa = files(&a);
    assert!(
        fa.contains_key("pareto-two.csv")
            && fa.contains_key("three.png")
            && fa.contains_key("parallel.svg")
    );
    assert_eq!(fa, files(&b));
}

#[test]
fn shards_merge_into_the_unsharded_run() {
    let tmp = tempfile::tempdir().unwrap();
    let study = blocks_study(tmp.path());
    let whole = tmp.path().join("whole");
    ok(&["run", s(&study), "--out", s(&whole)]);
    let shard = |i: usize, n: usize| {
        let dir = tmp.path().join(format!("shard{i}of{n}"));
        ok(&[
            "run",
            s(&study),
            "--shard",
            &format!("{i}/{n}"),
            "--out",
            s(&dir),
        ]);
        dir
    };
    // Shards take whole blocks of 40 points: 1/3 holds blocks 0 and 3 (the last, of 10
    // points), 2/3 block 1 and 3/3 block 2.
    let dirs: Vec<PathBuf> = (1..=3).map(|i| shard(i, 3)).collect();
    let points = |dir: &Path| -> Vec<usize> {
        let (_, rows) = table(&dir.join("results.csv"));
        let mut p: Vec<usize> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
        p.dedup();
        p
    };
    let expected: [Vec<usize>; 3] = [
        (0..40).chain(120..130).collect(),
        (40..80).collect(),
        (80..120).collect(),
    ];
    for (dir, expected) in dirs.iter().zip(&expected) {
        assert_eq!(&points(dir), expected);
    }
    let merged = tmp.path().join("merged");
    // Shards in any order.
    ok(&[
        "merge",
        s(&dirs[2]),
        s(&dirs[0]),
        s(&dirs[1]),
        "--out",
        s(&merged),
    ]);
    assert_eq!(files(&merged), files(&whole));

    let err = fails(&[
        "merge",
        s(&dirs[0]),
        s(&dirs[1]),
        "--out",
        s(&tmp.path().join("x")),
    ]);
    assert!(err.contains("missing shards 3/3"), "{err}");
    let err = fails(&[
        "merge",
        s(&dirs[0]),
        s(&dirs[0]),
        s(&dirs[1]),
        s(&dirs[2]),
        "--out",
        s(&tmp.path().join("x")),
    ]);
    assert!(err.contains("twice"), "{err}");
    let err = fails(&["merge", s(&whole), "--out", s(&tmp.path().join("x"))]);
    assert!(err.contains("not a shard"), "{err}");
    let other = shard(2, 2);
    let err = fails(&[
        "merge",
        s(&dirs[0]),
        s(&other),
        s(&dirs[2]),
        "--out",
        s(&tmp.path().join("x")),
    ]);
    assert!(err.contains("shard counts"), "{err}");
    // A shard of another study file (here: one changed comment) is refused.
    let changed = tmp.path().join("changed.toml");
    fs::write(&changed, format!("# changed\n{}", blocks_text())).unwrap();
    let foreign = tmp.path().join("foreign");
    ok(&["run", s(&changed), "--shard", "2/3", "--out", s(&foreign)]);
    let err = fails(&[
        "merge",
        s(&dirs[0]),
        s(&foreign),
        s(&dirs[2]),
        "--out",
        s(&tmp.path().join("x")),
    ]);
    assert!(err.contains("different study files"), "{err}");
    assert!(
        !tmp.path().join("x").exists(),
        "a refused merge writes nothing"
    );

    for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
        let err = fails(&[
            "run",
            s(&study),
            "--shard",
            bad,
            "--out",
            s(&tmp.path().join("y")),
        ]);
        assert!(err.contains("--shard"), "{err}");
    }
}

#[test]
fn blocks_of_one_point_shard_up_to_one_point_a_shard() {
    // `[sweep] block = 1` (every point cold): a study of 10 points cut into 10 shards, one
    // point each, merges into the unsharded run's bytes; 11 shards are refused.
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("cold.toml");
    let text = SMALL
        .replace("mode = \"grid\"", "mode = \"grid\"\nblock = 1")
        .replace("values = [1e2, 1e3, 1e4]", "values = [1e3]");
    fs::write(&study, text).unwrap();
    let check = String::from_utf8(ok(&["check", s(&study)]).stdout).unwrap();
    assert!(
        check.contains("10 points")
            && check.contains("blocks       10 of 1 point (`[sweep] block` = 1"),
        "{check}"
    );
    let whole = tmp.path().join("whole");
    ok(&["run", s(&study), "--out", s(&whole)]);
    let dirs: Vec<PathBuf> = (1..=10)
        .map(|i| {
            let dir = tmp.path().join(format!("s{i}"));
            ok(&[
                "run",
                s(&study),
                "--shard",
                &format!("{i}/10"),
                "--out",
                s(&dir),
            ]);
            let (_, rows) = table(&dir.join("results.csv"));
            let points: Vec<usize> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
            assert_eq!(points, [i - 1; 2], "shard {i}/10 is point {}", i - 1);
            dir
        })
        .collect();
    let merged = tmp.path().join("merged");
    let mut args = vec!["merge"];
    args.extend(dirs.iter().rev().map(|d| s(d)));
    args.extend(["--out", s(&merged)]);
    ok(&args);
    assert_eq!(files(&merged), files(&whole));
    let err = fails(&[
        "run",
        s(&study),
        "--shard",
        "1/11",
        "--out",
        s(&tmp.path().join("x")),
    ]);
    assert!(
        err.contains("10 block(s) (10 points in blocks of `[sweep] block` = 1)"),
        "{err}"
    );
}

#[test]
fn resume_evaluates_only_what_is_missing_and_ends_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let study = blocks_study(tmp.path());
    let whole = tmp.path().join("whole");
    ok(&["run", s(&study), "--out", s(&whole)]);
    let text = fs::read_to_string(whole.join("results.csv")).unwrap();
    let lines: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(lines.len(), 130 * 2);
    let sha: String = Sha256::digest(blocks_text().as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();

    // A run killed part-way: block 0 (40 points, 80 rows), 7 whole points of block 1, then
    // point 47's first row and half of its second. Block 1 is evaluated again from its first
    // point, so that its points continue from the same points as in the uninterrupted run.
    let cut = tmp.path().join("cut");
    fs::create_dir(&cut).unwrap();
    let version = env!("CARGO_PKG_VERSION");
    let tag =
        format!("# ridelab {version} checkpoint v3 study=small study_sha256={sha} shard=1/1\n");
    let mut partial = tag.clone();
    for l in &lines[..95] {
        partial.push_str(&protected(l));
    }
    let last = protected(lines[95]);
    partial.push_str(&last[..last.len() / 2]);
    fs::write(cut.join("results.csv.partial"), &partial).unwrap();
    let out = ok(&["run", s(&study), "--out", s(&cut), "--resume"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("40 of 130 points already evaluated"), "{err}");
    assert!(err.contains("1 damaged or cut-short lines"), "{err}");
    assert!(err.contains("15 rows of incomplete blocks"), "{err}");
    assert_eq!(files(&cut), files(&whole));

    // A damaged line in block 1 of a complete checkpoint: blocks 0, 2 and 3 are kept, block
    // 1 is evaluated again and merged back into point order.
    let middle = tmp.path().join("middle");
    fs::create_dir(&middle).unwrap();
    let mut complete = tag.clone();
    for (i, l) in lines.iter().enumerate() {
        complete.push_str(&if i == 101 {
            format!("00000000 {l}\n")
        } else {
            protected(l)
        });
    }
    fs::write(middle.join("results.csv.partial"), &complete).unwrap();
    let out = ok(&["run", s(&study), "--out", s(&middle), "--resume"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("90 of 130 points already evaluated"), "{err}");
    assert!(err.contains("79 rows of incomplete blocks"), "{err}");
    assert_eq!(files(&middle), files(&whole));

    // The checkpointed rows are taken as they are, not evaluated again: a changed value in
    // one of them, with its checksum, survives into results.csv ...
    let row = lines[2];
    let mut cells: Vec<&str> = row.split(',').collect();
    let col = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "J")
        .unwrap();
    cells[col] = "12345";
    let marked_row = cells.join(",");
    let marked = tmp.path().join("marked");
    fs::create_dir(&marked).unwrap();
    fs::write(
        marked.join("results.csv.partial"),
        partial.replacen(&protected(row), &protected(&marked_row), 1),
    )
    .unwrap();
    ok(&["run", s(&study), "--out", s(&marked), "--resume"]);
    let results = fs::read_to_string(marked.join("results.csv")).unwrap();
    assert!(
        results.contains(&marked_row),
        "the checkpointed row was recomputed"
    );

    // ... but a row edited or damaged without its checksum is detected, said, and its
    // block evaluated again.
    let edited = tmp.path().join("edited");
    fs::create_dir(&edited).unwrap();
    fs::write(
        edited.join("results.csv.partial"),
        partial.replacen(row, &marked_row, 1),
    )
    .unwrap();
    let out = ok(&["run", s(&study), "--out", s(&edited), "--resume"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("0 of 130 points already evaluated"), "{err}");
    assert!(err.contains("2 damaged or cut-short lines"), "{err}");
    assert_eq!(files(&edited), files(&whole));

    // A checkpoint of another study, another shard, or of no ridelab is refused, each
    // saying what it is, and nothing is overwritten.
    for (name, content, expected) in [
        ("wrong", partial.replace(&sha, "00"), "another study"),
        (
            "other-shard",
            partial.replace("shard=1/1", "shard=2/2"),
            "shard 2/2",
        ),
        (
            "tagless",
            partial.replacen(&tag, "", 1),
            "no checkpoint tag",
        ),
    ] {
        let dir = tmp.path().join(name);
        fs::create_dir(&dir).unwrap();
        fs::write(dir.join("results.csv.partial"), &content).unwrap();
        let err = fails(&["run", s(&study), "--out", s(&dir), "--resume"]);
        assert!(err.contains(expected), "{name}: {err}");
        assert!(!dir.join("results.csv").exists());
        assert_eq!(
            fs::read_to_string(dir.join("results.csv.partial")).unwrap(),
            content
        );
    }
    // An empty checkpoint (a run killed before its first row) says so and starts over.
    let empty = tmp.path().join("empty");
    fs::create_dir(&empty).unwrap();
    fs::write(empty.join("results.csv.partial"), "").unwrap();
    let out = ok(&["run", s(&study), "--out", s(&empty), "--resume"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the checkpoint is empty"), "{err}");
    assert_eq!(files(&empty), files(&whole));
}

#[test]
fn pareto_tables_are_the_non_dominated_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path());
    let out = tmp.path().join("out");
    ok(&["run", s(&study), "--out", s(&out)]);
    let (header, rows) = table(&out.join("results.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (file, objectives, speed) in [
        (
            "pareto-two.csv",
            &["rms_acceleration", "rms_tyre_deflection"][..],
            Some("20"),
        ),
        (
            "pareto-three.csv",
            &["rms_acceleration", "rms_tyre_deflection", "rms_stroke"][..],
            None,
        ),
    ] {
        let (h, front) = table(&out.join(file));
        assert_eq!(h, header, "same columns as results.csv");
        // The candidates: active rows (the default), at the selected speed.
        let cands: Vec<&Vec<String>> = rows
            .iter()
            .filter(|r| {
                r[col("control")] == "active" && speed.is_none_or(|v| r[col("road.velocity")] == v)
            })
            .collect();
        let obj = |r: &Vec<String>| -> Vec<f64> {
            objectives
                .iter()
                .map(|o| r[col(o)].parse().unwrap())
                .collect()
        };
        let dominated = |r: &Vec<String>| {
            let p = obj(r);
            cands.iter().any(|q| {
                let q = obj(q);
                q.iter().zip(&p).all(|(a, b)| a <= b) && q.iter().zip(&p).any(|(a, b)| a < b)
            })
        };
        let expected: Vec<&Vec<String>> = cands.iter().copied().filter(|r| !dominated(r)).collect();
        assert!(!expected.is_empty());
        assert_eq!(front.iter().collect::<Vec<_>>(), expected, "{file}");
    }
}

/// The `id`s of `html` (attribute values).
fn ids(html: &str) -> Vec<&str> {
    html.match_indices(" id=\"")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            &rest[..rest.find('"').unwrap()]
        })
        .collect()
}

#[test]
fn report_pages_link_rows_to_markers_and_say_what_the_designs_are() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path());
    let out = tmp.path().join("out");
    ok(&["run", s(&study), "--out", s(&out)]);
    let html = fs::read_to_string(out.join("index.html")).unwrap();
    let ids = ids(&html);

    // Every Pareto table row links to a marker of its figure, which links back.
    let rows: Vec<&str> = ids
        .iter()
        .copied()
        .filter(|i| i.starts_with("row-"))
        .collect();
    assert!(rows.len() >= 4, "{rows:?}");
    for row in &rows {
        let key = row.trim_start_matches("row-");
        assert!(
            html.contains(&format!("<a href=\"#mark-{key}\"")),
            "row {key} links to its marker"
        );
        assert!(
            ids.contains(&format!("mark-{key}").as_str()),
            "marker {key} exists"
        );
        assert!(
            html.contains(&format!("<a href=\"#row-{key}\">\n<g id=\"mark-{key}\">")),
            "marker {key} links back"
        );
    }
    assert_eq!(
        ids.len(),
        ids.iter().collect::<std::collections::BTreeSet<_>>().len(),
        "ids are unique"
    );

    // A marker's tooltip names its design: the swept keys and the objectives, with units.
    let marker = rows[0].replace("row-", "mark-");
    let at = html.find(&format!("<g id=\"{marker}\">")).unwrap();
    let tip = &html[at..at + html[at..].find("</title>").unwrap()];
    for part in [
        "active nonlinear, point ",
        "V = ",
        " m/s",
        "ρ3 = ",
        "ρ2 = ",
        "a_rms = ",
        " m/s²",
        "tyre defl. = ",
        " mm",
    ] {
        assert!(
            tip.contains(part),
            "{part:?} missing from the tooltip {tip}"
        );
    }

    // Tables: units in the headers, one notation per column, constant columns said once.
    for header in [
        "<th>a_rms [m/s²]</th>",
        "<th>tyre defl. [mm]</th>",
        "<th>ρ3 [–]</th>",
    ] {
        assert!(html.contains(header), "{header}");
    }
    assert!(html.contains("All rows listed: active nonlinear, V = 20 m/s."));
    assert!(
        !html.contains("e1<") && !html.contains("0000e"),
        "no 1.0000e1 cells"
    );

    // One face everywhere: DejaVu Sans embedded once (regular and bold) with its licence,
    // named by the SVGs; each figure's files linked; no title inside the page's figures.
    assert_eq!(html.matches("@font-face").count(), 2);
    assert!(html.contains("Bitstream Vera Fonts Copyright"));
    assert!(html.contains("font-family=\"DejaVu Sans, sans-serif\""));
    for file in [
        "two.svg",
        "two.png",
        "two.data.csv",
        "pareto-two.csv",
        "parallel.data.csv",
    ] {
        assert!(html.contains(&format!("href=\"{file}\"")), "{file} linked");
        assert!(out.join(file).is_file(), "{file} written");
    }

    // The standalone SVG keeps its title and tooltips but has no page to link to.
    let svg = fs::read_to_string(out.join("two.svg")).unwrap();
    assert!(svg.contains("<title>active nonlinear, point "));
    assert!(!svg.contains("href="));

    // Parallel coordinates: rho2 and rho3 are swept over decades, so their axes are
    // logarithmic (decade ticks, no "log₁₀" of the values).
    let parallel = fs::read_to_string(out.join("parallel.svg")).unwrap();
    assert!(!parallel.contains("log₁₀"));
    assert!(parallel.contains(">10⁴</text>") || parallel.contains(">10000</text>"));
    assert!(html.contains("Logarithmic axes for the keys swept over decades: ρ2 [–], ρ3 [–]"));

    // The data a figure draws, in SI: the front's designs with their results.csv values.
    let (header, results) = table(&out.join("results.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let data = fs::read_to_string(out.join("three.data.csv")).unwrap();
    let mut lines = data.lines();
    assert_eq!(
        lines.next().unwrap(),
        "point,control,model,road.velocity,weights.rho3,weights.rho2,rms_acceleration,\
         rms_tyre_deflection,rms_stroke,drawn as"
    );
    for line in lines.filter(|l| l.ends_with(",design")) {
        let cells: Vec<&str> = line.split(',').collect();
        let row = results
            .iter()
            .find(|r| r[0] == cells[0] && r[col("control")] == cells[1])
            .unwrap();
        assert_eq!(cells[8], row[col("rms_stroke")], "SI, as in results.csv");
    }
}

#[test]
fn a_curve_that_lacks_points_shows_where_and_why() {
    // eta far above gamma: no stationary response at the largest eta (docs/model.md
    // section 2), so the passive curve stops there.
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("gap.toml");
    fs::write(
        &path,
        "name = \"gap\"\ncases = [\"passive nonlinear\"]\n[base.hysteresis]\ngamma = 100.0\n\
         [sweep]\nmode = \"grid\"\n[[sweep.axis]]\nkey = \"hysteresis.eta\"\n\
         values = [0.5, 10.0, 100.0, 1000.0, 10000.0]\n\
         [[figure]]\nkind = \"line\"\nname = \"l\"\nx = \"hysteresis.eta\"\n\
         y = \"rms_tyre_deflection\"\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&["run", s(&path), "--out", s(&out)]);
    let (header, rows) = table(&out.join("results.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let lacking = rows.iter().filter(|r| r[col("converged")] == "0").count();
    assert!(lacking >= 1, "the study has a point without a result");
    let svg = fs::read_to_string(out.join("l.svg")).unwrap();
    // A cross on the x axis per lacking point, with why, and a legend entry; the axis is
    // logarithmic (eta is swept over decades), in mm.
    assert_eq!(
        svg.matches("no result at Bouc-Wen η").count(),
        lacking,
        "{svg}"
    );
    assert!(svg.contains("no result there (failed or not converged)"));
    assert!(svg.contains("RMS tyre deflection [mm]"));
    let html = fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("left out (results.csv has"));
    assert!(html.contains("a × on the x axis marks where a curve lacks a point"));
    let data = fs::read_to_string(out.join("l.data.csv")).unwrap();
    assert_eq!(
        data.lines().filter(|l| !l.ends_with(',')).count() - 1,
        lacking,
        "the data say why too: {data}"
    );
}

#[test]
fn check_prints_the_plan_and_runs_nothing() {
    let out = ok(&["check", "studies/narayanan1998.toml"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("36 points") && text.contains("evaluations  144"),
        "{text}"
    );
    assert!(text.contains("road.velocity"));
}

#[test]
fn bad_study_files_name_file_line_and_column_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    for (body, at, needle) in [
        (
            "name = \"b\"\n[base.vehicle]\nsprung_mas = 1\n",
            ":3:1:",
            "sprung_mas",
        ),
        (
            "name = \"b\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 40\nto = 5\nsteps = 2\n",
            ":4:8:",
            "lower bound",
        ),
        (
            "name = \"b\"\n[base.hysteresis]\nalpha = 1.5\n",
            ":3:9:",
            "hysteresis.alpha",
        ),
        (
            "name = \"b\"\n[[figure]]\nkind = \"line\"\nx = \"road.velocity\"\ny = \"J\"\n",
            ":4:5:",
            "swept key",
        ),
    ] {
        let path = tmp.path().join("bad.toml");
        fs::write(&path, body).unwrap();
        let err = fails(&["check", s(&path)]);
        assert!(
            err.contains(&format!("{}{at}", s(&path))) && err.contains(needle),
            "{err}"
        );
        let out = tmp.path().join("out");
        let err = fails(&["run", s(&path), "--out", s(&out)]);
        assert!(err.contains(needle), "{err}");
        assert!(!out.exists(), "nothing is written for a bad study");
    }
    let err = fails(&["check", s(&tmp.path().join("missing.toml"))]);
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn eval_takes_its_base_from_a_study_file() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("m.toml");
    fs::write(
        &path,
        "name = \"m\"\n[base.vehicle]\nsprung_mass = 1200\n[base.road]\nvelocity = 15\n",
    )
    .unwrap();
    let v: serde_json::Value =
        serde_json::from_slice(&ok(&["eval", "--json", "--study", s(&path)]).stdout).unwrap();
    let w: serde_json::Value = serde_json::from_slice(
        &ok(&[
            "eval",
            "--json",
            "--set",
            "vehicle.sprung_mass=1200",
            "--velocity",
            "15",
        ])
        .stdout,
    )
    .unwrap();
    assert_eq!(v, w);
}

#[test]
fn the_committed_paper_report_is_current() {
    // reports/narayanan1998/ is what the README's command writes. Its results must match a
    // fresh run well inside what the report shows: the iteration stops at a relative change
    // of 1e-10, so a different (equally valid) rounding path, e.g. another C library's
    // exp/ln, moves results by about 1e-9 relative. It must hold the same files.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("n98");
    ok(&["run", "studies/narayanan1998.toml", "--out", s(&out)]);
    let committed = Path::new("reports/narayanan1998");
    let names = |d: &Path| files(d).into_keys().collect::<Vec<_>>();
    assert_eq!(
        names(committed),
        names(&out),
        "regenerate with the README's command"
    );
    assert_eq!(
        fs::read(committed.join("study.toml")).unwrap(),
        fs::read("studies/narayanan1998.toml").unwrap(),
        "the study changed since the report was generated"
    );
    let (h1, r1) = table(&committed.join("results.csv"));
    let (h2, r2) = table(&out.join("results.csv"));
    assert_eq!(h1, h2);
    assert_eq!(r1.len(), r2.len());
    for (a, b) in r1.iter().zip(&r2) {
        for ((x, y), name) in a.iter().zip(b).zip(&h1) {
            match (x.parse::<f64>(), y.parse::<f64>()) {
                // The size of the last step and the iteration count are diagnostics of
                // rounding-level differences, not results.
                _ if name == "last_change" || name == "iterations" => {}
                (Ok(x), Ok(y)) => {
                    assert!(
                        (x - y).abs() <= 1e-7 * x.abs().max(y.abs()) + 1e-15,
                        "{name}: {x} vs {y}"
                    )
                }
                _ => assert_eq!(x, y, "{name}"),
            }
        }
    }
}

#[test]
fn resume_of_a_finished_run_evaluates_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path());
    let out = tmp.path().join("out");
    ok(&["run", s(&study), "--out", s(&out)]);
    let before = files(&out);
    let again = ok(&["run", s(&study), "--out", s(&out), "--resume"]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("30 of 30 points already evaluated"), "{err}");
    assert_eq!(files(&out), before);
    // An edited results.csv of a finished run is not trusted: everything is evaluated
    // again and the outputs are those of the study.
    let table = out.join("results.csv");
    let text = fs::read_to_string(&table).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let edited = text.replacen(lines[3], &lines[3].replacen(',', ",0", 2), 1);
    fs::write(&table, edited).unwrap();
    let again = ok(&["run", s(&study), "--out", s(&out), "--resume"]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("does not match its manifest"), "{err}");
    assert_eq!(files(&out), before);
    // A shard directory resumes only from its own shard: another shard is refused.
    let study = blocks_study(tmp.path());
    let shard = tmp.path().join("shard");
    ok(&["run", s(&study), "--shard", "1/2", "--out", s(&shard)]);
    let again = ridelab(
        &[
            "run",
            s(&study),
            "--shard",
            "2/2",
            "--out",
            s(&shard),
            "--resume",
        ],
        None,
    );
    assert_eq!(again.status.code(), Some(1));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("another run") && err.contains("shard 1/2"),
        "{err}"
    );
    assert!(err.contains("--force"), "{err}");
    let before = files(&shard);
    // With --force, shard 1's files give way to shard 2's.
    let forced = ok(&[
        "run",
        s(&study),
        "--shard",
        "2/2",
        "--out",
        s(&shard),
        "--resume",
        "--force",
    ]);
    let err = String::from_utf8_lossy(&forced.stderr);
    assert!(err.contains("starting from the first point"), "{err}");
    assert_ne!(files(&shard), before);
    let manifest = fs::read_to_string(shard.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"index\": 2"), "{manifest}");
}

#[test]
fn tampered_or_impossible_shards_are_refused_without_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let study = blocks_study(tmp.path());
    let dirs = two_shards(tmp.path(), &study);
    let out = s(&tmp.path().join("m")).to_string();
    // An edited result.
    let results = dirs[0].join("results.csv");
    let original = fs::read_to_string(&results).unwrap();
    let line = original.lines().nth(1).unwrap().to_string();
    let mut cells: Vec<&str> = line.split(',').collect();
    cells[7] = "0.001";
    fs::write(&results, original.replace(&line, &cells.join(","))).unwrap();
    let err = fails(&["merge", s(&dirs[0]), s(&dirs[1]), "--out", &out]);
    assert!(err.contains("results_sha256"), "{err}");
    fs::write(&results, &original).unwrap();
    // Impossible shard numbers in a manifest.
    let manifest = dirs[0].join("manifest.json");
    let m = fs::read_to_string(&manifest).unwrap();
    for (from, to) in [
        ("\"index\": 1", "\"index\": 5"),
        ("\"count\": 2", "\"count\": 0"),
        ("\"count\": 2", "\"count\": 1000000000000"),
    ] {
        fs::write(&manifest, m.replace(from, to)).unwrap();
        let err = fails(&["merge", s(&dirs[0]), s(&dirs[1]), "--out", &out]);
        assert!(
            err.contains(
                "is not a shard of a study of 130 points (4 block(s) of `[sweep] block` = 40 points)"
            ),
            "{err}"
        );
    }
    fs::write(&manifest, m.replace(env!("CARGO_PKG_VERSION"), "9.9.9")).unwrap();
    let err = fails(&["merge", s(&dirs[0]), s(&dirs[1]), "--out", &out]);
    assert!(err.contains("9.9.9"), "{err}");
    fs::write(&manifest, &m).unwrap();
    ok(&["merge", s(&dirs[0]), s(&dirs[1]), "--out", &out]);
    // More shards than blocks: a shard would have no work.
    let err = fails(&["run", s(&study), "--shard", "1/5", "--out", &out]);
    assert!(
        err.contains("4 block(s) (130 points in blocks of `[sweep] block` = 40)"),
        "{err}"
    );
    let four = tmp.path().join("four");
    ok(&["run", s(&study), "--shard", "4/4", "--out", s(&four)]);
}

#[test]
fn a_closed_output_pipe_is_not_a_panic() {
    use std::process::Stdio;
    for args in [
        &["check", "studies/narayanan1998.toml"][..],
        &["eval", "--json"][..],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ridelab"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let status = child.wait().unwrap();
        assert_ne!(status.code(), Some(101), "{args:?} panicked");
    }
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path());
    let out = tmp.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ridelab"))
        .args(["run", s(&study), "--out", s(&out)])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take());
    assert!(child.wait().unwrap().success());
    assert!(out.join("index.html").exists() && !out.join("results.csv.partial").exists());
}

#[test]
fn zipped_line_figures_are_one_curve_per_case() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("zip.toml");
    fs::write(
        &path,
        "name = \"zip\"\ncases = [\"passive linear\"]\n[sweep]\nmode = \"zip\"\n\
         [[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [10, 20, 30]\n\
         [[sweep.axis]]\nkey = \"vehicle.damping\"\nvalues = [1000, 1500, 2000]\n\
         [[figure]]\nkind = \"line\"\nname = \"l\"\nx = \"road.velocity\"\ny = \"J\"\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&["run", s(&path), "--out", s(&out)]);
    let svg = fs::read_to_string(out.join("l.svg")).unwrap();
    assert!(!svg.contains("c = 1500"), "one curve, not one per point");
    // On a grid, the same axes do make one curve per damping value.
    let grid = tmp.path().join("grid.toml");
    let text = fs::read_to_string(&path).unwrap();
    fs::write(&grid, text.replace("\"zip\"", "\"grid\"")).unwrap();
    let out = tmp.path().join("grid");
    ok(&["run", s(&grid), "--out", s(&out)]);
    let svg = fs::read_to_string(out.join("l.svg")).unwrap();
    // Named with the key's symbol and unit.
    assert!(
        svg.contains("c = 1500 N s/m"),
        "a curve per other swept value"
    );
}

#[test]
fn an_edited_study_replaces_its_own_earlier_outputs_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path());
    let dir = tmp.path().join("out");
    ok(&["run", s(&study), "--out", s(&dir)]);
    // The same study, edited: one figure fewer and another title.
    let text = fs::read_to_string(&study).unwrap();
    let cut = text.rfind("[[figure]]").unwrap();
    let edited = text[..cut].replacen("name = \"small\"", "name = \"small\"\ntitle = \"v2\"", 1);
    fs::write(&study, &edited).unwrap();
    let out = ok(&["run", s(&study), "--out", s(&dir)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("replacing the outputs of an earlier version of study `small`"),
        "{err}"
    );
    // Exactly what a fresh run of the edited study writes: nothing of the old one is left.
    let fresh = tmp.path().join("fresh");
    ok(&["run", s(&study), "--out", s(&fresh)]);
    assert_eq!(files(&dir), files(&fresh));
}

#[test]
fn another_studys_directory_is_refused_unless_forced_and_then_replaced_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let a = small_study(tmp.path());
    let dir = tmp.path().join("out");
    ok(&["run", s(&a), "--out", s(&dir)]);
    let before = files(&dir);
    assert!(before.contains_key("pareto-two.csv"));
    // Study B: the same sweep, no figures.
    let b = tmp.path().join("b.toml");
    let text = fs::read_to_string(&a).unwrap();
    let cut = text.find("[[figure]]").unwrap();
    fs::write(&b, text[..cut].replace("name = \"small\"", "name = \"b\"")).unwrap();
    let err = fails(&["run", s(&b), "--out", s(&dir)]);
    assert!(
        err.contains("holds the outputs of another run (study `small`"),
        "{err}"
    );
    assert!(err.contains("--force"), "{err}");
    assert_eq!(files(&dir), before, "nothing written");
    // Forced: nothing of A is left (its figures and Pareto tables are gone).
    ok(&["run", s(&b), "--out", s(&dir), "--force"]);
    let after = files(&dir);
    let names: Vec<&str> = after.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        ["index.html", "manifest.json", "results.csv", "study.toml"]
    );
    // A directory with results but no manifest is no run's: refused as well.
    let stray = tmp.path().join("stray");
    fs::create_dir(&stray).unwrap();
    fs::write(stray.join("results.csv"), "mine\n").unwrap();
    let err = fails(&["run", s(&a), "--out", s(&stray)]);
    assert!(err.contains("no manifest.json"), "{err}");
    assert_eq!(
        fs::read_to_string(stray.join("results.csv")).unwrap(),
        "mine\n"
    );
}

#[test]
fn merge_never_writes_into_a_shard_and_leftovers_of_a_kill_are_removed() {
    let tmp = tempfile::tempdir().unwrap();
    let study = blocks_study(tmp.path());
    let dirs = two_shards(tmp.path(), &study);
    let before = files(&dirs[0]);
    let err = fails(&["merge", s(&dirs[0]), s(&dirs[1]), "--out", s(&dirs[0])]);
    assert!(err.contains("is one of the shard directories"), "{err}");
    assert_eq!(files(&dirs[0]), before);
    // A merge into a finished shard's directory given by another path is refused too.
    let other = tmp.path().join("elsewhere");
    fs::create_dir(&other).unwrap();
    let via = other.join("..").join("s2");
    let err = fails(&["merge", s(&dirs[0]), s(&dirs[1]), "--out", s(&via)]);
    assert!(err.contains("is one of the shard directories"), "{err}");

    // Temporary files of a writer killed mid-rename are removed by the next run.
    let out = tmp.path().join("whole");
    fs::create_dir(&out).unwrap();
    for name in [".index.html.tmp4242", ".results.csv.partial.tmp7"] {
        fs::write(out.join(name), "half").unwrap();
    }
    fs::write(out.join(".keep.tmpx"), "not ours").unwrap();
    ok(&["run", s(&study), "--out", s(&out)]);
    assert!(!out.join(".index.html.tmp4242").exists());
    assert!(!out.join(".results.csv.partial.tmp7").exists());
    assert!(out.join(".keep.tmpx").exists());
}
