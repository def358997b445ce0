//! The per-frame continuous–discrete Kalman filter on faer, allocation-free once built.
//!
//! Per frame: predict x⁻ = Φ x, P⁻ = Φ P Φᵀ + Q_d, then update with every valid channel of the
//! frame at once (R is diagonal; rows are whitened and sparse). Only the lower triangle of P
//! is stored, so P is symmetric by construction. All in scaled units.

use dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{
    LltParams, cholesky_in_place, cholesky_in_place_scratch,
};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::*;
use faer::{Accum, Mat, MatMut, MatRef, Par, Spec};
use nalgebra::DMatrix;
use vehicle_model::body::{Body, N_BODIES, N_DOF, N_MECH, N_WHEELSETS, Wheelset};
use vehicle_model::filter_model::{N_STATES, force_state, moment_state};
use vehicle_model::quasi_static::CurvingInput;
use vehicle_model::sensors::{Frame, accelerometer_channel};

use crate::design::{FilterDesign, SparseRow};
use crate::estimate::{Counters, Estimate, EstimateHealth};
use crate::riccati;

/// The quasi-static value of mechanical state `k` (SI): the coordinates' positions, zero
/// rates. Force states have none (the input carries the quasi-static forces).
fn quasi_static_state(u: &CurvingInput, k: usize) -> f64 {
    if k >= N_MECH {
        return 0.0;
    }
    let b = Body::ALL[k / 4];
    if k == b.state_y() {
        u.coordinates[b.dof_y()]
    } else if k == b.state_psi() {
        u.coordinates[b.dof_psi()]
    } else {
        0.0
    }
}

/// How often the full Cholesky positive-definiteness check runs (frames).
pub const PD_CHECK_INTERVAL: u64 = 64;

const N: usize = N_STATES;
const NN: usize = N * N;

/// A column-major N×N matrix in one flat buffer, so that the scalar updates run over
/// fixed-length columns and faer sees it as a plain matrix view.
#[derive(Clone)]
struct Square(Vec<f64>);

impl Square {
    fn zeros() -> Self {
        Square(vec![0.0; NN])
    }
    fn from_nalgebra(m: &DMatrix<f64>) -> Self {
        Square(m.as_slice().to_vec())
    }
    fn view(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.0, N, N)
    }
    fn view_mut(&mut self) -> MatMut<'_, f64> {
        MatMut::from_column_major_slice_mut(&mut self.0, N, N)
    }
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.0[j * N + i]
    }
    fn col(&self, j: usize) -> &[f64; N] {
        self.0[j * N..(j + 1) * N]
            .try_into()
            .expect("column length is N")
    }
}

/// One filter step as a pulp SIMD operation (see [`KalmanFilter::step`]).
struct Step<'a> {
    filter: &'a mut KalmanFilter,
    frame: &'a Frame,
    input: Option<&'a CurvingInput>,
}

impl pulp::WithSimd for Step<'_> {
    type Output = Estimate;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Estimate {
        self.filter.step_impl(self.frame, self.input)
    }
}

/// The running filter.
pub struct KalmanFilter {
    /// Health flags of every estimate of this design (the sensor set's).
    design_flags: EstimateHealth,
    phi: Square,
    qd: Square,
    rows: Vec<SparseRow>,
    n_channels: usize,
    inv_sigma: Vec<f64>,
    scale: [f64; N_STATES],
    p0: [f64; N_STATES],
    x: [f64; N_STATES],
    p: Square,
    w: Square,
    chol: Mat<f64>,
    chol_mem: MemBuffer,
    last_seq: Option<u64>,
    frames_since_init: u64,
    converging_frames: u64,
    steady_sd: Option<[f64; 2 * N_WHEELSETS]>,
    max_gap: u64,
    nominal_speed: f64,
    /// The set's own speed and position channels when its frames carry no true ones.
    measured_kinematics: Option<(usize, usize)>,
    counters: Counters,
    /// Channel index of each valid row of this frame, and its whitened value.
    selected: Vec<(usize, f64)>,
    /// B = P H̃ᵀ for the valid rows (N × m, column-major), then L⁻¹-transformed.
    bt: Vec<f64>,
    /// Innovation covariance S = H̃ P H̃ᵀ + I (m × m, lower triangle), then its Cholesky factor.
    s: Mat<f64>,
    /// Whitened innovation ν, then L⁻¹ ν.
    nu: Mat<f64>,
    /// Instruction set chosen at start for the SIMD dispatch.
    arch: pulp::Arch,
    /// Γ̃ (N × 14, column-major): a known load's effect over one frame.
    input_gain: Vec<f64>,
    /// 1 / mass or inertia of every coordinate.
    inverse_mass: [f64; N_DOF],
    /// Whether the lateral channels are inertial (they then read a_cd and V κ on a route).
    inertial: bool,
}

