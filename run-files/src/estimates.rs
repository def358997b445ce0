//! Estimates files: what the estimator publishes for each frame, one row per frame, in the
//! columns below. The row is the wire record `shm_types::ForceEstimate` without its time
//! stamps, so `estimator offline` and a pipeline run (`estimator run --record`) write the
//! same bytes for the same frames.
//!
//! Columns: `t, seq`, `F_* M_*` (N, N m), `sd_F_* sd_M_*`, the lateral creepages `xi_y_*`,
//! the 28 estimated mechanical states, `speed` (m/s), `position` (m), `health` (bit set),
//! then the smoother's output at this frame: `smoothing` (0 off, 1 filling, 2 unsmoothed,
//! 3 smoothed), `smoothing_lag` (frames), `smoothed_seq`, `smoothed_t` (the frame it
//! describes, k − lag), `smoothed_F_* smoothed_M_* smoothed_xi_y_*`, and last the route the
//! position refers to: `position_sd` (m; 0 for a frame's true position, NaN without one) and
//! `route_checksum` (of the installed route file, 0 without a route), then the onboard set's
//! radius calibration: `radius_ratio_*` (r_w (1 + k) / r0, NaN until learnt) and
//! `calibrated` (bit w: axle w converged), and its longitudinal estimate: `Fx_*` (N, + forward)
//! and `sd_Fx_*`, `xi_x_mean_*` (ξ̄_x, + traction) and `sd_xi_x_mean_*`, `axle_health_*` (bit
//! set: 1 tachometer failed, 2 torque missing, 4 not calibrated, 8 radius carried),
//! `speed_scale` (the radar's reading over the true speed, from the position fixes),
//! `tgamma_*` (Tγ, J/m; NaN where the sensor set does not observe it), and
//! `sd_Fx_bogie_front` and `sd_Fx_bogie_rear` (N: the σ of each bogie's summed F_x; a file
//! without them reads as NaN). The longitudinal names are the truth file's. `*` is a
//! wheelset, FF FR RF RR. Readers need `t`, `seq`, `F_*`, `M_*` and `xi_y_*`; the rest is optional (a file
//! without the smoothing columns reads as not smoothed).

use std::io::{BufRead, Write};

use shm_types::{ForceEstimate, N_BOGIES, SmoothedForces, SmoothingStatus};
use vehicle_model::body::{N_MECH, N_WHEELSETS, Wheelset, mechanical_state_names};

use crate::error::{FileError, Problem};
use crate::number::{push_f64, push_u64};
use crate::table::TableReader;

fn per_wheelset(prefix: &str) -> [String; N_WHEELSETS] {
    Wheelset::ALL.map(|w| format!("{prefix}_{}", w.name()))
}

/// Column names of an estimates file.
pub fn estimate_columns() -> Vec<String> {
    let mut c = vec!["t".to_string(), "seq".into()];
    for p in ["F", "M", "sd_F", "sd_M", "xi_y"] {
        c.extend(per_wheelset(p));
    }
    c.extend(mechanical_state_names());
    c.extend(["speed", "position", "health"].map(String::from));
    c.extend(["smoothing", "smoothing_lag", "smoothed_seq", "smoothed_t"].map(String::from));
    for p in ["smoothed_F", "smoothed_M", "smoothed_xi_y"] {
        c.extend(per_wheelset(p));
    }
    c.extend(["position_sd", "route_checksum"].map(String::from));
    c.extend(per_wheelset("radius_ratio"));
    c.push("calibrated".into());
    for p in ["Fx", "sd_Fx", "xi_x_mean", "sd_xi_x_mean", "axle_health"] {
        c.extend(per_wheelset(p));
    }
    c.push("speed_scale".into());
    c.extend(per_wheelset("tgamma"));
    c.extend(BOGIE_FORCE_SD.map(String::from));
    c
}

/// The columns of [`shm_types::LongitudinalEstimate::bogie_force_sd`].
const BOGIE_FORCE_SD: [&str; N_BOGIES] = ["sd_Fx_bogie_front", "sd_Fx_bogie_rear"];

