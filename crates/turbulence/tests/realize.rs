//! Realized noise against the model: per-channel STD, lag-k autocorrelation and
//! cross-channel correlation within sampling error (fixed seeds; tolerances from the
//! effective sample size via Bartlett's formulas), and the moving-sender method of Sec. 8.1.3.

use nalgebra::{DMatrix, Point3, Vector3};
use ultrapose_turbulence::realize::*;
use ultrapose_turbulence::rng::{Purpose, stream};
use ultrapose_turbulence::space::{Ray, p_ii};
use ultrapose_turbulence::time::DiscreteGaussMarkov;

/// TC1 geometry (REPRODUCTION.md, Sec. 8.1.1): circle centre, three mics 1 m away along
/// +x, +y, +z, one reference sender at the centre.
fn tc1() -> (Point3<f64>, [Point3<f64>; 3]) {
    let c = Point3::new(0.5, 0.149, 0.0);
    (c, [c + Vector3::x(), c + Vector3::y(), c + Vector3::z()])
}

/// Autocorrelation ρ_t(m) of the unit time model at coarse lags 0..=max.
fn rho(d: &DiscreteGaussMarkov, max: usize) -> Vec<f64> {
    (0..=max).map(|m| d.autocovariance(m as i64)).collect()
}

fn sum_sq(r: &[f64]) -> f64 {
    // Σ_{m=-M}^{M} ρ(m)^2
    r[0] * r[0] + 2.0 * r[1..].iter().map(|v| v * v).sum::<f64>()
}

fn sample_corr(x: &DMatrix<f64>, i: usize, j: usize, lag: usize) -> f64 {
    let n = x.nrows() - lag;
    let (a, b) = (x.column(i), x.column(j));
    let (ma, mb) = (a.mean(), b.mean());
    let cov: f64 = (0..n).map(|k| (a[k] - ma) * (b[k + lag] - mb)).sum::<f64>() / n as f64;
    let va = a.iter().map(|v| (v - ma).powi(2)).sum::<f64>() / a.len() as f64;
    let vb = b.iter().map(|v| (v - mb).powi(2)).sum::<f64>() / b.len() as f64;
    cov / (va * vb).sqrt()
}

#[test]
fn static_channels_match_model_within_sampling_error() {
    let cfg = NoiseSet::NC1.realization_config().unwrap();
    let (c, mics) = tc1();
    let s = c + Vector3::new(0.2, 0.0, 0.0);
    let rays = [
        Ray::new(s, mics[0]),
        Ray::new(s, mics[1]),
        Ray::new(c, mics[0]),
        Ray::new(c, mics[2]),
    ];
    let n = 200_000; // 40 000 s at 5 Hz
    let x = realize_static(&cfg, &rays, n, 7).unwrap();
    let p = cfg.space().covariance_matrix_s2(&rays);
    let d = cfg.time().discretize(cfg.coarse_period_s()).unwrap();
    let r = rho(&d, 2000); // 400 s: ρ below 1e-12 beyond
    let s2 = sum_sq(&r);
    let n_f = n as f64;
    for j in 0..rays.len() {
        let col = x.column(j);
        let m = col.mean();
        let var = col.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n_f;
        // Relative SD of a variance estimate: sqrt(2 Σ ρ² / N); of the STD: half of it.
        let sd_rel_std = 0.5 * (2.0 * s2 / n_f).sqrt();
        let err = var.sqrt() / p[(j, j)].sqrt() - 1.0;
        assert!(
            err.abs() < 4.0 * sd_rel_std,
            "channel {j}: STD error {err:.4}, 4 sd = {:.4}",
            4.0 * sd_rel_std
        );
        // Lag-k autocorrelation, Bartlett: var r_k = (1/N) Σ_m (ρ_m² + ρ_{m+k}ρ_{m-k} - 4ρ_kρ_mρ_{m-k} + 2ρ_m²ρ_k²).
        for k in [1usize, 10, 25, 50] {
            let at = |m: i64| r[m.unsigned_abs() as usize];
            let mut v = 0.0;
            for m in -1500i64..=1500 {
                let rk = at(k as i64);
                v += at(m).powi(2) + at(m + k as i64) * at(m - k as i64)
                    - 4.0 * rk * at(m) * at(m - k as i64)
                    + 2.0 * at(m).powi(2) * rk * rk;
            }
            let sd = (v / n_f).sqrt();
            let est = sample_corr(&x, j, j, k);
            assert!(
                (est - at(k as i64)).abs() < 4.0 * sd,
                "channel {j} lag {k}: {est:.4} vs {:.4} (4 sd {:.4})",
                at(k as i64),
                4.0 * sd
            );
        }
    }
    // Cross-channel correlation: var r = (1 - ρ²)² Σ_m ρ_t(m)² / N for the separable model.
    for i in 0..rays.len() {
        for j in i + 1..rays.len() {
            let model = p[(i, j)] / (p[(i, i)] * p[(j, j)]).sqrt();
            let sd = ((1.0 - model * model).powi(2) * s2 / n_f).sqrt();
            let est = sample_corr(&x, i, j, 0);
            assert!(
                (est - model).abs() < 4.0 * sd.max(1e-4),
                "channels {i},{j}: {est:.4} vs {model:.4} (4 sd {:.4})",
                4.0 * sd
            );
        }
    }
}

