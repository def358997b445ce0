//! The vehicle's own position on the installed route, from the odometry corrected by the
//! route's curvature (issue #21).
//!
//! The `onboard` odometry integrates one axle's tachometer at the nominal radius, so it
//! drifts with that axle's radius error (up to ±1 %, 10 m per km) and with its slides, and a
//! balise resets it every kilometre (σ 1 m). A few metres matter in a transition: there the
//! route's quasi-static curving force ramps by up to some 100 N per metre (docs/estimator.md).
//! So the estimator keeps a two-state Kalman filter of the odometry's error, in distance:
//! the offset δ (m) to add to it and its scale error ε (per metre run), δ growing by ε Δd
//! over each odometer step Δd. Two measurements correct it:
//!
//! - **Map matching in transitions.** A gyro reads ψ̇ + V κ, so the mean over the seven
//!   bodies of (gyro/V − κ_route(ŝ + x_b)) is κ' (s − ŝ) plus noise, where the route's
//!   curvature changes (κ' = dκ/ds ≠ 0): a measurement of the position error of about 0.5 m
//!   per transition.
//! - **Balise resets.** A jump of the odometry that its own speed does not explain is a
//!   position fix: the jump J measures the offset δ (σ 1 m) before it is absorbed (δ − J).
//!
//! Pure and allocation-free.

/// Noise of the mean gyro curvature reading per frame (rad/s, divided by V): the gyros'
/// 1 mrad/s and the bodies' own yaw motion relative to the track, inflated for the
/// correlation of consecutive frames.
pub const CURVATURE_READING_SD: f64 = 0.01;
/// |dκ/ds| below which a frame says nothing about the position (1/m²).
pub const MIN_CURVATURE_SLOPE: f64 = 1e-7;
/// Slowest speed of a curvature reading (m/s): below it, gyro/V is noise.
pub const MIN_MATCHING_SPEED: f64 = 5.0;
/// An odometry step this far (m) from what the speed explains is a reset to a position fix.
pub const RESET_JUMP: f64 = 0.25;
/// Whether an odometry step of `step` metres, where the speed explains `expected`, is a
/// reset to a position fix.
pub fn is_position_fix(step: f64, expected: f64) -> bool {
    (step - expected).abs() > RESET_JUMP
}

/// σ of a position fix (m), MODEL.md §11.
pub const FIX_SD: f64 = 1.0;

/// The odometry's error: offset and scale, with their covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdometryCorrection {
    /// Offset δ to add to the odometry (m).
    offset: f64,
    /// Scale error ε of the odometry (per metre run): δ grows by ε Δd.
    scale: f64,
    /// Covariance of (δ, ε).
    p: [[f64; 2]; 2],
    /// The last odometry distance (m).
    last: Option<f64>,
    resets: u64,
    matched_frames: u64,
}

impl Default for OdometryCorrection {
    fn default() -> Self {
        Self::new()
    }
}

impl OdometryCorrection {
    /// At the start: offset 0 (σ 1 m: the train starts at a known stop), scale 0 (σ 1 %).
    pub fn new() -> Self {
        OdometryCorrection {
            offset: 0.0,
            scale: 0.0,
            p: [[1.0, 0.0], [0.0, 1e-4]],
            last: None,
            resets: 0,
            matched_frames: 0,
        }
    }

    /// The corrected distance (m) for the odometry distance `odometry`.
    pub fn distance(&self, odometry: f64) -> f64 {
        odometry + self.offset
    }

    /// σ of the corrected distance (m).
    pub fn distance_sd(&self) -> f64 {
        self.p[0][0].max(0.0).sqrt()
    }

    /// The odometry's estimated scale error (per metre) and its σ.
    pub fn scale(&self) -> (f64, f64) {
        (self.scale, self.p[1][1].max(0.0).sqrt())
    }

    /// Position fixes seen (odometry resets).
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Frames whose curvature reading was used.
    pub fn matched_frames(&self) -> u64 {
        self.matched_frames
    }

    /// Advance to the odometry distance `odometry` (m) of a frame `dt` seconds after the
    /// last one at `speed` (m/s); `sliding`: the odometer axle's slide protection is active
    /// (its distance is then much less certain).
    pub fn advance(&mut self, odometry: f64, speed: f64, dt: f64, sliding: bool) {
        let Some(last) = self.last.replace(odometry) else {
            return;
        };
        let step = odometry - last;
        let expected = speed * dt;
        if is_position_fix(step, expected) {
            // A fix: the jump (less the distance run) measures the odometry's offset before
            // it, δ, with the fix's error; then the odometry carries the correction itself.
            let jump = step - expected;
            self.update(jump - self.offset, [1.0, 0.0], FIX_SD * FIX_SD);
            self.offset -= jump;
            self.resets += 1;
            self.propagate(expected, sliding);
        } else {
            self.propagate(step, sliding);
        }
    }

