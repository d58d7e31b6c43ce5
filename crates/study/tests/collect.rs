//! The streaming pieces of a run: lazy plans of sampled sweeps against the eager
//! expansion they replace, the Collector's independence of the order rows arrive in, its
//! incremental Pareto fronts against the definition, and the checkpoint format.

use proptest::prelude::*;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use ridelab_study::{
    checkpoint, pareto, parse, write_rows, Case, Collector, Drawn, Row, Shard, ShardSetError,
    DEFAULT_BLOCK, METRICS,
};

/// The eager expansion of a sampled sweep as ridelab 0.1.0 computed it before plans were
/// lazy: one ChaCha8 stream, sequentially (random: point by point, axis by axis; Latin
/// hypercube: per axis a Fisher-Yates shuffle of the strata, then one position per point).
fn eager(latin: bool, n: usize, bounds: &[(f64, f64, bool)], seed: u64) -> Vec<Vec<f64>> {
    let unit = |rng: &mut ChaCha8Rng| (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    let at = |(from, to, log): (f64, f64, bool), u: f64| {
        let v = if log {
            10f64.powf(from.log10() + u * (to.log10() - from.log10()))
        } else {
            from + u * (to - from)
        };
        v.clamp(from, to)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![vec![0.0; bounds.len()]; n];
    if !latin {
        for row in &mut out {
            for (slot, &b) in row.iter_mut().zip(bounds) {
                *slot = at(b, unit(&mut rng));
            }
        }
        return out;
    }
    for (j, &b) in bounds.iter().enumerate() {
        let mut strata: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let k = (rng.next_u64() % (i as u64 + 1)) as usize;
            strata.swap(i, k);
        }
        for (i, &s) in strata.iter().enumerate() {
            let u = (s as f64 + unit(&mut rng)) / n as f64;
            out[i][j] = at(b, u.min(1.0));
        }
    }
    out
}

fn sampled_study(mode: &str, samples: usize, seed: u64) -> String {
    format!(
        r#"
name = "s"
seed = {seed}
cases = ["passive linear"]
[sweep]
mode = "{mode}"
samples = {samples}
[[sweep.axis]]
key = "road.velocity"
from = 5.0
to = 40.0
[[sweep.axis]]
key = "weights.rho3"
from = 1e2
to = 1e6
scale = "log"
[[sweep.axis]]
key = "vehicle.damping"
from = 500.0
to = 3000.0
"#
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn lazy_sampled_plans_equal_the_eager_expansion(
        latin in any::<bool>(),
        samples in 1usize..300,
        seed in 0..i64::MAX as u64,
    ) {
        let mode = if latin { "latin-hypercube" } else { "random" };
        let study = parse("s.toml", &sampled_study(mode, samples, seed)).unwrap();
        let plan = study.plan();
        let bounds = [(5.0, 40.0, false), (1e2, 1e6, true), (500.0, 3000.0, false)];
        let expected = eager(latin, samples, &bounds, seed);
        prop_assert_eq!(plan.len(), samples);
        for (i, e) in expected.iter().enumerate() {
            let got: Vec<u64> = plan.point(i).iter().map(|v| v.to_bits()).collect();
            let want: Vec<u64> = e.iter().map(|v| v.to_bits()).collect();
            prop_assert_eq!(got, want, "point {}", i);
        }
    }
}

const FIGURES: &str = r#"
name = "c"
cases = ["passive nonlinear", "active nonlinear"]
[[sweep.axis]]
key = "road.velocity"
from = 5.0
to = 40.0
steps = 50
[[sweep.axis]]
key = "weights.rho3"
from = 1e2
to = 1e6
steps = 121
scale = "log"
[[figure]]
kind = "pareto"
name = "two"
objectives = ["rms_acceleration", "rms_tyre_deflection"]
[[figure]]
kind = "pareto"
name = "three"
objectives = ["rms_acceleration", "rms_tyre_deflection", "rms_stroke"]
[[figure]]
kind = "line"
name = "line"
x = "road.velocity"
y = "rms_acceleration"
where = { "weights.rho3" = 1e4 }
[[figure]]
kind = "parallel"
name = "par"
columns = ["road.velocity", "weights.rho3", "rms_acceleration"]
colour = "J"
"#;

/// Rows without evaluating: metrics drawn from a seeded stream, on a coarse lattice so that
/// ties and duplicates occur; about one in ten did not converge.
fn fake_rows(study: &ridelab_study::Study, seed: u64) -> Vec<Row> {
    let plan = study.plan();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut rows = Vec::new();
    for p in 0..plan.len() {
        for &case in &study.cases {
            let mut metrics = [None; METRICS.len()];
            for slot in metrics.iter_mut().take(16) {
                *slot = Some((rng.next_u64() % 50) as f64 / 10.0);
            }
            let converged = rng.next_u64() % 10 != 0;
            metrics[16] = Some(5.0);
            metrics[17] = Some(if converged { 1.0 } else { 0.0 });
            metrics[18] = Some(1e-12);
            rows.push(Row {
                point: p,
                case,
                swept: plan.point(p),
                metrics,
                error: None,
                mc: Vec::new(),
                mc_error: None,
            });
        }
    }
    rows
}

#[test]
fn the_collector_does_not_depend_on_the_order_of_rows() {
    let study = parse("c.toml", FIGURES).unwrap();
    let plan = study.plan();
    let rows = fake_rows(&study, 1);
    assert!(
        rows.len() > 10_000,
        "enough rows to batch the Pareto fronts"
    );
    let collect = |order: &[usize]| {
        let mut c = Collector::new(&study, &plan);
        for &i in order {
            c.push(&rows[i]);
        }
        c.finish().unwrap()
    };
    let forward: Vec<usize> = (0..rows.len()).collect();
    let mut shuffled = forward.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for i in (1..shuffled.len()).rev() {
        shuffled.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    let reversed: Vec<usize> = forward.iter().rev().copied().collect();
    let a = collect(&forward);
    assert_eq!(a, collect(&shuffled));
    assert_eq!(a, collect(&reversed));
    // Counts.
    let total = a.total();
    assert_eq!(total.evaluations, rows.len());
    assert_eq!(
        total.converged,
        rows.iter().filter(|r| r.converged()).count()
    );
}

#[test]
fn incremental_fronts_are_the_fronts_of_all_rows() {
    let study = parse("c.toml", FIGURES).unwrap();
    let plan = study.plan();
    let rows = fake_rows(&study, 2);
    let mut c = Collector::new(&study, &plan);
    for r in &rows {
        c.push(r);
    }
    let collected = c.finish().unwrap();
    let active = Case::parse("active nonlinear").unwrap();
    let chosen: Vec<&Row> = rows
        .iter()
        .filter(|r| r.case == active && r.converged())
        .collect();
    let keys = study.swept_keys();
    for (fig, objectives) in [
        (0, &["rms_acceleration", "rms_tyre_deflection"][..]),
        (
            1,
            &["rms_acceleration", "rms_tyre_deflection", "rms_stroke"][..],
        ),
    ] {
        let v = |r: &Row, k: usize| r.get(&keys, objectives[k]).unwrap();
        let expected: Vec<usize> = if objectives.len() == 2 {
            let pts: Vec<[f64; 2]> = chosen.iter().map(|r| [v(r, 0), v(r, 1)]).collect();
            pareto::front_brute_force(&pts)
        } else {
            let pts: Vec<[f64; 3]> = chosen.iter().map(|r| [v(r, 0), v(r, 1), v(r, 2)]).collect();
            pareto::front_brute_force(&pts)
        };
        let expected: Vec<(usize, Case)> = expected
            .iter()
            .map(|&i| (chosen[i].point, chosen[i].case))
            .collect();
        let got: Vec<(usize, Case)> = collected.figures[fig]
            .front
            .as_ref()
            .unwrap()
            .iter()
            .map(|r| (r.point, r.case))
            .collect();
        assert!(!got.is_empty());
        assert_eq!(got, expected, "figure {fig}");
    }
    // The line figure shows the converged rows at rho3 = 1e4 (the log range lands on it).
    let Drawn::Line { series, .. } = &collected.figures[2].drawn else {
        panic!("a line figure")
    };
    let drawn: usize = series.iter().map(|s| s.points.len()).sum();
    let expected = rows
        .iter()
        .filter(|r| r.converged() && ridelab_study::same_value(r.swept[1], 1e4))
        .count();
    assert_eq!(drawn, expected);
    assert!(drawn > 0);
}

#[test]
fn checkpoint_lines_carry_a_checksum_that_detects_any_change() {
    let study = parse("c.toml", FIGURES).unwrap();
    let rows = fake_rows(&study, 3);
    let csv = write_rows(&rows[..4]);
    let mut lines = Vec::new();
    checkpoint::protect(&csv, &mut lines);
    let all: Vec<&[u8]> = lines.split_inclusive(|&b| b == b'\n').collect();
    assert_eq!(all.len(), 4);
    let plain: Vec<&[u8]> = csv.split_inclusive(|&b| b == b'\n').collect();
    for (line, row) in all.iter().zip(&plain) {
        assert_eq!(checkpoint::verify(line), Some(*row));
        // Any one byte changed fails the checksum.
        for i in 0..line.len() - 1 {
            let mut bad = line.to_vec();
            bad[i] ^= 0x04;
            assert_eq!(checkpoint::verify(&bad), None, "byte {i}");
        }
        // A line cut short fails too.
        assert_eq!(checkpoint::verify(&line[..line.len() / 2]), None);
    }
}

#[test]
fn a_tag_names_what_it_belongs_to() {
    let sha = "ab".repeat(32);
    let tag = checkpoint::tag("c", &sha, Shard::ALL);
    assert!(checkpoint::check_tag("c", tag.as_bytes(), &sha, Shard::ALL).is_ok());
    let other = Shard { index: 2, count: 3 };
    for (first, sha_run, shard, expected) in [
        ("", sha.as_str(), Shard::ALL, "empty"),
        ("0,1,2\n", sha.as_str(), Shard::ALL, "no checkpoint tag"),
        (tag.as_str(), "cd", Shard::ALL, "another study file"),
        (
            tag.as_str(),
            sha.as_str(),
            other,
            "shard 1/1 of this study, not 2/3",
        ),
    ] {
        let err = checkpoint::check_tag("c", first.as_bytes(), sha_run, shard).unwrap_err();
        assert!(err.to_string().contains(expected), "{err}");
    }
}

#[test]
fn shards_partition_a_plan_into_whole_blocks() {
    for block in [1, 3, DEFAULT_BLOCK] {
        for len in [
            1,
            2,
            DEFAULT_BLOCK - 1,
            DEFAULT_BLOCK,
            DEFAULT_BLOCK + 1,
            7 * DEFAULT_BLOCK,
            9 * DEFAULT_BLOCK + 13,
        ] {
            let blocks = len.div_ceil(block);
            for count in (1..=blocks.min(9)).chain([blocks]) {
                let mut seen = vec![0; len];
                for index in 1..=count {
                    let s = Shard { index, count };
                    let points: Vec<usize> = s.points(len, block).collect();
                    assert_eq!(points.len(), s.len(len, block));
                    assert!(
                        points.windows(2).all(|w| w[0] < w[1]),
                        "in increasing order"
                    );
                    let mine: Vec<usize> = s.blocks(len, block).collect();
                    assert_eq!(mine.first(), Some(&(index - 1)), "every shard has work");
                    let from_blocks: Vec<usize> = mine
                        .iter()
                        .flat_map(|&b| b * block..((b + 1) * block).min(len))
                        .collect();
                    assert_eq!(points, from_blocks, "whole blocks");
                    for p in points {
                        assert!(s.contains(p, block));
                        assert_eq!(Shard::of(p, count, block), s);
                        seen[p] += 1;
                    }
                }
                assert!(
                    seen.iter().all(|&n| n == 1),
                    "{len} in {count} (blocks of {block})"
                );
            }
        }
    }
    let sh = |index, count| Shard { index, count };
    assert_eq!(Shard::check_set(&[sh(2, 3), sh(3, 3), sh(1, 3)]), Ok(()));
    assert_eq!(
        Shard::check_set(&[sh(1, 3), sh(2, 2)]),
        Err(ShardSetError::Counts(0, 1))
    );
    assert_eq!(
        Shard::check_set(&[sh(1, 3), sh(2, 3), sh(1, 3)]),
        Err(ShardSetError::Twice(0, 2))
    );
    assert_eq!(
        Shard::check_set(&[sh(2, 4)]),
        Err(ShardSetError::Missing(vec![1, 3, 4]))
    );
    const B: usize = DEFAULT_BLOCK;
    assert!(Shard::parse("3/8", 8 * B, B).is_ok());
    assert!(Shard::parse("3/8", 7 * B + 1, B).is_ok());
    for bad in ["0/3", "4/3", "x", "1/9"] {
        assert!(Shard::parse(bad, 8 * B, B).is_err(), "{bad}");
    }
    // More shards than blocks would leave a shard without work.
    let err = Shard::parse("2/2", B, B).unwrap_err();
    assert!(
        err.contains(&format!(
            "1 block(s) ({B} points in blocks of `[sweep] block` = {B})"
        )),
        "{err}"
    );
    // With blocks of one point (`[sweep] block = 1`), as many shards as points.
    assert!(Shard::parse("48/48", 48, 1).is_ok());
    let err = Shard::parse("1/49", 48, 1).unwrap_err();
    assert!(
        err.contains("48 block(s) (48 points in blocks of `[sweep] block` = 1)"),
        "{err}"
    );
}

/// Scans the checkpoint `body` of `shard`: the result and the points whose rows were kept,
/// checked to be the points the scan marks done.
fn scan_kept(
    study: &ridelab_study::Study,
    plan: &ridelab_study::Plan,
    shard: Shard,
    body: &str,
) -> (
    Result<checkpoint::Scan, ridelab_study::StudyError>,
    Vec<usize>,
) {
    let mut done = vec![false; plan.len()];
    let mut kept = Vec::new();
    let result = checkpoint::scan(
        study,
        plan,
        shard,
        checkpoint::Lines {
            file: "ck",
            protected: true,
            reader: body.as_bytes(),
        },
        &mut done,
        |rows, _| {
            kept.push(rows[0].point);
            Ok(())
        },
    );
    let marked: Vec<usize> = (0..plan.len()).filter(|&p| done[p]).collect();
    assert_eq!(kept, marked, "done marks the points kept");
    (result, kept)
}

#[test]
fn scan_keeps_whole_blocks_and_names_the_line_of_a_row_of_another_plan() {
    let study = parse("c.toml", FIGURES).unwrap();
    let plan = study.plan();
    const BLOCK: usize = DEFAULT_BLOCK;
    assert_eq!(plan.block_size(), BLOCK);
    assert!(plan.len() > 3 * BLOCK);
    let rows = fake_rows(&study, 4);
    let csv = write_rows(&rows[..3 * BLOCK * 2]); // blocks 0, 1 and 2, two cases a point
    let mut lines = Vec::new();
    checkpoint::protect(&csv, &mut lines);
    let text = String::from_utf8(lines).unwrap();
    let all: Vec<&str> = text.split_inclusive('\n').collect();
    let run = |body: String| {
        let (result, kept) = scan_kept(&study, &plan, Shard::ALL, &body);
        (result, kept)
    };
    let range = |r: std::ops::Range<usize>| r.collect::<Vec<usize>>();
    let (scan, kept) = run(all.concat());
    assert_eq!(kept, range(0..3 * BLOCK));
    assert_eq!((scan.unwrap().dropped), 0);
    // Point 41 (block 1) loses its second row to damage: blocks 0 and 2 are kept, and
    // block 1 is evaluated again whole.
    let mut damaged = all.clone();
    damaged[83] = "00000000 garbage\n";
    let (scan, kept) = run(damaged.concat());
    let scan = scan.unwrap();
    let mut expected = range(0..BLOCK);
    expected.extend(2 * BLOCK..3 * BLOCK);
    assert_eq!(kept, expected);
    assert_eq!(
        (scan.points, scan.damaged, scan.dropped),
        (2 * BLOCK, 1, 2 * BLOCK - 1)
    );
    // A checkpoint that ends inside a block (a kill between two writes of a run's blocks,
    // or inside one): the block's whole points are not kept either.
    let (scan, kept) = run(all[..(2 * BLOCK + 7) * 2].concat());
    assert_eq!(kept, range(0..2 * BLOCK));
    assert_eq!(scan.unwrap().dropped, 7 * 2);
    // A block's points out of order, or a block given twice: only a whole block once.
    let mut twice = all[..2 * BLOCK * 2].to_vec();
    twice.extend_from_slice(&all[..BLOCK * 2]);
    let (scan, kept) = run(twice.concat());
    assert_eq!(kept, range(0..2 * BLOCK));
    assert_eq!(scan.unwrap().dropped, BLOCK * 2);
    let mut swapped = all[..BLOCK * 2].to_vec();
    swapped.swap(10, 12);
    swapped.swap(11, 13);
    let (scan, kept) = run(swapped.concat());
    assert!(kept.is_empty());
    assert_eq!(scan.unwrap().dropped, BLOCK * 2);
    // An intact line (its checksum recomputed) whose swept value is not the plan's is an
    // error naming its line (the tag is line 1).
    let bad_row = all[5][9..].replacen(",5,", ",6,", 1);
    let mut forged = Vec::new();
    checkpoint::protect(bad_row.as_bytes(), &mut forged);
    let forged = String::from_utf8(forged).unwrap();
    let mut edited = all.clone();
    edited[5] = &forged;
    let (scan, _) = run(edited.concat());
    let err = scan.unwrap_err().to_string();
    assert!(
        err.contains("line 7") && err.contains("differ from the plan"),
        "{err}"
    );
}

#[test]
fn with_blocks_of_one_point_a_scan_keeps_every_whole_point() {
    // `[sweep] block = 1`: a damaged row costs its own point only, a checkpoint cut inside
    // a point keeps every point before it, and a shard holds every N-th point.
    let text = FIGURES.replacen("[[sweep.axis]]", "[sweep]\nblock = 1\n[[sweep.axis]]", 1);
    let study = parse("c.toml", &text).unwrap();
    let plan = study.plan();
    assert_eq!((plan.block_size(), plan.blocks()), (1, plan.len()));
    let rows = fake_rows(&study, 5);
    let mut lines = Vec::new();
    checkpoint::protect(&write_rows(&rows[..100 * 2]), &mut lines);
    let text = String::from_utf8(lines).unwrap();
    let all: Vec<&str> = text.split_inclusive('\n').collect();
    let run = |body: String, shard: Shard| {
        let (scan, kept) = scan_kept(&study, &plan, shard, &body);
        (scan.unwrap(), kept)
    };
    let mut damaged = all.clone();
    damaged[83] = "00000000 garbage\n";
    let (scan, kept) = run(damaged.concat(), Shard::ALL);
    let expected: Vec<usize> = (0..100).filter(|&p| p != 41).collect();
    assert_eq!(kept, expected);
    assert_eq!((scan.points, scan.damaged, scan.dropped), (99, 1, 1));
    let (scan, kept) = run(all[..2 * 7 + 1].concat(), Shard::ALL);
    assert_eq!(kept, (0..7).collect::<Vec<_>>());
    assert_eq!(scan.dropped, 1);
    let shard = Shard { index: 2, count: 3 };
    let mine: String = all
        .chunks(2)
        .enumerate()
        .filter(|(p, _)| shard.contains(*p, 1))
        .flat_map(|(_, l)| l.iter().copied())
        .collect();
    let (scan, kept) = run(mine, shard);
    assert_eq!(kept, (1..100).step_by(3).collect::<Vec<_>>());
    assert_eq!(scan.dropped, 0);
}

#[test]
fn a_line_figure_of_too_many_points_draws_whole_curves_and_says_so() {
    let text = r#"
name = "many"
cases = ["passive linear"]
[[sweep.axis]]
key = "road.velocity"
from = 5.0
to = 40.0
steps = 200
[[sweep.axis]]
key = "vehicle.damping"
from = 500.0
to = 5000.0
steps = 1000
[[figure]]
kind = "line"
name = "l"
x = "vehicle.damping"
y = "rms_acceleration"
"#;
    let study = parse("m.toml", text).unwrap();
    let plan = study.plan();
    let rows = fake_rows(&study, 5);
    let mut c = Collector::new(&study, &plan);
    for r in &rows {
        c.push(r);
    }
    let collected = c.finish().unwrap();
    let fig = &collected.figures[0];
    let Drawn::Line { series, .. } = &fig.drawn else {
        panic!("a line figure")
    };
    let drawn: usize = series.iter().map(|s| s.points.len()).sum();
    // 200 curves of 1000 points; about half of them fit 100 000 points.
    assert!((30_000..=130_000).contains(&drawn), "{drawn} points drawn");
    assert!(series.len() < 200 && !series.is_empty());
    // Whole curves: each has every converged point of its speed.
    for s in series {
        // Named with the symbol and unit: "passive linear, V = 12.5 m/s".
        let v: f64 = s
            .name
            .rsplit("= ")
            .next()
            .unwrap()
            .trim_end_matches(" m/s")
            .parse()
            .unwrap();
        // The name rounds a long value to four digits; the curve has that speed's points.
        let expected = rows
            .iter()
            .filter(|r| r.converged() && (r.swept[0] / v - 1.0).abs() < 5e-4)
            .count();
        assert_eq!(s.points.len(), expected, "{}", s.name);
    }
    assert!(fig.note.contains("about one in 2 curve"), "{}", fig.note);
}

#[test]
fn curve_names_round_long_values_unless_two_curves_would_share_a_name() {
    let names = |to: f64| {
        let text = format!(
            "name = \"n\"\ncases = [\"passive linear\"]\n[[sweep.axis]]\nkey = \"road.velocity\"\n\
             values = [10.0, 20.0]\n[[sweep.axis]]\nkey = \"vehicle.damping\"\nfrom = 1000.0\n\
             to = {to}\nsteps = 3\n[[figure]]\nkind = \"line\"\nname = \"l\"\n\
             x = \"road.velocity\"\ny = \"rms_acceleration\"\n"
        );
        let study = parse("n.toml", &text).unwrap();
        let plan = study.plan();
        let mut c = Collector::new(&study, &plan);
        for r in &fake_rows(&study, 3) {
            c.push(r);
        }
        let collected = c.finish().unwrap();
        let Drawn::Line { series, .. } = &collected.figures[0].drawn else {
            panic!("a line figure")
        };
        series.iter().map(|s| s.name.clone()).collect::<Vec<_>>()
    };
    // 1000, 1000.0000333..., 1000.0000666...: four digits would name all three "1000".
    let close = names(1000.0001);
    assert_eq!(close.len(), 3);
    assert!(
        close.iter().any(|n| n.contains("c = 1000.0000")),
        "{close:?}"
    );
    // 1000, 1111.111..., 1222.222...: rounded for reading.
    let apart = names(1222.2222222222222);
    assert!(
        apart.contains(&"passive linear, c = 1111 N s/m".to_string()),
        "{apart:?}"
    );
}
