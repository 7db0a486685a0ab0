//! Cross-check of the ray covariance P_II (thesis eq. (6.10), unit amplitude) against
//! scipy's nested quadrature (`scipy.integrate.dblquad`) with mpmath's tanh-sinh quadrature
//! as referee, from `tests/peers/p_ii.json` (made by `python tools/peers/generate.py`, pinned
//! versions in `tools/peers/requirements.txt`; `.ci/peers` regenerates it and fails if it
//! changed).
//!
//! Each test prints one summary line (see it with `--nocapture`): cases, the largest relative
//! error against scipy and against mpmath, and the cases where scipy is the inaccurate side.

use serde_json::Value;
use ultrapose_peers_data::{load, num, point};
use ultrapose_turbulence::space::{DEFAULT_REL_TOL, Ray, SpaceKernel, p_ii, p_ii_nested};

fn ray(v: &Value) -> Ray {
    Ray::new(point(&v["sender_m"]), point(&v["microphone_m"]))
}

fn kernel(c: &Value) -> SpaceKernel {
    let d = num(&c["correlation_distance_m"]);
    match c["kernel"].as_str().unwrap() {
        "exponential" => SpaceKernel::exponential(d).unwrap(),
        _ => SpaceKernel::gaussian(d).unwrap(),
    }
}

/// `evaluate` against every case. Tolerance `2 rel_tol` relative: the requested accuracy of
/// the quadrature (its error estimate is an estimate, hence the factor 2); the referee's own
/// error estimate is below 1e-13 relative (asserted here).
fn check(label: &str, rel_tol: f64, evaluate: impl Fn(&SpaceKernel, &Ray, &Ray) -> f64) {
    let doc = load!("p_ii.json");
    let tol = 2.0 * rel_tol;
    let (mut n, mut vs_peer, mut vs_ref) = (0, 0.0f64, 0.0f64);
    let mut peer_inaccurate = Vec::new();
    let mut failures = Vec::new();
    for c in doc["cases"].as_array().unwrap() {
        n += 1;
        let name = c["name"].as_str().unwrap();
        assert!(
            num(&c["reference_rel_error_estimate"]) < 1e-13,
            "{name}: referee"
        );
        let v = evaluate(&kernel(c), &ray(&c["ray_a"]), &ray(&c["ray_b"]));
        let (p, r) = (num(&c["peer"]), num(&c["reference"]));
        let e = ((v - r) / r).abs();
        vs_peer = vs_peer.max(((v - p) / p).abs());
        vs_ref = vs_ref.max(e);
        if e.is_nan() || e > tol {
            failures.push(format!(
                "{name}: relative error {e:.2e} (tolerance {tol:.0e})"
            ));
        }
        let pe = num(&c["peer_err_vs_reference"]);
        if pe > tol {
            peer_inaccurate.push(format!("{name} ({pe:.1e})"));
        }
    }
    println!(
        "PEERS {label}: {n} cases, max relative error vs scipy dblquad {vs_peer:.2e}, vs mpmath \
         {vs_ref:.2e}; peer inaccurate: [{}]",
        peer_inaccurate.join("; ")
    );
    assert!(failures.is_empty(), "{label}:\n{}", failures.join("\n"));
}

/// Shared senders, disjoint, crossing, nearly parallel and collinear rays under (6.6) with
/// D1 = 0.3 and 1 m and (6.7) with D2 = 0.2 and 0.05 m.
#[test]
fn p_ii_matches_nested_quadrature() {
    check("P_II (6.10)", DEFAULT_REL_TOL, p_ii);
}

/// The crate's own nested quadrature (the method it uses for nearly parallel rays) at 1e-10.
#[test]
fn p_ii_nested_matches_nested_quadrature() {
    check("P_II (6.10), nested quadrature", 1e-10, |k, a, b| {
        p_ii_nested(k, a, b, 1e-10).value_m2
    });
}
