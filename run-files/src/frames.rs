//! Sensor frame files: `t,seq,<channels…>[,speed][,position]`, one row per frame.
//!
//! Channels are named `<quantity>_<body>` (`y_FF`, `ydot_FF`, … for `full-state`; `ay_FF`,
//! `yawrate_FF`, … for `inertial`; those and `omega_FF`, …, `v_ground`, `ax_V`,
//! `odo_position` for `onboard`) and may come in any order. The set is the smallest whose
//! channels include every channel column. Its lateral channels must all be there; the onboard
//! set's longitudinal ones may be missing (a source with fewer sensors): they are invalid in
//! every frame and [`FrameLayout::missing_channels`] names them. A channel value of `NaN`,
//! `inf`, `-inf` or an empty field marks that channel invalid in that frame; any other
//! non-number is an error. Time and seq must increase strictly. Onboard files have no
//! `speed` or `position` column: the vehicle does not know them.

use std::io::{BufRead, Write};

use vehicle_model::sensors::{Frame, MAX_CHANNELS, SensorSet};

use crate::error::{FileError, Problem};
use crate::lines::LineReader;
use crate::number::{push_f64, push_u64};

/// One frame as read from a file, with the line it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameRecord {
    /// Line of the file (0 when not from a file).
    pub line: u64,
    /// The frame.
    pub frame: Frame,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Field {
    Time,
    Seq,
    Speed,
    Position,
    Channel(usize),
}

/// The column layout of a frames file, from its header.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameLayout {
    /// The sensor set the channels belong to.
    pub sensors: SensorSet,
    names: Vec<String>,
    fields: Vec<Field>,
    missing: Vec<String>,
}

impl FrameLayout {
    /// Interpret a header line.
    pub fn from_header(header: &str, file: &str) -> Result<Self, FileError> {
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let columns: Vec<&String> = names
            .iter()
            .filter(|n| !matches!(n.as_str(), "t" | "seq" | "speed" | "position"))
            .collect();
        let matching = |s: &SensorSet| {
            let channels = s.channel_names();
            columns.iter().filter(|c| channels.contains(c)).count()
        };
        // The smallest set holding every channel column; else the one holding most of them
        // (its unknown column is then the error).
        let sensors = SensorSet::ALL
            .into_iter()
            .filter(|s| matching(s) == columns.len() && !columns.is_empty())
            .min_by_key(|s| s.n_channels())
            .or_else(|| {
                SensorSet::ALL
                    .into_iter()
                    .filter(|s| matching(s) > 0)
                    .max_by_key(|s| matching(s))
            })
            .ok_or_else(|| {
                FileError::at_line(
                    file,
                    1,
                    Problem::Header(
                        "no sensor channel columns (expected y_FF, ydot_FF, … or ay_FF, yawrate_FF, …)".into(),
                    ),
                )
            })?;
        let channels = sensors.channel_names();
        let mut fields = Vec::with_capacity(names.len());
        for (i, n) in names.iter().enumerate() {
            let f = match n.as_str() {
                "t" => Field::Time,
                "seq" => Field::Seq,
                "speed" => Field::Speed,
                "position" => Field::Position,
                other => match channels.iter().position(|c| c == other) {
                    Some(k) => Field::Channel(k),
                    None => {
                        return Err(FileError::at_field(
                            file,
                            1,
                            i + 1,
                            n,
                            Problem::Header(format!(
                                "unknown column for the {} sensor set",
                                sensors.name()
                            )),
                        ));
                    }
                },
            };
            if fields.contains(&f) {
                return Err(FileError::at_field(
                    file,
                    1,
                    i + 1,
                    n,
                    Problem::Header("duplicate column".into()),
                ));
            }
            fields.push(f);
        }
        let mut missing: Vec<&str> = Vec::new();
        for (f, name) in [(Field::Time, "t"), (Field::Seq, "seq")] {
            if !fields.contains(&f) {
                missing.push(name);
            }
        }
        let mut optional_missing = Vec::new();
        for (k, c) in channels.iter().enumerate() {
            if !fields.contains(&Field::Channel(k)) {
                if k < sensors.lateral_channels() {
                    missing.push(c);
                } else {
                    optional_missing.push(c.clone());
                }
            }
        }
        if !missing.is_empty() {
            return Err(FileError::at_line(
                file,
                1,
                Problem::Header(format!("missing columns: {}", missing.join(", "))),
            ));
        }
        Ok(FrameLayout {
            sensors,
            names,
            fields,
            missing: optional_missing,
        })
    }

