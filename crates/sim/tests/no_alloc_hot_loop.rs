//! The closed loop allocates only per run, never per step: the number of heap allocations of
//! a run does not depend on how many steps it simulates, with the ideal measurement and with the
//! ultrasound sensor and EKF in the loop, regular and compensated (the compensation gains are
//! recomputed at 5 Hz in preallocated storage).
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use ultrapose_sim::{Simulation, preset};

struct Counting;

thread_local! {
    // Per thread: the test harness's other threads allocate at unpredictable times.
    // A const-initialized Cell needs no allocation and no destructor, so it is safe to use
    // inside the allocator.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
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

fn allocations_of_run(preset_name: &str, duration_s: f64) -> usize {
    let mut scenario = preset(preset_name).unwrap();
    scenario.duration_s = duration_s;
    let seed = scenario.seed;
    let sim = Simulation::new(scenario).unwrap();
    let before = allocations();
    let out = sim.run_seeded(seed).unwrap();
    let after = allocations();
    drop(out);
    after - before
}

#[test]
fn run_allocations_do_not_grow_with_the_number_of_steps() {
    for name in [
        "tc1-kp1",
        "ts1-compensated",
        "tc3-kp2",
        "tc1-kp1-nc1",
        "tc1-kp1-nc1-compensated",
    ] {
        let short = allocations_of_run(name, 2.0);
        let long = allocations_of_run(name, 20.0);
        assert_eq!(
            short, long,
            "{name}: {short} allocations for 2 s, {long} for 20 s"
        );
    }
}
