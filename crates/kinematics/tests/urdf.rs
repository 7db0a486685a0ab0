//! URDF robots: the PUMA 600 and the UR5 written as URDF against their closed-form / DH
//! models, general serial chains (DH rewrite, Jacobian, IK, origin errors), located errors
//! and mutations of a valid file.
//!
//! `docs/examples/puma600.urdf` is generated from the built-in model by
//! `ULTRAPOSE_WRITE_EXAMPLES=1 cargo test --release -p ultrapose-kinematics --test urdf puma600_urdf_file`
//! (without the variable the test only compares).
//!
//! Tolerances: 1e-12 m (and m/rad) for the same kinematics computed along two different
//! products of about ten rigid transforms of unit-size entries: each product rounds at
//! ~1e-16 per operation, so agreement to 1e-12 leaves three orders of magnitude of margin
//! and still catches any modelling difference (a wrong sign, axis or offset is >= 1e-6).

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use ultrapose_kinematics::{
    DhChain, DhLink, IkOptions, JointKind, JointLimits, KinematicsError, OriginCalibrationModel,
    OriginError, Puma600, Robot, RobotDescription, SerialChain, SerialJoint, UrdfOptions,
    dh_chain_to_urdf, parse_urdf,
};

const PUMA_URDF: &str = include_str!("../../../docs/examples/puma600.urdf");
const UR5_URDF: &str = include_str!("../../../docs/examples/ur5.urdf");

const PUMA_COMMENT: &str =
    "The PUMA 600 positioning arm of the thesis (App. B), joints 1-3 and the wrist centre,
written from ultrapose's built-in model Puma600::nominal() (its modified-DH table,
Puma600::to_dh_chain, with the default joint limits) by
crates/kinematics/tests/urdf.rs (puma600_urdf_file_is_the_builtin_model); do not edit by
hand. Lengths in m, angles in rad; effort and velocity are not used by ultrapose.
The tool link is link4, the wrist centre (the DH table's fixed last row).";

fn puma_urdf_text() -> String {
    dh_chain_to_urdf(&Puma600::nominal().to_dh_chain(), "puma600", PUMA_COMMENT).unwrap()
}

#[test]
fn puma600_urdf_file_is_the_builtin_model() {
    let generated = puma_urdf_text();
    if std::env::var_os("ULTRAPOSE_WRITE_EXAMPLES").is_some() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/examples/puma600.urdf"
        );
        std::fs::write(path, &generated).unwrap();
        return;
    }
    assert_eq!(
        PUMA_URDF, generated,
        "docs/examples/puma600.urdf is stale; regenerate it with the command in this file's header"
    );
}

fn puma_chain() -> SerialChain {
    parse_urdf(PUMA_URDF, "puma600.urdf", &UrdfOptions::default())
        .unwrap()
        .chain
}

