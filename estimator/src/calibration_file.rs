//! The estimator's calibration state file (`--calibration-state`,
//! [`estimator.calibration_state`]): each axle's radius carried from one run to the next
//! ([`pipeline_config::calibration_state`]).

use std::path::Path;

use anyhow::Result;
use estimator::EstimatorStage;
use estimator::calibration::RadiusRatio;
use pipeline_config::calibration_state::{
    AxleCalibration, CalibrationFile, CalibrationQuantity, CalibrationState,
    read_calibration_state, write_calibration_state,
};
use vehicle_model::{N_WHEELSETS, Wheelset};

const QUANTITY: CalibrationQuantity = CalibrationQuantity::RadiusM;

/// The radii carried in the file at `path` (none when there is no file yet), reported on
/// stderr.
pub fn load(path: &Path) -> Result<[Option<RadiusRatio>; N_WHEELSETS]> {
    let Some(state) = read_calibration_state(path, QUANTITY)? else {
        eprintln!(
            "estimator: no calibration state at {} yet: calibrating from scratch",
            path.display()
        );
        return Ok([None; N_WHEELSETS]);
    };
    let radii = state.axles.map(|a| {
        a.map(|a| RadiusRatio {
            radius: a.value,
            sd: a.sd,
            frames: a.count,
            steady: false,
            spin_compliance: f64::NAN,
            carried: true,
        })
    });
    let axles: Vec<String> = Wheelset::ALL
        .iter()
        .zip(&radii)
        .filter_map(|(w, q)| {
            q.map(|q| format!("{} {:.6} m (σ {:.1e})", w.name(), q.radius, q.sd / q.radius))
        })
        .collect();
    eprintln!(
        "estimator: radii carried from {}: {}",
        path.display(),
        if axles.is_empty() {
            "none".to_string()
        } else {
            axles.join(", ")
        }
    );
    Ok(radii)
}

/// Write the stage's radii at the end of a run to `path`, and report the carried radii this
/// run contradicted.
pub fn save(path: &Path, stage: &EstimatorStage) -> Result<()> {
    let Some(c) = stage.calibration() else {
        return Ok(());
    };
    for w in Wheelset::ALL {
        if c.carried_rejected(w) {
            eprintln!(
                "estimator: {}'s carried radius contradicted this run's (a wheel turned or changed?): dropped, learnt afresh",
                w.name()
            );
        }
    }
    let state: CalibrationState = Wheelset::ALL.map(|w| {
        c.ratio(w).map(|q| AxleCalibration {
            value: q.radius,
            sd: q.sd,
            count: q.frames,
        })
    });
    write_calibration_state(path, QUANTITY, &CalibrationFile::of_axles(state))?;
    Ok(())
}