#[test]
fn realizations_are_deterministic_per_seed() {
    let cfg = NoiseSet::NC1.realization_config().unwrap();
    let (c, mics) = tc1();
    let rays: Vec<Ray> = mics.iter().map(|m| Ray::new(c, *m)).collect();
    let a = realize_static(&cfg, &rays, 100, NoiseSet::NC1.seed).unwrap();
    let b = realize_static(&cfg, &rays, 100, NoiseSet::NC1.seed).unwrap();
    let z = realize_static(&cfg, &rays, 100, NoiseSet::NC2.seed).unwrap();
    assert_eq!(a, b);
    assert!((&a - &z).amax() > 0.1 * a.amax());
    // A channel's stream does not depend on the other channels: the first channel's Markov
    // process alone reproduces the first column up to the mixing by X_cor's (0,0) entry.
    let one = realize_static(&cfg, &rays[..1], 100, NoiseSet::NC1.seed).unwrap();
    let l00 = cfg
        .space()
        .covariance_matrix_s2(&rays)
        .cholesky()
        .unwrap()
        .l()[(0, 0)];
    let scale = cfg.space().covariance_s2(&rays[0], &rays[0]).sqrt();
    for k in 0..100 {
        assert!(
            (a[(k, 0)] / l00 - one[(k, 0)] / scale).abs()
                < 1e-12 * (one[(k, 0)] / scale).abs().max(1.0)
        );
    }
}

