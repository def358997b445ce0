use estimator::*;
use vehicle_model::*;
fn run(p: &VehicleParams, tun: &Tuning, level: AdhesionLevel, dur: f64, seed: u64) -> Vec<f64> {
    let d = FilterDesign::new(p, tun, SensorSet::FullState, &NoiseSigmas::default(), 1e-3);
    let mut sc = Scenario::constant(level);
    sc.seed = seed;
    let sim = Simulation::new(p, &sc, dur).unwrap();
    let mut kf = KalmanFilter::new(&d);
    let mut est = vec![vec![]; 8];
    let mut tru = vec![vec![]; 8];
    for s in sim {
        let f = s.frame();
        let e = kf.step(&f);
        if s.t >= 2.0 {
            for w in 0..4 {
                est[w].push(e.force[w]);
                tru[w].push(s.truth.force[w]);
                est[4 + w].push(e.moment[w]);
                tru[4 + w].push(s.truth.moment[w]);
            }
        }
    }
    (0..8).map(|i| score::fit(&est[i], &tru[i]).r2).collect()
}
fn main() {
    let p = VehicleParams::ward2011();
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let qms = [1e-12];
    let qfs = [1e6, 3e6, 1e7, 3e7, 1e8];
    let ratio_v = if args.is_empty() { 100.0 } else { args[0] };
    for &qm in &qms {
        for &qf in &qfs {
            let mut t = Tuning::tuned_default();
            t.mechanical = tuning::MechanicalNoise {
                y: qm,
                ydot: qm * ratio_v,
                psi: qm,
                psidot: qm * ratio_v,
            };
            t.force = qf;
            t.moment = 1e6;
            let a = run(&p, &t, AdhesionLevel::Dry, 30.0, 11);
            let b = run(&p, &t, AdhesionLevel::VeryLow, 30.0, 11);
            println!(
                "   dry {:?}\n   vlow {:?}",
                a.iter()
                    .map(|v| (v * 1e4).round() / 1e4)
                    .collect::<Vec<_>>(),
                b.iter()
                    .map(|v| (v * 1e4).round() / 1e4)
                    .collect::<Vec<_>>()
            );
            let minf = a[..4].iter().chain(&b[..4]).cloned().fold(1.0, f64::min);
            let minm = a[4..].iter().chain(&b[4..]).cloned().fold(1.0, f64::min);
            println!("qm {qm:e} qf {qf:e}: min F {minf:.4} min M {minm:.4}");
        }
    }
}