/// Append one estimate as a CSV row (with newline), exact round-trip numbers.
pub fn push_row(out: &mut String, e: &ForceEstimate) {
    push_f64(out, e.t);
    out.push(',');
    push_u64(out, e.seq);
    let groups = [&e.force, &e.moment, &e.force_sd, &e.moment_sd, &e.creepage];
    for &v in groups.into_iter().flatten() {
        out.push(',');
        push_f64(out, v);
    }
    for &v in e.states.iter().chain([&e.speed, &e.position]) {
        out.push(',');
        push_f64(out, v);
    }
    let s = &e.smoothed;
    for n in [e.health as u64, s.status as u64, s.lag as u64, s.seq] {
        out.push(',');
        push_u64(out, n);
    }
    out.push(',');
    push_f64(out, s.t);
    for &v in [&s.force, &s.moment, &s.creepage].into_iter().flatten() {
        out.push(',');
        push_f64(out, v);
    }
    out.push(',');
    push_f64(out, e.position_sd);
    out.push(',');
    push_u64(out, e.route_checksum);
    for &v in &e.longitudinal.radius_ratio {
        out.push(',');
        push_f64(out, v);
    }
    let l = &e.longitudinal;
    out.push(',');
    push_u64(out, u64::from(l.calibrated));
    for &v in [&l.force, &l.force_sd, &l.creepage, &l.creepage_sd]
        .into_iter()
        .flatten()
    {
        out.push(',');
        push_f64(out, v);
    }
    for &h in &l.axle_health {
        out.push(',');
        push_u64(out, u64::from(h));
    }
    for &v in std::iter::once(&l.speed_scale)
        .chain(&l.wear_number)
        .chain(&l.bogie_force_sd)
    {
        out.push(',');
        push_f64(out, v);
    }
    out.push('\n');
}

/// Writes estimate rows.
pub struct EstimateWriter<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> EstimateWriter<W> {
    /// Write the header.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        writeln!(out, "{}", estimate_columns().join(","))?;
        Ok(EstimateWriter {
            out,
            line: String::with_capacity(4096),
        })
    }

    /// Write one row.
    pub fn write(&mut self, e: &ForceEstimate) -> std::io::Result<()> {
        self.line.clear();
        push_row(&mut self.line, e);
        self.out.write_all(self.line.as_bytes())
    }

    /// Flush and return the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Where the fields are in a file's rows.
#[derive(Clone, Debug)]
struct Layout {
    t: usize,
    seq: usize,
    force: [usize; N_WHEELSETS],
    moment: [usize; N_WHEELSETS],
    creepage: [usize; N_WHEELSETS],
    force_sd: Option<[usize; N_WHEELSETS]>,
    moment_sd: Option<[usize; N_WHEELSETS]>,
    states: Option<[usize; N_MECH]>,
    speed: Option<usize>,
    position: Option<usize>,
    health: Option<usize>,
    smoothing: Option<Smoothing>,
    position_sd: Option<usize>,
    route_checksum: Option<usize>,
    radius_ratio: Option<[usize; N_WHEELSETS]>,
    calibrated: Option<usize>,
    longitudinal_force: Option<[usize; N_WHEELSETS]>,
    longitudinal_force_sd: Option<[usize; N_WHEELSETS]>,
    longitudinal_creepage: Option<[usize; N_WHEELSETS]>,
    longitudinal_creepage_sd: Option<[usize; N_WHEELSETS]>,
    axle_health: Option<[usize; N_WHEELSETS]>,
    speed_scale: Option<usize>,
    wear_number: Option<[usize; N_WHEELSETS]>,
    bogie_force_sd: [Option<usize>; N_BOGIES],
}

#[derive(Clone, Debug)]
struct Smoothing {
    status: usize,
    lag: usize,
    seq: usize,
    t: usize,
    force: [usize; N_WHEELSETS],
    moment: [usize; N_WHEELSETS],
    creepage: [usize; N_WHEELSETS],
}

/// Reads an estimates file row by row into wire records (time stamps 0), with `file:line`
/// errors.
pub struct EstimateReader<R> {
    table: TableReader<R>,
    layout: Layout,
    last_t: f64,
}

