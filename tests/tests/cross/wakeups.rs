//! A frame that arrives with no wake-up is still estimated. A notify reaches only the
//! listeners that exist when it is sent, so a publisher that starts the moment it sees a
//! subscriber can lose its first wake-ups; a replay (which blocks on a full buffer) then
//! waited forever. This test publishes frames with no notifier at all: the estimator must
//! find them on its heartbeat tick and finish at the end-of-stream frame.

use std::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use runtime::ipc::{create_node, stream_service};
use runtime::monotonic_ns;
use shm_types::{FrameFlags, SensorFrame, Stream};
use tests::{json, s, spawn, wait};
use vehicle_model::{Scenario, Simulation, VehicleParams};

#[test]
fn frames_published_without_a_wake_up_are_estimated() {
    let _run = tests::shared();
    let d = tests::TestDir::new("wakeups", "silent");
    let vehicle = format!("wakeups-{}", std::process::id());
    let summary = d.join("est.json");
    let mut est = spawn(
        "estimator",
        &[
            "run",
            "--vehicle-id",
            &vehicle,
            "--exit-on-eos",
            "--summary-json",
            s(&summary),
        ],
        None,
    );

    // The frames service as the pipeline opens it, but a publisher only: no event service,
    // so nothing ever wakes the estimator's WaitSet.
    let node = create_node("wakeups-test").expect("node");
    let service = stream_service::<SensorFrame>(&node, &vehicle, Stream::Frames, None)
        .expect("frames service");
    let publisher = service.publisher_builder().create().expect("publisher");
    let start = std::time::Instant::now();
    while service.dynamic_config().number_of_subscribers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the estimator never subscribed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    publisher.update_connections().expect("update connections");

    let params = VehicleParams::ward2011();
    let scenario = Scenario::preset("dry").expect("dry scenario");
    let epoch = monotonic_ns();
    let mut last = None;
    let mut sent = 0;
    for step in Simulation::new(&params, &scenario, 0.05).expect("simulation") {
        let wire = step
            .frame()
            .to_wire(scenario.sensors.set, epoch, FrameFlags::empty());
        publisher.send_copy(wire).expect("send");
        sent += 1;
        last = Some(wire);
    }
    let mut eos = last.expect("some frames");
    eos.flags = FrameFlags::END_OF_STREAM.bits();
    publisher.send_copy(eos).expect("send end of stream");

    assert_eq!(
        wait(&mut est, "estimator", Duration::from_secs(20)),
        0,
        "the estimator must find the frames without a wake-up and end at end of stream"
    );
    let v = json(&summary);
    assert_eq!(v["frames_received"], sent, "{v}");
    assert_eq!(v["frames_estimated"], sent, "{v}");
}
