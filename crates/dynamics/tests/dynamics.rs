//! Properties of the dynamics: `M(q)` symmetric positive definite, CRBA equal to the RNEA with
//! unit accelerations, the RNEA split into `M qdd + c + g`, forward dynamics inverting inverse
//! dynamics, gravity torques as the gradient of the potential energy, and energy conservation
//! of the free frictionless arm; on the PUMA 560 and on a chain with a prismatic joint and a
//! fixed link.

use nalgebra::{DMatrix, DVector, Matrix3, Point3, Vector3};
use proptest::prelude::*;
use ultrapose_dynamics::{
    DynamicChain, DynamicsError, JointFriction, LinkInertia, puma560, puma560_friction,
};
use ultrapose_kinematics::{DhChain, DhLink, JointLimits};

/// A revolute, a prismatic, a fixed and a revolute link, each with a rigid-body inertia
/// (tensors rotated off their principal axes), gravity along `-z`.
fn mixed() -> DynamicChain {
    let links = vec![
        DhLink::revolute(0.0, 0.0, 0.3, 0.0),
        DhLink::prismatic(-std::f64::consts::FRAC_PI_2, 0.1, 0.2, 0.3),
        DhLink::fixed(0.0, 0.05, 0.02, 0.4),
        DhLink::revolute(std::f64::consts::FRAC_PI_2, 0.2, 0.1, -0.2),
    ];
    let chain = DhChain::new(links, JointLimits::unlimited(3), Point3::origin()).unwrap();
    let rot = |a: f64, b: f64| *(nalgebra::Rotation3::from_euler_angles(a, b, 0.3 * a)).matrix();
    let body = |i: usize, m: f64, c: [f64; 3], d: [f64; 3], a: f64| {
        let r = rot(a, 0.5 * a);
        LinkInertia::new(
            i,
            m,
            Vector3::from(c),
            r * Matrix3::from_diagonal(&Vector3::from(d)) * r.transpose(),
        )
        .unwrap()
    };
    let inertias = vec![
        body(0, 3.0, [0.05, 0.0, 0.1], [0.04, 0.05, 0.03], 0.2),
        body(1, 2.0, [0.0, 0.03, -0.1], [0.02, 0.02, 0.01], 0.7),
        body(2, 0.5, [0.02, 0.01, 0.0], [0.002, 0.003, 0.004], -0.4),
        body(3, 1.0, [0.1, 0.0, 0.02], [0.003, 0.01, 0.01], 1.1),
    ];
    DynamicChain::new(
        chain,
        inertias,
        vec![JointFriction::default(); 3],
        Vector3::new(0.0, 0.0, -9.81),
    )
    .unwrap()
}

fn inertia(arm: &DynamicChain, q: &[f64]) -> DMatrix<f64> {
    let n = arm.joint_count();
    let mut m = DMatrix::zeros(n, n);
    arm.inertia_matrix(&mut arm.workspace(), q, &mut m).unwrap();
    m
}

/// The columns of `M` by the RNEA: `tau(q, 0, e_j)` without gravity.
fn inertia_by_rnea(arm: &DynamicChain, q: &[f64]) -> DMatrix<f64> {
    let free = arm.with_gravity(Vector3::zeros()).unwrap();
    let n = arm.joint_count();
    let mut ws = free.workspace();
    let mut m = DMatrix::zeros(n, n);
    let mut tau = vec![0.0; n];
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        free.rnea(&mut ws, q, &vec![0.0; n], &e, &mut tau).unwrap();
        m.set_column(j, &DVector::from_column_slice(&tau));
    }
    m
}

/// Potential energy `-sum m_i gravity . p_ci` (J), the centres of mass placed by the
/// kinematics crate's frames.
fn potential(arm: &DynamicChain, q: &[f64]) -> f64 {
    let frames = arm.chain().frames(q).unwrap();
    frames
        .iter()
        .zip(arm.inertias())
        .map(|(f, l)| {
            -l.mass_kg()
                * arm
                    .gravity_m_per_s2()
                    .dot(&(f * Point3::from(l.com_m())).coords)
        })
        .sum()
}

fn kinetic(arm: &DynamicChain, q: &[f64], qd: &[f64]) -> f64 {
    let v = DVector::from_column_slice(qd);
    0.5 * (v.transpose() * inertia(arm, q) * &v)[(0, 0)]
}

fn states(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    (
        proptest::collection::vec(-3.0..3.0f64, n),
        proptest::collection::vec(-2.0..2.0f64, n),
        proptest::collection::vec(-5.0..5.0f64, n),
    )
}

