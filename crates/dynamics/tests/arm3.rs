//! The fixed-size dynamics of a three-revolute-joint arm ([`Arm3`]) against the general
//! recursions of [`DynamicChain`] on random states: the PUMA 560 positioning arm (with random
//! wrist angles, so that the lumped link 3 has a full inertia tensor) and a chain with joint
//! offsets, skewed twists and friction.

use nalgebra::{DMatrix, Matrix3, Point3, Vector3};
use proptest::prelude::*;
use ultrapose_dynamics::{
    ANGLE_ADDITION_MAX_RAD, Arm3, DynamicChain, DynamicsError, JointFriction, LinkInertia, puma560,
    puma560_positioning_arm,
};
use ultrapose_kinematics::{DhChain, DhLink, JointLimits};

/// Three revolute joints with offsets and twists that are not multiples of 90 deg, rigid-body
/// inertias off their principal axes, friction on every joint, gravity along `-z`.
fn skewed() -> DynamicChain {
    let links = vec![
        DhLink::revolute(0.0, 0.0, 0.3, 0.2),
        DhLink::revolute(-1.2, 0.1, 0.05, -0.4),
        DhLink::revolute(0.7, 0.35, -0.02, 1.0),
    ];
    let chain = DhChain::new(links, JointLimits::unlimited(3), Point3::origin()).unwrap();
    let body = |i: usize, m: f64, c: [f64; 3], d: [f64; 3], a: f64| {
        let r = *nalgebra::Rotation3::from_euler_angles(a, 0.5 * a, 0.3 * a).matrix();
        LinkInertia::new(
            i,
            m,
            Vector3::from(c),
            r * Matrix3::from_diagonal(&Vector3::from(d)) * r.transpose(),
        )
        .unwrap()
    };
    DynamicChain::new(
        chain,
        vec![
            body(0, 3.0, [0.05, 0.0, 0.1], [0.04, 0.05, 0.03], 0.2),
            body(1, 2.0, [0.2, 0.03, -0.1], [0.02, 0.02, 0.01], 0.7),
            body(2, 1.0, [0.1, 0.0, 0.02], [0.003, 0.01, 0.01], 1.1),
        ],
        vec![
            JointFriction {
                viscous: 1.0,
                coulomb: 2.0,
            },
            JointFriction {
                viscous: 0.5,
                coulomb: 0.0,
            },
            JointFriction {
                viscous: 0.0,
                coulomb: 1.5,
            },
        ],
        Vector3::new(0.0, 0.0, -9.81),
    )
    .unwrap()
}

/// Both implementations agree: the RNEA torques and `M(q)` to 1e-12 of the largest entry
/// (the same operations in another order: rounding of a few ulps of the largest partial
/// term), and forward dynamics by its backward error: the accelerations of `Arm3` put into
/// the general RNEA give back `tau - tau_f` to 1e-12 of the largest torque term (a forward
/// error bound would scale with the condition number of `M`, which says nothing about the
/// implementation).
fn check(
    arm: &DynamicChain,
    q: [f64; 3],
    qd: [f64; 3],
    qdd: [f64; 3],
) -> Result<(), TestCaseError> {
    let fast = Arm3::new(arm).unwrap();
    let mut ws = arm.workspace();
    let mut tau = [0.0; 3];
    arm.rnea(&mut ws, &q, &qd, &qdd, &mut tau).unwrap();
    let got = fast.rnea(&q, &qd, &qdd).unwrap();
    let scale = 1.0 + tau.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for i in 0..3 {
        prop_assert!(
            (got[i] - tau[i]).abs() <= 1e-12 * scale,
            "rnea {i}: {got:?} vs {tau:?}"
        );
    }
    let mut m = DMatrix::zeros(3, 3);
    arm.inertia_matrix(&mut ws, &q, &mut m).unwrap();
    let mf = fast.inertia_matrix(&q).unwrap();
    let scale = m.amax();
    for i in 0..3 {
        for j in 0..3 {
            prop_assert!(
                (mf[(i, j)] - m[(i, j)]).abs() <= 1e-12 * scale,
                "M ({i}, {j}): {mf} vs {m}"
            );
        }
    }
    // Forward dynamics under the torques of `qdd` plus friction.
    let mut f = [0.0; 3];
    arm.friction_torques(&qd, &mut f).unwrap();
    let applied = [tau[0] + f[0], tau[1] + f[1], tau[2] + f[2]];
    let acc = fast.forward_dynamics(&q, &qd, &applied).unwrap();
    let mut back = [0.0; 3];
    arm.rnea(&mut ws, &q, &qd, &acc, &mut back).unwrap();
    let mut general = [0.0; 3];
    arm.forward_dynamics(&mut ws, &q, &qd, &applied, &mut general)
        .unwrap();
    let mut bias = [0.0; 3];
    arm.rnea(&mut ws, &q, &qd, &[0.0; 3], &mut bias).unwrap();
    let scale = 1.0
        + applied
            .iter()
            .chain(&bias)
            .chain(&f)
            .fold(0.0f64, |a, v| a.max(v.abs()));
    for i in 0..3 {
        prop_assert!(
            (back[i] - tau[i]).abs() <= 1e-12 * scale,
            "forward {i}: qdd {acc:?} (general {general:?}) gives {back:?} vs {tau:?}"
        );
    }
    Ok(())
}

