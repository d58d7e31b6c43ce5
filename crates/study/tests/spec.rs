//! Study files: every kind of error names file, line and column; valid files give the
//! expected plan.

use ridelab_model::{Control, ModelKind, Params, KEYS};
use ridelab_study::{
    parse, AxisValues, Case, FigureKind, Location, Mode, StudyError, DEFAULT_BLOCK, GRID_BLOCK,
    GRID_MIN_BLOCKS,
};

fn error_at(text: &str) -> (Location, String) {
    match parse("s.toml", text) {
        Err(StudyError::Spec {
            file,
            location,
            message,
        }) => {
            assert_eq!(file, "s.toml");
            (location, message)
        }
        other => panic!("expected a spec error for {text:?}, got {other:?}"),
    }
}

const MINIMAL: &str = "name = \"x\"\n";

#[test]
fn minimal_study_is_the_base_point_under_all_cases() {
    let s = parse("s.toml", MINIMAL).unwrap();
    assert_eq!(s.base, Params::default());
    assert_eq!(s.cases, Case::ALL.to_vec());
    assert_eq!(s.plan().len(), 1);
    assert!(s.plan().point(0).is_empty());
    assert_eq!(s.seed, 0);
}

#[test]
fn every_parameter_key_can_be_set_in_base() {
    // One value per key, each different from the default and inside its range.
    let mut text = String::from("name = \"x\"\n");
    let mut expected = Params::default();
    let mut last_table = "";
    for (i, key) in KEYS.iter().enumerate() {
        let (table, field) = key.split_once('.').unwrap();
        if table != last_table {
            text.push_str(&format!("[base.{table}]\n"));
            last_table = table;
        }
        let v = match *key {
            "hysteresis.alpha" => 0.3,
            "hysteresis.n" => 2.0,
            _ => 1.0 + i as f64,
        };
        text.push_str(&format!("{field} = {v}\n"));
        expected.set(key, v).unwrap();
    }
    let s = parse("s.toml", &text).unwrap();
    assert_eq!(s.base, expected);
}

#[test]
fn unknown_keys_are_errors_with_their_position() {
    let (at, msg) = error_at("name = \"x\"\n[base.vehicle]\nsprung_mas = 1000\n");
    assert_eq!(at, Location { line: 3, column: 1 });
    assert!(msg.contains("sprung_mas"), "{msg}");
    let (at, msg) = error_at("name = \"x\"\ncolour = 1\n");
    assert_eq!(at.line, 2);
    assert!(msg.contains("colour"), "{msg}");
    let (at, msg) = error_at("name = \"x\"\n[[sweep.axis]]\nkey = \"road.speed\"\nvalues = [1]\n");
    assert_eq!(at, Location { line: 3, column: 7 });
    assert!(
        msg.contains("road.speed") && msg.contains("road.velocity"),
        "{msg}"
    );
}

#[test]
fn syntax_errors_have_a_position() {
    let (at, _) = error_at("name = \"x\"\nseed = = 3\n");
    assert_eq!(at.line, 2);
}

#[test]
fn values_out_of_range_are_errors() {
    let (at, msg) = error_at("name = \"x\"\n[base.vehicle]\nsprung_mass = -5\n");
    assert_eq!(
        at,
        Location {
            line: 3,
            column: 15
        }
    );
    assert!(
        msg.contains("vehicle.sprung_mass") && msg.contains("-5"),
        "{msg}"
    );
    let (at, msg) =
        error_at("name = \"x\"\n[[sweep.axis]]\nkey = \"hysteresis.alpha\"\nvalues = [0.5, 1.5]\n");
    assert_eq!(at.line, 4);
    assert!(
        msg.contains("hysteresis.alpha") && msg.contains("1.5"),
        "{msg}"
    );
    let (at, msg) = error_at("name = \"x\"\n[settings]\ntolerance = 0\n");
    assert_eq!(at.line, 3);
    assert!(msg.contains("settings.tolerance"), "{msg}");
    let (_, msg) = error_at("name = \"x\"\nseed = -1\n");
    assert!(msg.contains("seed"), "{msg}");
}

