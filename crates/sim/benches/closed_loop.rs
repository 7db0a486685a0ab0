//! Closed-loop benchmarks: TC1-KP1 runs (62 s simulated, 1 kHz plant sub-steps), noise-free and
//! with the ultrasound sensor and EKF in the loop (issue 11 target: <= 50 ms per run).
//! Issue 4 asks for simulated seconds per wall second: 62 s / (time per run).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ultrapose_sim::{IdealMeasurement, Simulation, preset};

fn closed_loop(c: &mut Criterion) {
    let sim = Simulation::new(preset("tc1-kp1").unwrap()).unwrap();
    c.bench_function("closed_loop/tc1_kp1_62s_ideal", |b| {
        b.iter(|| black_box(sim.run(&mut IdealMeasurement).unwrap()))
    });
    // The complete system: noise realization (NC1), TOFs, reference filter and EKF in the loop.
    let noisy = Simulation::new(preset("tc1-kp1-nc1").unwrap()).unwrap();
    c.bench_function("closed_loop/tc1_kp1_nc1_62s_sensor_ekf", |b| {
        b.iter(|| black_box(noisy.run_seeded(0).unwrap()))
    });
    let compensated = Simulation::new(preset("tc1-kp1-nc1-compensated").unwrap()).unwrap();
    c.bench_function("closed_loop/tc1_kp1_nc1_compensated_62s", |b| {
        b.iter(|| black_box(compensated.run_seeded(0).unwrap()))
    });
    // Monte Carlo: 100 complete-system TC1 runs on all cores (issue 11: 1000 runs <= 60 s).
    let mut group = c.benchmark_group("montecarlo");
    group.sample_size(10);
    group.bench_function("tc1_kp1_nc1_100_runs", |b| {
        b.iter(|| {
            black_box(
                ultrapose_sim::run_sweep(0..100, 1, None, &|| {}, |_, seed| {
                    noisy
                        .run_seeded(seed)
                        .map(|o| vec![o.summary.tracking_error_mm.std[1]])
                })
                .unwrap(),
            )
        })
    });
    group.finish();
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