#[test]
fn moving_sender_tc1_matches_interpolated_model() {
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let (c, mics) = tc1();
    let path = VirtualPath::circle(c, 0.2, 12, 0.0).unwrap();
    let omega = 2.0 * std::f64::consts::PI * 0.02; // TC1 f0 = 0.02 Hz, constant rate
    let traj = |t: f64| c + Vector3::new(0.2 * (omega * t).cos(), 0.2 * (omega * t).sin(), 0.0);
    let duration = 20_000.0; // 400 revolutions
    let noise = PathNoise::realize(&cfg, &path, &[c], &mics, traj, duration, set.seed).unwrap();
    let kernel = *cfg.space().kernel();
    let amp = cfg.space().amplitude_s2_per_m2();
    // Exactness of the resampling at coarse instants (Lanczos weights are 1, 0, ...).
    let mut mv = [0.0; 3];
    let mut rf = [0.0; 3];
    for k in [0usize, 1, 777] {
        noise.sample_into(k as f64 * 0.2, &mut mv, &mut rf);
        for (l, v) in mv.iter().enumerate() {
            assert!((v - noise.coarse_moving(k, l)).abs() < 1e-18);
        }
    }
    // Time-averaged second moments over the coarse grid against the interpolated model.
    let n = (duration / 0.2) as usize;
    let d = cfg.time().discretize(0.2).unwrap();
    let s2 = sum_sq(&rho(&d, 2000));
    for l in 0..3 {
        let (mut m_var, mut m_cov, mut e_var, mut e_cov, mut e_ref) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let r_ref = Ray::new(c, mics[l]);
        let var_ref = amp * p_ii(&kernel, &r_ref, &r_ref);
        for k in 0..n {
            let t = k as f64 * 0.2;
            noise.sample_into(t, &mut mv, &mut rf);
            e_var += mv[l] * mv[l];
            e_cov += mv[l] * rf[l];
            e_ref += rf[l] * rf[l];
            let (a, b, f) = path.locate(&traj(t));
            let ra = Ray::new(path.points()[a], mics[l]);
            let rb = Ray::new(path.points()[b], mics[l]);
            let (wa, wb) = (1.0 - f, f);
            m_var += amp
                * (wa * wa * p_ii(&kernel, &ra, &ra)
                    + wb * wb * p_ii(&kernel, &rb, &rb)
                    + 2.0 * wa * wb * p_ii(&kernel, &ra, &rb));
            m_cov += amp * (wa * p_ii(&kernel, &ra, &r_ref) + wb * p_ii(&kernel, &rb, &r_ref));
        }
        let nf = n as f64;
        let (e_var, e_cov, e_ref, m_var, m_cov) =
            (e_var / nf, e_cov / nf, e_ref / nf, m_var / nf, m_cov / nf);
        // The sender moves (decorrelating in time faster than a static one), so the static
        // Σρ² bounds the effective-sample correction from above: a conservative tolerance.
        let sd_var = (2.0 * s2 / nf).sqrt();
        assert!(
            (e_var / m_var - 1.0).abs() < 4.0 * sd_var,
            "mic {l}: var ratio {}",
            e_var / m_var
        );
        assert!((e_ref / var_ref - 1.0).abs() < 4.0 * sd_var);
        let corr_model = m_cov / (m_var * var_ref).sqrt();
        let corr_est = e_cov / (e_var * e_ref).sqrt();
        let sd_c = ((1.0 - corr_model * corr_model).powi(2) * s2 / nf).sqrt();
        assert!(
            (corr_est - corr_model).abs() < 4.0 * sd_c.max(1e-4),
            "mic {l}: corr {corr_est} vs {corr_model}"
        );
        eprintln!(
            "TC1 mic {l}: moving/reference correlation realized {corr_est:.4}, model {corr_model:.4}"
        );
    }
    // How close the thesis's interpolation is to the exact model along the TC1 path.
    let (mut min_var, mut min_corr) = (f64::INFINITY, f64::INFINITY);
    for i in 0..120 {
        let p = traj(i as f64 * 50.0 / 120.0);
        for m in &mics {
            let fi = interpolation_fidelity(&kernel, &path, m, &p);
            min_var = min_var.min(fi.variance_ratio);
            min_corr = min_corr.min(fi.correlation_with_true);
        }
    }
    eprintln!(
        "TC1, 12 virtual senders: interpolated/true variance >= {min_var:.5}, correlation with true >= {min_corr:.6}"
    );
    // Bounds: the measured values (0.9838, 0.99837) rounded down; interpolation can only lose
    // variance (Cauchy-Schwarz), so the ratio never exceeds 1.
    assert!(min_var > 0.98 && min_var <= 1.0 + 1e-9 && min_corr > 0.998);
    // Denser virtual senders converge to the exact model (error ~ spacing^2).
    let dense = VirtualPath::circle(c, 0.2, 48, 0.0).unwrap();
    let mut dense_min: f64 = f64::INFINITY;
    for i in 0..120 {
        let p = traj(i as f64 * 50.0 / 120.0);
        for m in &mics {
            dense_min =
                dense_min.min(interpolation_fidelity(&kernel, &dense, m, &p).variance_ratio);
        }
    }
    eprintln!("TC1, 48 virtual senders: interpolated/true variance >= {dense_min:.5}");
    assert!(1.0 - dense_min < 0.25 * (1.0 - min_var));
}

#[test]
fn white_noise_std_matches() {
    let w = NoiseSet::NC1.white_noise().unwrap();
    let mut rng = stream(3, Purpose::WhiteNoise, 0);
    let n = 100_000;
    let d = 1.7;
    let v: f64 = (0..n).map(|_| w.sample(&mut rng, d).powi(2)).sum::<f64>() / n as f64;
    // Table 8.3: n2 = 0.02 us, n3 = 0.02 us at 1 m (grows with distance). Independent
    // samples: relative SD of the STD estimate 1/sqrt(2N) = 0.22 %; tolerance 4 sd.
    let model = (0.02e-6f64).hypot(0.02e-6 * d);
    assert!((v.sqrt() / model - 1.0).abs() < 4.0 / (2.0 * n as f64).sqrt());
    assert!((w.std_s(d) - model).abs() < 1e-20);
}

