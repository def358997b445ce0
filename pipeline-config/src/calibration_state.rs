//! A process's calibration of the vehicle's axles, kept in a small TOML file from one run to
//! the next (issue #22: the calibration carried over): the estimator's rolling radii, the
//! monitor's creepage offsets against the creep law. Each process reads its own file at start,
//! when there is one, and writes it back, whole and atomically (a temporary file renamed over
//! it), at the end of a run and while it runs.
//!
//! ```toml
//! # adhesion-monitor: each motored axle's creepage offset learnt against the creep law.
//! quantity = "creepage_offset"
//!
//! [[axle]]
//! wheelset = "RF"
//! value = -1.234e-3
//! sd = 4.1e-5
//! count = 312
//!
//! [[wheel]]
//! wheelset = "FF"
//! radius_ratio = 0.992178
//! ```
//!
//! The `[[wheel]]` entries (the monitor's file) record the radius ratios r_w (1 + k) / r0 of
//! the axles the estimator had calibrated when the offsets were learnt: the wheels they belong
//! to.
//!
//! A bad file is an error naming the file, the line and the field; it is never half used.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;
use vehicle_model::{N_WHEELSETS, Wheelset};

/// What a calibration file holds per axle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationQuantity {
    /// The estimator's q_w = r_w (1 + k), the rolling radius in the radar's units (m).
    RadiusM,
    /// The monitor's δ = r0 / q_w − 1, learnt against the creep law (dimensionless).
    CreepageOffset,
}

impl CalibrationQuantity {
    /// `radius_m` or `creepage_offset`: the file's `quantity`.
    pub const fn name(self) -> &'static str {
        match self {
            CalibrationQuantity::RadiusM => "radius_m",
            CalibrationQuantity::CreepageOffset => "creepage_offset",
        }
    }

    fn comment(self) -> &'static str {
        match self {
            CalibrationQuantity::RadiusM => {
                "# estimator: each axle's rolling radius in the radar's units (m), learnt while it rolled free."
            }
            CalibrationQuantity::CreepageOffset => {
                "# adhesion-monitor: each motored axle's creepage offset r0 / q_w - 1, learnt against the creep law."
            }
        }
    }
}

/// One axle's calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxleCalibration {
    /// The value, in the file's [`CalibrationQuantity`].
    pub value: f64,
    /// Its standard deviation, in the same unit (> 0).
    pub sd: f64,
    /// Frames or windows it was learnt from (0: itself carried).
    pub count: u64,
}

/// Every axle's calibration, eq 55 order (FF, FR, RF, RR); `None` for an axle not calibrated.
pub type CalibrationState = [Option<AxleCalibration>; N_WHEELSETS];

/// What a calibration file holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationFile {
    /// Each axle's calibration.
    pub axles: CalibrationState,
    /// The radius ratios r_w (1 + k) / r0 the calibration was learnt beside, eq 55 order (NaN
    /// where none was recorded).
    pub wheels: [f64; N_WHEELSETS],
}

impl CalibrationFile {
    /// `axles` with no wheels recorded.
    pub fn of_axles(axles: CalibrationState) -> Self {
        CalibrationFile {
            axles,
            wheels: [f64::NAN; N_WHEELSETS],
        }
    }
}

