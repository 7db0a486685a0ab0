//! `ultrapose-control`: the linear compensator designs of thesis Sec. 3.2 and their
//! robustness analysis.
//!
//! - [`continuous`]: the continuous type-1 and type-2 Cartesian loops around a PD joint loop,
//!   (3.11)-(3.19), with their zero-error prefilters;
//! - [`discrete`]: the discrete double-loop RST design of Sec. 3.2.3 (inner joint loop
//!   `R1b`, `R1f`; outer Cartesian loop `R2b`, `R2f`; compensated forward filter `R2f'`),
//!   parameterized by sample rate, bandwidth and observer poles;
//! - [`robustness`]: the uncertainty model U1 of Sec. 8.1.2 and the frequency-wise robust
//!   stability (3.13) and performance (3.14) conditions.
//!
//! The polynomial work is done by [`ultrapose_lti`].
//!
//! # Example
//!
//! The default design reproduces the thesis's inner regulator
//! `R1b = (296.89 z^2 - 278.63 z)/(z^2 - 0.4077 z + 0.0557)` and is robustly stable for
//! `g(N0) = 0.06`:
//!
//! ```
//! use ultrapose_control::{DiscreteDesignParams, design};
//! use ultrapose_control::robustness::{U1Model, analyze, log_grid};
//!
//! let d = design(&DiscreteDesignParams::default())?;
//! let s = d.inner.s.descending();
//! assert!((s[0] - 296.89).abs() < 0.005 && (s[1] + 278.63).abs() < 0.005);
//! let report = analyze(&d, &U1Model::default(), 0.06, &log_grid(0.01, 50.0, 200))?;
//! assert!(report.robustly_stable());
//! # Ok::<(), ultrapose_control::ControlError>(())
//! ```
#![warn(missing_docs)]

pub mod continuous;
pub mod discrete;
pub mod error;
pub mod robustness;

pub use continuous::{JointLoopPd, Type1Design, Type2Design};
pub use discrete::{DiscreteDesign, DiscreteDesignParams, design};
pub use error::{ControlError, Result};
pub use robustness::{MarginPoint, RobustnessReport, U1Model};
