//! The robot as a physical plant: rigid-body dynamics of the PUMA 560 positioning arm
//! (thesis (2.2)), a flexible drive train per joint and the computed-torque law (2.3) with an
//! imperfect model, in place of the `U1` abstraction of [`crate::plant`].
//!
//! Selected in a scenario by `[robot] dynamics = "rigid-body"` (the default, `"u1"`, is the
//! thesis's plant and reproduces its figures).
//!
//! # What is simulated
//!
//! Per joint `i` a two-mass drive: the motor (rotor inertia `J_i = Jm_i G_i^2`, link side,
//! angle `theta_i` in link units) turns the link through a spring `k_i` and a damper `d_i`
//! (the first flexible mode); the links are the rigid bodies of [`puma560_positioning_arm`]:
//!
//! ```text
//! tau_s = K (theta - q) + D (theta' - q')                        spring torque, N m
//! M(q) q'' + c(q, q') + g(q) = tau_s                             links (2.2)
//! J theta'' = sat(tau) - tau_s - f(theta')                       motors
//! tau = (M_hat(theta) + J_hat) a + c_hat(theta, theta') + g_hat(theta)   computed torque (2.3)
//! ```
//!
//! * `a` is the joint acceleration the taskspace controller commands (held for a controller
//!   sample, one sample of delay: the engine's business). The PD servo of Sec. 2.1.2 is the
//!   engine's inner regulator, the discrete realization of `R1 = s Kv + Kp` (3.11) designed
//!   for the thesis's 2 Hz joint bandwidth (both closed-loop poles at 2 Hz, Sec. 3.2.3); it
//!   closes the joint loop from the encoders `theta` to `a`. So in the thesis's notation
//!   `tau = N_hat + M_hat [a]` with `a = R1 (u - q_c)`: (2.3).
//! * The encoders sit on the motors (as on the PUMA): the joint angle the controller reads,
//!   `q_c`, is `theta`; the sender position is `T(q)` of the link angles.
//! * The model `M_hat, c_hat, g_hat, J_hat` is the true one with every mass, first moment,
//!   inertia tensor and rotor inertia multiplied by `1 + p/100`
//!   ([`RigidBodySetup::inertia_error_percent`], default 20: the thesis's `f = 1.2` of `U1`
//!   is the low-frequency gain `M^-1 M_hat`). Friction is not compensated.
//! * `f` is the joint friction of Robotics Toolbox's PUMA 560 at the link side
//!   ([`puma560_friction`]: viscous `B G^2`, Coulomb `|G| (Tc+ - Tc-)/2`), with the sign law
//!   smoothed to `tanh(theta' / v_s)`, `v_s` = [`COULOMB_SMOOTHING_RAD_S`]: the sign law's jump
//!   would make any fixed-step integrator first order.
//! * `sat` is the drive's torque limit with a DC motor's torque-speed line: the torque in the
//!   direction of motion falls from `tau_max` at rest to zero at the velocity limit `v_max`,
//!   `-tau_max <= sat(tau) <= tau_max`, `sat(tau) <= tau_max (1 - theta'/v_max)`,
//!   `sat(tau) >= -tau_max (1 + theta'/v_max)`; a joint driven by its motor alone cannot
//!   exceed `v_max`.
//! * The joint stops of the limiter `L_Q` act on the links as in [`crate::plant`].
//!
//! # The flexible mode
//!
//! With the computed torque cancelling the rigid body, one joint is `a -> q''` =
//! `(M_hat + J_hat)/(M + J) w_p^2 (1 + s d/k) / (s^2 + s d (J + m)/(J m) + w_p^2)`, `w_p^2 =
//! k (J + m)/(J m)`, `m = M_ii(q)`: the `U1` mode of Sec. 8.1.2 with the inertia factor
//! `f = 1 + p/100`. `k_i` and `d_i` are chosen at the design pose (the start of the scenario's
//! trajectory) so that `w_p^2 = a0` and `d (J + m)/(J m) = a1` of the `U1` mode
//! ([`U1Model::coefficients`]: 10 dB at 20 Hz by default). Away from the design pose `m`
//! changes and so does the mode; the off-diagonal terms of `M(q)` couple the joints.
//!
//! # The mode at the encoders
//!
//! The joint loop reads `theta`, the motor side: there `a -> theta''` is `(M_hat + J_hat)
//! (m s^2 + d s + k) / (J m s^2 + d (J + m) s + k (J + m))`, the same at low frequency but
//! with an antiresonance at `w_p sqrt(J / (J + m))` and, above the mode, the rotor alone
//! (gain `(M_hat + J_hat) / J`). For the waist (`m / J = 4.2` at the TC1 start) the
//! antiresonance is at 8.8 Hz and the response leads `U1`'s by up to 180 deg from there to
//! 30 Hz (`joint_loop::identify_plant`): outside the `U1` envelope. The rotor's Coulomb
//! friction damps it; without friction the complete system (with the sensor noise in the
//! loop) swings the waist at 16.7 Hz, a third of the 50 Hz rate, into the torque limit. The
//! link side, which places the sender, stays `U1`-like.
//!
//! # Start at rest
//!
//! [`RigidBodyPlant::equilibrium`]: the links at the start pose, the springs carrying
//! gravity, and the commanded acceleration that cancels the model's gravity error; the
//! engine starts the joint loop at the set point that commands it, so a held start point
//! stays where it is (as on the `U1` plant).
//!
//! # Integration
//!
//! Classical fourth-order Runge-Kutta with the step `h = substep / n`, `n = ceil(substep /
//! max_step_s)` ([`RigidBodySetup::max_step_s`], default 1 ms: 1 kHz at the thesis's 50 Hz x
//! 20 sub-steps). The computed torque and its saturation are evaluated once per plant
//! sub-step from the encoders (a 1 kHz digital joint controller) and held over it. The
//! fastest dynamics are the 20 Hz mode (`w h = 0.13`) and the smoothed Coulomb friction on
//! a rotor (`|lambda| h = 0.66` on joint 1), inside RK4's stability interval (`|lambda| h <
//! 2.78`); `tests/rigid_body_plant.rs` checks the step halving. The dynamics of each RK4
//! stage (bias torques, `M(q)`, its Cholesky factor) and the computed torque run in the
//! fixed-size [`Arm3`] (the general recursions of `DynamicChain` specialised to three
//! revolute joints, equal to rounding), the rest pose and the equilibrium in the general ones.
//!
//! # PUMA 600 kinematics, PUMA 560 dynamics
//!
//! The simulations use the PUMA 600 of thesis App. B in Craig's frames
//! (`ultrapose_kinematics::Puma600`); no inertial parameters of the PUMA 600 are published,
//! so the links are the PUMA 560's of Armstrong, Khatib and Burdick (1986), as Robotics
//! Toolbox ships them. The two arms have the same joint structure (waist, shoulder, elbow,
//! an elbow offset and a spherical wrist); the 560's lengths differ by under 1.1 mm (a2 =
//! 431.8 vs 432 mm, d3 = 150.05 vs 149 mm, a3 = 20.3 vs 20 mm, d4 = 431.8 vs 432 mm). Their
//! zero conventions differ: the toolbox's `alpha_1 = +90 deg` against Craig's `-90 deg`.
//! The 600's joints `q` are the 560's `q + (pi, pi, 0)` ([`PUMA600_TO_PUMA560_RAD`]): then
//! both put the wrist centre at the same place relative to the shoulder to 1.1 mm for every
//! `q` (tested), so gravity and inertia act on the same poses. The joint torques and `M(q)`
//! need no further change (the map is a shift of the joint variables). The wrist joints are
//! locked at zero; the base height (0.67 m) does not enter the dynamics.