impl KalmanFilter {
    /// Build the filter from a design; computes the steady-state covariance once (to tell
    /// when the filter has converged).
    pub fn new(design: &FilterDesign) -> Self {
        let steady_sd = riccati::steady_state_prior(&design.phi, &design.qd, &design.h)
            .ok()
            .map(|p| {
                let post = riccati::posterior(&p, &design.h);
                let mut sd = [0.0; 2 * N_WHEELSETS];
                for (k, v) in sd.iter_mut().enumerate() {
                    let i = N_MECH + k;
                    *v = post[(i, i)].max(0.0).sqrt() * design.scale[i];
                }
                sd
            });
        let mut p0 = [0.0; N_STATES];
        p0.copy_from_slice(design.p0.as_slice());
        let rate = (1.0 / design.dt).round() as u64;
        let m = design.rows.len();
        let mut f = KalmanFilter {
            design_flags: if design.sensors.is_inertial() {
                EstimateHealth::CREEPAGE_UNMEASURED
            } else {
                EstimateHealth::empty()
            },
            phi: Square::from_nalgebra(&design.phi),
            qd: Square::from_nalgebra(&design.qd),
            rows: design.rows.clone(),
            n_channels: design.n_channels,
            inv_sigma: design.sigma.iter().map(|s| 1.0 / s).collect(),
            scale: design.scale,
            p0,
            x: [0.0; N_STATES],
            p: Square::zeros(),
            w: Square::zeros(),
            chol: Mat::zeros(N, N),
            chol_mem: MemBuffer::new(cholesky_in_place_scratch::<f64>(
                N.max(m),
                Par::Seq,
                Spec::<LltParams, f64>::default(),
            )),
            last_seq: None,
            frames_since_init: 0,
            converging_frames: rate.max(1),
            steady_sd,
            max_gap: rate.max(1),
            nominal_speed: design.nominal_speed,
            measured_kinematics: (design.sensors == vehicle_model::SensorSet::Onboard).then_some((
                vehicle_model::onboard::GROUND_SPEED_CHANNEL,
                vehicle_model::onboard::ODOMETRY_CHANNEL,
            )),
            counters: Counters::default(),
            selected: Vec::with_capacity(m),
            bt: vec![0.0; N * m],
            s: Mat::zeros(m, m),
            nu: Mat::zeros(m, 1),
            arch: pulp::Arch::new(),
            input_gain: design.input_gain.as_slice().to_vec(),
            inverse_mass: design.inverse_mass,
            inertial: design.sensors.is_inertial(),
        };
        f.initialise();
        f
    }

    /// Forget the state: x = 0, P = P₀.
    pub fn initialise(&mut self) {
        self.x = [0.0; N_STATES];
        self.p.0.fill(0.0);
        for i in 0..N {
            self.p.0[i * N + i] = self.p0[i];
        }
        self.frames_since_init = 0;
    }

