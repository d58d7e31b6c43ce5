//! Criterion benchmark of one passive optimization of two parameters (the default problem:
//! `vehicle.damping` and `vehicle.stiffness` within a decade of the paper's values, J of
//! the non-linear model). The budget is 100 ms.

use criterion::{criterion_group, criterion_main, Criterion};
use ridelab_model::Params;
use ridelab_optimize::{optimize_passive, PassiveProblem, Settings};

fn benches(c: &mut Criterion) {
    let problem = PassiveProblem::new(Params::default()).expect("default problem");
    let settings = Settings::default();
    c.bench_function("optimize_passive damping stiffness", |b| {
        b.iter(|| optimize_passive(&problem, &settings).expect("optimizes"))
    });
}

criterion_group!(optimize, benches);
criterion_main!(optimize);
