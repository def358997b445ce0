//! UTC timestamps: milliseconds since the Unix epoch on the wire beside their RFC 3339 text.
//! The caller reads the clock; nothing here does.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Milliseconds since the Unix epoch of `t` (negative before 1970).
pub fn unix_ms(t: SystemTime) -> i64 {
    match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_millis() as i64,
        Err(e) => -(e.duration().as_millis() as i64),
    }
}

/// RFC 3339 text, to the millisecond, of `ms` since the Unix epoch (`1970-01-01T00:00:00.000Z`).
pub fn rfc3339_ms(ms: i64) -> String {
    let t = if ms >= 0 {
        UNIX_EPOCH + Duration::from_millis(ms as u64)
    } else {
        UNIX_EPOCH - Duration::from_millis(ms.unsigned_abs())
    };
    humantime::format_rfc3339_millis(t).to_string()
}

/// Milliseconds since the Unix epoch of RFC 3339 text; `None` if it is not one.
pub fn parse_rfc3339_ms(text: &str) -> Option<i64> {
    humantime::parse_rfc3339_weak(text).ok().map(unix_ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_round_trips_and_matches_a_known_instant() {
        // 2026-12-18T10:00:00Z is 20 805 days and 10 h after the epoch.
        let ms = (20_805 * 86_400 + 10 * 3600) * 1000 + 250;
        assert_eq!(rfc3339_ms(ms), "2026-12-18T10:00:00.250Z");
        assert_eq!(parse_rfc3339_ms(&rfc3339_ms(ms)), Some(ms));
        assert_eq!(parse_rfc3339_ms("yesterday"), None);
    }
}
