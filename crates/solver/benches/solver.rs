//! Criterion benchmarks of the quarter car's shape: n = 6, m = 1, with a cross term and an
//! uncontrollable road pole (the system of docs/model.md at V = 20 m/s). The plain names run the
//! default kernel (the fixed-size instantiation at n = 6); `[dynamic]` runs the same kernels
//! at dynamic size on the same data, for the comparison of the two, and `[direct]` the
//! Kronecker kernel (of `lyap`, and of `care_lyap`'s Newton steps and covariance).

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use ridelab_solver::{care, care_lyap, lyap, CareSettings, Kernel, LyapSettings};

/// F, G, A, B, N and D Q_w D' of the paper's active non-linear point at V = 20 m/s.
fn quarter_car() -> [DMatrix<f64>; 6] {
    let (bm, m, k, c, kt, alpha) = (1000.0, 100.0, 36e3, 1398.0 + 120.0, 360e3, 0.2);
    let (c_h, k_h, av) = (-1.4986, 0.030021, 0.15 * 20.0);
    let (ak, hk) = (alpha * k, (1.0 - alpha) * k);
    #[rustfmt::skip]
    let f = DMatrix::from_row_slice(6, 6, &[
        0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
        -ak / bm, -c / bm, ak / bm, c / bm, -hk / bm, 0.0,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        ak / m, c / m, -(ak + kt) / m, -c / m, hk / m, kt / m,
        0.0, -c_h, 0.0, c_h, -k_h, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, -av,
    ]);
    let g = DMatrix::from_column_slice(6, 1, &[0.0, 1.0 / bm, 0.0, -1.0 / m, 0.0, 0.0]);
    let fr = f.row(1).transpose();
    let eq = DMatrix::from_column_slice(6, 1, &[1.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
    let et = DMatrix::from_column_slice(6, 1, &[0.0, 0.0, 1.0, 0.0, 0.0, -1.0]);
    let a = &fr * fr.transpose() + &eq * eq.transpose() * 1e3 + &et * et.transpose() * 1e4;
    let n = DMatrix::from_column_slice(6, 1, (&fr / bm).as_slice());
    let b = DMatrix::from_element(1, 1, 1.0 / (bm * bm) + 1e-6);
    let mut w = DMatrix::zeros(6, 6);
    w[(5, 5)] = 2.0 * 9e-6 * av;
    [f, g, a, b, n, w]
}

fn benches(c: &mut Criterion) {
    let [f, g, a, b, n, w] = quarter_car();
    let cold = CareSettings::default();
    let sol = care(&f, &g, &a, &b, Some(&n), &cold).expect("solvable");
    let closed = &f - &g * &sol.k;
    c.bench_function("care n=6 m=1 cross term (cold)", |bench| {
        bench.iter(|| care(&f, &g, &a, &b, Some(&n), &cold).expect("solvable"))
    });
    // The equivalent-linearization loop warm-starts from the previous iterate's solution.
    let mut nearby = sol.x.clone();
    nearby *= 1.0 + 1e-4;
    let warm = CareSettings {
        warm_start: Some(nearby),
        ..CareSettings::default()
    };
    c.bench_function("care n=6 m=1 cross term (warm start)", |bench| {
        bench.iter(|| care(&f, &g, &a, &b, Some(&n), &warm).expect("solvable"))
    });
    let lyap_settings = LyapSettings::default();
    c.bench_function("lyap n=6 closed loop", |bench| {
        bench.iter(|| lyap(&closed, &w, &lyap_settings).expect("stable"))
    });
    c.bench_function("care+lyap n=6 shared Schur (warm start)", |bench| {
        bench.iter(|| care_lyap(&f, &g, &a, &b, Some(&n), &w, &warm).expect("solvable"))
    });
    // The model's passes: Newton steps and the covariance by the direct kernel, no Schur
    // form.
    let direct_care = |s: &CareSettings| CareSettings {
        kernel: Kernel::Direct,
        ..s.clone()
    };
    let (cold_direct, warm_direct) = (direct_care(&cold), direct_care(&warm));
    c.bench_function("care+lyap n=6 (cold) [direct]", |bench| {
        bench.iter(|| care_lyap(&f, &g, &a, &b, Some(&n), &w, &cold_direct).expect("solvable"))
    });
    c.bench_function("care+lyap n=6 (warm start) [direct]", |bench| {
        bench.iter(|| care_lyap(&f, &g, &a, &b, Some(&n), &w, &warm_direct).expect("solvable"))
    });
    let dynamic = |s: &CareSettings| CareSettings {
        kernel: Kernel::Dynamic,
        ..s.clone()
    };
    let (cold_dynamic, warm_dynamic) = (dynamic(&cold), dynamic(&warm));
    c.bench_function("care n=6 m=1 cross term (cold) [dynamic]", |bench| {
        bench.iter(|| care(&f, &g, &a, &b, Some(&n), &cold_dynamic).expect("solvable"))
    });
    c.bench_function("care n=6 m=1 cross term (warm start) [dynamic]", |bench| {
        bench.iter(|| care(&f, &g, &a, &b, Some(&n), &warm_dynamic).expect("solvable"))
    });
    let lyap_dynamic = LyapSettings {
        kernel: Kernel::Dynamic,
        ..LyapSettings::default()
    };
    c.bench_function("lyap n=6 closed loop [dynamic]", |bench| {
        bench.iter(|| lyap(&closed, &w, &lyap_dynamic).expect("stable"))
    });
    // The passive quarter car (F itself is stable): the Schur path and the direct kernel.
    c.bench_function("lyap n=6 passive", |bench| {
        bench.iter(|| lyap(&f, &w, &lyap_settings).expect("stable"))
    });
    let direct = LyapSettings {
        kernel: Kernel::Direct,
        ..LyapSettings::default()
    };
    c.bench_function("lyap n=6 passive [direct]", |bench| {
        bench.iter(|| lyap(&f, &w, &direct).expect("stable"))
    });
}

criterion_group!(solver, benches);
criterion_main!(solver);
