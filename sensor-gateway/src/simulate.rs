//! Running a simulation into frame and truth files.

use std::io::Write;

use run_files::{FrameWriter, TruthWriter};
use vehicle_model::route_simulation::{RouteRun, RouteSimulation};
use vehicle_model::{Scenario, Simulation, VehicleParams};

/// Simulate `duration` s of `scenario`, writing frames (and optionally truth). `progress` is
/// called with the number of frames written so far, every 1000 frames.
pub fn simulate_to(
    params: &VehicleParams,
    scenario: &Scenario,
    duration: f64,
    frames: impl Write,
    truth: Option<Box<dyn Write>>,
    mut progress: impl FnMut(u64),
) -> anyhow::Result<u64> {
    let sim = Simulation::new(params, scenario, duration)?;
    let mut fw = FrameWriter::new(frames, scenario.sensors.set)?;
    let mut tw = truth.map(TruthWriter::new).transpose()?;
    let mut n = 0u64;
    for s in sim {
        fw.write(&s.frame())?;
        if let Some(t) = tw.as_mut() {
            t.write(&s)?;
        }
        n += 1;
        if n.is_multiple_of(1000) {
            progress(n);
        }
    }
    fw.finish()?;
    if let Some(t) = tw {
        t.finish()?;
    }
    Ok(n)
}

/// Run a route into frames (and optionally truth, every `truth_every`-th frame). `progress`
/// is called with the number of frames written so far, every 1000 frames.
pub fn simulate_route_to(
    params: &VehicleParams,
    run: &RouteRun,
    frames: impl Write,
    truth: Option<Box<dyn Write>>,
    truth_every: u64,
    mut progress: impl FnMut(u64),
) -> anyhow::Result<u64> {
    let sim = RouteSimulation::new(params, run)?;
    let mut fw = FrameWriter::new(frames, run.sensors)?;
    let mut tw = truth.map(TruthWriter::for_route).transpose()?;
    let mut n = 0u64;
    for s in sim {
        fw.write(&s.frame())?;
        if let Some(t) = tw.as_mut()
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
    if let Some(t) = tw {
        t.finish()?;
    }
    Ok(n)
}
