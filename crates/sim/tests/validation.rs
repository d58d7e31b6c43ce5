//! Monte Carlo against independent results: the Lyapunov covariance of the linear model
//! (exact and fft roads), the linear response to the band-limited road computed harmonic by
//! harmonic from the transfer function (shinozuka), the same sample paths integrated with a
//! quarter of the step (non-linear model), equivalent linearization at the paper's values,
//! the target road PSD and variance; and determinism across code paths and thread counts.
//!
//! Statistical assertions allow 3 half-widths of the 95% interval: a correct simulation
//! fails one of them with probability about 3e-4 (the tests are seeded, so they are
//! deterministic; the margin says how unlucky a seed would have to be).

use nalgebra::{Complex, DMatrix};
use ridelab_model::{evaluate, Control, Evaluation, ModelKind, Params, STATES};
use ridelab_sim::{simulate, Generator, Kernel, PsdSettings, Settings, Shinozuka, SimError, Start};

fn point(control: Control, model: ModelKind) -> Evaluation {
    evaluate(
        &Params::default(),
        control,
        model,
        &ridelab_model::Settings::default(),
    )
    .unwrap()
}

fn settings(generator: Generator, samples: usize, duration: f64, dt: f64) -> Settings {
    Settings {
        samples,
        duration,
        burn_in: 1.0,
        dt,
        generator,
        seed: 12,
        psd: PsdSettings {
            samples: 0,
            segment: 1024,
        },
        ..Settings::default()
    }
}

/// acc, stroke, tyre, u and h as rows on the state.
fn outputs(e: &Evaluation) -> [[f64; STATES]; 5] {
    let m = e.params.vehicle.sprung_mass;
    let mut acc = [0.0; STATES];
    let mut u = [0.0; STATES];
    for i in 0..STATES {
        acc[i] = e.system.f_row[i] - e.gain[i] / m;
        u[i] = -e.gain[i];
    }
    let mut q = [0.0; STATES];
    q.copy_from_slice(e.system.e_q.as_slice());
    let mut t = [0.0; STATES];
    t.copy_from_slice(e.system.e_t.as_slice());
    [acc, q, t, u, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]
}

/// The mean squares of the five outputs from the covariance.
fn lyapunov(e: &Evaluation) -> [f64; 5] {
    outputs(e).map(|c| {
        let mut s = 0.0;
        for i in 0..STATES {
            for j in 0..STATES {
                s += c[i] * e.covariance[(i, j)] * c[j];
            }
        }
        s
    })
}

/// The mean squares of the outputs driven by the harmonics of `s` (midpoints, no jitter):
/// `sum_k 2 S_w dw |T(w_k)|^2` with T the transfer function from W.
fn band_limited(e: &Evaluation, s: &Shinozuka) -> [f64; 5] {
    let f = e.closed_loop();
    let road = e.params.road;
    let s_w = road.variance * road.pole() / std::f64::consts::PI;
    let dw = (s.upper - s.lower) / s.harmonics as f64;
    let out = outputs(e);
    let mut sums = [0.0; 5];
    for k in 0..s.harmonics {
        let w = s.lower + (k as f64 + 0.5) * dw;
        let mut lhs = DMatrix::from_fn(STATES, STATES, |r, c| Complex::new(-f[(r, c)], 0.0));
        for i in 0..STATES {
            lhs[(i, i)] += Complex::new(0.0, w);
        }
        let mut rhs = DMatrix::zeros(STATES, 1);
        rhs[(5, 0)] = Complex::new(1.0, 0.0);
        let x = lhs.lu().solve(&rhs).unwrap();
        for (o, c) in out.iter().enumerate() {
            let t: Complex<f64> = (0..STATES).map(|i| x[(i, 0)] * c[i]).sum();
            sums[o] += 2.0 * s_w * dw * t.norm_sqr();
        }
    }
    sums
}

fn assert_within(label: &str, e: &Evaluation, sim: &ridelab_sim::Simulation, reference: [f64; 5]) {
    for (q, est) in sim.statistics.all().iter().enumerate() {
        let err = (est.mean_square - reference[q]).abs();
        assert!(
            err <= 3.0 * est.mean_square_ci95 + 1e-300,
            "{label} {:?} {:?} quantity {q}: MC {:e} +- {:e}, reference {:e}",
            e.control,
            e.model,
            est.mean_square,
            est.mean_square_ci95,
            reference[q]
        );
    }
}

