//! Each axle's rolling radius against the ground-speed radar, learnt on line while the axle
//! rolls free (MODEL.md §11, issue #21): the first piece of the longitudinal estimation.
//!
//! A braking creepage is about 7e-4 on dry rail, while each axle's true radius differs from r0
//! by up to ±1 % and the radar reads up to ±0.5 % off. The creepage ξ̄_x = (Ω r_w − V)/V needs
//! only the ratio of the two: with the radar's reading v = (1 + k) V,
//! ξ̄_x = Ω q_w / v − 1 where q_w = r_w (1 + k) is the axle's radius in the radar's units. While
//! an axle carries no torque (no traction, no brake, no WSP) its creep force is only what
//! spins it up or down with the train, −J Ω̇ / r (about 60 N at 0.1 m/s² on a trailer axle:
//! a creepage of a few 1e-6), so v = q_w Ω there to that accuracy, and q_w is the slope of a
//! regression of the radar's speed on the tachometer's spin through the origin:
//! q̂_w = Σ v Ω / Σ Ω², with standard deviation σ_v / √(Σ Ω²) (the tachometer's noise,
//! 0.02 rad/s on some 60 rad/s, biases it by (σ_Ω/Ω)² ≈ 1e-7). The sums run over the whole
//! run: a radius changes by wear over months, not within one.
//!
//! Two things make a free axle creep a little, and so bias q̂_w: the train's acceleration
//! and curves (the leading axle's yaw and the load transfer leave a mean creepage of a few
//! 1e-5). A free axle needs the creep force F_x = −J Ω̇ / r to turn it, so it creeps by
//! ξ̄_x = −J Ω̇ / (r K), K the axle's initial creep slope (1.06e7 N on dry rail, both wheels):
//! 2.5e-5 per rad/s² of spin change on a trailer axle (120 kg m²) and 2.1e-4 on a geared
//! motored one (1000 kg m²), more on wet under `polach2005`. A coasting train decelerates by
//! 0.05–0.1 m/s² (0.1–0.2 rad/s²), so a motored axle rolling free runs 2e-5 to 4e-5 ahead of
//! the train, and a fit through the origin reads its radius that much short. To first order
//! v = q_w Ω + β Ω Ω̇ with β = q_w J / (r K) ≈ J / K (s²), and the regression fits β beside
//! q_w, with a prior on β from the dry slope.
//!
//! So the learning is in two tiers: every free-rolling frame at first (the regression through
//! the origin), which converges within the first minute of a run, biased by up to a few 1e-5;
//! and, once enough of them have been seen, only blocks of frames in which the body's gyro
//! saw straight track, with the spin's acceleration over the block as the second regressor
//! ([`RadiusRatio::steady`] says which tier a ratio comes from).
//!
//! Pure: frames in, ratios out; no allocation, no clock.

use vehicle_model::longitudinal::Equipment;
use vehicle_model::onboard::{GROUND_SPEED_CHANNEL, omega_channel, torque_channel, wsp_channel};
use vehicle_model::polach::{AdhesionLevel, ContactPatch};
use vehicle_model::sensors::{Frame, gyro_channel};
use vehicle_model::{Body, N_WHEELSETS, VehicleParams, Wheelset};

/// The body's yaw-rate gyro.
const BODY_GYRO: usize = gyro_channel(Body::V);