/// The UR5's modified-DH (Craig) table from Universal Robots' published standard-DH
/// parameters (see docs/examples/ur5.urdf): row i is (alpha_{i-1}, a_{i-1}, d_i, theta_i).
fn ur5_dh() -> DhChain {
    let links = vec![
        DhLink::revolute(0.0, 0.0, 0.089159, 0.0),
        DhLink::revolute(FRAC_PI_2, 0.0, 0.0, 0.0),
        DhLink::revolute(0.0, -0.425, 0.0, 0.0),
        DhLink::revolute(0.0, -0.39225, 0.10915, 0.0),
        DhLink::revolute(FRAC_PI_2, 0.0, 0.09465, 0.0),
        DhLink::revolute(-FRAC_PI_2, 0.0, 0.0823, 0.0),
    ];
    let lim = 2.0 * PI;
    DhChain::new(
        links,
        JointLimits::new(vec![-lim; 6], vec![lim; 6]).unwrap(),
        Point3::origin(),
    )
    .unwrap()
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn puma600_urdf_gives_the_builtin_fk_and_jacobian(
        q1 in -2.79f64..2.79, q2 in -3.9f64..0.78, q3 in -0.78f64..3.9,
    ) {
        let puma = Puma600::nominal();
        let q = [q1, q2, q3];
        let qv = Vector3::from(q);
        let p_ref = puma.forward(&qv);
        let j_ref = puma.jacobian(&qv);
        // The URDF's own chain ...
        let chain = puma_chain();
        let p = chain.position(&q).unwrap();
        prop_assert!((p - p_ref).norm() < 1e-12, "{p} vs {p_ref}");
        let j = chain.position_jacobian(&q).unwrap();
        prop_assert!(close(j.as_slice(), j_ref.as_slice(), 1e-12), "{j} vs {j_ref}");
        // ... and the Robot that every `--robot` loader returns for it.
        let robot = RobotDescription::from_text(PUMA_URDF, "puma600.urdf").unwrap().nominal;
        let p = robot.position(&q).unwrap();
        prop_assert!((p - p_ref).norm() < 1e-12, "{p} vs {p_ref}");
        let j = robot.position_jacobian(&q).unwrap();
        prop_assert!(close(j.as_slice(), j_ref.as_slice(), 1e-12), "{j} vs {j_ref}");
    }

    #[test]
    fn ur5_urdf_agrees_with_the_published_dh_chain(
        q in prop::collection::vec(-6.0f64..6.0, 6),
    ) {
        let dh = ur5_dh();
        let urdf = parse_urdf(UR5_URDF, "ur5.urdf", &UrdfOptions::default()).unwrap();
        prop_assert_eq!(urdf.tool_link.as_str(), "tool0");
        prop_assert_eq!(urdf.joint_names.len(), 6);
        // base_link is the DH base turned by pi about z: (x, y, z) -> (-x, -y, z).
        let flip = nalgebra::Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
        let p_dh = dh.position(&q).unwrap();
        let p = flip * urdf.chain.position(&q).unwrap().coords;
        prop_assert!((p - p_dh.coords).norm() < 1e-12, "{p} vs {p_dh}");
        let j = flip * urdf.chain.position_jacobian(&q).unwrap();
        let j_dh = dh.position_jacobian(&q).unwrap();
        prop_assert!(close(j.as_slice(), j_dh.as_slice(), 1e-12), "{j} vs {j_dh}");
        // The loader's DH rewrite of the URDF is the same arm too.
        let robot = RobotDescription::from_text(UR5_URDF, "ur5.urdf").unwrap().nominal;
        let p = flip * robot.position(&q).unwrap().coords;
        prop_assert!((p - p_dh.coords).norm() < 1e-12, "{p} vs {p_dh}");
    }
}

/// A random serial chain: 1..=6 joints of random kind, origin and axis (the first moves).
fn arb_chain() -> impl Strategy<Value = SerialChain> {
    let axis = prop_oneof![
        Just(Vector3::z()),
        Just(-Vector3::z()),
        Just(Vector3::x()),
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
            .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 0.01)
            .prop_map(|(x, y, z)| Vector3::new(x, y, z)),
    ];
    let kind = prop_oneof![
        3 => Just(JointKind::Revolute),
        1 => Just(JointKind::Prismatic),
        1 => Just(JointKind::Fixed),
    ];
    let origin = prop_oneof![
        Just(([0.0; 3], [0.0; 3])),
        (
            prop::array::uniform3(-0.5f64..0.5),
            prop::array::uniform3(-PI..PI)
        ),
    ];
    let joint = (kind, origin, axis);
    (
        prop::collection::vec(joint, 1..=6),
        prop::array::uniform3(-0.2f64..0.2),
    )
        .prop_map(|(joints, tool)| {
            let joints: Vec<SerialJoint> = joints
                .into_iter()
                .enumerate()
                .map(|(i, (kind, (xyz, rpy), axis))| {
                    let kind = if i == 0 { JointKind::Revolute } else { kind };
                    SerialJoint::new(format!("j{i}"), kind, xyz.into(), rpy.into(), axis).unwrap()
                })
                .collect();
            let n = joints
                .iter()
                .filter(|j| j.kind() != JointKind::Fixed)
                .count();
            SerialChain::new(joints, JointLimits::unlimited(n), tool.into()).unwrap()
        })
}

