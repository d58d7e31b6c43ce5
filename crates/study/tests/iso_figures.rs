//! The figures of what ride engineers report (psd, transient, road-class, comfort bands)
//! against independent numbers: the PSD's integral against the covariance's variance, the
//! transient's end against the stationary value, the road-class fit against its closed
//! form; and the study-file errors that name the field.

use ridelab_model::{evaluate, Comfort, Control, ModelKind, Params, Settings};
use ridelab_study::{parse, Collector, Drawn};

const STUDY: &str = r#"
name = "iso"
cases = ["passive nonlinear", "active nonlinear", "active-iso2631 nonlinear"]

[[sweep.axis]]
key = "road.velocity"
values = [10.0, 20.0]

[[figure]]
kind = "psd"
name = "psd"
set = { "road.velocity" = 20.0 }
y = "rms_stroke"

[[figure]]
kind = "transient"
name = "transient"
set = { "road.velocity" = 20.0 }
y = "rms_weighted_acceleration"
duration = 20.0

[[figure]]
kind = "road-class"
name = "classes"
classes = ["A", "C"]

[[figure]]
kind = "line"
name = "comfort"
x = "road.velocity"
y = "rms_weighted_acceleration"
bands = "iso2631"
"#;

fn drawn(name: &str) -> (Vec<ridelab_study::Curve>, String) {
    let study = parse("iso.toml", STUDY).unwrap();
    let plan = study.plan();
    let mut c = Collector::new(&study, &plan);
    for row in ridelab_study::evaluate_points(&study, &plan, &[0, 1]) {
        c.push(&row);
    }
    let collected = c.finish().unwrap();
    let f = collected
        .figures
        .into_iter()
        .find(|f| f.spec.name == name)
        .unwrap();
    match f.drawn {
        Drawn::Line { series, .. } => (series, f.note),
        other => panic!("{other:?}"),
    }
}

fn at_20(control: Control, comfort: Comfort) -> ridelab_model::Evaluation {
    let mut p = Params::default();
    p.road.velocity = 20.0;
    p.weights.comfort = comfort;
    evaluate(&p, control, ModelKind::Nonlinear, &Settings::default()).unwrap()
}

/// Trapezoids in ln f: the integral of `points` (f, G(f)).
fn integral(points: &[(f64, f64)]) -> f64 {
    points
        .windows(2)
        .map(|w| 0.5 * (w[0].1 * w[0].0 + w[1].1 * w[1].0) * (w[1].0 / w[0].0).ln())
        .sum()
}

#[test]
fn the_psd_figure_integrates_to_the_variance_of_each_design() {
    let (series, note) = drawn("psd");
    assert!(note.contains("V = 20 m/s"), "{note}");
    for (name, control, comfort) in [
        ("passive nonlinear", Control::Passive, Comfort::Raw),
        ("active nonlinear", Control::Active, Comfort::Raw),
        (
            "active-iso2631 nonlinear",
            Control::Active,
            Comfort::Iso2631,
        ),
    ] {
        let curve = series.iter().find(|c| c.name == name).unwrap();
        // In mm^2/Hz over 0.1-100 Hz, where nearly all the stroke's variance lies.
        let got = integral(&curve.points) * 1e-6;
        let want = at_20(control, comfort).metrics.j2;
        assert!(
            (got / want - 1.0).abs() < 0.02,
            "{name}: {got:e} vs {want:e}"
        );
    }
}

#[test]
fn the_transient_ends_at_the_stationary_value_and_says_when_it_gets_there() {
    let (series, note) = drawn("transient");
    for (name, control, comfort) in [
        ("passive nonlinear", Control::Passive, Comfort::Raw),
        (
            "active-iso2631 nonlinear",
            Control::Active,
            Comfort::Iso2631,
        ),
    ] {
        let curve = series.iter().find(|c| c.name == name).unwrap();
        assert_eq!(
            curve.points[0],
            (0.0, 0.0),
            "starts at rest on a smooth road"
        );
        let last = curve.points.last().unwrap();
        let want = at_20(control, comfort).iso.rms_weighted_acceleration();
        assert!(
            (last.1 / want - 1.0).abs() < 1e-3,
            "{name}: {} vs {want}",
            last.1
        );
        assert!(note.contains(&format!("{name} reaches 95% at ")), "{note}");
    }
}

