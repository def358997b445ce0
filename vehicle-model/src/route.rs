//! A route (MODEL.md §9): the track's plan and profile by position, as the vehicle meets it.
//!
//! A route file (TOML) lists contiguous geometry segments from position 0 (tangents, circular
//! curves, and clothoid transitions in which curvature and cant ramp linearly between their
//! neighbours), gradients, speed limits, station stops and an adhesion schedule, all by
//! position along the route. `direction` says which way the train runs: `up` from 0 to the
//! end, `down` from the end to 0. [`Route`] is the checked route in the frame of travel:
//! distance travelled s from the start, curvature κ(s) positive to the left of the travelling
//! train, signed cant h(s) positive when the right rail (of the travelling train) is high.
//! Pure: the text comes from the caller.

use serde::{Deserialize, Serialize};

use crate::adhesion::AdhesionSchedule;
use crate::error::ModelError;
use crate::polach::{AdhesionLevel, CreepLaw};

/// Half the rail-centre span (m): cant h over 2 l_r = 1.5 m (MODEL.md §9).
pub const HALF_RAIL_SPAN: f64 = 0.75;
/// Gravity (m/s²).
const G: f64 = 9.81;
/// Smallest radius a route may have (m).
pub const MIN_RADIUS: f64 = 150.0;
/// Largest cant (m, EN 13803: 160 mm).
pub const MAX_CANT: f64 = 0.160;
/// Largest cant deficiency at the speed limit (m, EN 13803: 150 mm, |a_cd| ≤ 1 m/s²).
pub const MAX_CANT_DEFICIENCY: f64 = 0.150;
/// Largest route speed (m/s): the vehicle has no yaw dampers and a linear critical speed of
/// 37.2 m/s (MODEL.md §9).
pub const MAX_ROUTE_SPEED: f64 = 33.0;

/// Which way the train runs along the route's positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// From position 0 to the end.
    Up,
    /// From the end to position 0: left and right swap, gradients change sign.
    Down,
}

/// The kind of a geometry segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SegmentKind {
    /// Straight, no cant.
    Tangent,
    /// Constant radius and cant.
    Curve,
    /// Clothoid: curvature and cant ramp linearly from the previous segment's to the next's.
    Transition,
}

/// The side a curve turns to, for a train running `up`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Curvature positive.
    Left,
    /// Curvature negative.
    Right,
}

/// One geometry segment of a route file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// Tangent, curve or transition.
    pub kind: SegmentKind,
    /// Length along the track (m).
    pub length_m: f64,
    /// Radius of a curve (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// The side a curve turns to, running `up`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<Side>,
    /// Cant of a curve (mm), the outer rail raised; negative for adverse cant. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cant_mm: Option<f64>,
}

/// A stretch `[from_m, to_m)` of route positions with a value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GradientSpec {
    /// Start position (m).
    pub from_m: f64,
    /// End position (m).
    pub to_m: f64,
    /// Rise per metre running `up` (+ uphill), e.g. 0.005 for 5 ‰.
    pub rise: f64,
}

/// A speed limit over a stretch of route positions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedLimitSpec {
    /// Start position (m).
    pub from_m: f64,
    /// End position (m).
    pub to_m: f64,
    /// The limit (m/s).
    pub limit_ms: f64,
}

/// A station stop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSpec {
    /// Route position of the stopping point (m).
    pub at_m: f64,
    /// Dwell (s).
    pub dwell_s: f64,
}

/// A route file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteFile {
    /// Route id, carried by the estimates and alerts (as a checksum) and the fleet map.
    pub id: String,
    /// Which way the train runs.
    pub direction: Direction,
    /// Line speed (m/s): the limit wherever no `speed_limit` says otherwise.
    pub line_speed_ms: f64,
    /// Geometry, contiguous from position 0.
    pub segment: Vec<SegmentSpec>,
    /// Gradients; level track elsewhere.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gradient: Vec<GradientSpec>,
    /// Speed limits below the line speed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub speed_limit: Vec<SpeedLimitSpec>,
    /// Station stops between the start and the end (the train starts at rest at its start
    /// and stops at its end).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stop: Vec<StopSpec>,
    /// The creep law the adhesion levels follow (MODEL.md §12): `table1` when absent.
    #[serde(default)]
    pub creep_law: CreepLaw,
    /// Adhesion by route position (running `up`; the schedule's positions are route positions).
    pub adhesion: AdhesionSchedule,
}

/// A piece of geometry in the frame of travel: κ and h linear in s over `[s0, s1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Piece {
    s0: f64,
    s1: f64,
    kappa0: f64,
    kappa1: f64,
    cant0: f64,
    cant1: f64,
    /// Heading ∫κ ds at s0 (rad).
    heading0: f64,
    /// Lateral position of the centreline at s0 relative to the start tangent (m,
    /// small angles: ∫ heading ds).
    lateral0: f64,
    /// dκ/ds and dh/ds over the piece ([`Piece::slope`]).
    dk: f64,
    dh: f64,
}

impl Piece {
    fn slope(&self) -> (f64, f64) {
        let l = self.s1 - self.s0;
        if l > 0.0 {
            (
                (self.kappa1 - self.kappa0) / l,
                (self.cant1 - self.cant0) / l,
            )
        } else {
            (0.0, 0.0)
        }
    }
}

