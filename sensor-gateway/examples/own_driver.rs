//! Publish frames from your own sensor driver into the pipeline.
//!
//! ```sh
//! target/release/estimator run --vehicle-id 7 &
//! cargo run --release -p sensor-gateway --example own_driver -- 7 2
//! ```
//!
//! A driver fills a `vehicle_model::sensors::Frame` per sample (here: a made-up full-state
//! reading at 1 kHz, 20 m/s), turns it into the wire's `SensorFrame` and publishes it on
//! `train/<vehicle id>/frames`, live (never blocking on a slow estimator). It ends the
//! stream with an end-of-stream frame, so an estimator run with `--exit-on-eos` stops.

use std::time::{Duration, Instant};

use runtime::ipc::{Backpressure, Outlet, create_node};
use runtime::monotonic_ns;
use shm_types::{FrameFlags, SensorFrame, Stream};
use vehicle_model::SensorSet;
use vehicle_model::sensors::Frame;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let vehicle = args.next().unwrap_or_else(|| "1".into());
    let seconds: f64 = args.next().map_or(Ok(2.0), |s| s.parse())?;
    let node = create_node("my-sensor-driver")?;
    let outlet: Outlet<SensorFrame> =
        Outlet::open(&node, &vehicle, Stream::Frames, None, Backpressure::Live)?;
    // Give the estimator up to 10 s to subscribe, so the first frames are not lost.
    outlet.wait_for_subscribers(&node, 1, Duration::from_secs(10));
    let (rate, speed) = (1000.0, 20.0);
    let epoch = monotonic_ns(); // identifies this run of the driver
    let start = Instant::now();
    let n = (seconds * rate) as u64;
    let mut last = None;
    for seq in 0..=n {
        let t = seq as f64 / rate;
        // Your driver reads its sensors here: 28 channels in the full-state order (y, ẏ, ψ,
        // ψ̇ of the 7 bodies, SI). NaN marks a channel invalid for this frame.
        let values: Vec<f64> = (0..SensorSet::FullState.n_channels())
            .map(|i| 1e-4 * (t * (1.0 + i as f64)).sin())
            .collect();
        let frame = Frame::new(seq, t, speed, speed * t, &values);
        let mut wire = frame.to_wire(SensorSet::FullState, epoch, FrameFlags::empty());
        wire.publish_ns = monotonic_ns();
        outlet.send(wire)?;
        last = Some(wire);
        // Real time: sleep until the next sample is due.
        let due = Duration::from_secs_f64((seq + 1) as f64 / rate);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
    }
    if let Some(mut eos) = last {
        eos.flags = FrameFlags::END_OF_STREAM.bits();
        outlet.send(eos)?;
    }
    println!("published {} frames on {}", n + 1, outlet.name());
    Ok(())
}