impl<R: BufRead> EstimateReader<R> {
    /// Read the header; the error names the first missing column.
    pub fn new(inner: R, file: &str) -> Result<Self, FileError> {
        let table = TableReader::new(inner, file)?;
        let need = |n: &str| table.require(n);
        let per_need = |p: &str| -> Result<[usize; N_WHEELSETS], FileError> {
            let v = per_wheelset(p)
                .iter()
                .map(|n| table.require(n))
                .collect::<Result<Vec<_>, _>>()?;
            Ok([v[0], v[1], v[2], v[3]])
        };
        let per_opt = |p: &str| -> Option<[usize; N_WHEELSETS]> {
            let v: Option<Vec<usize>> = per_wheelset(p).iter().map(|n| table.index_of(n)).collect();
            v.map(|v| [v[0], v[1], v[2], v[3]])
        };
        let smoothing = match table.index_of("smoothing") {
            None => None,
            Some(status) => Some(Smoothing {
                status,
                lag: need("smoothing_lag")?,
                seq: need("smoothed_seq")?,
                t: need("smoothed_t")?,
                force: per_need("smoothed_F")?,
                moment: per_need("smoothed_M")?,
                creepage: per_need("smoothed_xi_y")?,
            }),
        };
        let layout = Layout {
            t: need("t")?,
            seq: need("seq")?,
            force: per_need("F")?,
            moment: per_need("M")?,
            creepage: per_need("xi_y")?,
            force_sd: per_opt("sd_F"),
            moment_sd: per_opt("sd_M"),
            states: mechanical_state_names()
                .iter()
                .map(|n| table.index_of(n))
                .collect::<Option<Vec<usize>>>()
                .map(|v| std::array::from_fn(|i| v[i])),
            speed: table.index_of("speed"),
            position: table.index_of("position"),
            health: table.index_of("health"),
            smoothing,
            position_sd: table.index_of("position_sd"),
            route_checksum: table.index_of("route_checksum"),
            radius_ratio: per_opt("radius_ratio"),
            calibrated: table.index_of("calibrated"),
            longitudinal_force: per_opt("Fx"),
            longitudinal_force_sd: per_opt("sd_Fx"),
            longitudinal_creepage: per_opt("xi_x_mean"),
            longitudinal_creepage_sd: per_opt("sd_xi_x_mean"),
            axle_health: per_opt("axle_health"),
            speed_scale: table.index_of("speed_scale"),
            wear_number: per_opt("tgamma"),
            bogie_force_sd: BOGIE_FORCE_SD.map(|n| table.index_of(n)),
        };
        Ok(EstimateReader {
            table,
            layout,
            last_t: f64::NEG_INFINITY,
        })
    }

    /// Whether the file has the smoother's columns.
    pub fn has_smoothing(&self) -> bool {
        self.layout.smoothing.is_some()
    }

    /// The file's name in messages.
    pub fn file(&self) -> &str {
        self.table.file()
    }

