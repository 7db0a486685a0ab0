//! Closed-loop benchmarks: a noise-free TC1-KP1 run (62 s simulated, 1 kHz plant sub-steps).
//! Issue 4 asks for simulated seconds per wall second: 62 s / (time per run).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ultrapose_sim::{IdealMeasurement, Simulation, preset};

fn closed_loop(c: &mut Criterion) {
    let sim = Simulation::new(preset("tc1-kp1").unwrap()).unwrap();
    c.bench_function("closed_loop/tc1_kp1_62s_ideal", |b| {
        b.iter(|| black_box(sim.run(&mut IdealMeasurement).unwrap()))
    });
    c.bench_function("closed_loop/setup_tc1_kp1", |b| {
        b.iter(|| black_box(Simulation::new(preset("tc1-kp1").unwrap()).unwrap()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(5));
    targets = closed_loop
}
criterion_main!(benches);
