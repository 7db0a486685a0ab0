//! Stochastic TOF noise of turbulent air (thesis Ch. 6, Sec. 7.2.4, Sec. 8.1.3).
#![warn(missing_docs)]

mod error;
mod quad;
pub mod space;

pub use error::TurbulenceError;
pub mod compensation;
pub mod identify;
pub mod realize;
pub mod rng;
pub mod time;
