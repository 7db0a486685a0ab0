//! What one sample shows, independent of where it came from (a tracking run, a
//! simulation): the [`Scene`] of fixed things and the per-sample [`Frame`], and the
//! [`RunLog`] that encodes them as the messages of [`crate::Channel`] into a [`Sink`].

use nalgebra::Matrix3;
use serde::Serialize;

use crate::channels::{Channel, FRAME};
use crate::ellipsoid::{SIGMAS, ellipsoid_near};
use crate::error::Result;
use crate::foxglove::{
    Color, KeyValuePair, LINE_LIST, LINE_STRIP, LinePrimitive, Log, LogLevel, Pose, PoseInFrame,
    PosesInFrame, SceneEntity, SpherePrimitive, TextPrimitive, Timestamp, Vector3,
};
use crate::json::{Encoder, EstimateRow, channels_row, estimate_row};
use crate::writer::Sink;

/// The fixed things of a run, m in the base frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Microphones: name and position.
    pub microphones: Vec<(String, [f64; 3])>,
    /// Reference senders: name and position.
    pub references: Vec<(String, [f64; 3])>,
}

/// What became of one microphone's reading at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelStatus {
    /// It updated the filter.
    Accepted,
    /// It was rejected by the innovation gate (or as the outlier of a static fix).
    Gated,
    /// The channel is excluded (its readings disagreed with the others').
    Excluded,
    /// No reading, or one that is not a time of flight.
    Missing,
}

impl ChannelStatus {
    /// Its name in `/plot/channels`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Accepted => "accepted",
            Self::Gated => "gated",
            Self::Excluded => "excluded",
            Self::Missing => "missing",
        }
    }

    /// The ray's colour: green, orange, red, translucent grey.
    pub fn color(self) -> Color {
        match self {
            Self::Accepted => rgba(0.2, 0.8, 0.2, 1.0),
            Self::Gated => rgba(1.0, 0.6, 0.0, 1.0),
            Self::Excluded => rgba(0.9, 0.1, 0.1, 1.0),
            Self::Missing => rgba(0.5, 0.5, 0.5, 0.4),
        }
    }

    /// The status of channel `i` from the tracker's masks (bit `i`: channel `i`); excluded
    /// wins over missing, missing over gated.
    pub fn from_masks(i: usize, gated: u64, missing: u64, excluded: u64) -> Self {
        let bit = |m: u64| i < 64 && m & (1 << i) != 0;
        if bit(excluded) {
            Self::Excluded
        } else if bit(missing) {
            Self::Missing
        } else if bit(gated) {
            Self::Gated
        } else {
            Self::Accepted
        }
    }
}

/// Resets `e` to an empty entity `id` at `ns`.
fn reset<'e>(e: &'e mut SceneEntity, ns: u64, id: &str) -> &'e mut SceneEntity {
    e.timestamp = Timestamp::from_ns(ns);
    e.id.clear();
    e.id.push_str(id);
    e.spheres.clear();
    e.lines.clear();
    e.texts.clear();
    e
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

const MICROPHONE: Color = rgba(0.2, 0.4, 1.0, 1.0);
const REFERENCE: Color = rgba(1.0, 0.85, 0.1, 1.0);
const ELLIPSOID: Color = rgba(0.9, 0.3, 0.9, 0.35);
const ROBOT: Color = rgba(0.7, 0.7, 0.75, 1.0);
const WHITE: Color = rgba(1.0, 1.0, 1.0, 1.0);

/// The sender's move after which the rays are drawn again while no channel changed its
/// status, m (the rays are redrawn at once when one does).
pub const RAYS_STEP_M: f64 = 0.005;

/// The key of `/scene/installation`'s metadata that lists the microphones' names (a JSON
/// array of strings), in the order of the per-microphone arrays of `/plot/channels`.
pub const MICROPHONES_KEY: &str = "microphones";