fn check_inertia_properties(arm: &DynamicChain, q: &[f64]) -> Result<(), TestCaseError> {
    let m = inertia(arm, q);
    let scale = m.amax();
    prop_assert!(
        (&m - m.transpose()).amax() <= 1e-15 * scale,
        "asymmetric M {m}"
    );
    let eig = m.clone().symmetric_eigen().eigenvalues;
    prop_assert!(
        eig.min() > 0.0,
        "M not positive definite: eigenvalues {eig}"
    );
    prop_assert!(m.clone().cholesky().is_some());
    let by_rnea = inertia_by_rnea(arm, q);
    let rel = (&m - &by_rnea).norm() / m.norm();
    prop_assert!(rel <= 1e-12, "CRBA vs RNEA columns: relative {rel:e}");
    Ok(())
}

/// `tau = M qdd + c + g`, and forward dynamics returns `qdd` from `tau` (friction included
/// on both sides).
fn check_split_and_inverse(
    arm: &DynamicChain,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> Result<(), TestCaseError> {
    let n = arm.joint_count();
    let mut ws = arm.workspace();
    let (mut tau, mut g, mut c, mut f, mut back) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    arm.rnea(&mut ws, q, qd, qdd, &mut tau).unwrap();
    arm.gravity_torques(&mut ws, q, &mut g).unwrap();
    arm.coriolis_torques(&mut ws, q, qd, &mut c).unwrap();
    let split = inertia(arm, q) * DVector::from_column_slice(qdd)
        + DVector::from_vec(c)
        + DVector::from_vec(g);
    let tau_v = DVector::from_column_slice(&tau);
    let rel = (&split - &tau_v).norm() / tau_v.norm();
    prop_assert!(rel <= 1e-12, "M qdd + c + g vs RNEA: relative {rel:e}");
    arm.inverse_dynamics(&mut ws, q, qd, qdd, &mut tau).unwrap();
    arm.friction_torques(qd, &mut f).unwrap();
    arm.forward_dynamics(&mut ws, q, qd, &tau, &mut back)
        .unwrap();
    let err = DVector::from_vec(back) - DVector::from_column_slice(qdd);
    // qdd = M^-1 (...): the error is about cond(M) eps |qdd|; cond(M) of the PUMA 560 reaches
    // about 1e5 (joint 6's 4e-5 kg m^2 against joint 1's 3 kg m^2).
    prop_assert!(
        err.norm() <= 1e-9 * (1.0 + DVector::from_column_slice(qdd).norm()),
        "forward dynamics off by {err}"
    );
    Ok(())
}

proptest! {
    #[test]
    fn puma560_inertia_is_spd_and_equals_rnea_columns((q, _, _) in states(6)) {
        check_inertia_properties(&puma560(), &q)?;
    }

    #[test]
    fn mixed_chain_inertia_is_spd_and_equals_rnea_columns((q, _, _) in states(3)) {
        check_inertia_properties(&mixed(), &q)?;
    }

    #[test]
    fn puma560_rnea_splits_and_forward_dynamics_inverts_it((q, qd, qdd) in states(6)) {
        let base = puma560();
        let arm = DynamicChain::new(base.chain().clone(), base.inertias().to_vec(), puma560_friction(), base.gravity_m_per_s2()).unwrap();
        check_split_and_inverse(&arm, &q, &qd, &qdd)?;
    }

    #[test]
    fn mixed_rnea_splits_and_forward_dynamics_inverts_it((q, qd, qdd) in states(3)) {
        check_split_and_inverse(&mixed(), &q, &qd, &qdd)?;
    }

    /// g(q) = dV/dq: central differences with step 1e-5 have a truncation error of about
    /// h^2 / 6 |V'''| ~ 1e-10 |V| and a rounding error of about eps |V| / h ~ 1e-11 |V|.
    #[test]
    fn gravity_torques_are_the_gradient_of_the_potential((q, _, _) in states(3)) {
        for arm in [mixed(), puma560()] {
            let n = arm.joint_count();
            let q: Vec<f64> = (0..n).map(|i| q[i % 3] * (1.0 + 0.1 * i as f64)).collect();
            let mut g = vec![0.0; n];
            arm.gravity_torques(&mut arm.workspace(), &q, &mut g).unwrap();
            let h = 1e-5;
            let scale = 1.0 + arm.inertias().iter().map(|l| l.mass_kg()).sum::<f64>() * 9.81;
            for j in 0..n {
                let (mut a, mut b) = (q.clone(), q.clone());
                a[j] += h;
                b[j] -= h;
                let fd = (potential(&arm, &a) - potential(&arm, &b)) / (2.0 * h);
                prop_assert!((fd - g[j]).abs() <= 1e-8 * scale, "joint {j}: dV/dq {fd} vs g {}", g[j]);
            }
        }
    }
}

/// RK4 of the free, frictionless arm (gravity on, no torque) over `duration_s` with step
/// `h_s`; returns the largest `|E(t) - E(0)|` over the largest kinetic energy reached.
fn energy_drift(arm: &DynamicChain, q0: &[f64], qd0: &[f64], duration_s: f64, h_s: f64) -> f64 {
    let n = arm.joint_count();
    let mut ws = arm.workspace();
    let tau = vec![0.0; n];
    let mut accel = |q: &[f64], qd: &[f64]| {
        let mut a = vec![0.0; n];
        arm.forward_dynamics(&mut ws, q, qd, &tau, &mut a).unwrap();
        a
    };
    let energy = |q: &[f64], qd: &[f64]| kinetic(arm, q, qd) + potential(arm, q);
    let (mut q, mut qd) = (q0.to_vec(), qd0.to_vec());
    let e0 = energy(&q, &qd);
    let (mut drift, mut t_max) = (0.0f64, kinetic(arm, &q, &qd));
    let steps = (duration_s / h_s).round() as usize;
    let axpy = |x: &[f64], k: &[f64], s: f64| -> Vec<f64> {
        x.iter().zip(k).map(|(a, b)| a + s * b).collect()
    };
    for _ in 0..steps {
        let k1q = qd.clone();
        let k1v = accel(&q, &qd);
        let (q2, v2) = (axpy(&q, &k1q, h_s / 2.0), axpy(&qd, &k1v, h_s / 2.0));
        let k2q = v2.clone();
        let k2v = accel(&q2, &v2);
        let (q3, v3) = (axpy(&q, &k2q, h_s / 2.0), axpy(&qd, &k2v, h_s / 2.0));
        let k3q = v3.clone();
        let k3v = accel(&q3, &v3);
        let (q4, v4) = (axpy(&q, &k3q, h_s), axpy(&qd, &k3v, h_s));
        let k4q = v4.clone();
        let k4v = accel(&q4, &v4);
        for i in 0..n {
            q[i] += h_s / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
            qd[i] += h_s / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        drift = drift.max((energy(&q, &qd) - e0).abs());
        t_max = t_max.max(kinetic(arm, &q, &qd));
    }
    drift / t_max
}

/// Energy conservation over 10 s, RK4 at the step given; halving the step divides the drift
/// by about 2^4 = 16 (RK4 is fourth order), which shows the drift is the integrator's, not
/// the model's (a wrong Coriolis term gives a drift that does not shrink with the step).
fn check_energy(arm: &DynamicChain, q0: &[f64], qd0: &[f64], h_s: f64) {
    let coarse = energy_drift(arm, q0, qd0, 10.0, h_s);
    let fine = energy_drift(arm, q0, qd0, 10.0, h_s / 2.0);
    println!(
        "energy drift over 10 s: h = {h_s:e} s: {coarse:.3e}, h/2: {fine:.3e}, ratio {:.1}",
        coarse / fine
    );
    assert!(
        coarse <= 1e-6,
        "relative energy drift {coarse:e} at h = {h_s} s"
    );
    let ratio = coarse / fine;
    assert!(
        (8.0..=40.0).contains(&ratio),
        "step halving divides the drift by {ratio:.2}, not about 16"
    );
}

#[test]
fn puma560_free_arm_conserves_energy() {
    check_energy(
        &puma560(),
        &[0.3, -0.5, 0.8, 0.2, -0.4, 0.9],
        &[0.5, -0.3, 0.8, 1.1, -0.7, 0.4],
        1e-3,
    );
}

#[test]
fn mixed_chain_free_arm_conserves_energy() {
    check_energy(&mixed(), &[0.3, -0.1, 0.8], &[0.5, 0.3, -0.8], 1e-3);
}

#[test]
fn bad_arguments_are_errors_not_panics() {
    let arm = puma560();
    let mut ws = arm.workspace();
    let mut tau = [0.0; 6];
    let e = arm
        .rnea(&mut ws, &[0.0; 5], &[0.0; 6], &[0.0; 6], &mut tau)
        .unwrap_err();
    assert_eq!(
        e,
        DynamicsError::LengthMismatch {
            what: "q",
            found: 5,
            expected: 6
        }
    );
    let mut q = [0.0; 6];
    q[2] = f64::NAN;
    let e = arm.gravity_torques(&mut ws, &q, &mut tau).unwrap_err();
    assert_eq!(e.to_string(), "q[2] = NaN is not finite");
    let mut other = mixed().workspace();
    assert!(
        arm.rnea(&mut other, &[0.0; 6], &[0.0; 6], &[0.0; 6], &mut tau)
            .is_err()
    );
    let mut small = DMatrix::zeros(5, 6);
    assert!(arm.inertia_matrix(&mut ws, &[0.0; 6], &mut small).is_err());
    let e = DynamicChain::new(
        arm.chain().clone(),
        arm.inertias().to_vec(),
        vec![
            JointFriction {
                viscous: -1.0,
                coulomb: 0.0
            };
            6
        ],
        arm.gravity_m_per_s2(),
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "friction[0].viscous: = -1 must be finite and >= 0"
    );
    assert!(
        DynamicChain::new(
            arm.chain().clone(),
            arm.inertias()[..5].to_vec(),
            vec![JointFriction::default(); 6],
            arm.gravity_m_per_s2()
        )
        .is_err()
    );
}

/// Finite but huge rates overflow the centrifugal terms: an error, never an infinity or NaN
/// in the output.
#[test]
fn overflowing_inputs_are_errors_not_nan() {
    let arm = puma560();
    let mut ws = arm.workspace();
    let (mut tau, mut qdd) = ([0.0; 6], [0.0; 6]);
    let qd = [1e200; 6];
    let e = arm
        .rnea(&mut ws, &[0.1; 6], &qd, &[0.0; 6], &mut tau)
        .unwrap_err();
    assert_eq!(e, DynamicsError::Overflow { what: "tau" });
    assert!(
        arm.coriolis_torques(&mut ws, &[0.1; 6], &qd, &mut tau)
            .is_err()
    );
    let e = arm
        .forward_dynamics(&mut ws, &[0.1; 6], &qd, &[0.0; 6], &mut qdd)
        .unwrap_err();
    assert_eq!(e, DynamicsError::Overflow { what: "tau" });
}

/// A chain whose last link has no mass has a singular `M`: forward dynamics says so instead
/// of returning noise.
#[test]
fn massless_tip_is_a_singular_inertia_error() {
    let chain = DhChain::new(
        vec![
            DhLink::revolute(0.0, 0.0, 0.0, 0.0),
            DhLink::revolute(0.0, 0.5, 0.0, 0.0),
        ],
        JointLimits::unlimited(2),
        Point3::origin(),
    )
    .unwrap();
    let body = LinkInertia::new(
        0,
        1.0,
        Vector3::new(0.1, 0.0, 0.0),
        Matrix3::identity() * 0.01,
    )
    .unwrap();
    let arm = DynamicChain::new(
        chain,
        vec![body, LinkInertia::massless()],
        vec![JointFriction::default(); 2],
        Vector3::zeros(),
    )
    .unwrap();
    let mut qdd = [0.0; 2];
    let e = arm
        .forward_dynamics(
            &mut arm.workspace(),
            &[0.1, 0.2],
            &[0.0; 2],
            &[1.0, 1.0],
            &mut qdd,
        )
        .unwrap_err();
    assert!(
        matches!(e, DynamicsError::SingularInertia { pivot: 1, .. }),
        "{e}"
    );
}

/// Friction enters inverse and forward dynamics with the sign of the rate; Coulomb
/// friction vanishes at rest.
#[test]
fn friction_opposes_the_motion() {
    let f = JointFriction {
        viscous: 2.0,
        coulomb: 0.5,
    };
    assert_eq!(f.torque(1.0), 2.5);
    assert_eq!(f.torque(-1.0), -2.5);
    assert_eq!(f.torque(0.0), 0.0);
    let fr = puma560_friction();
    // Joint 1: B G^2 = 1.48e-3 * 62.6111^2 = 5.80 N m s/rad; |G| (0.395 + 0.435) / 2 = 25.98 N m.
    assert!((fr[0].viscous - 5.8018).abs() < 1e-3, "{:?}", fr[0]);
    assert!((fr[0].coulomb - 25.9836).abs() < 1e-3, "{:?}", fr[0]);
}
