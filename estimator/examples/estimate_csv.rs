//! Estimate the lumped creep forces of a recorded run with the library, no processes.
//!
//! ```sh
//! cargo run --release -p sensor-gateway -- simulate --scenario dry --duration 5 --frames f.csv
//! cargo run --release -p estimator --example estimate_csv -- f.csv
//! ```
//!
//! Reads the frames CSV, runs the 36-state filter and the 15-frame smoother on every frame
//! (as `estimator run` does in the pipeline), and prints once per second the lumped lateral
//! force F and yaw moment M of each wheelset, filtered and smoothed.

use std::process::ExitCode;

use estimator::{EstimatorStage, StageSettings};
use run_files::{FrameReader, open_input};
use shm_types::SmoothingStatus;

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: estimate_csv <frames.csv | ->");
        return ExitCode::FAILURE;
    };
    match run(&path) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("estimate_csv: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(path: &str) -> Result<(), Box<dyn std::error::Error>> {
    let (input, name) = open_input(path).map_err(|e| format!("{path}: {e}"))?;
    // The reader checks every field and names the file, line and column of a bad one.
    let mut frames = FrameReader::new(input, &name)?;
    let sensors = frames.sensors();
    // The shipped settings: ward2011 vehicle, tuning by sensor set, 1 kHz, 15-frame smoother.
    let mut stage = EstimatorStage::new(StageSettings::shipped());
    println!("t_s  F_FF..F_RR (N)  M_FF..M_RR (N m)  [smoothed F of frame k-15]");
    while let Some(record) = frames.next_frame() {
        let frame = record?.frame;
        let e = stage.estimate(&frame, sensors)?;
        if e.seq % 1000 == 0 {
            let smoothed = match e.smoothed.status() {
                SmoothingStatus::Smoothed => format!("{:.0?}", e.smoothed.force),
                other => other.name().to_string(),
            };
            println!("{:5.2} {:.0?} {:.0?} [{smoothed}]", e.t, e.force, e.moment);
        }
    }
    Ok(())
}