use nalgebra::{DMatrix, Vector3};
use ultrapose_control::robustness::U1Model;
use ultrapose_dynamics::{
    Arm3, Arm3Angles, DynamicChain, DynamicsWorkspace, JointFriction, puma560_friction,
    puma560_positioning_arm, puma560_rotor_inertia_link_side,
};
use ultrapose_kinematics::JointLimits;

use crate::error::{Result, SimError};
use crate::plant::{JointPlant, PlantState};

/// Added to the PUMA 600's joint angles (Craig's frames, the simulations') to give the PUMA
/// 560's (the toolbox's frames), rad (module docs).
pub const PUMA600_TO_PUMA560_RAD: [f64; 3] = [std::f64::consts::PI, std::f64::consts::PI, 0.0];

/// Default rate scale `v_s` of the smoothed Coulomb friction `F_c tanh(theta' / v_s)`, rad/s
/// (link side; [`RigidBodySetup::coulomb_smoothing_rad_s`]). At 0.05 rad/s the friction
/// reaches 76 % of its level at 1/20 of a typical joint rate of 1 rad/s, and its stiffness on
/// joint 1's rotor stays inside RK4's stability interval at 1 kHz (module docs).
pub const COULOMB_SMOOTHING_RAD_S: f64 = 0.05;