/// A calibration file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationStateError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML, or not of the layout.
    #[error("{file}: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// The parser's message (with its line and column).
        message: String,
    },
    /// A field with a bad value.
    #[error("{file}:{line}: `{field}`: {problem}")]
    Invalid {
        /// The file.
        file: String,
        /// Its line (1-based).
        line: usize,
        /// The field (`axle[2].sd`).
        field: String,
        /// What is wrong.
        problem: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileLayout {
    quantity: Spanned<String>,
    #[serde(default)]
    axle: Vec<AxleLayout>,
    #[serde(default)]
    wheel: Vec<WheelLayout>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WheelLayout {
    wheelset: Spanned<String>,
    radius_ratio: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AxleLayout {
    wheelset: Spanned<String>,
    value: Spanned<f64>,
    sd: Spanned<f64>,
    #[serde(default)]
    count: u64,
}

/// Parse a calibration file's `text` (named `file` in errors), which must hold `quantity`.
pub fn parse_calibration_state(
    text: &str,
    file: &str,
    quantity: CalibrationQuantity,
) -> Result<CalibrationFile, CalibrationStateError> {
    let layout: FileLayout = toml::from_str(text).map_err(|e| CalibrationStateError::Syntax {
        file: file.to_string(),
        message: e.to_string().trim_end().replace('\n', " "),
    })?;
    let invalid = |span: std::ops::Range<usize>, field: String, problem: String| {
        CalibrationStateError::Invalid {
            file: file.to_string(),
            line: text[..span.start.min(text.len())].matches('\n').count() + 1,
            field,
            problem,
        }
    };
    if layout.quantity.get_ref() != quantity.name() {
        return Err(invalid(
            layout.quantity.span(),
            "quantity".into(),
            format!(
                "`{}`, but this process keeps `{}`",
                layout.quantity.get_ref(),
                quantity.name()
            ),
        ));
    }
    let wheelset = |name: &Spanned<String>, field: String| {
        Wheelset::ALL
            .into_iter()
            .find(|w| w.name() == name.get_ref())
            .ok_or_else(|| {
                invalid(
                    name.span(),
                    field,
                    format!("`{}` is not FF, FR, RF or RR", name.get_ref()),
                )
            })
    };
    let mut state: CalibrationState = [None; N_WHEELSETS];
    for (k, a) in layout.axle.iter().enumerate() {
        let w = wheelset(&a.wheelset, format!("axle[{k}].wheelset"))?;
        let (value, sd) = (*a.value.get_ref(), *a.sd.get_ref());
        let value_ok = match quantity {
            CalibrationQuantity::RadiusM => value.is_finite() && value > 0.0,
            CalibrationQuantity::CreepageOffset => value.is_finite() && value.abs() < 0.1,
        };
        if !value_ok {
            let range = match quantity {
                CalibrationQuantity::RadiusM => "finite and > 0 m",
                CalibrationQuantity::CreepageOffset => "finite and within ±0.1",
            };
            return Err(invalid(
                a.value.span(),
                format!("axle[{k}].value"),
                format!("{value}: must be {range}"),
            ));
        }
        if !(sd.is_finite() && sd > 0.0) {
            return Err(invalid(
                a.sd.span(),
                format!("axle[{k}].sd"),
                format!("{sd}: must be finite and > 0"),
            ));
        }
        if state[w.index()].is_some() {
            return Err(invalid(
                a.wheelset.span(),
                format!("axle[{k}].wheelset"),
                format!("{} appears twice", w.name()),
            ));
        }
        state[w.index()] = Some(AxleCalibration {
            value,
            sd,
            count: a.count,
        });
    }
    let mut wheels = [f64::NAN; N_WHEELSETS];
    for (k, r) in layout.wheel.iter().enumerate() {
        let w = wheelset(&r.wheelset, format!("wheel[{k}].wheelset"))?;
        let ratio = *r.radius_ratio.get_ref();
        if !(ratio.is_finite() && (ratio - 1.0).abs() < 0.1) {
            return Err(invalid(
                r.radius_ratio.span(),
                format!("wheel[{k}].radius_ratio"),
                format!("{ratio}: must be within 0.9–1.1"),
            ));
        }
        if wheels[w.index()].is_finite() {
            return Err(invalid(
                r.wheelset.span(),
                format!("wheel[{k}].wheelset"),
                format!("{} appears twice", w.name()),
            ));
        }
        wheels[w.index()] = ratio;
    }
    Ok(CalibrationFile {
        axles: state,
        wheels,
    })
}

/// Read the calibration file at `path`: `Ok(None)` when there is none yet (a first run).
pub fn read_calibration_state(
    path: &Path,
    quantity: CalibrationQuantity,
) -> Result<Option<CalibrationFile>, CalibrationStateError> {
    let file = path.display().to_string();
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(CalibrationStateError::Read { file, source }),
    };
    parse_calibration_state(&text, &file, quantity).map(Some)
}

/// The text of a calibration file of `quantity` holding `file`.
pub fn format_calibration_state(quantity: CalibrationQuantity, file: &CalibrationFile) -> String {
    let mut text = format!(
        "{}\n# Written at the end of a run and read at the next start; delete it after a wheel is turned or changed.\nquantity = \"{}\"\n",
        quantity.comment(),
        quantity.name()
    );
    for (w, a) in Wheelset::ALL.iter().zip(&file.axles) {
        if let Some(a) = a {
            // `{:e}` prints the shortest text that reads back to the same f64.
            text.push_str(&format!(
                "\n[[axle]]\nwheelset = \"{}\"\nvalue = {:e}\nsd = {:e}\ncount = {}\n",
                w.name(),
                a.value,
                a.sd,
                a.count
            ));
        }
    }
    for (w, r) in Wheelset::ALL.iter().zip(file.wheels) {
        if r.is_finite() {
            text.push_str(&format!(
                "\n[[wheel]]\nwheelset = \"{}\"\nradius_ratio = {r:e}\n",
                w.name()
            ));
        }
    }
    text
}

/// Write `file` to `path` whole: into a temporary file beside it, then renamed over it, so
/// that a reader (or a crash) never sees half a file.
pub fn write_calibration_state(
    path: &Path,
    quantity: CalibrationQuantity,
    file: &CalibrationFile,
) -> Result<(), CalibrationStateError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, format_calibration_state(quantity, file))
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|source| CalibrationStateError::Write {
            file: path.display().to_string(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_written_reads_back_bit_for_bit() {
        let state: CalibrationState = [
            Some(AxleCalibration {
                value: 0.459_876_543_210_123,
                sd: 4.567e-6,
                count: 56_250,
            }),
            None,
            Some(AxleCalibration {
                value: 0.1 + 0.2,
                sd: f64::MIN_POSITIVE,
                count: 0,
            }),
            None,
        ];
        let state = CalibrationFile {
            axles: state,
            wheels: [0.992_178_123, f64::NAN, f64::NAN, 1.005_4],
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("estimator-calibration.toml");
        assert!(
            read_calibration_state(&path, CalibrationQuantity::RadiusM)
                .unwrap()
                .is_none(),
            "no file yet: a first run"
        );
        write_calibration_state(&path, CalibrationQuantity::RadiusM, &state).unwrap();
        let back = read_calibration_state(&path, CalibrationQuantity::RadiusM)
            .unwrap()
            .unwrap();
        assert_eq!(back.axles, state.axles);
        assert_eq!(
            back.wheels.map(f64::to_bits),
            state.wheels.map(f64::to_bits)
        );
        assert!(!dir.path().join("estimator-calibration.toml.tmp").exists());
    }

    #[test]
    fn a_bad_file_names_its_line_and_field() {
        let good = "quantity = \"creepage_offset\"\n\n[[axle]]\nwheelset = \"RF\"\nvalue = 1e-3\nsd = 4e-5\n";
        let q = CalibrationQuantity::CreepageOffset;
        assert!(parse_calibration_state(good, "c.toml", q).unwrap().axles[2].is_some());
        let cases = [
            (
                good.replace("4e-5", "-4e-5"),
                "c.toml:6: `axle[0].sd`: -0.00004",
            ),
            (
                good.replace("\"RF\"", "\"RX\""),
                "c.toml:4: `axle[0].wheelset`: `RX`",
            ),
            (
                good.replace("1e-3", "0.5"),
                "c.toml:5: `axle[0].value`: 0.5",
            ),
            (
                good.replace("creepage_offset", "radius_m"),
                "c.toml:1: `quantity`: `radius_m`, but this process keeps `creepage_offset`",
            ),
            (
                format!("{good}\n[[axle]]\nwheelset = \"RF\"\nvalue = 0.0\nsd = 1.0\n"),
                "c.toml:9: `axle[1].wheelset`: RF appears twice",
            ),
            (
                format!("{good}\n[[wheel]]\nwheelset = \"FF\"\nradius_ratio = 1.2\n"),
                "c.toml:10: `wheel[0].radius_ratio`: 1.2",
            ),
        ];
        for (text, expected) in cases {
            let e = parse_calibration_state(&text, "c.toml", q)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with(expected), "{e}\nexpected {expected}");
        }
        let e = parse_calibration_state(
            &good.replace("sd = 4e-5", "sd = 4e-5\nmean = 1"),
            "c.toml",
            q,
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("c.toml: ") && e.contains("mean"), "{e}");
    }
}
