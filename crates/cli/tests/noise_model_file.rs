//! End-to-end tests of the noise model file (`NOISE.toml`): `noise fit --out` writes the
//! model a recording was made with, within the fit's stated uncertainty; `calibrate-robot
//! rows --noise-model` and `track --noise-model` with the true model give covariances that
//! the actual errors agree with, where the defaults (NC1, MICS.toml's tof_std_s) do not.
//!
//! The truth is `docs/examples/noise-model.toml`: a room unlike the thesis's (twice NC1's
//! STD, D = 0.3 m instead of 0.6 m, a 2nd-order time model with time constants 8 s and 0.5 s
//! instead of the thesis's 3rd-order one), with NC1's white parts.

mod common;
use common::{json, temp_dir, ultrapose};

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Complex, Point3, Vector3};
use ultrapose_acoustics::consistency::chi_square_p_value;
use ultrapose_ingest::setup::{NoiseModelFile, parse_noise_model};
use ultrapose_kinematics::{KinematicErrorParams, Puma600};
use ultrapose_turbulence::identify::synthetic_recording;
use ultrapose_turbulence::realize::{RealizationConfig, WhiteNoise, realize_static};
use ultrapose_turbulence::space::{Ray, SpaceKernel, SpaceModel};
use ultrapose_turbulence::time::GaussMarkov;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/examples")
        .join(name)
}

/// The truth: docs/examples/noise-model.toml.
fn truth_file() -> NoiseModelFile {
    let path = example("noise-model.toml");
    parse_noise_model(&std::fs::read(&path).unwrap(), "noise-model.toml").unwrap()
}

/// The truth's realization config (sampled at `period_s`) and white parts.
fn truth(period_s: f64) -> (RealizationConfig, WhiteNoise) {
    let f = truth_file();
    let c = |p: &[f64; 2]| Complex::new(p[0], p[1]);
    let poles: Vec<_> = f.poles_hz.iter().map(c).collect();
    let zeros: Vec<_> = f.zeros_hz.iter().map(c).collect();
    let space = SpaceModel::new(
        SpaceKernel::exponential(f.correlation_distance_m).unwrap(),
        f.turbulence_std_at_1m_s,
    )
    .unwrap();
    let time = GaussMarkov::from_poles_zeros_hz(&poles, &zeros, 1.0).unwrap();
    (
        RealizationConfig::new(space, time, period_s).unwrap(),
        WhiteNoise::new(f.background_std_s, f.reverberation_std_at_1m_s).unwrap(),
    )
}

/// The Fig. 6.6 layout of `crates/turbulence/examples/fig_6_6_geometry.toml`: rays and
/// column names.
fn fig_6_6() -> (Vec<Ray>, Vec<String>) {
    let mics: Vec<Point3<f64>> = (0..4)
        .map(|i| Point3::new(0.4 * i as f64, 0.0, 0.0))
        .collect();
    let senders = [Point3::new(-0.3, 0.0, 0.0), Point3::new(-0.65, 0.0, 0.0)];
    let mut rays = Vec::new();
    let mut names = Vec::new();
    for (si, s) in senders.iter().enumerate() {
        for (mi, m) in mics.iter().enumerate() {
            rays.push(Ray::new(*s, *m));
            names.push(format!("S{}M{}", si + 1, mi + 1));
        }
    }
    (rays, names)
}

fn geometry() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../turbulence/examples/fig_6_6_geometry.toml")
}

/// A recording of the truth on the Fig. 6.6 layout: `n` samples at 2 Hz.
fn write_recording(path: &Path, n: usize, seed: u64) {
    let (rays, names) = fig_6_6();
    let (cfg, white) = truth(0.5);
    let rec = synthetic_recording(&cfg, &white, &rays, n, 0.5, seed).unwrap();
    let mut text = format!("time_s,{}\n", names.join(","));
    for k in 0..n {
        let row: Vec<String> = (0..rays.len())
            .map(|j| format!("{:.12e}", rays[j].length_m() / 343.0 + rec.samples[(k, j)]))
            .collect();
        let _ = writeln!(text, "{},{}", k as f64 * 0.5, row.join(","));
    }
    std::fs::write(path, text).unwrap();
}