/// Accepted range of [`RigidBodySetup::coulomb_smoothing_rad_s`], rad/s: below 1 mrad/s the
/// sign law is a step no fixed step resolves; above 1 rad/s (a typical joint rate) the
/// friction is a viscous law, not Coulomb's.
pub const COULOMB_SMOOTHING_RANGE_RAD_S: (f64, f64) = (1e-3, 1.0);

/// Largest `|lambda| h` the smoothed Coulomb friction may give on a rotor: the slope
/// `F_c / (v_s J)` at rest times the RK4 step, kept under RK4's real stability limit 2.78
/// with a margin (at the limit the error is no longer small, only bounded).
pub const MAX_FRICTION_STIFFNESS_STEP: f64 = 2.0;

/// The parameters of the physical joint loop (`[robot.rigid_body]` in a scenario).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodySetup {
    /// How much larger the computed-torque model's masses, first moments, inertia tensors
    /// and rotor inertias are than the arm's, percent (-50..100; thesis `U1`: 20).
    pub inertia_error_percent: f64,
    /// The first flexible mode: peak frequency (Hz) and height (dB) of `a -> q''` at the
    /// design pose (thesis Sec. 8.1.2: 20 Hz, 10 dB).
    pub mode: U1Model,
    /// Drive torque limits of joints 1-3, N m (link side).
    pub torque_limits_nm: [f64; 3],
    /// Joint velocity limits of joints 1-3, rad/s (zero torque at this rate).
    pub velocity_limits_rad_s: [f64; 3],
    /// Joint friction (the toolbox's PUMA 560 values; not compensated) on or off.
    pub friction: bool,
    /// Rate scale `v_s` of the smoothed Coulomb friction `F_c tanh(theta' / v_s)`, rad/s
    /// (link side; default [`COULOMB_SMOOTHING_RAD_S`]). Accepted: 1e-3..1 rad/s, and small
    /// enough a stiffness for RK4 at `max_step_s` ([`RigidBodySetup::validate`]).
    pub coulomb_smoothing_rad_s: f64,
    /// Largest RK4 step, s (1e-5..1e-3).
    pub max_step_s: f64,
}

/// Default drive torque limits, N m: the peak torques commonly quoted for the PUMA 560's
/// joints 1-3 (97.6, 186.4, 89.4 N m), rounded. An assumption of this simulation, not a
/// thesis value.
pub const DEFAULT_TORQUE_LIMITS_NM: [f64; 3] = [100.0, 190.0, 90.0];

/// Default joint velocity limits, rad/s: about 230 deg/s on every positioning joint, the
/// order of the PUMA 560's rated joint speeds. An assumption, not a thesis value.
pub const DEFAULT_VELOCITY_LIMITS_RAD_S: [f64; 3] = [4.0, 4.0, 4.0];

impl Default for RigidBodySetup {
    fn default() -> Self {
        Self {
            inertia_error_percent: 20.0,
            mode: U1Model {
                f: 1.0,
                g: 0.0,
                ..U1Model::default()
            },
            torque_limits_nm: DEFAULT_TORQUE_LIMITS_NM,
            velocity_limits_rad_s: DEFAULT_VELOCITY_LIMITS_RAD_S,
            friction: true,
            coulomb_smoothing_rad_s: COULOMB_SMOOTHING_RAD_S,
            max_step_s: 1e-3,
        }
    }
}