fn states() -> impl Strategy<Value = ([f64; 3], [f64; 3], [f64; 3], [f64; 3])> {
    let v = |r: f64| proptest::array::uniform3(-r..r);
    (v(3.5), v(3.0), v(20.0), v(3.0))
}

proptest! {
    #[test]
    fn puma560_positioning_arm_matches_the_general_recursions(
        (q, qd, qdd, wrist) in states()
    ) {
        let arm = puma560_positioning_arm([std::f64::consts::PI, 0.0, 0.0], wrist).unwrap();
        check(&arm, q, qd, qdd)?;
    }

    #[test]
    fn skewed_chain_with_friction_matches_the_general_recursions((q, qd, qdd, _) in states()) {
        check(&skewed(), q, qd, qdd)?;
        // Gravity off joint 1's axis: theta_1 enters, its sine and cosine are computed.
        check(&skewed().with_gravity(Vector3::new(1.0, -2.0, -9.5)).unwrap(), q, qd, qdd)?;
    }
}

/// The dynamics at angles moved by angle addition ([`Arm3::angles_near`]) equal those at
/// `sin_cos` of the same `q` ([`Arm3::angles`]) to rounding: 1e-13 of the largest term (the
/// addition errs by a few ulps of 1 in a sine or cosine). Steps up to twice the addition's
/// range: the larger ones take `sin_cos`.
fn check_near(
    arm: &DynamicChain,
    q: [f64; 3],
    step: [f64; 3],
    qd: [f64; 3],
    qdd: [f64; 3],
) -> Result<(), TestCaseError> {
    let fast = Arm3::new(arm).unwrap();
    let near = fast.angles(&q).unwrap();
    let q2: [f64; 3] = std::array::from_fn(|i| q[i] + step[i]);
    let moved = fast.angles_near(&near, &q2).unwrap();
    prop_assert_eq!(moved.q(), q2);
    let direct = fast.angles(&q2).unwrap();
    let a = fast.rnea_at(&moved, &qd, &qdd).unwrap();
    let b = fast.rnea_at(&direct, &qd, &qdd).unwrap();
    let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..3 {
        prop_assert!(
            (a[i] - b[i]).abs() <= 1e-13 * scale,
            "rnea {i}: {a:?} vs {b:?}"
        );
    }
    let tau = [1.0, -2.0, 0.5];
    let a = fast.forward_dynamics_at(&moved, &qd, &tau).unwrap();
    let b = fast.forward_dynamics_at(&direct, &qd, &tau).unwrap();
    let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..3 {
        prop_assert!(
            (a[i] - b[i]).abs() <= 1e-12 * scale,
            "forward {i}: {a:?} vs {b:?}"
        );
    }
    Ok(())
}

