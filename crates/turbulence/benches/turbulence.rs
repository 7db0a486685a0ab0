//! Benchmarks: P_II per ray pair (quadrature at 1e-8 and 1e-12, closed forms, App. A), the
//! cost of a TC1 noise realization (62 s) per simulated second, and the identification of a
//! recording (`identify`: 1 h at 50 Hz of one ray, where the band fit took 10-22 s and 537 s
//! on a drifting record, about 0.14 s now; 4000 s at 2 Hz of the eight Fig. 6.6 channels
//! with the joint likelihood).

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use std::hint::black_box;
use ultrapose_turbulence::realize::{Interpolation, NoiseSet, PathNoise, VirtualPath};
use ultrapose_turbulence::space::*;

fn pairs() -> Vec<(&'static str, Ray, Ray)> {
    let c = Point3::new(0.5, 0.149, 0.0);
    let m = c + Vector3::x();
    let s1 = c + Vector3::new(0.2, 0.0, 0.0);
    let s2 = c + Vector3::new(0.2 * 0.5f64.cos(), 0.2 * 0.5f64.sin(), 0.0);
    vec![
        ("shared_mic", Ray::new(s1, m), Ray::new(s2, m)),
        ("skew", Ray::new(s1, m), Ray::new(c, c + Vector3::y())),
        (
            "collinear",
            Ray::new(c, m),
            Ray::new(c, c + Vector3::new(0.6, 0.0, 0.0)),
        ),
        ("same_ray", Ray::new(c, m), Ray::new(c, m)),
    ]
}

fn bench_pii(cr: &mut Criterion) {
    let k = SpaceKernel::exponential(0.6).unwrap();
    let g = SpaceKernel::gaussian(0.38).unwrap();
    let mut group = cr.benchmark_group("p_ii");
    for (name, a, b) in pairs() {
        for tol in [1e-8, 1e-12] {
            group.bench_function(format!("exponential/{name}/tol{tol:e}"), |bn| {
                bn.iter(|| {
                    p_ii_with_tolerance(black_box(&k), black_box(&a), black_box(&b), tol).value_m2
                })
            });
        }
        group.bench_function(format!("gaussian/{name}/tol1e-8"), |bn| {
            bn.iter(|| {
                p_ii_with_tolerance(black_box(&g), black_box(&a), black_box(&b), 1e-8).value_m2
            })
        });
    }
    let (_, a, b) = pairs().remove(0);
    group.bench_function("nested_reference/shared_mic/tol1e-8", |bn| {
        bn.iter(|| p_ii_nested(black_box(&k), black_box(&a), black_box(&b), 1e-8).value_m2)
    });
    group.bench_function("closed/eq_6_13", |bn| {
        bn.iter(|| variance_exponential_closed(black_box(1.0), black_box(0.6)))
    });
    group.bench_function("closed/eq_6_14", |bn| {
        bn.iter(|| correlation_collinear_closed(black_box(1.0), black_box(1.6), black_box(0.6)))
    });
    group.bench_function("closed/app_a", |bn| {
        bn.iter(|| {
            app_a_approximation(
                black_box(1.0),
                black_box(1.3),
                black_box(0.7),
                black_box(0.6),
            )
        })
    });
    group.bench_function("closed/app_a_printed", |bn| {
        bn.iter(|| {
            app_a_printed(
                black_box(1.0),
                black_box(1.6),
                black_box(0.7),
                black_box(0.6),
            )
        })
    });
    group.finish();
}

fn bench_realization(cr: &mut Criterion) {
    // TC1 (Sec. 8.1.1): circle c = (0.5, 0.149, 0) m, r = 0.2 m, f0 = 0.02 Hz, three mics 1 m
    // from the centre along +x, +y, +z, one reference sender at the centre, 62 s; NC1.
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let c = Point3::new(0.5, 0.149, 0.0);
    let mics = [c + Vector3::x(), c + Vector3::y(), c + Vector3::z()];
    let path = VirtualPath::circle(c, 0.2, 12, 0.0).unwrap();
    let w = 2.0 * std::f64::consts::PI * 0.02;
    let traj = move |t: f64| {
        // Constant angular acceleration for Ta = 1 s, then constant rate (REPRODUCTION.md).
        let phi = if t < 1.0 {
            0.5 * w * t * t
        } else {
            w * (t - 0.5)
        };
        c + Vector3::new(0.2 * phi.cos(), 0.2 * phi.sin(), 0.0)
    };
    let mut group = cr.benchmark_group("realization_tc1_62s");
    group.sample_size(10);
    group.bench_function("realize", |bn| {
        bn.iter(|| PathNoise::realize(&cfg, &path, &[c], &mics, traj, 62.0, set.seed).unwrap())
    });
    group.bench_function("realize_kriging_12", |bn| {
        bn.iter(|| {
            PathNoise::realize_with(
                &cfg,
                &path,
                &[c],
                &mics,
                traj,
                62.0,
                set.seed,
                Interpolation::Kriging { neighbours: 12 },
            )
            .unwrap()
        })
    });
    let noise = PathNoise::realize(&cfg, &path, &[c], &mics, traj, 62.0, set.seed).unwrap();
    group.bench_function("sample_62s_at_50hz", |bn| {
        let mut mv = [0.0; 3];
        let mut rf = [0.0; 3];
        bn.iter(|| {
            let mut acc = 0.0;
            for k in 0..3100 {
                noise.sample_into(k as f64 * 0.02, &mut mv, &mut rf);
                acc += mv[0] + rf[0];
            }
            acc
        })
    });
    group.finish();
}

fn bench_identify(cr: &mut Criterion) {
    use ultrapose_turbulence::identify::{
        IdentifyOptions, fit_time_model, identify, synthetic_recording,
    };
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let white = set.white_noise().unwrap();
    let one = vec![Ray::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0))];
    let hour_50hz = synthetic_recording(&cfg, &white, &one, 180_000, 0.02, 1).unwrap();
    let mics: Vec<Point3<f64>> = (0..4)
        .map(|i| Point3::new(0.4 * i as f64, 0.0, 0.0))
        .collect();
    let senders = [Point3::new(-0.3, 0.0, 0.0), Point3::new(-0.65, 0.0, 0.0)];
    let fig_6_6: Vec<Ray> = senders
        .iter()
        .flat_map(|s| mics.iter().map(move |m| Ray::new(*s, *m)))
        .collect();
    let fig_4000s = synthetic_recording(&cfg, &white, &fig_6_6, 8000, 0.5, 1).unwrap();
    let mut group = cr.benchmark_group("identify");
    group.sample_size(10);
    group.bench_function("one_ray_1h_50hz", |bn| {
        bn.iter(|| identify(black_box(&hour_50hz), &IdentifyOptions::default()).unwrap())
    });
    group.bench_function("time_model_only_1h_50hz", |bn| {
        bn.iter(|| fit_time_model(black_box(&hour_50hz.samples), 0.02, 3, 2).unwrap())
    });
    group.bench_function("fig_6_6_4000s_2hz_joint", |bn| {
        bn.iter(|| identify(black_box(&fig_4000s), &IdentifyOptions::default()).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_pii, bench_realization, bench_identify);
criterion_main!(benches);
