//! The monitor: classifier and alert logic in one, fed one estimate at a time; and the mapping
//! from an estimates-file row to its input.

use vehicle_model::VehicleParams;
use vehicle_model::body::Wheelset;

use crate::alerts::{AlertConfig, AlertEvent, AlertLogic};
use crate::classifier::{AdhesionClassifier, ClassifierConfig, EstimateInput, WindowDecision};

/// Classifier plus alert state machine.
pub struct Monitor {
    classifier: AdhesionClassifier,
    alerts: AlertLogic,
}

impl Monitor {
    /// A monitor for estimates arriving at `rate` (Hz).
    pub fn new(
        params: &VehicleParams,
        classifier: ClassifierConfig,
        alerts: AlertConfig,
        rate: f64,
    ) -> Self {
        Monitor {
            classifier: AdhesionClassifier::new(params, classifier, rate),
            alerts: AlertLogic::new(alerts),
        }
    }

    /// Take one estimate: the window decision (every hop) and the alert event it caused.
    pub fn push(&mut self, e: &EstimateInput) -> (Option<WindowDecision>, Option<AlertEvent>) {
        match self.classifier.push(e) {
            Some(d) => {
                let ev = self.alerts.push(&d);
                (Some(d), ev)
            }
            None => (None, None),
        }
    }

    /// The classifier settings.
    pub fn classifier_config(&self) -> &ClassifierConfig {
        self.classifier.config()
    }
}

/// Where the monitor's inputs are in an estimates file.
#[derive(Clone, Debug)]
pub struct EstimateColumns {
    t: usize,
    seq: usize,
    force: [usize; 4],
    moment: [usize; 4],
    creepage: [usize; 4],
    speed: Option<usize>,
    position: Option<usize>,
    health: Option<usize>,
}

impl EstimateColumns {
    /// Locate the columns; the error names the first missing one.
    pub fn from_header(columns: &[String]) -> Result<Self, String> {
        let find = |name: &str| columns.iter().position(|c| c == name);
        let need = |name: String| find(&name).ok_or_else(|| format!("missing column `{name}`"));
        let per = |prefix: &str| -> Result<[usize; 4], String> {
            let v: Vec<usize> = Wheelset::ALL
                .iter()
                .map(|w| need(format!("{prefix}_{}", w.name())))
                .collect::<Result<_, _>>()?;
            Ok([v[0], v[1], v[2], v[3]])
        };
        Ok(EstimateColumns {
            t: need("t".into())?,
            seq: need("seq".into())?,
            force: per("F")?,
            moment: per("M")?,
            creepage: per("xi_y")?,
            speed: find("speed"),
            position: find("position"),
            health: find("health"),
        })
    }

    /// The input of one row; `nominal_speed` (m/s) when the file has no speed.
    pub fn input(&self, row: &[f64], nominal_speed: f64) -> EstimateInput {
        EstimateInput {
            seq: row[self.seq] as u64,
            t: row[self.t],
            speed: self
                .speed
                .map(|i| row[i])
                .filter(|v| v.is_finite() && *v > 0.5)
                .unwrap_or(nominal_speed),
            position: self.position.map_or(f64::NAN, |i| row[i]),
            force: self.force.map(|i| row[i]),
            moment: self.moment.map(|i| row[i]),
            creepage: self.creepage.map(|i| row[i]),
            creepage_x: None,
            health: self.health.map_or(0, |i| row[i] as u32),
        }
    }
}
