//! Fixed-lag smoothing: frame k's forces, moments and creepages estimated again once the
//! N frames after it have arrived.
//!
//! The filter estimates the force states at frame k from frames up to k, so it must infer a
//! force from the accelerations it has only begun to see. A fixed-lag smoother also uses the
//! N frames after k (Anderson & Moore, *Optimal Filtering*, §7.3, innovations form):
//!
//! x̂(k | k+N) = x̂⁻(k) + P Σ_{j=0}^{N} (F_clᵀ)^j H̃ᵀ S⁻¹ ν(k+j),
//!
//! with P the steady-state prior covariance (the filter's DARE), S = H̃PH̃ᵀ + I,
//! K = PH̃ᵀS⁻¹, F_cl = Φ(I − KH̃), x̂⁻(k) = Φ x̂(k−1) the filter's prediction and
//! ν(k) = z̃(k) − H̃ x̂⁻(k) its whitened innovation. The j = 0 term alone is the filter's own
//! update.
//!
//! The innovations are recovered from the filter's published estimates alone: the filter's
//! correction d(k) = x̂(k) − Φ x̂(k−1) is K ν(k), and K (36 × channels) has full column rank, so
//! ν(k) = K⁺ d(k). The smoother therefore needs neither the frames nor any change to the
//! filter: it can run wherever the estimates go (all 36 states are in every estimate, on the
//! wire and in the estimates file).
//!
//! The gains are those of the steady state. An estimate is therefore smoothed only when the
//! N + 1 frames from k on were consecutive, complete updates of a converged filter, each
//! correction lying in the range of the steady gain K (to within [`MAX_OFF_RANGE`]: this
//! also catches a filter of another design, and one whose gain is still settling after a
//! start or a gap); otherwise the filter's own estimate of frame k is passed on, marked
//! unsmoothed. Either
//! way every estimate pushed comes out once, N pushes later (or from [`FixedLagSmoother::flush`]).
//!
//! Pure and deterministic: no I/O, no clocks, no allocation per frame.

use std::collections::VecDeque;

use vehicle_model::body::{N_DOF, N_MECH, N_WHEELSETS, Wheelset};
use vehicle_model::filter_model::{N_STATES, force_state, moment_state};
use vehicle_model::quasi_static::CurvingInput;

use crate::design::FilterDesign;
use crate::estimate::{Estimate, EstimateHealth};
use crate::riccati::{self, RiccatiError};

/// Why a smoother cannot be built for a design.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SmootherError {
    /// The design's DARE has no stabilising solution: no steady state to smooth from.
    #[error("no steady state: {0}")]
    NoSteadyState(#[from] RiccatiError),
    /// S = H̃PH̃ᵀ + I is not positive definite, or the steady gain K has lost column rank, so
    /// the innovations do not follow from the estimates.
    #[error("the steady-state gain does not determine the innovations")]
    SingularGain,
}

/// Health flags that make a frame unusable for steady-state smoothing.
const NOT_STEADY: EstimateHealth = EstimateHealth::CONVERGING
    .union(EstimateHealth::RESET)
    .union(EstimateHealth::GAP)
    .union(EstimateHealth::INVALID_CHANNELS)
    .union(EstimateHealth::PREDICT_ONLY)
    .union(EstimateHealth::RESTART);

/// Largest relative part of a correction off the range of the steady gain for the frame to
/// count as made by this design (see [`FixedLagSmoother::off_gain_frames`]).
pub const MAX_OFF_RANGE: f64 = 1e-3;

/// Smoothed rows: F, M, ẏ and ψ of each wheelset.
const OUT: usize = 4 * N_WHEELSETS;

