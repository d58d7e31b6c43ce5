//! Pareto fronts of 1e6 random points in two and three objectives.

use criterion::{criterion_group, criterion_main, Criterion};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use ridelab_study::pareto::front;

fn cloud<const D: usize>(n: usize) -> Vec<[f64; D]> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    (0..n)
        .map(|_| std::array::from_fn(|_| (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64))
        .collect()
}

fn bench(c: &mut Criterion) {
    let p2 = cloud::<2>(1_000_000);
    let p3 = cloud::<3>(1_000_000);
    let mut g = c.benchmark_group("pareto");
    g.sample_size(10);
    g.bench_function("front2_1e6", |b| b.iter(|| front(&p2)));
    g.bench_function("front3_1e6", |b| b.iter(|| front(&p3)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
