//! # ultrapose-mcap
//!
//! What a run did, for 3-D viewers on a timeline: MCAP logs (the ROS 2 log format that
//! Foxglove and rerun open) and a live Foxglove WebSocket view, with Foxglove's
//! well-known schemas in JSON encoding so that the viewers draw them without plugins.
//!
//! | module | answers |
//! | --- | --- |
//! | [`channels`] | which topics exist, with which schema (the channel table) |
//! | [`foxglove`] | the `foxglove.*` messages as `serde` structs |
//! | `schema` | the channels' JSON schemas ([`schema_text`]) |
//! | `ellipsoid` | the 3-sigma ellipsoid of a covariance ([`ellipsoid()`]) |
//! | `frame` | one sample's messages, independent of its source ([`RunLog`], [`Frame`], [`Scene`]) |
//! | `writer` | where messages go ([`Sink`]; [`McapSink`], an MCAP file with lz4 chunks) |
//! | `json` | the JSON of the messages written at every sample, appended straight to the chunk |
//! | `lz4frame` | a chunk's records as one lz4 frame |
//! | `arm` | the arm's joint positions from the forward kinematics ([`ArmPositions`]) |
//! | `calibration` | a robot calibration run's log ([`rows_log`], [`simulation_calibration_log`]) |
//! | `track` | a tracking run's log ([`TrackLog`]) from `ultrapose_installation::tracking` |
//! | `sim` | a simulation's log ([`simulation_log`]) from `ultrapose_sim` results |
//! | `live` | the live view ([`LiveServer`], Foxglove WebSocket protocol `foxglove.websocket.v1`) |
//!
//! Timestamps are the measurements' own (simulated time in simulations), in ns from the
//! run's time origin; positions are metres in the robot's base frame (`base`).
//!
//! ## Example: a log of one sample
//!
//! ```
//! use std::io::Cursor;
//! use ultrapose_mcap::{ChannelStatus, Frame, McapSink, RunLog, Scene};
//!
//! let scene = Scene {
//!     microphones: vec![("m1".into(), [1.0, 0.0, 0.0]), ("m2".into(), [0.0, 1.0, 0.0])],
//!     references: vec![],
//! };
//! let sink = McapSink::new(Cursor::new(Vec::new()))?;
//! let mut log = RunLog::new(sink, scene, "example", "memory");
//! log.frame(&Frame {
//!     time_s: 0.02,
//!     status: "tracking",
//!     estimate_m: Some([0.5, 0.2, 0.1]),
//!     channels: &[ChannelStatus::Accepted, ChannelStatus::Gated],
//!     ..Frame::default()
//! })?;
//! let sink = log.into_sink();
//! // installation, rays, estimate, estimate's plot row, channels' plot row
//! assert_eq!(sink.counts().iter().sum::<u64>(), 5);
//! let bytes = sink.finish()?.into_inner();
//! assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
//! # Ok::<(), ultrapose_mcap::McapError>(())
//! ```

#![warn(missing_docs)]

mod arm;
mod calibration;
pub mod channels;
mod ellipsoid;
mod error;
pub mod foxglove;
mod frame;
mod json;
mod live;
mod lz4frame;
mod schema;
mod sim;
mod track;
mod websocket;
mod writer;

pub use arm::ArmPositions;
pub use calibration::{
    CalibrationPose, calibration_arm, calibration_log, rows_log, rows_poses,
    simulation_calibration_log,
};
pub use channels::{Channel, FRAME};
pub use ellipsoid::{SIGMAS, ellipsoid};
pub use error::{McapError, Result};
pub use frame::{ChannelStatus, Frame, MICROPHONES_KEY, RAYS_STEP_M, RunLog, Scene, time_ns};
pub use live::{LiveServer, LiveStats, QUEUE_FRAMES};
pub use schema::schema_text;
pub use sim::{SimulationLog, simulation_log};
pub use track::{TrackLog, installation_scene};
pub use writer::{CHUNK_BYTES, COMPRESSION, McapSink, NoSeek, Sink};
