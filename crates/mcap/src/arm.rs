//! The arm drawn on `/scene/robot`: the origins of a robot's forward-kinematics frames at
//! given joint values, from the base to the tool point, for any [`Robot`] (the PUMA 600 in
//! closed form, a DH table, a URDF robot as its DH chain).

use nalgebra::{Isometry3, Point3};
use ultrapose_kinematics::{DhChain, Robot};

/// Frame origins closer than this to the previous point are one point, m (a URDF joint's
/// DH chain has several frames at one place).
const SAME_POINT_M: f64 = 1e-9;

/// The joint positions of one robot, with its frames preallocated (computing them does not
/// allocate once `out` has grown to the chain's length).
#[derive(Debug, Clone)]
pub struct ArmPositions {
    robot: Robot,
    chain: DhChain,
    frames: Vec<Isometry3<f64>>,
}

impl ArmPositions {
    /// The arm of `robot`.
    pub fn new(robot: &Robot) -> Self {
        let chain = match robot {
            Robot::Puma600(p) => p.to_dh_chain(),
            Robot::Chain(c) => c.clone(),
        };
        let frames = vec![Isometry3::identity(); chain.links().len()];
        Self {
            robot: robot.clone(),
            chain,
            frames,
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The most points [`ArmPositions::positions_into`] writes: the base, every frame, the
    /// tool.
    pub fn max_points(&self) -> usize {
        self.frames.len() + 2
    }

    /// Writes into `out` the base origin, the origin of every frame `1..=n` of the chain's
    /// forward kinematics at joints `q` (rad for an angle, m for a length; coincident ones
    /// once) and the tool point ([`Robot::position`]), m in the base frame. Leaves `out`
    /// empty and returns `false` for joint values the kinematics refuse (wrong count,
    /// non-finite).
    pub fn positions_into(&mut self, q: &[f64], out: &mut Vec<[f64; 3]>) -> bool {
        out.clear();
        let tool = match self.robot.position(q) {
            Ok(t) => t,
            Err(_) => return false,
        };
        if self.chain.frames_into(q, &mut self.frames).is_err() {
            return false;
        }
        let push = |p: Point3<f64>, out: &mut Vec<[f64; 3]>| {
            let far = out.last().is_none_or(|l: &[f64; 3]| {
                let d = [l[0] - p.x, l[1] - p.y, l[2] - p.z];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() > SAME_POINT_M
            });
            if far {
                out.push(p.coords.into());
            }
        };
        push(Point3::origin(), out);
        for f in &self.frames {
            push(Point3::from(f.translation.vector), out);
        }
        push(tool, out);
        true
    }
}
