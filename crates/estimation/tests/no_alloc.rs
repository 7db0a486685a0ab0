//! The per-sample paths do not allocate: EKF step, reference-filter update and tick, and the
//! combined estimator, regular and compensated (including the recomputation of the
//! compensation gains).
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::estimator::{EstimatorInput, UltrasoundEstimator};
use ultrapose_estimation::thesis_estimator_config;
use ultrapose_turbulence::realize::NoiseSet;

struct Counting;

thread_local! {
    // Per thread: the test harness's other threads allocate at unpredictable times. A
    // const-initialized Cell needs no allocation and no destructor inside the allocator.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn estimator_steps_do_not_allocate() {
    for compensated in [false, true] {
        let allocations = allocations_in_2000_steps(compensated);
        assert_eq!(
            allocations, 0,
            "compensated {compensated}: allocations in 2000 samples"
        );
    }
}

fn allocations_in_2000_steps(compensated: bool) -> usize {
    let centre = Point3::new(0.5, 0.149, 0.0);
    let cfg = thesis_estimator_config(centre, &NoiseSet::NC1, 3e-10, compensated).unwrap();
    let atm = cfg.references[0].prior;
    let mics = cfg.ekf.microphones.clone();
    let mut est = UltrasoundEstimator::new(cfg).unwrap();
    let reference: Vec<Option<f64>> = mics
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &centre, m)))
        .collect();
    let mut partial = reference.clone();
    partial[2] = None; // exercises the reference filter's time-varying update
    let mut tof = vec![None; 3];
    let mut run = |from: u64, to: u64, tof: &mut Vec<Option<f64>>| {
        for tick in from..to {
            let yn = centre + Vector3::new(0.2 * (tick as f64 * 0.01).cos(), 0.2, 0.0);
            for (i, m) in mics.iter().enumerate() {
                tof[i] = if tick % 7 == 3 && i == 1 {
                    None
                } else {
                    Some(inverse_velocity_tof(
                        &atm,
                        &(yn + Vector3::new(1e-3, 0.0, 0.0)),
                        m,
                    ))
                };
            }
            est.step(&EstimatorInput {
                tick,
                nominal_position: yn,
                tof_s: tof,
                reference_tof_s: Some(if tick == 500 { &partial } else { &reference }),
                qa_m2_per_s3: None,
            })
            .unwrap();
        }
    };
    run(0, 10, &mut tof); // warm up
    let before = ALLOCATIONS.with(Cell::get);
    run(10, 2010, &mut tof); // 2000 samples, 80 reference updates
    let after = ALLOCATIONS.with(Cell::get);
    after - before
}
