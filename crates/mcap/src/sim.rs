//! A simulation's log: the scene of its sensor, one frame per controller sample (truth,
//! desired position, the position fed back, the true arm's joint positions), the desired
//! path, fault windows and the summary.

use nalgebra::Point3;
use ultrapose_kinematics::Robot;
use ultrapose_sim::{RunOutput, Scenario, SensorRecording};

use crate::arm::ArmPositions;
use crate::channels::Channel;
use crate::error::Result;
use crate::foxglove::LogLevel;
use crate::frame::{ChannelStatus, Frame, RunLog, Scene};
use crate::writer::Sink;

/// Most poses in `/desired/path` (the path is thinned evenly beyond).
pub const MAX_PATH_POSES: usize = 2000;

/// What a simulation log is made of.
#[derive(Debug, Clone, Copy)]
pub struct SimulationLog<'a> {
    /// The scenario run.
    pub scenario: &'a Scenario,
    /// Its output (series at the recording rate, summary).
    pub output: &'a RunOutput,
    /// The sensor's readings (`simulate --record`): microphones, reference senders and
    /// which readings were missing.
    pub recording: Option<&'a SensorRecording>,
    /// The summary as text (what `simulate` prints), logged at the end.
    pub summary_text: &'a str,
}

/// The scene of a simulation: the recording's microphones `M1..` and reference senders
/// `R1..`, else the scenario's sensor layout, else nothing.
fn scene(log: &SimulationLog<'_>) -> Scene {
    let named = |prefix: &str, ps: &[Point3<f64>]| {
        ps.iter()
            .enumerate()
            .map(|(i, p)| (format!("{prefix}{}", i + 1), p.coords.into()))
            .collect()
    };
    if let Some(r) = log.recording {
        return Scene {
            microphones: named("M", r.microphones_m()),
            references: named("R", r.references_m()),
        };
    }
    match log.scenario.sensor.as_ref().and_then(|s| s.layout.as_ref()) {
        Some(l) => Scene {
            microphones: named("M", &l.microphones_m),
            references: named("R", &l.references_m),
        },
        None => Scene::default(),
    }
}

/// Writes the log of a simulation into `sink` and returns it: per controller sample the
/// truth `y_c`, the desired `y_d`, the position fed back (`/estimate/pose`: the EKF's
/// `y_hat` with an ultrasound sensor), the per-axis errors, the arm; with a recording the
/// rays (present readings in the accepted colour, missing ones grey: the recording does not
/// keep the simulated estimator's gate decisions); fault windows as log lines; the summary.
///
/// # Errors
/// As the sink's.
pub fn simulation_log<S: Sink>(sink: S, log: &SimulationLog<'_>) -> Result<S> {
    let sc = log.scenario;
    let s = &log.output.series;
    let every = sc.record_every_substeps.max(1);
    let substeps = sc.controller.substeps.max(1);
    let rows: Vec<usize> = (0..s.time_s.len())
        .filter(|i| (i * every).is_multiple_of(substeps))
        .collect();
    let mut out = RunLog::new(sink, scene(log), "ultrapose simulate", &sc.name);
    let t0 = rows.first().map_or(0.0, |&i| s.time_s[i]);
    out.start(t0)?;
    let step = rows.len().div_ceil(MAX_PATH_POSES).max(1);
    let path: Vec<[f64; 3]> = rows.iter().step_by(step).map(|&i| s.desired_m[i]).collect();
    out.path(Channel::DesiredPath, t0, &path)?;
    let mut faults: Vec<(f64, LogLevel, String)> = Vec::new();
    for f in &log.output.summary.faults {
        let (from, to) = (f.during.from_s, f.during.to_s);
        faults.push((
            from,
            LogLevel::Warning,
            format!("fault: {} ({from:.2}-{to:.2} s)", f.description),
        ));
        faults.push((
            to,
            LogLevel::Info,
            format!("fault ended: {}", f.description),
        ));
    }
    faults.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut next_fault = 0;
    let n_mics = log.recording.map_or(0, |r| r.microphones_m().len());
    let mut statuses = Vec::with_capacity(n_mics);
    let mut arm = ArmPositions::new(&Robot::Puma600(sc.truth.clone()));
    let mut joints = Vec::with_capacity(arm.max_points());
    let samples = log.recording.map_or(&[][..], |r| r.samples());
    let mut k = 0;
    let half_ts = 0.5 / sc.controller.design.sample_rate_hz;
    let has_sensor = sc.sensor.is_some();
    for &i in &rows {
        let t = s.time_s[i];
        while next_fault < faults.len() && faults[next_fault].0 <= t {
            let (ft, level, msg) = &faults[next_fault];
            out.log(*ft, *level, msg, 0)?;
            next_fault += 1;
        }
        statuses.clear();
        while k < samples.len() && samples[k].time_s < t - half_ts {
            k += 1;
        }
        if let (Some(r), Some(rec)) = (log.recording, samples.get(k))
            && (rec.time_s - t).abs() <= half_ts
        {
            statuses.extend(r.moving_tof_s(k).iter().map(|v| match v {
                Some(_) => ChannelStatus::Accepted,
                None => ChannelStatus::Missing,
            }));
        }
        arm.positions_into(&s.joints_rad[i], &mut joints);
        out.frame(&Frame {
            time_s: t,
            status: if has_sensor { "tracking" } else { "" },
            estimate_m: has_sensor.then_some(s.measured_m[i]),
            truth_m: Some(s.actual_m[i]),
            desired_m: Some(s.desired_m[i]),
            channels: &statuses,
            joints_m: &joints,
            ..Frame::default()
        })?;
    }
    for (ft, level, msg) in &faults[next_fault..] {
        out.log(*ft, *level, msg, 0)?;
    }
    for w in &log.output.summary.warnings {
        out.log(out.last_time_s(), LogLevel::Warning, w, 0)?;
    }
    out.summary(&log.output.summary, log.summary_text)?;
    Ok(out.into_sink())
}
