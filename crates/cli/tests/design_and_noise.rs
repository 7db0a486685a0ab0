//! End-to-end tests of `ultrapose design` and `ultrapose noise`: JSON shapes, thesis numbers
//! through the binary, and refusals of bad input.

mod common;
use common::{floats, json, ultrapose};

#[test]
fn default_design_prints_the_thesis_polynomials() {
    // Thesis Sec. 3.2.3: R1 = z^2 - 0.4077 z + 0.0557, S1 = 296.89 z^2 - 278.63 z,
    // T1 = 123.47 z^2 - 105.21 z; half a unit of the last printed digit as tolerance.
    let v = json(&["design", "--json"]);
    let (r, s, t) = (
        floats(&v["inner"]["r"]),
        floats(&v["inner"]["s"]),
        floats(&v["inner"]["t"]),
    );
    for (ours, thesis, tol) in [
        (r[1], -0.4077, 5e-5),
        (r[2], 0.0557, 5e-5),
        (s[0], 296.89, 5e-3),
        (s[1], -278.63, 5e-3),
        (t[0], 123.47, 5e-3),
        (t[1], -105.21, 5e-3),
    ] {
        assert!((ours - thesis).abs() <= tol, "{ours} vs {thesis}");
    }
    // The outer R is monic and contains the integrator: R(1) = 0.
    let r2 = floats(&v["outer"]["r"]);
    assert_eq!(r2[0], 1.0);
    assert!(r2.iter().sum::<f64>().abs() < 1e-12);
}

#[test]
fn design_refuses_a_bandwidth_above_nyquist() {
    let out = ultrapose(&["design", "--sample-rate-hz", "10", "--bandwidth-hz", "6"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .to_lowercase()
            .contains("nyquist")
    );
}

#[test]
fn design_refuses_every_numeric_flag_outside_its_range() {
    for (flag, value, range) in [
        ("--u1-f", "0", "[0.1, 10]"),
        ("--u1-f", "-1", "[0.1, 10]"),
        ("--u1-f", "1e300", "[0.1, 10]"),
        ("--u1-f", "NaN", "[0.1, 10]"),
        ("--u1-g", "5", "[-1, 1]"),
        ("--g-n0", "-0.5", "[0, 1)"),
        ("--g-n0", "1", "[0, 1)"),
        ("--sample-rate-hz", "0", "[1, 1000] Hz"),
        ("--bandwidth-hz", "0", "[7.958e-5, 25) Hz"),
        ("--bandwidth-hz", "1e-6", "[7.958e-5, 25) Hz"),
        ("--inner-observer-rad-s", "-1", "(0, 10000] rad/s"),
        ("--outer-observer-rad-s", "1e9", "(0, 10000] rad/s"),
    ] {
        let out = ultrapose(&["design", flag, value]);
        assert_eq!(out.status.code(), Some(1), "{flag} {value}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            e.contains(&format!("{flag} "))
                && e.contains(&format!("outside the accepted range {range}")),
            "{flag} {value}: {e}"
        );
    }
    // The defaults and the thesis's TS1 model (g = 0) still run.
    assert!(ultrapose(&["design", "--u1-g", "0"]).status.success());
}

#[test]
fn noise_covariance_of_collinear_rays_matches_the_corrected_closed_form() {
    // REPRODUCTION.md (6.14 with the sign correction): rays of lengths d and gamma d sharing
    // the sender, exponential kernel: P = D^2 (2 d/D - 1 + e^{-d/D} + e^{-gamma d/D} - e^{-(gamma-1) d/D}).
    let (d, gamma, dd) = (0.5f64, 2.0f64, 0.6f64);
    let closed = dd
        * dd
        * (2.0 * d / dd - 1.0 + (-d / dd).exp() + (-gamma * d / dd).exp()
            - (-(gamma - 1.0) * d / dd).exp());
    let v = json(&[
        "noise",
        "covariance",
        "--ray-a",
        "0,0,0,0.5,0,0",
        "--ray-b",
        "0,0,0,1,0,0",
        "--json",
    ]);
    let p = v["covariance"].as_f64().unwrap();
    // The quadrature is accurate to 1e-10 relative; allow 1e-8.
    assert!((p - closed).abs() <= 1e-8 * closed, "{p} vs {closed}");
    let c = v["correlation"].as_f64().unwrap();
    assert!(c > 0.0 && c < 1.0);
}

#[test]
fn noise_covariance_refuses_degenerate_rays() {
    let out = ultrapose(&[
        "noise",
        "covariance",
        "--ray-a",
        "0,0,0,0,0,0",
        "--ray-b",
        "0,0,0,1,0,0",
    ]);
    assert!(!out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).is_empty());
    let out = ultrapose(&[
        "noise",
        "covariance",
        "--ray-a",
        "0,0,0,1,0",
        "--ray-b",
        "0,0,0,1,0,0",
    ]);
    assert!(!out.status.success());
}