#[test]
fn the_road_class_figure_is_the_class_and_its_fitted_first_order_road() {
    let (series, note) = drawn("classes");
    assert_eq!(series.len(), 4);
    let a: f64 = 0.15;
    let n0 = 0.1;
    for (k, gd) in [(0, 16e-6), (2, 256e-6)] {
        let class = &series[k];
        let fitted = &series[k + 1];
        let at = |c: &ridelab_study::Curve, n: f64| {
            c.points
                .iter()
                .find(|p| (p.0 / n - 1.0).abs() < 1e-9)
                .unwrap()
                .1
        };
        assert!((at(class, n0) / gd - 1.0).abs() < 1e-12);
        // The fit's PSD over the class's: 4 pi^2 n^2 / (a^2 + 4 pi^2 n^2).
        let pi2 = 4.0 * std::f64::consts::PI.powi(2);
        for n in [0.1, 1.0] {
            let ratio = at(fitted, n) / at(class, n);
            let want = pi2 * n * n / (a * a + pi2 * n * n);
            assert!(
                (ratio / want - 1.0).abs() < 1e-9,
                "n {n}: {ratio} vs {want}"
            );
        }
    }
    assert!(note.contains("0.946 at n0"), "{note}");
}

#[test]
fn comfort_bands_are_drawn_where_annex_c_puts_them() {
    let (series, note) = drawn("comfort");
    let bands: Vec<f64> = series
        .iter()
        .filter(|c| c.name.starts_with("ISO 2631:"))
        .map(|c| c.points[0].1)
        .collect();
    assert_eq!(bands, [0.315, 0.5, 0.8, 1.25, 2.0]);
    assert!(note.contains("comfort bands"), "{note}");
}

#[test]
fn bad_figure_fields_are_named() {
    let cases = [
        (
            "[[figure]]\nkind = \"psd\"\ny = \"J\"\n",
            "figure `y` = \"J\": expected one of rms_acceleration",
        ),
        (
            "[[figure]]\nkind = \"transient\"\nduration = -1.0\n",
            "figure `duration` = -1: expected a time in (0, 1e4] s",
        ),
        (
            "[[figure]]\nkind = \"road-class\"\nclasses = [\"Z\"]\n",
            "figure `classes`: \"Z\" is not an ISO 8608 class",
        ),
        (
            "[[figure]]\nkind = \"line\"\nx = \"road.velocity\"\ny = \"rms_stroke\"\nbands = \"iso2631\"\n",
            "figure `bands` = \"iso2631\": expected \"iso2631\" (the ISO 2631-1 comfort bands) on a figure whose `y` is an RMS acceleration",
        ),
        (
            "[[figure]]\nkind = \"psd\"\nduration = 3.0\n",
            "`duration` does not apply to a \"psd\" figure",
        ),
        (
            "[monte_carlo]\nsamples = 10\ncases = [\"active-iso2631 nonlinear\"]\n",
            "not supported",
        ),
    ];
    for (extra, want) in cases {
        let text = format!(
            "name = \"x\"\ncases = [\"passive nonlinear\", \"active-iso2631 nonlinear\"]\n\
             [[sweep.axis]]\nkey = \"road.velocity\"\nvalues = [10.0, 20.0]\n{extra}"
        );
        let err = parse("x.toml", &text).unwrap_err().to_string();
        assert!(err.contains(want), "{extra}\n{err}");
        assert!(err.starts_with("x.toml:"), "names the file and line: {err}");
    }
}
