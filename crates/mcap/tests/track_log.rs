//! The log of a tracking run with a joints file ([`TrackLog::of_run`]): the arm drawn on
//! `/scene/robot` is the robot's forward kinematics at the joints file's values (a six-joint
//! URDF robot here), and `/plot/channels` carries each reading's innovation and its
//! predicted STD as the tracker computed them (their NIS is the sample's).

use std::io::Cursor;

use nalgebra::Point3;
use serde_json::Value;
use ultrapose_ingest::csv::{write_csv_header, write_csv_record};
use ultrapose_ingest::{Format, ValueKind};
use ultrapose_installation::Installation;
use ultrapose_installation::tracking::{Joints, Measurements, TrackingOptions, TrackingRun};
use ultrapose_kinematics::{Robot, RobotDescription};
use ultrapose_mcap::{Channel, Result, Sink, TrackLog};

const MICS: [[f64; 3]; 4] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.2, -0.5, 0.6],
];
const SPEED_M_S: f64 = 343.0;
const TOF_STD_S: f64 = 1e-7;
const SAMPLES: usize = 150;
/// The sample at which microphone 2's reading is 20 us late (gated).
const OUTLIER_K: usize = 100;

/// Keeps every message as JSON.
#[derive(Default)]
struct Record(Vec<(Channel, u64, Value)>);

impl Sink for Record {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> Result<()> {
        self.0
            .push((channel, time_ns, serde_json::from_slice(data).unwrap()));
        Ok(())
    }
}

fn ur5() -> Robot {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/examples/ur5.urdf");
    let text = std::fs::read_to_string(path).unwrap();
    RobotDescription::from_text(&text, "ur5.urdf")
        .unwrap()
        .nominal
}

fn q(t: f64) -> Vec<f64> {
    vec![
        0.3 + 0.1 * (0.2 * t).sin(),
        -1.2 + 0.05 * t.sin(),
        1.0,
        -0.8 + 0.05 * (0.3 * t).cos(),
        1.2,
        0.3 * (0.5 * t).sin(),
    ]
}

