//! Per-frame cost of the filter step (median and p99, µs) and offline throughput, for each
//! sensor set. Frames are simulated first; only `KalmanFilter::step` is timed.
//!
//! Run: `cargo bench -p estimator --bench filter_step`

use std::time::Instant;

use estimator::{FilterDesign, KalmanFilter, Tuning};
use vehicle_model::sensors::Frame;
use vehicle_model::{NoiseSigmas, Scenario, SensorSet, Simulation, VehicleParams};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let params = VehicleParams::ward2011();
    for set in SensorSet::ALL {
        let mut scenario = Scenario::switching();
        scenario.sensors.set = set;
        let frames: Vec<Frame> = Simulation::new(&params, &scenario, 20.0)
            .expect("preset is valid")
            .map(|s| Frame::new(s.seq, s.t, s.speed, s.position, s.channel_values()))
            .collect();
        let tuning = if set == SensorSet::Inertial {
            estimator::tuning::Tuning::preset("inertial").unwrap_or_else(Tuning::tuned_default)
        } else {
            Tuning::tuned_default()
        };
        let design = FilterDesign::new(&params, &tuning, set, &NoiseSigmas::default(), 1e-3);
        let mut filter = KalmanFilter::new(&design);
        let mut times = Vec::with_capacity(frames.len());
        let mut checksum = 0.0;
        let start = Instant::now();
        for f in &frames {
            let t0 = Instant::now();
            let e = filter.step(f);
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            checksum += e.force[1];
        }
        let total = start.elapsed().as_secs_f64();
        std::hint::black_box(checksum);
        times.sort_by(f64::total_cmp);
        println!(
            "filter step {:>10}: median {:6.2} µs  p99 {:6.2} µs  max {:7.1} µs  offline {:8.0} frames/s ({} frames)",
            set.name(),
            percentile(&times, 0.5),
            percentile(&times, 0.99),
            times[times.len() - 1],
            frames.len() as f64 / total,
            frames.len()
        );
    }
}
