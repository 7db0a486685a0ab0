//! One module per subcommand.

pub mod kinematics;
pub mod simulate;
pub mod calibrate_mics;
pub mod locate;
pub mod place_mics;
pub mod design;
pub mod noise;