    /// The set's channels the file has no column for (invalid in every frame).
    pub fn missing_channels(&self) -> &[String] {
        &self.missing
    }

    /// Parse one data row. The record's seq/t ordering is not checked here.
    pub fn parse_row(
        &self,
        text: &str,
        line: u64,
        terminated: bool,
        file: &str,
    ) -> Result<Frame, FileError> {
        let mut rec = Frame {
            seq: 0,
            t: f64::NAN,
            speed: f64::NAN,
            position: f64::NAN,
            values: [0.0; MAX_CHANNELS],
            valid: 0,
        };
        let mut count = 0;
        for (i, raw) in text.split(',').enumerate() {
            count += 1;
            let Some(&field) = self.fields.get(i) else {
                continue;
            };
            let s = raw.trim();
            let err = |p: Problem| FileError::at_field(file, line, i + 1, &self.names[i], p);
            match field {
                Field::Seq => {
                    rec.seq = s
                        .parse::<u64>()
                        .map_err(|_| err(Problem::NotANumber(clip(s))))?;
                }
                Field::Time => {
                    let v: f64 = s.parse().map_err(|_| err(Problem::NotANumber(clip(s))))?;
                    if !v.is_finite() {
                        return Err(err(Problem::NotFinite(clip(s))));
                    }
                    rec.t = v;
                }
                Field::Speed | Field::Position => {
                    let v = if s.is_empty() {
                        f64::NAN
                    } else {
                        s.parse().map_err(|_| err(Problem::NotANumber(clip(s))))?
                    };
                    if field == Field::Speed {
                        rec.speed = v;
                    } else {
                        rec.position = v;
                    }
                }
                Field::Channel(k) => {
                    let v: f64 = if s.is_empty() {
                        f64::NAN
                    } else {
                        s.parse().map_err(|_| err(Problem::NotANumber(clip(s))))?
                    };
                    if v.is_finite() {
                        rec.values[k] = v;
                        rec.valid |= 1 << k;
                    } else {
                        rec.values[k] = f64::NAN;
                    }
                }
            }
        }
        if count != self.fields.len() {
            return Err(FileError::at_line(
                file,
                line,
                Problem::FieldCount {
                    expected: self.fields.len(),
                    found: count,
                    truncated: !terminated,
                },
            ));
        }
        Ok(rec)
    }
}

fn clip(s: &str) -> String {
    s.chars().take(40).collect()
}

/// Streams frames from a CSV file, checking every row.
pub struct FrameReader<R> {
    lines: LineReader<R>,
    file: String,
    layout: FrameLayout,
    last: Option<(u64, f64)>,
}

impl<R: BufRead> FrameReader<R> {
    /// Read and check the header. `file` names the input in errors.
    pub fn new(inner: R, file: &str) -> Result<Self, FileError> {
        let mut lines = LineReader::new(inner, file);
        let layout = match lines.next_line() {
            None => return Err(FileError::at_line(file, 0, Problem::Empty)),
            Some(Err(e)) => return Err(e),
            Some(Ok(l)) if l.text.trim().is_empty() => {
                return Err(FileError::at_line(file, 1, Problem::Empty));
            }
            Some(Ok(l)) => FrameLayout::from_header(l.text, file)?,
        };
        Ok(FrameReader {
            lines,
            file: file.to_string(),
            layout,
            last: None,
        })
    }

    /// The sensor set of the file.
    pub fn sensors(&self) -> SensorSet {
        self.layout.sensors
    }

    /// The set's channels the file has no column for (invalid in every frame).
    pub fn missing_channels(&self) -> &[String] {
        self.layout.missing_channels()
    }

    /// What to tell the user about the missing channels, naming the file; `None` when every
    /// channel has its column.
    pub fn missing_report(&self) -> Option<String> {
        let missing = self.missing_channels();
        (!missing.is_empty()).then(|| {
            format!(
                "{}: {} frames without the columns {}: those channels are invalid in every frame",
                self.file,
                self.sensors().name(),
                missing.join(", ")
            )
        })
    }

