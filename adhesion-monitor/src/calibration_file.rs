//! The monitor's calibration state file (`--calibration-state`, [`monitor.calibration_state`]):
//! each motored axle's creepage offset against the creep law, carried from one run to the
//! next ([`pipeline_config::calibration_state`]), with the radius ratios of the wheels they
//! were learnt beside.

use std::path::Path;

use adhesion_monitor::Monitor;
use adhesion_monitor::law_calibration::{CreepageOffset, describe};
use anyhow::Result;
use pipeline_config::calibration_state::{
    AxleCalibration, CalibrationFile, CalibrationQuantity, CalibrationState,
    read_calibration_state, write_calibration_state,
};
use vehicle_model::{N_WHEELSETS, Wheelset};

const QUANTITY: CalibrationQuantity = CalibrationQuantity::CreepageOffset;

/// The offsets carried in the file at `path`, and the wheels' radius ratios they were learnt
/// beside (none when there is no file yet), reported on stderr.
pub(crate) fn load(path: &Path) -> Result<Carried> {
    let Some(file) = read_calibration_state(path, QUANTITY)? else {
        eprintln!(
            "adhesion-monitor: no calibration state at {} yet: the motored axles are learnt against the creep law from scratch",
            path.display()
        );
        return Ok(Carried {
            offsets: [None; N_WHEELSETS],
            wheels: [f64::NAN; N_WHEELSETS],
        });
    };
    let offsets = file.axles.map(|a| {
        a.map(|a| CreepageOffset {
            offset: a.value,
            sd: a.sd,
            windows: 0,
            carried: true,
        })
    });
    eprintln!(
        "adhesion-monitor: creepage offsets carried from {}: {}",
        path.display(),
        describe(&offsets)
    );
    Ok(Carried {
        offsets,
        wheels: file.wheels,
    })
}

/// What a calibration file carries into the monitor.
pub(crate) struct Carried {
    pub(crate) offsets: [Option<CreepageOffset>; N_WHEELSETS],
    pub(crate) wheels: [f64; N_WHEELSETS],
}

impl Carried {
    /// `monitor` starting from it.
    pub(crate) fn into_monitor(self, monitor: Monitor) -> Monitor {
        monitor.with_carried_offsets(&self.offsets, &self.wheels)
    }
}

/// Write the monitor's offsets at the end of a run to `path`, and report the carried offsets
/// this run contradicted.
pub(crate) fn save(path: &Path, monitor: &Monitor) -> Result<()> {
    let rejected = monitor.carried_offsets_rejected();
    for w in Wheelset::ALL {
        if let Some(why) = rejected[w.index()] {
            eprintln!(
                "adhesion-monitor: {}'s carried creepage offset {} (a wheel turned or changed?): dropped, learnt afresh",
                w.name(),
                why.describe()
            );
        }
    }
    let state: CalibrationState = monitor.law_offsets().map(|o| {
        o.map(|o| AxleCalibration {
            value: o.offset,
            sd: o.sd,
            count: u64::from(o.windows),
        })
    });
    let file = CalibrationFile {
        axles: state,
        wheels: monitor.law_wheels(),
    };
    write_calibration_state(path, QUANTITY, &file)?;
    Ok(())
}