/// The smoothed (or passed-on) estimate of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothedEstimate {
    /// Sequence number of the frame this estimate is of (N frames before the latest).
    pub seq: u64,
    /// Sample time of that frame (s).
    pub t: f64,
    /// Lumped lateral force F per wheelset (N), eq 55 order.
    pub force: [f64; N_WHEELSETS],
    /// Lumped yaw moment M per wheelset (N m).
    pub moment: [f64; N_WHEELSETS],
    /// Lateral creepage ẏ/V − ψ per wheelset.
    pub creepage: [f64; N_WHEELSETS],
    /// True when smoothed; false when the filter's own estimate is passed on.
    pub smoothed: bool,
}

/// One frame waiting for its N successors.
#[derive(Clone, Copy, Debug)]
struct Slot {
    /// Its prediction x̂⁻(k) of the smoothed rows, scaled.
    prior: [f64; OUT],
    /// The filter's correction d(k) = x̂(k) − Φ x̂(k−1), scaled.
    correction: [f64; N_STATES],
    /// The filter's estimate of this frame, passed on when it cannot be smoothed.
    filtered: SmoothedEstimate,
    /// Its speed (m/s), for the creepage.
    speed: f64,
    /// Consecutive with the previous estimate, every channel used, filter converged.
    steady: bool,
    /// The quasi-static F and M of this frame on a route (N, N m), not in the force states.
    quasi_static: [f64; 2 * N_WHEELSETS],
}

/// A fixed-lag smoother of the filter's estimates. See the module documentation.
#[derive(Clone, Debug)]
pub struct FixedLagSmoother {
    lag: usize,
    /// Φ in scaled units, row-major.
    phi: Vec<f64>,
    /// Γ̃ (36 × 14, column-major): the known load's part of a prediction on a route.
    input_gain: Vec<f64>,
    scale: [f64; N_STATES],
    /// Gain of lag j and smoothed row r on the correction d(k + j), P (F_clᵀ)^j H̃ᵀ S⁻¹ K⁺,
    /// at `(j * OUT + r) * N_STATES`.
    gains: Vec<f64>,
    /// K⁺ (channels × 36, row-major): the innovation from a correction (folded into
    /// `gains`; kept for the test that checks it).
    #[cfg(test)]
    innovation_of_correction: Vec<f64>,
    /// I − K K⁺ (36 × 36, row-major): the part of a correction that the steady gain cannot
    /// have made.
    off_range: Vec<f64>,
    /// Frames whose correction was not in the range of the steady gain.
    off_gain: u64,
    /// State index of each smoothed row.
    out_states: [usize; OUT],
    /// The frames not yet output, oldest first (at most lag + 1).
    window: VecDeque<Slot>,
    /// Sequence number and scaled posterior of the latest estimate.
    previous: Option<(u64, [f64; N_STATES])>,
}

impl FixedLagSmoother {
    /// A smoother of `lag` frames for the filter of `design`.
    pub fn new(design: &FilterDesign, lag: usize) -> Result<Self, SmootherError> {
        use nalgebra::DMatrix;
        let h = &design.h;
        let m = h.nrows();
        let p = riccati::steady_state_prior(&design.phi, &design.qd, h)?;
        let s = h * &p * h.transpose() + DMatrix::<f64>::identity(m, m);
        let s_inv = s.cholesky().ok_or(SmootherError::SingularGain)?.inverse();
        let k = &p * h.transpose() * &s_inv;
        let svd = k.clone().svd(true, true);
        let largest = svd.singular_values.max();
        let well_conditioned = svd.singular_values.min() > 1e-10 * largest;
        if !well_conditioned {
            return Err(SmootherError::SingularGain);
        }
        let k_plus = svd
            .pseudo_inverse(0.0)
            .map_err(|_| SmootherError::SingularGain)?;
        let identity = DMatrix::<f64>::identity(N_STATES, N_STATES);
        let off_range = &identity - &k * &k_plus;
        let closed_loop = &design.phi * (identity - &k * h);
        let mut out_states = [0; OUT];
        for w in Wheelset::ALL {
            let i = w.index();
            out_states[i] = force_state(w);
            out_states[N_WHEELSETS + i] = moment_state(w);
            out_states[2 * N_WHEELSETS + i] = w.body().state_ydot();
            out_states[3 * N_WHEELSETS + i] = w.body().state_psi();
        }
        let mut gains = Vec::with_capacity((lag + 1) * OUT * N_STATES);
        // (F_clᵀ)^j H̃ᵀ S⁻¹, starting at j = 0.
        let mut propagated = h.transpose() * &s_inv;
        for _ in 0..=lag {
            let g = &p * &propagated * &k_plus;
            for &i in &out_states {
                gains.extend((0..N_STATES).map(|c| g[(i, c)]));
            }
            propagated = closed_loop.transpose() * propagated;
        }
        Ok(FixedLagSmoother {
            lag,
            phi: row_major(&design.phi),
            input_gain: design.input_gain.as_slice().to_vec(),
            scale: design.scale,
            gains,
            #[cfg(test)]
            innovation_of_correction: row_major(&k_plus),
            off_range: row_major(&off_range),
            off_gain: 0,
            out_states,
            window: VecDeque::with_capacity(lag + 1),
            previous: None,
        })
    }

