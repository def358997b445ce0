//! Opening the pipeline's streams: a publish–subscribe service paired with an event service of
//! the same name, so that a publish wakes the subscriber's WaitSet (publishing alone wakes
//! nobody). All processes open them with the same [`shm_types::ServiceSettings`].

use core::fmt::Debug;
use core::time::Duration;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use shm_types::{ServiceSettings, Stream, service_name, settings};

/// An IPC setup or transfer failure, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct IpcError(pub String);

fn err(context: &str, e: impl Debug) -> IpcError {
    IpcError(format!("{context}: {e:?}"))
}

/// Create this process's iceoryx2 node. Dead nodes of crashed processes are cleaned up
/// here (iceoryx2's default on node creation).
pub fn create_node(name: &str) -> Result<Node<ipc::Service>, IpcError> {
    // iceoryx2 warns on every start that no config file was loaded; keep errors only unless
    // IOX2_LOG_LEVEL says otherwise.
    set_log_level_from_env_or(LogLevel::Error);
    let node_name = NodeName::new(name).map_err(|e| err("node name", e))?;
    NodeBuilder::new()
        .name(&node_name)
        .create::<ipc::Service>()
        .map_err(|e| err("creating the iceoryx2 node", e))
}

/// The stream's settings with the subscriber buffer of the installation.
fn sized(stream: Stream, subscriber_buffer: Option<usize>) -> ServiceSettings {
    let mut s = settings(stream);
    if let Some(n) = subscriber_buffer {
        s.subscriber_buffer = n.max(1);
    }
    s.history = s.history.min(s.subscriber_buffer);
    s
}

fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
    s: ServiceSettings,
) -> Result<PortFactory<ipc::Service, T, ()>, IpcError> {
    let service_name = ServiceName::new(name).map_err(|e| err(name, e))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(s.subscriber_buffer)
        .history_size(s.history)
        .max_publishers(s.max_publishers)
        .max_subscribers(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .open_or_create()
        .map_err(|e| err(&format!("opening service {name}"), e))
}

/// The publish–subscribe service of a stream, opened with the settings every process of
/// the pipeline uses, but without its wake-up event service: for a test that needs a
/// publisher that notifies nobody. The pipeline itself opens streams with [`Outlet`] and
/// [`Inlet`].
pub fn stream_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    vehicle: &str,
    stream: Stream,
    subscriber_buffer: Option<usize>,
) -> Result<PortFactory<ipc::Service, T, ()>, IpcError> {
    pubsub::<T>(
        node,
        &service_name(vehicle, stream),
        sized(stream, subscriber_buffer),
    )
}

fn event(
    node: &Node<ipc::Service>,
    name: &str,
    s: ServiceSettings,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IpcError> {
    let service_name = ServiceName::new(name).map_err(|e| err(name, e))?;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(s.max_publishers + 2)
        .max_listeners(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .open_or_create()
        .map_err(|e| err(&format!("opening event service {name}"), e))
}

/// How a publisher treats a subscriber whose buffer is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backpressure {
    /// Discard the sample for that subscriber (counted by the caller): a live source never
    /// blocks on a slow consumer.
    Live,
    /// Wait until every subscriber has room: a replay loses nothing, and the wait reaches
    /// back to its source.
    Lossless,
}

/// The publishing end of a stream.
///
/// It keeps one publisher for its whole life; the backpressure is a flag its backpressure
/// handler reads on every full subscriber buffer. (Replacing the publisher to change the
/// strategy, as an earlier version did, opens a new connection to every subscriber that a
/// subscriber only attaches to on its next receive; until then iceoryx2 discards what
/// overflows it as "no connected receiver", even when lossless. CI caught it: 2 estimates of
/// a 60 001-frame lossless replay not delivered to a slow reader.)
pub struct Outlet<T: Debug + ZeroCopySend + 'static> {
    service: PortFactory<ipc::Service, T, ()>,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    lossless: Arc<AtomicBool>,
    name: String,
}

