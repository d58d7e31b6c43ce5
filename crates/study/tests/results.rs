//! Result rows: evaluation order and thread count do not matter, blocks of warm-started
//! points agree with cold starts, the CSV reads back bit for bit, and the columns are those
//! of `ridelab eval --json`.

use proptest::prelude::*;
use rayon::prelude::*;
use ridelab_model::{evaluate, Settings};
use ridelab_study::{
    evaluate_block, evaluate_point, evaluate_points, header, parse, read_rows, write_rows,
    write_table, Case, Row, StudyError, DEFAULT_BLOCK, METRICS,
};

const STUDY: &str = r#"
name = "t"
cases = ["passive nonlinear", "active nonlinear", "active linear"]
[[sweep.axis]]
key = "road.velocity"
values = [5, 20, 33.3]
[[sweep.axis]]
key = "weights.rho3"
from = 1e3
to = 1e5
steps = 3
scale = "log"
"#;

fn rows_bits(rows: &[Row]) -> Vec<Vec<u64>> {
    rows.iter()
        .map(|r| {
            r.swept
                .iter()
                .chain(r.metrics.iter().map(|m| m.as_ref().unwrap_or(&-1.0)))
                .map(|v| v.to_bits())
                .collect()
        })
        .collect()
}

#[test]
fn metric_columns_are_the_named_values_of_an_evaluation() {
    let e = evaluate(
        &Default::default(),
        ridelab_model::Control::Active,
        ridelab_model::ModelKind::Nonlinear,
        &Settings::default(),
    )
    .unwrap();
    let names: Vec<&str> = e.named_values().iter().map(|(n, _)| *n).collect();
    assert_eq!(&METRICS[..names.len()], names.as_slice());
    assert_eq!(
        &METRICS[names.len()..],
        &["iterations", "converged", "last_change"]
    );
}

#[test]
fn rows_match_direct_evaluation() {
    let study = parse("t.toml", STUDY).unwrap();
    let plan = study.plan();
    let rows = evaluate_point(&study, &plan, 4);
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0].swept[0], 20.0);
    assert!((rows[0].swept[1] - 1e4).abs() < 1e-8);
    let mut p = study.base;
    p.road.velocity = 20.0;
    p.weights.rho3 = rows[0].swept[1];
    for (row, case) in rows.iter().zip(&study.cases) {
        assert_eq!(row.case, *case);
        let e = evaluate(&p, case.control, case.model, &study.settings).unwrap();
        assert!(row.converged() && row.error.is_none());
        let keys = study.swept_keys();
        let get = |name: &str| row.get(&keys, name);
        assert_eq!(get("road.velocity"), Some(20.0));
        assert_eq!(get("rms_acceleration"), Some(e.metrics.rms_acceleration()));
        assert_eq!(get("J"), Some(e.metrics.j));
        assert_eq!(get("iterations"), Some(e.report.iterations as f64));
        let linear = case.model == ridelab_model::ModelKind::Linear;
        assert_eq!(
            get("c_h").is_none(),
            linear,
            "c_h exists for the non-linear model only"
        );
    }
}

#[test]
fn thread_count_and_order_do_not_change_the_rows() {
    let study = parse("t.toml", STUDY).unwrap();
    let plan = study.plan();
    let all: Vec<usize> = (0..plan.len()).collect();
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let one = pool(1).install(|| evaluate_points(&study, &plan, &all));
    let two = pool(2).install(|| evaluate_points(&study, &plan, &all));
    // The points asked for in reverse order, and one by one: each still continues from the
    // points before it in its block.
    let mut reversed = evaluate_points(
        &study,
        &plan,
        &all.iter().rev().copied().collect::<Vec<_>>(),
    );
    reversed.sort_by_key(|r| (r.point, study.cases.iter().position(|c| *c == r.case)));
    let single: Vec<Row> = all
        .iter()
        .flat_map(|&i| evaluate_points(&study, &plan, &[i]))
        .collect();
    assert_eq!(rows_bits(&one), rows_bits(&two));
    assert_eq!(rows_bits(&one), rows_bits(&reversed));
    assert_eq!(rows_bits(&one), rows_bits(&single));
    assert_eq!(
        rows_bits(&one),
        rows_bits(&evaluate_block(&study, &plan, 0))
    );
    assert_eq!(write_table(&study, &one), write_table(&study, &two));
    // A block's first point is the cold evaluation.
    assert_eq!(
        rows_bits(&one[..study.cases.len()]),
        rows_bits(&evaluate_point(&study, &plan, 0))
    );
}