#[test]
fn lower_bound_above_upper_bound_is_an_error() {
    let (at, msg) = error_at(
        "name = \"x\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 40\nto = 5\nsteps = 3\n",
    );
    assert_eq!(at, Location { line: 4, column: 8 });
    assert!(msg.contains("lower bound") && msg.contains("40"), "{msg}");
}

#[test]
fn inconsistent_sweeps_are_errors() {
    let axis = |body: &str| format!("name = \"x\"\n[sweep]\n{body}");
    for (text, needle) in [
        (axis("mode = \"spiral\"\n"), "sweep.mode"),
        (axis("mode = \"random\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 2\n"), "samples"),
        (axis("samples = 3\n"), "samples"),
        (
            axis("mode = \"zip\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1, 2]\n[[sweep.axis]]\nkey = \"weights.rho3\"\nvalues = [1]\n"),
            "equal length",
        ),
        (axis("[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 2\n"), "steps"),
        (axis("[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1]\nfrom = 1\n"), "not both"),
        (axis("[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = []\n"), "empty"),
        (axis("[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1]\n[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [2]\n"), "twice"),
        (axis("[[sweep.axis]]\nkey = \"weights.rho3\"\nfrom = 0\nto = 10\nsteps = 3\nscale = \"log\"\n"), "log scale"),
        (axis("[[sweep.axis]]\nkey = \"weights.rho3\"\nfrom = 1\nto = 10\nsteps = 3\nscale = \"ln\"\n"), "scale"),
        (axis("[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 2\nsteps = 1\n"), "steps"),
        (axis("[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 2\nsteps = 0\n"), "steps"),
    ] {
        let (_, msg) = error_at(&text);
        assert!(msg.contains(needle), "{text:?}: {msg}");
    }
}

#[test]
fn active_control_needs_a_control_weight_at_every_point() {
    let text = "name = \"x\"\ncases = [\"active linear\"]\n[base.weights]\nrho1 = 0\n\
                [[sweep.axis]]\nkey = \"weights.rho4\"\nvalues = [1e-6, 0]\n";
    let (at, msg) = error_at(text);
    // At the axis that sets the offending weight.
    assert_eq!(at, Location { line: 6, column: 7 });
    assert!(
        msg.contains("point 1") && msg.contains("weights.rho4"),
        "{msg}"
    );
}

/// The points are checked in parallel; the first failing one in point order is named
/// (here 3000: the second of three rho4 values over 3000 speeds, every later point
/// failing too).
#[test]
fn the_first_failing_point_is_named() {
    let text = "name = \"x\"\ncases = [\"active linear\"]\n[base.weights]\nrho1 = 0\n\
                [[sweep.axis]]\nkey = \"weights.rho4\"\nvalues = [1e-6, 0, 0]\n\
                [[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 5\nto = 40\nsteps = 3000\n";
    let (_, msg) = error_at(text);
    assert!(msg.contains("point 3000 is invalid"), "{msg}");
    let text = "name = \"x\"\ncases = [\"passive linear\"]\n\
                [[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [10.0, 1e155, 1e155]\n\
                [[sweep.axis]]\nkey = \"weights.rho2\"\nfrom = 1\nto = 2\nsteps = 3000\n";
    let (_, msg) = error_at(text);
    assert!(msg.contains("point 3000 is out of the scales"), "{msg}");
}

#[test]
fn cases_are_checked() {
    let (at, msg) = error_at("name = \"x\"\ncases = [\"active\"]\n");
    assert_eq!(
        at,
        Location {
            line: 2,
            column: 10
        }
    );
    assert!(msg.contains("\"active\""), "{msg}");
    let (_, msg) = error_at("name = \"x\"\ncases = [\"active linear\", \"active linear\"]\n");
    assert!(msg.contains("twice"), "{msg}");
    let (_, msg) = error_at("name = \"x\"\ncases = []\n");
    assert!(msg.contains("at least one"), "{msg}");
    let s = parse(
        "s.toml",
        "name = \"x\"\ncases = [\"active linear\", \"passive nonlinear\"]\n",
    )
    .unwrap();
    assert_eq!(
        s.cases,
        vec![
            Case::new(Control::Active, ModelKind::Linear),
            Case::new(Control::Passive, ModelKind::Nonlinear)
        ]
    );
}