    /// The next estimate and its line; `None` at the end. Time must increase.
    pub fn next_estimate(&mut self) -> Option<Result<(u64, ForceEstimate), FileError>> {
        let l = &self.layout;
        let (line, row) = match self.table.next_row()? {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        let pick = |c: [usize; N_WHEELSETS]| c.map(|i| row[i]);
        let opt = |c: Option<[usize; N_WHEELSETS]>| c.map_or([f64::NAN; N_WHEELSETS], pick);
        let smoothed = match &l.smoothing {
            None => SmoothedForces::OFF,
            Some(s) => SmoothedForces {
                seq: row[s.seq] as u64,
                t: row[s.t],
                lag: row[s.lag] as u32,
                status: SmoothingStatus::from_wire(row[s.status] as u32)
                    .unwrap_or(SmoothingStatus::Off)
                    .to_wire(),
                force: pick(s.force),
                moment: pick(s.moment),
                creepage: pick(s.creepage),
            },
        };
        let e = ForceEstimate {
            seq: row[l.seq] as u64,
            t: row[l.t],
            speed: l.speed.map_or(f64::NAN, |i| row[i]),
            position: l.position.map_or(f64::NAN, |i| row[i]),
            force: pick(l.force),
            moment: pick(l.moment),
            force_sd: opt(l.force_sd),
            moment_sd: opt(l.moment_sd),
            creepage: pick(l.creepage),
            states: l.states.map_or([f64::NAN; N_MECH], |c| c.map(|i| row[i])),
            health: l.health.map_or(0, |i| row[i] as u32),
            smoothed,
            position_sd: l.position_sd.map_or(f64::NAN, |i| row[i]),
            route_checksum: l.route_checksum.map_or(0, |i| row[i] as u64),
            longitudinal: shm_types::LongitudinalEstimate {
                force: opt(l.longitudinal_force),
                force_sd: opt(l.longitudinal_force_sd),
                creepage: opt(l.longitudinal_creepage),
                creepage_sd: opt(l.longitudinal_creepage_sd),
                radius_ratio: opt(l.radius_ratio),
                speed_scale: l.speed_scale.map_or(f64::NAN, |i| row[i]),
                calibrated: l.calibrated.map_or(0, |i| row[i] as u32),
                axle_health: l
                    .axle_health
                    .map_or([0; N_WHEELSETS], |c| c.map(|i| row[i] as u8)),
                wear_number: opt(l.wear_number),
                bogie_force_sd: l.bogie_force_sd.map(|c| c.map_or(f64::NAN, |i| row[i])),
            },
            ..ForceEstimate::EMPTY
        };
        if e.t.is_nan() || e.t <= self.last_t {
            let problem = Problem::TimeNotIncreasing {
                t: e.t,
                previous: self.last_t,
            };
            return Some(Err(FileError::at_line(self.table.file(), line, problem)));
        }
        self.last_t = e.t;
        Some(Ok((line, e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64) -> ForceEstimate {
        let v = |i: usize| ((seq as usize * 97 + i) as f64 + 0.5).sqrt() * 1e-3;
        ForceEstimate {
            seq,
            t: seq as f64 * 1e-3,
            speed: 20.0,
            position: f64::NAN,
            force: std::array::from_fn(|i| 1e3 * v(i)),
            moment: std::array::from_fn(|i| -1e3 * v(i + 4)),
            force_sd: std::array::from_fn(|i| v(i + 8)),
            moment_sd: std::array::from_fn(|i| v(i + 12)),
            creepage: std::array::from_fn(|i| 1e-4 * v(i + 16)),
            states: std::array::from_fn(|i| v(i + 20)),
            health: 0b1001,
            longitudinal: shm_types::LongitudinalEstimate {
                force: std::array::from_fn(|i| -5e3 * v(i + 70)),
                force_sd: std::array::from_fn(|i| 100.0 * v(i + 74)),
                creepage: std::array::from_fn(|i| -1e-3 * v(i + 78)),
                creepage_sd: std::array::from_fn(|i| 1e-4 * v(i + 82)),
                axle_health: [0, 1, 2, 12],
                speed_scale: 1.0 + v(90),
                bogie_force_sd: [40.0 * v(91), 30.0 * v(92)],
                ..shm_types::LongitudinalEstimate::UNOBSERVED
            },
            smoothed: SmoothedForces {
                seq: seq.saturating_sub(15),
                t: seq.saturating_sub(15) as f64 * 1e-3,
                lag: 15,
                status: SmoothingStatus::Smoothed.to_wire(),
                force: std::array::from_fn(|i| 2e3 * v(i + 50)),
                moment: std::array::from_fn(|i| 3e3 * v(i + 54)),
                creepage: std::array::from_fn(|i| 1e-4 * v(i + 58)),
            },
            ..ForceEstimate::EMPTY
        }
    }

    fn same_bits(a: &ForceEstimate, b: &ForceEstimate) -> bool {
        let mut x = String::new();
        let mut y = String::new();
        push_row(&mut x, a);
        push_row(&mut y, b);
        x == y
    }

    #[test]
    fn a_row_reads_back_as_written() {
        let mut w = EstimateWriter::new(Vec::new()).expect("in memory");
        let rows: Vec<_> = (1..4).map(sample).collect();
        for e in &rows {
            w.write(e).expect("in memory");
        }
        let bytes = w.finish().expect("in memory");
        let mut r = EstimateReader::new(bytes.as_slice(), "e.csv").expect("header");
        assert!(r.has_smoothing());
        for want in &rows {
            let (_, got) = r.next_estimate().expect("a row").expect("valid");
            assert!(got.position.is_nan());
            assert!(same_bits(&got, want), "{got:?}\n{want:?}");
        }
        assert!(r.next_estimate().is_none());
    }

    #[test]
    fn a_file_without_smoothing_columns_reads_as_not_smoothed_and_time_must_increase() {
        let cols = estimate_columns();
        let keep = cols.iter().position(|c| c == "smoothing").expect("column");
        let mut text = cols[..keep].join(",");
        for (seq, t) in [(1, "0.001"), (2, "0.001")] {
            let mut row = String::new();
            push_row(&mut row, &sample(seq));
            let fields: Vec<&str> = row.trim_end().split(',').collect();
            text += &format!("\n{t},{}", fields[1..keep].join(","));
        }
        let mut r = EstimateReader::new(text.as_bytes(), "old.csv").expect("header");
        assert!(!r.has_smoothing());
        let (_, e) = r.next_estimate().expect("row").expect("valid");
        assert_eq!(e.smoothed.status(), SmoothingStatus::Off);
        let err = r.next_estimate().expect("row").expect_err("same time");
        assert_eq!(
            err.to_string(),
            "old.csv:3: time must increase: 0.001 s after 0.001 s"
        );
        let missing = EstimateReader::new("t,seq,F_FF\n".as_bytes(), "x.csv").err();
        assert!(missing.is_some_and(|e| e.to_string().contains("F_FR")));
    }
}