#[test]
fn blocks_of_one_point_are_the_cold_evaluation_bit_for_bit() {
    // `[sweep] block = 1`: no warm start anywhere, every row's metrics the bits of
    // `evaluate` at its point (and its iterations, convergence and last change), whatever
    // the threads; with the default blocks the same plan continues (fewer passes).
    let cold_study = parse(
        "t.toml",
        &STUDY.replacen("[[sweep.axis]]", "[sweep]\nblock = 1\n[[sweep.axis]]", 1),
    )
    .unwrap();
    let warm_study = parse("t.toml", STUDY).unwrap();
    let plan = cold_study.plan();
    assert_eq!((plan.block_size(), plan.blocks()), (1, plan.len()));
    assert_eq!(warm_study.plan().blocks(), 1);
    let all: Vec<usize> = (0..plan.len()).collect();
    let rows = evaluate_points(&cold_study, &plan, &all);
    assert_eq!(rows.len(), plan.len() * cold_study.cases.len());
    for row in &rows {
        let p = row
            .case
            .params(&plan.params(&cold_study.base, &cold_study.sweep.axes, row.point));
        let e = evaluate(&p, row.case.control, row.case.model, &cold_study.settings).unwrap();
        let mut expected: Vec<Option<f64>> = e.named_values().iter().map(|v| v.1).collect();
        expected.push(Some(e.report.iterations as f64));
        expected.push(Some(if e.report.converged() { 1.0 } else { 0.0 }));
        let change = e.report.last_change();
        expected.push(change.is_finite().then_some(change));
        let bits = |v: &[Option<f64>]| v.iter().map(|x| x.map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(
            bits(&row.metrics),
            bits(&expected),
            "point {} {}",
            row.point,
            row.case.name()
        );
    }
    for b in 0..plan.blocks() {
        assert_eq!(
            rows_bits(&evaluate_block(&cold_study, &plan, b)),
            rows_bits(&evaluate_point(&cold_study, &plan, b))
        );
    }
    let warm = evaluate_points(&warm_study, &warm_study.plan(), &all);
    let passes = |rows: &[Row]| rows.iter().map(|r| r.metrics[16].unwrap()).sum::<f64>();
    assert!(
        passes(&warm) < passes(&rows),
        "continuation saves passes in one block"
    );
}

/// The largest relative difference between a row's metrics and a cold evaluation's: over
/// the metric `only`, or without it over every named value but lift_off_probability
/// (infinite where one of the two has a value and the other not).
fn worst_difference(row: &Row, e: &ridelab_model::Evaluation, only: Option<&str>) -> f64 {
    let mut worst: f64 = 0.0;
    for ((name, cold), warm) in e.named_values().iter().zip(&row.metrics) {
        if only.is_some_and(|o| o != *name) || (only.is_none() && *name == "lift_off_probability") {
            continue;
        }
        match (cold, warm) {
            (Some(x), Some(y)) if x != y => {
                worst = worst.max((x - y).abs() / x.abs().max(y.abs()));
            }
            (Some(_), Some(_)) | (None, None) => {}
            _ => return f64::INFINITY,
        }
    }
    worst
}

#[test]
fn blocks_agree_with_cold_starts_at_every_point_of_the_shipped_studies() {
    // Warm starts along each block against a cold evaluation of every point, to 1e-9 relative
    // (the iteration stops at a relative change of 1e-10). lift_off_probability is a
    // Gaussian tail probability, whose relative error is its argument's times the square of
    // that argument (large where the probability is tiny): it is held to 1e-6. Monte Carlo
    // is left out: it simulates whatever the evaluation gives. Throughput's first 1000
    // points, the others whole.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies");
    let mut chained = 0;
    for (name, limit) in [
        ("throughput", 25 * DEFAULT_BLOCK),
        ("weights-pareto", usize::MAX),
        ("iso-comfort", usize::MAX),
        ("hysteresis", usize::MAX),
        ("narayanan1998", usize::MAX),
        ("frontier", usize::MAX),
        ("linearization-accuracy", usize::MAX),
    ] {
        let path = dir.join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut study = parse(&path.display().to_string(), &text).unwrap();
        study.monte_carlo = None;
        let plan = study.plan();
        let blocks: Vec<usize> =
            (0..plan.blocks().min(limit.div_ceil(plan.block_size()))).collect();
        // Of the throughput block's rows from the fifth on (rho3 32% apart, predicted from
        // four rows or more), how many first points took fewer passes than cold.
        let firsts = std::sync::atomic::AtomicUsize::new(0);
        let (warm, cold, seen) = blocks
            .par_iter()
            .map(|&b| {
                let (mut warm, mut cold) = (0, 0);
                for row in evaluate_block(&study, &plan, b) {
                    let p =
                        row.case
                            .params(&plan.params(&study.base, &study.sweep.axes, row.point));
                    let c = evaluate(&p, row.case.control, row.case.model, &study.settings);
                    let what = format!("{name}: point {} {}", row.point, row.case.name());
                    let Ok(c) = c else {
                        assert!(row.error.is_some(), "{what}: the cold start fails");
                        continue;
                    };
                    assert_eq!(row.converged(), c.report.converged(), "{what}");
                    let worst = worst_difference(&row, &c, None);
                    assert!(worst <= 1e-9, "{what}: {worst:e}");
                    let tail = worst_difference(&row, &c, Some("lift_off_probability"));
                    assert!(tail <= 1e-6, "{what}: lift_off_probability {tail:e}");
                    let passes = row.metrics[16].unwrap() as usize;
                    if name == "throughput" && row.point % 40 == 0 && row.point >= 4 * 40 {
                        let faster = usize::from(passes < c.report.iterations);
                        firsts.fetch_add(faster, std::sync::atomic::Ordering::Relaxed);
                    }
                    warm += passes;
                    cold += c.report.iterations;
                }
                (warm, cold, 1)
            })
            .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        assert_eq!(seen, blocks.len());
        assert!(warm <= cold, "{name}: {warm} passes warm, {cold} cold");
        if name == "throughput" {
            // Continuation along rho2 saves about a fifth of the passes.
            assert!(
                5 * warm < 4 * cold + cold / 10,
                "{warm} passes warm, {cold} cold"
            );
            let firsts = firsts.into_inner();
            assert_eq!(firsts, 21, "{firsts} of 21 rows' first points");
        }
        chained += usize::from(warm < cold);
    }
    assert!(chained >= 3, "continuation ran on {chained} studies");
}

#[test]
fn csv_reads_back_bit_for_bit() {
    let study = parse("t.toml", STUDY).unwrap();
    let plan = study.plan();
    let all: Vec<usize> = (0..plan.len()).collect();
    let rows = evaluate_points(&study, &plan, &all);
    let table = write_table(&study, &rows);
    let back = read_rows(&study, &plan, "r.csv", &table, true, false).unwrap();
    assert_eq!(back, rows);
    let text = String::from_utf8(table).unwrap();
    let first = text.lines().next().unwrap();
    assert_eq!(first, header(&study).join(","));
    assert!(first.starts_with("point,road.velocity,weights.rho3,control,model,velocity,"));
    assert!(first.ends_with(",iterations,converged,last_change,error"));
}

#[test]
fn a_line_cut_short_is_dropped_only_when_lenient() {
    let study = parse("t.toml", STUDY).unwrap();
    let plan = study.plan();
    let rows = evaluate_points(&study, &plan, &[0, 1]);
    let mut bytes = write_rows(&rows);
    bytes.truncate(bytes.len() - 20);
    let back = read_rows(&study, &plan, "p.csv", &bytes, false, true).unwrap();
    assert_eq!(back, rows[..rows.len() - 1].to_vec());
    assert!(matches!(
        read_rows(&study, &plan, "p.csv", &bytes, false, false),
        Err(StudyError::Results { .. })
    ));
}

#[test]
fn foreign_tables_are_refused() {
    let study = parse("t.toml", STUDY).unwrap();
    let other = parse("o.toml", &STUDY.replace("33.3", "34")).unwrap();
    let plan = study.plan();
    let rows = evaluate_points(&study, &plan, &[6]);
    assert_eq!(rows[0].swept[0], 33.3);
    let table = write_table(&study, &rows);
    // Same columns, other swept values.
    let err = read_rows(&other, &other.plan(), "r.csv", &table, true, false).unwrap_err();
    assert!(err.to_string().contains("differ from the plan"), "{err}");
    let fewer = parse(
        "f.toml",
        &STUDY.replace(
            "[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [5, 20, 33.3]\n",
            "",
        ),
    )
    .unwrap();
    let err = read_rows(&fewer, &fewer.plan(), "r.csv", &table, true, false).unwrap_err();
    assert!(err.to_string().contains("columns"), "{err}");
}

#[test]
fn failed_evaluations_are_rows_with_an_error() {
    // The row format of a failure (no metrics, converged 0, an error text with a comma
    // and quotes), constructed: the shipped parameter ranges give no failing point to use.
    let study = parse("t.toml", STUDY).unwrap();
    let plan = study.plan();
    let mut row = evaluate_point(&study, &plan, 0).remove(0);
    row.metrics = [None; METRICS.len()];
    row.metrics[17] = Some(0.0);
    row.error = Some("solver: no stabilizing solution, \"quoted\"".into());
    let bytes = write_rows(std::slice::from_ref(&row));
    let back = read_rows(&study, &plan, "r.csv", &bytes, false, false).unwrap();
    assert_eq!(back, vec![row]);
    assert!(!back[0].converged());
}

proptest! {
    #[test]
    fn numbers_round_trip(x in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO) {
        let s = ridelab_study::format_number(x);
        prop_assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits());
    }
}

#[test]
fn case_names_round_trip() {
    for c in Case::ALL {
        assert_eq!(Case::parse(&c.name()), Some(c));
    }
    assert_eq!(Case::parse("active nonlinear extra"), None);
}