proptest! {
    #[test]
    fn angles_moved_by_angle_addition_give_the_same_dynamics(
        (q, qd, qdd, wrist) in states(),
        step in proptest::array::uniform3(-2.0 * ANGLE_ADDITION_MAX_RAD..2.0 * ANGLE_ADDITION_MAX_RAD),
    ) {
        let arm = puma560_positioning_arm([std::f64::consts::PI, 0.0, 0.0], wrist).unwrap();
        check_near(&arm, q, step, qd, qdd)?;
        check_near(&skewed().with_gravity(Vector3::new(1.0, -2.0, -9.5)).unwrap(), q, step, qd, qdd)?;
    }
}

/// Angles made by another arm (other joint offsets) are not reused: that arm's dynamics take
/// `sin_cos` of their `q`.
#[test]
fn angles_of_another_arm_are_recomputed() {
    let puma = Arm3::new(&puma560_positioning_arm([0.0; 3], [0.0; 3]).unwrap()).unwrap();
    let other = Arm3::new(&skewed()).unwrap();
    let (q, qd, qdd) = ([0.3, -0.7, 1.1], [0.5, -1.0, 2.0], [1.0, 2.0, -3.0]);
    let from_puma = puma.angles(&q).unwrap();
    assert_eq!(
        other.rnea_at(&from_puma, &qd, &qdd).unwrap(),
        other.rnea(&q, &qd, &qdd).unwrap()
    );
    let moved = other.angles_near(&from_puma, &[0.31, -0.69, 1.12]).unwrap();
    assert_eq!(moved, other.angles(&[0.31, -0.69, 1.12]).unwrap());
}

#[test]
fn only_three_revolute_joints_are_accepted() {
    assert!(matches!(
        Arm3::new(&puma560()),
        Err(DynamicsError::InvalidParameter { .. })
    ));
    let fixed = DynamicChain::new(
        DhChain::new(
            vec![
                DhLink::revolute(0.0, 0.0, 0.0, 0.0),
                DhLink::prismatic(0.0, 0.1, 0.0, 0.0),
                DhLink::revolute(0.0, 0.1, 0.0, 0.0),
            ],
            JointLimits::unlimited(3),
            Point3::origin(),
        )
        .unwrap(),
        vec![LinkInertia::massless(); 3],
        vec![JointFriction::default(); 3],
        Vector3::zeros(),
    )
    .unwrap();
    assert!(Arm3::new(&fixed).is_err());
}

#[test]
fn bad_states_are_errors_not_nan() {
    let arm = Arm3::new(&skewed()).unwrap();
    let nan = [f64::NAN, 0.0, 0.0];
    let ok = [0.1, 0.2, 0.3];
    assert!(arm.rnea(&nan, &ok, &ok).is_err());
    assert!(arm.rnea(&ok, &[f64::INFINITY, 0.0, 0.0], &ok).is_err());
    assert!(arm.inertia_matrix(&nan).is_err());
    assert!(arm.forward_dynamics(&ok, &ok, &nan).is_err());
    assert!(arm.forward_dynamics(&nan, &ok, &ok).is_err());
    assert!(arm.forward_dynamics(&ok, &[1e200, 0.0, 0.0], &ok).is_err());
    // A massless last link: M is singular, an error (as for the general chain).
    let base = skewed();
    let mut inertias = base.inertias().to_vec();
    inertias[2] = LinkInertia::massless();
    let massless = DynamicChain::new(
        base.chain().clone(),
        inertias,
        base.friction().to_vec(),
        base.gravity_m_per_s2(),
    )
    .unwrap();
    let e = Arm3::new(&massless)
        .unwrap()
        .forward_dynamics(&ok, &ok, &ok)
        .unwrap_err();
    assert!(
        matches!(e, DynamicsError::SingularInertia { pivot: 2, .. }),
        "{e}"
    );
}