const SWEPT: &str = "name = \"x\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [10, 20]\n";

#[test]
fn figures_are_checked() {
    for (figure, needle) in [
        ("kind = \"pie\"\n", "kind"),
        ("kind = \"line\"\nx = \"road.velocity\"\n", "needs `x`"),
        ("kind = \"line\"\nx = \"weights.rho3\"\ny = \"J\"\n", "swept key"),
        ("kind = \"line\"\nx = \"road.velocity\"\ny = \"comfort\"\n", "comfort"),
        ("kind = \"line\"\nx = \"road.velocity\"\ny = \"J\"\nobjectives = [\"J\"]\n", "does not apply"),
        ("kind = \"pareto\"\nobjectives = [\"J\"]\n", "2 or 3"),
        ("kind = \"pareto\"\nobjectives = [\"J\", \"J\"]\n", "twice"),
        ("kind = \"pareto\"\nobjectives = [\"J1\", \"J3\"]\nmark = [\"passive linear\", \"passive linear\"]\n", "twice"),
        ("kind = \"pareto\"\nobjectives = [\"J1\", \"J3\"]\nwhere = { \"road.velocity\" = 15 }\n", "not one of the swept values"),
        ("kind = \"pareto\"\nobjectives = [\"J1\", \"J3\"]\nwhere = { \"weights.rho3\" = 15 }\n", "not a swept key"),
        ("kind = \"parallel\"\ncolumns = [\"J\"]\n", "at least 2"),
        ("kind = \"hysteresis\"\namplitudes = [0]\n", "amplitudes"),
        ("kind = \"hysteresis\"\nset = { \"hysteresis.alpha\" = 2 }\n", "hysteresis.alpha"),
        ("kind = \"line\"\nname = \"a b\"\nx = \"road.velocity\"\ny = \"J\"\n", "name"),
    ] {
        let text = format!("{SWEPT}[[figure]]\n{figure}");
        let (at, msg) = error_at(&text);
        assert!(at.line >= 5, "{figure:?}: {at:?}");
        assert!(msg.contains(needle), "{figure:?}: {msg}");
    }
    let (_, msg) = error_at(&format!(
        "name = \"x\"\ncases = [\"active nonlinear\"]\n{}[[figure]]\nkind = \"pareto\"\n\
         objectives = [\"J1\", \"J3\"]\ncases = [\"active linear\"]\n",
        &SWEPT["name = \"x\"\n".len()..]
    ));
    assert!(msg.contains("not one of the study's"), "{msg}");
    let text = format!(
        "{SWEPT}[[figure]]\nkind = \"parallel\"\nname = \"a\"\ncolumns = [\"J\", \"J1\"]\n\
         [[figure]]\nkind = \"parallel\"\nname = \"a\"\ncolumns = [\"J\", \"J1\"]\n"
    );
    let (at, msg) = error_at(&text);
    assert_eq!(at.line, 11);
    assert!(msg.contains("twice"), "{msg}");
}

#[test]
fn figure_defaults() {
    let text = format!(
        "{SWEPT}cases = [\"passive nonlinear\", \"active nonlinear\"]\n[[figure]]\nkind = \"pareto\"\nobjectives = [\"J1\", \"J3\"]\n"
    );
    // `cases` after a table belongs to that table: this is an error, not a silent default.
    assert!(parse("s.toml", &text).is_err());
    let text = format!(
        "name = \"x\"\ncases = [\"passive nonlinear\", \"active nonlinear\"]\n{}[[figure]]\nkind = \"pareto\"\nobjectives = [\"J1\", \"J3\"]\n",
        &SWEPT["name = \"x\"\n".len()..]
    );
    let s = parse("s.toml", &text).unwrap();
    let f = &s.figures[0];
    assert_eq!(f.name, "pareto-1");
    let FigureKind::Pareto { cases, mark, .. } = &f.kind else {
        panic!()
    };
    assert_eq!(
        cases,
        &vec![Case::new(Control::Active, ModelKind::Nonlinear)]
    );
    assert_eq!(
        mark,
        &vec![Case::new(Control::Passive, ModelKind::Nonlinear)]
    );
}

