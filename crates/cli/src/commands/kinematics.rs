//! `ultrapose kinematics`: placeholder.
use anyhow::Result;

/// Arguments of `ultrapose kinematics`.
#[derive(Debug, clap::Args)]
pub struct KinematicsArgs {}

/// Runs the subcommand.
pub fn run(_args: KinematicsArgs) -> Result<()> {
    Ok(())
}
