//! Field paths in errors and parameter names count array positions from 0, as the setup
//! files' (`microphone[0]`) and the scenario's (`sensor.fault[0]`) do; human phrasing that
//! numbers a joint or link ("joint 1", "link 1") stays 1-based.

use nalgebra::Point3;
use ultrapose_kinematics::calibration::{CalibrationModel, DhCalibrationModel, DhParameter};
use ultrapose_kinematics::{DhChain, DhLink, JointLimits, KinematicsError, Puma600};

fn field(e: KinematicsError) -> String {
    match e {
        KinematicsError::InvalidParameter { field, .. } => field,
        KinematicsError::InvalidRobotFile { field, .. } => field,
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn a_non_finite_first_link_is_links_0() {
    let links = vec![
        DhLink::revolute(f64::NAN, 0.0, 0.0, 0.0),
        DhLink::revolute(0.0, 0.3, 0.0, 0.0),
    ];
    let limits = JointLimits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
    let e = DhChain::new(links, limits, Point3::origin()).unwrap_err();
    assert_eq!(field(e), "links[0]");
}

#[test]
fn inverted_first_limits_are_limits_0() {
    let e = JointLimits::new(vec![1.0, 0.0], vec![0.0, 1.0]).unwrap_err();
    assert_eq!(field(e), "limits[0]");
}

#[test]
fn a_robot_file_link_is_named_from_0() {
    let text = "kind = \"dh\"\n[[links]]\nalpha_prev_deg = 0\na_prev_m = 0\nd_m = 0\n\
                theta_deg = 0\njoint = \"hinge\"\n";
    let e = ultrapose_kinematics::RobotDescription::from_toml_str(text, "arm.toml").unwrap_err();
    assert_eq!(field(e), "links[0].joint");
}

#[test]
fn dh_calibration_parameters_are_named_from_links_0() {
    let model = DhCalibrationModel::all(Puma600::nominal().to_dh_chain());
    let names: Vec<&str> = model.parameters().iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names[0], "links[0].alpha_prev");
    // The description numbers the link as a person does.
    assert!(
        model.parameters()[0].description.ends_with("of link 1"),
        "{}",
        model.parameters()[0].description
    );
    // Selections are by the same 0-based position.
    let chain = Puma600::nominal().to_dh_chain();
    let n = chain.links().len();
    let one = DhCalibrationModel::new(chain.clone(), vec![(0, DhParameter::Theta)]).unwrap();
    assert_eq!(one.parameters()[0].name, "links[0].theta");
    let e = DhCalibrationModel::new(chain, vec![(n, DhParameter::D)]).unwrap_err();
    let shown = e.to_string();
    assert!(
        shown.contains("selected[0].link") && shown.contains(&format!("[0, {}]", n - 1)),
        "{shown}"
    );
}
