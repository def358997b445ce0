//! Running a simulation into frame and truth files.

use std::io::Write;

use run_files::{FrameWriter, TruthWriter};
use vehicle_model::onboard::SensorErrors;
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::{Sample, Scenario, SensorSet, Simulation, VehicleParams};

/// Simulate `duration` s of `scenario`, writing frames (and optionally truth). `progress` is
/// called with the number of frames written so far, every 1000 frames.
pub fn simulate_to(
    params: &VehicleParams,
    scenario: &Scenario,
    duration: f64,
    frames: impl Write,
    truth: Option<Box<dyn Write>>,
    progress: impl FnMut(u64),
) -> anyhow::Result<u64> {
    let sim = Simulation::new(params, scenario, duration)?;
    let truth = truth.map(TruthWriter::new).transpose()?;
    write_samples(sim, scenario.sensors.set, frames, truth, 1, progress)
}

/// Run a route into frames (and optionally truth, every `truth_every`-th frame). `progress`
/// is called with the number of frames written so far, every 1000 frames. Returns the
/// number of frames and the onboard set's seeded sensor errors.
pub fn simulate_route_to(
    params: &VehicleParams,
    run: &RouteRun,
    frames: impl Write,
    truth: Option<Box<dyn Write>>,
    truth_every: u64,
    progress: impl FnMut(u64),
) -> anyhow::Result<(u64, Option<SensorErrors>)> {
    let sim = RouteSimulation::new(params, run)?;
    let errors = sim.sensor_errors().copied();
    let truth = truth.map(TruthWriter::for_route).transpose()?;
    let n = write_samples(sim, run.sensors, frames, truth, truth_every, progress)?;
    Ok((n, errors))
}

/// Every sample's frame, and every `truth_every`-th sample's truth.
fn write_samples(
    samples: impl Iterator<Item = Sample>,
    sensors: SensorSet,
    frames: impl Write,
    mut truth: Option<TruthWriter<Box<dyn Write>>>,
    truth_every: u64,
    mut progress: impl FnMut(u64),
) -> anyhow::Result<u64> {
    let mut fw = FrameWriter::new(frames, sensors)?;
    let mut n = 0u64;
    for s in samples {
        fw.write(&s.frame())?;
        if let Some(t) = truth.as_mut()
            && s.seq.is_multiple_of(truth_every.max(1))
        {
            t.write(&s)?;
        }
        n += 1;
        if n.is_multiple_of(1000) {
            progress(n);
        }
    }
    fw.finish()?;
    if let Some(t) = truth {
        t.finish()?;
    }
    Ok(n)
}