/// When an axle counts as rolling free, and what the radar's noise is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationSettings {
    /// Frames per block: an axle learns from a block of consecutive frames at once, when it
    /// rolled free in all of them and in the blocks either side, which give its Ω̇.
    pub block_frames: u32,
    /// Largest |Ω̇| (rad/s²), the centred difference of the neighbouring blocks' mean spins:
    /// beyond it the creepage that turns the axle is no longer small against the 1e-4 the
    /// calibration is for.
    pub max_spin_rate: f64,
    /// Prior of each axle's β = J / K (s²), the creepage per rad/s² of spin acceleration times
    /// the radius: the axle's spin inertia over its initial creep slope (both wheels) on dry
    /// rail.
    pub spin_compliance: [f64; N_WHEELSETS],
    /// The prior's σ, as a fraction of it: wet rail under `polach2005` has 3.5 times it.
    pub spin_compliance_sd: f64,
    /// Largest |curvature| (1/m) the body's gyro may show over a steady block, |ψ̇_V| / v.
    pub max_curvature: f64,
    /// Steady frames after which only they are used.
    pub min_steady_frames: u64,
    /// Largest |torque reading| of a free-rolling axle (N m). The reading's gain error scales
    /// the torque, not its absence, so zero is zero.
    pub max_torque: f64,
    /// Lowest radar speed (m/s) at which a frame counts.
    pub min_speed: f64,
    /// The radar's noise σ (m/s), for the standard deviation of the ratio.
    pub radar_sd: f64,
    /// Free-rolling frames an axle needs before its ratio is reported.
    pub min_frames: u64,
    /// σ added to a ratio carried from an earlier run, as a fraction of it, for the wheel's
    /// wear in between.
    pub carried_drift_sd: f64,
    /// A carried ratio further than this many σ (its own and this run's, combined) from this
    /// run's is dropped: the wheel was turned or changed since.
    pub carried_reject_sd: f64,
}

impl Default for CalibrationSettings {
    /// [`CalibrationSettings::for_vehicle`] of `ward2011` with MODEL.md §10's equipment.
    fn default() -> Self {
        CalibrationSettings::for_vehicle(&VehicleParams::ward2011(), &Equipment::standard())
    }
}

impl CalibrationSettings {
    /// Blocks of 250 frames, 1 rad/s² (0.45 m/s² at the rim), β's prior from the vehicle's
    /// contact patch and the axles' spin inertia (σ twice it), curvature 1e-4 /m (a 10 km
    /// radius), 10 s of block frames, 1 N m, 5 m/s, MODEL.md §11's 0.05 m/s, 1 s of frames at
    /// 1 kHz; a carried ratio widened by 2e-5 (a tread wearing 1 mm of diameter in 50 000 km
    /// loses 2.2e-5 of its radius in 1000 km, a day's running) and dropped beyond 4 σ (a
    /// wheel turned on the lathe moves by 1e-3 or more).
    pub fn for_vehicle(params: &VehicleParams, equipment: &Equipment) -> Self {
        let (f11, _) = ContactPatch::new(params).initial_slope(&AdhesionLevel::Dry.params());
        CalibrationSettings {
            block_frames: 250,
            max_spin_rate: 1.0,
            spin_compliance: equipment.spin_inertia.map(|j| j / (2.0 * f11)),
            spin_compliance_sd: 2.0,
            max_curvature: 1e-4,
            min_steady_frames: 10_000,
            max_torque: 1.0,
            min_speed: 5.0,
            radar_sd: 0.05,
            min_frames: 1000,
            carried_drift_sd: 2e-5,
            carried_reject_sd: 4.0,
        }
    }
}

/// An axle's radius counts as calibrated once its σ is this fraction of it (2.5e-5: four σ
/// within the 1e-4 the creepage needs).
pub const CALIBRATED_SD: f64 = 2.5e-5;

/// One axle's calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadiusRatio {
    /// q_w = r_w (1 + k): the axle's rolling radius in the radar's units (m).
    pub radius: f64,
    /// Its standard deviation (m), from the radar's noise.
    pub sd: f64,
    /// Frames it was learnt from.
    pub frames: u64,
    /// Learnt from blocks on straight track with the spin acceleration's creepage fitted
    /// (else from every free-rolling frame, through the origin).
    pub steady: bool,
    /// β (s²), the fitted creepage per rad/s² of spin acceleration times the radius, in the
    /// block tier (NaN in the first and for a carried ratio).
    pub spin_compliance: f64,
    /// Carried from an earlier run ([`RadiusCalibration::carry`]), not bettered in this one.
    pub carried: bool,
}