    /// Read every matrix of the recursion once (Φ, Q_d, P, the work matrix, the update's
    /// buffers), returning a checksum so that the reads are not optimised away: after the
    /// core slept, the next step then finds them in the cache (docs/performance.md).
    pub fn warm(&self) -> f64 {
        let mut sum = 0.0;
        for m in [
            &self.phi.0,
            &self.qd.0,
            &self.p.0,
            &self.w.0,
            &self.bt,
            &self.input_gain,
        ] {
            for v in m.iter() {
                sum += v;
            }
        }
        sum
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The current covariance (scaled units), for checks.
    pub fn covariance_scaled(&self) -> DMatrix<f64> {
        DMatrix::from_fn(N, N, |i, j| self.p_sym(i, j))
    }

    /// The current state estimate (SI).
    pub fn state_si(&self) -> [f64; N_STATES] {
        let mut x = self.x;
        for (v, s) in x.iter_mut().zip(&self.scale) {
            *v *= s;
        }
        x
    }

    /// x⁻ = Φ x (+ Γ̃ u with a known load u), P⁻ = Φ P Φᵀ + Q_d. P is kept as its lower
    /// triangle; the second product computes the lower half only.
    #[inline(always)]
    pub fn predict(&mut self, load: Option<&[f64; N_DOF]>) {
        let mut next = [0.0; N_STATES];
        for (j, &xj) in self.x.iter().enumerate() {
            if xj != 0.0 {
                for (t, &a) in next.iter_mut().zip(self.phi.col(j)) {
                    *t += a * xj;
                }
            }
        }
        if let Some(u) = load {
            for (j, &uj) in u.iter().enumerate() {
                if uj != 0.0 {
                    let col = &self.input_gain[j * N..(j + 1) * N];
                    for (t, &g) in next.iter_mut().zip(col) {
                        *t += g * uj;
                    }
                }
            }
        }
        self.x = next;
        // P is stored as its lower triangle: mirror it once so faer can use one full product.
        for j in 1..N {
            for i in 0..j {
                self.p.0[j * N + i] = self.p.0[i * N + j];
            }
        }
        matmul(
            self.w.view_mut(),
            Accum::Replace,
            self.phi.view(),
            self.p.view(),
            1.0,
            Par::Seq,
        );
        for j in 0..N {
            self.p.0[j * N + j..(j + 1) * N].copy_from_slice(&self.qd.0[j * N + j..(j + 1) * N]);
        }
        triangular::matmul(
            self.p.view_mut(),
            BlockStructure::TriangularLower,
            Accum::Add,
            self.w.view(),
            BlockStructure::Rectangular,
            self.phi.view().transpose(),
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        );
    }

    /// Entry (i, j) of the symmetric P from its stored lower triangle.
    #[inline]
    fn p_sym(&self, i: usize, j: usize) -> f64 {
        if i >= j {
            self.p.at(i, j)
        } else {
            self.p.at(j, i)
        }
    }

    /// Measurement update with every valid channel of the frame at once, in whitened units
    /// (R = I): S = H̃PH̃ᵀ + I = LLᵀ, Y = L⁻¹H̃P, x += Yᵀ L⁻¹ν, P −= YᵀY. It equals the sequence
    /// of scalar updates, with the heavy parts on faer's SIMD kernels; only the lower triangle
    /// of P is stored and written. Returns the number of channels used, or `None` if S is
    /// not positive definite (P is then broken and the caller resets).
    #[inline(always)]
    fn update(
        &mut self,
        frame: &Frame,
        input: Option<&CurvingInput>,
        flags: &mut EstimateHealth,
    ) -> Option<usize> {
        self.selected.clear();
        for r in 0..self.rows.len() {
            if r >= self.n_channels {
                // Anchor pseudo-measurement of one state: its quasi-static value on a route
                // (the coordinates are the mechanical states' positions), else 0.
                let z = match input {
                    Some(u) => self.rows[r]
                        .terms
                        .iter()
                        .map(|&(k, c)| c * quasi_static_state(u, k) / self.scale[k])
                        .sum(),
                    None => 0.0,
                };
                self.selected.push((r, z));
                continue;
            }
            let z = match input {
                Some(u) if self.inertial => frame.values[r] - self.known_reading(u, r),
                _ => frame.values[r],
            };
            if frame.is_valid(r) && z.is_finite() {
                self.selected.push((r, z * self.inv_sigma[r]));
            } else {
                self.counters.invalid_channels += 1;
                *flags |= EstimateHealth::INVALID_CHANNELS;
            }
        }
        let m = self.selected.len();
        let used = self
            .selected
            .iter()
            .filter(|(r, _)| *r < self.n_channels)
            .count();
        if used == 0 && m == 0 {
            return Some(0);
        }
        // Bᵀ = P H̃ᵀ: column i is Σ c·P[:, k] over the terms of row i (P read symmetrically:
        // rows above k from row k of the lower triangle).
        let mut bt = std::mem::take(&mut self.bt);
        for (i, &(r, z)) in self.selected.iter().enumerate() {
            let col: &mut [f64; N] = (&mut bt[i * N..(i + 1) * N]).try_into().expect("N");
            col.fill(0.0);
            let mut hx = 0.0;
            for &(k, c) in &self.rows[r].terms {
                hx += c * self.x[k];
                for (row, b) in col.iter_mut().enumerate().take(k) {
                    *b += c * self.p.at(k, row);
                }
                for (b, &pk) in col[k..].iter_mut().zip(&self.p.0[k * N + k..(k + 1) * N]) {
                    *b += c * pk;
                }
            }
            self.nu[(i, 0)] = z - hx;
        }
        self.bt = bt;
        // S = H̃ Bᵀ + I, lower triangle.
        for l in 0..m {
            let bl = &self.bt[l * N..(l + 1) * N];
            for i in l..m {
                let (r, _) = self.selected[i];
                let v: f64 = self.rows[r].terms.iter().map(|&(k, c)| c * bl[k]).sum();
                self.s[(i, l)] = v + if i == l { 1.0 } else { 0.0 };
            }
        }
        let stack = MemStack::new(&mut self.chol_mem);
        let mut s = self.s.as_mut().submatrix_mut(0, 0, m, m);
        cholesky_in_place(
            s.rb_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .ok()?;
        let l = self.s.as_ref().submatrix(0, 0, m, m);
        let mut bt = MatMut::from_column_major_slice_mut(&mut self.bt[..N * m], N, m);
        solve_lower_triangular_in_place(l, bt.rb_mut().transpose_mut(), Par::Seq);
        solve_lower_triangular_in_place(l, self.nu.as_mut().subrows_mut(0, m), Par::Seq);
        for i in 0..m {
            let w = self.nu[(i, 0)];
            for (x, &y) in self.x.iter_mut().zip(&self.bt[i * N..(i + 1) * N]) {
                *x += y * w;
            }
        }
        let y = MatRef::from_column_major_slice(&self.bt[..N * m], N, m);
        triangular::matmul(
            self.p.view_mut(),
            BlockStructure::TriangularLower,
            Accum::Add,
            y,
            BlockStructure::Rectangular,
            y.transpose(),
            BlockStructure::Rectangular,
            -1.0,
            Par::Seq,
        );
        Some(used)
    }

    /// What lateral channel `r` of an inertial set reads beyond the filter's C x on a route:
    /// an accelerometer a_cd and the known load's acceleration, a gyro the tangent's V κ.
    #[inline(always)]
    fn known_reading(&self, u: &CurvingInput, r: usize) -> f64 {
        if r >= 2 * N_BODIES {
            return 0.0;
        }
        let b = Body::ALL[r / 2];
        if r == accelerometer_channel(b) {
            u.cant_deficiency[b.index()] + u.load[b.dof_y()] * self.inverse_mass[b.dof_y()]
        } else {
            u.tangent_yaw_rate[b.index()]
        }
    }

    #[inline(always)]
    fn covariance_is_valid(&mut self, full_check: bool) -> bool {
        for i in 0..N {
            let d = self.p.at(i, i);
            if !(d.is_finite() && d > 0.0) {
                return false;
            }
        }
        if !full_check {
            return true;
        }
        self.chol.copy_from(self.p.view());
        let stack = MemStack::new(&mut self.chol_mem);
        cholesky_in_place(
            self.chol.as_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .is_ok()
    }

    /// Process one frame: predict over any gap, update with its valid channels, check P.
    ///
    /// The work runs under pulp's run-time dispatch, so the loops around the faer kernels are
    /// compiled for the best instruction set the CPU has (AVX2+FMA, AVX-512, …) while the
    /// binary stays portable.
    pub fn step(&mut self, frame: &Frame) -> Estimate {
        self.step_on(frame, None)
    }

    /// [`KalmanFilter::step`] on a route: `input` is the route's known load and quasi-static
    /// solution where the frame was taken ([`vehicle_model::quasi_static`]). The force
    /// states then carry each wheelset's force beyond the quasi-static one, and the estimate
    /// reports their sum.
    pub fn step_on(&mut self, frame: &Frame, input: Option<&CurvingInput>) -> Estimate {
        let arch = self.arch;
        arch.dispatch(Step {
            filter: self,
            frame,
            input,
        })
    }

    #[inline(always)]
    fn step_impl(&mut self, frame: &Frame, input: Option<&CurvingInput>) -> Estimate {
        let mut flags = self.design_flags;
        match self.last_seq {
            None => {}
            Some(last) if frame.seq > last && frame.seq - last <= self.max_gap => {
                let steps = frame.seq - last;
                if steps > 1 {
                    flags |= EstimateHealth::GAP;
                    self.counters.gap_frames += steps - 1;
                }
                for _ in 0..steps {
                    self.predict(input.map(|u| &u.load));
                }
            }
            Some(_) => {
                flags |= EstimateHealth::RESTART;
                self.counters.restarts += 1;
                self.initialise();
            }
        }
        self.last_seq = Some(frame.seq);
        // `None`: S = H̃PH̃ᵀ + I is not positive definite, so P is broken; reset below.
        let update = self.update(frame, input, &mut flags);
        let used = update.unwrap_or(0);
        if used == 0 {
            flags |= EstimateHealth::PREDICT_ONLY;
        }
        self.counters.frames += 1;
        self.frames_since_init += 1;
        let full_check = self.counters.frames.is_multiple_of(PD_CHECK_INTERVAL);
        if update.is_none()
            || !self.covariance_is_valid(full_check)
            || self.x.iter().any(|v| !v.is_finite())
        {
            flags |= EstimateHealth::RESET;
            self.counters.resets += 1;
            self.initialise();
        }
        self.estimate(frame, input, flags)
    }

    #[inline(always)]
    fn estimate(
        &self,
        frame: &Frame,
        input: Option<&CurvingInput>,
        mut flags: EstimateHealth,
    ) -> Estimate {
        let x = self.state_si();
        let sd = |i: usize| self.p.at(i, i).max(0.0).sqrt() * self.scale[i];
        // A frame's true speed and position, else the radar's and the odometry's.
        let (measured_speed, position) = match self.measured_kinematics {
            Some((v, s)) if !frame.speed.is_finite() => (
                frame.channel(v).unwrap_or(f64::NAN),
                frame.channel(s).unwrap_or(f64::NAN),
            ),
            _ => (frame.speed, frame.position),
        };
        // The speed reported is the one measured (at rest too); the creepage divides by it
        // no lower than 0.5 m/s. Frames without any speed take the nominal one.
        let speed = if measured_speed.is_finite() {
            measured_speed
        } else {
            self.nominal_speed
        };
        let creep_speed = if speed > 0.5 { speed } else { 0.5 };
        let (force_qs, moment_qs) = input.map_or(([0.0; N_WHEELSETS], [0.0; N_WHEELSETS]), |u| {
            (u.force, u.moment)
        });
        let force = Wheelset::ALL.map(|w| x[force_state(w)] + force_qs[w.index()]);
        let moment = Wheelset::ALL.map(|w| x[moment_state(w)] + moment_qs[w.index()]);
        let force_sd = Wheelset::ALL.map(|w| sd(force_state(w)));
        let moment_sd = Wheelset::ALL.map(|w| sd(moment_state(w)));
        let creepage = Wheelset::ALL.map(|w| {
            let b = w.body();
            x[b.state_ydot()] / creep_speed - x[b.state_psi()]
        });
        let converging = match &self.steady_sd {
            Some(steady) => force_sd
                .iter()
                .chain(&moment_sd)
                .zip(steady)
                .any(|(s, st)| *s > 1.5 * st),
            None => self.frames_since_init < self.converging_frames,
        };
        if converging {
            flags |= EstimateHealth::CONVERGING;
        }
        let mut states = [0.0; N_MECH];
        states.copy_from_slice(&x[..N_MECH]);
        Estimate {
            seq: frame.seq,
            t: frame.t,
            speed,
            position,
            force,
            moment,
            force_sd,
            moment_sd,
            creepage,
            states,
            health: flags,
            counters: self.counters,
        }
    }
}
