//! Throughput of the Monte Carlo in sample-steps per second (one RK4 step of one sample):
//! each generator, passive and active, non-linear model at the paper's values; and the
//! `exact` and `fft` roads active at the paper study's Monte Carlo settings (100 s at dt =
//! 0.005 s, where the `fft` road's transform has 24 576 points a sample and its memory
//! traffic shows).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ridelab_model::{evaluate, Control, ModelKind, Params};
use ridelab_sim::{simulate, Generator, PsdSettings, Settings};

fn throughput(c: &mut Criterion) {
    let mut group = c.benchmark_group("sample_steps");
    group.sample_size(10);
    for control in [Control::Passive, Control::Active] {
        let e = evaluate(
            &Params::default(),
            control,
            ModelKind::Nonlinear,
            &Default::default(),
        )
        .unwrap();
        for generator in [Generator::Exact, Generator::Fft, Generator::default_paper()] {
            let samples = match generator {
                Generator::Shinozuka(_) => 32,
                _ => 256,
            };
            let s = settings(samples, 20.0, 1.0, Settings::default().dt, generator);
            group.throughput(Throughput::Elements(samples as u64 * 2000));
            group.bench_function(format!("{}/{}", generator.name(), control.name()), |b| {
                b.iter(|| simulate(&e, &s, &|_| {}).unwrap())
            });
        }
    }
    group.finish();
    let mut group = c.benchmark_group("sample_steps_paper_duration");
    group.sample_size(10);
    let e = evaluate(
        &Params::default(),
        Control::Active,
        ModelKind::Nonlinear,
        &Default::default(),
    )
    .unwrap();
    for generator in [Generator::Exact, Generator::Fft] {
        let s = settings(64, 100.0, 10.0, 0.005, generator);
        group.throughput(Throughput::Elements(64 * 20_000));
        group.bench_function(format!("{}/active", generator.name()), |b| {
            b.iter(|| simulate(&e, &s, &|_| {}).unwrap())
        });
    }
    group.finish();
}

/// A run of `samples` of `duration` s (the first `burn_in` s not measured) at `dt` on
/// `generator`'s road, without the road's PSD estimate.
fn settings(
    samples: usize,
    duration: f64,
    burn_in: f64,
    dt: f64,
    generator: Generator,
) -> Settings {
    Settings {
        samples,
        duration,
        burn_in,
        dt,
        generator,
        psd: PsdSettings {
            samples: 0,
            ..PsdSettings::default()
        },
        ..Settings::default()
    }
}

criterion_group!(benches, throughput);
criterion_main!(benches);