fn arb_chain_and_q() -> impl Strategy<Value = (SerialChain, Vec<f64>)> {
    arb_chain().prop_flat_map(|c| {
        let n = c.joint_count();
        (Just(c), prop::collection::vec(-3.0f64..3.0, n))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn dh_rewrite_of_any_chain_is_the_same_kinematics((chain, q) in arb_chain_and_q()) {
        let dh = chain.to_dh_chain().unwrap();
        prop_assert_eq!(dh.joint_count(), chain.joint_count());
        let p = chain.position(&q).unwrap();
        let p_dh = dh.position(&q).unwrap();
        prop_assert!((p - p_dh).norm() < 1e-12, "{p} vs {p_dh}");
        let j = chain.position_jacobian(&q).unwrap();
        let j_dh = dh.position_jacobian(&q).unwrap();
        prop_assert!(close(j.as_slice(), j_dh.as_slice(), 1e-12), "{j} vs {j_dh}");
    }

    /// Central differences with h = 1e-6: truncation error ~h^2 |p'''| ~ 1e-12 m for unit-size
    /// chains, rounding ~1e-16 / h ~ 1e-10: the tolerance 1e-8 is above both.
    #[test]
    fn jacobian_matches_finite_differences((chain, q) in arb_chain_and_q()) {
        let j = chain.jacobian(&q).unwrap();
        let h = 1e-6;
        for col in 0..q.len() {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[col] += h;
            qm[col] -= h;
            let dp = (chain.position(&qp).unwrap() - chain.position(&qm).unwrap()) / (2.0 * h);
            for r in 0..3 {
                prop_assert!((j[(r, col)] - dp[r]).abs() < 1e-8, "col {col}: {j} vs {dp}");
            }
            // Angular rows: the rotation of the end frame.
            let rp = chain.end_pose(&qp).unwrap().rotation;
            let rm = chain.end_pose(&qm).unwrap().rotation;
            let w = (rp * rm.inverse()).scaled_axis() / (2.0 * h);
            for r in 0..3 {
                prop_assert!((j[(r + 3, col)] - w[r]).abs() < 1e-8, "col {col}: {j} vs {w}");
            }
        }
    }

    #[test]
    fn zero_origin_errors_change_nothing_and_small_ones_move_the_tool(
        (chain, q) in arb_chain_and_q(), dx in 1e-4f64..1e-3,
    ) {
        let n = chain.joints().len();
        let same = chain.with_origin_errors(&vec![OriginError::default(); n]).unwrap();
        prop_assert_eq!(same.position(&q).unwrap(), chain.position(&q).unwrap());
        // A translation error of the first joint's origin moves the tool by exactly it.
        let mut e = vec![OriginError::default(); n];
        e[0].xyz_m = Vector3::new(dx, 0.0, 0.0);
        let moved = chain.with_origin_errors(&e).unwrap();
        let d = moved.position(&q).unwrap() - chain.position(&q).unwrap();
        prop_assert!((d - Vector3::new(dx, 0.0, 0.0)).norm() < 1e-12, "{d}");
    }

    /// FK(IK(x)) = x within 1e-9 m for targets FK(q) of the PUMA URDF, from a start up to
    /// 0.2 rad away per joint (the default IK tolerance is 1e-10 m). `q3` stays 0.25 rad from
    /// `ELBOW_SINGULAR_Q3`, so that the start is on the target's side of the elbow; starts near
    /// the shoulder cylinder stall and need the restarts, see
    /// `ik_stalled_at_the_shoulder_singularity_converges_by_restarts`.
    #[test]
    fn ik_round_trip_on_reachable_targets(
        q1 in -2.0f64..2.0, q2 in -3.0f64..0.0,
        q3 in prop_oneof![0.2f64..ELBOW_SINGULAR_Q3 - 0.25, ELBOW_SINGULAR_Q3 + 0.25..3.0],
        d in prop::array::uniform3(-0.2f64..0.2),
    ) {
        let chain = puma_chain();
        let target = chain.position(&[q1, q2, q3]).unwrap();
        let mut q0 = [q1 + d[0], q2 + d[1], q3 + d[2]];
        chain.limits().limit_in_place(&mut q0);
        let q = chain.inverse_position(&target, &q0, &IkOptions::default()).unwrap();
        prop_assert!(chain.limits().contains(q.as_slice()));
        let reached = chain.position(q.as_slice()).unwrap();
        prop_assert!((reached - target).norm() < 1e-9, "{reached} vs {target}");
    }
}

/// The PUMA's stretched-elbow singularity, `q3 = pi/2 + atan(a3 / d4)` (App. B geometry;
/// the position Jacobian's smallest singular value there is ~1e-19 m).
const ELBOW_SINGULAR_Q3: f64 = FRAC_PI_2 + 0.04626326242435695;

/// The case the property's first run found: a target 0.02 rad from the elbow singularity,
/// started 0.1 rad across it. Damped least squares cannot cross the singular surface (the
/// gradient `J^T e` vanishes on it) and stalls there: without restarts it must say so, not
/// return the stall as a solution; the default restarts (or a start on the target's side)
/// converge.
#[test]
fn ik_started_across_the_elbow_singularity_reports_not_converged() {
    assert!(((0.02f64 / 0.432).atan() - (ELBOW_SINGULAR_Q3 - FRAC_PI_2)).abs() < 1e-15);
    let chain = puma_chain();
    let q = [0.0, -2.4175931445776215, 1.5973023958538535];
    let target = chain.position(&q).unwrap();
    let across = [0.10011397192657467, q[1], q[2] + 0.09870872826415633];
    let single_start = IkOptions {
        restarts: 0,
        ..IkOptions::default()
    };
    match chain.inverse_position(&target, &across, &single_start) {
        Err(KinematicsError::NotConverged { residual_m, .. }) => assert!(residual_m > 1e-6),
        other => panic!("{other:?}"),
    }
    let restarted = chain
        .inverse_position(&target, &across, &IkOptions::default())
        .unwrap();
    assert!((chain.position(restarted.as_slice()).unwrap() - target).norm() < 1e-9);
    assert!(chain.limits().contains(restarted.as_slice()));
    let same_side = [0.1, q[1], q[2] - 0.1];
    let sol = chain
        .inverse_position(&target, &same_side, &single_start)
        .unwrap();
    assert!((chain.position(sol.as_slice()).unwrap() - target).norm() < 1e-9);
}

/// Cases the random exploration of `ik_round_trip_on_reachable_targets` found (18 of 59
/// rounds): the start lies near the shoulder singularity, where the wrist centre's in-plane
/// reach `r = a2 cos q2 + a3 cos(q2 + q3) - d4 sin(q2 + q3)` vanishes (here `r` ~ -0.02 m at
/// the start) and the joint-1 column is parallel to the in-plane ones. A single descent
/// stalls mm away (the residual along the lost, radial direction); the restarts converge.
#[test]
fn ik_stalled_at_the_shoulder_singularity_converges_by_restarts() {
    let chain = puma_chain();
    let cases = [
        (
            [0.0, -2.5979573412380628, 1.935723422243897],
            [-0.19660183329644018, 0.0, -0.18935361827053313],
        ),
        (
            [0.0, -2.440239836147299, 1.8670595892192534],
            [-0.16390155216883143, 0.0, -0.1829090402566701],
        ),
        (
            [1.4768335906769918, -0.898327280048816, 2.85671773916246],
            [
                -0.038886813370274186,
                0.1966740978688736,
                0.16002566753985895,
            ],
        ),
        (
            [
                -1.8033442465612974,
                -2.2553442280190357,
                0.27479755696552727,
            ],
            [
                -0.15664727027864284,
                -0.1731861286312664,
                -0.12297267686565178,
            ],
        ),
    ];
    let single_start = IkOptions {
        restarts: 0,
        ..IkOptions::default()
    };
    for (q, d) in cases {
        let target = chain.position(&q).unwrap();
        let start = [q[0] + d[0], q[1] + d[1], q[2] + d[2]];
        match chain.inverse_position(&target, &start, &single_start) {
            Err(KinematicsError::NotConverged { residual_m, .. }) => {
                assert!(residual_m > 1e-4, "{q:?}: {residual_m}")
            }
            other => panic!("{q:?}: a single descent was expected to stall: {other:?}"),
        }
        let sol = chain
            .inverse_position(&target, &start, &IkOptions::default())
            .unwrap();
        assert!(chain.limits().contains(sol.as_slice()));
        let reached = chain.position(sol.as_slice()).unwrap();
        assert!(
            (reached - target).norm() < 1e-9,
            "{q:?}: {reached} vs {target}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The origin-error model's parameter Jacobian against central differences (h = 1e-6:
    /// truncation ~1e-12, rounding ~1e-10; tolerance 1e-8), at small random errors.
    #[test]
    fn origin_calibration_jacobian_matches_finite_differences(
        (chain, q) in arb_chain_and_q(), seed in prop::collection::vec(-1e-3f64..1e-3, 36),
    ) {
        use ultrapose_kinematics::calibration::CalibrationModel;
        let model = OriginCalibrationModel::all(chain);
        let n = model.parameters().len();
        let params: Vec<f64> = (0..n).map(|i| seed[i % seed.len()]).collect();
        let mut jac = nalgebra::Matrix3xX::zeros(n);
        model.evaluate(&params, &q, Some(&mut jac)).unwrap();
        let h = 1e-6;
        for col in 0..n {
            let (mut pp, mut pm) = (params.clone(), params.clone());
            pp[col] += h;
            pm[col] -= h;
            let d = (model.evaluate(&pp, &q, None).unwrap() - model.evaluate(&pm, &q, None).unwrap())
                / (2.0 * h);
            for r in 0..3 {
                prop_assert!((jac[(r, col)] - d[r]).abs() < 1e-8, "{}: {} vs {}", model.parameters()[col].name, jac.column(col), d);
            }
        }
    }
}

/// Rows of the PUMA URDF with errors in the elbow joint's origin: the origin model with the
/// identifiable parameters free recovers them (exact rows: to the solver's tolerance).
#[test]
fn origin_calibration_recovers_an_elbow_origin_error() {
    use ultrapose_kinematics::calibration::{
        CalibrationModel, CalibrationOptions, Observation, calibrate,
    };
    let chain = puma_chain();
    let model = OriginCalibrationModel::all(chain.clone());
    let n = model.parameters().len();
    let index = |name: &str| {
        model
            .parameters()
            .iter()
            .position(|p| p.name == name)
            .unwrap()
    };
    let mut truth = vec![0.0; n];
    truth[index("joints[2].x")] = 0.0008;
    truth[index("joints[2].z")] = -0.0005;
    let rows: Vec<Observation> = (0..40)
        .map(|k| {
            let f = f64::from(k);
            let q = vec![
                (0.7 * f).sin() * 2.0,
                -1.5 + (0.31 * f).cos(),
                1.0 + (0.53 * f).sin(),
            ];
            let p = model.evaluate(&truth, &q, None).unwrap();
            Observation::new(q, p, nalgebra::Matrix3::identity() * 1e-10)
        })
        .collect();
    let options = CalibrationOptions {
        fix_unidentifiable: true,
        ..CalibrationOptions::default()
    };
    let fit = calibrate(&model, &vec![0.0; n], &rows, &options).unwrap();
    // Unidentifiable parameters are fixed and their share absorbed by the ones kept: the
    // calibrated arm predicts the true one at a pose not in the rows (to the fit's rounding).
    let q = [0.4, -1.2, 1.9];
    let predicted = model.evaluate(&fit.estimate, &q, None).unwrap();
    let actual = model.evaluate(&truth, &q, None).unwrap();
    assert!(
        (predicted - actual).norm() < 1e-9,
        "{predicted} vs {actual}"
    );
    let nominal = model.evaluate(&vec![0.0; n], &q, None).unwrap();
    assert!((nominal - actual).norm() > 1e-4);
}

#[test]
fn ik_reports_unreachable_targets_and_keeps_limits() {
    let chain = puma_chain();
    let e = chain
        .inverse_position(
            &Point3::new(2.0, 0.0, 0.0),
            &[0.0, -1.0, 1.0],
            &IkOptions::default(),
        )
        .unwrap_err();
    match e {
        KinematicsError::NotConverged { residual_m, .. } => {
            // The arm reaches at most |a2| + |(a3, d4)| + |d3| ~ 0.90 m from the shoulder.
            assert!(residual_m > 1.0, "{residual_m}");
        }
        other => panic!("{other}"),
    }
    // A start outside the limits is refused, naming the joint.
    let e = chain
        .inverse_position(
            &Point3::new(0.5, 0.1, 0.0),
            &[3.0, -1.0, 1.0],
            &IkOptions::default(),
        )
        .unwrap_err();
    assert!(
        matches!(e, KinematicsError::JointLimit { joint: 1, .. }),
        "{e}"
    );
}

#[test]
fn continuous_prismatic_and_tool_options() {
    let text = r#"<robot name="slide">
  <link name="base"/><link name="carriage"/><link name="arm"/><link name="camera"/>
  <joint name="rail" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="carriage"/><child link="arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="cam" type="fixed">
    <parent link="arm"/><child link="camera"/>
    <origin xyz="0.2 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>
</robot>"#;
    let options = UrdfOptions {
        tool_link: Some("camera".into()),
        tool_offset_m: Vector3::new(0.1, 0.0, 0.0),
    };
    let r = parse_urdf(text, "slide.urdf", &options).unwrap();
    assert_eq!(r.joint_names, ["rail", "spin"]);
    assert_eq!(r.chain.limits().lower(), [-0.5, f64::NEG_INFINITY]);
    // rail 0.3 m, spin 90 deg: arm along y; camera 0.2 m out, turned 90 deg, offset along
    // its x = base -y... : tool at (0.3, 0.2, 0.1) + Rz(pi) (0.1, 0, 0) = (0.2, 0.2, 0.1).
    let p = r.chain.position(&[0.3, FRAC_PI_2]).unwrap();
    assert!((p - Point3::new(0.2, 0.2, 0.1)).norm() < 1e-12, "{p}");
    // A tool link in the middle of the chain ends the chain there.
    let mid = UrdfOptions {
        tool_link: Some("carriage".into()),
        ..UrdfOptions::default()
    };
    let r = parse_urdf(text, "slide.urdf", &mid).unwrap();
    assert_eq!(r.joint_names, ["rail"]);
}

/// `(text, line, column, field fragment, message fragment)` for malformed files.
#[test]
fn malformed_urdf_gets_located_errors() {
    let ok_joint = r#"<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
    let cases: Vec<(String, usize, usize, &str, &str)> = vec![
        ("<robot name=\"r\">\n  <link name=\"a\">\n</robot>".into(), 3, 1, "xml", "malformed XML"),
        ("<robot name=\"r\">\n<link name=\"a\"/>\n</robot>".into(), 2, 1, "link[a]", "no revolute"),
        (
            "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n<joint name=\"j1\" type=\"sliding\"><parent link=\"a\"/><child link=\"b\"/></joint></robot>".into(),
            3, 18, "joint[j1].type", "unknown joint type \"sliding\"",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}</robot>", ok_joint.replace("0 0 1", "0 nan 1")),
            3, 75, "joint[j1].axis.xyz", "finite",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}</robot>", ok_joint.replace("lower=\"-1\"", "lower=\"NaN\"")),
            3, 95, "joint[j1].limit.lower", "finite number",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/>\n{}</robot>", ok_joint),
            3, 52, "joint[j1].child.link", "no link named \"b\"",
        ),
        (
            format!(
                "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}\n{}</robot>",
                ok_joint,
                ok_joint.replace("j1", "j2").replace("\"a\"", "\"x\"").replace("\"b\"", "\"a\"").replace("\"x\"", "\"b\"")
            ),
            1, 1, "robot", "cycle",
        ),
        (
            format!(
                "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>\n{}\n{}</robot>",
                ok_joint,
                ok_joint.replace("j1", "j2").replace("\"b\"", "\"c\"")
            ),
            2, 1, "link[a]", "branches",
        ),
        (
            format!(
                "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>\n{}</robot>",
                ok_joint
            ),
            2, 33, "link[c]", "one tree",
        ),
        (
            format!(
                "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>\n{}\n{}</robot>",
                ok_joint,
                ok_joint.replace("j1", "j2").replace("\"a\"", "\"c\"")
            ),
            4, 52, "joint[j2].child.link", "already the child",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}</robot>", ok_joint.replace("type=\"revolute\"", "type=\"floating\"")),
            3, 18, "joint[j1].type", "not supported",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}</robot>", ok_joint.replace("<limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>", "")),
            3, 1, "joint[j1].limit", "needs <limit",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}</robot>", ok_joint.replace("lower=\"-1\" upper=\"1\"", "lower=\"1\" upper=\"-1\"")),
            3, 88, "joint[j1].limit", "lower <= upper",
        ),
        (
            format!("<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/>\n{}</robot>", ok_joint.replace("<parent link=\"a\"/>", "")),
            3, 1, "joint[j1].parent", "missing",
        ),
        ("<robot name=\"r\">\n<xacro:macro name=\"m\"/></robot>".into(), 2, 1, "xacro:macro", "xacro"),
        ("\n\n<robotx/>".into(), 3, 1, "robotx", "<robot>"),
    ];
    for (text, line, column, field, message) in cases {
        let e = parse_urdf(&text, "bad.urdf", &UrdfOptions::default()).unwrap_err();
        let s = e.to_string();
        match &e {
            KinematicsError::InvalidRobotFile {
                source_name,
                line: l,
                column: c,
                field: f,
                message: m,
            } => {
                assert_eq!(source_name, "bad.urdf", "{s}");
                assert_eq!((*l, *c), (line, column), "{s}\n{text}");
                assert!(f.contains(field), "{s}");
                assert!(m.contains(message), "{s}");
            }
            other => panic!("{other}"),
        }
        // The shared loader gives the same located error.
        let via_loader = RobotDescription::from_toml_str(&text, "bad.urdf").unwrap_err();
        assert_eq!(via_loader, e);
    }
}