impl RadiusRatio {
    /// Converged: σ within [`CALIBRATED_SD`] of the radius.
    pub fn is_calibrated(&self) -> bool {
        self.sd <= CALIBRATED_SD * self.radius
    }
}

/// One axle's block of frames being gathered.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Block {
    frames: u32,
    /// Every frame of the block so far was free rolling.
    free: bool,
    sum_t: f64,
    sum_omega: f64,
    sum_v: f64,
    sum_yaw_rate: f64,
    yaw_frames: u32,
    sum_v_omega: f64,
    sum_omega2: f64,
}

/// A free-rolling block, waiting for the next one to give its spin's rate.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DoneBlock {
    /// Mean time (s) and spin (rad/s).
    t: f64,
    omega: f64,
    v_omega: f64,
    omega2: f64,
    frames: u32,
    /// The body's gyro saw straight track.
    straight: bool,
}

/// Σ v Ω, Σ Ω² and the frame count of one tier.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Sums {
    v_omega: f64,
    omega2: f64,
    frames: u64,
}

impl Sums {
    fn add(&mut self, v_omega: f64, omega2: f64, frames: u64) {
        self.v_omega += v_omega;
        self.omega2 += omega2;
        self.frames += frames;
    }
}

/// The normal equations of v = q Ω + β Ω Ω̇ over the block tier's frames.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct BlockSums {
    /// Σ Ω², Σ Ω² Ω̇, Σ Ω² Ω̇².
    omega2: [f64; 3],
    /// Σ v Ω, Σ v Ω Ω̇.
    v_omega: [f64; 2],
    frames: u64,
}

impl BlockSums {
    /// A block of `frames` frames with Σ v Ω, Σ Ω² and the spin acceleration `rate`.
    fn add(&mut self, v_omega: f64, omega2: f64, rate: f64, frames: u64) {
        self.omega2[0] += omega2;
        self.omega2[1] += omega2 * rate;
        self.omega2[2] += omega2 * rate * rate;
        self.v_omega[0] += v_omega;
        self.v_omega[1] += v_omega * rate;
        self.frames += frames;
    }

    /// (q, σ_q, β) with the prior β ~ N(`prior`, `prior_sd`²), for the radar's noise
    /// `noise_sd`.
    fn solve(&self, noise_sd: f64, prior: f64, prior_sd: f64) -> (f64, f64, f64) {
        let w = (noise_sd / prior_sd).powi(2);
        let (a11, a12, a22) = (self.omega2[0], self.omega2[1], self.omega2[2] + w);
        let (b1, b2) = (self.v_omega[0], self.v_omega[1] + w * prior);
        let det = a11 * a22 - a12 * a12;
        let q = (b1 * a22 - a12 * b2) / det;
        let beta = (a11 * b2 - a12 * b1) / det;
        (q, noise_sd * (a22 / det).sqrt(), beta)
    }
}

/// The radius calibration of the four axles.
#[derive(Clone, Debug)]
pub struct RadiusCalibration {
    settings: CalibrationSettings,
    every: [Sums; N_WHEELSETS],
    steady: [BlockSums; N_WHEELSETS],
    block: [Block; N_WHEELSETS],
    /// The last two blocks, when they were free rolling, newest last: a block is learnt
    /// once the one after it is in, with the spin's rate from its neighbours' mean spins (a
    /// centred difference, whose noise is independent of the block's own).
    previous: [[Option<DoneBlock>; 2]; N_WHEELSETS],
    /// Ratios carried from an earlier run, until this run's contradict them.
    carried: [Option<RadiusRatio>; N_WHEELSETS],
    /// Carried ratios dropped for contradicting this run's.
    carried_rejected: [bool; N_WHEELSETS],
}

