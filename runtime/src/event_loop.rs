//! The loop a process sleeps in: a WaitSet woken by an inlet's notifications and by up to
//! 32 periodic ticks, until the handler stops it or SIGINT/SIGTERM arrives.

use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::ipc::IpcError;

/// Why the loop woke.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// The inlet was notified.
    pub data: bool,
    /// Bit i set when tick i fired.
    ticks: u32,
}

impl Wake {
    /// Whether tick `i` (its index in the `ticks` given to [`run`]) fired.
    pub fn tick(&self, i: usize) -> bool {
        self.ticks & (1 << i) != 0
    }

    /// Whether anything fired.
    pub fn any(&self) -> bool {
        self.data || self.ticks != 0
    }
}

/// What the handler wants next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Keep waiting.
    Continue,
    /// Leave the loop.
    Stop,
}

/// Sleep on `listener` and the `ticks` (periods), calling `on_wake` at every wake-up, until it
/// returns [`Flow::Stop`] or a termination signal arrives.
pub fn run(
    listener: &Listener<ipc::Service>,
    ticks: &[Duration],
    mut on_wake: impl FnMut(Wake) -> Flow,
) -> Result<(), IpcError> {
    assert!(ticks.len() <= 32, "at most 32 ticks");
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| IpcError(format!("creating the WaitSet: {e:?}")))?;
    let data = waitset
        .attach_notification(listener)
        .map_err(|e| IpcError(format!("attaching the listener to the WaitSet: {e:?}")))?;
    let guards = ticks
        .iter()
        .map(|d| {
            waitset
                .attach_interval(*d)
                .map_err(|e| IpcError(format!("attaching a {d:?} tick to the WaitSet: {e:?}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    waitset
        .wait_and_process(|id| {
            let mut ticks = 0u32;
            for (i, g) in guards.iter().enumerate() {
                if id.has_event_from(g) {
                    ticks |= 1 << i;
                }
            }
            let wake = Wake {
                data: id.has_event_from(&data),
                ticks,
            };
            match on_wake(wake) {
                Flow::Continue => CallbackProgression::Continue,
                Flow::Stop => CallbackProgression::Stop,
            }
        })
        .map_err(|e| IpcError(format!("waiting on the WaitSet: {e:?}")))?;
    Ok(())
}

/// Whether SIGINT or SIGTERM has arrived (for loops that spin instead of sleeping).
pub fn termination_requested() -> bool {
    iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
}