    /// Take the filter's next estimate; returns the estimate of the frame N pushes earlier,
    /// once there is one.
    pub fn push(&mut self, estimate: &Estimate) -> Option<SmoothedEstimate> {
        self.push_on(estimate, None)
    }

    /// [`FixedLagSmoother::push`] for an estimate made on a route with the known `input`
    /// ([`crate::KalmanFilter::step_on`]): the prediction takes the known load, and the
    /// quasi-static forces, which are not in the force states, are added back on output.
    pub fn push_on(
        &mut self,
        estimate: &Estimate,
        input: Option<&CurvingInput>,
    ) -> Option<SmoothedEstimate> {
        let mut quasi_static = [0.0; 2 * N_WHEELSETS];
        if let Some(u) = input {
            quasi_static[..N_WHEELSETS].copy_from_slice(&u.force);
            quasi_static[N_WHEELSETS..].copy_from_slice(&u.moment);
        }
        let posterior = self.scaled_posterior(estimate, &quasi_static);
        let mut slot = Slot {
            prior: [0.0; OUT],
            correction: [0.0; N_STATES],
            filtered: SmoothedEstimate {
                seq: estimate.seq,
                t: estimate.t,
                force: estimate.force,
                moment: estimate.moment,
                creepage: estimate.creepage,
                smoothed: false,
            },
            speed: estimate.speed,
            steady: false,
            quasi_static,
        };
        if let Some((seq, previous)) = &self.previous
            && *seq + 1 == estimate.seq
            && !estimate.health.intersects(NOT_STEADY)
        {
            let prior = self.predict(previous, input.map(|u| &u.load));
            for ((d, x), p) in slot.correction.iter_mut().zip(&posterior).zip(&prior) {
                *d = x - p;
            }
            for (o, &i) in slot.prior.iter_mut().zip(&self.out_states) {
                *o = prior[i];
            }
            slot.steady = self.off_range_fraction(&slot.correction) <= MAX_OFF_RANGE;
            if !slot.steady {
                self.off_gain += 1;
            }
        }
        self.previous = Some((estimate.seq, posterior));
        self.window.push_back(slot);
        if self.window.len() <= self.lag {
            return None;
        }
        let out = self.output();
        self.window.pop_front();
        Some(out)
    }

    /// Smooth a whole run: one output per estimate, in order, the last N unsmoothed.
    pub fn smooth_run(&mut self, estimates: &[Estimate]) -> Vec<SmoothedEstimate> {
        let mut out: Vec<_> = estimates.iter().filter_map(|e| self.push(e)).collect();
        out.extend(self.flush());
        out
    }