impl RigidBodySetup {
    /// With friction on, why the smoothed Coulomb friction is too stiff for RK4 at
    /// `max_step_s` (`F_c / (v_s J) h > `[`MAX_FRICTION_STIFFNESS_STEP`] on some joint), or
    /// `None`.
    pub fn friction_stiffness_error(&self) -> Option<String> {
        if !self.friction {
            return None;
        }
        let friction = puma560_friction();
        let rotor = puma560_rotor_inertia_link_side();
        let worst = (0..3)
            .map(|i| friction[i].coulomb / (self.coulomb_smoothing_rad_s * rotor[i]))
            .fold(0.0, f64::max);
        let step = worst * self.max_step_s;
        (step > MAX_FRICTION_STIFFNESS_STEP).then(|| {
            format!(
                "{} rad/s makes the Coulomb friction too stiff for RK4 steps of {} s \
                 (|lambda| h = {step:.2} > {MAX_FRICTION_STIFFNESS_STEP}): take it above {:.4} \
                 rad/s or lower max_step_s",
                self.coulomb_smoothing_rad_s,
                self.max_step_s,
                worst * self.coulomb_smoothing_rad_s * self.max_step_s
                    / MAX_FRICTION_STIFFNESS_STEP
            )
        })
    }

    /// Checks the ranges (scenario files are checked where the field is written).
    ///
    /// # Errors
    /// [`SimError::InvalidScenario`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, message: String| {
            Err(SimError::InvalidScenario { field, message })
        };
        let p = self.inertia_error_percent;
        if !(p.is_finite() && (-50.0..=100.0).contains(&p)) {
            return bad(
                "robot.rigid_body.inertia_error_percent",
                format!("{p} is outside the accepted range [-50, 100] %"),
            );
        }
        if let Err(e) = self.mode.validate() {
            return bad("robot.rigid_body.mode", e.to_string());
        }
        for (field, v) in [
            ("robot.rigid_body.torque_limits_nm", self.torque_limits_nm),
            (
                "robot.rigid_body.velocity_limits_rad_s",
                self.velocity_limits_rad_s,
            ),
        ] {
            if let Some(x) = v
                .iter()
                .find(|x| !(x.is_finite() && **x > 0.0 && **x <= 1e4))
            {
                return bad(
                    field,
                    format!("{x} is outside the accepted range (0, 10000]"),
                );
            }
        }
        let (lo, hi) = COULOMB_SMOOTHING_RANGE_RAD_S;
        let vs = self.coulomb_smoothing_rad_s;
        if !(vs.is_finite() && (lo..=hi).contains(&vs)) {
            return bad(
                "robot.rigid_body.coulomb_smoothing_rad_s",
                format!("{vs} is outside the accepted range [{lo}, {hi}] rad/s"),
            );
        }
        if let Some(message) = self.friction_stiffness_error() {
            return bad("robot.rigid_body.coulomb_smoothing_rad_s", message);
        }
        if !(self.max_step_s.is_finite() && (1e-5..=1e-3).contains(&self.max_step_s)) {
            return bad(
                "robot.rigid_body.max_step_s",
                format!(
                    "{} is outside the accepted range [1e-5, 1e-3] s",
                    self.max_step_s
                ),
            );
        }
        Ok(())
    }
}

/// The physical joint loop: arm, drives and computed-torque controller (module docs).
#[derive(Debug, Clone)]
pub struct RigidBodyPlant {
    arm: DynamicChain,
    model: DynamicChain,
    /// `arm` in fixed size, for the sub-steps.
    arm3: Arm3,
    /// `model` in fixed size, for the computed torque.
    model3: Arm3,
    rotor: [f64; 3],
    rotor_model: [f64; 3],
    stiffness: [f64; 3],
    damping: [f64; 3],
    friction: [JointFriction; 3],
    setup: RigidBodySetup,
    limits: JointLimits,
    substep_s: f64,
    rk4_steps: usize,
    /// `1 / v_s`, s/rad.
    inv_smoothing: f64,
}

/// The state of [`RigidBodyPlant`] with the scratch space of its dynamics (made once by
/// [`RigidBodyPlant::rest_state`]; stepping does not allocate).
#[derive(Debug, Clone)]
pub struct RigidBodyState {
    /// `(q, q', theta, theta')`: link angles (rad), link rates (rad/s), motor angles and
    /// rates in link units.
    pub x: [f64; 12],
    /// True when the limiter (a joint stop) acted during the last sub-step.
    pub limited: bool,
    /// True when a drive's torque was saturated during the last sub-step.
    pub saturated: bool,
    /// The last drive torques applied, N m.
    pub torque_nm: [f64; 3],
    ws_arm: DynamicsWorkspace,
    ws_model: DynamicsWorkspace,
}

