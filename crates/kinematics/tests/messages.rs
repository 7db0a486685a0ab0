//! Error messages show enough digits to see the violation: a value 1 nm past a bound does not
//! print as the bound itself.

use nalgebra::Point3;
use ultrapose_kinematics::{Configuration, JointLimits, Puma600};

#[test]
fn a_position_just_beyond_full_stretch_shows_the_excess() {
    let arm = Puma600::nominal();
    let g = arm.geometry();
    let full = g.a2_m + g.lower_arm_m();
    // y = d3: the distance in the arm plane is x.
    let p = Point3::new(full + 1e-9, g.d3_m, 0.0);
    let e = arm
        .inverse(&p, Configuration::LEFT_UP)
        .unwrap_err()
        .to_string();
    let bound = format!("{full}");
    assert!(e.contains(&format!(", {bound}] m")), "{e}");
    // The distance is not printed as the bound, and the excess is stated.
    assert!(!e.contains(&format!("distance {bound} m")), "{e}");
    assert!(e.contains("beyond the upper bound by 1 nm"), "{e}");
    // The position in shortest round-trip digits, not rounded to 1 um.
    assert!(e.contains(&format!("({}, 0.149, 0)", full + 1e-9)), "{e}");
}

#[test]
fn a_joint_just_beyond_its_limit_shows_the_excess() {
    let limits = JointLimits::new(vec![-1.0], vec![1.0]).unwrap();
    let e = limits.check(&[1.0 + 1e-9]).unwrap_err().to_string();
    assert!(
        e.contains("joint 1 = 1.000000001 is outside its limits [-1, 1]") && e.contains("by 1e-9"),
        "{e}"
    );
    // Very large values in scientific notation.
    let e = limits.check(&[1e300]).unwrap_err().to_string();
    assert!(e.contains("joint 1 = 1e300 "), "{e}");
}
