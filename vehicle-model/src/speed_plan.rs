//! The speed profile a driver (or ATO) plans over a route: as fast as the limits allow,
//! accelerating and braking at planning rates below what the vehicle can do, stopping at
//! every station and at the end. The route's run time is this plan's.

use crate::route::Route;

/// Planning rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanLimits {
    /// Acceleration at low speed (m/s²).
    pub accel: f64,
    /// Power per unit mass at the rim (W/kg): the acceleration above the corner speed is
    /// this over V.
    pub power_per_mass: f64,
    /// Braking deceleration (m/s²).
    pub brake: f64,
}

impl PlanLimits {
    /// Planning for a vehicle of `mass` (kg) with MODEL.md §10's traction (40 kN, 500 kW at
    /// the rim) and service brake (about 0.9 m/s²): 80 % of each, leaving the controller a
    /// margin for gradients, resistance and a tracking error.
    pub fn service(mass: f64) -> Self {
        PlanLimits {
            accel: 0.8 * 40e3 / mass,
            power_per_mass: 0.8 * 500e3 / mass,
            brake: 0.8 * 0.9,
        }
    }
}

/// Grid spacing of the plan (m).
const STEP: f64 = 1.0;

/// The planned speed at every metre of a route.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedPlan {
    /// Planned speed at s = i · STEP (m/s).
    speed: Vec<f64>,
    /// Total dwell at stops (s).
    dwell: f64,
    length: f64,
}

impl SpeedPlan {
    /// The plan for `route` at `limits`.
    pub fn new(route: &Route, limits: PlanLimits) -> Self {
        let length = route.length();
        let n = (length / STEP).ceil() as usize + 1;
        let s_of = |i: usize| (i as f64 * STEP).min(length);
        let mut v: Vec<f64> = (0..n)
            .map(|i| {
                let s = s_of(i);
                let a = if i == 0 { s } else { s_of(i - 1) };
                route.speed_limit_over(a, s)
            })
            .collect();
        // Stops: the start, every station, the end.
        v[0] = 0.0;
        v[n - 1] = 0.0;
        for stop in route.stops() {
            let i = (stop.s / STEP).round() as usize;
            v[i.min(n - 1)] = 0.0;
        }
        // Forward: accelerate at most at the traction limit.
        for i in 1..n {
            let ds = s_of(i) - s_of(i - 1);
            let u = v[i - 1];
            let a = limits.accel.min(limits.power_per_mass / u.max(1e-3));
            v[i] = v[i].min((u * u + 2.0 * a * ds).sqrt());
        }
        // Backward: brake at most at the braking rate.
        for i in (0..n - 1).rev() {
            let ds = s_of(i + 1) - s_of(i);
            let u = v[i + 1];
            v[i] = v[i].min((u * u + 2.0 * limits.brake * ds).sqrt());
        }
        SpeedPlan {
            speed: v,
            dwell: route.stops().iter().map(|s| s.dwell_s).sum(),
            length,
        }
    }

    /// The planned speed at distance `s` (m/s), linear between grid points.
    pub fn speed(&self, s: f64) -> f64 {
        let x = (s.clamp(0.0, self.length) / STEP).max(0.0);
        let i = (x.floor() as usize).min(self.speed.len() - 1);
        let j = (i + 1).min(self.speed.len() - 1);
        let f = x - i as f64;
        self.speed[i] * (1.0 - f) + self.speed[j] * f
    }

    /// The planned run time (s): the travel at the planned speeds and the dwells.
    pub fn run_time(&self) -> f64 {
        let travel: f64 = self
            .speed
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let s0 = i as f64 * STEP;
                let ds = ((i + 1) as f64 * STEP).min(self.length) - s0;
                2.0 * ds / (w[0] + w[1]).max(1e-9)
            })
            .sum();
        travel + self.dwell
    }

    /// The highest planned speed (m/s).
    pub fn top_speed(&self) -> f64 {
        self.speed.iter().copied().fold(0.0, f64::max)
    }
}
