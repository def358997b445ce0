//! Exact, compact number formatting: shortest text that parses back to the same f64.

/// Append the shortest round-trip representation of `v` (`NaN`, `inf`, `-inf` for non-finite).
#[inline]
pub fn push_f64(out: &mut String, v: f64) {
    if v.is_finite() {
        let mut b = ryu::Buffer::new();
        let s = b.format_finite(v);
        // ryu prints integers as "3.0"; keep that (it parses back exactly).
        out.push_str(s);
    } else if v.is_nan() {
        out.push_str("NaN");
    } else if v > 0.0 {
        out.push_str("inf");
    } else {
        out.push_str("-inf");
    }
}

/// Append an unsigned integer.
#[inline]
pub fn push_u64(out: &mut String, v: u64) {
    use std::fmt::Write;
    let _ = write!(out, "{v}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_exactly() {
        for v in [
            0.0,
            -0.0,
            1e-300,
            20e-6,
            1.0 / 3.0,
            -12345.678e9,
            f64::MAX,
            f64::MIN_POSITIVE,
        ] {
            let mut s = String::new();
            push_f64(&mut s, v);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
        }
    }
}