    /// The next frame. After an error the reader can go on with the following line; a row
    /// in error does not count as the previous row for the ordering checks.
    pub fn next_frame(&mut self) -> Option<Result<FrameRecord, FileError>> {
        loop {
            let line = match self.lines.next_line()? {
                Ok(l) => l,
                Err(e) => return Some(Err(e)),
            };
            if line.text.trim().is_empty() {
                continue;
            }
            let file = self.file.as_str();
            let rec = match self
                .layout
                .parse_row(line.text, line.number, line.terminated, file)
            {
                Ok(r) => r,
                Err(e) => return Some(Err(e)),
            };
            if let Some((seq, t)) = self.last {
                let col = |name: &str| {
                    self.layout
                        .names
                        .iter()
                        .position(|n| n == name)
                        .unwrap_or(0)
                        + 1
                };
                if rec.t <= t {
                    return Some(Err(FileError::at_field(
                        file,
                        line.number,
                        col("t"),
                        "t",
                        Problem::TimeNotIncreasing {
                            t: rec.t,
                            previous: t,
                        },
                    )));
                }
                if rec.seq <= seq {
                    return Some(Err(FileError::at_field(
                        file,
                        line.number,
                        col("seq"),
                        "seq",
                        Problem::SeqNotIncreasing {
                            seq: rec.seq,
                            previous: seq,
                        },
                    )));
                }
            }
            self.last = Some((rec.seq, rec.t));
            return Some(Ok(FrameRecord {
                line: line.number,
                frame: rec,
            }));
        }
    }
}

impl<R: BufRead> Iterator for FrameReader<R> {
    type Item = Result<FrameRecord, FileError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame()
    }
}

/// Writes frames as CSV with the header `t,seq,<channels>,speed,position` (without
/// `speed,position` for a set whose frames do not carry them).
pub struct FrameWriter<W: Write> {
    out: W,
    sensors: SensorSet,
    line: String,
}

impl<W: Write> FrameWriter<W> {
    /// Write the header.
    pub fn new(mut out: W, sensors: SensorSet) -> std::io::Result<Self> {
        let kinematics = if sensors.carries_true_kinematics() {
            ",speed,position"
        } else {
            ""
        };
        let header = format!("t,seq,{}{kinematics}\n", sensors.channel_names().join(","));
        out.write_all(header.as_bytes())?;
        Ok(FrameWriter {
            out,
            sensors,
            line: String::with_capacity(1024),
        })
    }

    /// Write one frame; invalid channels are written as `NaN`.
    pub fn write(&mut self, f: &Frame) -> std::io::Result<()> {
        self.line.clear();
        push_f64(&mut self.line, f.t);
        self.line.push(',');
        push_u64(&mut self.line, f.seq);
        for k in 0..self.sensors.n_channels() {
            self.line.push(',');
            let v = if f.valid & (1 << k) != 0 {
                f.values[k]
            } else {
                f64::NAN
            };
            push_f64(&mut self.line, v);
        }
        if self.sensors.carries_true_kinematics() {
            self.line.push(',');
            push_f64(&mut self.line, f.speed);
            self.line.push(',');
            push_f64(&mut self.line, f.position);
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// Flush and return the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(rows: &[&str]) -> String {
        let mut s = format!(
            "t,seq,{},speed,position\n",
            SensorSet::Inertial.channel_names().join(",")
        );
        for r in rows {
            s.push_str(r);
            s.push('\n');
        }
        s
    }

    fn row(t: &str, seq: &str, fill: &str) -> String {
        let ch = vec![fill; 14].join(",");
        format!("{t},{seq},{ch},20,0")
    }

    #[test]
    fn writes_and_reads_back_exactly() {
        let values: Vec<f64> = (0..14).map(|i| (i as f64).sin() * 1e-3).collect();
        let f = Frame::new(3, 0.003, 20.0, 0.06, &values);
        let mut w = FrameWriter::new(Vec::new(), SensorSet::Inertial).unwrap();
        w.write(&f).unwrap();
        let bytes = w.finish().unwrap();
        let mut r = FrameReader::new(&bytes[..], "x").unwrap();
        let back = r.next_frame().unwrap().unwrap();
        assert_eq!(back, FrameRecord { line: 2, frame: f });
        assert_eq!(
            (back.frame.seq, back.frame.t, back.frame.valid, back.line),
            (3, 0.003, (1 << 14) - 1, 2)
        );
    }

    #[test]
    fn nan_marks_a_channel_invalid() {
        let mut r0 = row("0", "0", "1.0");
        r0 = r0.replacen("1.0", "NaN", 1);
        let text = file(&[&r0]);
        let rec = FrameReader::new(text.as_bytes(), "x")
            .unwrap()
            .next_frame()
            .unwrap()
            .unwrap();
        assert_eq!(rec.frame.valid, ((1 << 14) - 1) & !1);
    }

    #[test]
    fn errors_name_line_and_column() {
        let text = file(&[
            &row("0", "0", "1"),
            &row("0.001", "1", "1").replacen("0.001,1,1,", "0.001,1,abc,", 1),
        ]);
        let mut r = FrameReader::new(text.as_bytes(), "f.csv").unwrap();
        assert!(r.next_frame().unwrap().is_ok());
        let e = r.next_frame().unwrap().unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:3: column 3 (`ay_FF`): not a number: \"abc\""
        );

        let text = file(&[&row("0.002", "0", "1"), &row("0.001", "1", "1")]);
        let mut r = FrameReader::new(text.as_bytes(), "f.csv").unwrap();
        r.next_frame();
        let e = r.next_frame().unwrap().unwrap_err();
        assert!(
            e.to_string()
                .starts_with("f.csv:3: column 1 (`t`): time must increase"),
            "{e}"
        );

        let e = FrameReader::new("t,seq,ay_FF\n".as_bytes(), "h.csv")
            .err()
            .unwrap();
        assert!(e.to_string().contains("missing columns: yawrate_FF"), "{e}");
        let e = FrameReader::new(
            format!("{},bogus\n", file(&[]).trim_end()).as_bytes(),
            "h.csv",
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("column 19 (`bogus`)"), "{e}");
    }