fn pairs(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

#[test]
fn fit_out_writes_the_generating_model_within_the_stated_uncertainty() {
    let dir = temp_dir("noise-model-fit");
    let rec = dir.join("recording.csv");
    let out = dir.join("NOISE.toml");
    let seed = std::env::var("SEED").map_or(1, |s| s.parse().unwrap());
    write_recording(&rec, 8000, seed);
    let v = json(&[
        "noise",
        "fit",
        "--tof",
        rec.to_str().unwrap(),
        "--geometry",
        geometry().to_str().unwrap(),
        "--order",
        "2",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    eprintln!("{text}");
    let m = parse_noise_model(text.as_bytes(), "NOISE.toml").unwrap();
    // Fit -> write -> read: the file holds exactly what the fit printed.
    assert_eq!(m.turbulence_std_at_1m_s, v["std_at_1m_s"].as_f64().unwrap());
    assert_eq!(
        m.correlation_distance_m,
        v["correlation_distance_m"].as_f64().unwrap()
    );
    assert!(m.correlation_distance_fitted);
    assert_eq!(m.poles_hz, pairs(&v["poles_hz"]));
    assert_eq!(m.zeros_hz, pairs(&v["zeros_hz"]));
    let u = m.uncertainty.as_ref().unwrap();
    assert_eq!(
        u.turbulence_std_relative_se,
        v["std_relative_standard_error"].as_f64()
    );
    let p = m.provenance.as_ref().unwrap();
    assert_eq!(
        (p.samples, p.channels, p.duration_s, p.sample_period_s),
        (Some(8000), Some(8), Some(4000.0), Some(0.5))
    );
    assert_eq!(p.recording.as_deref(), rec.to_str());

    // Within the stated uncertainty of the truth.
    let t = truth_file();
    let se = u.turbulence_std_relative_se.unwrap();
    let std_err = m.turbulence_std_at_1m_s / t.turbulence_std_at_1m_s - 1.0;
    eprintln!("STD {std_err:+.4} (se {se:.4})");
    assert!(std_err.abs() < 3.0 * se, "STD {std_err:+.4}, se {se:.4}");
    let [lo, hi] = u.correlation_distance_range_m.unwrap();
    eprintln!("D {} in {lo}..{hi}", m.correlation_distance_m);
    assert!(lo <= t.correlation_distance_m && t.correlation_distance_m <= hi);
    assert!((m.correlation_distance_m / t.correlation_distance_m - 1.0).abs() < 0.2);
    // Each root within 3 of its ln-spreads of the truth's (real roots here, sorted by
    // modulus), and identified.
    for (fit, truth, sd, what) in [
        (
            &m.poles_hz,
            &t.poles_hz,
            u.poles_ln_sd.as_ref().unwrap(),
            "pole",
        ),
        (
            &m.zeros_hz,
            &t.zeros_hz,
            u.zeros_ln_sd.as_ref().unwrap(),
            "zero",
        ),
    ] {
        let mut fit: Vec<(f64, f64)> = fit
            .iter()
            .zip(sd)
            .map(|(r, s)| (Complex::new(r[0], r[1]).norm(), *s))
            .collect();
        fit.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut truth: Vec<f64> = truth.iter().map(|r| r[0].hypot(r[1])).collect();
        truth.sort_by(|a, b| a.total_cmp(b));
        for ((f, s), t) in fit.iter().zip(&truth) {
            let z = (f / t).ln() / s;
            eprintln!("{what} |{f:.4}| Hz vs {t} Hz: ln-spread {s:.3}, {z:+.2} spreads");
            assert!(*s <= 1.0, "{what} {f} not identified ({s})");
            assert!(z.abs() < 3.0, "{what} {f} vs {t}: {z:+.2} ln-spreads");
        }
    }
    // The white floor (0.02 us + 0.02 us/m): the same order of magnitude at 1 m.
    let w = m.background_std_s.hypot(m.reverberation_std_at_1m_s);
    eprintln!(
        "white {:.3e} + {:.3e}/m (truth 2e-8 + 2e-8/m)",
        m.background_std_s, m.reverberation_std_at_1m_s
    );
    assert!(w > 0.5 * 2.83e-8 && w < 2.0 * 2.83e-8, "white {w}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fit_out_refuses_a_recording_without_correlated_turbulence() {
    // White noise only: no time model to write.
    let dir = temp_dir("noise-model-white");
    let rec = dir.join("white.csv");
    let out = dir.join("NOISE.toml");
    let (_, names) = fig_6_6();
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut text = format!("time_s,{}\n", names.join(","));
    for k in 0..2000 {
        let row: Vec<String> = (0..names.len())
            .map(|_| {
                // xorshift, uniform in (-0.5, 0.5) us
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                format!(
                    "{:.12e}",
                    1e-3 + 1e-6 * ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
                )
            })
            .collect();
        let _ = writeln!(text, "{},{}", k as f64 * 0.5, row.join(","));
    }
    std::fs::write(&rec, text).unwrap();
    let o = ultrapose(&[
        "noise",
        "fit",
        "--tof",
        rec.to_str().unwrap(),
        "--geometry",
        geometry().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("no noise model written") && err.contains("white noise"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn invalid_noise_model_files_are_refused_by_track_and_rows_with_file_line_and_field() {
    let dir = temp_dir("noise-model-bad");
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(example("noise-model.toml"))
        .unwrap()
        .replace(
            "correlation_distance_m = 0.3",
            "correlation_distance_m = -0.3",
        );
    std::fs::write(&bad, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.starts_with("correlation_distance_m"))
        .unwrap()
        + 1;
    let want = format!(
        "{}:{line}:26: correlation_distance_m: -0.3 is outside the accepted range (0, 1000] m",
        bad.display()
    );
    let o = ultrapose(&[
        "track",
        "--mics",
        example("user-mics.toml").to_str().unwrap(),
        "--input",
        "/dev/null",
        "--format",
        "csv",
        "--noise-model",
        bad.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(&want), "{err}");
    let o = ultrapose(&[
        "calibrate-robot",
        "rows",
        "--mics",
        example("user-mics.toml").to_str().unwrap(),
        "--reference",
        example("user-ref.toml").to_str().unwrap(),
        "--input",
        "/dev/null",
        "--joints",
        "/dev/null",
        "--noise-model",
        bad.to_str().unwrap(),
        "--out",
        dir.join("rows.csv").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(&want), "{err}");
    // Both --noise and --noise-model: refused, saying to give one.
    let o = ultrapose(&[
        "calibrate-robot",
        "rows",
        "--mics",
        example("user-mics.toml").to_str().unwrap(),
        "--reference",
        example("user-ref.toml").to_str().unwrap(),
        "--input",
        "/dev/null",
        "--joints",
        "/dev/null",
        "--noise",
        "nc1",
        "--noise-model",
        example("noise-model.toml").to_str().unwrap(),
        "--out",
        dir.join("rows.csv").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("--noise nc1 and --noise-model")
            && err.contains("give one"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The example installation (docs/examples/user-mics.toml, user-ref.toml).
const MICS: [[f64; 3]; 4] = [
    [1.5, 0.2, 0.8],
    [0.5, 1.3, 0.9],
    [-0.4, 0.1, 1.0],
    [0.5, -0.9, 1.6],
];
const REFERENCE: [f64; 3] = [0.5, 0.2, 0.0];
const N_R: f64 = 0.0028978971243377215;
const N_GRAD: f64 = 3e-6;

/// (7.6) of the example installation (atmosphere referenced at the reference sender).
fn tof(s: &Point3<f64>, m: &Point3<f64>) -> f64 {
    (m - s).norm() * (N_R + 0.5 * (m.z + s.z - 2.0 * REFERENCE[2]) * N_GRAD)
}

fn mics() -> Vec<Point3<f64>> {
    MICS.iter().map(|m| Point3::from(*m)).collect()
}

/// Turbulence (the truth, sampled every `ts`) and white noise of `rays` for `n` samples:
/// rows = time, s.
fn noise(rays: &[Ray], n: usize, ts: f64, seed: u64) -> nalgebra::DMatrix<f64> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let (cfg, white) = truth(ts);
    let mut nu = realize_static(&cfg, rays, n, seed).unwrap();
    let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(seed ^ 0x5eed);
    for k in 0..n {
        for (j, r) in rays.iter().enumerate() {
            let w: f64 = StandardNormal.sample(&mut rng);
            nu[(k, j)] += white.std_s(r.length_m()) * w;
        }
    }
    nu
}

/// A calibration run of `poses` (KP1 arm, `dwell` s stand-stills, 4 s moves) with the
/// truth's noise: joints.csv and run.csv (moving sender S at 50 Hz during the stand-stills,
/// the reference R1 at 2 Hz). Each stand-still has its own turbulence realization
/// (independent of the others: 4 s moves are not 8 s time constants apart, but the rows are
/// treated as independent by the command too).
fn write_run(dir: &Path, poses: &[[f64; 3]], dwell: f64) -> (PathBuf, PathBuf, Vec<Point3<f64>>) {
    let arm = Puma600::nominal().with_errors(&KinematicErrorParams::kp1());
    let ts = 0.02;
    let move_s = 4.0;
    let mics = mics();
    let reference = Point3::from(REFERENCE);
    let mut joints = String::from("time_s,q1_rad,q2_rad,q3_rad\n");
    let mut run = String::from("# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n");
    let mut senders = Vec::new();
    let steps_dwell = (dwell / ts).round() as usize;
    let steps_move = (move_s / ts).round() as usize;
    let mut t0 = 0.0;
    for (k, q) in poses.iter().enumerate() {
        let qv = Vector3::from(*q);
        let s = arm.forward(&qv);
        senders.push(s);
        let mut rays: Vec<Ray> = mics.iter().map(|m| Ray::new(s, *m)).collect();
        rays.extend(mics.iter().map(|m| Ray::new(reference, *m)));
        let nu = noise(&rays, steps_dwell + 1, ts, 100 + k as u64);
        for step in 0..=steps_dwell {
            let t = t0 + step as f64 * ts;
            let _ = writeln!(joints, "{t:.4},{:.12},{:.12},{:.12}", q[0], q[1], q[2]);
            let cells: Vec<String> = (0..4)
                .map(|i| format!("{:?}", tof(&s, &mics[i]) + nu[(step, i)]))
                .collect();
            let _ = writeln!(run, "{t:.4},S,{}", cells.join(","));
            if step % 25 == 1 {
                let cells: Vec<String> = (0..4)
                    .map(|i| format!("{:?}", tof(&reference, &mics[i]) + nu[(step, 4 + i)]))
                    .collect();
                let _ = writeln!(run, "{:.4},R1,{}", t + 0.0062, cells.join(","));
            }
        }
        t0 += dwell;
        if let Some(next) = poses.get(k + 1) {
            for step in 1..steps_move {
                let f = step as f64 / steps_move as f64;
                let qm = qv * (1.0 - f) + Vector3::from(*next) * f;
                let t = t0 + step as f64 * ts;
                let _ = writeln!(joints, "{t:.4},{:.12},{:.12},{:.12}", qm[0], qm[1], qm[2]);
            }
            t0 += move_s;
        }
    }
    let (jp, rp) = (dir.join("joints.csv"), dir.join("run.csv"));
    std::fs::write(&jp, joints).unwrap();
    std::fs::write(&rp, run).unwrap();
    (jp, rp, senders)
}

/// Sum of the stand-stills' chi-squares and degrees of freedom, and the mean squared
/// position error per axis in units of the reported STD.
fn rows_consistency(s: &serde_json::Value, senders: &[Point3<f64>]) -> (f64, usize, f64, usize) {
    let (mut chi, mut dof, mut z2, mut nz) = (0.0, 0, 0.0, 0);
    for st in s["stand_stills"].as_array().unwrap() {
        if st["status"] != "row" {
            continue;
        }
        chi += st["chi_square"].as_f64().unwrap();
        dof += st["degrees_of_freedom"].as_u64().unwrap() as usize;
        let k = st["plan_pose"]
            .as_u64()
            .map_or(st["index"].as_u64().unwrap(), |p| p) as usize;
        let p = common::floats(&st["position_m"]);
        let sd = common::floats(&st["std_m"]);
        for a in 0..3 {
            z2 += ((p[a] - senders[k][a]) / sd[a]).powi(2);
            nz += 1;
        }
    }
    (chi, dof, z2 / nz as f64, nz)
}

#[test]
fn rows_with_the_true_noise_model_have_consistent_chi_squares_where_nc1_does_not() {
    let dir = temp_dir("noise-model-rows");
    let plan = dir.join("plan.toml");
    let p = json(&[
        "calibrate-robot",
        "plan",
        "--mics",
        example("user-mics.toml").to_str().unwrap(),
        "--reference",
        example("user-ref.toml").to_str().unwrap(),
        "--poses",
        "24",
        "--dwell",
        "30",
        "--move",
        "4",
        "--out",
        plan.to_str().unwrap(),
        "--json",
    ]);
    let poses: Vec<[f64; 3]> = p["plan"]["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| std::array::from_fn(|j| q[j].as_f64().unwrap()))
        .collect();
    let (joints, run, senders) = write_run(&dir, &poses, 30.0);
    let rows = |extra: &[&str]| {
        let (mics, refs) = (example("user-mics.toml"), example("user-ref.toml"));
        let out = dir.join("rows.csv");
        let mut args: Vec<String> = [
            "calibrate-robot",
            "rows",
            "--mics",
            mics.to_str().unwrap(),
            "--reference",
            refs.to_str().unwrap(),
            "--input",
            run.to_str().unwrap(),
            "--joints",
            joints.to_str().unwrap(),
            "--plan",
            plan.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]
        .into_iter()
        .map(String::from)
        .collect();
        args.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        json(&refs)
    };
    let model = example("noise-model.toml");
    let with_model = rows(&["--noise-model", model.to_str().unwrap()]);
    let with_nc1 = rows(&["--noise", "nc1"]);
    assert_eq!(with_model["rows"].as_u64(), Some(24), "{with_model}");
    let (chi_m, dof_m, z2_m, n_m) = rows_consistency(&with_model, &senders);
    let (chi_n, dof_n, z2_n, _) = rows_consistency(&with_nc1, &senders);
    let p_m = chi_square_p_value(chi_m, dof_m);
    let p_n = chi_square_p_value(chi_n, dof_n);
    eprintln!(
        "true model: chi-square {chi_m:.1} on {dof_m} dof (p {p_m:.3}), mean z^2 {z2_m:.2} over {n_m}; \
         nc1: chi-square {chi_n:.1} on {dof_n} dof (p {p_n:.2e}), mean z^2 {z2_n:.2}"
    );
    // The true model's covariance: the chi-square of the residuals is plausible and the
    // position errors are as large as the reported STDs (mean z^2 of 72 correlated values:
    // within 0.5..1.8). NC1 (half the STD, twice the correlation distance, the thesis's time
    // model) is refuted by both.
    assert!(p_m > 1e-3, "true model: p {p_m}");
    assert!((0.5..1.8).contains(&z2_m), "true model: mean z^2 {z2_m}");
    assert!(p_n < 1e-6, "nc1: p {p_n}");
    assert!(z2_n > 2.0 * z2_m, "nc1: mean z^2 {z2_n} vs {z2_m}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A static sender at `s` for `seconds` at 50 Hz with the truth's noise (no reference).
fn write_static_run(path: &Path, s: &Point3<f64>, seconds: f64, seed: u64) {
    let ts = 0.02;
    let n = (seconds / ts).round() as usize;
    let mics = mics();
    let rays: Vec<Ray> = mics.iter().map(|m| Ray::new(*s, *m)).collect();
    let nu = noise(&rays, n, ts, seed);
    let mut run = String::from("# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n");
    for k in 0..n {
        let cells: Vec<String> = (0..4)
            .map(|i| format!("{:?}", tof(s, &mics[i]) + nu[(k, i)]))
            .collect();
        let _ = writeln!(run, "{:.4},S,{}", k as f64 * ts, cells.join(","));
    }
    std::fs::write(path, run).unwrap();
}

/// Mean NEES (3 dof) of the tracked positions after `skip_s`, and the count of gated
/// readings.
fn track_nees(out: &Path, s: &Point3<f64>, skip_s: f64) -> (f64, usize, u64) {
    let text = std::fs::read_to_string(out).unwrap();
    let (mut sum, mut n, mut gated) = (0.0, 0, 0);
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        gated += v["gated"].as_array().map_or(0, |g| g.len() as u64);
        if v["time_s"].as_f64().unwrap() < skip_s || v.get("covariance_m2").is_none() {
            continue;
        }
        let p = common::floats(&v["position_m"]);
        let c = common::floats(&v["covariance_m2"]);
        let cov = nalgebra::Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
        let e = Vector3::new(p[0] - s.x, p[1] - s.y, p[2] - s.z);
        sum += (e.transpose() * cov.try_inverse().unwrap() * e)[(0, 0)];
        n += 1;
    }
    (sum / n as f64, n, gated)
}

#[test]
fn track_with_the_true_noise_model_reports_covariances_the_errors_agree_with() {
    let dir = temp_dir("noise-model-track");
    let run = dir.join("run.csv");
    let sender = Point3::new(0.5, 0.2, 0.35);
    write_static_run(&run, &sender, 600.0, 7);
    let track = |extra: &[&str], out: &Path| {
        let mut args: Vec<String> = vec![
            "track".into(),
            "--mics".into(),
            example("user-mics.toml").to_str().unwrap().to_string(),
            "--input".into(),
            run.to_str().unwrap().to_string(),
            "--out".into(),
            out.to_str().unwrap().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = ultrapose(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let model = example("noise-model.toml");
    let (out_m, out_d) = (dir.join("model.jsonl"), dir.join("default.jsonl"));
    track(&["--noise-model", model.to_str().unwrap()], &out_m);
    track(&[], &out_d);
    let (nees_m, n_m, gated_m) = track_nees(&out_m, &sender, 2.0);
    let (nees_d, n_d, gated_d) = track_nees(&out_d, &sender, 2.0);
    let (ratio_m, ratio_d) = ((nees_m / 3.0).sqrt(), (nees_d / 3.0).sqrt());
    eprintln!(
        "--noise-model: mean NEES {nees_m:.2} over {n_m} samples (actual/reported STD {ratio_m:.2}), \
         {gated_m} gated; defaults (tof_std_s 0.2 us): {nees_d:.2} over {n_d} ({ratio_d:.2}), {gated_d} gated"
    );
    // The EKF models the TOF noise as white (Sec. 7.2.3), so even the true strength leaves
    // its covariance somewhat optimistic for the slow turbulence; within a factor 1.6 of
    // the actual errors, and the defaults (MICS.toml's 0.2 us at 1 m, a third of the truth)
    // far more so.
    assert!(
        (0.6..1.6).contains(&ratio_m),
        "--noise-model: STD ratio {ratio_m}"
    );
    assert!(
        ratio_d > 1.5 * ratio_m,
        "defaults {ratio_d} vs model {ratio_m}"
    );
    assert!(gated_m <= gated_d);
    std::fs::remove_dir_all(&dir).ok();
}
