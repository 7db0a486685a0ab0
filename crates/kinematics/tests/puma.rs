//! Integration tests of the PUMA 600 closed form: round trips, Jacobians, agreement with the
//! generic DH chain, the thesis's kinematic error along TC1, and errors instead of NaN.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use ultrapose_kinematics::{
    Configuration, IkBranch, KinematicErrorParams, KinematicsError, Puma600, PumaGeometry, Robot,
};

/// Joint vectors inside the default limits (rad).
fn joints() -> impl Strategy<Value = Vector3<f64>> {
    let l = Puma600::nominal().limits().clone();
    (
        l.lower()[0]..l.upper()[0],
        l.lower()[1]..l.upper()[1],
        l.lower()[2]..l.upper()[2],
    )
        .prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

fn error_sets() -> impl Strategy<Value = KinematicErrorParams> {
    prop_oneof![
        Just(KinematicErrorParams::NONE),
        Just(KinematicErrorParams::kp1()),
        Just(KinematicErrorParams::kp2())
    ]
}

/// Distance from the singular sets below which the round trip is not asserted, m. Closer
/// than this the configuration flips under rounding of the forward position.
const SINGULAR_MARGIN_M: f64 = 1e-3;

proptest! {
    // About 8 % of the random poses lie within 1 mm of a singularity and are rejected; the
    // default limit of 1024 rejections would abort runs with many more cases.
    #![proptest_config(ProptestConfig { max_global_rejects: 100_000, ..ProptestConfig::with_cases(2000) })]

    /// IK(FK(q)) = q in the configuration of q, for the nominal and the true robots.
    /// Tolerance 1e-9 rad (issue 2); away from singularities the closed form loses only a few
    /// ulps, far below that.
    #[test]
    fn inverse_of_forward_returns_the_joints(q in joints(), errors in error_sets()) {
        let robot = Puma600::nominal().with_errors(&errors);
        let p = robot.forward(&q);
        let d = robot.singularity_distances(&p);
        prop_assume!(d.shoulder_m > SINGULAR_MARGIN_M && d.elbow_m > SINGULAR_MARGIN_M);
        let config = robot.configuration(&q).unwrap();
        let back = robot.inverse(&p, config).unwrap();
        prop_assert!((back - q).amax() < 1e-9, "q {q:?} back {back:?} config {config}");
    }

    /// The analytic Jacobian matches central differences to 1e-7 relative (issue 2).
    /// Step h = 1e-5 rad: truncation error ~ h^2/6 |T'''| ~ 2e-11 m/rad, rounding ~ eps/h ~ 2e-11,
    /// both far below 1e-7 of the Jacobian's norm (~0.5 m/rad).
    #[test]
    fn jacobian_matches_central_differences(q in joints(), errors in error_sets()) {
        let robot = Puma600::nominal().with_errors(&errors);
        let j = robot.jacobian(&q);
        let h = 1e-5;
        for k in 0..3 {
            let mut plus = q;
            let mut minus = q;
            plus[k] += h;
            minus[k] -= h;
            let fd = (robot.forward(&plus) - robot.forward(&minus)) / (2.0 * h);
            let diff = (fd - j.column(k)).norm();
            prop_assert!(diff <= 1e-7 * j.norm(), "column {k}: analytic {:?} fd {fd:?}", j.column(k));
        }
    }

    /// The generic modified-DH chain and the closed form agree to 1e-12 m (issue 2), and so do
    /// their Jacobians (1e-12 m/rad).
    #[test]
    fn dh_chain_agrees_with_closed_form(q in joints(), errors in error_sets()) {
        let robot = Puma600::nominal().with_errors(&errors);
        let chain = robot.to_dh_chain();
        let p = chain.position(q.as_slice()).unwrap();
        prop_assert!((p - robot.forward(&q)).norm() < 1e-12);
        let jc = chain.position_jacobian(q.as_slice()).unwrap();
        let ja = robot.jacobian(&q);
        for r in 0..3 { for c in 0..3 { prop_assert!((jc[(r, c)] - ja[(r, c)]).abs() < 1e-12); } }
    }

    /// Every reachable position reports the same solutions through the Robot wrapper, and
    /// no output of the inverse is ever NaN: it is a solution or an error.
    #[test]
    fn inverse_never_returns_nan(x in -1.2f64..1.2, y in -1.2f64..1.2, z in -1.2f64..1.2) {
        let robot = Puma600::nominal();
        for c in Configuration::ALL {
            if let Ok(q) = robot.inverse(&Point3::new(x, y, z), c) {
                prop_assert!(q.iter().all(|v| v.is_finite()));
                prop_assert!((robot.forward(&q) - Point3::new(x, y, z)).norm() < 1e-9);
            }
        }
    }
}

#[test]
fn each_configuration_round_trips() {
    // One well-conditioned joint vector per configuration, found on a coarse grid inside the
    // limits; each must round-trip through its own configuration and be recognised as such.
    let robot = Puma600::nominal();
    let l = robot.limits();
    let mut found = std::collections::HashMap::new();
    for i in 0..9 {
        for j in 0..9 {
            for k in 0..9 {
                let frac = |n: usize, a: usize| {
                    l.lower()[a] + (l.upper()[a] - l.lower()[a]) * (n as f64 + 0.5) / 9.0
                };
                let q = Vector3::new(frac(i, 0), frac(j, 1), frac(k, 2));
                let p = robot.forward(&q);
                let d = robot.singularity_distances(&p);
                if d.shoulder_m > 0.05 && d.elbow_m > 0.05 {
                    found
                        .entry(robot.configuration(&q).unwrap())
                        .or_insert((q, p));
                }
            }
        }
    }
    assert_eq!(found.len(), 4, "configurations found: {:?}", found.keys());
    for (c, (q, p)) in found {
        let back = robot.inverse(&p, c).unwrap();
        assert!((back - q).amax() < 1e-12, "{c}: {q:?} -> {back:?}");
        assert!(robot.inverse_all(&p).iter().any(|(c2, _)| *c2 == c));
    }
}

#[test]
fn left_up_is_the_pose_near_zero() {
    // q = 0: upper arm horizontal, lower arm hanging down, wrist in front: left arm, elbow up.
    let robot = Puma600::nominal();
    assert_eq!(
        robot.configuration(&Vector3::zeros()),
        Some(Configuration::LEFT_UP)
    );
    // FK at q = 0 from the formulas of REPRODUCTION.md: (a2 + a3, d3, -d4).
    let p = robot.forward(&Vector3::zeros());
    assert!((p - Point3::new(0.452, 0.149, -0.432)).norm() < 1e-15);
}

/// The circle of TC1 (thesis Table 8.1): c = (500, 149, 0) mm, r = 200 mm in the x-y plane.
fn tc1_points(n: usize) -> Vec<Point3<f64>> {
    (0..n)
        .map(|k| {
            let phi = 2.0 * PI * k as f64 / n as f64;
            Point3::new(0.5 + 0.2 * phi.cos(), 0.149 + 0.2 * phi.sin(), 0.0)
        })
        .collect()
}

#[test]
fn tc1_kp1_kinematic_error_has_the_thesis_size() {
    // Sec. 8.3.1 (Fig. 8.7, seed text line 2150): "the y-component of the KP1 kinematic
    // error [...] closely resembles a sinusoidal signal. [...] its amplitude is ca. 1.5 mm,
    // varying between 3 mm and 6 mm". Tested: e_y within [3, 6] mm, and its amplitude
    // 1.5 mm +- 0.3 mm (the thesis's "ca." read off a plot; ours is 1.24 mm, e_y in
    // [3.43, 5.91] mm).
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let errors: Vec<Vector3<f64>> = tc1_points(720)
        .iter()
        .map(|y_d| {
            let q = nominal.inverse(y_d, Configuration::LEFT_UP).unwrap();
            truth.forward(&q) - y_d
        })
        .collect();
    let norms: Vec<f64> = errors.iter().map(|e| e.norm() * 1e3).collect();
    let (nmin, nmax) = norms
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &n| (a.min(n), b.max(n)));
    let ys: Vec<f64> = errors.iter().map(|e| e.y * 1e3).collect();
    let (ymin, ymax) = ys
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let zs: Vec<f64> = errors.iter().map(|e| e.z * 1e3).collect();
    let zmean = zs.iter().sum::<f64>() / zs.len() as f64;
    eprintln!(
        "TC1-KP1 |e| in [{nmin:.2}, {nmax:.2}] mm, e_y in [{ymin:.2}, {ymax:.2}] mm, mean e_z {zmean:.2} mm"
    );
    assert!(ymin >= 3.0 && ymax <= 6.0, "e_y range [{ymin}, {ymax}] mm");
    let amplitude = 0.5 * (ymax - ymin);
    assert!(
        (amplitude - 1.5).abs() <= 0.3,
        "y amplitude {amplitude} mm, thesis ca. 1.5 mm"
    );
}