#[test]
fn kriging_interpolation_reproduces_the_model_on_arbitrary_paths() {
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let (c, mics) = tc1();
    let omega = 2.0 * std::f64::consts::PI * 0.02;
    let traj = |t: f64| c + Vector3::new(0.2 * (omega * t).cos(), 0.2 * (omega * t).sin(), 0.0);
    let path = VirtualPath::circle(c, 0.2, 12, 0.0).unwrap();
    let lin = PathNoise::realize_with(
        &cfg,
        &path,
        &[c],
        &mics,
        traj,
        100.0,
        5,
        Interpolation::Linear,
    )
    .unwrap();
    let kri = PathNoise::realize_with(
        &cfg,
        &path,
        &[c],
        &mics,
        traj,
        100.0,
        5,
        Interpolation::Kriging { neighbours: 12 },
    )
    .unwrap();
    eprintln!(
        "TC1, 12 virtual senders + reference: min variance ratio linear {:.5}, kriging {:.7}",
        lin.min_variance_ratio(),
        kri.min_variance_ratio()
    );
    // Linear: the analytic fidelity of the interpolation test (0.9838) within grid sampling.
    assert!((0.98..0.99).contains(&lin.min_variance_ratio()));
    // Kriging: the best linear prediction from the same channels; it never exceeds the model
    // and its deficit is a fraction of linear interpolation's (measured 0.18).
    assert!(kri.min_variance_ratio() <= 1.0 + 1e-9);
    assert!(1.0 - kri.min_variance_ratio() < 0.25 * (1.0 - lin.min_variance_ratio()));
    // At a virtual sender both methods return that channel: same seed, same streams.
    let at = path.points()[3];
    let still = |_t: f64| at;
    let a = PathNoise::realize_with(
        &cfg,
        &path,
        &[c],
        &mics,
        still,
        20.0,
        9,
        Interpolation::Linear,
    )
    .unwrap();
    let b = PathNoise::realize_with(
        &cfg,
        &path,
        &[c],
        &mics,
        still,
        20.0,
        9,
        Interpolation::Kriging { neighbours: 12 },
    )
    .unwrap();
    for k in 0..100 {
        for l in 0..3 {
            let (x, y) = (a.coarse_moving(k, l), b.coarse_moving(k, l));
            assert!(
                (x - y).abs() < 1e-9 * x.abs().max(1e-9),
                "k={k} l={l}: {x} vs {y}"
            );
        }
    }
    // An open, non-periodic path (a figure eight drifting in z) with virtual senders every
    // 5 cm (a covering net): the realized variance matches the model of the actual rays.
    let fig8 = |t: f64| {
        let w = 2.0 * std::f64::consts::PI * 0.01;
        c + Vector3::new(
            0.3 * (w * t).sin(),
            0.15 * (2.0 * w * t).sin(),
            0.1 * (0.3 * w * t).sin(),
        )
    };
    let duration = 2000.0;
    let vpath = VirtualPath::covering(fig8, duration, 0.05).unwrap();
    let noise = PathNoise::realize_with(
        &cfg,
        &vpath,
        &[c],
        &mics,
        fig8,
        duration,
        11,
        Interpolation::Kriging { neighbours: 8 },
    )
    .unwrap();
    eprintln!(
        "figure eight: {} virtual senders, min variance ratio {:.6}",
        vpath.points().len(),
        noise.min_variance_ratio()
    );
    assert!(noise.min_variance_ratio() > 0.99);
    let kernel = *cfg.space().kernel();
    let amp = cfg.space().amplitude_s2_per_m2();
    let n = (duration / 0.2) as usize;
    let d = cfg.time().discretize(0.2).unwrap();
    let s2 = sum_sq(&rho(&d, 2000));
    for (l, mic) in mics.iter().enumerate() {
        let (mut e, mut m) = (0.0, 0.0);
        for k in 0..n {
            let v = noise.coarse_moving(k, l);
            e += v * v;
            let r = Ray::new(fig8(k as f64 * 0.2), *mic);
            m += amp * p_ii(&kernel, &r, &r);
        }
        let ratio = e / m;
        let sd = (2.0 * s2 / n as f64).sqrt();
        eprintln!(
            "figure eight mic {l}: realized/model variance {ratio:.4} (4 sd {:.4})",
            4.0 * sd
        );
        assert!((ratio - 1.0).abs() < 4.0 * sd + (1.0 - noise.min_variance_ratio()));
    }
}