impl RadiusCalibration {
    /// Nothing learnt yet.
    pub fn new(settings: CalibrationSettings) -> Self {
        RadiusCalibration {
            settings,
            every: [Sums::default(); N_WHEELSETS],
            steady: [BlockSums::default(); N_WHEELSETS],
            block: [Block::default(); N_WHEELSETS],
            previous: [[None; 2]; N_WHEELSETS],
            carried: [None; N_WHEELSETS],
            carried_rejected: [false; N_WHEELSETS],
        }
    }

    /// Start axle `w` from a ratio learnt in an earlier run of this vehicle (`radius` and
    /// `sd`, in metres, as [`RadiusCalibration::ratio`] gave them then), its σ widened by
    /// [`CalibrationSettings::carried_drift_sd`] for the wear since. It is used from the first
    /// frame, and until this run's ratio has the smaller σ; a carried ratio that this run's
    /// contradicts is dropped ([`RadiusCalibration::carried_rejected`]). Ignored unless both
    /// are finite and positive.
    pub fn carry(&mut self, w: Wheelset, radius: f64, sd: f64) {
        if !(radius.is_finite() && radius > 0.0 && sd.is_finite() && sd > 0.0) {
            return;
        }
        let i = w.index();
        self.carried[i] = Some(RadiusRatio {
            radius,
            sd: sd.hypot(self.settings.carried_drift_sd * radius),
            frames: 0,
            steady: false,
            spin_compliance: f64::NAN,
            carried: true,
        });
        self.carried_rejected[i] = false;
    }

    /// Whether axle `w`'s carried ratio was dropped for contradicting this run's.
    pub fn carried_rejected(&self, w: Wheelset) -> bool {
        self.carried_rejected[w.index()]
    }

    /// Learn from one frame of the `onboard` set. An axle's frame is free rolling when its
    /// tachometer, torque and WSP flag are valid, with no torque and no WSP, at a valid radar
    /// speed above the minimum; it is learnt at once in the first tier. Frames also gather in
    /// blocks; a block whose frames were all free rolling, as were those of the blocks either
    /// side, with the body's gyro within [`CalibrationSettings::max_curvature`] and its Ω̇ (the
    /// centred difference of its neighbours' mean spins) within
    /// [`CalibrationSettings::max_spin_rate`], is learnt in the block tier once the block after
    /// it is in. Returns which axles learnt a block at this frame (bit `w.index()`).
    pub fn update(&mut self, frame: &Frame) -> u8 {
        let v = frame
            .channel(GROUND_SPEED_CHANNEL)
            .filter(|v| *v >= self.settings.min_speed);
        let yaw_rate = frame.channel(BODY_GYRO);
        let mut learnt = 0;
        for w in Wheelset::ALL {
            let i = w.index();
            let reading = (
                frame.channel(omega_channel(w)),
                frame.channel(torque_channel(w)),
                frame.channel(wsp_channel(w)),
            );
            let free = match (v, reading) {
                (Some(v), (Some(omega), Some(torque), Some(wsp)))
                    if torque.abs() <= self.settings.max_torque && wsp == 0.0 && omega > 0.0 =>
                {
                    Some((v, omega))
                }
                _ => None,
            };
            let b = &mut self.block[i];
            if b.frames == 0 {
                *b = Block {
                    free: true,
                    ..Block::default()
                };
            }
            b.frames += 1;
            match free {
                Some((v, omega)) => {
                    self.every[i].add(v * omega, omega * omega, 1);
                    b.sum_t += frame.t;
                    b.sum_omega += omega;
                    b.sum_v += v;
                    if let Some(r) = yaw_rate {
                        b.sum_yaw_rate += r;
                        b.yaw_frames += 1;
                    }
                    b.sum_v_omega += v * omega;
                    b.sum_omega2 += omega * omega;
                }
                None => b.free = false,
            }
            if b.frames < self.settings.block_frames.max(1) {
                continue;
            }
            let done = *b;
            b.frames = 0;
            if !done.free {
                self.previous[i] = [None; 2];
                continue;
            }
            let n = f64::from(done.frames);
            let block = DoneBlock {
                t: done.sum_t / n,
                omega: done.sum_omega / n,
                v_omega: done.sum_v_omega,
                omega2: done.sum_omega2,
                frames: done.frames,
                straight: done.yaw_frames > 0
                    && (done.sum_yaw_rate / f64::from(done.yaw_frames)).abs()
                        <= self.settings.max_curvature * done.sum_v / n,
            };
            let [before, middle] = self.previous[i];
            self.previous[i] = [middle, Some(block)];
            let (Some(before), Some(middle)) = (before, middle) else {
                continue;
            };
            // Consecutive blocks: their mean times are two blocks apart.
            let rate = (block.omega - before.omega) / (block.t - before.t);
            if middle.straight && rate.abs() <= self.settings.max_spin_rate {
                self.steady[i].add(
                    middle.v_omega,
                    middle.omega2,
                    rate,
                    u64::from(middle.frames),
                );
                learnt |= 1 << i;
            }
        }
        for w in Wheelset::ALL {
            let i = w.index();
            if let (Some(c), Some(today)) = (self.carried[i], self.learnt(w))
                && (today.radius - c.radius).abs()
                    > self.settings.carried_reject_sd * today.sd.hypot(c.sd)
            {
                self.carried[i] = None;
                self.carried_rejected[i] = true;
            }
        }
        learnt
    }

