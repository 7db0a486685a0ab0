//! Robot calibration from recorded readings with the library (thesis Sec. 7.3), the steps of
//! `ultrapose calibrate-robot rows` + `solve`: a plan on the thesis layout, its execution
//! simulated and recorded as a real run would be, the stand-stills found in the joint log,
//! each microphone's readings averaged with the outlier gate, the positions fixed with the
//! reference sender's correction, and p1..p6 fitted.
//!
//! `cargo run --release -p ultrapose-sim --example calibrate_from_recording`

use nalgebra::Vector3;
use ultrapose_kinematics::calibration::CalibrationOptions;
use ultrapose_kinematics::{KinematicErrorParams, Puma600};
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, ChannelAverage, PlanRecording, PoseMeasurement,
    SensorLayout, SpreadOptions, StandStillAverages, calibrate_puma, fix_stand_still,
    simulate_plan_recorded,
};
use ultrapose_sim::stand_still::{JointSample, StandStillOptions, find_stand_stills, robust_mean};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let handling = AtmosphereHandling::ReferenceKriging;
    let plan = CalibrationPlan::spread(&nominal, &layout, 12, 30.0, &SpreadOptions::default())?;

    // The "real" run: the KP1 arm, every reading recorded (a real system reads these from
    // its recorder; ultrapose_ingest parses the files).
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let mut recording = PlanRecording::default();
    let simulated =
        simulate_plan_recorded(&truth, &layout, &plan, handling, 1, Some(&mut recording))?;
    let joints: Vec<JointSample> = PlanRecording::joint_log(&plan, plan.sample_rate_hz)
        .into_iter()
        .map(|(time_s, q)| JointSample {
            time_s,
            q_rad: q.to_vec(),
        })
        .collect();

    // 1. Stand-stills from the joint log.
    let options = StandStillOptions {
        settle_s: plan.settle_s,
        ..StandStillOptions::default()
    };
    let stills = find_stand_stills(&joints, &options)?;
    println!("{} stand-stills found", stills.len());

    // 2. Each channel's readings in each window, gated and averaged; 3. the fix.
    let m = layout.microphones.len();
    let mut rows = Vec::new();
    for still in &stills {
        let mut moving: Vec<Vec<f64>> = vec![Vec::new(); m];
        for (t, tofs) in &recording.moving {
            if still.contains(*t) {
                moving.iter_mut().zip(tofs).for_each(|(v, x)| v.push(*x));
            }
        }
        let mut reference: Vec<Vec<f64>> = vec![Vec::new(); m * layout.references.len()];
        for (t, j, tofs) in &recording.references {
            if still.contains(*t) {
                for (i, x) in tofs.iter().enumerate() {
                    reference[j * m + i].push(*x);
                }
            }
        }
        let average = |v: &mut Vec<f64>| {
            robust_mean(v, &options).map(|r| ChannelAverage {
                tof_s: r.mean_s,
                readings: r.used,
            })
        };
        let averages = StandStillAverages {
            window_s: still.window_s(),
            moving: moving.iter_mut().map(average).collect(),
            reference: reference.iter_mut().map(average).collect(),
        };
        let q = [still.q_rad[0], still.q_rad[1], still.q_rad[2]];
        let prior = nominal.forward(&Vector3::from(q));
        let fix = fix_stand_still(&layout, handling, &averages, &prior)?;
        rows.push(PoseMeasurement {
            joints: q,
            position_m: fix.position_m,
            covariance_m2: fix.covariance_m2,
            true_position_m: truth.forward(&Vector3::from(q)),
        });
    }

    // 4. The fit, beside the simulator's own (the same readings).
    let fit = calibrate_puma(&nominal, &rows, &CalibrationOptions::default())?;
    let reference_fit = calibrate_puma(&nominal, &simulated, &CalibrationOptions::default())?;
    let kp1 = KinematicErrorParams::kp1().as_array();
    println!("param      true   from recording (sd)    simulate_plan");
    for (i, truth_i) in kp1.iter().enumerate() {
        let (scale, unit) = if i < 3 {
            (1e3, "mm")
        } else {
            (180.0 / std::f64::consts::PI, "deg")
        };
        println!(
            "p{}   {:8.4}   {:8.4} ({:.4})   {:8.4}  {unit}",
            i + 1,
            truth_i * scale,
            fit.estimate[i] * scale,
            fit.std[i] * scale,
            reference_fit.estimate[i] * scale
        );
    }
    Ok(())
}