#[test]
fn linear_model_agrees_with_the_lyapunov_covariance_for_exact_and_fft_roads() {
    for control in [Control::Passive, Control::Active] {
        let e = point(control, ModelKind::Linear);
        for generator in [Generator::Exact, Generator::Fft] {
            let sim = simulate(&e, &settings(generator, 200, 40.0, 0.005), &|_| {}).unwrap();
            assert_within(generator.name(), &e, &sim, lyapunov(&e));
            // The interval is tight enough to mean something: about 1% of the RMS.
            assert!(sim.statistics.acceleration.ci95 < 0.02 * sim.statistics.acceleration.rms);
        }
    }
}

#[test]
fn linear_model_with_the_papers_harmonics_agrees_with_its_band_limited_response() {
    let shinozuka = Shinozuka::default();
    for control in [Control::Passive, Control::Active] {
        let e = point(control, ModelKind::Linear);
        let s = settings(Generator::Shinozuka(shinozuka), 48, 20.0, 0.0025);
        let sim = simulate(&e, &s, &|_| {}).unwrap();
        let reference = band_limited(&e, &shinozuka);
        assert_within("shinozuka", &e, &sim, reference);
        // The road's variance is the band-limited one of docs/model.md section 10.
        let road = sim.statistics.road;
        assert!((reference[4] / sim.road_variance - 1.0).abs() < 1e-3);
        assert!((road.mean_square - sim.road_variance).abs() <= 3.0 * road.mean_square_ci95);
        assert!(sim.road_variance < e.params.road.variance);
    }
}

#[test]
fn nonlinear_model_agrees_with_the_same_paths_at_a_quarter_step_and_with_equivalent_linearization()
{
    for control in [Control::Passive, Control::Active] {
        let e = point(control, ModelKind::Nonlinear);
        // The shinozuka road is a function of time, so the same seed gives the same sample
        // paths at any step.
        let coarse = simulate(
            &e,
            &settings(Generator::default_paper(), 16, 10.0, 0.01),
            &|_| {},
        )
        .unwrap();
        let fine = simulate(
            &e,
            &settings(Generator::default_paper(), 16, 10.0, 0.0025),
            &|_| {},
        )
        .unwrap();
        for (a, b) in coarse.statistics.all().iter().zip(fine.statistics.all()) {
            assert!(
                (a.rms - b.rms).abs() <= 5e-3 * b.rms,
                "{control:?}: dt 0.01 gives {:e}, dt 0.0025 {:e}",
                a.rms,
                b.rms
            );
        }
        // Equivalent linearization is within about 1% at the paper's values.
        let sim = simulate(&e, &settings(Generator::Exact, 200, 40.0, 0.005), &|_| {}).unwrap();
        let el = [
            e.metrics.rms_acceleration(),
            e.metrics.rms_stroke(),
            e.metrics.rms_tyre_deflection(),
            e.metrics.rms_control_force(),
        ];
        for (est, el) in sim.statistics.all().iter().zip(el) {
            assert!(
                (est.rms - el).abs() <= 0.01 * el + 3.0 * est.ci95,
                "{control:?}: MC {:e} +- {:e}, EL {el:e}",
                est.rms,
                est.ci95
            );
        }
    }
}