/// One segment of a route, for scoring and reports by section.
#[derive(Clone, Debug, PartialEq)]
pub struct RouteSection {
    /// Its index in the route file (from 0).
    pub index: usize,
    /// Tangent, transition or curve.
    pub kind: SegmentKind,
    /// Route positions of its ends (m, `from_m` < `to_m`).
    pub from_m: f64,
    /// See `from_m`.
    pub to_m: f64,
    /// Radius of a curve (m).
    pub radius_m: Option<f64>,
}

impl RouteSection {
    /// A short name: index, kind and a curve's radius, e.g. `02-curve-R800`.
    pub fn name(&self) -> String {
        let kind = match self.kind {
            SegmentKind::Tangent => "tangent",
            SegmentKind::Transition => "transition",
            SegmentKind::Curve => "curve",
        };
        match self.radius_m {
            Some(r) => format!("{:02}-{kind}-R{r:.0}", self.index),
            None => format!("{:02}-{kind}", self.index),
        }
    }
}

/// The track where the vehicle is, in the frame of travel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackPoint {
    /// Curvature κ (1/m), positive to the left.
    pub curvature: f64,
    /// dκ/ds (1/m²).
    pub curvature_rate: f64,
    /// Signed cant h (m), positive when the right rail is high.
    pub cant: f64,
    /// dh/ds (m/m).
    pub cant_rate: f64,
    /// Rise per metre travelled (+ uphill).
    pub gradient: f64,
    /// Heading of the tangent relative to the start (rad): ∫κ ds.
    pub heading: f64,
    /// Lateral position of the centreline relative to the start tangent (m): ∫ heading ds.
    pub lateral: f64,
}

impl TrackPoint {
    /// Cant-deficiency acceleration a_cd = V² κ − g h / (2 l_r) at speed `v` (m/s²).
    pub fn cant_deficiency_acceleration(&self, v: f64) -> f64 {
        v * v * self.curvature - G * self.cant / (2.0 * HALF_RAIL_SPAN)
    }
}

/// A stretch of travel distance with a value.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Stretch {
    s0: f64,
    s1: f64,
    value: f64,
}

/// A station stop in the frame of travel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stop {
    /// Distance from the start (m).
    pub s: f64,
    /// Dwell (s).
    pub dwell_s: f64,
}

/// A checked route, in the frame of travel.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    file: RouteFile,
    length: f64,
    pieces: Vec<Piece>,
    gradients: Vec<Stretch>,
    limits: Vec<Stretch>,
    stops: Vec<Stop>,
    checksum: u32,
}

/// Names of the built-in routes.
pub const ROUTE_PRESETS: &[&str] = &["demo", "line"];

fn check_finite(key: String, v: f64, what: &str) -> Result<(), ModelError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ModelError::invalid(
            key,
            format!("{what} must be a finite number"),
        ))
    }
}

/// Check a list of stretches: each within the route, from < to, in order, not overlapping.
fn check_stretches(table: &str, stretches: &[(f64, f64)], length: f64) -> Result<(), ModelError> {
    let mut last_end = 0.0;
    for (i, &(from, to)) in stretches.iter().enumerate() {
        check_finite(format!("{table}[{i}].from_m"), from, "the start")?;
        check_finite(format!("{table}[{i}].to_m"), to, "the end")?;
        if from < 0.0 || to > length + 1e-9 {
            return Err(ModelError::invalid(
                format!("{table}[{i}]"),
                format!("{from} m to {to} m lies off the route (0 to {length} m)"),
            ));
        }
        if to <= from {
            return Err(ModelError::invalid(
                format!("{table}[{i}].to_m"),
                format!("must be beyond from_m ({from} m), got {to} m"),
            ));
        }
        if from < last_end {
            return Err(ModelError::invalid(
                format!("{table}[{i}].from_m"),
                format!(
                    "stretches must be in order and not overlap: starts at {from} m, before the previous one ends ({last_end} m)"
                ),
            ));
        }
        last_end = to;
    }
    Ok(())
}

impl RouteFile {
    /// Parse a route file. Errors name the segment (`segment[3]`) and field.
    pub fn from_toml(text: &str) -> Result<Self, ModelError> {
        toml::from_str(text).map_err(ModelError::toml)
    }

