//! Cross-check of the PUMA 600 positioning arm (thesis App. B; Craig's modified DH table of
//! `shared/REPRODUCTION.md`) against a Robotics Toolbox modified-DH chain, with the product
//! of the DH transforms in mpmath as referee, from `tests/peers/puma.json` (made by
//! `python tools/peers/generate.py`, pinned versions in `tools/peers/requirements.txt`;
//! `.ci/peers` regenerates it and fails if it changed).
//!
//! Each test prints one summary line (see it with `--nocapture`): cases, the largest error
//! against the Robotics Toolbox and against mpmath, and the cases where the toolbox is the
//! inaccurate side.

use nalgebra::Point3;
use ultrapose_kinematics::Puma600;
use ultrapose_peers_data::{cases, load, mat3, num, vec3};

const EPS: f64 = f64::EPSILON;
/// Sum of the link lengths a2 + a3 + d3 + d4, m: the scale of every position rounding.
const LENGTHS_M: f64 = 0.432 + 0.020 + 0.149 + 0.432;

/// Angle difference wrapped into (-pi, pi].
fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - (a / t).round() * t
}

/// Forward kinematics and the Jacobian. Tolerances: 16 eps (a2 + a3 + d3 + d4) in metres for
/// the position and in m/rad for each Jacobian entry (a sum of at most three products of
/// a length with sines and cosines, each rounded once).
#[test]
fn puma_forward_and_jacobian_match_robotics_toolbox() {
    let doc = load!("puma.json");
    let robot = Puma600::nominal();
    let tol = 16.0 * EPS * LENGTHS_M;
    let (mut n, mut peer_fk, mut ref_fk, mut peer_j, mut ref_j) =
        (0, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut peer_inaccurate = Vec::new();
    for c in cases(&doc, &["random", "near_singular", "defect_band"]) {
        n += 1;
        let name = c["name"].as_str().unwrap();
        let q = vec3(&c["q_rad"]);
        let p = robot.forward(&q).coords;
        let j = robot.jacobian(&q);
        let (pp, rp) = (
            vec3(&c["peer"]["position_m"]),
            vec3(&c["reference"]["position_m"]),
        );
        let (pj, rj) = (
            mat3(&c["peer"]["jacobian"]),
            mat3(&c["reference"]["jacobian"]),
        );
        peer_fk = peer_fk.max((p - pp).amax());
        ref_fk = ref_fk.max((p - rp).amax());
        peer_j = peer_j.max((j - pj).amax());
        ref_j = ref_j.max((j - rj).amax());
        assert!(
            (p - rp).amax() <= tol,
            "{name}: position off by {:.2e} m",
            (p - rp).amax()
        );
        assert!(
            (j - rj).amax() <= tol,
            "{name}: Jacobian off by {:.2e} m/rad",
            (j - rj).amax()
        );
        if (pp - rp).amax() > tol || (pj - rj).amax() > tol {
            peer_inaccurate.push(name.to_string());
        }
    }
    println!(
        "PEERS PUMA FK: {n} cases, max error vs Robotics Toolbox {peer_fk:.2e} m, vs mpmath {ref_fk:.2e} m; \
         Jacobian: vs Robotics Toolbox {peer_j:.2e} m/rad, vs mpmath {ref_j:.2e} m/rad; peer inaccurate: [{}]",
        peer_inaccurate.join("; ")
    );
}

/// Inverse kinematics (closed form, configuration of the generating joints) and joint
/// rates, against the joints that produced the target and the mpmath rates.
///
/// Tolerances: joints `64 eps (1 + (a2 + a3 + d3 + d4) ||J^-1||_2)` rad (the target's
/// rounding, 16 eps (a2 + ...) m, mapped through the inverse Jacobian, plus the rounding of
/// the angles themselves), the wrist position of the solution within 16 eps (a2 + ...) m of
/// the target; rates `64 eps cond(J)` relative (one 3 x 3 solve).
fn inverse_check(groups: &[&str], label: &str) {
    let doc = load!("puma.json");
    let robot = Puma600::nominal();
    let (mut n, mut vs_peer, mut vs_ref, mut rate_ref) = (0, 0.0f64, 0.0f64, 0.0f64);
    let mut failures = Vec::new();
    for c in cases(&doc, groups) {
        n += 1;
        let name = c["name"].as_str().unwrap();
        let q = vec3(&c["q_rad"]);
        let target = Point3::from(vec3(&c["reference"]["position_m"]));
        let rj = mat3(&c["reference"]["jacobian"]);
        let inv_norm = rj.svd(false, false).singular_values.min().recip();
        let tol_q = 64.0 * EPS * (1.0 + LENGTHS_M * inv_norm);
        let tol_p = 16.0 * EPS * LENGTHS_M;
        let config = robot.configuration(&q).expect("off the singularity");
        match robot.inverse_ignoring_limits(&target, config) {
            Ok(qi) => {
                let e = (qi - q).map(wrap).amax();
                let e_peer = (qi - vec3(&c["peer"]["ik_q_rad"])).map(wrap).amax();
                let res = (robot.forward(&qi) - target).amax();
                vs_ref = vs_ref.max(e);
                vs_peer = vs_peer.max(e_peer);
                if e > tol_q || res > tol_p {
                    failures.push(format!(
                        "{name}: joints off by {e:.2e} rad (tolerance {tol_q:.1e}), wrist by {res:.2e} m"
                    ));
                }
            }
            Err(err) => failures.push(format!("{name}: inverse refused: {err}")),
        }
        let v = vec3(&c["velocity_m_per_s"]);
        let rq = vec3(&c["reference"]["qdot_rad_per_s"]);
        let cond = num(&c["jacobian_cond"]);
        match robot.solve_velocity(&q, &v) {
            Ok(qd) => {
                let e = (qd - rq).norm() / rq.norm();
                rate_ref = rate_ref.max(e);
                if e > 64.0 * EPS * cond {
                    failures.push(format!(
                        "{name}: joint rates off by {e:.2e} (cond {cond:.1e})"
                    ));
                }
            }
            Err(err) => failures.push(format!(
                "{name}: solve_velocity refused at cond(J) = {cond:.2e}: {err}"
            )),
        }
    }
    println!(
        "PEERS {label}: {n} cases, max joint error vs Robotics Toolbox ikine_LM {vs_peer:.2e} rad, \
         vs the generating joints {vs_ref:.2e} rad; joint rates vs mpmath {rate_ref:.2e} (relative)"
    );
    assert!(failures.is_empty(), "{label}:\n{}", failures.join("\n"));
}

#[test]
fn puma_inverse_and_rates_match_robotics_toolbox() {
    inverse_check(&["random", "near_singular"], "PUMA IK and joint rates");
}

/// Within 1 um of the elbow singularity (108 nm, 9.7 nm, 2.4 nm; cond(J) 5e3 to 3.4e4) the
/// closed form and `solve_velocity` refuse; Robotics Toolbox solves these targets to 2.5e-16 m.
#[test]
fn known_defect_puma_singularity_band() {
    inverse_check(
        &["defect_band"],
        "PUMA IK and joint rates (singularity band)",
    );
}
