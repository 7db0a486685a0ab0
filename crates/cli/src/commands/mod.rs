//! One module per subcommand.

pub mod kinematics;
pub mod design;
