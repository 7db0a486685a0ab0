//! The tracker's uncertainty and the meaning of the installation's TOF STD:
//!
//! - `tof_std_s` is the STD of one reading whatever the ray's length (as `locate` and
//!   `calibrate-mics` use it): white readings of that STD give NIS per degree of freedom
//!   about 1 and the error covariance equals the filter's;
//! - readings whose noise is mostly slow (correlated over seconds) make the filter's own
//!   covariance far too small; [`TrackOutput::error_covariance_m2`] adds the part the filter
//!   cannot average out and is consistent again (mean NEES about 3);
//! - a receiver drifting at 2 us/s among five is excluded within 2 s, and fault-free runs
//!   of five microphones exclude nothing.
//!
//! Every input is generated here (seeded): microphones as in a room installation, a sender
//! moving slowly around a circle.

use nalgebra::{Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::{
    InstallationSetup, TrackOutput, TrackStatus, Tracker, TrackerConfig, TrackerInput,
};
use ultrapose_turbulence::space::{Ray, SpaceKernel, covariance_matrix};

const TS: f64 = 0.02;

fn mics(n: usize) -> Vec<Point3<f64>> {
    let all = [
        Point3::new(1.5, 0.2, 0.8),
        Point3::new(0.5, 1.3, 0.9),
        Point3::new(-0.4, 0.1, 1.0),
        Point3::new(0.5, -0.9, 1.6),
        Point3::new(1.2, 1.0, 1.4),
    ];
    all[..n].to_vec()
}

fn air() -> InverseSpeedModel {
    InverseSpeedModel::uniform(345.0)
}

/// A circle of 0.1 m radius at 0.05 Hz, m.
fn circle(t: f64) -> Point3<f64> {
    let w = 2.0 * std::f64::consts::PI * 0.05;
    Point3::new(0.6 + 0.1 * (w * t).cos(), 0.3 + 0.1 * (w * t).sin(), 0.1)
}

fn tracker(m: usize, tof_std_s: f64) -> Tracker {
    let setup = InstallationSetup::new(mics(m), tof_std_s, air());
    Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap()
}

/// Runs `n` samples with per-channel noise `noise(k, i)` (s) added to the exact TOFs.
fn run(
    tr: &mut Tracker,
    n: usize,
    mut noise: impl FnMut(usize, usize) -> f64,
) -> Vec<(TrackOutput, Point3<f64>)> {
    let m = tr.n_channels();
    let mics = mics(m);
    let atm = air();
    let mut tof = vec![None; m];
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * TS;
        let y = circle(t);
        for (i, (o, mic)) in tof.iter_mut().zip(&mics).enumerate() {
            *o = Some(inverse_velocity_tof(&atm, &y, mic) + noise(k, i));
        }
        let o = tr
            .step(&TrackerInput {
                time_s: t,
                tof_s: &tof,
                reference_tof_s: None,
                nominal_m: None,
            })
            .unwrap();
        out.push((o, y));
    }
    out
}

fn nees(e: Vector3<f64>, c: &Matrix3<f64>) -> f64 {
    (e.transpose() * c.try_inverse().unwrap() * e)[(0, 0)]
}

