//! Benchmarks of the PUMA 600 closed form and the generic DH chain.
//! Target (issue 11): PUMA IK <= 200 ns on the 2-core CI machine.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use ultrapose_kinematics::{Configuration, KinematicErrorParams, Puma600};

fn puma(c: &mut Criterion) {
    let robot = Puma600::nominal().with_errors(&KinematicErrorParams::kp1());
    let q = Vector3::new(0.2, -0.5, 0.3);
    let p = Point3::new(0.5, 0.149, 0.0);
    let chain = robot.to_dh_chain();
    c.bench_function("puma600/forward", |b| {
        b.iter(|| robot.forward(black_box(&q)))
    });
    c.bench_function("puma600/jacobian", |b| {
        b.iter(|| robot.jacobian(black_box(&q)))
    });
    c.bench_function("puma600/inverse", |b| {
        b.iter(|| robot.inverse(black_box(&p), Configuration::LEFT_UP))
    });
    c.bench_function("dh_chain/position", |b| {
        b.iter(|| chain.position(black_box(q.as_slice())))
    });
    c.bench_function("dh_chain/position_jacobian", |b| {
        b.iter(|| chain.position_jacobian(black_box(q.as_slice())))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = puma
}
criterion_main!(benches);
