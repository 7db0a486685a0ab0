//! Robot calibration from a recorded run at the library level: rows from a generated
//! recording of the KP1 arm on the example installation (`docs/examples/user-mics.toml`,
//! `user-ref.toml`: white and slowly varying TOF noise, 1 % echoes, microphone M2 blocked
//! during stand-still 3), their diagnostics and warnings, a misaligned joint log, a
//! microphone that disagrees, the plan file, and the fit's assessment. The command line's
//! tests (`crates/cli/tests/calibrate_robot*.rs`) check the same end to end.

#[allow(dead_code)]
#[path = "../examples/rows_from_recording.rs"]
mod example;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use ultrapose_ingest::Format;
use ultrapose_installation::robot_calibration::{
    Assessment, CalibrationError, CalibrationPlan, FitWarning, JointLog, PlanFile, PlanSensor,
    RowStatus, RowsOptions, RowsWarning, assess, parse_plan, rows_from_recording,
};
use ultrapose_installation::{Installation, InstallationError, Measurements, TrackingOptions};
use ultrapose_kinematics::calibration::{
    CalibrationOptions, Observation, PumaCalibrationModel, calibrate,
};
use ultrapose_kinematics::{KinematicErrorParams, Puma600};
use ultrapose_sim::robot_calibration::{AtmosphereHandling, SpreadOptions};
use ultrapose_turbulence::realize::NoiseSet;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/examples")
        .join(name)
}

fn installation() -> Installation {
    Installation::from_files(
        &example("user-mics.toml"),
        Some(&example("user-ref.toml")),
        None,
    )
    .unwrap()
}

/// The example installation with a fifth microphone M5 at (1.2, 1.0, 1.2) m.
fn installation5() -> Installation {
    let text = std::fs::read_to_string(example("user-mics.toml")).unwrap()
        + "\n[[microphone]]\nname = \"M5\"\nposition_m = [1.2, 1.0, 1.2]\n";
    let mics = ultrapose_ingest::setup::parse_mics(text.as_bytes(), "mics5.toml").unwrap();
    let mut inst = installation();
    inst.microphones = mics;
    inst.mics_file = "mics5.toml".into();
    inst
}

/// `n` poses spread about the reference sender as `calibrate-robot plan --mics --reference`
/// spreads them (stand-stills of `dwell_s`, moves of 4 s).
fn plan(inst: &Installation, n: usize, dwell_s: f64) -> CalibrationPlan {
    let reference = inst.references.as_ref().unwrap();
    let centre = reference.positions[0];
    let layout = inst.calibration_layout(NoiseSet::NC1, centre).unwrap();
    let options = SpreadOptions {
        centre_m: Some(centre),
        half_extent_m: Vector3::repeat(0.3),
        settle_s: 2.0,
        move_s: 4.0,
        reference_rate_hz: 1.0 / reference.period_s,
        ..SpreadOptions::default()
    };
    CalibrationPlan::spread(&Puma600::nominal(), &layout, n, dwell_s, &options).unwrap()
}

fn kp1_arm() -> Puma600 {
    Puma600::nominal().with_errors(&KinematicErrorParams::kp1())
}