fn plan_of(sweep: &str) -> Vec<Vec<f64>> {
    let s = parse("s.toml", &format!("name = \"x\"\nseed = 42\n{sweep}")).unwrap();
    let plan = s.plan();
    (0..plan.len()).map(|i| plan.point(i).to_vec()).collect()
}

#[test]
fn grid_varies_the_last_axis_fastest() {
    let p = plan_of(
        "[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1, 2]\n\
         [[sweep.axis]]\nkey = \"weights.rho3\"\nfrom = 10\nto = 1000\nsteps = 3\nscale = \"log\"\n",
    );
    assert_eq!(p.len(), 6);
    assert_eq!(p[0], vec![1.0, 10.0]);
    assert_eq!(p[2], vec![1.0, 1000.0]);
    assert_eq!(p[3], vec![2.0, 10.0]);
    assert!((p[1][1] - 100.0).abs() < 1e-12);
}

#[test]
fn linear_range_hits_both_ends_exactly() {
    let p = plan_of("[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 0.1\nto = 0.7\nsteps = 7\n");
    assert_eq!(p.first().unwrap()[0], 0.1);
    assert_eq!(p.last().unwrap()[0], 0.7);
    for (i, v) in p.iter().enumerate() {
        assert!((v[0] - (0.1 + 0.1 * i as f64)).abs() < 1e-15);
    }
}

#[test]
fn zip_pairs_values() {
    let p = plan_of(
        "[sweep]\nmode = \"zip\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1, 2, 3]\n\
         [[sweep.axis]]\nkey = \"weights.rho3\"\nvalues = [7, 8, 9]\n",
    );
    assert_eq!(p, vec![vec![1.0, 7.0], vec![2.0, 8.0], vec![3.0, 9.0]]);
}

const SAMPLED: &str = "[sweep]\nmode = \"MODE\"\nsamples = 200\n\
    [[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 5\nto = 40\n\
    [[sweep.axis]]\nkey = \"weights.rho3\"\nfrom = 1e2\nto = 1e6\nscale = \"log\"\n";

#[test]
fn latin_hypercube_puts_one_sample_in_every_stratum() {
    let p = plan_of(&SAMPLED.replace("MODE", "latin-hypercube"));
    assert_eq!(p.len(), 200);
    let mut v: Vec<usize> = p
        .iter()
        .map(|x| ((x[0] - 5.0) / 35.0 * 200.0) as usize)
        .collect();
    v.sort();
    assert_eq!(v, (0..200).collect::<Vec<_>>());
    let mut r: Vec<usize> = p
        .iter()
        .map(|x| ((x[1] / 1e2).log10() / 4.0 * 200.0) as usize)
        .collect();
    r.sort();
    assert_eq!(r, (0..200).collect::<Vec<_>>());
}

#[test]
fn sampling_is_seeded_and_within_bounds() {
    let random = SAMPLED.replace("MODE", "random");
    let a = plan_of(&random);
    let b = plan_of(&random);
    assert_eq!(a, b);
    assert!(a
        .iter()
        .all(|x| (5.0..=40.0).contains(&x[0]) && (1e2..=1e6).contains(&x[1])));
    let s = parse("s.toml", &format!("name = \"x\"\nseed = 43\n{random}")).unwrap();
    assert_ne!(s.plan().point(0), a[0].as_slice());
    // Mean of a uniform sample on [5, 40]: 22.5 +- 3 sigma/sqrt(200).
    let mean = a.iter().map(|x| x[0]).sum::<f64>() / 200.0;
    assert!(
        (mean - 22.5).abs() < 3.0 * 35.0 / 12f64.sqrt() / 200f64.sqrt(),
        "{mean}"
    );
}

#[test]
fn axes_keep_their_description() {
    let s = parse(
        "s.toml",
        &format!("name = \"x\"\n{}", SAMPLED.replace("MODE", "lhs")),
    )
    .unwrap();
    assert_eq!(s.sweep.mode, Mode::LatinHypercube);
    assert_eq!(
        s.sweep.axes[1].values,
        AxisValues::Bounds {
            from: 1e2,
            to: 1e6,
            log: true
        }
    );
}