    /// δ += ε Δd, with the odometer's own noise: 0.2 % of the step, 10 % while sliding.
    fn propagate(&mut self, step: f64, sliding: bool) {
        self.offset += self.scale * step;
        let p = self.p;
        let p00 = p[0][0] + 2.0 * step * p[0][1] + step * step * p[1][1];
        let p01 = p[0][1] + step * p[1][1];
        let noise = if sliding { 0.1 } else { 2e-3 } * step;
        self.p = [[p00 + noise * noise, p01], [p01, p[1][1]]];
    }

    /// A curvature reading: `residual` = mean over the bodies of gyro/V − κ_route at the
    /// corrected position, `slope` the mean dκ/ds there (1/m²), at `speed` (m/s).
    pub fn match_curvature(&mut self, residual: f64, slope: f64, speed: f64) {
        if slope.abs() < MIN_CURVATURE_SLOPE || speed < MIN_MATCHING_SPEED {
            return;
        }
        // residual = κ' (s − ŝ) = κ' (δ_true − δ): a measurement z = residual / κ' + δ of δ.
        let sd = CURVATURE_READING_SD / speed / slope.abs();
        self.update(residual / slope, [1.0, 0.0], sd * sd);
        self.matched_frames += 1;
    }

    /// Scalar update with innovation `innovation` of the measurement row `h`, variance `r`.
    fn update(&mut self, innovation: f64, h: [f64; 2], r: f64) {
        let p = self.p;
        let ph = [
            p[0][0] * h[0] + p[0][1] * h[1],
            p[1][0] * h[0] + p[1][1] * h[1],
        ];
        let s = h[0] * ph[0] + h[1] * ph[1] + r;
        let k = [ph[0] / s, ph[1] / s];
        self.offset += k[0] * innovation;
        self.scale += k[1] * innovation;
        self.p = [
            [p[0][0] - k[0] * ph[0], p[0][1] - k[0] * ph[1]],
            [p[1][0] - k[1] * ph[0], p[1][1] - k[1] * ph[1]],
        ];
        let sym = 0.5 * (self.p[0][1] + self.p[1][0]);
        self.p[0][1] = sym;
        self.p[1][0] = sym;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An odometer with scale error `eps`, reset to the truth every 1000 m with the errors in
    /// `fix_errors` in turn, at 25 m/s and 1 kHz.
    fn run(
        eps: f64,
        fix_errors: &[f64],
        metres: f64,
        slope_at: impl Fn(f64) -> f64,
    ) -> (OdometryCorrection, f64) {
        let mut c = OdometryCorrection::new();
        let (v, dt) = (25.0, 1e-3);
        let (mut truth, mut odo, mut next_fix, mut k) = (0.0, 0.0, 1000.0, 0);
        while truth < metres {
            truth += v * dt;
            odo += v * dt * (1.0 + eps);
            if truth >= next_fix {
                odo = truth + fix_errors[k % fix_errors.len()];
                k += 1;
                next_fix += 1000.0;
            }
            c.advance(odo, v, dt, false);
            let s_hat = c.distance(odo);
            let slope = slope_at(s_hat);
            // A noise-free curvature reading: κ' (s − ŝ).
            c.match_curvature(slope * (truth - s_hat), slope, v);
        }
        (c, truth - c.distance(odo))
    }

    #[test]
    fn the_fixes_alone_learn_the_odometers_scale() {
        let (c, _) = run(-0.008, &[0.3, -0.5, 0.8, -0.2, 0.1], 5200.0, |_| 0.0);
        assert_eq!(c.resets(), 5);
        let (eps, sd) = c.scale();
        // The odometer's reading grows by (1 + ε_true); the correction's scale is −ε_true.
        assert!((eps - 0.008).abs() < 1e-3 && sd < 1e-3, "ε {eps} σ {sd}");
    }

    #[test]
    fn a_transition_corrects_the_drift_to_well_under_a_metre() {
        // 1 % drift, 8 m off by 800 m; a transition from 780 to 860 m.
        let slope = |s: f64| {
            if (780.0..860.0).contains(&s) {
                1.5e-5
            } else {
                0.0
            }
        };
        let (c, error_after) = run(0.01, &[0.0], 900.0, slope);
        assert!(
            c.matched_frames() > 2000,
            "{} frames matched",
            c.matched_frames()
        );
        assert!(
            error_after.abs() < 0.5,
            "{error_after} m off after the transition"
        );
        // Without the transition the drift stands.
        let (_, error_without) = run(0.01, &[0.0], 900.0, |_| 0.0);
        assert!(error_without.abs() > 8.0, "{error_without}");
    }
}
