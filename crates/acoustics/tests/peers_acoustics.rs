//! Cross-check of the position fix ([`locate`], thesis (1.1), (1.2), (7.3)) against
//! `scipy.optimize.least_squares`, with the minimizer refined by Gauss-Newton in mpmath as
//! referee, from `tests/peers/locate.json` (made by `python tools/peers/generate.py`, pinned
//! versions in `tools/peers/requirements.txt`; `.ci/peers` regenerates it and fails if it
//! changed).
//!
//! Each test prints one summary line (see it with `--nocapture`): cases, the largest position
//! error against scipy and against the mpmath minimizer, and the cases where scipy is the
//! inaccurate side.

use nalgebra::Point3;
use ultrapose_acoustics::multilateration::{NlsOptions, TofModel, locate};
use ultrapose_peers_data::{load, num, nums, point};

/// Position tolerance, m. The fix stops once a step is below 1e-12 m
/// ([`NlsOptions::default`]) and Gauss-Newton contracts linearly at a nonzero residual
/// (by the residual's curvature, below 0.1 here), so the stopping error is below 1e-11 m;
/// rounding of the ~2 m ranges moves the minimizer by about cond(J) eps 2 m ~ 1e-15 m.
const POSITION_TOL_M: f64 = 1e-10;

fn run(group: &str, label: &str) {
    let doc = load!("locate.json");
    let (mut n, mut vs_peer, mut vs_ref) = (0, 0.0f64, 0.0f64);
    let mut peer_inaccurate = Vec::new();
    let mut failures = Vec::new();
    for c in doc["cases"].as_array().unwrap() {
        if c["group"] != group {
            continue;
        }
        n += 1;
        let name = c["name"].as_str().unwrap();
        let mics: Vec<Point3<f64>> = c["microphones_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(point)
            .collect();
        let tofs: Vec<Option<f64>> = nums(&c["tofs_s"]).into_iter().map(Some).collect();
        let sigma = num(&c["sigma_s"]);
        let model = TofModel::constant(num(&c["sound_speed_m_per_s"]));
        let reference = point(&c["reference"]["position_m"]);
        let best_chi2 = num(&c["reference"]["chi_square"]);
        if num(&c["peer_err_vs_reference"]) > POSITION_TOL_M {
            peer_inaccurate.push((name.to_string(), num(&c["peer_err_vs_reference"])));
        }
        let fix = match locate(&mics, &tofs, &[sigma], &model, None, &NlsOptions::default()) {
            Ok(f) => f,
            Err(e) => {
                failures.push(format!("{name}: {e}"));
                continue;
            }
        };
        let e_ref = (fix.position_m - reference).norm();
        vs_peer = vs_peer.max((fix.position_m - point(&c["peer"]["position_m"])).norm());
        // Another minimum is acceptable only when it is as good as the best (chi-square
        // within 1: the data cannot tell them apart at one sigma); it must then be one the
        // peer found too.
        let other = c["peer_minima"].as_array().unwrap().iter().any(|m| {
            (fix.position_m - point(&m["position_m"])).norm() < 1e-6
                && num(&m["chi_square"]) <= best_chi2 + 1.0
        });
        if e_ref <= POSITION_TOL_M {
            vs_ref = vs_ref.max(e_ref);
        } else if !other {
            vs_ref = vs_ref.max(e_ref);
            failures.push(format!(
                "{name}: {e_ref:.2e} m from the best minimum (chi-square {:.3} against {best_chi2:.3})",
                fix.chi_square
            ));
        }
    }
    // least_squares stops short of the minimizer by 1e-10 to 2e-8 m at 1 ms noise (its
    // ftol/xtol tests at a large residual): many cases, so a count and the worst.
    peer_inaccurate.sort_by(|a, b| b.1.total_cmp(&a.1));
    let worst: Vec<String> = peer_inaccurate
        .iter()
        .take(3)
        .map(|(name, e)| format!("{name} ({e:.1e} m)"))
        .collect();
    println!(
        "PEERS {label}: {n} cases, max error vs scipy {vs_peer:.2e} m, vs mpmath {vs_ref:.2e} m; \
         peer inaccurate (beyond {POSITION_TOL_M:.0e} m): {} cases, worst [{}]",
        peer_inaccurate.len(),
        worst.join("; ")
    );
    assert!(
        failures.is_empty(),
        "{label}: {} of {n} fail:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// 1 us TOF noise: one minimum, reached from the linear start.
#[test]
fn locate_matches_least_squares() {
    run("normal_noise", "locate (1 us noise) vs least_squares");
}

/// 1 ms (gross) noise with five non-coplanar microphones: `locate` finds the best minimum.
#[test]
fn locate_gross_noise_matches_least_squares() {
    run(
        "gross_noise",
        "locate (1 ms noise, five microphones) vs least_squares",
    );
}

/// 1 ms (gross) noise with four nearly coplanar ceiling microphones: `locate` returns
/// `NoConvergence` in 3 of 60 cases where least_squares converges (from the same linear
/// start, or from its mirror image).
#[test]
fn known_defect_locate_gross_noise() {
    run(
        "defect_gross_noise",
        "locate (1 ms noise, four flat microphones) vs least_squares",
    );
}
