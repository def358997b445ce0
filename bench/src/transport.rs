//! One hop, publisher → subscriber, over each transport: iceoryx2 (WaitSet or spin), a Unix
//! domain socket (two processes), and a crossbeam channel between two pinned threads (the
//! in-process floor). The first 8 bytes of every message carry its CLOCK_MONOTONIC send time;
//! the receiver records now − sent in nanoseconds. A message with stamp `u64::MAX` ends a run.

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use runtime::{monotonic_ns, os};

/// The transports measured.
pub const TRANSPORTS: [&str; 4] = ["iceoryx2-waitset", "iceoryx2-spin", "uds", "crossbeam"];

/// Marker stamp of the last message.
pub const END: u64 = u64::MAX;

/// A latency histogram in nanoseconds.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// Publish at `rate` for `duration`, calling `send(stamp)`; returns the number sent.
pub fn paced(rate: f64, duration: f64, mut send: impl FnMut(u64) -> Result<()>) -> Result<u64> {
    let n = (rate * duration).round() as u64;
    let start = Instant::now();
    for k in 0..n {
        let due = Duration::from_secs_f64(k as f64 / rate);
        let now = start.elapsed();
        if due > now {
            std::thread::sleep(due - now);
        }
        send(monotonic_ns())?;
    }
    send(END)?;
    Ok(n)
}

fn stamp_of(bytes: &[u8]) -> u64 {
    u64::from_le_bytes(bytes[..8].try_into().expect("payload ≥ 8 bytes"))
}

fn fill(buf: &mut [u8], stamp: u64) {
    buf[..8].copy_from_slice(&stamp.to_le_bytes());
}

fn service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>>
{
    node.service_builder(&ServiceName::new(name).map_err(|e| anyhow!("{e:?}"))?)
        .publish_subscribe::<[u8]>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(4096)
        .history_size(0)
        .open_or_create()
        .map_err(|e| anyhow!("service {name}: {e:?}"))
}

fn event(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(&ServiceName::new(name).map_err(|e| anyhow!("{e:?}"))?)
        .event()
        .open_or_create()
        .map_err(|e| anyhow!("event {name}: {e:?}"))
}

/// Publisher side of the iceoryx2 hop. Waits for the subscriber, then publishes.
pub fn iceoryx2_publish(
    name: &str,
    payload: usize,
    rate: f64,
    duration: f64,
    notify: bool,
) -> Result<u64> {
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("{e:?}"))?;
    let svc = service(&node, name)?;
    let publisher = svc
        .publisher_builder()
        .initial_max_slice_len(payload)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let notifier = event(&node, name)?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let t0 = Instant::now();
    while iceoryx2::service::port_factory::PortFactory::dynamic_config(&svc).number_of_subscribers()
        == 0
    {
        if t0.elapsed() > Duration::from_secs(20) {
            return Err(anyhow!("no subscriber on {name}"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(50));
    paced(rate, duration, |stamp| {
        let sample = publisher
            .loan_slice_uninit(payload)
            .map_err(|e| anyhow!("{e:?}"))?;
        let sample = sample.write_from_fn(|i| if i < 8 { stamp.to_le_bytes()[i] } else { 0 });
        sample.send().map_err(|e| anyhow!("{e:?}"))?;
        if notify || stamp == END {
            notifier.notify().map_err(|e| anyhow!("{e:?}"))?;
        }
        Ok(())
    })
}

/// Subscriber side of the iceoryx2 hop: records latencies until the end marker.
pub fn iceoryx2_receive(name: &str, spin: bool, hist: &mut Histogram<u64>) -> Result<u64> {
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("{e:?}"))?;
    // The listener before the subscriber, as in `runtime::ipc::Inlet::open`: the publisher
    // starts once it sees the subscriber, and a notify reaches only existing listeners.
    let listener = event(&node, name)?
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let subscriber = service(&node, name)?
        .subscriber_builder()
        .buffer_size(4096)
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let mut received = 0u64;
    let mut done = false;
    let mut drain = |received: &mut u64, done: &mut bool| -> Result<()> {
        while let Some(s) = subscriber.receive().map_err(|e| anyhow!("{e:?}"))? {
            let stamp = stamp_of(s.payload());
            if stamp == END {
                *done = true;
            } else {
                hist.saturating_record(monotonic_ns().saturating_sub(stamp).max(1));
                *received += 1;
            }
        }
        Ok(())
    };
    if spin {
        while !done {
            drain(&mut received, &mut done)?;
            std::hint::spin_loop();
        }
    } else {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| anyhow!("{e:?}"))?;
        let guard = waitset
            .attach_notification(&listener)
            .map_err(|e| anyhow!("{e:?}"))?;
        let mut failure = None;
        waitset
            .wait_and_process(|id| {
                if id.has_event_from(&guard) {
                    let _ = listener.try_wait(|_| {});
                    if let Err(e) = drain(&mut received, &mut done) {
                        failure = Some(e);
                    }
                }
                if done || failure.is_some() {
                    CallbackProgression::Stop
                } else {
                    CallbackProgression::Continue
                }
            })
            .map_err(|e| anyhow!("{e:?}"))?;
        if let Some(e) = failure {
            return Err(e);
        }
    }
    Ok(received)
}

