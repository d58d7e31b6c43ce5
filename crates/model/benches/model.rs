//! Criterion benchmarks of one full design point (docs/model.md section 11's cases), iterated to
//! the default tolerance of 1e-10.

use criterion::{criterion_group, criterion_main, Criterion};
use ridelab_model::constrained::{Limits, Method};
use ridelab_model::{evaluate, evaluate_constrained, Control, ModelKind, Params, Settings};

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