/// The joint log and the readings (CSV) of the plan's execution on the KP1 arm: 50 Hz, white
/// noise 0.1 us plus a slowly varying 0.1 us per channel, 1 % echoes 137.3 us late,
/// microphone 2 blocked during stand-still 3, the reference R1 at 2 Hz; `bias`: a TOF offset
/// (microphone, stand-still, s).
fn recording(
    inst: &Installation,
    plan: &CalibrationPlan,
    bias: Option<(usize, usize, f64)>,
) -> (String, String) {
    let truth = kp1_arm();
    let mics = &inst.microphones.positions_m;
    let atmosphere = inst
        .calibration_layout(NoiseSet::NC1, Point3::origin())
        .unwrap()
        .atmosphere;
    let tof = |s: &Point3<f64>, m: &Point3<f64>| {
        ultrapose_acoustics::tof::inverse_velocity_tof(&atmosphere, s, m)
    };
    let reference = inst.references.as_ref().unwrap().positions[0];
    let mut rng = ChaCha20Rng::seed_from_u64(11);
    let m = mics.len();
    let ts = 0.02;
    let a = (-ts / 5.0f64).exp();
    let mut slow = vec![0.0; m];
    let names = &inst.microphones.names;
    let mut joints = String::from("time_s,q1_rad,q2_rad,q3_rad\n");
    let mut run = format!(
        "# ultrapose-measurements v1 tof_s\ntime_s,sender,{}\n",
        names.join(",")
    );
    let (dwell, move_s, poses) = (plan.dwell_s, plan.move_s, &plan.poses);
    let period = dwell + move_s;
    let steps = ((poses.len() as f64 * period - move_s) / ts).round() as usize;
    for step in 0..=steps {
        let t = step as f64 * ts;
        let k = ((t / period) as usize).min(poses.len() - 1);
        let tin = t - k as f64 * period;
        let q = if tin <= dwell || k + 1 == poses.len() {
            Vector3::from(poses[k])
        } else {
            let f = (tin - dwell) / move_s;
            Vector3::from(poses[k]) * (1.0 - f) + Vector3::from(poses[k + 1]) * f
        };
        let s = truth.forward(&q);
        let _ = writeln!(joints, "{t:.4},{:.12},{:.12},{:.12}", q[0], q[1], q[2]);
        let mut cells = Vec::with_capacity(m);
        for (i, mic) in mics.iter().enumerate() {
            let w: f64 = StandardNormal.sample(&mut rng);
            slow[i] = a * slow[i] + (1.0 - a * a).sqrt() * 0.1e-6 * w;
            let w: f64 = StandardNormal.sample(&mut rng);
            let mut value = tof(&s, mic) + slow[i] + 0.1e-6 * w;
            if rng.random::<f64>() < 0.01 {
                value += 137.3e-6;
            }
            if let Some((mi, ki, off)) = bias
                && mi == i
                && ki == k
            {
                value += off;
            }
            cells.push(if k == 3 && i == 1 {
                String::new()
            } else {
                format!("{value:?}")
            });
        }
        let _ = writeln!(run, "{t:.4},S,{}", cells.join(","));
        if step % 25 == 1 {
            let cells: Vec<String> = mics
                .iter()
                .enumerate()
                .map(|(i, mic)| {
                    let w: f64 = StandardNormal.sample(&mut rng);
                    format!("{:?}", tof(&reference, mic) + 0.6 * slow[i] + 0.1e-6 * w)
                })
                .collect();
            let _ = writeln!(run, "{:.4},R1,{}", t + 0.0062, cells.join(","));
        }
    }
    (joints, run)
}

fn measurements(run: &str) -> Measurements<'_> {
    Measurements::from_reader(
        run.as_bytes(),
        "run.csv",
        Format::Csv,
        &TrackingOptions::default(),
    )
    .unwrap()
}

fn joint_log(text: &str) -> JointLog {
    JointLog::from_reader(text.as_bytes(), "joints.csv").unwrap()
}

/// p1..p6 fitted to `rows`, with its assessment.
fn fit(rows: &[Observation]) -> (Vec<f64>, Vec<f64>, Assessment, Vec<FitWarning>) {
    let model = PumaCalibrationModel::new(Puma600::nominal());
    let fit = calibrate(&model, &[0.0; 6], rows, &CalibrationOptions::default()).unwrap();
    let a = assess(&fit, "rows", false);
    (
        fit.estimate.clone(),
        fit.std.clone(),
        a.assessment,
        a.warnings,
    )
}

