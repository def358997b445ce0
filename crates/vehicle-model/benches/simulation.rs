//! Simulation speed as a multiple of real time: 60 s of the `switching` scenario at 1 kHz
//! output, RK4 at 0.25 ms, repeated; reports the median and the spread.
//!
//! Run: `cargo bench -p vehicle-model --bench simulation`

use std::time::Instant;

use vehicle_model::{Scenario, Simulation, VehicleParams};

fn main() {
    let params = VehicleParams::ward2011();
    let scenario = Scenario::switching();
    let duration = 60.0;
    let runs = 7;
    let mut multiples = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        let sim = Simulation::new(&params, &scenario, duration).expect("preset is valid");
        let mut checksum = 0.0;
        for s in sim {
            checksum += s.truth.force[0] + s.channels[0];
        }
        let elapsed = start.elapsed().as_secs_f64();
        std::hint::black_box(checksum);
        multiples.push(duration / elapsed);
    }
    multiples.sort_by(f64::total_cmp);
    let median = multiples[runs / 2];
    println!(
        "simulation: 60 s switching at 1 kHz, RK4 step 0.25 ms, {runs} runs: median {median:.0}x real time (min {:.0}x, max {:.0}x)",
        multiples[0],
        multiples[runs - 1]
    );
}
