//! The setup files of `ultrapose locate` and `ultrapose track`: `MICS.toml` (microphones and
//! atmosphere, `docs/formats-acoustics.md`), `REF.toml` (reference senders) and the joints
//! CSV of `--joints` (`docs/formats-measurements.md`).
//!
//! The parsers take the file's bytes (or, for the joints file, a [`std::io::BufRead`]) and
//! its name, validate every value and never panic. Every error names the file, the line and
//! the column, the field and the accepted range:
//!
//! ```text
//! mics.toml:7:20: microphone[1].position_m[1]: inf is not finite; accepted: a finite number, m
//! ref.toml:1:12: period_s: 0 is outside the accepted range (0, 3600] s
//! mics.toml:10:1: microphone: 2 [[microphone]] entries; accepted: at least 3
//! joints.csv: line 3, column q2_rad (character 10): "x" is not a number; accepted: a finite angle, rad
//! ```
//!
//! TOML errors are [`crate::IngestError::Toml`], located at the offending value (1-based
//! line and column in characters): at the key for an unknown or a second atmosphere key, at
//! the `[[microphone]]` header of an entry that lacks a key, at line 1, column 1 for a
//! missing top-level key. Joints errors are [`crate::IngestError::Cell`].

/// The longest `MICS.toml` or `REF.toml` accepted, bytes (1 MiB: some ten thousand
/// microphones). A TOML file is parsed whole, so this bounds the memory; a caller reading a
/// file needs at most `MAX_SETUP_FILE_BYTES + 1` bytes of it to get the error.
pub const MAX_SETUP_FILE_BYTES: usize = 1 << 20;

mod doc;
mod joints;
mod mics;
mod reference;

pub use joints::{DEFAULT_MAX_JOINTS_LINE_BYTES, JOINTS_COLUMNS, JointsReader, JointsRow};
pub use mics::{
    DEFAULT_TOF_STD_S, InverseSpeedSection, MicrophoneEntry, Mics, MicsFile, parse_mics,
};
pub use reference::{
    DEFAULT_N_R_PSEUDO_NOISE, DEFAULT_REFERENCE_PERIOD_S, MAX_REFERENCES, References,
    parse_references,
};
pub use ultrapose_input::FieldError;
