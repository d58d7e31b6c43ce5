//! Criterion benchmark of the first 1000 points of studies/throughput.toml (one speed: 25
//! rows of 40 values of rho2), evaluated as a run evaluates them: in its default block of
//! those 25 rows, each start along a row corrected by the rows before, and in 25 blocks of
//! one row (`[sweep] block = 40`, continuation along the rows alone); and five blocks
//! spread over the study's speeds, for the cost of a point on average over the study.

use criterion::{criterion_group, criterion_main, Criterion};
use ridelab_study::{evaluate_block, parse};

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../studies/throughput.toml");
    let text = std::fs::read_to_string(path).expect("the shipped study");
    let study = parse(path, &text).expect("parses");
    let mut g = c.benchmark_group("throughput block");
    g.sample_size(10);
    for block in [1000, 40] {
        let mut s = study.clone();
        s.sweep.block = block;
        let plan = s.plan();
        let blocks = 1000 / block;
        g.bench_function(format!("1000 points in blocks of {block}"), |b| {
            b.iter(|| {
                (0..blocks)
                    .map(|i| evaluate_block(&s, &plan, i).len())
                    .sum::<usize>()
            })
        });
    }
    // Five of the hundred blocks of 1000 points, one every 20 speeds from 5 to 40 m/s: a
    // point's cost on average over the study (the iteration takes more passes at speed).
    let plan = study.plan();
    let spread = [0, 24, 49, 74, 99];
    g.bench_function("5000 points in blocks of 1000 across the speeds", |b| {
        b.iter(|| {
            spread
                .iter()
                .map(|&i| evaluate_block(&study, &plan, i).len())
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