#[test]
fn a_large_grid_is_cut_into_blocks_of_whole_rows_unless_the_study_says_otherwise() {
    let axis = |key: &str, steps: usize| {
        format!("[[sweep.axis]]\nkey = \"{key}\"\nfrom = 1\nto = 20\nsteps = {steps}\n")
    };
    let study = |mode: &str, axes: &[(&str, usize)], extra: &str| {
        let axes: String = axes.iter().map(|&(k, n)| axis(k, n)).collect();
        parse(
            "s.toml",
            &format!("{MINIMAL}cases = [\"active nonlinear\"]\n{extra}[sweep]\nmode = \"{mode}\"\n{axes}"),
        )
        .unwrap()
    };
    let (v, rho2, rho3) = ("road.velocity", "weights.rho2", "weights.rho3");
    // As many rows as fit in GRID_BLOCK points: throughput.toml's 25 rows of 40.
    let s = study("grid", &[(v, 100), (rho3, 25), (rho2, 40)], "");
    let plan = s.plan();
    assert_eq!((plan.row_len(), plan.block_size()), (Some(40), 25 * 40));
    assert_eq!(plan.block_size(), 40 * (GRID_BLOCK / 40));
    // Rows that do not divide GRID_BLOCK: the whole rows below it.
    let s = study("grid", &[(v, 500), (rho2, 300)], "");
    assert_eq!(s.plan().block_size(), 900);
    // Fewer than GRID_MIN_BLOCKS blocks of that size: fewer rows a block, down to those
    // that make DEFAULT_BLOCK points.
    let s = study("grid", &[(v, 64 * 4), (rho2, 10)], "");
    assert_eq!(s.plan().block_size(), 40);
    let s = study("grid", &[(v, GRID_MIN_BLOCKS * 6), (rho2, 10)], "");
    assert_eq!(
        (s.plan().block_size(), s.plan().blocks()),
        (60, GRID_MIN_BLOCKS)
    );
    let s = study("grid", &[(v, 100), (rho2, 3)], "");
    assert_eq!(s.plan().block_size(), DEFAULT_BLOCK);
    // A row longer than GRID_BLOCK, one axis, another mode, a Monte Carlo study or a block
    // the file sets: not whole rows.
    let mc = "[monte_carlo]\nsamples = 10\n";
    for s in [
        study("grid", &[(v, 100), (rho2, 2000)], ""),
        study("grid", &[(v, 100_000)], ""),
        study("zip", &[(v, 100_000), (rho2, 100_000)], ""),
        study("grid", &[(v, 100), (rho3, 25), (rho2, 40)], mc),
    ] {
        assert_eq!(s.plan().block_size(), DEFAULT_BLOCK);
    }
    let s = parse(
        "s.toml",
        &format!(
            "{MINIMAL}[sweep]\nblock = 7\n{}{}",
            axis(v, 100),
            axis(rho2, 40)
        ),
    )
    .unwrap();
    assert_eq!(s.plan().block_size(), 7);
    // A grid whose last axis has one value has no rows.
    let one = "[[sweep.axis]]\nkey = \"weights.rho2\"\nvalues = [5.0]\n";
    let s = parse(
        "s.toml",
        &format!("{MINIMAL}[sweep]\n{}{one}", axis(v, 100_000)),
    )
    .unwrap();
    assert_eq!(
        (s.plan().row_len(), s.plan().block_size()),
        (None, DEFAULT_BLOCK)
    );
}

