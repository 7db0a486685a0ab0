//! Cross-check of the main EKF against FilterPy's `ExtendedKalmanFilter` stepped on identical
//! data, with an mpmath transcription of the same equations as referee, from
//! `tests/peers/ekf.json` (made by `python tools/peers/generate.py`, pinned versions in
//! `tools/peers/requirements.txt`; `.ci/peers` regenerates it and fails if it changed).
//!
//! Each test prints one summary line (see it with `--nocapture`): cases, the largest
//! relative error of the state and covariance against FilterPy and against mpmath over all
//! samples, and the cases where FilterPy is the inaccurate side.

use nalgebra::{Matrix6, Point3, Vector6};
use serde_json::Value;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_estimation::{ChannelNoise, Ekf, EkfConfig, EkfInput};
use ultrapose_peers_data::{load, num, nums, point};
use ultrapose_turbulence::space::SpaceKernel;

fn config(sc: &Value, gate_sigma: f64) -> EkfConfig {
    let mics: Vec<Point3<f64>> = sc["microphones"]
        .as_array()
        .unwrap()
        .iter()
        .map(point)
        .collect();
    let nz = &sc["noise"];
    let kernel = SpaceKernel::exponential(num(&nz["correlation_distance_m"])).unwrap();
    let noise = match nz["kind"].as_str().unwrap() {
        "per_reading" => ChannelNoise::per_reading(kernel, num(&nz["std_s"])).unwrap(),
        _ => ChannelNoise::new(
            kernel,
            num(&nz["turbulence_std_at_1m_s"]),
            num(&nz["background_std_s"]),
            num(&nz["reverberation_std_at_1m_s"]),
        )
        .unwrap(),
    };
    let mut cfg = EkfConfig::new(mics, noise, num(&sc["qa_m2_per_s3"]));
    cfg.sample_period_s = num(&sc["sample_period_s"]);
    cfg.acoustic_delay_s = num(&sc["acoustic_delay_s"]);
    cfg.initial_position_std_m = num(&sc["initial_position_std_m"]);
    cfg.initial_velocity_std_m_per_s = num(&sc["initial_velocity_std_m_per_s"]);
    cfg.gate_sigma = gate_sigma;
    cfg
}

fn rel6(x: &Vector6<f64>, r: &[f64]) -> f64 {
    let r = Vector6::from_column_slice(r);
    (x - r).norm() / r.norm()
}

fn relp(p: &Matrix6<f64>, r: &Value) -> f64 {
    let rows: Vec<Vec<f64>> = r.as_array().unwrap().iter().map(nums).collect();
    let r = Matrix6::from_fn(|i, j| rows[i][j]);
    (p - r).norm() / r.norm()
}

/// Runs every case with the given gate and compares state and covariance after each sample.
///
/// Tolerance 1e-11 relative: the two filters perform the same operations in a different
/// order; the innovation `tof - h(x)` (readings of about 5 ms, innovations of about 10 us)
/// cancels up to three digits, and 60 samples of six sequential updates accumulate that
/// rounding (measured against mpmath: about 1e-13 for FilterPy).
fn check(gate_sigma: f64, label: &str) {
    let doc = load!("ekf.json");
    let tol = 1e-11;
    let (mut n, mut vs_peer, mut vs_ref) = (0, 0.0f64, 0.0f64);
    let mut peer_inaccurate = Vec::new();
    let mut failures = Vec::new();
    for c in doc["cases"].as_array().unwrap() {
        let name = c["name"].as_str().unwrap();
        let sc = &c["scenario"];
        let ekf = match Ekf::new(config(sc, gate_sigma)) {
            Ok(e) => e,
            Err(e) => {
                failures.push(format!("{name}: refused: {e}"));
                n += 1;
                continue;
            }
        };
        let a = &sc["atmosphere"];
        let atmosphere = InverseSpeedModel {
            reference_m: point(&a["reference_m"]),
            n_r_s_per_m: num(&a["n_r_s_per_m"]),
            n_grad_s_per_m2: num(&a["n_grad_s_per_m2"]),
        };
        let mut state = ekf.initial_state();
        let nominal = sc["nominal"].as_array().unwrap();
        let tofs = sc["tof_s"].as_array().unwrap();
        let (mut case_peer, mut case_ref) = (0.0f64, 0.0f64);
        for (k, (yn, row)) in nominal.iter().zip(tofs).enumerate() {
            let readings: Vec<Option<f64>> =
                row.as_array().unwrap().iter().map(Value::as_f64).collect();
            let expected = readings.iter().filter(|r| r.is_some()).count() as u32;
            let out = ekf
                .step(
                    &mut state,
                    &EkfInput {
                        nominal_position: point(yn),
                        tof_s: &readings,
                        atmosphere,
                        compensation: None,
                        qa_m2_per_s3: None,
                    },
                )
                .unwrap();
            assert_eq!(
                out.accepted, expected,
                "{name} sample {k}: every reading is used"
            );
            let (p, r) = (&c["peer"][k], &c["reference"][k]);
            case_peer = case_peer
                .max(rel6(state.x(), &nums(&p["x"])))
                .max(relp(state.covariance(), &p["p"]));
            case_ref = case_ref
                .max(rel6(state.x(), &nums(&r["x"])))
                .max(relp(state.covariance(), &r["p"]));
        }
        n += 1;
        vs_peer = vs_peer.max(case_peer);
        vs_ref = vs_ref.max(case_ref);
        if case_ref.is_nan() || case_ref > tol {
            failures.push(format!(
                "{name}: error {case_ref:.2e} against mpmath, tolerance {tol:.0e}"
            ));
        }
        if num(&c["peer_err_vs_reference"]) > tol {
            peer_inaccurate.push(name.to_string());
        }
    }
    println!(
        "PEERS {label}: {n} cases, max error vs FilterPy {vs_peer:.2e}, vs mpmath {vs_ref:.2e}; \
         peer inaccurate: [{}]",
        peer_inaccurate.join("; ")
    );
    assert!(failures.is_empty(), "{label}:\n{}", failures.join("\n"));
}

/// A gate far beyond any innovation (1e6 sigma): no reading is rejected, as in FilterPy.
#[test]
fn ekf_step_matches_filterpy() {
    check(1e6, "EKF step vs FilterPy");
}

/// `EkfConfig` documents an infinite `gate_sigma` as "no gating", but `Ekf::new` refuses it.
#[test]
fn known_defect_ekf_gate_sigma_infinite() {
    check(f64::INFINITY, "EKF step vs FilterPy (infinite gate)");
}