/// Mean NEES of the error covariance and of the filter's, mean NIS per degree of freedom,
/// after `from` samples.
fn stats(out: &[(TrackOutput, Point3<f64>)], from: usize) -> (f64, f64, f64) {
    let (mut a, mut b, mut nis, mut dof, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (o, y) in &out[from..] {
        assert_eq!(o.status, TrackStatus::Tracking);
        let e = o.position_m - y;
        a += nees(e, &o.error_covariance_m2);
        b += nees(e, &o.position_covariance_m2);
        nis += o.nis;
        dof += f64::from(o.nis_dof);
        n += 1.0;
    }
    (a / n, b / n, nis / dof)
}

#[test]
fn tof_std_is_the_std_of_one_reading() {
    // White readings of exactly tof_std_s (1.3 us, rays of 0.9-1.9 m). Before (tof_std_s
    // taken as the STD of a 1 m ray, scaled by P_II(d)/P_II(1 m)): NIS/dof 0.46, NEES 1.56
    // (/tmp/walk7-data/genrun.py, 1.36 us against 1.3). Now: NIS/dof 0.77, NEES (both
    // covariances) 2.57 over 3000 samples: q_a = 1e-2 is generous for this circle (0.01
    // m/s^2), which inflates the predicted covariance in S (NIS below 1) and the filter's
    // covariance a little (NEES below 3). The NEES of 3000 correlated samples (the filter's
    // memory, about 10 samples) scatters by about 0.25: bounds 2.2-3.7, NIS/dof 0.7-1.1.
    // The error covariance is the filter's when the noise is white (the slow share,
    // 1 - mean nu^2/R, is about 0).
    let sd = 1.3e-6;
    let mut tr = tracker(4, sd);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let white = Normal::new(0.0, sd).unwrap();
    let out = run(&mut tr, 3000, |_, _| white.sample(&mut rng));
    let (err, filt, nis) = stats(&out, 250);
    println!("white: NEES error {err:.2}, filter {filt:.2}, NIS/dof {nis:.3}");
    assert!((0.7..1.1).contains(&nis), "NIS/dof {nis}");
    assert!((2.2..3.7).contains(&filt), "filter NEES {filt}");
    assert!((2.2..3.7).contains(&err), "error NEES {err}");
    assert!(err <= filt * 1.05, "{err} vs {filt}");
    let last = out.last().unwrap().0;
    assert!(
        last.slow_noise_fraction < 0.1,
        "{}",
        last.slow_noise_fraction
    );
}

#[test]
fn slow_noise_is_in_the_error_covariance() {
    // Per channel a first-order Gauss-Markov noise of 5 s time constant and STD 0.95 sd
    // (correlated between the rays as the tracker assumes) plus white noise of 0.31 sd
    // (total sd = 0.3 us per reading, tof_std_s), 20 runs of 60 s. Measured: q_a = 1e-2 (the
    // filter averages over a few samples): filter NEES 3.89, error covariance 3.22; q_a =
    // 1e-4 (it averages over about a second): filter 6.26, error covariance 3.39. Bound
    // [2, 4.5] on the pooled mean of 20 runs (the slow noise has about 12 independent
    // values per run and channel: the pooled NEES scatters by about 10 %).
    let sd = 3e-7;
    let (slow_sd, white_sd) = (0.95 * sd, (1.0f64 - 0.95 * 0.95).sqrt() * sd);
    let tau = 5.0;
    let phi = (-TS / tau).exp();
    // Correlated between the rays from the circle's centre as (6.10) with the 0.6 m
    // exponential kernel the tracker assumes without a noise model.
    let kernel = SpaceKernel::exponential(0.6).unwrap();
    let rays: Vec<Ray> = mics(4)
        .iter()
        .map(|m| Ray::new(Point3::new(0.6, 0.3, 0.1), *m))
        .collect();
    let mut rho = covariance_matrix(&kernel, &rays);
    let dg: Vec<f64> = (0..4).map(|i| rho[(i, i)].sqrt()).collect();
    for a in 0..4 {
        for b in 0..4 {
            rho[(a, b)] /= dg[a] * dg[b];
        }
    }
    let chol = rho.cholesky().unwrap().l();
    for (qa, filter_above) in [(1e-2, 3.5), (1e-4, 5.0)] {
        let (mut err, mut filt) = (0.0, 0.0);
        let runs = 20;
        for seed in 0..runs {
            let mut setup = InstallationSetup::new(mics(4), sd, air());
            setup.qa_m2_per_s3 = qa;
            let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let unit = Normal::new(0.0, 1.0).unwrap();
            let mut x = [0.0f64; 4];
            let mut w = [0.0f64; 4];
            let corr = |w: &[f64; 4]| -> [f64; 4] {
                let mut o = [0.0; 4];
                for (a, oa) in o.iter_mut().enumerate() {
                    *oa = (0..4).map(|b| chol[(a, b)] * w[b]).sum();
                }
                o
            };
            w.iter_mut().for_each(|v| *v = unit.sample(&mut rng));
            let x0 = corr(&w);
            for a in 0..4 {
                x[a] = slow_sd * x0[a];
            }
            let drive = slow_sd * (1.0 - phi * phi).sqrt();
            let out = run(&mut tr, 3000, |_, i| {
                if i == 0 {
                    w.iter_mut().for_each(|v| *v = unit.sample(&mut rng));
                    let d = corr(&w);
                    for a in 0..4 {
                        x[a] = phi * x[a] + drive * d[a];
                    }
                }
                x[i] + white_sd * unit.sample(&mut rng)
            });
            let (a, b, _) = stats(&out, 500);
            err += a;
            filt += b;
        }
        let (err, filt) = (err / runs as f64, filt / runs as f64);
        println!("slow noise, q_a {qa}: NEES error {err:.2}, filter {filt:.2}");
        assert!((2.0..4.5).contains(&err), "q_a {qa}: error NEES {err}");
        assert!(filt > filter_above, "q_a {qa}: filter NEES {filt}");
    }
}

#[test]
fn a_drifting_receiver_among_five_is_excluded_within_two_seconds() {
    // /tmp/walk7-data/genrun5.py drift: 1 us white noise, microphone 2 drifting at 2 us/s
    // from 20 s. Before: followed until 28.6 s (error up to 6.4 mm, the healthy M5 gated
    // 26-28 s). Now (the drift test): excluded at 21.4 s, error at most 1.5 mm. Fault-free:
    // nothing excluded, the same errors.
    let sd = 1e-6;
    for drift in [true, false] {
        let mut tr = tracker(5, sd);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let white = Normal::new(0.0, sd).unwrap();
        let out = run(&mut tr, 3000, |k, i| {
            let t = k as f64 * TS;
            let d = if drift && i == 1 && t > 20.0 {
                2e-6 * (t - 20.0)
            } else {
                0.0
            };
            white.sample(&mut rng) + d
        });
        let first = out
            .iter()
            .position(|(o, _)| o.excluded_mask != 0)
            .map(|k| (k as f64 * TS, out[k].0.excluded_mask));
        let worst = out[250..]
            .iter()
            .map(|(o, y)| (o.position_m - y).norm())
            .fold(0.0, f64::max);
        println!("drift {drift}: first exclusion {first:?}, worst error {worst:.2e} m");
        if drift {
            let (t, mask) = first.expect("excluded");
            assert_eq!(mask, 0b10, "the drifting channel");
            assert!((20.0..22.0).contains(&t), "excluded at {t} s");
            assert!(worst < 2.5e-3, "worst error {worst} m");
        } else {
            assert!(first.is_none(), "fault-free: {first:?}");
            assert!(worst < 2.0e-3, "worst error {worst} m");
        }
    }
}
