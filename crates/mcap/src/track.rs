//! A tracking run's log: the scene of an [`Installation`], one frame per
//! [`TrackedSample`], the reference filter's atmosphere, warnings, flags and the summary.

use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_estimation::tracking::TrackStatus;
use ultrapose_installation::tracking::{TrackFlag, TrackedSample, TrackingRun};
use ultrapose_installation::{Installation, TrackSummary, TrackWarning};
use ultrapose_kinematics::Robot;

use crate::arm::ArmPositions;
use crate::error::Result;
use crate::foxglove::LogLevel;
use crate::frame::{ChannelStatus, Frame, RunLog, Scene};
use crate::writer::Sink;

/// The scene of an installation: its microphones and reference senders.
pub fn installation_scene(installation: &Installation) -> Scene {
    let mics = &installation.microphones;
    let mut scene = Scene {
        microphones: mics
            .names
            .iter()
            .zip(&mics.positions_m)
            .map(|(n, p)| (n.clone(), p.coords.into()))
            .collect(),
        references: Vec::new(),
    };
    if let Some(r) = &installation.references {
        scene.references = r
            .names
            .iter()
            .zip(&r.positions)
            .map(|(n, p)| (n.clone(), p.coords.into()))
            .collect();
    }
    scene
}

/// Flags that mark a fault window: logged as a warning when they start and as information
/// when they end.
const WINDOW_FLAGS: [TrackFlag; 7] = [
    TrackFlag::Unverified,
    TrackFlag::InconsistentReadings,
    TrackFlag::DegradedObservability,
    TrackFlag::AtmosphereUncertain,
    TrackFlag::AllReadingsRejected,
    TrackFlag::ReferenceStale,
    TrackFlag::MirrorAmbiguous,
];

/// The log of `ultrapose track` over a [`Sink`].
pub struct TrackLog<S: Sink> {
    log: RunLog<S>,
    statuses: Vec<ChannelStatus>,
    innovation_s: Vec<Option<f64>>,
    innovation_std_s: Vec<Option<f64>>,
    n_mics: usize,
    arm: Option<ArmPositions>,
    joints_m: Vec<[f64; 3]>,
    open_windows: [Option<f64>; WINDOW_FLAGS.len()],
    last_time_s: f64,
    last_atmosphere: Option<[u64; 3]>,
}

impl<S: Sink> TrackLog<S> {
    /// A log of a run on `installation` reading `source`, into `sink`.
    pub fn new(sink: S, installation: &Installation, source: &str) -> Self {
        let scene = installation_scene(installation);
        let n = scene.microphones.len();
        Self {
            log: RunLog::new(sink, scene, "ultrapose track", source),
            statuses: Vec::with_capacity(n),
            innovation_s: Vec::with_capacity(n),
            innovation_std_s: Vec::with_capacity(n),
            n_mics: n,
            arm: None,
            joints_m: Vec::new(),
            open_windows: [None; WINDOW_FLAGS.len()],
            last_time_s: 0.0,
            last_atmosphere: None,
        }
    }

    /// A log of `run` on `installation` into `sink`: its source's name, and with a joints
    /// file the arm of its robot ([`TrackLog::with_arm`]).
    pub fn of_run(sink: S, installation: &Installation, run: &TrackingRun<'_>) -> Self {
        let log = Self::new(sink, installation, run.source_name());
        match run.joints_robot() {
            Some(robot) => log.with_arm(robot),
            None => log,
        }
    }

    /// Draws the arm of `robot` on `/scene/robot` at each sample with joint values
    /// ([`TrackedSample::joints`]): the origins of its forward-kinematics frames from the base
    /// to the tool point (the nominal kinematics the kinematic error is taken from).
    pub fn with_arm(mut self, robot: &Robot) -> Self {
        let arm = ArmPositions::new(robot);
        self.joints_m = Vec::with_capacity(arm.max_points());
        self.arm = Some(arm);
        self
    }

    /// The encoder (to add messages of one's own).
    pub fn run_log(&mut self) -> &mut RunLog<S> {
        &mut self.log
    }