impl RigidBodyState {
    /// The encoder angles `theta` the controller reads, rad.
    pub fn encoders(&self) -> Vector3<f64> {
        Vector3::new(self.x[6], self.x[7], self.x[8])
    }

    /// The link angles `q` that place the sender, rad.
    pub fn links(&self) -> Vector3<f64> {
        Vector3::new(self.x[0], self.x[1], self.x[2])
    }

    /// The link rates, rad/s.
    pub fn link_rates(&self) -> Vector3<f64> {
        Vector3::new(self.x[3], self.x[4], self.x[5])
    }
}

fn to560(q: &[f64]) -> [f64; 3] {
    std::array::from_fn(|i| q[i] + PUMA600_TO_PUMA560_RAD[i])
}

impl RigidBodyPlant {
    /// Builds the plant for a sub-step `substep_s` (s) with the joint box `limits`; the
    /// mode is tuned at `design_pose` (PUMA 600 joints, rad; module docs).
    ///
    /// # Errors
    /// [`SimError::InvalidScenario`] for a bad setup or sub-step; [`SimError::InvalidController`]
    /// when the dynamics cannot be evaluated at the design pose.
    pub fn new(
        setup: &RigidBodySetup,
        limits: JointLimits,
        substep_s: f64,
        design_pose: &Vector3<f64>,
    ) -> Result<Self> {
        setup.validate()?;
        if !(substep_s.is_finite() && substep_s > 0.0) {
            return Err(SimError::InvalidScenario {
                field: "controller.substeps",
                message: format!("sub-step {substep_s} s must be finite and > 0"),
            });
        }
        let dyn_err = |e: ultrapose_dynamics::DynamicsError| SimError::InvalidController {
            message: format!("rigid-body plant: {e}"),
        };
        let arm = puma560_positioning_arm([0.0; 3], [0.0; 3]).map_err(dyn_err)?;
        let factor = 1.0 + setup.inertia_error_percent / 100.0;
        let model = arm.with_scaled_inertia(factor).map_err(dyn_err)?;
        let reflected = puma560_rotor_inertia_link_side();
        let rotor: [f64; 3] = std::array::from_fn(|i| reflected[i]);
        let rotor_model = rotor.map(|j| j * factor);
        let toolbox = puma560_friction();
        let friction: [JointFriction; 3] = if setup.friction {
            std::array::from_fn(|i| toolbox[i])
        } else {
            [JointFriction::default(); 3]
        };
        let mut ws = arm.workspace();
        let mut m = DMatrix::zeros(3, 3);
        arm.inertia_matrix(&mut ws, &to560(design_pose.as_slice()), &mut m)
            .map_err(dyn_err)?;
        let (a0, a1) = setup.mode.coefficients();
        let mut stiffness = [0.0; 3];
        let mut damping = [0.0; 3];
        for i in 0..3 {
            // Two masses J, m: w_p^2 = k (J + m)/(J m), damping term d (J + m)/(J m).
            let reduced = rotor[i] * m[(i, i)] / (rotor[i] + m[(i, i)]);
            stiffness[i] = a0 * reduced;
            damping[i] = a1 * reduced;
        }
        let rk4_steps = (substep_s / setup.max_step_s * (1.0 - 1e-12))
            .ceil()
            .max(1.0) as usize;
        Ok(Self {
            arm3: Arm3::new(&arm).map_err(dyn_err)?,
            model3: Arm3::new(&model).map_err(dyn_err)?,
            arm,
            model,
            rotor,
            rotor_model,
            stiffness,
            damping,
            friction,
            setup: *setup,
            limits,
            substep_s,
            rk4_steps,
            inv_smoothing: 1.0 / setup.coulomb_smoothing_rad_s,
        })
    }

    /// Sub-step length, s.
    pub fn substep_s(&self) -> f64 {
        self.substep_s
    }

    /// RK4 steps per sub-step.
    pub fn rk4_steps(&self) -> usize {
        self.rk4_steps
    }

    /// The drive-train stiffnesses `k_i` (N m/rad) and dampings `d_i` (N m s/rad).
    pub fn drive_train(&self) -> ([f64; 3], [f64; 3]) {
        (self.stiffness, self.damping)
    }

