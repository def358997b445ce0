//! Topic names: `creepforce/<fleet>/<vehicle>/<channel>`.

/// What a topic carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Alert events, vehicle → map.
    Alerts,
    /// Per-100 m adhesion summaries, vehicle → map.
    Summary,
    /// The uplink's state and counters; its last will is `offline`. Vehicle → map.
    Status,
    /// The highest event stored, per vehicle, map → vehicle (retained).
    Ack,
}

impl Channel {
    /// Every channel.
    pub const ALL: [Channel; 4] = [
        Channel::Alerts,
        Channel::Summary,
        Channel::Status,
        Channel::Ack,
    ];

    /// The last level of the topic.
    pub const fn name(self) -> &'static str {
        match self {
            Channel::Alerts => "alerts",
            Channel::Summary => "summary",
            Channel::Status => "status",
            Channel::Ack => "ack",
        }
    }

    /// The channel of a topic level.
    pub fn from_name(s: &str) -> Option<Self> {
        Channel::ALL.into_iter().find(|c| c.name() == s)
    }
}

/// The topics of one vehicle.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    /// The fleet.
    pub fleet: String,
    /// The vehicle id.
    pub vehicle: String,
}

impl Topics {
    /// The topics of `vehicle` in `fleet`.
    pub fn new(fleet: &str, vehicle: &str) -> Self {
        Topics {
            fleet: fleet.into(),
            vehicle: vehicle.into(),
        }
    }

    /// `creepforce/<fleet>/<vehicle>/<channel>`.
    pub fn topic(&self, channel: Channel) -> String {
        format!(
            "creepforce/{}/{}/{}",
            self.fleet,
            self.vehicle,
            channel.name()
        )
    }
}

/// The filter of one channel of every vehicle of a fleet: `creepforce/<fleet>/+/<channel>`.
/// A map instance that serves part of the fleet subscribes to narrower filters instead
/// (docs/fleet.md).
pub fn fleet_filter(fleet: &str, channel: Channel) -> String {
    format!("creepforce/{fleet}/+/{}", channel.name())
}

/// The fleet, vehicle and channel of a topic; `None` when it is not one of ours.
pub fn parse_topic(topic: &str) -> Option<(&str, &str, Channel)> {
    let mut parts = topic.split('/');
    let (root, fleet, vehicle, channel) =
        (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if root != "creepforce" || parts.next().is_some() || fleet.is_empty() || vehicle.is_empty() {
        return None;
    }
    Some((fleet, vehicle, Channel::from_name(channel)?))
}

/// A broker address `HOST:PORT` (the host may be a name, an IPv4 address or `[IPv6]`).
pub fn parse_broker(s: &str) -> Result<(String, u16), String> {
    let (host, port) = s
        .rsplit_once(':')
        .ok_or_else(|| format!("`{s}` is not HOST:PORT"))?;
    let port = port
        .parse::<u16>()
        .map_err(|_| format!("`{port}` in `{s}` is not a port"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(format!("`{s}` has no host"));
    }
    Ok((host.to_owned(), port))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broker_addresses_parse() {
        assert_eq!(
            parse_broker("127.0.0.1:1883"),
            Ok(("127.0.0.1".into(), 1883))
        );
        assert_eq!(parse_broker("[::1]:8883"), Ok(("::1".into(), 8883)));
        assert!(parse_broker("broker").is_err());
        assert!(parse_broker("broker:port").is_err());
        assert!(parse_broker(":1883").is_err());
    }

    #[test]
    fn topics_round_trip() {
        let t = Topics::new("north", "317");
        for c in Channel::ALL {
            assert_eq!(parse_topic(&t.topic(c)), Some(("north", "317", c)));
        }
        assert_eq!(
            fleet_filter("north", Channel::Ack),
            "creepforce/north/+/ack"
        );
        for bad in [
            "creepforce/north/317",
            "creepforce/north/317/alerts/x",
            "other/north/317/alerts",
            "creepforce//317/alerts",
            "creepforce/north/317/nonsense",
        ] {
            assert_eq!(parse_topic(bad), None, "{bad}");
        }
    }
}
