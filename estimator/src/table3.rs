//! The paper's Table 3 experiment: simulate each adhesion level, estimate, and score every
//! lumped force and moment (R², eq 57).

use vehicle_model::body::{N_WHEELSETS, Wheelset};
use vehicle_model::{
    AdhesionLevel, ModelError, NoiseSigmas, Sample, Scenario, SensorSet, Simulation, VehicleParams,
};

use crate::design::FilterDesign;
use crate::estimate::Estimate;
use crate::filter::KalmanFilter;
use crate::score::{Fit, SETTLE_S, fit};
use crate::tuning::Tuning;

/// The paper's Table 3: R² (%) of the four lateral forces at dry, wet, low, very low.
pub const PAPER_TABLE3: [[f64; 4]; 4] = [
    [83.64, 82.95, 69.94, 65.10],
    [85.12, 84.90, 79.26, 73.44],
    [85.03, 84.28, 73.64, 71.88],
    [85.13, 85.14, 72.76, 65.35],
];

/// Fits of one run: `force[w]`, `moment[w]` in eq 55 wheelset order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunFits {
    /// Lateral forces F_FF … F_RR.
    pub force: [Fit; N_WHEELSETS],
    /// Yaw moments M_FF … M_RR.
    pub moment: [Fit; N_WHEELSETS],
}

/// Estimates paired with truth over a whole run.
pub struct RunRecord {
    /// The simulated samples (truth and frames).
    pub samples: Vec<Sample>,
    /// The estimate of each sample.
    pub estimates: Vec<Estimate>,
    /// The filter design that made them (for a smoother or a check of the same filter).
    pub design: FilterDesign,
}

impl RunRecord {
    /// Score every force and moment after [`SETTLE_S`].
    pub fn fits(&self) -> RunFits {
        let keep: Vec<usize> = (0..self.samples.len())
            .filter(|&i| self.samples[i].t >= SETTLE_S)
            .collect();
        let f = |get_e: &dyn Fn(&Estimate) -> f64, get_t: &dyn Fn(&Sample) -> f64| {
            let e: Vec<f64> = keep.iter().map(|&i| get_e(&self.estimates[i])).collect();
            let t: Vec<f64> = keep.iter().map(|&i| get_t(&self.samples[i])).collect();
            fit(&e, &t)
        };
        RunFits {
            force: Wheelset::ALL.map(|w| f(&|e| e.force[w.index()], &|s| s.truth.force[w.index()])),
            moment: Wheelset::ALL
                .map(|w| f(&|e| e.moment[w.index()], &|s| s.truth.moment[w.index()])),
        }
    }
}

/// Simulate `scenario` for `duration` s and estimate every frame with `filter_params` (which
/// may differ from the simulator's `params`, for robustness studies).
pub fn simulate_and_estimate(
    params: &VehicleParams,
    filter_params: &VehicleParams,
    scenario: &Scenario,
    duration: f64,
    tuning: &Tuning,
) -> Result<RunRecord, ModelError> {
    let sim = Simulation::new(params, scenario, duration)?;
    let design = FilterDesign::new(
        filter_params,
        tuning,
        scenario.sensors.set,
        &scenario.sensors.noise,
        1.0 / scenario.rate,
    );
    let mut filter = KalmanFilter::new(&design);
    let mut samples = Vec::with_capacity(sim.size_hint().0);
    let mut estimates = Vec::with_capacity(sim.size_hint().0);
    for s in sim {
        let frame = s.frame();
        estimates.push(filter.step(&frame));
        samples.push(s);
    }
    Ok(RunRecord {
        samples,
        estimates,
        design,
    })
}

/// The Table 3 experiment at the four levels: constant-adhesion runs of `duration` s.
pub fn table3(
    params: &VehicleParams,
    filter_params: &VehicleParams,
    tuning: &Tuning,
    sensors: SensorSet,
    duration: f64,
    seed: u64,
) -> Result<Vec<(AdhesionLevel, RunFits)>, ModelError> {
    AdhesionLevel::ALL
        .into_iter()
        .map(|level| {
            let mut s = Scenario::constant(level);
            s.seed = seed;
            s.sensors.set = sensors;
            s.sensors.noise = NoiseSigmas::default();
            simulate_and_estimate(params, filter_params, &s, duration, tuning)
                .map(|r| (level, r.fits()))
        })
        .collect()
}

/// Parameters with every stiffness and mass off by `factor` (e.g. 1.05), for robustness.
pub fn perturbed(params: &VehicleParams, factor: f64) -> VehicleParams {
    let mut p = params.clone();
    let i = &mut p.inertia;
    for v in [
        &mut i.m_w, &mut i.i_w, &mut i.m_b, &mut i.i_b, &mut i.m_v, &mut i.i_v,
    ] {
        *v *= factor;
    }
    let s = &mut p.suspension;
    for v in [&mut s.k_y1, &mut s.k_psi1, &mut s.k_y2, &mut s.k_psi2] {
        *v *= factor;
    }
    p
}
