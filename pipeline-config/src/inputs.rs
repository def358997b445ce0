//! Loading scenarios and vehicle parameters from presets or TOML files, with errors that name
//! the file and the key.

use std::path::{Path, PathBuf};

use vehicle_model::{AdhesionLevel, AdhesionSchedule, Route, Scenario, VehicleParams};

/// A scenario or parameter file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file's content is invalid.
    #[error("{file}: {problem}")]
    Invalid {
        /// The file.
        file: String,
        /// What is wrong (names the key).
        problem: vehicle_model::ModelError,
    },
    /// A name that is neither a preset nor an existing file.
    #[error("{problem} (and no file `{name}` exists)")]
    NotFound {
        /// The name given.
        name: String,
        /// The preset error.
        problem: vehicle_model::ModelError,
    },
}

fn looks_like_file(spec: &str) -> bool {
    spec.ends_with(".toml") || spec.contains('/') || Path::new(spec).is_file()
}

fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|source| InputError::Read {
        file: path.display().to_string(),
        source,
    })
}

/// Vehicle parameters from a preset name (`ward2011`) or a TOML file.
pub fn load_params(spec: &str) -> Result<VehicleParams, InputError> {
    load_params_relative(spec, Path::new("."))
}

fn load_params_relative(spec: &str, base: &Path) -> Result<VehicleParams, InputError> {
    if !looks_like_file(spec) {
        return VehicleParams::preset(spec).map_err(|problem| InputError::NotFound {
            name: spec.to_string(),
            problem,
        });
    }
    let path: PathBuf = if Path::new(spec).is_absolute() {
        spec.into()
    } else {
        base.join(spec)
    };
    VehicleParams::from_toml(&read(&path)?).map_err(|problem| InputError::Invalid {
        file: path.display().to_string(),
        problem,
    })
}

/// A scenario from a preset name (`dry`, `wet`, `low`, `very-low`, `switching`) or a TOML file,
/// and the vehicle parameters it names (a preset, or a file relative to the scenario file).
pub fn load_scenario(spec: &str) -> Result<(Scenario, VehicleParams), InputError> {
    if !looks_like_file(spec) {
        let s = Scenario::preset(spec).map_err(|problem| InputError::NotFound {
            name: spec.to_string(),
            problem,
        })?;
        let p = load_params(&s.vehicle)?;
        return Ok((s, p));
    }
    let path = Path::new(spec);
    let s = Scenario::from_toml(&read(path)?).map_err(|problem| InputError::Invalid {
        file: spec.to_string(),
        problem,
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let p = load_params_relative(&s.vehicle, base)?;
    Ok((s, p))
}

/// A route from a preset name (`demo`, `line`) or a route TOML file; errors name the file,
/// the segment and the field.
pub fn load_route(spec: &str) -> Result<Route, InputError> {
    if !looks_like_file(spec) {
        return Route::preset(spec).map_err(|problem| InputError::NotFound {
            name: spec.to_string(),
            problem,
        });
    }
    let path = Path::new(spec);
    Route::from_toml(&read(path)?).map_err(|problem| InputError::Invalid {
        file: spec.to_string(),
        problem,
    })
}

/// An adhesion schedule from a level name (`dry`, `wet`, `low`, `very-low`: that level
/// everywhere) or a schedule TOML file (the `[adhesion]` table of a scenario or route file,
/// as a document of its own).
pub fn load_schedule(spec: &str) -> Result<AdhesionSchedule, InputError> {
    if !looks_like_file(spec) {
        let level = AdhesionLevel::from_name(spec).map_err(|problem| InputError::NotFound {
            name: spec.to_string(),
            problem,
        })?;
        return Ok(AdhesionSchedule::constant(level));
    }
    let path = Path::new(spec);
    let invalid = |problem| InputError::Invalid {
        file: spec.to_string(),
        problem,
    };
    let schedule: AdhesionSchedule = toml::from_str(&read(path)?)
        .map_err(|e| invalid(vehicle_model::ModelError::Toml(e.to_string())))?;
    schedule.validate().map_err(invalid)?;
    Ok(schedule)
}

/// `check-config`: the report of [`crate::check_report`] with the parameter and
/// scenario loaders of this module; `tuning` checks a tuning file (the estimator's format).
pub fn check_config(path: &Path, tuning: Option<crate::Loader<'_>>) -> (String, bool) {
    let params = |spec: &str| load_params(spec).map(|_| ()).map_err(|e| e.to_string());
    let scenario = |spec: &str| load_scenario(spec).map(|_| ()).map_err(|e| e.to_string());
    let route = |spec: &str| load_route(spec).map(|_| ()).map_err(|e| e.to_string());
    let resolvers = crate::Resolvers {
        params: &params,
        scenario: &scenario,
        route: &route,
        tuning,
    };
    crate::check_report(path, &resolvers)
}

/// A process's `check-config`: [`check_config`], its report printed on stdout; `Err` says the
/// config is not usable (the report has every problem).
pub fn check_config_command(path: &Path, tuning: Option<crate::Loader<'_>>) -> Result<(), String> {
    let (report, ok) = check_config(path, tuning);
    println!("{report}");
    if ok {
        Ok(())
    } else {
        Err(format!("{}: not a usable config", path.display()))
    }
}