#[test]
fn the_block_size_is_a_positive_integer_of_the_sweep() {
    // Unset (with or without a `[sweep]` table): blocks of DEFAULT_BLOCK points.
    for text in [
        MINIMAL.to_string(),
        format!("{MINIMAL}[sweep]\nmode = \"grid\"\n"),
    ] {
        let s = parse("s.toml", &text).unwrap();
        assert_eq!(s.sweep.block, DEFAULT_BLOCK);
        assert_eq!(s.plan().block_size(), DEFAULT_BLOCK);
    }
    let axis = "[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 20\nsteps = 7\n";
    for (block, blocks) in [(1, 7), (3, 3), (7, 1), (5_000_000, 1)] {
        let s = parse(
            "s.toml",
            &format!("{MINIMAL}[sweep]\nblock = {block}\n{axis}"),
        )
        .unwrap();
        let plan = s.plan();
        assert_eq!((plan.block_size(), plan.blocks()), (block, blocks));
        assert_eq!(plan.block(blocks - 1).end, 7);
    }
    // Refused, naming `sweep.block`, the value and what is expected, at the value.
    for (value, needles) in [
        ("0", &["`sweep.block` = 0", "positive integer"][..]),
        ("-3", &["`sweep.block` = -3", "positive integer"]),
        ("5000001", &["`sweep.block` = 5000001", "at most 5000000"]),
        ("2.5", &["`sweep.block`", "2.5", "an integer"]),
        ("\"x\"", &["`sweep.block`", "\"x\"", "an integer"]),
        ("true", &["`sweep.block`", "true", "an integer"]),
    ] {
        let (at, msg) = error_at(&format!("{MINIMAL}[sweep]\nblock = {value}\n{axis}"));
        assert_eq!(at, Location { line: 3, column: 9 }, "{value}: {msg}");
        for needle in needles {
            assert!(msg.contains(needle), "{value}: {needle:?} in {msg}");
        }
    }
    // Unknown keys of `[sweep]` stay errors, and list `block` among the fields.
    let (at, msg) = error_at(&format!("{MINIMAL}[sweep]\nblocks = 1\n"));
    assert_eq!(at.line, 3);
    assert!(
        msg.contains("unknown field `blocks`") && msg.contains("`block`"),
        "{msg}"
    );
}

#[test]
fn type_errors_name_the_field() {
    let (at, msg) = error_at(
        "name = \"x\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 2\nsteps = \"3\"\n",
    );
    assert_eq!(at.line, 6);
    assert!(
        msg.contains("`sweep.axis.steps`") && msg.contains("an integer"),
        "{msg}"
    );
    let (_, msg) = error_at("name = \"x\"\n[base.vehicle]\nsprung_mass = \"heavy\"\n");
    assert!(
        msg.contains("`base.vehicle.sprung_mass`") && msg.contains("a number"),
        "{msg}"
    );
    let (_, msg) = error_at("name = \"x\"\n[base.road]\nvelocity = 1\nvelocity = 2\n");
    assert!(
        msg.contains("velocity") && msg.contains("duplicate"),
        "{msg}"
    );
}

#[test]
fn a_bad_listed_value_is_pointed_at() {
    let (at, msg) = error_at(
        "name = \"x\"\n[[sweep.axis]]\nkey = \"hysteresis.alpha\"\nvalues = [0.5, 0.7, 1.5]\n",
    );
    assert_eq!(
        at,
        Location {
            line: 4,
            column: 21
        }
    );
    assert!(msg.contains("1.5"), "{msg}");
}

#[test]
fn non_finite_values_are_errors() {
    for v in ["nan", "inf", "-inf"] {
        let (_, msg) = error_at(&format!("name = \"x\"\n[base.road]\nvelocity = {v}\n"));
        assert!(msg.contains("road.velocity"), "{v}: {msg}");
        let (_, msg) = error_at(&format!(
            "name = \"x\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = {v}\nsteps = 3\n"
        ));
        assert!(msg.contains("road.velocity"), "{v}: {msg}");
    }
}

#[test]
fn log_ranges_land_on_decades() {
    let p = plan_of(
        "[[sweep.axis]]\nkey = \"weights.rho3\"\nfrom = 1e2\nto = 1e5\nsteps = 4\nscale = \"log\"\n",
    );
    assert_eq!(p, vec![vec![1e2], vec![1e3], vec![1e4], vec![1e5]]);
}

#[test]
fn huge_plans_are_refused_before_they_are_built() {
    let axis =
        |k: &str| format!("[[sweep.axis]]\nkey = \"{k}\"\nfrom = 1\nto = 2\nsteps = 5000000\n");
    let text = format!(
        "name = \"x\"\n{}{}{}{}",
        axis("road.velocity"),
        axis("weights.rho2"),
        axis("weights.rho3"),
        axis("vehicle.damping")
    );
    let (_, msg) = error_at(&text);
    assert!(msg.contains("at most"), "{msg}");
    let text = "name = \"x\"\n[sweep]\nmode = \"random\"\nsamples = 4000000\n\
                [[sweep.axis]]\nkey = \"road.velocity\"\nfrom = 1\nto = 2\n";
    let (_, msg) = error_at(text);
    assert!(msg.contains("16000000 evaluations"), "{msg}");
}

