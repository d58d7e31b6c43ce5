//! Criterion benchmarks of one full design point (docs/model.md section 11's cases), iterated to
//! the default tolerance of 1e-10.

use criterion::{criterion_group, criterion_main, Criterion};
use ridelab_model::{evaluate, Control, ModelKind, Params, Settings};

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
}

criterion_group!(model, benches);
criterion_main!(model);