    /// The estimates still waiting at the end of a run, passed on unsmoothed (their N
    /// successors never came).
    pub fn flush(&mut self) -> impl Iterator<Item = SmoothedEstimate> + '_ {
        self.previous = None;
        self.window.drain(..).map(|s| s.filtered)
    }

    /// The estimate of the oldest slot in a full window.
    fn output(&self) -> SmoothedEstimate {
        let first = self.window[0];
        if !self.window.iter().all(|s| s.steady) {
            return first.filtered;
        }
        let mut x = first.prior;
        for (j, slot) in self.window.iter().enumerate() {
            let gain = &self.gains[j * OUT * N_STATES..(j + 1) * OUT * N_STATES];
            for (v, g) in x.iter_mut().zip(mat_vec(gain, &slot.correction)) {
                *v += g;
            }
        }
        for (v, &i) in x.iter_mut().zip(&self.out_states) {
            *v *= self.scale[i];
        }
        let n = N_WHEELSETS;
        SmoothedEstimate {
            seq: first.filtered.seq,
            t: first.filtered.t,
            force: std::array::from_fn(|w| x[w] + first.quasi_static[w]),
            moment: std::array::from_fn(|w| x[n + w] + first.quasi_static[n + w]),
            creepage: std::array::from_fn(|w| x[2 * n + w] / first.speed - x[3 * n + w]),
            smoothed: true,
        }
    }

    /// How many frames so far had a correction that the steady gain of this design cannot
    /// have made (relative part off its range above [`MAX_OFF_RANGE`]), and so were not
    /// smoothed, nor the windows holding them. A few such frames follow a start or a gap,
    /// while the filter's gain settles; nearly all of them do when the estimates come from a
    /// filter of another design (tuning, parameters, sensor noise or rate).
    pub fn off_gain_frames(&self) -> u64 {
        self.off_gain
    }

    /// |(I − K K⁺) d| / |d|: 0 for a correction K ν made by the steady gain.
    fn off_range_fraction(&self, d: &[f64; N_STATES]) -> f64 {
        let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return 0.0;
        }
        let off = mat_vec(&self.off_range, d).map(|r| r * r).sum::<f64>();
        off.sqrt() / norm
    }

    /// Φ x (scaled).
    fn predict(&self, x: &[f64; N_STATES], load: Option<&[f64; N_DOF]>) -> [f64; N_STATES] {
        let mut y = [0.0; N_STATES];
        for (v, r) in y.iter_mut().zip(mat_vec(&self.phi, x)) {
            *v = r;
        }
        if let Some(u) = load {
            for (j, &uj) in u.iter().enumerate() {
                if uj != 0.0 {
                    let col = &self.input_gain[j * N_STATES..(j + 1) * N_STATES];
                    for (v, &g) in y.iter_mut().zip(col) {
                        *v += g * uj;
                    }
                }
            }
        }
        y
    }

    /// Frames of lag N.
    pub fn lag(&self) -> usize {
        self.lag
    }

    /// The filter's scaled state behind `e`: its force states are the estimate's forces less
    /// the `quasi_static` ones.
    fn scaled_posterior(
        &self,
        e: &Estimate,
        quasi_static: &[f64; 2 * N_WHEELSETS],
    ) -> [f64; N_STATES] {
        let mut x = [0.0; N_STATES];
        x[..N_MECH].copy_from_slice(&e.states);
        for w in Wheelset::ALL {
            x[force_state(w)] = e.force[w.index()] - quasi_static[w.index()];
            x[moment_state(w)] = e.moment[w.index()] - quasi_static[N_WHEELSETS + w.index()];
        }
        for (v, s) in x.iter_mut().zip(&self.scale) {
            *v /= s;
        }
        x
    }
}

/// A matrix with 36 columns as one row-major buffer.
fn row_major(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    // nalgebra stores columns; the transpose's columns are the rows.
    m.transpose().as_slice().to_vec()
}

