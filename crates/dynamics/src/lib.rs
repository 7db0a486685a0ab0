//! # ultrapose-dynamics
//!
//! Rigid-body dynamics of serial chains in Craig's modified-DH frames: the plant
//! `tau = M(q) q'' + N(q, q')` of thesis ch. 2, eqs. (2.2)-(2.3), that computed torque
//! closes into the joint loops of the taskspace controller.
//!
//! | module | answers | reference |
//! | --- | --- | --- |
//! | [`LinkInertia`] (`inertia`) | mass, centre of mass, inertia tensor of a link; validated | |
//! | [`DynamicChain`] (`chain`) | a `DhChain` with inertias, joint friction, gravity; [`DynamicsWorkspace`] | (2.2) |
//! | `rnea` | inverse dynamics `tau(q, q', q'')`, `g(q)`, `c(q, q')` | Craig Sec. 6.5, (6.45)-(6.53) |
//! | `crba` | joint-space inertia matrix `M(q)` | Featherstone 2008, Sec. 6.2 |
//! | `forward` | forward dynamics `q'' = M^-1 (tau - c - g - tau_f)` by Cholesky | (2.2) |
//! | [`Arm3`] (`arm3`) | the same three for a 3-revolute-joint arm, fixed size, one `sin_cos` per joint | (2.2) |
//! | [`puma560`] (`puma560`) | the PUMA 560 of Armstrong, Khatib and Burdick (1986) | |
//!
//! All quantities are SI (m, kg, s, rad, N, N m). Every algorithm runs without allocation in
//! a [`DynamicsWorkspace`] made once per chain, writing into the caller's buffers; a bad
//! argument is a [`DynamicsError`], never a panic or a NaN.
//!
//! ## Example: gravity torques of the PUMA 560
//!
//! ```
//! use ultrapose_dynamics::puma560;
//!
//! let arm = puma560();
//! let mut ws = arm.workspace();
//! let mut g = [0.0; 6];
//! // Upper arm horizontal, forearm vertical (q2 = 0, q3 = 0 in these frames).
//! arm.gravity_torques(&mut ws, &[0.0; 6], &mut g)?;
//! // The shoulder holds the upper arm and the forearm (Robotics Toolbox: 37.4837 N m).
//! assert!((g[1] - 37.4837).abs() < 1e-3, "{g:?}");
//! // Joint 1 turns about the vertical: gravity has no moment about it.
//! assert!(g[0].abs() < 1e-12);
//! # Ok::<(), ultrapose_dynamics::DynamicsError>(())
//! ```

#![warn(missing_docs)]
// `!(x > tol)` is used on purpose: it is true for NaN, so a NaN pivot is refused like a small one.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod arm3;
mod chain;
mod crba;
mod error;
mod forward;
mod inertia;
mod puma560;
mod rnea;

pub use arm3::{ANGLE_ADDITION_MAX_RAD, Arm3, Arm3Angles};
pub use chain::{DynamicChain, DynamicsWorkspace, JointFriction, STANDARD_GRAVITY_M_PER_S2};
pub use error::{DynamicsError, Result};
pub use inertia::LinkInertia;
pub use puma560::{
    PUMA560_GEAR_RATIOS, PUMA560_MOTOR_INERTIA_KG_M2, puma560, puma560_friction,
    puma560_positioning_arm, puma560_rotor_inertia_link_side,
};