    /// The arm (true dynamics, PUMA 560 joint variables).
    pub fn arm(&self) -> &DynamicChain {
        &self.arm
    }

    /// A state at rest with the links at `q` (PUMA 600 joints, rad): the springs carry the
    /// gravity torques `g(q)`, so the motors sit at `theta = q + g(q)/k`.
    pub fn rest_state(&self, q: &Vector3<f64>) -> RigidBodyState {
        let mut state = RigidBodyState {
            x: [0.0; 12],
            limited: false,
            saturated: false,
            torque_nm: [0.0; 3],
            ws_arm: self.arm.workspace(),
            ws_model: self.model.workspace(),
        };
        let mut g = [0.0; 3];
        if self
            .arm
            .gravity_torques(&mut state.ws_arm, &to560(q.as_slice()), &mut g)
            .is_err()
        {
            g = [0.0; 3];
        }
        for i in 0..3 {
            state.x[i] = q[i];
            state.x[6 + i] = q[i] + g[i] / self.stiffness[i];
            state.torque_nm[i] = g[i];
        }
        state
    }

    /// The static equilibrium with the links at `q` (PUMA 600 joints, rad): the state of
    /// [`RigidBodyPlant::rest_state`] (springs carrying `g(q)`, motors at `theta = q +
    /// g(q)/k`) and the commanded acceleration `a*` under which the computed torque (2.3)
    /// holds it, `(M_hat(theta) + J_hat) a* + g_hat(theta) = g(q)` (rad/s^2). With the
    /// model's inertia off by `p` percent, `g_hat = (1 + p/100) g` at the same pose, so `a*`
    /// is what the joint loop must command to cancel the over- (or under-) compensation of
    /// gravity: the static error of a PD joint loop. The joint loop started with this
    /// acceleration (and its regulator at the set point that gives it) starts at rest, as the
    /// thesis's plant does. `a* = 0` when the model cannot be evaluated or the drive limits
    /// cannot hold the arm (then the run starts with the transient the limits allow).
    pub fn equilibrium(&self, q: &Vector3<f64>) -> (RigidBodyState, Vector3<f64>) {
        let mut state = self.rest_state(q);
        let theta = to560(&state.x[6..9]);
        let mut g_hat = [0.0; 3];
        let mut m_hat = DMatrix::zeros(3, 3);
        let ok = self
            .model
            .gravity_torques(&mut state.ws_model, &theta, &mut g_hat)
            .and_then(|()| {
                self.model
                    .inertia_matrix(&mut state.ws_model, &theta, &mut m_hat)
            })
            .is_ok();
        let mut m = nalgebra::Matrix3::zeros();
        let mut rhs = Vector3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = m_hat[(i, j)];
            }
            m[(i, i)] += self.rotor_model[i];
            rhs[i] = state.torque_nm[i] - g_hat[i];
        }
        let holds = (0..3).all(|i| state.torque_nm[i].abs() <= self.setup.torque_limits_nm[i]);
        match m.cholesky().map(|c| c.solve(&rhs)) {
            Some(a) if ok && holds && a.iter().all(|v| v.is_finite()) => (state, a),
            _ => (state, Vector3::zeros()),
        }
    }

    /// The computed torque (2.3) for the commanded accelerations `a` at the encoder state of
    /// `x`, before saturation, N m; `links` are the angles of the links `q` of `x`, from which
    /// those of the encoders `theta` are moved by angle addition (the springs' deflection is a
    /// few mrad). `None` when the model cannot be evaluated.
    fn computed_torque(
        &self,
        x: &[f64; 12],
        links: &Arm3Angles,
        a: &Vector3<f64>,
    ) -> Option<[f64; 3]> {
        let theta = self.model3.angles_near(links, &to560(&x[6..9])).ok()?;
        let rate = [x[9], x[10], x[11]];
        // N_hat = c_hat + g_hat; then M_hat a added.
        let mut tau = self.model3.rnea_at(&theta, &rate, &[a.x, a.y, a.z]).ok()?;
        for i in 0..3 {
            tau[i] += self.rotor_model[i] * a[i];
        }
        Some(tau)
    }

    /// The drive limits (module docs) at motor rate `rate`.
    fn saturate(&self, i: usize, tau: f64, rate: f64) -> (f64, bool) {
        let t_max = self.setup.torque_limits_nm[i];
        let v_max = self.setup.velocity_limits_rad_s[i];
        let hi = t_max.min(t_max * (1.0 - rate / v_max));
        let lo = (-t_max).max(-t_max * (1.0 + rate / v_max));
        let out = tau.clamp(lo.min(hi), hi.max(lo));
        (out, out != tau)
    }

    /// The state derivative with the drive torques `tau` held; `links` are the angles of the
    /// links `q` of `x` ([`Arm3::angles`] of `to560(q)`). `None` when the dynamics fail (a
    /// non-finite state).
    fn derivative(
        &self,
        x: &[f64; 12],
        links: &Arm3Angles,
        tau: &[f64; 3],
        dx: &mut [f64; 12],
    ) -> Option<()> {
        let mut spring = [0.0; 3];
        for i in 0..3 {
            spring[i] =
                self.stiffness[i] * (x[6 + i] - x[i]) + self.damping[i] * (x[9 + i] - x[3 + i]);
        }
        let qdd = self
            .arm3
            .forward_dynamics_at(links, &[x[3], x[4], x[5]], &spring)
            .ok()?;
        for i in 0..3 {
            let w = x[9 + i];
            let f = &self.friction[i];
            let friction = f.viscous * w + f.coulomb * (w * self.inv_smoothing).tanh();
            dx[i] = x[3 + i];
            dx[3 + i] = qdd[i];
            dx[6 + i] = w;
            dx[9 + i] = (tau[i] - spring[i] - friction) / self.rotor[i];
        }
        Some(())
    }

    /// Advances one sub-step with the commanded accelerations `a` (rad/s^2) held: computed
    /// torque and saturation from the encoders, `rk4_steps` RK4 steps, then the joint stops.
    /// A failure of the dynamics (a state that is no longer finite) leaves NaN in the state,
    /// which the engine reports as a diverged loop.
    pub fn step(&self, state: &mut RigidBodyState, a: &Vector3<f64>) {
        // The links' angles at the start, shared by the encoders' (computed torque) and the
        // first RK4 stage; the other stages move them by angle addition.
        let start = self.arm3.angles(&to560(&state.x[0..3])).ok();
        let mut tau = start
            .and_then(|links| self.computed_torque(&state.x, &links, a))
            .unwrap_or([f64::NAN; 3]);
        let mut saturated = false;
        for (i, t) in tau.iter_mut().enumerate() {
            let (v, s) = self.saturate(i, *t, state.x[9 + i]);
            *t = v;
            saturated |= s;
        }
        state.saturated = saturated;
        state.torque_nm = tau;
        let h = self.substep_s / self.rk4_steps as f64;
        let x = &mut state.x;
        for n in 0..self.rk4_steps {
            let (mut k1, mut k2, mut k3, mut k4) = ([0.0; 12], [0.0; 12], [0.0; 12], [0.0; 12]);
            let mut tmp = [0.0; 12];
            let ok = (|| {
                let base = match (n, start) {
                    (0, Some(links)) => links,
                    _ => self.arm3.angles(&to560(&x[0..3])).ok()?,
                };
                let near = |y: &[f64; 12]| self.arm3.angles_near(&base, &to560(&y[0..3])).ok();
                self.derivative(x, &base, &tau, &mut k1)?;
                for j in 0..12 {
                    tmp[j] = x[j] + 0.5 * h * k1[j];
                }
                self.derivative(&tmp, &near(&tmp)?, &tau, &mut k2)?;
                for j in 0..12 {
                    tmp[j] = x[j] + 0.5 * h * k2[j];
                }
                self.derivative(&tmp, &near(&tmp)?, &tau, &mut k3)?;
                for j in 0..12 {
                    tmp[j] = x[j] + h * k3[j];
                }
                self.derivative(&tmp, &near(&tmp)?, &tau, &mut k4)
            })();
            if ok.is_none() {
                *x = [f64::NAN; 12];
                break;
            }
            for j in 0..12 {
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        let mut limited = false;
        for i in 0..3 {
            let (lo, hi) = (self.limits.lower()[i], self.limits.upper()[i]);
            let q = state.x[i];
            if q < lo || q > hi {
                limited = true;
                state.x[i] = q.clamp(lo, hi);
                let rate = state.x[3 + i];
                if (q < lo && rate < 0.0) || (q > hi && rate > 0.0) {
                    state.x[3 + i] = 0.0;
                }
            }
        }
        state.limited = limited;
    }
}

/// The plant a simulation runs on: the thesis's `U1` plant or the physical joint loop.
#[derive(Debug, Clone)]
// One per simulation, made once: the size of the U1 variant costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Plant {
    /// `U1`, double integrators, limiter (thesis Fig. 3.6; [`JointPlant`]).
    U1(JointPlant),
    /// Rigid-body arm, flexible drives, computed torque ([`RigidBodyPlant`]).
    RigidBody(Box<RigidBodyPlant>),
}