#[test]
fn kriged_noise_of_a_sender_between_virtual_senders_has_the_predicted_variance() {
    // A sender standing still half-way between two virtual senders of TC1: the kriging
    // weights are computed once, so a long record is cheap. Its realized variance must be
    // (min_variance_ratio x model variance) within sampling error.
    let cfg = NoiseSet::NC1.realization_config().unwrap();
    let (c, mics) = tc1();
    let path = VirtualPath::circle(c, 0.2, 12, 0.0).unwrap();
    let half = std::f64::consts::PI / 12.0;
    let pos = c + Vector3::new(0.2 * half.cos(), 0.2 * half.sin(), 0.0);
    let duration = 40_000.0;
    for (seed, interp) in [
        (21, Interpolation::Kriging { neighbours: 12 }),
        (22, Interpolation::Linear),
    ] {
        let noise =
            PathNoise::realize_with(&cfg, &path, &[c], &mics, |_| pos, duration, seed, interp)
                .unwrap();
        let n = (duration / 0.2) as usize;
        let d = cfg.time().discretize(0.2).unwrap();
        let sd = (2.0 * sum_sq(&rho(&d, 2000)) / n as f64).sqrt();
        let model = cfg
            .space()
            .covariance_s2(&Ray::new(pos, mics[0]), &Ray::new(pos, mics[0]));
        let e: f64 = (0..n)
            .map(|k| noise.coarse_moving(k, 0).powi(2))
            .sum::<f64>()
            / n as f64;
        let predicted = noise.min_variance_ratio().min(1.0);
        eprintln!(
            "{interp:?}: realized/model variance {:.4}, predicted {predicted:.4} (4 sd {:.4})",
            e / model,
            4.0 * sd
        );
        assert!((e / model - predicted).abs() < 4.0 * sd);
    }
}

#[test]
fn appendix_a_per_microphone_realization() {
    use ultrapose_turbulence::space::{PiiEvaluation, SpaceKernel};
    let exact = NoiseSet::NC1.realization_config().unwrap();
    let cfg = exact
        .clone()
        .with_covariance(RealizationCovariance::AppendixAPerMicrophone)
        .unwrap();
    assert_eq!(exact.covariance(), RealizationCovariance::Exact);
    let (c, mics) = tc1();
    // The 39 channels of the circle simulations (12 virtual senders, the reference last).
    let senders: Vec<Point3<f64>> = (0..12)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / 6.0;
            c + Vector3::new(0.2 * a.cos(), 0.2 * a.sin(), 0.0)
        })
        .chain([c])
        .collect();
    let rays: Vec<Ray> = senders
        .iter()
        .flat_map(|s| mics.iter().map(move |m| Ray::new(*s, *m)))
        .collect();
    let p = cfg.channel_covariance_matrix_s2(&rays);
    let pe = exact.channel_covariance_matrix_s2(&rays);
    let app = SpaceKernel::exponential(0.6)
        .unwrap()
        .with_evaluation(PiiEvaluation::AppendixA)
        .unwrap();
    let amp = cfg.space().amplitude_s2_per_m2();
    for i in 0..rays.len() {
        // Variances: App. A's F0 is exact for a ray with itself.
        assert!((p[(i, i)] / pe[(i, i)] - 1.0).abs() < 1e-9);
        for j in 0..rays.len() {
            if i % 3 != j % 3 {
                assert_eq!(p[(i, j)], 0.0, "different microphones are uncorrelated");
            } else {
                let want = amp * p_ii(&app, &rays[i], &rays[j]);
                assert!((p[(i, j)] - want).abs() <= 1e-12 * want.abs().max(p[(i, i)]));
            }
        }
    }
    // Positive definite (Cholesky), unlike App. A mixed with exact cross-microphone values.
    assert!(p.clone().cholesky().is_some());
    // The ideal compensation residual of a sender 0.2 m from the reference, on the +x
    // microphone seen at 90 degrees (virtual sender 3): 0.32 exact, 0.41 with App. A.
    let residual = |m: &DMatrix<f64>| {
        let (s, r) = (3 * 3, 12 * 3);
        (1.0 - m[(s, r)].powi(2) / (m[(s, s)] * m[(r, r)])).sqrt()
    };
    let (re, ra) = (residual(&pe), residual(&p));
    assert!((re - 0.321).abs() < 0.002, "exact residual {re}");
    assert!((ra - 0.410).abs() < 0.002, "App. A residual {ra}");

    // A realization follows that covariance: two channels sharing microphone 0 and one of
    // microphone 1 (same sampling-error bounds as above).
    let s = c + Vector3::new(0.0, 0.2, 0.0);
    let sub = [
        Ray::new(s, mics[0]),
        Ray::new(c, mics[0]),
        Ray::new(c, mics[1]),
    ];
    let n = 200_000;
    let x = realize_static(&cfg, &sub, n, 11).unwrap();
    let ps = cfg.channel_covariance_matrix_s2(&sub);
    let d = cfg.time().discretize(cfg.coarse_period_s()).unwrap();
    let s2 = sum_sq(&rho(&d, 2000));
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let model = ps[(i, j)] / (ps[(i, i)] * ps[(j, j)]).sqrt();
        let sd = ((1.0 - model * model).powi(2) * s2 / n as f64).sqrt();
        let est = sample_corr(&x, i, j, 0);
        assert!(
            (est - model).abs() < 4.0 * sd.max(1e-4),
            "channels {i},{j}: {est:.4} vs {model:.4} (4 sd {:.4})",
            4.0 * sd
        );
    }
    // App. A is derived for the exponential kernel only.
    let gaussian = RealizationConfig::new(
        ultrapose_turbulence::space::SpaceModel::new(SpaceKernel::gaussian(0.38).unwrap(), 1e-7)
            .unwrap(),
        ultrapose_turbulence::time::GaussMarkov::thesis_third_order(1.0).unwrap(),
        0.2,
    )
    .unwrap();
    assert!(
        gaussian
            .with_covariance(RealizationCovariance::AppendixAPerMicrophone)
            .is_err()
    );
}