/// Deterministic white noise of unit STD (a fixed LCG and Box-Muller: no seed to set).
fn noise() -> impl FnMut() -> f64 {
    let mut state = 11u64;
    move || {
        let mut u = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// What the tracker reported of one sample.
struct Sample {
    joints: Vec<f64>,
    nis: f64,
    nis_dof: u32,
    gated_mask: u64,
    kinematic_error_m: Option<[f64; 3]>,
    position_m: [f64; 3],
}

struct Run {
    messages: Vec<(Channel, u64, Value)>,
    samples: Vec<Sample>,
}

fn track(robot: &Robot) -> Run {
    let mut mics = format!("sound_speed_m_per_s = {SPEED_M_S}\ntof_std_s = {TOF_STD_S}\n");
    for (i, m) in MICS.iter().enumerate() {
        mics += &format!(
            "[[microphone]]\nname = \"M{}\"\nposition_m = [{}, {}, {}]\n",
            i + 1,
            m[0],
            m[1],
            m[2]
        );
    }
    let mics = ultrapose_ingest::setup::parse_mics(mics.as_bytes(), "mics.toml").unwrap();
    let installation = Installation::new(mics);
    let mut run_csv = Vec::new();
    write_csv_header(
        &mut run_csv,
        ValueKind::TofS,
        &["M1", "M2", "M3", "M4"],
        false,
    )
    .unwrap();
    let mut joints_csv = String::from("time_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n");
    let mut n = noise();
    for k in 0..SAMPLES {
        let t = 0.02 * k as f64;
        let qk = q(t);
        joints_csv += &format!("{t:?}");
        for v in &qk {
            joints_csv += &format!(",{v:?}");
        }
        joints_csv.push('\n');
        let p = robot.position(&qk).unwrap() + nalgebra::Vector3::new(2e-3, 0.0, -1e-3);
        let mut v: Vec<Option<f64>> = MICS
            .iter()
            .map(|m| Some((Point3::from(*m) - p).norm() / SPEED_M_S + TOF_STD_S * n()))
            .collect();
        if k == OUTLIER_K {
            v[1] = v[1].map(|t| t + 20e-6);
        }
        write_csv_record(&mut run_csv, t, "S", &v, None).unwrap();
    }
    let options = TrackingOptions::default();
    let measurements =
        Measurements::from_reader(Cursor::new(run_csv), "run.csv", Format::Csv, &options).unwrap();
    let joints = Joints::from_reader_with_robot(
        Cursor::new(joints_csv.into_bytes()),
        "joints.csv".into(),
        robot.clone(),
    )
    .unwrap();
    let mut run =
        TrackingRun::with_extras(&installation, options, measurements, None, Some(joints)).unwrap();
    let mut log = TrackLog::of_run(Record::default(), &installation, &run);
    let mut samples = Vec::new();
    while let Some(s) = run.next_sample() {
        let s = s.unwrap();
        log.sample(s).unwrap();
        samples.push(Sample {
            joints: s.joints().to_vec(),
            nis: s.output.nis,
            nis_dof: s.output.nis_dof,
            gated_mask: s.output.gated_mask,
            kinematic_error_m: s.kinematic_error_m.map(Into::into),
            position_m: s.output.position_m.coords.into(),
        });
    }
    let messages = log.finish(run.summary()).unwrap().0;
    Run { messages, samples }
}

fn point(v: &Value) -> [f64; 3] {
    ["x", "y", "z"].map(|k| v[k].as_f64().unwrap())
}

#[test]
fn the_arm_of_a_joints_run_is_the_robots_forward_kinematics_at_its_joints() {
    let robot = ur5();
    let Robot::Chain(chain) = &robot else {
        panic!("a URDF robot is a chain")
    };
    let run = track(&robot);
    let arms: Vec<&Value> = run
        .messages
        .iter()
        .filter(|m| m.0 == Channel::Robot)
        .map(|m| &m.2)
        .collect();
    // One arm per sample (joints on every row).
    assert_eq!(arms.len(), run.samples.len());
    assert_eq!(arms.len(), SAMPLES);
    for k in [0, 1, 37, 99, SAMPLES - 1] {
        let qk = &run.samples[k].joints;
        assert_eq!(qk, &q(0.02 * k as f64), "{k}");
        let e = &arms[k]["entities"][0];
        assert_eq!(e["id"], "robot");
        // Drawn in the robot's base frame, the frame of the positions and the installation.
        assert_eq!(ultrapose_mcap::FRAME, "base");
        assert_eq!(e["frame_id"], "base", "{k}");
        let points: Vec<[f64; 3]> = e["lines"][0]["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(point)
            .collect();
        let spheres: Vec<[f64; 3]> = e["spheres"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| point(&s["pose"]["position"]))
            .collect();
        assert_eq!(points, spheres);
        // From the base ...
        assert_eq!(points[0], [0.0; 3]);
        // ... through every frame of the forward kinematics (coincident frames once) ...
        let frames = chain.frames(qk).unwrap();
        for f in &frames {
            let o = f.translation.vector;
            assert!(
                points
                    .iter()
                    .any(|p| (0..3).all(|a| (p[a] - o[a]).abs() < 1e-12)),
                "{k}: frame at {o:?} not drawn"
            );
        }
        // ... in order (each point is a frame, the base or the tool) ...
        let mut at = 0;
        for p in &points[1..points.len() - 1] {
            let i = frames[at..]
                .iter()
                .position(|f| (0..3).all(|a| (p[a] - f.translation.vector[a]).abs() < 1e-12))
                .expect("a frame");
            at += i;
        }
        // ... to the tool point, the nominal position the kinematic error is taken from.
        let tool = robot.position(qk).unwrap();
        assert_eq!(points.last().unwrap(), &<[f64; 3]>::from(tool.coords));
        if let Some(err) = run.samples[k].kinematic_error_m {
            let pos = run.samples[k].position_m;
            for a in 0..3 {
                assert!((pos[a] - err[a] - tool[a]).abs() < 1e-12, "{k}");
            }
        }
        // A six-joint arm has more than base and tool.
        assert!(points.len() >= 6, "{k}: {}", points.len());
    }
}

#[test]
fn the_channels_innovations_are_the_trackers() {
    let run = track(&ur5());
    let rows: Vec<&Value> = run
        .messages
        .iter()
        .filter(|m| m.0 == Channel::PlotChannels)
        .map(|m| &m.2)
        .collect();
    assert_eq!(rows.len(), SAMPLES);
    let mut checked = 0;
    for (k, (row, s)) in rows.iter().zip(&run.samples).enumerate() {
        let (nis, dof, gated) = (s.nis, s.nis_dof, s.gated_mask);
        let status = row["status"].as_array().unwrap();
        let nu = row["innovation_s"].as_array().unwrap();
        let std = row["innovation_std_s"].as_array().unwrap();
        assert_eq!((nu.len(), std.len()), (4, 4), "{k}");
        for i in 0..4 {
            // A value where the reading reached the EKF, both or neither.
            assert_eq!(nu[i].is_null(), std[i].is_null(), "{k} {i}");
            if status[i] == "accepted" && k > 0 {
                assert!(nu[i].is_f64() && std[i].as_f64().unwrap() > 0.0, "{k} {i}");
            }
        }
        if dof > 0 {
            let sum: f64 = (0..4)
                .filter(|&i| status[i] == "accepted")
                .map(|i| (nu[i].as_f64().unwrap() / std[i].as_f64().unwrap()).powi(2))
                .sum();
            assert!((sum - nis).abs() <= 1e-9 * nis, "{k}: {sum} vs {nis}");
            checked += 1;
        }
        if k == OUTLIER_K {
            assert_eq!(gated, 1 << 1);
            assert_eq!(status[1], "gated");
            let (nu, std) = (nu[1].as_f64().unwrap(), std[1].as_f64().unwrap());
            assert!((nu - 20e-6).abs() < 2e-6, "{nu}");
            assert!(nu > 5.0 * std, "{nu} {std}");
        }
    }
    assert!(checked > SAMPLES - 10, "{checked}");
}