/// Diameter of a microphone's or reference sender's sphere, m.
const MARKER_M: f64 = 0.03;

/// One sample (all positions m in the base frame).
#[derive(Debug, Clone, Copy, Default)]
pub struct Frame<'a> {
    /// Time, s (the measurements' own; simulated time in simulations).
    pub time_s: f64,
    /// The estimator's status (`initializing`, `initialized`, `tracking`; empty: none).
    pub status: &'a str,
    /// The estimate (`None` while there is none).
    pub estimate_m: Option<[f64; 3]>,
    /// The covariance of its error, m^2.
    pub covariance_m2: Option<Matrix3<f64>>,
    /// Readings that updated the filter.
    pub accepted: u32,
    /// Normalized innovation squared, and its degrees of freedom.
    pub nis: Option<(f64, u32)>,
    /// Each microphone's status (empty: no readings to show).
    pub channels: &'a [ChannelStatus],
    /// Each microphone's innovation in the EKF's update (7.8), measured minus predicted TOF,
    /// s, where known (empty: not known).
    pub innovation_s: &'a [Option<f64>],
    /// Each microphone's predicted innovation STD `sqrt(S_ii)`, s, beside
    /// [`Self::innovation_s`] (empty: not known).
    pub innovation_std_s: &'a [Option<f64>],
    /// The true position (simulations).
    pub truth_m: Option<[f64; 3]>,
    /// The desired position (simulations).
    pub desired_m: Option<[f64; 3]>,
    /// Position minus the joints' nominal position (track with joints), m.
    pub kinematic_error_m: Option<[f64; 3]>,
    /// The arm's joint positions from the base to the tool (empty: no arm).
    pub joints_m: &'a [[f64; 3]],
}