/// The example program's rows, from files: one per stand-still, each fix within 5 sd (and
/// 50 um) of the true position; the fit recovers KP1 within 4 sd and is consistent.
#[test]
fn the_example_gives_rows_that_recover_kp1() {
    let inst = installation();
    let plan = plan(&inst, 10, 20.0);
    let (joints, run) = recording(&inst, &plan, None);
    let dir = std::env::temp_dir().join(format!("ultrapose-rows-example-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("run.csv"), &run).unwrap();
    std::fs::write(dir.join("joints.csv"), &joints).unwrap();
    let rows = example::rows_from_files(
        &example("user-mics.toml"),
        &example("user-ref.toml"),
        &dir.join("run.csv"),
        &dir.join("joints.csv"),
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(rows.rows.len(), 10);
    for (k, r) in rows.rows.iter().enumerate() {
        let truth = kp1_arm().forward(&Vector3::from(plan.poses[k]));
        for j in 0..3 {
            let e = r.position_m[j] - truth[j];
            let sd = r.covariance_m2[(j, j)].sqrt();
            assert!(
                e.abs() < 5.0 * sd && e.abs() < 5e-5,
                "row {k} axis {j}: {e} m, sd {sd} m"
            );
        }
    }
    let (p, sd, assessment, warnings) = fit(&rows.rows);
    let truth = KinematicErrorParams::kp1().as_array();
    for i in 0..6 {
        assert!(
            (p[i] - truth[i]).abs() < 4.0 * sd[i],
            "p{}: {} vs {} (sd {})",
            i + 1,
            p[i],
            truth[i],
            sd[i]
        );
    }
    assert_eq!(assessment, Assessment::Ok, "{warnings:?}");
    // The one warning: stand-still 3 rests on three microphones (M2 blocked).
    assert_eq!(rows.warnings.len(), 1, "{:?}", rows.warnings);
    assert!(
        matches!(&rows.warnings[0], RowsWarning::Unchecked { list } if list == &["3 (without M2)"])
    );
    assert!(
        rows.warnings[0]
            .to_string()
            .starts_with("stand-stills 3 (without M2) are fixed from 3 microphones")
    );
    // The reports: 18 s windows at 50 Hz, about 1 % echoes left out, M2 silent in 3.
    for (k, st) in rows.stand_stills.iter().enumerate() {
        assert_eq!(st.status, RowStatus::Row);
        for (i, (n, r)) in st.readings.iter().zip(&st.rejected).enumerate() {
            if k == 3 && i == 1 {
                assert_eq!((*n, *r), (0, 0));
            } else {
                assert!((899..=901).contains(&(n + r)) && *r <= 25, "{st:?}");
            }
        }
    }
}

/// With a plan: each stand-still names its pose; a pose of the plan that the run did not
/// reach and a stand-still the plan does not have are warned about.
#[test]
fn stand_stills_are_matched_to_the_plan() {
    let inst = installation();
    let plan = plan(&inst, 6, 10.0);
    let (joints, run) = recording(&inst, &plan, None);
    let joints = joint_log(&joints);
    let rows = rows_from_recording(
        &inst,
        measurements(&run),
        None,
        &joints,
        Some(&plan),
        &RowsOptions::default(),
    )
    .unwrap();
    for (k, st) in rows.stand_stills.iter().enumerate() {
        assert_eq!(st.plan_pose, Some(k));
    }
    // The plan of another run: its last pose replaced (and never reached).
    let mut other = plan.clone();
    other.poses[5] = [0.0, -1.0, 1.5];
    let rows = rows_from_recording(
        &inst,
        measurements(&run),
        None,
        &joints,
        Some(&other),
        &RowsOptions::default(),
    )
    .unwrap();
    assert_eq!(rows.stand_stills[5].plan_pose, None);
    assert!(
        rows.warnings.contains(&RowsWarning::UnmatchedStandStills {
            stand_stills: vec![5]
        }),
        "{:?}",
        rows.warnings
    );
    assert!(
        rows.warnings
            .contains(&RowsWarning::MissingPoses { poses: vec![5] }),
        "{:?}",
        rows.warnings
    );
    assert_eq!(
        rows.rows.len(),
        6,
        "the unmatched stand-still's row is valid data"
    );
}

/// A joint log whose clock is a pose period (24 s) ahead: most fixes are at the next
/// stand-still's nominal position, so no rows, and the error says by how much.
#[test]
fn a_joint_log_offset_by_a_pose_period_is_refused_with_the_offset() {
    let inst = installation();
    let plan = plan(&inst, 8, 20.0);
    let (joints, run) = recording(&inst, &plan, None);
    let shifted: String = joints
        .lines()
        .map(|l| match l.split_once(',') {
            Some((t, rest)) if t.parse::<f64>().is_ok() => {
                format!("{:.4},{rest}\n", t.parse::<f64>().unwrap() + 24.0)
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let err = rows_from_recording(
        &inst,
        measurements(&run),
        None,
        &joint_log(&shifted),
        None,
        &RowsOptions::default(),
    )
    .unwrap_err();
    let InstallationError::Calibration(CalibrationError::Misaligned { far, diagnosis, .. }) = &err
    else {
        panic!("{err}");
    };
    assert!(*far > 4, "{err}");
    assert!(
        diagnosis.contains("ahead of the readings' by about 24.0 s"),
        "{err}"
    );
    assert!(
        err.to_string().contains("at 1's") && err.to_string().contains("no rows written"),
        "{err}"
    );
}

/// A fifth microphone 5 us late in stand-still 2 (1.7 mm of range): that fix is refitted
/// without it and warned about; every fix stays within 50 um of the truth.
#[test]
fn a_fifth_microphone_that_disagrees_is_left_out() {
    let inst = installation5();
    let plan = plan(&installation(), 6, 20.0);
    let (joints, run) = recording(&inst, &plan, Some((4, 2, 5e-6)));
    let rows = rows_from_recording(
        &inst,
        measurements(&run),
        None,
        &joint_log(&joints),
        None,
        &RowsOptions::default(),
    )
    .unwrap();
    for (k, st) in rows.stand_stills.iter().enumerate() {
        assert_eq!(st.dropped_microphone, (k == 2).then_some(4), "{st:?}");
        let truth = kp1_arm().forward(&Vector3::from(plan.poses[k]));
        let p = st.position_m.unwrap();
        for j in 0..3 {
            assert!((p[j] - truth[j]).abs() < 5e-5, "stand-still {k}: {st:?}");
        }
    }
    assert!(
        matches!(
            &rows.stand_still_warnings[..],
            [RowsWarning::DroppedMicrophone { stand_still: 2, microphone, .. }] if microphone == "M5"
        ),
        "{:?}",
        rows.stand_still_warnings
    );
    assert!(
        rows.stand_still_warnings[0]
            .to_string()
            .contains("microphone M5 disagreed")
    );
}

/// Without a reference sender the reference modes are refused before anything is read.
#[test]
fn the_reference_modes_need_a_reference_sender() {
    let mut inst = installation();
    inst.references = None;
    let plan = plan(&installation(), 4, 10.0);
    let (joints, run) = recording(&installation(), &plan, None);
    let err = rows_from_recording(
        &inst,
        measurements(&run),
        None,
        &joint_log(&joints),
        None,
        &RowsOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            InstallationError::Calibration(CalibrationError::NeedsReference { .. })
        ),
        "{err}"
    );
    assert!(
        err.to_string().starts_with(
            "AtmosphereHandling::ReferenceKriging (the default) needs a reference sender"
        ),
        "{err}"
    );
    let known = RowsOptions {
        atmosphere: AtmosphereHandling::Known,
        ..RowsOptions::default()
    };
    let rows = rows_from_recording(
        &inst,
        measurements(&run),
        None,
        &joint_log(&joints),
        None,
        &known,
    )
    .unwrap();
    assert_eq!(rows.rows.len(), 4);
    assert!(rows.reference_atmosphere.is_none());
}

/// The plan file reads back what was written; a value outside its range is located.
#[test]
fn the_plan_file_round_trips_and_locates_errors() {
    let inst = installation();
    let plan = plan(&inst, 5, 10.0);
    let layout = inst
        .calibration_layout(NoiseSet::NC1, Point3::origin())
        .unwrap();
    let sensor = PlanSensor::Installation(
        ultrapose_installation::robot_calibration::InstallationSensor::of(&layout),
    );
    let text = PlanFile::new(
        plan.clone(),
        &sensor,
        AtmosphereHandling::ReferenceInverseSpeed,
        "NC2",
        None,
    )
    .to_text()
    .unwrap();
    let back = parse_plan(&text, "plan.toml").unwrap();
    assert_eq!(back.plan, plan);
    assert_eq!(back.sensor, sensor);
    assert_eq!(
        back.settings.atmosphere,
        Some(AtmosphereHandling::ReferenceInverseSpeed)
    );
    assert_eq!(back.settings.noise.as_deref(), Some("nc2"));
    let bad = text.replace("dwell_s = 10.0", "dwell_s = -1.0");
    assert_ne!(bad, text);
    let err = parse_plan(&bad, "plan.toml").unwrap_err();
    let InstallationError::Calibration(CalibrationError::PlanFile(e)) = &err else {
        panic!("{err}");
    };
    assert_eq!((e.field.as_str(), e.line > 0), ("dwell_s", true), "{err}");
    let bad = text.replace("atmosphere = \"inverse-speed\"", "atmosphere = \"krigin\"");
    let err = parse_plan(&bad, "plan.toml").unwrap_err().to_string();
    assert!(
        err.contains(
            "\"krigin\" is not an atmosphere handling; accepted: kriging, inverse-speed, known"
        ),
        "{err}"
    );
}

/// The assessment: consistent rows are `ok`; covariances 10^4 times too small are
/// `inconsistent` (with the test in the warning); two rows (6 coordinates for 6 parameters)
/// are `unchecked`.
#[test]
fn the_fit_is_assessed() {
    let arm = kp1_arm();
    let mut rng = ChaCha20Rng::seed_from_u64(5);
    let sd = 2e-5;
    let rows: Vec<Observation> = [
        [0.1, -0.5, 1.2],
        [0.4, -0.3, 1.6],
        [-0.3, -0.8, 1.0],
        [0.2, -1.1, 2.0],
        [0.6, -0.2, 0.9],
        [-0.5, -0.6, 1.8],
        [0.0, -1.4, 2.4],
        [0.3, -0.9, 1.4],
    ]
    .iter()
    .map(|q| {
        let p = arm.forward(&Vector3::from(*q));
        let e = Vector3::from_fn(|_, _| {
            let w: f64 = StandardNormal.sample(&mut rng);
            sd * w
        });
        Observation::new(q.to_vec(), p + e, Matrix3::identity() * (sd * sd))
    })
    .collect();
    assert_eq!(fit(&rows).2, Assessment::Ok);
    let tight: Vec<Observation> = rows
        .iter()
        .map(|r| Observation::new(r.joints.clone(), r.position_m, r.covariance_m2 * 1e-4))
        .collect();
    let (_, _, a, w) = fit(&tight);
    assert_eq!(a, Assessment::Inconsistent);
    assert!(
        matches!(&w[..], [FitWarning::Inconsistent { test, .. }] if test.p_value < 1e-6),
        "{w:?}"
    );
    assert!(
        w[0].to_string()
            .starts_with("rows: the solution is inconsistent with the rows' covariances")
    );
    let (_, _, a, w) = fit(&rows[..2]);
    assert_eq!((a, a.name()), (Assessment::Unchecked, "unchecked"));
    assert!(
        matches!(
            &w[..],
            [FitWarning::Unchecked {
                estimated: 6,
                scale_requested: false,
                ..
            }]
        ),
        "{w:?}"
    );
}
