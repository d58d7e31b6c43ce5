//! Criterion benchmarks of one full design point (docs/model.md section 11's cases), iterated to
//! the default tolerance of 1e-10, and of a block of the throughput study's sweep (40 points
//! along rho2, each started from the points before, as a study run evaluates a block).

use criterion::{criterion_group, criterion_main, Criterion};
use ridelab_model::constrained::{Limits, Method};
use ridelab_model::{
    evaluate, evaluate_constrained, evaluate_from, Control, ModelKind, Params, Settings, WarmStart,
    PREDICTION_ORDER,
};

fn benches(c: &mut Criterion) {
    let p = Params::default();
    let s = Settings::default();
    for (control, model) in [
        (Control::Active, ModelKind::Nonlinear),
        (Control::Passive, ModelKind::Nonlinear),
        (Control::Active, ModelKind::Linear),
        (Control::Passive, ModelKind::Linear),
    ] {
        c.bench_function(
            &format!("evaluate {} {}", control.name(), model.name()),
            |b| b.iter(|| evaluate(&p, control, model, &s).expect("evaluates")),
        );
    }
    // One block of studies/throughput.toml: rho2 from 10 to 1e5 in 40 logarithmic steps at
    // V = 20 m/s and rho3 = 1e4, active non-linear; the time is the block's (40 points).
    let block: Vec<Params> = (0..40)
        .map(|i| {
            let mut q = p;
            q.road.velocity = 20.0;
            q.weights.rho3 = 1e4;
            q.weights.rho2 = 10.0 * 1e4f64.powf(f64::from(i) / 39.0);
            q
        })
        .collect();
    c.bench_function("evaluate sweep block of 40 active nonlinear", |b| {
        b.iter(|| {
            let mut history: Vec<WarmStart> = Vec::new();
            for q in &block {
                let from = WarmStart::predicted(&history, q);
                let e = evaluate_from(q, Control::Active, ModelKind::Nonlinear, &s, from.as_ref())
                    .expect("evaluates");
                if history.len() > PREDICTION_ORDER {
                    history.remove(0);
                }
                history.push(WarmStart::of(&e).expect("converges"));
            }
        })
    });
    // The constrained design at the paper's point, the limits at 90 % of the LQR design's
    // RMS stroke and tyre deflection, by each method.
    let lqr = evaluate(&p, Control::Active, ModelKind::Nonlinear, &s).expect("evaluates");
    let limits = Limits {
        stroke: Some(0.9 * lqr.metrics.rms_stroke()),
        tyre_deflection: Some(0.9 * lqr.metrics.rms_tyre_deflection()),
        control_force: None,
    };
    for (method, name) in [(Method::Dual, "dual"), (Method::Sdp, "sdp")] {
        c.bench_function(&format!("evaluate constrained nonlinear [{name}]"), |b| {
            b.iter(|| {
                evaluate_constrained(&p, ModelKind::Nonlinear, &limits, method, &s)
                    .expect("evaluates")
            })
        });
    }
}

criterion_group!(model, benches);
criterion_main!(model);