    /// Axle `w`'s ratio: this run's once it has rolled free for
    /// [`CalibrationSettings::min_frames`], or the carried one while its σ is the smaller.
    pub fn ratio(&self, w: Wheelset) -> Option<RadiusRatio> {
        match (self.learnt(w), self.carried[w.index()]) {
            (Some(today), Some(c)) if c.sd < today.sd => Some(c),
            (today, c) => today.or(c),
        }
    }

    /// Whether axle `w`'s ratio is a carried one that this run's free rolling has not yet
    /// checked ([`shm_types::AxleHealth::RADIUS_CARRIED`]).
    pub fn carried_unchecked(&self, w: Wheelset) -> bool {
        self.carried[w.index()].is_some() && self.learnt(w).is_none()
    }

    /// Axle `w`'s ratio from this run's frames alone.
    fn learnt(&self, w: Wheelset) -> Option<RadiusRatio> {
        let i = w.index();
        let s = &self.settings;
        let blocks = &self.steady[i];
        if blocks.frames >= s.min_steady_frames.max(1) {
            let prior = s.spin_compliance[i];
            let (radius, sd, beta) = blocks.solve(s.radar_sd, prior, s.spin_compliance_sd * prior);
            return Some(RadiusRatio {
                radius,
                sd,
                frames: blocks.frames,
                steady: true,
                spin_compliance: beta,
                carried: false,
            });
        }
        let sums = self.every[i];
        (sums.frames >= s.min_frames.max(1)).then(|| RadiusRatio {
            radius: sums.v_omega / sums.omega2,
            sd: s.radar_sd / sums.omega2.sqrt(),
            frames: sums.frames,
            steady: false,
            spin_compliance: f64::NAN,
            carried: false,
        })
    }

