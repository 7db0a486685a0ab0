//! Cross-check of the PUMA 560 against Robotics Toolbox for Python (`rne`, `inertia`,
//! `gravload`, `rne` without gravity and acceleration) on 200 random states, from
//! `tests/peers/dynamics.json` (made by `python tools/peers/generate.py`, pinned versions in
//! `tools/peers/requirements.txt`; `.ci/peers` regenerates it and fails if it changed).
//!
//! The toolbox uses standard-DH frames, the crate modified-DH ones: the joint torques and
//! `M(q)` do not depend on the link frames, so they are compared directly. Prints one
//! `PEERS` line with the worst relative errors (see it with `--nocapture`).

use nalgebra::{DMatrix, DVector};
use ultrapose_dynamics::puma560;
use ultrapose_peers_data::{cases, load, mat, name, nums};

/// Relative tolerance `||x - x_peer|| / ||x_peer||`: the brief's 1e-10. Both sides sum a few
/// dozen products of terms of size up to about 40 N m, so a few hundred rounding errors
/// (1e-14 relative) are expected; 1e-10 leaves room for the toolbox's own `cos(pi/2) =
/// 6e-17` and C implementation without hiding a wrong term (a wrong parameter or frame gives
/// errors of 1e-3 and more).
const REL_TOL: f64 = 1e-10;

fn rel(x: &DVector<f64>, peer: &DVector<f64>) -> f64 {
    let n = peer.norm();
    if n > 0.0 {
        (x - peer).norm() / n
    } else {
        x.norm()
    }
}

#[test]
fn puma560_matches_robotics_toolbox() {
    let doc = load!("dynamics.json");
    let arm = puma560();
    let mut ws = arm.workspace();
    let mut m = DMatrix::zeros(6, 6);
    let (mut tau, mut g, mut c) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    let (mut worst_tau, mut worst_m, mut worst_g, mut worst_c) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let all = cases(&doc, &["random"]);
    for case in &all {
        let case_name = name(case);
        let q = nums(&case["q_rad"]);
        let qd = nums(&case["qd_rad_per_s"]);
        let qdd = nums(&case["qdd_rad_per_s2"]);
        let peer = &case["peer"];
        arm.rnea(&mut ws, &q, &qd, &qdd, &mut tau).unwrap();
        arm.inertia_matrix(&mut ws, &q, &mut m).unwrap();
        arm.gravity_torques(&mut ws, &q, &mut g).unwrap();
        arm.coriolis_torques(&mut ws, &q, &qd, &mut c).unwrap();
        let e_tau = rel(
            &DVector::from_row_slice(&tau),
            &DVector::from_vec(nums(&peer["tau_n_m"])),
        );
        let pm = mat(&peer["inertia"]);
        let e_m = (&m - &pm).norm() / pm.norm();
        let e_g = rel(
            &DVector::from_row_slice(&g),
            &DVector::from_vec(nums(&peer["gravity_n_m"])),
        );
        let e_c = rel(
            &DVector::from_row_slice(&c),
            &DVector::from_vec(nums(&peer["coriolis_n_m"])),
        );
        for (what, e) in [("tau", e_tau), ("M", e_m), ("g", e_g), ("c", e_c)] {
            assert!(e <= REL_TOL, "{case_name}: {what} relative error {e:.3e}");
        }
        worst_tau = worst_tau.max(e_tau);
        worst_m = worst_m.max(e_m);
        worst_g = worst_g.max(e_g);
        worst_c = worst_c.max(e_c);
    }
    println!(
        "PEERS dynamics puma560: {} cases vs roboticstoolbox; worst relative error rne {worst_tau:.2e}, inertia {worst_m:.2e}, gravload {worst_g:.2e}, coriolis {worst_c:.2e} (tolerance {REL_TOL:.0e})",
        all.len()
    );
}
