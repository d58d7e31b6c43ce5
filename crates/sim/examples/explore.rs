use ridelab_model::{Control, ModelKind, Params};
use ridelab_sim::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let gen = Generator::from_name(&args[1]).unwrap();
    let control = if args[2] == "active" { Control::Active } else { Control::Passive };
    let model = if args[3] == "linear" { ModelKind::Linear } else { ModelKind::Nonlinear };
    let samples: usize = args[4].parse().unwrap();
    let duration: f64 = args[5].parse().unwrap();
    let dt: f64 = args.get(6).map_or(0.01, |s| s.parse().unwrap());
    let v: f64 = args.get(7).map_or(20.0, |s| s.parse().unwrap());
    let mut p = Params::default();
    p.road.velocity = v;
    let s = Settings { samples, duration, burn_in: 1.0, dt, generator: gen, ..Settings::default() };
    let t = std::time::Instant::now();
    let (e, sim) = simulate_point(&p, control, model, &ridelab_model::Settings::default(), &s, &|_| {}).unwrap();
    let secs = t.elapsed().as_secs_f64();
    let m = &e.metrics;
    let el = [m.rms_acceleration(), m.rms_stroke(), m.rms_tyre_deflection(), m.rms_control_force(), p.road.variance.sqrt()];
    for (i, est) in sim.statistics.all().iter().enumerate() {
        println!("{:22} mc {:.6e} ± {:.2e}  el {:.6e}  rel {:+.4}%  z {:+.2}", QUANTITIES[i], est.rms, est.ci95, el[i], 100.0*(est.rms/el[i]-1.0), (est.rms-el[i])/est.ci95.max(1e-300));
    }
    println!("road target rms {:.6e} drift {:.2} fastest {:.1}", sim.road_variance.sqrt(), sim.drift.largest, sim.fastest_mode);
    println!("{:.3} s, {:.1} M sample-steps/s", secs, sim.sample_steps as f64 / secs / 1e6);
}