#[test]
fn the_loader_tells_urdf_from_toml() {
    // By content: a `.toml`-named file whose text is URDF is read as URDF ...
    let d = RobotDescription::from_text(PUMA_URDF, "arm.toml").unwrap();
    assert!(matches!(d.nominal, Robot::Chain(_)));
    assert_eq!(d.name.as_deref(), Some("puma600"));
    assert_eq!(d.nominal, d.truth);
    // ... and by name: a `.urdf` file that is not XML gets a located XML error.
    let e = RobotDescription::from_text("kind = \"dh\"\n", "arm.urdf").unwrap_err();
    assert!(e.to_string().starts_with("arm.urdf:1:1: robot"), "{e}");
}

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize, usize),
    Insert(usize, u8),
    Replace(usize, u8),
    Duplicate(usize, usize),
}

fn arb_mutation() -> impl Strategy<Value = Mutation> {
    let byte = prop_oneof![
        Just(b'<'),
        Just(b'>'),
        Just(b'"'),
        Just(b'/'),
        Just(b'='),
        Just(b' '),
        Just(b'-'),
        Just(b'n'),
        Just(b'e'),
        any::<u8>(),
    ];
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(a, n)| Mutation::Delete(a, n)),
        (any::<usize>(), byte.clone()).prop_map(|(a, b)| Mutation::Insert(a, b)),
        (any::<usize>(), byte).prop_map(|(a, b)| Mutation::Replace(a, b)),
        (any::<usize>(), 1usize..200).prop_map(|(a, n)| Mutation::Duplicate(a, n)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Random byte edits of a valid URDF never panic: they parse (to finite kinematics) or
    /// give a located error naming the file.
    #[test]
    fn mutated_urdf_never_panics(mutations in prop::collection::vec(arb_mutation(), 1..4)) {
        let mut bytes = UR5_URDF.as_bytes().to_vec();
        for m in mutations {
            let len = bytes.len().max(1);
            match m {
                Mutation::Delete(a, n) => {
                    let a = a % len;
                    let b = (a + n).min(bytes.len());
                    bytes.drain(a.min(b)..b);
                }
                Mutation::Insert(a, b) => bytes.insert(a % (bytes.len() + 1), b),
                Mutation::Replace(a, b) => {
                    if !bytes.is_empty() {
                        let i = a % bytes.len();
                        bytes[i] = b;
                    }
                }
                Mutation::Duplicate(a, n) => {
                    let a = a % len;
                    let b = (a + n).min(bytes.len());
                    let piece = bytes[a.min(b)..b].to_vec();
                    bytes.splice(b..b, piece);
                }
            }
        }
        let text = String::from_utf8_lossy(&bytes);
        match RobotDescription::from_toml_str(&text, "mutated.urdf") {
            Ok(d) => {
                let q = vec![0.1; d.nominal.joint_count()];
                let p = d.nominal.position(&q).unwrap();
                prop_assert!(p.coords.iter().all(|v| v.is_finite()));
            }
            Err(KinematicsError::InvalidRobotFile { source_name, line, column, .. }) => {
                prop_assert_eq!(source_name, "mutated.urdf");
                prop_assert!(line >= 1 && column >= 1);
            }
            Err(other) => prop_assert!(false, "unlocated error: {other}"),
        }
    }
}