/// A · x for `a` row-major with 36 columns: one value per row.
fn mat_vec<'a>(a: &'a [f64], x: &'a [f64; N_STATES]) -> impl Iterator<Item = f64> + 'a {
    a.chunks_exact(N_STATES)
        .map(move |row| row.iter().zip(x).map(|(a, b)| a * b).sum())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table3::simulate_and_estimate;
    use crate::{KalmanFilter, Tuning};
    use nalgebra::DVector;
    use vehicle_model::{Scenario, VehicleParams};

    /// `seconds` of the dry scenario (seed 1): the filter's design, frames with truth, and
    /// its estimates.
    fn dry_run(seconds: f64) -> (FilterDesign, Vec<vehicle_model::Sample>, Vec<Estimate>) {
        let p = VehicleParams::ward2011();
        let mut s = Scenario::preset("dry").expect("preset");
        s.seed = 1;
        let r = simulate_and_estimate(&p, &p, &s, seconds, &Tuning::tuned_default()).expect("run");
        (r.design, r.samples, r.estimates)
    }

    fn smooth_all(
        design: &FilterDesign,
        lag: usize,
        estimates: &[Estimate],
    ) -> Vec<SmoothedEstimate> {
        FixedLagSmoother::new(design, lag)
            .expect("DARE")
            .smooth_run(estimates)
    }

    fn rms(v: impl Iterator<Item = f64>) -> f64 {
        let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
        (s / n as f64).sqrt()
    }

    #[test]
    fn estimates_of_another_design_are_passed_on_unsmoothed() {
        // The smoother of the default tuning, fed its own filter's estimates and then the
        // paper tuning's. Measured on this 8 s run: the part of a correction off the steady
        // gain's range is at most 1.8e-6 from 1 s on for the matching design (1e-14 from 4 s
        // on), and 0.14–0.74 for the paper tuning's at every time.
        let (design, _, own) = dry_run(8.0);
        let p = VehicleParams::ward2011();
        let mut s = Scenario::preset("dry").expect("preset");
        s.seed = 1;
        let other = simulate_and_estimate(&p, &p, &s, 8.0, &Tuning::paper()).expect("run");
        let mut smoother = FixedLagSmoother::new(&design, 15).expect("DARE");
        let out = smoother.smooth_run(&own);
        // The filter's own gain settles within its first second (73 frames off, all in the
        // first 0.2 s, on this run); from then on every full window is smoothed.
        assert!(smoother.off_gain_frames() < 1000);
        let last = own.len() as u64 - 1;
        assert!(
            out.iter()
                .filter(|o| o.seq >= 1000 && o.seq + 15 <= last)
                .all(|o| o.smoothed)
        );
        let mut smoother = FixedLagSmoother::new(&design, 15).expect("DARE");
        let out = smoother.smooth_run(&other.estimates);
        let checked = other
            .estimates
            .iter()
            .skip(1)
            .filter(|e| !e.health.intersects(NOT_STEADY))
            .count() as u64;
        assert!(checked > 6000, "{checked}");
        assert_eq!(smoother.off_gain_frames(), checked);
        assert!(out.iter().all(|o| !o.smoothed));
    }

    #[test]
    fn lag_zero_is_the_converged_filter() {
        let (design, _, estimates) = dry_run(4.0);
        let out = smooth_all(&design, 0, &estimates);
        assert_eq!(out.len(), estimates.len());
        // After the filter has converged, the j = 0 term with the steady gain is its update.
        let mut compared = 0;
        for (s, e) in out.iter().zip(&estimates).skip(2000) {
            assert_eq!(s.seq, e.seq);
            assert!(s.smoothed, "frame {} not smoothed", s.seq);
            for w in 0..N_WHEELSETS {
                assert!(
                    (s.force[w] - e.force[w]).abs() < 1e-3,
                    "F {} {}",
                    s.force[w],
                    e.force[w]
                );
                assert!((s.moment[w] - e.moment[w]).abs() < 1e-3);
                assert!((s.creepage[w] - e.creepage[w]).abs() < 1e-10);
            }
            compared += 1;
        }
        assert_eq!(compared, estimates.len() - 2000);
    }

    /// The innovations recovered from the estimates, K⁺ (x̂(k) − Φ x̂(k−1)), against those
    /// formed from the frames, z̃(k) − H̃ Φ x̂(k−1).
    #[test]
    fn the_innovations_follow_from_the_estimates() {
        let (design, samples, estimates) = dry_run(6.0);
        let sm = FixedLagSmoother::new(&design, 0).expect("DARE");
        let m = design.h.nrows();
        let mut worst = 0.0f64;
        let mut typical = 0.0f64;
        // From 4 s on. While the filter's gain is still settling towards the steady one, the
        // two differ by up to 0.16 in these units from 1 s on, and by up to 1.7e-3 from 2 s on
        // (measured on an 8 s run).
        for k in 4000..estimates.len() {
            let prior = sm.predict(&sm.scaled_posterior(&estimates[k - 1], &[0.0; 8]), None);
            let posterior = sm.scaled_posterior(&estimates[k], &[0.0; 8]);
            let frame = samples[k].frame();
            for c in 0..m {
                let hx: f64 = (0..N_STATES).map(|j| design.h[(c, j)] * prior[j]).sum();
                let from_frame = frame.values[c] / design.sigma[c] - hx;
                let from_estimates: f64 = (0..N_STATES)
                    .map(|j| {
                        sm.innovation_of_correction[c * N_STATES + j] * (posterior[j] - prior[j])
                    })
                    .sum();
                worst = worst.max((from_frame - from_estimates).abs());
                typical = typical.max(from_frame.abs());
            }
        }
        // Whitened innovations are O(1).
        assert!(typical > 1.0);
        assert!(worst < 1e-6, "differs by {worst:e}");
    }

    #[test]
    fn smoothing_15_frames_halves_the_force_error() {
        let (design, samples, estimates) = dry_run(8.0);
        let out = smooth_all(&design, 15, &estimates);
        let skip = 3000;
        let error = |get: &dyn Fn(usize, usize) -> (f64, f64)| {
            rms((skip..samples.len())
                .flat_map(|k| (0..4).map(move |w| get(k, w)).map(|(a, b)| a - b)))
        };
        let truth = |k: usize| &samples[k].truth;
        let filtered_f = error(&|k, w| (estimates[k].force[w], truth(k).force[w]));
        let smoothed_f = error(&|k, w| (out[k].force[w], truth(k).force[w]));
        let filtered_m = error(&|k, w| (estimates[k].moment[w], truth(k).moment[w]));
        let smoothed_m = error(&|k, w| (out[k].moment[w], truth(k).moment[w]));
        let filtered_c = error(&|k, w| (estimates[k].creepage[w], truth(k).creepage_y[w]));
        let smoothed_c = error(&|k, w| (out[k].creepage[w], truth(k).creepage_y[w]));
        assert!(out[skip..samples.len() - 15].iter().all(|s| s.smoothed));
        // Measured on this run: F 111 → 49 N, M 87 → 18 N m, ξ_y 1.47e-5 → 7.9e-6.
        assert!(
            smoothed_f < 0.6 * filtered_f,
            "F {smoothed_f} vs {filtered_f}"
        );
        assert!(
            smoothed_m < 0.4 * filtered_m,
            "M {smoothed_m} vs {filtered_m}"
        );
        assert!(
            smoothed_c < 0.7 * filtered_c,
            "ξ_y {smoothed_c} vs {filtered_c}"
        );
    }

    /// The largest differences (N, N m) between the fixed-lag smoother of `lag` frames and
    /// the Rauch–Tung–Striebel fixed-interval smoother, run backwards over the filter's
    /// estimates with the steady-state matrices: an independent algorithm for an infinite lag.
    fn difference_from_rts(lag: usize) -> (f64, f64) {
        let (design, _, estimates) = dry_run(5.0);
        let out = smooth_all(&design, lag, &estimates);
        let prior = riccati::steady_state_prior(&design.phi, &design.qd, &design.h).expect("DARE");
        let post = riccati::posterior(&prior, &design.h);
        // C = P⁺ Φᵀ (P⁻)⁻¹
        let gain = (prior
            .cholesky()
            .expect("P⁻ > 0")
            .solve(&(&design.phi * &post)))
        .transpose();
        let sm = FixedLagSmoother::new(&design, 0).expect("DARE");
        let scaled: Vec<DVector<f64>> = estimates
            .iter()
            .map(|e| DVector::from_row_slice(&sm.scaled_posterior(e, &[0.0; 8])))
            .collect();
        let n = scaled.len();
        let mut next = scaled[n - 1].clone();
        let (mut worst_f, mut worst_m) = (0.0f64, 0.0f64);
        for k in (0..n - 1).rev() {
            let x = &scaled[k] + &gain * (&next - &design.phi * &scaled[k]);
            // Away from both ends: the filter has converged, and the RTS pass has seen far
            // more than `lag` frames after k.
            if k > 2000 && k + 800 < n {
                for w in Wheelset::ALL {
                    let (f, mo) = (force_state(w), moment_state(w));
                    let i = w.index();
                    worst_f = worst_f.max((x[f] * design.scale[f] - out[k].force[i]).abs());
                    worst_m = worst_m.max((x[mo] * design.scale[mo] - out[k].moment[i]).abs());
                }
            }
            next = x;
        }
        (worst_f, worst_m)
    }

    #[test]
    fn a_long_lag_converges_to_the_rts_smoother() {
        // Measured: 6.9 N and 5.9 N m at 60 frames, 0.065 N and 0.066 N m at 240, against
        // errors from the truth of about 45 N and 17 N m.
        let (f60, m60) = difference_from_rts(60);
        let (f240, m240) = difference_from_rts(240);
        assert!(
            f240 < 0.5 && m240 < 0.5,
            "at 240 frames: {f240} N, {m240} N m"
        );
        assert!(
            f240 < f60 / 10.0 && m240 < m60 / 10.0,
            "{f60}/{m60} → {f240}/{m240}"
        );
    }

    #[test]
    fn a_lost_frame_passes_its_neighbours_on_unsmoothed() {
        let (design, samples, _) = dry_run(3.0);
        let lag = 10;
        let mut sm = FixedLagSmoother::new(&design, lag).expect("DARE");
        let mut filter = KalmanFilter::new(&design);
        let lost = 2500;
        let mut filtered = std::collections::HashMap::new();
        let mut out = Vec::new();
        for s in samples.iter().filter(|s| s.seq != lost) {
            let e = filter.step(&s.frame());
            filtered.insert(e.seq, e);
            out.extend(sm.push(&e));
        }
        out.extend(sm.flush());
        // One output per frame pushed, in order.
        assert_eq!(out.len(), samples.len() - 1);
        assert!(out.windows(2).all(|p| p[0].seq < p[1].seq));
        let last = samples.len() as u64 - 1;
        for o in &out {
            let e = filtered[&o.seq];
            // Frame `lost + 1` follows a gap: every window holding it is passed on
            // unsmoothed, as are the last `lag` frames (no successors). For a few frames after
            // the gap the filter's gain is not yet the steady one (off its range by more than
            // 1e-3 up to frame lost + 10 on this run), and windows holding those are passed on
            // too; from 50 frames after the gap the converged run is smoothed again.
            let must_not =
                (o.seq + lag as u64 >= lost && o.seq <= lost + 1) || o.seq + (lag as u64) > last;
            let must = o.seq > 2000 && !must_not && (o.seq + lag as u64) < lost
                || o.seq > lost + 50 && o.seq + (lag as u64) <= last;
            if must_not {
                assert!(!o.smoothed, "frame {}", o.seq);
            }
            if must {
                assert!(o.smoothed, "frame {}", o.seq);
            }
            if !o.smoothed {
                assert_eq!(
                    (o.force, o.moment, o.creepage),
                    (e.force, e.moment, e.creepage)
                );
            }
        }
    }
}