#[test]
fn appendix_a_realization_along_a_path_keeps_its_own_model() {
    // Linear interpolation and kriging judge the moving sender's variance against the same
    // (App. A, per microphone) covariance the channels were realized with.
    let cfg = NoiseSet::NC1
        .realization_config()
        .unwrap()
        .with_covariance(RealizationCovariance::AppendixAPerMicrophone)
        .unwrap();
    let (c, mics) = tc1();
    let omega = 2.0 * std::f64::consts::PI * 0.02;
    let traj = |t: f64| c + Vector3::new(0.2 * (omega * t).cos(), 0.2 * (omega * t).sin(), 0.0);
    let path = VirtualPath::circle(c, 0.2, 12, 0.0).unwrap();
    let run = |interpolation| {
        PathNoise::realize_with(&cfg, &path, &[c], &mics, traj, 100.0, 5, interpolation).unwrap()
    };
    let lin = run(Interpolation::Linear);
    let kri = run(Interpolation::Kriging { neighbours: 12 });
    eprintln!(
        "App. A: min variance ratio linear {:.5}, kriging {:.7}",
        lin.min_variance_ratio(),
        kri.min_variance_ratio()
    );
    // App. A's weaker correlation of neighbouring virtual senders costs linear
    // interpolation a little more variance than the exact model's 0.984.
    assert!((0.95..0.99).contains(&lin.min_variance_ratio()));
    assert!(kri.min_variance_ratio() <= 1.0 + 1e-9);
    // Kriging still keeps more of the model variance (measured 0.978 vs 0.971: App. A's
    // weaker neighbour correlations leave it less to predict from than the exact model).
    assert!(kri.min_variance_ratio() > lin.min_variance_ratio());
    // The realized series are finite; both methods share the reference channels.
    let (mut m1, mut r1, mut m2, mut r2) = ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
    for k in 0..500 {
        let t = k as f64 * 0.2;
        lin.sample_into(t, &mut m1, &mut r1);
        kri.sample_into(t, &mut m2, &mut r2);
        assert!(m1.iter().chain(&m2).all(|v| v.is_finite()));
        assert_eq!(r1, r2);
    }
}
