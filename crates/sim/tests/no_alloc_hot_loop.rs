//! The closed loop allocates only per run, never per step: the number of heap allocations of
//! a run does not depend on how many steps it simulates, with the ideal measurement and with the
//! ultrasound sensor and EKF in the loop (regular). The compensated estimator still allocates when
//! it recomputes its compensation gains (5 Hz); see docs/benchmarks.md.
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use ultrapose_sim::{Simulation, preset};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_of_run(preset_name: &str, duration_s: f64) -> usize {
    let mut scenario = preset(preset_name).unwrap();
    scenario.duration_s = duration_s;
    let seed = scenario.seed;
    let sim = Simulation::new(scenario).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let out = sim.run_seeded(seed).unwrap();
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    drop(out);
    after - before
}

#[test]
fn run_allocations_do_not_grow_with_the_number_of_steps() {
    // One test function: the counter is global, parallel tests would disturb it.
    for name in ["tc1-kp1", "ts1-compensated", "tc3-kp2", "tc1-kp1-nc1"] {
        let short = allocations_of_run(name, 2.0);
        let long = allocations_of_run(name, 20.0);
        assert_eq!(
            short, long,
            "{name}: {short} allocations for 2 s, {long} for 20 s"
        );
    }
}
