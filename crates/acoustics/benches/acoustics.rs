//! Benchmarks mirroring `src`: per-fix multilateration (linear (1.2), NLS with covariance),
//! one placement optimization run, one calibration.
//!
//! Run (short): `cargo bench -p ultrapose-acoustics -- --quick`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use ultrapose_acoustics::calibration::{CalibrationSetup, calibrate};
use ultrapose_acoustics::multilateration::{NlsOptions, TofModel, linear_fix, locate, nls_fix};
use ultrapose_acoustics::placement::{PlacementOptions, optimize_directions};

fn mics() -> [Point3<f64>; 5] {
    [
        Point3::new(1.5, 0.149, 0.0),
        Point3::new(0.5, 1.149, 0.0),
        Point3::new(0.5, 0.149, 1.0),
        Point3::new(-0.3, -0.5, 0.8),
        Point3::new(1.1, -0.6, -0.4),
    ]
}

fn multilateration(c: &mut Criterion) {
    let mics = mics();
    let model = TofModel::constant(343.0);
    let s = Point3::new(0.52, 0.16, 0.03);
    // a little noise (0.1 us) so that NLS has work to do
    let noise = [0.7e-7, -1.1e-7, 0.4e-7, 0.9e-7, -0.3e-7];
    let tofs: Vec<Option<f64>> = mics
        .iter()
        .zip(noise)
        .map(|(m, n)| Some(model.tof(&s, m) + n))
        .collect();
    let ranges: Vec<Option<f64>> = tofs.iter().map(|t| t.map(|t| t * 343.0)).collect();
    let opts = NlsOptions::default();
    c.bench_function("linear_fix (1.2), 5 mics", |b| {
        b.iter(|| linear_fix(black_box(&mics), black_box(&ranges)).unwrap())
    });
    let start = linear_fix(&mics, &ranges).unwrap();
    c.bench_function("nls_fix from linear start, 5 mics", |b| {
        b.iter(|| {
            nls_fix(
                black_box(&mics),
                black_box(&tofs),
                &[1e-7],
                &model,
                start,
                &opts,
            )
            .unwrap()
        })
    });
    c.bench_function("locate (linear + NLS + covariance), 5 mics", |b| {
        b.iter(|| {
            locate(
                black_box(&mics),
                black_box(&tofs),
                &[1e-7],
                &model,
                None,
                &opts,
            )
            .unwrap()
        })
    });
    let three = &mics[..3];
    let t3 = &tofs[..3];
    c.bench_function("locate, 3 mics with prior", |b| {
        b.iter(|| {
            locate(
                black_box(three),
                black_box(t3),
                &[1e-7],
                &model,
                Some(Point3::new(0.5, 0.149, 0.0)),
                &opts,
            )
            .unwrap()
        })
    });
}

fn placement(c: &mut Criterion) {
    let mut g = c.benchmark_group("placement");
    g.sample_size(10);
    for (n, cm) in [(4usize, true), (5, true), (6, true)] {
        g.bench_function(
            format!("optimize_directions {n} mics common-mode, 40 starts"),
            |b| {
                b.iter(|| {
                    optimize_directions(black_box(n), cm, &PlacementOptions::default()).unwrap()
                })
            },
        );
    }
    g.finish();
}

fn calibration(c: &mut Criterion) {
    let mics = mics();
    let mut senders = Vec::new();
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                senders.push(Point3::new(
                    0.5 + 0.2 * i as f64,
                    0.15 + 0.2 * j as f64,
                    0.1 + 0.2 * k as f64,
                ));
            }
        }
    }
    let tofs: Vec<Vec<Option<f64>>> = senders
        .iter()
        .map(|s| {
            mics.iter()
                .map(|m| Some((m - s).norm() / 343.0 + 0.3e-6))
                .collect()
        })
        .collect();
    let mut g = c.benchmark_group("calibration");
    g.sample_size(20);
    g.bench_function("calibrate 5 mics, 27 positions, c and HD estimated", |b| {
        b.iter(|| {
            calibrate(
                black_box(&senders),
                black_box(&tofs),
                &CalibrationSetup::default(),
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, multilateration, placement, calibration);
criterion_main!(benches);