/// The time of `time_s` seconds in ns (negative and non-finite times are 0).
pub fn time_ns(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 {
        (time_s * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

#[derive(Serialize)]
struct ErrorsRow {
    time_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    estimation_error_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracking_error_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    kinematic_error_m: Option<[f64; 3]>,
}

#[derive(Serialize)]
struct AtmosphereRow {
    time_s: f64,
    n_r_s_per_m: f64,
    n_grad_s_per_m2: f64,
    temperature_c: Option<f64>,
}

/// Encodes a run's scene, frames, logs and summary into a [`Sink`], in time order (a
/// message is never stamped before the one written before it). Buffers are reused between
/// frames.
pub struct RunLog<S: Sink> {
    sink: S,
    scene: Scene,
    name: String,
    source: String,
    scene_written: bool,
    last_ns: u64,
    last_rays: Option<([f64; 3], Vec<ChannelStatus>)>,
    buf: Vec<u8>,
    entity: Vec<SceneEntity>,
    spare_lines: Vec<LinePrimitive>,
    /// The last ellipsoid's principal axes (the next one's start).
    axes: Option<Matrix3<f64>>,
    json: Encoder,
}

impl<S: Sink> RunLog<S> {
    /// A log of `scene` by `name` (the command, e.g. `ultrapose track`) on `source` (the
    /// input's name), written into `sink`.
    pub fn new(sink: S, scene: Scene, name: &str, source: &str) -> Self {
        Self {
            sink,
            scene,
            name: name.to_string(),
            source: source.to_string(),
            scene_written: false,
            last_ns: 0,
            last_rays: None,
            buf: Vec::with_capacity(4096),
            entity: vec![SceneEntity::new(Timestamp::default(), FRAME, "")],
            spare_lines: Vec::new(),
            axes: None,
            json: Encoder::default(),
        }
    }

    /// The sink.
    pub fn sink_mut(&mut self) -> &mut S {
        &mut self.sink
    }

    /// Ends the log and returns the sink.
    pub fn into_sink(self) -> S {
        self.sink
    }

    /// The time of the last message, s.
    pub fn last_time_s(&self) -> f64 {
        self.last_ns as f64 * 1e-9
    }

    fn stamp(&mut self, time_s: f64) -> u64 {
        self.last_ns = self.last_ns.max(time_ns(time_s));
        self.last_ns
    }

    fn emit<T: Serialize>(&mut self, channel: Channel, ns: u64, value: &T) -> Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)?;
        self.sink.write(channel, ns, &self.buf)
    }

    fn emit_entity(&mut self, channel: Channel, ns: u64) -> Result<()> {
        let (json, entity) = (&mut self.json, &self.entity);
        self.sink
            .write_encoded(channel, ns, &mut self.buf, &mut |b| {
                json.scene_update(b, entity);
            })
    }

    /// An empty line of `kind` (its lists' memory reused from an earlier message).
    fn spare_line(
        &mut self,
        kind: u8,
        thickness: f64,
        scale_invariant: bool,
        color: Color,
    ) -> LinePrimitive {
        let mut line = self.spare_lines.pop().unwrap_or(LinePrimitive {
            kind,
            pose: Pose::default(),
            thickness,
            scale_invariant,
            points: Vec::new(),
            color,
            colors: Vec::new(),
            indices: Vec::new(),
        });
        line.kind = kind;
        line.pose = Pose::default();
        line.thickness = thickness;
        line.scale_invariant = scale_invariant;
        line.color = color;
        line.points.clear();
        line.colors.clear();
        line.indices.clear();
        line
    }

    /// [`Self::emit_entity`], then keeps the entity's lines for [`Self::spare_line`].
    fn emit_lines(&mut self, channel: Channel, ns: u64) -> Result<()> {
        let r = self.emit_entity(channel, ns);
        self.spare_lines.append(&mut self.entity[0].lines);
        r
    }

    /// Resets the reused entity to `id` at `ns`.
    fn entity(&mut self, ns: u64, id: &str) -> &mut SceneEntity {
        reset(&mut self.entity[0], ns, id)
    }

    /// Writes the scene (`/scene/installation`) at `time_s` if not yet written (the first
    /// frame does it).
    ///
    /// # Errors
    /// As the sink's.
    pub fn start(&mut self, time_s: f64) -> Result<()> {
        if self.scene_written {
            return Ok(());
        }
        self.scene_written = true;
        let ns = self.stamp(time_s);
        let scene = std::mem::take(&mut self.scene);
        let e = self.entity(ns, "installation");
        let names: Vec<&str> = scene.microphones.iter().map(|m| m.0.as_str()).collect();
        e.metadata.push(KeyValuePair {
            key: MICROPHONES_KEY.to_string(),
            value: serde_json::to_string(&names)?,
        });
        for (list, color) in [
            (&scene.microphones, MICROPHONE),
            (&scene.references, REFERENCE),
        ] {
            for (name, p) in list {
                e.spheres.push(SpherePrimitive {
                    pose: Pose::at(*p),
                    size: [MARKER_M; 3].into(),
                    color,
                });
                e.texts.push(TextPrimitive {
                    pose: Pose::at([p[0], p[1], p[2] + MARKER_M]),
                    billboard: true,
                    font_size: 14.0,
                    scale_invariant: true,
                    color: WHITE,
                    text: name.clone(),
                });
            }
        }
        self.scene = scene;
        let r = self.emit_entity(Channel::Installation, ns);
        self.entity[0].metadata.clear();
        r
    }

    /// Writes one sample's messages: rays (when a channel's status changed or the sender
    /// moved [`RAYS_STEP_M`] since they were last drawn), robot, estimate and its ellipsoid,
    /// truth, desired, plot rows.
    ///
    /// # Errors
    /// As the sink's.
    pub fn frame(&mut self, f: &Frame<'_>) -> Result<()> {
        self.start(f.time_s)?;
        self.json.memo.clear();
        let ns = self.stamp(f.time_s);
        let t = Timestamp::from_ns(ns);
        let sender = f.truth_m.or(f.estimate_m);
        let rays_due = |last: &Option<([f64; 3], Vec<ChannelStatus>)>, s: [f64; 3]| match last {
            Some((p, st)) => {
                st[..] != f.channels[..]
                    || (0..3).map(|i| (p[i] - s[i]).powi(2)).sum::<f64>() >= RAYS_STEP_M.powi(2)
            }
            None => true,
        };
        let rays_sender =
            sender.filter(|s| !f.channels.is_empty() && rays_due(&self.last_rays, *s));
        if let Some(s) = rays_sender {
            match &mut self.last_rays {
                Some((p, st)) => {
                    *p = s;
                    st.clear();
                    st.extend_from_slice(f.channels);
                }
                None => self.last_rays = Some((s, f.channels.to_vec())),
            }
            let mut line = self.spare_line(LINE_LIST, 2.0, true, WHITE);
            let mics = &self.scene.microphones;
            for ((_, m), c) in mics.iter().zip(f.channels) {
                line.points.push(s.into());
                line.points.push((*m).into());
                line.colors.push(c.color());
                line.colors.push(c.color());
            }
            reset(&mut self.entity[0], ns, "rays").lines.push(line);
            self.emit_lines(Channel::Rays, ns)?;
        }
        if f.joints_m.len() >= 2 {
            let mut line = self.spare_line(LINE_STRIP, 0.02, false, ROBOT);
            line.points
                .extend(f.joints_m.iter().map(|&p| Vector3::from(p)));
            let e = self.entity(ns, "robot");
            e.lines.push(line);
            for p in f.joints_m {
                e.spheres.push(SpherePrimitive {
                    pose: Pose::at(*p),
                    size: [0.04; 3].into(),
                    color: ROBOT,
                });
            }
            self.emit_lines(Channel::Robot, ns)?;
        }
        for (channel, p) in [
            (Channel::Estimate, f.estimate_m),
            (Channel::Truth, f.truth_m),
            (Channel::Desired, f.desired_m),
        ] {
            if let Some(p) = p {
                let msg = PoseInFrame {
                    timestamp: t,
                    frame_id: FRAME,
                    pose: Pose::at(p),
                };
                let json = &mut self.json;
                self.sink
                    .write_encoded(channel, ns, &mut self.buf, &mut |b| {
                        json.pose_in_frame(b, &msg);
                    })?;
            }
        }
        let ell = match (f.estimate_m, &f.covariance_m2) {
            (Some(p), Some(c)) => ellipsoid_near(p, c, SIGMAS, ELLIPSOID, &mut self.axes),
            _ => None,
        };
        if let Some(s) = ell {
            let e = self.entity(ns, "ellipsoid");
            e.spheres.push(s);
            self.emit_entity(Channel::Ellipsoid, ns)?;
        }
        let std_m = f
            .covariance_m2
            .filter(|_| f.estimate_m.is_some())
            .map(|c| [0, 1, 2].map(|i| c[(i, i)].max(0.0).sqrt()));
        let memo = &mut self.json.memo;
        self.sink
            .write_encoded(Channel::PlotEstimate, ns, &mut self.buf, &mut |b| {
                let row = EstimateRow {
                    time_s: f.time_s,
                    status: f.status,
                    position_m: f.estimate_m,
                    std_m,
                    accepted: f.accepted,
                    nis: f.nis,
                };
                estimate_row(b, memo, &row);
            })?;
        let sub = |a: Option<[f64; 3]>, b: Option<[f64; 3]>| match (a, b) {
            (Some(a), Some(b)) => Some([a[0] - b[0], a[1] - b[1], a[2] - b[2]]),
            _ => None,
        };
        let errors = ErrorsRow {
            time_s: f.time_s,
            estimation_error_m: sub(f.estimate_m, f.truth_m),
            tracking_error_m: sub(f.desired_m, f.truth_m),
            kinematic_error_m: f.kinematic_error_m,
        };
        if errors.estimation_error_m.is_some()
            || errors.tracking_error_m.is_some()
            || errors.kinematic_error_m.is_some()
        {
            self.emit(Channel::PlotErrors, ns, &errors)?;
        }
        if !f.channels.is_empty() {
            let n = self.scene.microphones.len().min(f.channels.len());
            let memo = &mut self.json.memo;
            self.sink
                .write_encoded(Channel::PlotChannels, ns, &mut self.buf, &mut |b| {
                    let status = f.channels[..n].iter().map(|c| c.name());
                    let nu = &f.innovation_s[..n.min(f.innovation_s.len())];
                    let std = &f.innovation_std_s[..n.min(f.innovation_std_s.len())];
                    channels_row(b, memo, f.time_s, status, nu, std);
                })?;
        }
        Ok(())
    }

    /// Writes the reference filter's atmosphere (`/plot/atmosphere`).
    ///
    /// # Errors
    /// As the sink's.
    pub fn atmosphere(
        &mut self,
        time_s: f64,
        n_r_s_per_m: f64,
        n_grad_s_per_m2: f64,
        temperature_c: Option<f64>,
    ) -> Result<()> {
        let ns = self.stamp(time_s);
        let row = AtmosphereRow {
            time_s,
            n_r_s_per_m,
            n_grad_s_per_m2,
            temperature_c,
        };
        self.emit(Channel::PlotAtmosphere, ns, &row)
    }

    /// Writes a log line (`/log`) at `time_s` (or later: after the last message).
    ///
    /// # Errors
    /// As the sink's.
    pub fn log(&mut self, time_s: f64, level: LogLevel, message: &str, line: u64) -> Result<()> {
        let ns = self.stamp(time_s);
        let name = std::mem::take(&mut self.name);
        let source = std::mem::take(&mut self.source);
        let msg = Log {
            timestamp: Timestamp::from_ns(ns),
            level,
            message,
            name: &name,
            file: &source,
            line: line.min(u64::from(u32::MAX)) as u32,
        };
        let r = self.emit(Channel::Log, ns, &msg);
        self.name = name;
        self.source = source;
        r
    }

    /// Writes poses (`/desired/path` or `/estimate/path`) at `time_s`.
    ///
    /// # Errors
    /// As the sink's.
    pub fn path(&mut self, channel: Channel, time_s: f64, points_m: &[[f64; 3]]) -> Result<()> {
        let ns = self.stamp(time_s);
        let poses: Vec<Pose> = points_m.iter().map(|&p| Pose::at(p)).collect();
        let msg = PosesInFrame {
            timestamp: Timestamp::from_ns(ns),
            frame_id: FRAME,
            poses: &poses,
        };
        self.emit(channel, ns, &msg)
    }

    /// Writes the run's summary (`/summary`, JSON) and its text (`/log`, info) at the end.
    ///
    /// # Errors
    /// As the sink's.
    pub fn summary<T: Serialize>(&mut self, summary: &T, text: &str) -> Result<()> {
        let ns = self.last_ns;
        self.emit(Channel::Summary, ns, summary)?;
        self.log(self.last_time_s(), LogLevel::Info, text, 0)
    }

    /// A sphere list of points on `channel` (used for calibration rows): each point a small
    /// sphere of `color`.
    ///
    /// # Errors
    /// As the sink's.
    pub fn points(
        &mut self,
        channel: Channel,
        time_s: f64,
        id: &str,
        points_m: &[[f64; 3]],
        diameter_m: f64,
    ) -> Result<()> {
        let ns = self.stamp(time_s);
        let e = self.entity(ns, id);
        for p in points_m {
            e.spheres.push(SpherePrimitive {
                pose: Pose::at(*p),
                size: Vector3 {
                    x: diameter_m,
                    y: diameter_m,
                    z: diameter_m,
                },
                color: ROBOT,
            });
        }
        self.emit_entity(channel, ns)
    }
}