    /// The file as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a route serialises")
    }

    /// Length of the route (m): the sum of its segments.
    pub fn length(&self) -> f64 {
        self.segment.iter().map(|s| s.length_m).sum()
    }

    /// Signed (κ, h) of segment `i` running `up` where it is constant: tangents and curves.
    fn constant_geometry(&self, i: usize) -> Option<(f64, f64)> {
        let seg = &self.segment[i];
        match seg.kind {
            SegmentKind::Tangent => Some((0.0, 0.0)),
            SegmentKind::Curve => {
                let sign = match seg.side? {
                    Side::Left => 1.0,
                    Side::Right => -1.0,
                };
                let kappa = sign / seg.radius_m?;
                // The outer rail raised: the right one in a left curve (h > 0).
                let cant = sign * seg.cant_mm.unwrap_or(0.0) / 1000.0;
                Some((kappa, cant))
            }
            SegmentKind::Transition => None,
        }
    }

    /// Check every field; errors name the table, its index and the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.id.trim().is_empty() {
            return Err(ModelError::invalid("id", "must not be empty"));
        }
        check_finite("line_speed_ms".into(), self.line_speed_ms, "the line speed")?;
        if !(self.line_speed_ms > 0.0 && self.line_speed_ms <= MAX_ROUTE_SPEED) {
            return Err(ModelError::invalid(
                "line_speed_ms",
                format!(
                    "must be in (0, {MAX_ROUTE_SPEED}] m/s (the vehicle's critical speed is 37.2 m/s), got {}",
                    self.line_speed_ms
                ),
            ));
        }
        if self.segment.is_empty() {
            return Err(ModelError::invalid(
                "segment",
                "a route needs at least one segment",
            ));
        }
        for (i, seg) in self.segment.iter().enumerate() {
            let key = |f: &str| format!("segment[{i}].{f}");
            check_finite(key("length_m"), seg.length_m, "the length")?;
            if seg.length_m <= 0.0 {
                return Err(ModelError::invalid(
                    key("length_m"),
                    format!("must be > 0 m, got {}", seg.length_m),
                ));
            }
            match seg.kind {
                SegmentKind::Curve => {
                    let Some(r) = seg.radius_m else {
                        return Err(ModelError::invalid(
                            key("radius_m"),
                            "a curve needs a radius",
                        ));
                    };
                    check_finite(key("radius_m"), r, "the radius")?;
                    if r < MIN_RADIUS {
                        return Err(ModelError::invalid(
                            key("radius_m"),
                            format!("must be at least {MIN_RADIUS} m, got {r} m"),
                        ));
                    }
                    if seg.side.is_none() {
                        return Err(ModelError::invalid(
                            key("side"),
                            "a curve needs a side: left or right",
                        ));
                    }
                    let cant = seg.cant_mm.unwrap_or(0.0);
                    check_finite(key("cant_mm"), cant, "the cant")?;
                    if cant.abs() > MAX_CANT * 1000.0 {
                        return Err(ModelError::invalid(
                            key("cant_mm"),
                            format!(
                                "|cant| must be at most {} mm (EN 13803), got {cant} mm",
                                MAX_CANT * 1000.0
                            ),
                        ));
                    }
                }
                SegmentKind::Tangent | SegmentKind::Transition => {
                    for (field, given) in [
                        ("radius_m", seg.radius_m.is_some()),
                        ("side", seg.side.is_some()),
                        ("cant_mm", seg.cant_mm.is_some()),
                    ] {
                        if given {
                            return Err(ModelError::invalid(
                                key(field),
                                "only a curve has one (a transition ramps between its neighbours)",
                            ));
                        }
                    }
                }
            }
        }
        for (i, seg) in self.segment.iter().enumerate() {
            if seg.kind == SegmentKind::Transition {
                let before = i.checked_sub(1).map(|j| self.segment[j].kind);
                let after = self.segment.get(i + 1).map(|s| s.kind);
                if before == Some(SegmentKind::Transition) || after == Some(SegmentKind::Transition)
                {
                    return Err(ModelError::invalid(
                        format!("segment[{i}].kind"),
                        "a transition needs a tangent or curve on each side, not another transition",
                    ));
                }
            }
        }
        let length = self.length();
        let gradients: Vec<_> = self.gradient.iter().map(|g| (g.from_m, g.to_m)).collect();
        check_stretches("gradient", &gradients, length)?;
        for (i, g) in self.gradient.iter().enumerate() {
            check_finite(format!("gradient[{i}].rise"), g.rise, "the rise")?;
            if g.rise.abs() > 0.04 {
                return Err(ModelError::invalid(
                    format!("gradient[{i}].rise"),
                    format!("|rise| must be at most 0.04 (40 ‰), got {}", g.rise),
                ));
            }
        }
        let limits: Vec<_> = self
            .speed_limit
            .iter()
            .map(|l| (l.from_m, l.to_m))
            .collect();
        check_stretches("speed_limit", &limits, length)?;
        for (i, l) in self.speed_limit.iter().enumerate() {
            check_finite(
                format!("speed_limit[{i}].limit_ms"),
                l.limit_ms,
                "the limit",
            )?;
            if !(l.limit_ms > 0.0 && l.limit_ms <= self.line_speed_ms) {
                return Err(ModelError::invalid(
                    format!("speed_limit[{i}].limit_ms"),
                    format!(
                        "must be in (0, line_speed_ms = {}] m/s, got {}",
                        self.line_speed_ms, l.limit_ms
                    ),
                ));
            }
        }
        let mut last = 0.0;
        for (i, s) in self.stop.iter().enumerate() {
            check_finite(format!("stop[{i}].at_m"), s.at_m, "the position")?;
            check_finite(format!("stop[{i}].dwell_s"), s.dwell_s, "the dwell")?;
            if s.at_m <= 0.0 || s.at_m >= length {
                return Err(ModelError::invalid(
                    format!("stop[{i}].at_m"),
                    format!(
                        "{} m is off the route's inside (0 to {length} m, both ends are stops already)",
                        s.at_m
                    ),
                ));
            }
            if s.at_m <= last {
                return Err(ModelError::invalid(
                    format!("stop[{i}].at_m"),
                    "stops must be in increasing position",
                ));
            }
            if !(0.0..=600.0).contains(&s.dwell_s) {
                return Err(ModelError::invalid(
                    format!("stop[{i}].dwell_s"),
                    format!("must be in [0, 600] s, got {}", s.dwell_s),
                ));
            }
            last = s.at_m;
        }
        self.adhesion.validate()?;
        // Cant deficiency at the speed limit over every curve (and cant excess at rest).
        let mut s0 = 0.0;
        for (i, seg) in self.segment.iter().enumerate() {
            if let Some((kappa, cant)) = self.constant_geometry(i)
                && kappa != 0.0
            {
                let v = self.limit_over(s0, s0 + seg.length_m);
                let deficiency =
                    v * v * kappa.abs() * 2.0 * HALF_RAIL_SPAN / G - cant * kappa.signum();
                if deficiency > MAX_CANT_DEFICIENCY + 1e-9 {
                    return Err(ModelError::invalid(
                        format!("segment[{i}]"),
                        format!(
                            "cant deficiency {:.0} mm at {v} m/s exceeds {} mm (EN 13803, |a_cd| ≤ 1 m/s²): lower the speed limit or raise the cant",
                            deficiency * 1000.0,
                            MAX_CANT_DEFICIENCY * 1000.0
                        ),
                    ));
                }
            }
            s0 += seg.length_m;
        }
        Ok(())
    }

    /// The lowest speed limit over route positions `[from, to]` (m/s).
    fn limit_over(&self, from: f64, to: f64) -> f64 {
        self.speed_limit
            .iter()
            .filter(|l| l.from_m < to && l.to_m > from)
            .map(|l| l.limit_ms)
            .fold(self.line_speed_ms, f64::min)
    }
}