/// Publisher side of the Unix-socket hop: listens at `path`, sends to the first connection.
pub fn uds_publish(
    listener: UnixListener,
    payload: usize,
    rate: f64,
    duration: f64,
) -> Result<u64> {
    let (mut stream, _) = listener.accept().context("accepting the peer")?;
    let mut buf = vec![0u8; payload];
    paced(rate, duration, |stamp| {
        fill(&mut buf, stamp);
        stream.write_all(&buf).context("uds write")
    })
}

/// Subscriber side of the Unix-socket hop.
pub fn uds_receive(path: &str, payload: usize, hist: &mut Histogram<u64>) -> Result<u64> {
    let mut stream = UnixStream::connect(path).with_context(|| format!("connecting {path}"))?;
    let mut buf = vec![0u8; payload];
    let mut received = 0;
    loop {
        stream.read_exact(&mut buf).context("uds read")?;
        let stamp = stamp_of(&buf);
        if stamp == END {
            return Ok(received);
        }
        hist.saturating_record(monotonic_ns().saturating_sub(stamp).max(1));
        received += 1;
    }
}

/// The in-process floor: two threads pinned to cores 0 and 1, a bounded crossbeam channel.
/// Returns (sent, received, histogram).
pub fn crossbeam_hop(
    payload: usize,
    rate: f64,
    duration: f64,
) -> Result<(u64, u64, Histogram<u64>)> {
    let (tx, rx) = crossbeam_channel::bounded::<Vec<u8>>(4096);
    let receiver = std::thread::spawn(move || {
        let _ = os::pin_to_cpu(1);
        let mut hist = histogram();
        let mut received = 0u64;
        while let Ok(msg) = rx.recv() {
            let stamp = stamp_of(&msg);
            if stamp == END {
                break;
            }
            hist.saturating_record(monotonic_ns().saturating_sub(stamp).max(1));
            received += 1;
        }
        (received, hist)
    });
    let _ = os::pin_to_cpu(0);
    let sent = paced(rate, duration, |stamp| {
        let mut buf = vec![0u8; payload];
        fill(&mut buf, stamp);
        if stamp == END {
            return tx.send(buf).map_err(|_| anyhow!("channel closed"));
        }
        // A full channel drops the message (counted as lost), like a live source would.
        tx.try_send(buf).or_else(|e| {
            if e.is_full() {
                Ok(())
            } else {
                Err(anyhow!("channel closed"))
            }
        })
    })?;
    let (received, hist) = receiver
        .join()
        .map_err(|_| anyhow!("receiver thread panicked"))?;
    Ok((sent, received, hist))
}
