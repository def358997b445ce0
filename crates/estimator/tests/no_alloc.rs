//! Once running, a filter step allocates nothing (counting global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use estimator::{FilterDesign, KalmanFilter, Tuning};
use vehicle_model::sensors::Frame;
use vehicle_model::{NoiseSigmas, SensorSet, VehicleParams};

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
fn filter_step_does_not_allocate() {
    for set in SensorSet::ALL {
        let d = FilterDesign::new(
            &VehicleParams::ward2011(),
            &Tuning::tuned_default(),
            set,
            &NoiseSigmas::default(),
            1e-3,
        );
        let mut f = KalmanFilter::new(&d);
        let values = vec![1e-4; set.n_channels()];
        let mut frame = Frame::new(0, 0.0, 20.0, 0.0, &values);
        for k in 0..10 {
            frame.seq = k;
            f.step(&frame);
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 10..2010 {
            frame.seq = k + k / 100; // include gaps
            frame.valid = if k % 3 == 0 {
                frame.valid & !4
            } else {
                (1 << set.n_channels()) - 1
            };
            std::hint::black_box(f.step(&frame));
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{} allocations in 2000 steps ({})",
            after - before,
            set.name()
        );
    }
}