/// A 32-bit FNV-1a checksum of the route's TOML, so that estimates and alerts can say which
/// route they were judged on.
fn checksum(text: &str) -> u32 {
    text.bytes().fold(0x811c_9dc5u32, |h, b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    })
}

impl Route {
    /// A checked route from its file.
    pub fn new(mut file: RouteFile) -> Result<Self, ModelError> {
        file.adhesion.creep_law = file.creep_law;
        file.validate()?;
        let length = file.length();
        let n = file.segment.len();
        // Route-position geometry, running up.
        let mut ends = Vec::with_capacity(n);
        let mut s0 = 0.0;
        for (i, seg) in file.segment.iter().enumerate() {
            let (start, end) = match file.constant_geometry(i) {
                Some(g) => (g, g),
                None => {
                    let before = i.checked_sub(1).and_then(|j| file.constant_geometry(j));
                    let after = file.constant_geometry(i + 1).filter(|_| i + 1 < n);
                    (before.unwrap_or((0.0, 0.0)), after.unwrap_or((0.0, 0.0)))
                }
            };
            ends.push((s0, s0 + seg.length_m, start, end));
            s0 += seg.length_m;
        }
        // The frame of travel.
        let (sign, pieces_up): (f64, Vec<_>) = match file.direction {
            Direction::Up => (1.0, ends),
            Direction::Down => (
                -1.0,
                ends.into_iter()
                    .rev()
                    .map(|(a, b, start, end)| (length - b, length - a, end, start))
                    .collect(),
            ),
        };
        let mut pieces = Vec::with_capacity(n);
        let (mut heading, mut lateral) = (0.0, 0.0);
        for (a, b, (k0, h0), (k1, h1)) in pieces_up {
            let mut p = Piece {
                s0: a,
                s1: b,
                kappa0: sign * k0,
                kappa1: sign * k1,
                cant0: sign * h0,
                cant1: sign * h1,
                heading0: heading,
                lateral0: lateral,
                dk: 0.0,
                dh: 0.0,
            };
            (p.dk, p.dh) = p.slope();
            let l = b - a;
            let dk = p.dk;
            heading += p.kappa0 * l + dk * l * l / 2.0;
            lateral += p.heading0 * l + p.kappa0 * l * l / 2.0 + dk * l * l * l / 6.0;
            pieces.push(p);
        }
        let to_travel = |from: f64, to: f64| match file.direction {
            Direction::Up => (from, to),
            Direction::Down => (length - to, length - from),
        };
        let mut gradients: Vec<Stretch> = file
            .gradient
            .iter()
            .map(|g| {
                let (s0, s1) = to_travel(g.from_m, g.to_m);
                Stretch {
                    s0,
                    s1,
                    value: sign * g.rise,
                }
            })
            .collect();
        gradients.sort_by(|a, b| a.s0.total_cmp(&b.s0));
        let mut limits: Vec<Stretch> = file
            .speed_limit
            .iter()
            .map(|l| {
                let (s0, s1) = to_travel(l.from_m, l.to_m);
                Stretch {
                    s0,
                    s1,
                    value: l.limit_ms,
                }
            })
            .collect();
        limits.sort_by(|a, b| a.s0.total_cmp(&b.s0));
        let mut stops: Vec<Stop> = file
            .stop
            .iter()
            .map(|s| Stop {
                s: match file.direction {
                    Direction::Up => s.at_m,
                    Direction::Down => length - s.at_m,
                },
                dwell_s: s.dwell_s,
            })
            .collect();
        stops.sort_by(|a, b| a.s.total_cmp(&b.s));
        let checksum = checksum(&file.to_toml());
        Ok(Route {
            file,
            length,
            pieces,
            gradients,
            limits,
            stops,
            checksum,
        })
    }

    /// Parse and check a route file.
    pub fn from_toml(text: &str) -> Result<Self, ModelError> {
        Route::new(RouteFile::from_toml(text)?)
    }