#[test]
fn the_road_psd_follows_its_target_and_the_generators_give_their_variance() {
    let e = point(Control::Passive, ModelKind::Linear);
    for generator in [Generator::Exact, Generator::Fft, Generator::default_paper()] {
        let mut s = settings(generator, 32, 42.0, 0.01);
        s.psd = PsdSettings {
            samples: 32,
            segment: 512,
        };
        let sim = simulate(&e, &s, &|_| {}).unwrap();
        let psd = sim.psd.as_ref().unwrap();
        assert_eq!(psd.samples, 32);
        // Bins from 0.5 rad/s to 0.8 of the Nyquist frequency: each within 30% (about
        // 6 standard errors of 32 x 15 averaged periodograms), their mean within 3%.
        let bins: Vec<usize> = (0..psd.frequency.len())
            .filter(|&k| psd.frequency[k] > 0.5 && psd.frequency[k] < 0.8 * 314.0)
            .collect();
        let ratios: Vec<f64> = bins
            .iter()
            .map(|&k| psd.estimate[k] / psd.sampled_target[k])
            .collect();
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        assert!(
            (mean - 1.0).abs() < 0.03,
            "{}: mean ratio {mean}",
            generator.name()
        );
        for (&k, r) in bins.iter().zip(&ratios) {
            assert!(
                (r - 1.0).abs() < 0.3,
                "{}: at {} rad/s ratio {r}",
                generator.name(),
                psd.frequency[k]
            );
        }
        // Below the step's Nyquist frequency the sampled target is S_h up to the aliasing.
        assert!((psd.sampled_target[bins[0]] / psd.target[bins[0]] - 1.0).abs() < 1e-2);
        let road = sim.statistics.road;
        assert!((road.mean_square - sim.road_variance).abs() <= 3.0 * road.mean_square_ci95);
    }
}

#[test]
fn the_same_seed_gives_the_same_bits_on_every_code_path_and_thread_count() {
    let mut hysteresis = Params::default();
    hysteresis.hysteresis.exponent = 1.7;
    hysteresis.hysteresis.gamma = 50.0;
    hysteresis.hysteresis.eta = 50.0;
    let points = [
        point(Control::Active, ModelKind::Nonlinear),
        evaluate(
            &hysteresis,
            Control::Active,
            ModelKind::Nonlinear,
            &Default::default(),
        )
        .unwrap(),
    ];
    for e in &points {
        for generator in [Generator::Exact, Generator::Fft, Generator::default_paper()] {
            let mut s = settings(generator, 13, 3.0, 0.01);
            s.psd.samples = 3;
            s.psd.segment = 64;
            let runs: Vec<_> = [(Kernel::Auto, 1), (Kernel::Auto, 2), (Kernel::Baseline, 2)]
                .into_iter()
                .map(|(kernel, threads)| {
                    let s = Settings {
                        kernel,
                        threads,
                        ..s.clone()
                    };
                    let mut sim = simulate(e, &s, &|_| {}).unwrap();
                    sim.settings = Settings::default();
                    sim
                })
                .collect();
            assert_eq!(runs[0], runs[1], "{}: 1 and 2 threads", generator.name());
            assert_eq!(
                runs[0],
                runs[2],
                "{}: detected and baseline paths",
                generator.name()
            );
            let other = simulate(
                e,
                &Settings {
                    seed: 13,
                    ..s.clone()
                },
                &|_| {},
            )
            .unwrap();
            assert_ne!(other.statistics, runs[0].statistics);
        }
    }
}

#[test]
fn a_start_from_rest_drifts_and_a_stationary_start_does_not() {
    let e = point(Control::Passive, ModelKind::Nonlinear);
    let mut s = settings(Generator::Exact, 64, 4.0, 0.01);
    s.burn_in = 0.0;
    s.start = Start::Rest;
    let rest = simulate(&e, &s, &|_| {}).unwrap();
    let w = &rest.drift.windows;
    assert_eq!(w.len(), 4);
    assert!(w[0].statistics.stroke.rms < 0.8 * w[3].statistics.stroke.rms);
    s.start = Start::Stationary;
    let stationary = simulate(&e, &s, &|_| {}).unwrap();
    assert!(
        stationary.drift.largest < 3.0,
        "{}",
        stationary.drift.largest
    );
    assert!(rest.drift.largest > stationary.drift.largest);
}