    /// Axle `w`'s mean longitudinal creepage in one frame, Ω q_w / v − 1 (+ traction), once
    /// calibrated and when the frame has the spin and a radar speed above the minimum. One
    /// frame's value carries the radar's noise (σ_v / v, 1.7e-3 at 30 m/s): it is the input
    /// of a filter, not an estimate to judge by.
    pub fn mean_creepage(&self, w: Wheelset, frame: &Frame) -> Option<f64> {
        let q = self.ratio(w)?;
        let v = frame
            .channel(GROUND_SPEED_CHANNEL)
            .filter(|v| *v >= self.settings.min_speed)?;
        let omega = frame.channel(omega_channel(w))?;
        Some(omega * q.radius / v - 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_model::onboard::N_ONBOARD_CHANNELS;

    fn frame(v: f64, omega: [f64; 4], torque: [f64; 4], wsp: [f64; 4]) -> Frame {
        let mut values = [0.0; N_ONBOARD_CHANNELS];
        for w in Wheelset::ALL {
            let i = w.index();
            values[omega_channel(w)] = omega[i];
            values[torque_channel(w)] = torque[i];
            values[wsp_channel(w)] = wsp[i];
        }
        values[GROUND_SPEED_CHANNEL] = v;
        Frame::new(0, 0.0, f64::NAN, f64::NAN, &values)
    }

    #[test]
    fn only_free_rolling_axles_at_speed_are_learnt_and_the_ratio_is_exact_without_noise() {
        let q = [0.4512, 0.4488, 0.45, 0.4530];
        let mut c = RadiusCalibration::new(CalibrationSettings {
            min_frames: 3,
            block_frames: 2,
            min_steady_frames: 4,
            spin_compliance_sd: 1e6,
            ..CalibrationSettings::default()
        });
        let mut t = 0.0;
        let mut step = |c: &mut RadiusCalibration, v: f64, torque, wsp| {
            let mut f = frame(v, q.map(|r| v / r), torque, wsp);
            t += 1e-3;
            f.t = t;
            c.update(&f)
        };
        // FF free, FR braked, RF under WSP, RR free, at a steady speed: a block is learnt
        // when the one after it is in (its spin's rate is the centred difference).
        let (torque, wsp) = ([0.0, -800.0, 0.0, 0.5], [0.0, 0.0, 1.0, 0.0]);
        let learnt: Vec<u8> = (0..8).map(|_| step(&mut c, 20.0, torque, wsp)).collect();
        assert_eq!(learnt, [0, 0, 0, 0, 0, 0b1001, 0, 0b1001]);
        assert_eq!(
            c.ratio(Wheelset::FF).map(|q| (q.frames, q.steady)),
            Some((4, true))
        );
        // Accelerating at 10 m/s²: Ω̇ over 5 rad/s² (also across the last steady block and
        // the first accelerating one), nothing learnt.
        let learnt: Vec<u8> = (0..4)
            .map(|k| step(&mut c, 20.01 + 1e-2 * k as f64, torque, wsp))
            .collect();
        assert_eq!(learnt, [0; 4]);
        assert_eq!(step(&mut c, 4.0, [0.0; 4], [0.0; 4]), 0);
        let ff = c.ratio(Wheelset::FF).unwrap();
        assert!((ff.radius - q[0]).abs() < 1e-15 && ff.frames == 4 && ff.steady);
        assert!(c.ratio(Wheelset::FR).is_none() && c.ratio(Wheelset::RF).is_none());
        // A creepage of 1e-3 read back from one frame.
        let v = 25.0;
        let f = frame(v, q.map(|r| 1.001 * v / r), [0.0; 4], [0.0; 4]);
        let xi = c.mean_creepage(Wheelset::RR, &f).unwrap();
        assert!((xi - 1e-3).abs() < 1e-12, "{xi}");
        assert!(c.mean_creepage(Wheelset::FR, &f).is_none());
    }

    #[test]
    fn a_carried_radius_is_used_from_the_first_frame_until_bettered_and_dropped_when_contradicted()
    {
        // FF and FR roll free at 25 m/s with the radar's noise; RF and RR brake.
        let q = [0.4512, 0.4488, 0.45, 0.4530];
        let settings = CalibrationSettings::default();
        let mut c = RadiusCalibration::new(settings);
        c.carry(Wheelset::RF, f64::NAN, 1e-6);
        c.carry(Wheelset::RR, 0.45, -1.0);
        let sd = 2e-6;
        c.carry(Wheelset::FF, q[0] * (1.0 + 1e-5), sd);
        // FR's wheel was turned since: 1 mm off.
        c.carry(Wheelset::FR, q[1] + 1e-3, sd);
        let ff = c
            .ratio(Wheelset::FF)
            .expect("carried: used before any frame");
        assert!(ff.carried && ff.frames == 0 && ff.is_calibrated(), "{ff:?}");
        let widened = sd.hypot(settings.carried_drift_sd * ff.radius);
        assert!((ff.sd - widened).abs() < 1e-18);
        assert!(c.ratio(Wheelset::RF).is_none() && c.ratio(Wheelset::RR).is_none());
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
        let mut normal = || {
            // Box–Muller.
            use rand::Rng;
            let (u, v): (f64, f64) = (rng.random(), rng.random());
            (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let v = 25.0;
        let torque = [0.0, 0.0, -900.0, -900.0];
        let mut frames = 0u64;
        let mut until = |c: &mut RadiusCalibration, n: u64| {
            while frames < n {
                let mut f = frame(v + 0.05 * normal(), q.map(|r| v / r), torque, [0.0; 4]);
                f.t = frames as f64 * 1e-3;
                c.update(&f);
                frames += 1;
            }
        };
        // Before min_frames nothing of this run's: FR's carried radius still stands.
        until(&mut c, settings.min_frames - 1);
        assert!(c.ratio(Wheelset::FR).is_some_and(|r| r.carried));
        assert!(c.carried_unchecked(Wheelset::FF) && c.carried_unchecked(Wheelset::FR));
        assert!(!c.carried_unchecked(Wheelset::RF), "nothing carried");
        // Then this run's contradicts it by 1e-3 against σ of 5e-5: dropped at once.
        until(&mut c, settings.min_frames);
        assert!(c.carried_rejected(Wheelset::FR) && !c.carried_rejected(Wheelset::FF));
        let fr = c.ratio(Wheelset::FR).unwrap();
        assert!(!fr.carried && (fr.radius - q[1]).abs() < 2e-4, "{fr:?}");
        // FF keeps the carried radius while its σ is the smaller, checked now; then takes
        // this run's.
        assert!(c.ratio(Wheelset::FF).is_some_and(|r| r.carried));
        assert!(!c.carried_unchecked(Wheelset::FF) && !c.carried_unchecked(Wheelset::FR));
        until(&mut c, 60_000);
        let ff = c.ratio(Wheelset::FF).unwrap();
        assert!(
            !ff.carried && ff.sd < widened && !c.carried_rejected(Wheelset::FF),
            "{ff:?}"
        );
        assert!(
            (ff.radius / q[0] - 1.0).abs() < 4.0 * ff.sd / ff.radius,
            "{ff:?}"
        );
    }

    #[test]
    fn the_creepage_of_a_free_axles_spin_acceleration_is_fitted_beside_its_radius() {
        // v = q Ω + β Ω Ω̇ without noise, Ω̇ sweeping from −0.5 to +0.5 rad/s² on a straight
        // track: the fit recovers q and β (the prior made negligible).
        let (q, beta) = (0.4512, 3.0e-4);
        let settings = CalibrationSettings {
            block_frames: 10,
            min_steady_frames: 1000,
            spin_compliance_sd: 1e6,
            ..CalibrationSettings::default()
        };
        let mut c = RadiusCalibration::new(settings);
        let (omega0, sweep) = (40.0, 20.0);
        for k in 0..20_000 {
            let t = k as f64 * 1e-3;
            let rate = -0.5 + t / sweep;
            let omega = omega0 - 0.5 * t + 0.5 * t * t / sweep;
            let mut f = frame(
                q * omega + beta * omega * rate,
                [omega; 4],
                [0.0; 4],
                [0.0; 4],
            );
            f.t = t;
            c.update(&f);
        }
        let r = c.ratio(Wheelset::FF).unwrap();
        assert!(r.steady && r.frames > 19_000, "{r:?}");
        assert!((r.radius / q - 1.0).abs() < 1e-8, "{r:?}");
        assert!((r.spin_compliance / beta - 1.0).abs() < 1e-3, "{r:?}");
    }
}
