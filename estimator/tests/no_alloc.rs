//! Once running, a filter step and a smoother push allocate nothing, nor the whole stage on
//! a route (counting global allocator). One test, so that no other test allocates while it counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use estimator::smoother::FixedLagSmoother;
use estimator::{EstimatorStage, FilterDesign, KalmanFilter, StageSettings, Tuning};
use vehicle_model::sensors::Frame;
use vehicle_model::{NoiseSigmas, Route, SensorSet, VehicleParams, Wheelset};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn filter_step_and_smoother_push_do_not_allocate() {
    for set in SensorSet::ALL {
        let d = FilterDesign::new(
            &VehicleParams::ward2011(),
            &Tuning::tuned_default(),
            set,
            &NoiseSigmas::default(),
            1e-3,
        );
        let mut f = KalmanFilter::new(&d);
        // The inertial set without the anchors of its own tuning has no steady state (absolute
        // position unobservable), so no smoother.
        let mut smoother = FixedLagSmoother::new(&d, 15).ok();
        assert_eq!(smoother.is_some(), !set.is_inertial());
        let values = vec![1e-4; set.n_channels()];
        let mut frame = Frame::new(0, 0.0, 20.0, 0.0, &values);
        for k in 0..10 {
            frame.seq = k;
            let estimate = f.step(&frame);
            if let Some(sm) = &mut smoother {
                sm.push(&estimate);
            }
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 10..2010 {
            frame.seq = k + k / 100; // include gaps
            frame.valid = if k % 3 == 0 {
                frame.valid & !4
            } else {
                (1 << set.n_channels()) - 1
            };
            let estimate = f.step(&frame);
            if let Some(sm) = &mut smoother {
                std::hint::black_box(sm.push(&estimate));
            }
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{} allocations in 2000 steps and pushes ({})",
            after - before,
            set.name()
        );
    }
    // The stage on a route through a transition into the curve: the route's inputs, the
    // bump stops, the odometry's correction and the smoother's known load; onboard, the
    // radius calibration and the longitudinal estimation too.
    // Full-state-onboard: the full-state filter, the longitudinal estimation and Tγ.
    for set in [
        SensorSet::FullState,
        SensorSet::Onboard,
        SensorSet::FullStateOnboard,
    ] {
        let mut stage = EstimatorStage::new(StageSettings {
            route: Some(Route::preset("demo").unwrap()),
            ..StageSettings::shipped()
        });
        let mut values = vec![1e-4; set.n_channels()];
        let frame_at = |k: u64, values: &mut Vec<f64>| {
            let position = 380.0 + 0.02 * k as f64;
            if let Some(o) = set.longitudinal_offset() {
                // Axles rolling at the radar's speed under a brake torque: the longitudinal
                // estimation's every path, its block fit included, and the calibration's.
                for w in Wheelset::ALL {
                    values[vehicle_model::onboard::omega_channel(w) + o] = 20.0 / 0.46;
                    values[vehicle_model::onboard::torque_channel(w) + o] =
                        if k % 2000 < 1000 { -1e3 } else { 0.0 };
                    values[vehicle_model::onboard::wsp_channel(w) + o] = 0.0;
                }
                values[vehicle_model::onboard::GROUND_SPEED_CHANNEL + o] = 20.0;
                values[vehicle_model::onboard::ODOMETRY_CHANNEL + o] = position;
            }
            if set.carries_true_kinematics() {
                Frame::new(k, k as f64 * 1e-3, 20.0, position, values)
            } else {
                Frame::new(k, k as f64 * 1e-3, f64::NAN, f64::NAN, values)
            }
        };
        for k in 0..10 {
            std::hint::black_box(stage.estimate(&frame_at(k, &mut values), set).unwrap());
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 10..6010 {
            std::hint::black_box(stage.estimate(&frame_at(k, &mut values), set).unwrap());
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        if set.longitudinal_offset().is_some() {
            let l = stage.longitudinal().expect("longitudinal channels");
            assert!(l.fitted_blocks() > 50 && l.failed_tachometer_frames() == 0);
        }
        assert_eq!(
            after - before,
            0,
            "{} allocations on the route ({})",
            after - before,
            set.name()
        );
    }
}
