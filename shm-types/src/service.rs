//! Service names and buffer settings every process of the pipeline opens them with.

/// The kinds of service.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Sensor frames.
    Frames,
    /// Force estimates.
    Estimates,
    /// Alerts.
    Alerts,
    /// Segment summaries of the judgements on a route.
    Summaries,
}

impl Stream {
    /// The last part of the service name.
    pub const fn name(self) -> &'static str {
        match self {
            Stream::Frames => "frames",
            Stream::Estimates => "estimates",
            Stream::Alerts => "alerts",
            Stream::Summaries => "summaries",
        }
    }
}

/// Service name of a stream for a vehicle: `train/<vehicle id>/frames|estimates|alerts`.
/// The publish–subscribe service and its wake-up event service share the name.
pub fn service_name(vehicle_id: &str, stream: Stream) -> String {
    format!("train/{vehicle_id}/{}", stream.name())
}

/// Buffer settings every process uses for a service (they must agree to open it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServiceSettings {
    /// Samples each subscriber can hold: at 1 kHz, 4096 frames is 4 s of stall.
    pub subscriber_buffer: usize,
    /// Most publishers (a restarted process may briefly overlap its dead predecessor).
    pub max_publishers: usize,
    /// Most subscribers (monitors, recorders, tests).
    pub max_subscribers: usize,
    /// Most nodes.
    pub max_nodes: usize,
    /// Samples the publisher keeps and delivers to a subscriber that connects later (at most
    /// the subscriber buffer): 0 for the 1 kHz streams; the alerts keep theirs, so the fleet
    /// uplink, restarted, receives what was raised while it was down.
    pub history: usize,
}

/// The default settings of a stream.
pub const fn settings(stream: Stream) -> ServiceSettings {
    match stream {
        Stream::Frames | Stream::Estimates => ServiceSettings {
            subscriber_buffer: 4096,
            max_publishers: 2,
            max_subscribers: 8,
            max_nodes: 16,
            history: 0,
        },
        Stream::Alerts => ServiceSettings {
            subscriber_buffer: 256,
            max_publishers: 2,
            max_subscribers: 8,
            max_nodes: 16,
            history: 128,
        },
        // One every 100 m: 256 is 25 km of route, the history 6 km (what a restarted uplink
        // gets of what passed while it was down).
        Stream::Summaries => ServiceSettings {
            subscriber_buffer: 256,
            max_publishers: 2,
            max_subscribers: 8,
            max_nodes: 16,
            history: 64,
        },
    }
}
