//! Benchmarks: EKF step (3 and 6 channels), reference-filter update and tick, the combined
//! estimator step, the covariance analysis, and an open-loop TC1 run (62 s at 50 Hz with the
//! NC1 realization and a synthetic 1.5 mm kinematic error).
//!
//! `cargo bench -p ultrapose-estimation --bench estimation -- --quick`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::covariance::{CovarianceAnalysisConfig, suboptimal};
use ultrapose_estimation::estimator::{EstimatorInput, UltrasoundEstimator};
use ultrapose_estimation::{
    ChannelNoise, Ekf, EkfConfig, EkfInput, ReferenceFilter, thesis_estimator_config,
    thesis_microphones,
};
use ultrapose_turbulence::realize::{NoiseSet, PathNoise, VirtualPath};

const CENTRE: Point3<f64> = Point3::new(0.5, 0.149, 0.0);

fn atmosphere() -> InverseSpeedModel {
    InverseSpeedModel {
        reference_m: CENTRE,
        n_r_s_per_m: 1.0 / 342.0,
        n_grad_s_per_m2: 4.4e-6,
    }
}

fn ekf_step(c: &mut Criterion, n_mics: usize) {
    let mut mics = thesis_microphones(CENTRE);
    if n_mics == 6 {
        for i in 0..3 {
            mics.push(CENTRE - (mics[i] - CENTRE));
        }
    }
    let noise = ChannelNoise::from_noise_set(&NoiseSet::NC1).unwrap();
    let ekf = Ekf::new(EkfConfig::new(mics.clone(), noise, 3e-10)).unwrap();
    let mut state = ekf.initial_state();
    let atm = atmosphere();
    let y = CENTRE + Vector3::new(0.2, 0.0, 0.0);
    let tof: Vec<Option<f64>> = mics
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &y, m)))
        .collect();
    c.bench_function(&format!("ekf_step_{n_mics}_channels"), |b| {
        b.iter(|| {
            ekf.step(
                &mut state,
                black_box(&EkfInput {
                    nominal_position: y,
                    tof_s: &tof,
                    atmosphere: atm,
                    compensation: None,
                    qa_m2_per_s3: None,
                }),
            )
            .unwrap()
        })
    });
}

fn bench_ekf(c: &mut Criterion) {
    ekf_step(c, 3);
    ekf_step(c, 6);
}

fn bench_reference(c: &mut Criterion) {
    let cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap();
    let f = ReferenceFilter::new(cfg.references[0].clone()).unwrap();
    let mut s = f.initial_state();
    let atm = atmosphere();
    let tof: Vec<Option<f64>> = f
        .config()
        .microphones
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &CENTRE, m)))
        .collect();
    c.bench_function("reference_update_3_channels_fixed_gain", |b| {
        b.iter(|| f.update(&mut s, black_box(&tof)).unwrap())
    });
    let mut partial = tof.clone();
    partial[1] = None;
    let mut s2 = f.initial_state();
    c.bench_function("reference_update_3_channels_one_missing", |b| {
        b.iter(|| f.update(&mut s2, black_box(&partial)).unwrap())
    });
    c.bench_function("reference_advance_tick", |b| {
        b.iter(|| f.advance_tick(&mut s))
    });
}

fn bench_estimator(c: &mut Criterion) {
    for compensate in [false, true] {
        let cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, compensate).unwrap();
        let mics = cfg.ekf.microphones.clone();
        let mut est = UltrasoundEstimator::new(cfg).unwrap();
        let atm = atmosphere();
        let y = CENTRE + Vector3::new(0.2, 0.0, 0.0);
        let tof: Vec<Option<f64>> = mics
            .iter()
            .map(|m| Some(inverse_velocity_tof(&atm, &y, m)))
            .collect();
        let reference: Vec<Option<f64>> = mics
            .iter()
            .map(|m| Some(inverse_velocity_tof(&atm, &CENTRE, m)))
            .collect();
        let mut tick = 0u64;
        let name = if compensate {
            "estimator_step_compensated"
        } else {
            "estimator_step_regular"
        };
        c.bench_function(name, |b| {
            b.iter(|| {
                let out = est
                    .step(&EstimatorInput {
                        tick,
                        nominal_position: y,
                        tof_s: &tof,
                        reference_tof_s: Some(&reference),
                        qa_m2_per_s3: None,
                    })
                    .unwrap();
                tick += 1;
                out
            })
        });
    }
}

fn bench_covariance(c: &mut Criterion) {
    let cfg = CovarianceAnalysisConfig::for_trajectory("tc1").unwrap();
    c.bench_function("covariance_analysis_tc1_suboptimal", |b| {
        b.iter(|| suboptimal(black_box(&cfg)).unwrap())
    });
}

/// One open-loop TC1 run: realization (12 virtual senders + reference, 3 mics) and 3101
/// estimator samples, compensated.
fn open_loop_tc1(compensate: bool) -> f64 {
    let set = NoiseSet::NC1;
    let traj = |t: f64| {
        let phi = std::f64::consts::TAU * 0.02 * t;
        CENTRE + Vector3::new(0.2 * phi.cos(), 0.2 * phi.sin(), 0.0)
    };
    let cfg = thesis_estimator_config(CENTRE, &set, 3e-10, compensate).unwrap();
    let mics = cfg.ekf.microphones.clone();
    let path = VirtualPath::circle(CENTRE, 0.2, 12, 0.0).unwrap();
    let noise = PathNoise::realize(
        &set.realization_config().unwrap(),
        &path,
        &[CENTRE],
        &mics,
        traj,
        62.0,
        1,
    )
    .unwrap();
    let mut est = UltrasoundEstimator::new(cfg).unwrap();
    let atm = atmosphere();
    let (mut mv, mut rv) = (vec![0.0; 3], vec![0.0; 3]);
    let (mut tof, mut rtof) = (vec![None; 3], vec![None; 3]);
    let mut sq = 0.0;
    for k in 0..3101u64 {
        let t = k as f64 * 0.02;
        let yn = traj(t);
        let phi = std::f64::consts::TAU * 0.02 * t;
        let y = yn + Vector3::new(1.5e-3 * phi.sin(), 1.5e-3 * phi.cos(), -2.5e-3);
        noise.sample_into(t, &mut mv, &mut rv);
        for i in 0..3 {
            tof[i] = Some(inverse_velocity_tof(&atm, &y, &mics[i]) + mv[i]);
            rtof[i] = Some(inverse_velocity_tof(&atm, &CENTRE, &mics[i]) + rv[i]);
        }
        let out = est
            .step(&EstimatorInput {
                tick: k,
                nominal_position: yn,
                tof_s: &tof,
                reference_tof_s: Some(&rtof),
                qa_m2_per_s3: None,
            })
            .unwrap();
        sq += (out.position - y).norm_squared();
    }
    sq
}

fn bench_open_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("open_loop_tc1_62s");
    g.sample_size(10);
    g.bench_function("regular", |b| b.iter(|| open_loop_tc1(false)));
    g.bench_function("compensated", |b| b.iter(|| open_loop_tc1(true)));
    g.finish();
}

criterion_group!(
    benches,
    bench_ekf,
    bench_reference,
    bench_estimator,
    bench_covariance,
    bench_open_loop
);
criterion_main!(benches);