    #[test]
    fn the_header_picks_the_onboard_set_and_names_its_missing_channels() {
        let values: Vec<f64> = (0..29).map(|i| i as f64 * 0.5).collect();
        let f = Frame::new(0, 0.0, f64::NAN, f64::NAN, &values);
        let mut w = FrameWriter::new(Vec::new(), SensorSet::Onboard).unwrap();
        w.write(&f).unwrap();
        let bytes = w.finish().unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(
            !text.contains("speed") && !text.contains(",position"),
            "{text}"
        );
        let mut r = FrameReader::new(&bytes[..], "o.csv").unwrap();
        assert_eq!(r.sensors(), SensorSet::Onboard);
        assert!(r.missing_channels().is_empty());
        let back = r.next_frame().unwrap().unwrap().frame;
        assert_eq!(back.valid, (1 << 29) - 1);
        assert!(back.speed.is_nan() && back.position.is_nan());
        assert_eq!(back.values[28], 14.0);

        // The inertial channels alone stay the inertial set.
        let inertial = SensorSet::Inertial.channel_names().join(",");
        let text = format!("t,seq,{inertial}\n");
        let r = FrameReader::new(text.as_bytes(), "i.csv").unwrap();
        assert_eq!(r.sensors(), SensorSet::Inertial);

        // A train without radar and odometry: onboard, those channels missing and invalid.
        let header = format!("t,seq,{inertial},omega_FF,torque_FF,wsp_FF,ax_V");
        let row = format!("0,0,{},40,-900,0,-0.5", vec!["0.1"; 14].join(","));
        let text = format!("{header}\n{row}\n");
        let mut r = FrameReader::new(text.as_bytes(), "part.csv").unwrap();
        assert_eq!(r.sensors(), SensorSet::Onboard);
        assert_eq!(r.missing_channels().len(), 11);
        assert!(r.missing_channels().contains(&"v_ground".to_string()));
        let report = r.missing_report().unwrap();
        assert!(
            report.starts_with("part.csv: onboard frames without the columns "),
            "{report}"
        );
        let f = r.next_frame().unwrap().unwrap().frame;
        assert!(f.is_valid(14) && !f.is_valid(15) && f.is_valid(27) && !f.is_valid(26));

        // Its lateral channels cannot be missing.
        let e = FrameReader::new("t,seq,ay_FF,omega_FF\n".as_bytes(), "bad.csv")
            .err()
            .unwrap();
        assert!(e.to_string().contains("missing columns: yawrate_FF"), "{e}");
        // A longitudinal channel beside the full-state set makes the reference set
        // full-state-onboard, the other longitudinal channels missing.
        let full = SensorSet::FullState.channel_names().join(",");
        let text = format!("t,seq,{full},omega_FF\n");
        let r = FrameReader::new(text.as_bytes(), "ref.csv").unwrap();
        assert_eq!(r.sensors(), SensorSet::FullStateOnboard);
        assert_eq!(r.missing_channels().len(), 14);
        // An accelerometer beside the full-state set is no set's.
        let e = FrameReader::new(format!("t,seq,{full},ay_FF\n").as_bytes(), "mix.csv")
            .err()
            .unwrap();
        assert!(e.to_string().contains("(`ay_FF`)"), "{e}");
    }
}
