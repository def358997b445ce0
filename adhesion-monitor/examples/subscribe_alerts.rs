//! Subscribe to the monitor's alerts from another process.
//!
//! ```sh
//! cargo run --release --bin pipeline -- --vehicle-id 7 &   # or a deployed installation
//! cargo run --release -p adhesion-monitor --example subscribe_alerts -- 7 60
//! ```
//!
//! Opens `train/<vehicle id>/alerts` with the settings every process of the pipeline uses,
//! sleeps on a WaitSet until the monitor publishes, and prints each alert with its typed
//! kind, state, level and wheelsets, for `seconds` (default 30) or until Ctrl-C.

use std::time::{Duration, Instant};

use runtime::event_loop::{self, Flow};
use runtime::ipc::{Inlet, create_node};
use shm_types::{AdhesionAlert, Stream};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let vehicle = args.next().unwrap_or_else(|| "1".into());
    let seconds: f64 = args.next().map_or(Ok(30.0), |s| s.parse())?;
    let node = create_node("alert-subscriber")?;
    let alerts: Inlet<AdhesionAlert> = Inlet::open(&node, &vehicle, Stream::Alerts, None)?;
    println!("listening on {}", alerts.name());
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    let mut failure = None;
    // Wake on every publish, and once a second to check the time.
    event_loop::run(alerts.listener(), &[Duration::from_secs(1)], |_| {
        if let Err(e) = alerts.drain(print_alert) {
            failure = Some(e);
            return Flow::Stop;
        }
        if Instant::now() >= until {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })?;
    match failure {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

fn print_alert(a: &AdhesionAlert) {
    // The wire holds integers; the typed accessors reject values this build does not know.
    match (a.kind(), a.state(), a.level()) {
        (Ok(kind), Ok(state), Ok(level)) => println!(
            "#{} {kind} {state} level {level} at {:.1} m (span {:.1}–{:.1} m), μ {:.2}, \
             wheelsets {:?}, confidence {:.2}",
            a.id,
            a.position,
            a.span_start_m,
            a.span_end_m,
            a.mu,
            a.wheelsets(),
            a.confidence
        ),
        (kind, state, level) => eprintln!("alert #{}: {kind:?} {state:?} {level:?}", a.id),
    }
}
