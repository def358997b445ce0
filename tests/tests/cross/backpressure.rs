//! An outlet's backpressure switched at run time, against a subscriber that is not reading:
//! live discards what overflows its buffer (and says so in the delivered count); lossless
//! waits for it, even when the subscriber does not receive for a while after the switch.
//! (An outlet that replaced its publisher at the switch lost the overflow in that pause: the
//! new publisher's connection is attached by the subscriber only on its next receive.)

use std::sync::mpsc;
use std::time::Duration;

use runtime::ipc::{Backpressure, Inlet, Outlet, create_node};
use shm_types::{EstimateFlags, ForceEstimate, Stream};

const BUFFER: usize = 8;

/// What the reader thread is told to do.
enum Order {
    /// Receive everything pending now; reply with the count.
    Drain,
    /// Wait this long without receiving, then receive until `n` samples came; reply with
    /// the count.
    PauseThenTake(Duration, usize),
    Stop,
}

fn reader(vehicle: String) -> (mpsc::Sender<Order>, mpsc::Receiver<usize>) {
    let (order_tx, order_rx) = mpsc::channel::<Order>();
    let (count_tx, count_rx) = mpsc::channel::<usize>();
    std::thread::spawn(move || {
        let node = create_node("backpressure-reader").expect("node");
        let inlet: Inlet<ForceEstimate> =
            Inlet::open(&node, &vehicle, Stream::Estimates, Some(BUFFER)).expect("inlet");
        inlet.drain(|_| {}).expect("first receive");
        count_tx.send(0).expect("ready");
        while let Ok(order) = order_rx.recv() {
            let n = match order {
                Order::Drain => inlet.drain(|_| {}).expect("receive"),
                Order::PauseThenTake(pause, want) => {
                    std::thread::sleep(pause);
                    let mut n = 0;
                    let start = std::time::Instant::now();
                    while n < want && start.elapsed() < Duration::from_secs(20) {
                        n += inlet.drain(|_| {}).expect("receive");
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    n
                }
                Order::Stop => break,
            };
            count_tx.send(n).expect("count");
        }
    });
    (order_tx, count_rx)
}

fn estimate(seq: u64) -> ForceEstimate {
    ForceEstimate::signal(EstimateFlags::HEARTBEAT, seq, seq as f64, 0)
}

#[test]
fn switching_to_lossless_waits_for_a_subscriber_that_pauses_and_live_discards() {
    let _run = tests::shared();
    let vehicle = format!("backpressure-{}", std::process::id());
    let node = create_node("backpressure-test").expect("node");
    let mut outlet: Outlet<ForceEstimate> = Outlet::open(
        &node,
        &vehicle,
        Stream::Estimates,
        Some(BUFFER),
        Backpressure::Live,
    )
    .expect("outlet");
    let (orders, counts) = reader(vehicle);
    counts.recv().expect("the reader starts");
    assert!(
        outlet.wait_for_subscribers(&node, 1, Duration::from_secs(10)),
        "the reader connects"
    );

    // Live, reader idle: the buffer takes BUFFER, the rest is discarded and reported.
    let sent = 3 * BUFFER as u64;
    let delivered: usize = (0..sent)
        .map(|i| outlet.send(estimate(i)).expect("send"))
        .sum();
    assert_eq!(delivered, BUFFER, "live delivers what the buffer holds");
    orders.send(Order::Drain).expect("order");
    assert_eq!(counts.recv().expect("count"), BUFFER);

    // Lossless, reader paused 300 ms after the switch: every sample waits for it.
    outlet.set_backpressure(Backpressure::Lossless);
    assert_eq!(outlet.backpressure(), Backpressure::Lossless);
    let sent = 5 * BUFFER;
    orders
        .send(Order::PauseThenTake(Duration::from_millis(300), sent))
        .expect("order");
    let start = std::time::Instant::now();
    let delivered: usize = (0..sent as u64)
        .map(|i| outlet.send(estimate(i)).expect("send"))
        .sum();
    let waited = start.elapsed();
    assert_eq!(delivered, sent, "lossless delivers every sample");
    assert_eq!(
        counts.recv().expect("count"),
        sent,
        "and the reader got them"
    );
    assert!(
        waited >= Duration::from_millis(250),
        "the publisher waited for the paused reader ({waited:?})"
    );

    // Back to live: discarding again.
    outlet.set_backpressure(Backpressure::Live);
    let delivered: usize = (0..sent as u64)
        .map(|i| outlet.send(estimate(i)).expect("send"))
        .sum();
    assert_eq!(delivered, BUFFER);
    orders.send(Order::Stop).expect("order");
}