    /// Writes a sample's frame (with each channel's innovation and its STD on
    /// `/plot/channels`, s: [`TrackedSample::innovations`]; with an arm, the arm at the
    /// sample's joints on `/scene/robot`), and a log line where a fault window (a flag of
    /// [`TrackFlag`] that marks degraded estimates) opens or closes or the tracker
    /// re-initialized, reacquired or saw the air change.
    ///
    /// # Errors
    /// As the sink's.
    pub fn sample(&mut self, s: &TrackedSample) -> Result<()> {
        let out = &s.output;
        let n = self.n_mics;
        self.statuses.clear();
        self.statuses.extend((0..n).map(|i| {
            ChannelStatus::from_masks(i, out.gated_mask, out.missing_mask, out.excluded_mask)
        }));
        let innovations = s.innovations();
        let at = |i: usize| innovations.get(i).copied().flatten();
        self.innovation_s.clear();
        self.innovation_s
            .extend((0..n).map(|i| at(i).map(|v| v.nu_s)));
        self.innovation_std_s.clear();
        self.innovation_std_s
            .extend((0..n).map(|i| at(i).map(|v| v.std_s())));
        self.joints_m.clear();
        if let Some(arm) = &mut self.arm
            && !s.joints().is_empty()
        {
            arm.positions_into(s.joints(), &mut self.joints_m);
        }
        let tracking = s.has_position();
        let status = match out.status {
            TrackStatus::Initializing => "initializing",
            TrackStatus::Initialized => "initialized",
            TrackStatus::Tracking => "tracking",
        };
        let nis = (out.status == TrackStatus::Tracking).then_some((out.nis, out.nis_dof));
        let frame = Frame {
            time_s: s.time_s,
            status,
            estimate_m: tracking.then(|| out.position_m.coords.into()),
            covariance_m2: tracking.then_some(out.error_covariance_m2),
            accepted: out.accepted,
            nis,
            channels: &self.statuses,
            innovation_s: &self.innovation_s,
            innovation_std_s: &self.innovation_std_s,
            truth_m: None,
            desired_m: None,
            kinematic_error_m: s.kinematic_error_m.map(Into::into),
            joints_m: &self.joints_m,
        };
        self.log.frame(&frame)?;
        self.last_time_s = s.time_s;
        for (i, flag) in WINDOW_FLAGS.iter().enumerate() {
            let on = s.flags.contains(*flag);
            match (on, self.open_windows[i]) {
                (true, None) => {
                    self.open_windows[i] = Some(s.time_s);
                    let msg = format!("{flag} from t = {:.3} s", s.time_s);
                    self.log.log(s.time_s, LogLevel::Warning, &msg, s.line)?;
                }
                (false, Some(from)) => {
                    self.open_windows[i] = None;
                    let msg = format!("{flag} ended: {from:.3}-{:.3} s", s.time_s);
                    self.log.log(s.time_s, LogLevel::Info, &msg, s.line)?;
                }
                _ => {}
            }
        }
        for flag in [
            TrackFlag::Reacquired,
            TrackFlag::Reinitialized,
            TrackFlag::AtmosphereChanged,
            TrackFlag::CarrierSlip,
        ] {
            if s.flags.contains(flag) {
                let msg = format!("{flag} at t = {:.3} s", s.time_s);
                self.log.log(s.time_s, LogLevel::Warning, &msg, s.line)?;
            }
        }
        Ok(())
    }

    /// Writes the reference filter's atmosphere at `time_s` (`n_r`, `n_grad`) with the
    /// record's temperature, when one of them differs from the last written (the reference
    /// filter updates at its own rate, 2 Hz in the thesis).
    ///
    /// # Errors
    /// As the sink's.
    pub fn atmosphere(
        &mut self,
        time_s: f64,
        atmosphere: &InverseSpeedModel,
        temperature_c: Option<f64>,
    ) -> Result<()> {
        let key = [
            atmosphere.n_r_s_per_m.to_bits(),
            atmosphere.n_grad_s_per_m2.to_bits(),
            temperature_c.map_or(u64::MAX, f64::to_bits),
        ];
        if self.last_atmosphere == Some(key) {
            return Ok(());
        }
        self.last_atmosphere = Some(key);
        self.log.atmosphere(
            time_s,
            atmosphere.n_r_s_per_m,
            atmosphere.n_grad_s_per_m2,
            temperature_c,
        )
    }

    /// Writes a warning of the run.
    ///
    /// # Errors
    /// As the sink's.
    pub fn warning(&mut self, warning: &TrackWarning) -> Result<()> {
        let text = warning.to_string();
        self.log.log(self.last_time_s, LogLevel::Warning, &text, 0)
    }

    /// Closes the open fault windows and writes the summary (JSON on `/summary`, its text
    /// on `/log`), then returns the sink.
    ///
    /// # Errors
    /// As the sink's.
    pub fn finish(mut self, summary: &TrackSummary) -> Result<S> {
        for (i, flag) in WINDOW_FLAGS.iter().enumerate() {
            if let Some(from) = self.open_windows[i].take() {
                let msg = format!("{flag} until the end: {from:.3}-{:.3} s", self.last_time_s);
                self.log.log(self.last_time_s, LogLevel::Info, &msg, 0)?;
            }
        }
        let text = format!("summary: {summary}");
        self.log.summary(summary, &text)?;
        Ok(self.log.into_sink())
    }
}