#[test]
fn bad_settings_are_refused_naming_the_setting() {
    let e = point(Control::Active, ModelKind::Nonlinear);
    let base = settings(Generator::Exact, 4, 2.0, 0.01);
    let name = |s: Settings| match simulate(&e, &s, &|_| {}) {
        Err(SimError::InvalidSetting { name, .. }) => name,
        Err(SimError::StepTooLarge { .. }) => "step",
        other => panic!("expected an error, got {other:?}"),
    };
    assert_eq!(
        name(Settings {
            samples: 1,
            ..base.clone()
        }),
        "samples"
    );
    assert_eq!(
        name(Settings {
            dt: 0.0,
            ..base.clone()
        }),
        "dt"
    );
    assert_eq!(
        name(Settings {
            dt: f64::NAN,
            ..base.clone()
        }),
        "dt"
    );
    assert_eq!(
        name(Settings {
            dt: 0.05,
            ..base.clone()
        }),
        "step"
    );
    assert_eq!(
        name(Settings {
            duration: 1.0,
            ..base.clone()
        }),
        "duration"
    );
    assert_eq!(
        name(Settings {
            duration: f64::INFINITY,
            ..base.clone()
        }),
        "duration"
    );
    assert_eq!(
        name(Settings {
            burn_in: -1.0,
            ..base.clone()
        }),
        "burn_in"
    );
    let bad = Shinozuka {
        upper: 0.0,
        ..Shinozuka::default()
    };
    assert_eq!(
        name(Settings {
            generator: Generator::Shinozuka(bad),
            ..base.clone()
        }),
        "upper"
    );
}

/// The Wk-weighted acceleration of equivalent linearization (the covariance of the loop
/// augmented with the filter's state-space cascade) against Monte Carlo samples filtered
/// as measured accelerations are: each section of ISO 2631-1's Wk as a digital biquad by
/// the bilinear transform, run over the simulated acceleration. Linear model: the two
/// agree within the sampling error; non-linear: within 1% plus it.
#[test]
fn weighted_acceleration_agrees_with_filtered_monte_carlo_samples() {
    let dt = 0.0025;
    // One biquad per section: H(s) = (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0), s = K (z - 1)
    // / (z + 1), K = 2 / dt.
    let k = 2.0 / dt;
    let biquads: Vec<([f64; 3], [f64; 2])> = ridelab_model::iso::wk_sections()
        .iter()
        .map(|sec| {
            let [b2, b1, b0] = sec.b;
            let [a1, a0] = sec.a;
            let d0 = k * k + a1 * k + a0;
            (
                [
                    (b2 * k * k + b1 * k + b0) / d0,
                    (2.0 * b0 - 2.0 * b2 * k * k) / d0,
                    (b2 * k * k - b1 * k + b0) / d0,
                ],
                [(2.0 * a0 - 2.0 * k * k) / d0, (k * k - a1 * k + a0) / d0],
            )
        })
        .collect();
    let weighted_mean_square = |trace: &[f64]| -> f64 {
        let mut x: Vec<f64> = trace.to_vec();
        for (b, a) in &biquads {
            // Direct form II transposed.
            let (mut s1, mut s2) = (0.0, 0.0);
            for v in x.iter_mut() {
                let y = b[0] * *v + s1;
                s1 = b[1] * *v - a[0] * y + s2;
                s2 = b[2] * *v - a[1] * y;
                *v = y;
            }
        }
        // The filters start at rest: their slowest pole (0.4 Hz, Q = 0.71) has settled to
        // rounding level after 10 s.
        let settle = (10.0 / dt) as usize;
        let tail = &x[settle..];
        tail.iter().map(|v| v * v).sum::<f64>() / tail.len() as f64
    };
    for (model, tolerance) in [(ModelKind::Linear, 0.0), (ModelKind::Nonlinear, 0.01)] {
        let e = point(Control::Active, model);
        let mut s = settings(Generator::Exact, 192, 60.0, dt);
        s.traces = s.samples;
        let sim = simulate(&e, &s, &|_| {}).unwrap();
        assert_eq!(sim.traces.len(), 192);
        let per: Vec<f64> = sim.traces.iter().map(|t| weighted_mean_square(t)).collect();
        let n = per.len() as f64;
        let mean = per.iter().sum::<f64>() / n;
        let var = per.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let ci95 = 1.97 * (var / n).sqrt();
        let el = e.iso.weighted_acceleration_variance;
        assert!(
            (mean - el).abs() <= tolerance * el + 3.0 * ci95,
            "{model:?}: filtered MC {mean:e} +- {ci95:e}, EL {el:e}"
        );
        // A check that can fail: the interval is under 2% of the mean square, and the
        // unweighted value is far outside it.
        assert!(ci95 < 0.02 * mean, "{ci95:e} vs {mean:e}");
        assert!((e.metrics.j1 - mean).abs() > 10.0 * ci95);
    }
}