/// The state of a [`Plant`].
#[derive(Debug, Clone)]
pub enum AnyPlantState {
    /// Of [`Plant::U1`].
    U1(PlantState),
    /// Of [`Plant::RigidBody`].
    RigidBody(Box<RigidBodyState>),
}

impl Plant {
    /// A state at rest at joints `q`.
    pub fn rest_state(&self, q: &Vector3<f64>) -> AnyPlantState {
        match self {
            Plant::U1(p) => AnyPlantState::U1(p.rest_state(q)),
            Plant::RigidBody(p) => AnyPlantState::RigidBody(Box::new(p.rest_state(q))),
        }
    }

    /// The static equilibrium at joints `q` and the commanded acceleration that holds it
    /// ([`RigidBodyPlant::equilibrium`]; for `U1` the rest state and zero).
    pub fn equilibrium(&self, q: &Vector3<f64>) -> (AnyPlantState, Vector3<f64>) {
        match self {
            Plant::U1(p) => (AnyPlantState::U1(p.rest_state(q)), Vector3::zeros()),
            Plant::RigidBody(p) => {
                let (s, a) = p.equilibrium(q);
                (AnyPlantState::RigidBody(Box::new(s)), a)
            }
        }
    }

    /// Advances one sub-step with the commanded accelerations `u` (rad/s^2) held. A state of
    /// the other kind is left unchanged.
    pub fn step(&self, state: &mut AnyPlantState, u: &Vector3<f64>) {
        match (self, state) {
            (Plant::U1(p), AnyPlantState::U1(s)) => p.step(s, u),
            (Plant::RigidBody(p), AnyPlantState::RigidBody(s)) => p.step(s, u),
            _ => {}
        }
    }
}