fn publisher<T: Debug + ZeroCopySend + 'static>(
    service: &PortFactory<ipc::Service, T, ()>,
    name: &str,
    lossless: Arc<AtomicBool>,
) -> Result<Publisher<ipc::Service, T, ()>, IpcError> {
    service
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .set_backpressure_handler(move |_: &BackpressureInfo| {
            if lossless.load(Ordering::Relaxed) {
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardData
            }
        })
        .create()
        .map_err(|e| err(&format!("creating a publisher on {name}"), e))
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Outlet<T> {
    /// Open the stream for publishing. `subscriber_buffer`: samples a subscriber holds unread
    /// (`None`: the stream's default; every process must agree).
    pub fn open(
        node: &Node<ipc::Service>,
        vehicle: &str,
        stream: Stream,
        subscriber_buffer: Option<usize>,
        backpressure: Backpressure,
    ) -> Result<Self, IpcError> {
        let name = service_name(vehicle, stream);
        let s = sized(stream, subscriber_buffer);
        let service = pubsub::<T>(node, &name, s)?;
        let lossless = Arc::new(AtomicBool::new(backpressure == Backpressure::Lossless));
        let publisher = publisher(&service, &name, lossless.clone())?;
        let notifier = event(node, &name, s)?
            .notifier_builder()
            .create()
            .map_err(|e| err(&format!("creating a notifier on {name}"), e))?;
        Ok(Outlet {
            service,
            publisher,
            notifier,
            lossless,
            name,
        })
    }

    /// The backpressure in force.
    pub fn backpressure(&self) -> Backpressure {
        if self.lossless.load(Ordering::Relaxed) {
            Backpressure::Lossless
        } else {
            Backpressure::Live
        }
    }

    /// Switch the backpressure (a stage downstream of a replay follows its source). The same
    /// publisher and its connections stay; the next full subscriber buffer is waited for or
    /// discarded accordingly.
    pub fn set_backpressure(&mut self, backpressure: Backpressure) {
        self.lossless
            .store(backpressure == Backpressure::Lossless, Ordering::Relaxed);
    }

    /// Publish a copy of `value` and wake the subscribers. Returns how many subscribers got it.
    pub fn send(&self, value: T) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| err(&format!("loan on {}", self.name), e))?;
        let delivered = sample
            .write_payload(value)
            .send()
            .map_err(|e| err(&format!("send on {}", self.name), e))?;
        self.notifier
            .notify()
            .map_err(|e| err(&format!("notify on {}", self.name), e))?;
        Ok(delivered)
    }

    /// Connect subscribers that came since the last send, delivering the stream's history to
    /// them: for a publisher that sends rarely (the alerts), so a late subscriber gets what
    /// it missed without waiting for the next event.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.publisher
            .update_connections()
            .map_err(|e| err(&format!("connecting subscribers to {}", self.name), e))
    }

    /// Subscribers currently connected to the stream.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Wait until at least `n` subscribers are connected (checked every 10 ms), or until
    /// `timeout` or a termination signal. Returns whether they came.
    pub fn wait_for_subscribers(
        &self,
        node: &Node<ipc::Service>,
        n: usize,
        timeout: Duration,
    ) -> bool {
        let start = std::time::Instant::now();
        while self.subscribers() < n {
            if start.elapsed() > timeout || node.wait(Duration::from_millis(10)).is_err() {
                return false;
            }
        }
        let _ = self.publisher.update_connections();
        true
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// The subscribing end of a stream.
pub struct Inlet<T: Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    name: String,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inlet<T> {
    /// Open the stream for receiving, with the stream's full subscriber buffer
    /// (`subscriber_buffer` samples; `None`: the stream's default).
    pub fn open(
        node: &Node<ipc::Service>,
        vehicle: &str,
        stream: Stream,
        subscriber_buffer: Option<usize>,
    ) -> Result<Self, IpcError> {
        let name = service_name(vehicle, stream);
        let s = sized(stream, subscriber_buffer);
        // The listener first: a publisher starts sending as soon as it sees the subscriber,
        // and a notify reaches only the listeners that exist when it is sent. Opened the
        // other way round, a replay could fill the whole buffer in the gap (at ~300 000
        // frames/s it takes 14 ms; a 50 ms stall there hung 5 runs of 5), then block with
        // every wake-up gone: a deadlock.
        let listener = event(node, &name, s)?
            .listener_builder()
            .create()
            .map_err(|e| err(&format!("creating a listener on {name}"), e))?;
        let subscriber = pubsub::<T>(node, &name, s)?
            .subscriber_builder()
            .buffer_size(s.subscriber_buffer)
            .create()
            .map_err(|e| err(&format!("creating a subscriber on {name}"), e))?;
        Ok(Inlet {
            subscriber,
            listener,
            name,
        })
    }

    /// The listener to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Take every pending wake-up, then every sample received, in order.
    pub fn drain(&self, mut on_sample: impl FnMut(&T)) -> Result<usize, IpcError> {
        let _ = self.listener.try_wait(|_| {});
        let mut n = 0;
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    n += 1;
                    on_sample(sample.payload());
                }
                Ok(None) => return Ok(n),
                Err(e) => return Err(err(&format!("receive on {}", self.name), e)),
            }
        }
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }
}