    /// A built-in route ([`ROUTE_PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, ModelError> {
        Route::new(RouteFile::preset(name)?)
    }

    /// The file it was built from.
    pub fn file(&self) -> &RouteFile {
        &self.file
    }

    /// The route id.
    pub fn id(&self) -> &str {
        &self.file.id
    }

    /// Length (m).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// FNV-1a checksum of the route's canonical TOML.
    pub fn checksum(&self) -> u32 {
        self.checksum
    }

    /// The route position (m) at distance `s` travelled from the start.
    pub fn position(&self, s: f64) -> f64 {
        match self.file.direction {
            Direction::Up => s,
            Direction::Down => self.length - s,
        }
    }

    /// The route's segments as sections, in route-position order.
    pub fn sections(&self) -> Vec<RouteSection> {
        let mut from = 0.0;
        self.file
            .segment
            .iter()
            .enumerate()
            .map(|(index, seg)| {
                let s = RouteSection {
                    index,
                    kind: seg.kind,
                    from_m: from,
                    to_m: from + seg.length_m,
                    radius_m: seg.radius_m,
                };
                from = s.to_m;
                s
            })
            .collect()
    }

    /// The distance from the start (m) at route position `position`: the inverse of
    /// [`Route::position`].
    pub fn distance_at(&self, position: f64) -> f64 {
        match self.file.direction {
            Direction::Up => position,
            Direction::Down => self.length - position,
        }
    }

    /// The gradient at distance `s` from the start (+ uphill in the direction of travel).
    pub fn gradient(&self, s: f64) -> f64 {
        self.gradients
            .iter()
            .find(|g| g.s0 <= s && s < g.s1)
            .map_or(0.0, |g| g.value)
    }

    /// The track at distance `s` from the start (m); beyond either end the end's tangent.
    pub fn at(&self, s: f64) -> TrackPoint {
        TrackPoint {
            gradient: self.gradient(s),
            ..self.alignment_at(s)
        }
    }

    /// [`Route::at`] without looking up the gradient (`gradient` is NaN): the curvature,
    /// cant, heading and offset that the per-body geometry needs several times per RK4 stage.
    pub fn alignment_at(&self, s: f64) -> TrackPoint {
        let mut search = usize::MAX;
        self.alignment_near(s, &mut search)
    }

    /// [`Route::alignment_at`] searching from the piece index `piece` (and leaving there the
    /// one found; `usize::MAX`: search the whole route): the bodies of a vehicle lie a few
    /// metres apart, almost always on the same piece, so each after the first costs a
    /// comparison instead of a search.
    pub fn alignment_near(&self, s: f64, piece: &mut usize) -> TrackPoint {
        let n = self.pieces.len();
        let mut i = if *piece > n {
            self.pieces.partition_point(|p| p.s1 <= s)
        } else {
            *piece
        };
        // The first piece with s1 > s, as `partition_point` finds it.
        while i > 0 && self.pieces[i - 1].s1 > s {
            i -= 1;
        }
        while i < n && self.pieces[i].s1 <= s {
            i += 1;
        }
        *piece = i;
        let gradient = f64::NAN;
        let Some(p) = self.pieces.get(i) else {
            let last = self.pieces[n - 1];
            let l = last.s1 - last.s0;
            let dk = last.dk;
            let heading = last.heading0 + last.kappa0 * l + dk * l * l / 2.0;
            let lateral = last.lateral0
                + last.heading0 * l
                + last.kappa0 * l * l / 2.0
                + dk * l * l * l / 6.0
                + heading * (s - last.s1);
            return TrackPoint {
                curvature: last.kappa1,
                curvature_rate: 0.0,
                cant: last.cant1,
                cant_rate: 0.0,
                gradient,
                heading,
                lateral,
            };
        };
        let u = (s - p.s0).max(0.0);
        let (dk, dh) = (p.dk, p.dh);
        let before_start = s < p.s0;
        let heading = p.heading0 + p.kappa0 * u + dk * u * u / 2.0;
        let lateral = if before_start {
            p.lateral0 + p.heading0 * (s - p.s0)
        } else {
            p.lateral0 + p.heading0 * u + p.kappa0 * u * u / 2.0 + dk * u * u * u / 6.0
        };
        TrackPoint {
            curvature: p.kappa0 + dk * u,
            curvature_rate: if before_start { 0.0 } else { dk },
            cant: p.cant0 + dh * u,
            cant_rate: if before_start { 0.0 } else { dh },
            gradient,
            heading,
            lateral,
        }
    }

    /// The speed limit at distance `s` (m/s).
    pub fn speed_limit(&self, s: f64) -> f64 {
        self.limits
            .iter()
            .find(|l| l.s0 <= s && s < l.s1)
            .map_or(self.file.line_speed_ms, |l| l.value)
    }

    /// The lowest speed limit over `[s0, s1]` (m/s).
    pub fn speed_limit_over(&self, s0: f64, s1: f64) -> f64 {
        self.limits
            .iter()
            .filter(|l| l.s0 < s1 && l.s1 > s0)
            .map(|l| l.value)
            .fold(self.file.line_speed_ms, f64::min)
    }

    /// The intermediate station stops, in the order met; the end of the route is the last
    /// stop.
    pub fn stops(&self) -> &[Stop] {
        &self.stops
    }

    /// The adhesion schedule, by route position ([`Route::position`]), its levels under the
    /// route's creep law.
    pub fn adhesion(&self) -> &AdhesionSchedule {
        &self.file.adhesion
    }

    /// The route with another adhesion schedule (`--schedule`), under the route's creep law.
    pub fn with_adhesion(&self, adhesion: AdhesionSchedule) -> Result<Self, ModelError> {
        Route::new(RouteFile {
            adhesion,
            ..self.file.clone()
        })
    }

    /// The creep law of the route's adhesion levels.
    pub fn creep_law(&self) -> CreepLaw {
        self.file.creep_law
    }

    /// The route under another creep law (`--creep-law`).
    pub fn with_creep_law(&self, creep_law: CreepLaw) -> Result<Self, ModelError> {
        Route::new(RouteFile {
            creep_law,
            ..self.file.clone()
        })
    }

    /// The largest |a_cd| over the route's curves at their speed limits (m/s²).
    pub fn max_cant_deficiency_acceleration(&self) -> f64 {
        self.pieces
            .iter()
            .filter(|p| p.kappa0 == p.kappa1 && p.kappa0 != 0.0)
            .map(|p| {
                let v = self.speed_limit_over(p.s0, p.s1);
                self.at((p.s0 + p.s1) / 2.0)
                    .cant_deficiency_acceleration(v)
                    .abs()
            })
            .fold(0.0, f64::max)
    }
}