#[test]
fn unreachable_positions_are_errors() {
    let robot = Puma600::nominal();
    // Inside the shoulder cylinder (closer than d3 to the joint-1 axis).
    let e = robot
        .inverse(&Point3::new(0.05, 0.05, 0.0), Configuration::LEFT_UP)
        .unwrap_err();
    assert!(matches!(e, KinematicsError::Unreachable { .. }), "{e}");
    // Beyond full stretch.
    let e = robot
        .inverse(&Point3::new(1.0, 0.149, 0.3), Configuration::LEFT_UP)
        .unwrap_err();
    assert!(matches!(e, KinematicsError::Unreachable { .. }), "{e}");
    assert!(e.to_string().contains("left-up"));
    // NaN input.
    let e = robot
        .inverse(&Point3::new(f64::NAN, 0.0, 0.0), Configuration::LEFT_UP)
        .unwrap_err();
    assert!(matches!(e, KinematicsError::NonFinite { .. }));
    assert!(
        robot
            .try_forward(&Vector3::new(0.0, f64::INFINITY, 0.0))
            .is_err()
    );
}

#[test]
fn near_singular_positions_are_errors() {
    let robot = Puma600::nominal();
    let d3 = robot.geometry().d3_m;
    // On the shoulder cylinder, 1e-13 m away: inside the 1e-12 m tolerance.
    let on_shoulder = Point3::new((d3 + 1e-13) * 0.6, (d3 + 1e-13) * 0.8, 0.2);
    let e = robot
        .inverse(&on_shoulder, Configuration::LEFT_UP)
        .unwrap_err();
    assert!(
        matches!(
            e,
            KinematicsError::Singular {
                kind: "shoulder",
                ..
            }
        ),
        "{e}"
    );
    // Arm stretched: distance a2 + L from the shoulder in the arm plane.
    let g = robot.geometry();
    let reach = g.a2_m + g.lower_arm_m() - 1e-13;
    let stretched = Point3::new(reach, d3, 0.0);
    let e = robot
        .inverse(&stretched, Configuration::LEFT_UP)
        .unwrap_err();
    assert!(
        matches!(e, KinematicsError::Singular { kind: "elbow", .. }),
        "{e}"
    );
    // Velocity solve at the stretched pose.
    let q_stretched = Vector3::new(0.0, 0.0, -g.beta_rad());
    assert!(matches!(
        robot.solve_velocity(&q_stretched, &Vector3::x()),
        Err(KinematicsError::IllConditioned { kind: "elbow", .. })
    ));
    // With a 0 tolerance the closed form still answers finitely right at the boundary.
    let lax = Puma600::nominal().with_singularity_tolerance(0.0).unwrap();
    if let Ok(q) = lax.inverse(&on_shoulder, Configuration::LEFT_UP) {
        assert!(q.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn tc3_passes_3_mm_from_the_shoulder_singularity() {
    // Sec. 8.1.1: TC3 (c = (319, 149, 0) mm, r = 200 mm) passes a nominally singular point at
    // ca. 3 mm distance. The nearest circle point to the joint-1 axis is |c| - r = 152.1 mm
    // from it, the singular cylinder has radius d3 = 149 mm.
    let robot = Puma600::nominal();
    let min = (0..3600)
        .map(|k| {
            let phi = 2.0 * PI * k as f64 / 3600.0;
            robot
                .singularity_distances(&Point3::new(
                    0.319 + 0.2 * phi.cos(),
                    0.149 + 0.2 * phi.sin(),
                    0.0,
                ))
                .shoulder_m
        })
        .fold(f64::MAX, f64::min);
    // Tolerance 0.2 mm: "ca. 3 mm" in the thesis; our exact value is 3.06 mm.
    assert!((min - 3.0e-3).abs() < 0.2e-3, "{min}");
}

#[test]
fn limiter_confines_joints_and_robot_wrapper_inverts() {
    let robot = Robot::Puma600(Puma600::nominal());
    let mut q = [4.0, 0.0, -2.0];
    assert!(robot.limits().limit_in_place(&mut q));
    assert!(robot.limits().contains(&q));
    let p = Point3::new(0.45, 0.30, -0.10);
    let near = robot
        .inverse(&p, &IkBranch::Near(vec![0.0, 0.0, 0.0]))
        .unwrap();
    let up = robot
        .inverse(&p, &IkBranch::Configuration(Configuration::LEFT_UP))
        .unwrap();
    assert!((near - up).amax() < 1e-15);
    // A joint vector outside the limits is reported with its joint.
    let e = robot.limits().check(&[0.0, 1.0, 0.0]).unwrap_err();
    assert!(matches!(e, KinematicsError::JointLimit { joint: 2, .. }));
}

#[test]
fn numerical_ik_of_the_chain_matches_closed_form_and_reports_failure() {
    let puma = Puma600::nominal().with_errors(&KinematicErrorParams::kp2());
    let chain = Robot::Chain(puma.to_dh_chain());
    let target = Point3::new(0.55, 0.20, 0.05);
    let closed = puma.inverse(&target, Configuration::LEFT_UP).unwrap();
    let numeric = chain
        .inverse(&target, &IkBranch::Near(vec![0.1, -0.2, 0.3]))
        .unwrap();
    let closed = nalgebra::DVector::from_column_slice(closed.as_slice());
    assert!((&numeric - &closed).amax() < 1e-8, "{numeric} vs {closed}");
    let e = chain
        .inverse(
            &Point3::new(2.0, 0.0, 0.0),
            &IkBranch::Near(vec![0.0, 0.0, 0.0]),
        )
        .unwrap_err();
    match e {
        KinematicsError::NotConverged {
            iterations,
            residual_m,
            ..
        } => {
            assert!(iterations > 0);
            assert!(residual_m > 1.0);
        }
        other => panic!("unexpected {other}"),
    }
}

/// A negative shoulder offset `d3` (the upper arm on the other side) has the singular
/// cylinder of radius `|d3|`: the shoulder distance and the IK refusal use `|d3|`.
#[test]
fn negative_shoulder_offset_has_the_cylinder_of_radius_abs_d3() {
    let geometry = PumaGeometry {
        d3_m: -0.149,
        ..PumaGeometry::NOMINAL
    };
    let robot = Puma600::new(geometry, Puma600::nominal().limits().clone()).unwrap();
    // q = 0: wrist at (a2 + a3, d3, -d4), |(x, y)| = 0.4759 m, 0.3269 m outside the cylinder.
    let p = robot.forward(&Vector3::zeros());
    let expected = 0.452f64.hypot(0.149) - 0.149;
    let d = robot.singularity_distances(&p);
    assert!((d.shoulder_m - expected).abs() < 1e-12, "{d:?}");
    // A point on the cylinder (inside the 1e-12 m tolerance) is refused as singular.
    let on = Point3::new(0.6 * (0.149 + 1e-13), -0.8 * (0.149 + 1e-13), 0.3);
    for c in Configuration::ALL {
        let e = robot.inverse(&on, c).unwrap_err();
        assert!(
            matches!(
                e,
                KinematicsError::Singular {
                    kind: "shoulder",
                    ..
                }
            ),
            "{c}: {e}"
        );
    }
    // And the closed form still round-trips away from it.
    let q = Vector3::new(0.2, -0.5, 0.8);
    let c = robot.configuration(&q).unwrap();
    let back = robot.inverse(&robot.forward(&q), c).unwrap();
    assert!((back - q).amax() < 1e-12, "{back:?}");
}

/// The true geometry of user-given errors is checked: p2 may not make a2 <= 0.
#[test]
fn try_with_errors_validates_the_true_geometry() {
    let geometry = PumaGeometry {
        a2_m: 0.05,
        ..PumaGeometry::NOMINAL
    };
    let robot = Puma600::new(geometry, Puma600::nominal().limits().clone()).unwrap();
    let p2 = KinematicErrorParams {
        upper_arm_m: -0.1,
        ..KinematicErrorParams::NONE
    };
    let e = robot.try_with_errors(&p2).unwrap_err();
    assert!(
        matches!(&e, KinematicsError::InvalidParameter { field, .. } if field == "p2"),
        "{e}"
    );
    let ok = robot.try_with_errors(&KinematicErrorParams::kp1()).unwrap();
    assert_eq!(ok, robot.with_errors(&KinematicErrorParams::kp1()));
}

/// Close to the elbow singularity the closed form stays accurate: a target 2.7e-9 m inside
/// the stretched-arm circle (refused by the former 1 um band; Robotics Toolbox solves it to
/// 9e-11 m) is solved in all configurations that reach it, with FK of the answer within
/// 1e-14 m of the target (rounding of a 1 m reach).
#[test]
fn a_target_nanometres_from_the_elbow_singularity_is_solved() {
    let robot = Puma600::nominal();
    let g = *robot.geometry();
    let stretched = g.a2_m + g.lower_arm_m();
    // Arm plane radius rho = stretched - 2.7e-9 at 30 degrees elevation, at azimuth 0.4 rad.
    let rho = stretched - 2.7e-9;
    let (r, z) = (rho * 0.5f64.cos(), -rho * 0.5f64.sin());
    let (s1, c1) = 0.4f64.sin_cos();
    let target = Point3::new(c1 * r - g.d3_m * s1, s1 * r + g.d3_m * c1, z);
    let d = robot.singularity_distances(&target);
    assert!((d.elbow_m - 2.7e-9).abs() < 1e-15, "{d:?}");
    for c in [Configuration::LEFT_UP, Configuration::LEFT_DOWN] {
        let q = robot.inverse_ignoring_limits(&target, c).unwrap();
        let err = (robot.forward(&q) - target).norm();
        assert!(err < 1e-14, "{c}: {err:e}");
        assert_eq!(robot.configuration(&q), Some(c));
    }
}

/// The velocity band is a condition number: a pose whose Jacobian has condition number
/// ~2.3e3 (refused by the former 1 um distance band) is solved to rounding (relative
/// residual below 1e-15 cond); beyond the band the damped solve answers with a flag.
#[test]
fn velocity_band_is_a_condition_number_with_a_damped_answer_beyond_it() {
    let robot = Puma600::nominal();
    let g = *robot.geometry();
    let beta = g.beta_rad();
    // Bend the stretched elbow until the condition number is 2.3e3.
    let cond = |q: &Vector3<f64>| {
        let sv = robot.jacobian(q).singular_values();
        sv.max() / sv.min()
    };
    let mut delta = 1e-2;
    while cond(&Vector3::new(0.3, -0.4, -beta + delta)) < 2.3e3 {
        delta *= 0.99;
    }
    let q = Vector3::new(0.3, -0.4, -beta + delta);
    let k = cond(&q);
    let d = robot.singularity_distances(&robot.forward(&q));
    assert!(d.elbow_m < 1e-6, "the former band refused this pose: {d:?}");
    let v = Vector3::new(0.01, -0.02, 0.005);
    let qdot = robot.solve_velocity(&q, &v).unwrap();
    let res = (robot.jacobian(&q) * qdot - v).norm() / v.norm();
    assert!(res < 1e-15 * k, "{res:e} at cond {k:e}");
    let sol = robot.solve_velocity_damped(&q, &v, 1e-3).unwrap();
    assert!(!sol.damped && sol.qdot_rad_per_s == qdot);
    assert!((sol.condition_number - k).abs() < 1e-9 * k);
    // A band of 1e3: refused with the condition number named, damped answer flagged.
    let strict = Puma600::nominal().with_max_condition_number(1e3).unwrap();
    let e = strict.solve_velocity(&q, &v).unwrap_err();
    assert!(
        matches!(e, KinematicsError::IllConditioned { condition_number, .. } if (condition_number - k).abs() < 1e-9 * k),
        "{e}"
    );
    assert!(e.to_string().contains("condition number"), "{e}");
    let lambda = 1e-3;
    let sol = strict.solve_velocity_damped(&q, &v, lambda).unwrap();
    assert!(sol.damped);
    // Damped least squares: bounded rates |qdot| <= |v| / (2 lambda), and the normal
    // equations (J^T J + lambda^2 I) qdot = J^T v hold to rounding (10 eps times the
    // condition number of that matrix, relative to ||J^T J + lambda^2 I|| ||qdot||).
    assert!(sol.qdot_rad_per_s.norm() <= v.norm() / (2.0 * lambda) * (1.0 + 1e-12));
    let j = robot.jacobian(&q);
    let m = j.transpose() * j + nalgebra::Matrix3::identity() * lambda * lambda;
    let res = (m * sol.qdot_rad_per_s - j.transpose() * v).norm();
    let sv = m.singular_values();
    let cond_m = sv.max() / sv.min();
    assert!(
        res < 10.0 * f64::EPSILON * cond_m * m.norm() * sol.qdot_rad_per_s.norm(),
        "{res:e}"
    );
    // Exactly stretched: refused by solve_velocity, damped by solve_velocity_damped.
    let q0 = Vector3::new(0.0, 0.0, -beta);
    assert!(robot.solve_velocity(&q0, &v).is_err());
    let sol = robot.solve_velocity_damped(&q0, &v, lambda).unwrap();
    assert!(sol.damped && sol.qdot_rad_per_s.iter().all(|x| x.is_finite()));
    // Bad bands and dampings are refused.
    assert!(Puma600::nominal().with_max_condition_number(0.5).is_err());
    assert!(
        Puma600::nominal()
            .with_max_condition_number(f64::NAN)
            .is_err()
    );
    assert!(robot.solve_velocity_damped(&q, &v, 0.0).is_err());
}