#[test]
fn an_axis_in_single_brackets_is_told_to_use_double_brackets() {
    let expected = "`sweep.axis` is one table here, but the axes are a list: write each axis \
                    under a header of its own, `[[sweep.axis]]` (double brackets, not \
                    `[sweep.axis]`)";
    let err = parse(
        "s.toml",
        "name = \"x\"\n[sweep.axis]\nkey = \"road.velocity\"\nvalues = [1, 2]\n",
    )
    .unwrap_err();
    // At the table's header.
    assert_eq!(err.to_string(), format!("s.toml:2:1: {expected}"));
    // The same table written inline.
    let err = parse(
        "s.toml",
        "name = \"x\"\n[sweep]\naxis = { key = \"road.velocity\", values = [1] }\n",
    )
    .unwrap_err();
    assert_eq!(err.to_string(), format!("s.toml:3:8: {expected}"));
    // Double brackets parse.
    let s = parse(
        "s.toml",
        "name = \"x\"\n[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1, 2]\n",
    )
    .unwrap();
    assert_eq!(s.plan().len(), 2);
}

#[test]
fn a_size_past_counting_names_each_axis_count_and_the_limit() {
    // 5e6^4 = 6.25e26 grid points: past u64 (1.8e19), so there is no exact count to give.
    let axis =
        |k: &str| format!("[[sweep.axis]]\nkey = \"{k}\"\nfrom = 1\nto = 2\nsteps = 5000000\n");
    let text = format!(
        "name = \"x\"\n{}{}{}{}",
        axis("road.velocity"),
        axis("weights.rho2"),
        axis("weights.rho3"),
        axis("vehicle.damping")
    );
    let err = parse("s.toml", &text).unwrap_err();
    assert_eq!(
        err.to_string(),
        "s.toml:3:7: the axes give 5000000 (`road.velocity`) x 5000000 (`weights.rho2`) x \
         5000000 (`weights.rho3`) x 5000000 (`vehicle.damping`) = 6.2e26 points x 4 cases, \
         more evaluations than can be counted (over 1.8e19); at most 5000000 fit one run \
         (split it into several studies)"
    );
    // A size that can be counted keeps its exact count.
    let text = format!(
        "name = \"x\"\n{}",
        axis("road.velocity").replace("5000000", "2000000")
    );
    let err = parse("s.toml", &text).unwrap_err();
    assert_eq!(
        err.to_string(),
        "s.toml:3:7: the study has 2000000 points x 4 cases = 8000000 evaluations; at most \
         5000000 fit one run (split it into several studies)"
    );
}

#[test]
fn control_characters_in_text_are_errors() {
    let (at, msg) = error_at("name = \"x\"\ntitle = \"a\\u0000b\"\n");
    assert_eq!(at.line, 2);
    assert!(msg.contains("U+0000"), "{msg}");
    assert!(parse("s.toml", "name = \"x\"\ntitle = \"ride, γ = 1\"\n").is_ok());
}

mod never_panics {
    use proptest::prelude::*;
    use ridelab_study::parse;