/// Segments, in order: (kind, length m, radius m, side, cant mm).
type Geometry<'a> = &'a [(SegmentKind, f64, f64, Side, f64)];

fn segments(g: Geometry<'_>) -> Vec<SegmentSpec> {
    g.iter()
        .map(|&(kind, length_m, radius, side, cant)| match kind {
            SegmentKind::Curve => SegmentSpec {
                kind,
                length_m,
                radius_m: Some(radius),
                side: Some(side),
                cant_mm: Some(cant),
            },
            _ => SegmentSpec {
                kind,
                length_m,
                radius_m: None,
                side: None,
                cant_mm: None,
            },
        })
        .collect()
}

impl RouteFile {
    /// A built-in route file ([`ROUTE_PRESETS`]):
    /// - `demo`, about 90 s over 1.6 km: a start from a station, a transition into an 800 m
    ///   curve with 80 mm cant run at 25 m/s (a_cd ≈ 0.26 m/s²), a wet section, and a
    ///   braking stop whose last 300 m lie on a low-adhesion (leaf-fall) patch;
    /// - `line`, about 10 minutes over 12 km: six curves of 400–3000 m with transitions and
    ///   cant (cant deficiencies up to about 0.8 m/s²), two intermediate stops, speeds up to
    ///   33 m/s, wet sections, a low-adhesion patch in a braking zone and a very-low patch on
    ///   a curve.
    pub fn preset(name: &str) -> Result<Self, ModelError> {
        use SegmentKind::{Curve, Tangent, Transition};
        use Side::{Left, Right};
        let change = |at: f64, level: AdhesionLevel| crate::adhesion::AdhesionChange {
            at,
            to: crate::adhesion::Adhesion::Level(level),
        };
        match name {
            "demo" => Ok(RouteFile {
                creep_law: CreepLaw::Table1,
                id: "demo".into(),
                direction: Direction::Up,
                line_speed_ms: 25.0,
                segment: segments(&[
                    (Tangent, 400.0, 0.0, Left, 0.0),
                    (Transition, 80.0, 0.0, Left, 0.0),
                    (Curve, 500.0, 800.0, Left, 80.0),
                    (Transition, 80.0, 0.0, Left, 0.0),
                    (Tangent, 540.0, 0.0, Left, 0.0),
                ]),
                gradient: vec![GradientSpec {
                    from_m: 1100.0,
                    to_m: 1600.0,
                    rise: -0.002,
                }],
                speed_limit: Vec::new(),
                stop: Vec::new(),
                adhesion: AdhesionSchedule {
                    creep_law: Default::default(),
                    initial: crate::adhesion::Adhesion::Level(AdhesionLevel::Dry),
                    transition: 20.0,
                    changes: vec![
                        change(700.0, AdhesionLevel::Wet),
                        change(1000.0, AdhesionLevel::Dry),
                        change(1300.0, AdhesionLevel::Low),
                    ],
                },
            }),
            "line" => Ok(RouteFile {
                creep_law: CreepLaw::Table1,
                id: "line".into(),
                direction: Direction::Up,
                line_speed_ms: 33.0,
                segment: segments(&[
                    (Tangent, 700.0, 0.0, Left, 0.0),
                    (Transition, 90.0, 0.0, Left, 0.0),
                    (Curve, 450.0, 1200.0, Left, 100.0),
                    (Transition, 90.0, 0.0, Left, 0.0),
                    (Tangent, 800.0, 0.0, Left, 0.0),
                    (Transition, 70.0, 0.0, Left, 0.0),
                    (Curve, 300.0, 400.0, Right, 150.0),
                    (Transition, 70.0, 0.0, Left, 0.0),
                    (Tangent, 1230.0, 0.0, Left, 0.0),
                    (Transition, 120.0, 0.0, Left, 0.0),
                    (Curve, 900.0, 3000.0, Right, 40.0),
                    (Transition, 120.0, 0.0, Left, 0.0),
                    (Tangent, 1000.0, 0.0, Left, 0.0),
                    (Transition, 100.0, 0.0, Left, 0.0),
                    (Curve, 600.0, 1000.0, Left, 45.0),
                    (Transition, 100.0, 0.0, Left, 0.0),
                    (Tangent, 1360.0, 0.0, Left, 0.0),
                    (Transition, 80.0, 0.0, Left, 0.0),
                    (Curve, 400.0, 600.0, Right, 130.0),
                    (Transition, 80.0, 0.0, Left, 0.0),
                    (Tangent, 1100.0, 0.0, Left, 0.0),
                    (Transition, 110.0, 0.0, Left, 0.0),
                    (Curve, 700.0, 2000.0, Left, 60.0),
                    (Transition, 110.0, 0.0, Left, 0.0),
                    (Tangent, 1200.0, 0.0, Left, 0.0),
                ]),
                gradient: vec![
                    GradientSpec {
                        from_m: 2000.0,
                        to_m: 4500.0,
                        rise: 0.004,
                    },
                    GradientSpec {
                        from_m: 7500.0,
                        to_m: 9500.0,
                        rise: -0.005,
                    },
                ],
                speed_limit: vec![
                    SpeedLimitSpec {
                        from_m: 1900.0,
                        to_m: 2600.0,
                        limit_ms: 22.0,
                    },
                    SpeedLimitSpec {
                        from_m: 7700.0,
                        to_m: 8700.0,
                        limit_ms: 27.0,
                    },
                ],
                stop: vec![
                    StopSpec {
                        at_m: 3600.0,
                        dwell_s: 30.0,
                    },
                    StopSpec {
                        at_m: 7000.0,
                        dwell_s: 30.0,
                    },
                ],
                adhesion: AdhesionSchedule {
                    creep_law: Default::default(),
                    initial: crate::adhesion::Adhesion::Level(AdhesionLevel::Dry),
                    transition: 20.0,
                    changes: vec![
                        change(1000.0, AdhesionLevel::Wet),
                        change(1700.0, AdhesionLevel::Dry),
                        // Leaf fall in the braking zone of the first stop.
                        change(3250.0, AdhesionLevel::Low),
                        change(3650.0, AdhesionLevel::Dry),
                        change(5200.0, AdhesionLevel::Wet),
                        change(6200.0, AdhesionLevel::Dry),
                        // On the 600 m curve.
                        change(8300.0, AdhesionLevel::VeryLow),
                        change(8560.0, AdhesionLevel::Dry),
                        change(10300.0, AdhesionLevel::Wet),
                    ],
                },
            }),
            _ => Err(ModelError::UnknownPreset {
                kind: "route",
                name: name.to_string(),
                known: ROUTE_PRESETS.join(", "),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::speed_plan::{PlanLimits, SpeedPlan};

    const MASS: f64 = 32_000.0;

    fn curves(r: &RouteFile) -> Vec<&SegmentSpec> {
        r.segment
            .iter()
            .filter(|s| s.kind == SegmentKind::Curve)
            .collect()
    }

    #[test]
    fn the_demo_route_is_what_the_main_job_needs() {
        let r = Route::preset("demo").unwrap();
        assert_eq!(r.length(), 1600.0);
        let curve = r.at(700.0);
        assert!((curve.curvature - 1.0 / 800.0).abs() < 1e-12);
        assert!((curve.cant - 0.080).abs() < 1e-12);
        let a_cd = curve.cant_deficiency_acceleration(25.0);
        assert!((a_cd - 0.258).abs() < 0.001, "{a_cd}");
        let plan = SpeedPlan::new(&r, PlanLimits::service(MASS));
        let t = plan.run_time();
        assert!((80.0..=100.0).contains(&t), "{t} s");
        assert!(
            (plan.speed(700.0) - 25.0).abs() < 1e-9,
            "the curve at line speed"
        );
        // The braking stop: the low-adhesion patch covers its last 300 m.
        let low = r
            .adhesion()
            .changes
            .iter()
            .find(|c| c.to == crate::adhesion::Adhesion::Level(AdhesionLevel::Low))
            .unwrap();
        assert_eq!(r.length() - low.at, 300.0);
        assert!(plan.speed(low.at) < 25.0, "braking has begun on the patch");
    }

    #[test]
    fn the_line_route_has_six_curves_two_stops_and_ten_minutes() {
        let f = RouteFile::preset("line").unwrap();
        let r = Route::new(f.clone()).unwrap();
        assert!((11_000.0..13_000.0).contains(&r.length()), "{}", r.length());
        let c = curves(&f);
        assert_eq!(c.len(), 6);
        for s in &c {
            let radius = s.radius_m.unwrap();
            assert!((400.0..=3000.0).contains(&radius));
        }
        assert_eq!(r.stops().len(), 2);
        let a = r.max_cant_deficiency_acceleration();
        assert!((0.7..=0.85).contains(&a), "largest a_cd {a}");
        let plan = SpeedPlan::new(&r, PlanLimits::service(MASS));
        assert!((plan.top_speed() - 33.0).abs() < 1e-9);
        let t = plan.run_time();
        assert!((540.0..=660.0).contains(&t), "{t} s");
        // The very-low patch lies on a curve.
        let vl = f
            .adhesion
            .changes
            .iter()
            .find(|c| c.to == crate::adhesion::Adhesion::Level(AdhesionLevel::VeryLow))
            .unwrap();
        assert!(r.at(vl.at + f.adhesion.transition).curvature.abs() > 0.0);
    }

    #[test]
    fn curvature_and_cant_are_continuous_and_heading_and_offset_integrate_them() {
        let r = Route::preset("line").unwrap();
        let ds = 0.05;
        let (mut heading, mut lateral) = (0.0, 0.0);
        let mut prev = r.at(0.0);
        let mut s = 0.0;
        while s < r.length() - ds {
            let next = r.at(s + ds);
            // Within a ramp's slope (a jump of a curve's κ, 1/3000 m at least, is far more).
            let dk = prev.curvature_rate.abs().max(next.curvature_rate.abs()) * ds;
            let dh = prev.cant_rate.abs().max(next.cant_rate.abs()) * ds;
            assert!(
                (next.curvature - prev.curvature).abs() <= 1.001 * dk + 1e-12,
                "κ jumps at {s} m"
            );
            assert!(
                (next.cant - prev.cant).abs() <= 1.001 * dh + 1e-12,
                "h jumps at {s} m"
            );
            lateral += (prev.heading + next.heading) / 2.0 * ds;
            heading += (prev.curvature + next.curvature) / 2.0 * ds;
            prev = next;
            s += ds;
        }
        assert!(
            (heading - prev.heading).abs() < 1e-6,
            "{heading} vs {}",
            prev.heading
        );
        assert!(
            (lateral - prev.lateral).abs() < 1e-3 * prev.lateral.abs().max(1.0),
            "{lateral} vs {}",
            prev.lateral
        );
        // A curve's versine: the offset of a point c ahead from the tangent is κ c²/2.
        let (a, c) = (r.at(1000.0), 8.0);
        let b = r.at(1000.0 + c);
        let versine = b.lateral - a.lateral - a.heading * c;
        assert!((versine - a.curvature * c * c / 2.0).abs() < 1e-9);
    }

    #[test]
    fn running_down_mirrors_the_route() {
        let up = RouteFile::preset("line").unwrap();
        let down = Route::new(RouteFile {
            direction: Direction::Down,
            ..up.clone()
        })
        .unwrap();
        let up = Route::new(up).unwrap();
        let l = up.length();
        for s in [10.0, 800.0, 2300.0, 4000.0, 6300.0, 8400.0, 11_000.0] {
            let (u, d) = (up.at(s), down.at(l - s));
            assert!((u.curvature + d.curvature).abs() < 1e-12, "κ at {s}");
            assert!((u.cant + d.cant).abs() < 1e-12, "h at {s}");
            assert!((u.gradient + d.gradient).abs() < 1e-12, "gradient at {s}");
            assert_eq!(up.speed_limit(s), down.speed_limit(l - s - 1e-9));
            assert_eq!(down.position(l - s), s);
        }
        let stops: Vec<f64> = down.stops().iter().map(|s| l - s.s).rev().collect();
        let want: Vec<f64> = up.stops().iter().map(|s| s.s).collect();
        assert_eq!(stops, want);
    }

    #[test]
    fn a_route_round_trips_through_toml_and_its_checksum_follows_the_content() {
        let f = RouteFile::preset("demo").unwrap();
        let back = RouteFile::from_toml(&f.to_toml()).unwrap();
        assert_eq!(back, f);
        let a = Route::new(f.clone()).unwrap();
        let b = Route::new(RouteFile {
            line_speed_ms: 24.0,
            ..f
        })
        .unwrap();
        assert_ne!(a.checksum(), b.checksum());
        assert_eq!(a.checksum(), Route::preset("demo").unwrap().checksum());
    }

    /// The error of the demo route with one edit, as text.
    fn error_of(edit: impl FnOnce(&mut RouteFile)) -> String {
        let mut f = RouteFile::preset("demo").unwrap();
        edit(&mut f);
        let shown = format!("{f:?}");
        match Route::new(f) {
            Ok(_) => panic!("accepted: {shown}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn bad_routes_are_refused_naming_the_segment_and_field() {
        let cases: Vec<(String, &str)> = vec![
            (
                error_of(|f| f.segment[2].radius_m = Some(120.0)),
                "segment[2].radius_m",
            ),
            (
                error_of(|f| f.segment[2].cant_mm = Some(180.0)),
                "segment[2].cant_mm",
            ),
            (
                error_of(|f| f.segment[2].cant_mm = Some(-80.0)),
                "key `segment[2]`: cant deficiency",
            ),
            (
                error_of(|f| f.segment[2].radius_m = None),
                "segment[2].radius_m",
            ),
            (
                error_of(|f| f.segment[1].cant_mm = Some(10.0)),
                "segment[1].cant_mm",
            ),
            (
                error_of(|f| f.segment[0].length_m = -5.0),
                "segment[0].length_m",
            ),
            (
                error_of(|f| f.segment[4].kind = SegmentKind::Transition),
                "segment[3].kind",
            ),
            (
                error_of(|f| {
                    f.speed_limit = vec![
                        SpeedLimitSpec {
                            from_m: 500.0,
                            to_m: 900.0,
                            limit_ms: 20.0,
                        },
                        SpeedLimitSpec {
                            from_m: 100.0,
                            to_m: 300.0,
                            limit_ms: 20.0,
                        },
                    ]
                }),
                "speed_limit[1].from_m",
            ),
            (
                error_of(|f| {
                    f.gradient.push(GradientSpec {
                        from_m: 1200.0,
                        to_m: 1300.0,
                        rise: 0.001,
                    })
                }),
                "gradient[1].from_m",
            ),
            (
                error_of(|f| {
                    f.speed_limit.push(SpeedLimitSpec {
                        from_m: 0.0,
                        to_m: 100.0,
                        limit_ms: -3.0,
                    })
                }),
                "speed_limit[0].limit_ms",
            ),
            (
                error_of(|f| {
                    f.stop.push(StopSpec {
                        at_m: 2500.0,
                        dwell_s: 30.0,
                    })
                }),
                "stop[0].at_m",
            ),
            (error_of(|f| f.line_speed_ms = 40.0), "line_speed_ms"),
            (error_of(|f| f.id = " ".into()), "id"),
        ];
        for (error, want) in cases {
            assert!(error.contains(want), "`{error}` does not name {want}");
        }
        // A missing field: TOML names it (and its line).
        let text = RouteFile::preset("demo")
            .unwrap()
            .to_toml()
            .replace("line_speed_ms = 25.0\n", "");
        let e = Route::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("line_speed_ms"), "{e}");
        let e = Route::preset("mainline").unwrap_err().to_string();
        assert!(e.contains("demo, line"), "{e}");
    }
}