impl AnyPlantState {
    /// The joint angles the controller measures `q_c`, rad (the encoders).
    pub fn joints(&self) -> Vector3<f64> {
        match self {
            AnyPlantState::U1(s) => s.joints(),
            AnyPlantState::RigidBody(s) => s.encoders(),
        }
    }

    /// The joint angles that place the sender, rad (the links; for `U1` the same as
    /// [`AnyPlantState::joints`]).
    pub fn link_joints(&self) -> Vector3<f64> {
        match self {
            AnyPlantState::U1(s) => s.joints(),
            AnyPlantState::RigidBody(s) => s.links(),
        }
    }

    /// The rates of [`AnyPlantState::joints`], rad/s.
    pub fn encoder_rates(&self) -> Vector3<f64> {
        match self {
            AnyPlantState::U1(s) => s.joint_rates(),
            AnyPlantState::RigidBody(s) => Vector3::new(s.x[9], s.x[10], s.x[11]),
        }
    }

    /// The rates of [`AnyPlantState::link_joints`], rad/s.
    pub fn link_rates(&self) -> Vector3<f64> {
        match self {
            AnyPlantState::U1(s) => s.joint_rates(),
            AnyPlantState::RigidBody(s) => s.link_rates(),
        }
    }

    /// True when the limiter acted during the last sub-step.
    pub fn limited(&self) -> bool {
        match self {
            AnyPlantState::U1(s) => s.limited,
            AnyPlantState::RigidBody(s) => s.limited,
        }
    }

    /// True when a drive's torque was saturated during the last sub-step (never for `U1`).
    pub fn saturated(&self) -> bool {
        match self {
            AnyPlantState::U1(_) => false,
            AnyPlantState::RigidBody(s) => s.saturated,
        }
    }
}