    /// Fragments of study files, recombined at random: most combinations are invalid in
    /// some way, and every one must give `Ok` or a positioned error, never a panic.
    const FRAGMENTS: &[&str] = &[
        "name = \"x\"\n",
        "seed = 3\n",
        "seed = -3\n",
        "cases = [\"active nonlinear\"]\n",
        "cases = [\"passive linear\", \"x\"]\n",
        "[base.vehicle]\nsprung_mass = 0\n",
        "[base.road]\nvelocity = 1e308\n",
        "[base.hysteresis]\nn = nan\n",
        "[settings]\ntolerance = 1e-300\nmax_iterations = 0\n",
        "[sweep]\nmode = \"zip\"\n",
        "[sweep]\nmode = \"random\"\nsamples = 5\n",
        "[sweep]\nmode = \"latin-hypercube\"\nsamples = 0\n",
        "[sweep]\nblock = 1\n",
        "[sweep]\nblock = 0\n",
        "[[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [1, 2]\n",
        "[[sweep.axis]]\nkey = \"weights.rho3\"\nfrom = 1\nto = 1e6\nsteps = 7\nscale = \"log\"\n",
        "[[sweep.axis]]\nkey = \"weights.rho4\"\nfrom = 0\nto = 1\n",
        "[[sweep.axis]]\nkey = \"hysteresis.n\"\nvalues = []\n",
        "[[figure]]\nkind = \"line\"\nx = \"road.velocity\"\ny = \"J\"\n",
        "[[figure]]\nkind = \"pareto\"\nobjectives = [\"J1\", \"J3\", \"J2\"]\nwhere = { \"road.velocity\" = 1 }\n",
        "[[figure]]\nkind = \"parallel\"\ncolumns = [\"J\", \"weights.rho3\"]\n",
        "[[figure]]\nkind = \"hysteresis\"\namplitudes = [1e-300]\n",
        "[[figure]]\nname = \"\"\n",
        "title = \"\u{7}\"\n",
        "]]]\n",
        "\"\n",
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn parse_returns_ok_or_a_positioned_error(picks in prop::collection::vec(0..FRAGMENTS.len(), 0..8)) {
            let text: String = picks.iter().map(|&i| FRAGMENTS[i]).collect();
            match parse("f.toml", &text) {
                Ok(study) => {
                    let plan = study.plan();
                    prop_assert!(!plan.is_empty());
                }
                Err(e) => prop_assert!(e.to_string().starts_with("f.toml:")),
            }
        }

        #[test]
        fn arbitrary_text_gives_a_positioned_error(text in "\\PC{0,200}") {
            if let Err(e) = parse("f.toml", &text) {
                prop_assert!(e.to_string().starts_with("f.toml:"), "{}", e);
            }
        }
    }
}

#[test]
fn a_planned_point_out_of_the_solvers_scales_is_refused_at_its_axis_or_base_value() {
    let (loc, msg) = error_at(
        "name = \"x\"\ncases = [\"passive linear\"]\n[[sweep.axis]]\nkey = \"road.velocity\"\n\
         values = [10.0, 1e155]\n",
    );
    assert_eq!((loc.line, loc.column), (4, 7));
    assert!(
        msg.contains("point 1 is out of the scales the solvers resolve for the passive linear")
            && msg.contains("road.velocity"),
        "{msg}"
    );
    // A base value that puts every point out of scale is pointed at.
    let (loc, msg) = error_at(
        "name = \"x\"\ncases = [\"active nonlinear\"]\n[base.vehicle]\nsprung_mass = 1e308\n",
    );
    assert_eq!((loc.line, loc.column), (4, 15));
    assert!(msg.contains("vehicle.sprung_mass"), "{msg}");
    // The exponent only matters to the non-linear model.
    let text = "name = \"x\"\ncases = [\"passive linear\"]\n[base.hysteresis]\nn = 1000\n";
    assert!(parse("s.toml", text).is_ok());
}

#[test]
fn an_iso_8608_class_in_base_road_sets_the_variance() {
    let study = parse(
        "c.toml",
        "name = \"c\"\n[base.road]\nroughness = 0.2\nclass = \"C\"\n",
    )
    .unwrap();
    let expected = std::f64::consts::PI.powi(2) * 256e-6 * 0.01 / 0.2;
    assert!((study.base.road.variance / expected - 1.0).abs() < 1e-15);
    for (text, needle) in [
        ("class = \"C\"\nvariance = 1e-5\n", "not both"),
        ("class = \"K\"\n", "ISO 8608"),
    ] {
        let (_, message) = error_at(&format!("name = \"c\"\n[base.road]\n{text}"));
        assert!(message.contains(needle), "{message}");
    }
    let (_, message) = error_at(
        "name = \"c\"\n[base.road]\nclass = \"A\"\n[sweep]\nmode = \"grid\"\n[[sweep.axis]]\nkey = \"road.roughness\"\nvalues = [0.1, 0.2]\n",
    );
    assert!(message.contains("is swept"), "{message}");
}
