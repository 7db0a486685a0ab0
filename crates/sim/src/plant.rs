//! The plant of thesis Fig. 3.6: the commanded joint accelerations pass the uncertainty `U1`
//! ([`U1Model`]: inertia-error matrix and the 20 Hz flexible mode), the double integrators and the
//! limiter `L_Q`; the true kinematics `T` maps the joints to the sender position.
//!
//! The computational delay and the zero-order hold are the engine's business (it applies the
//! acceleration computed at tick `k` during `[t_{k+1}, t_{k+2})`). The continuous part is
//! linear between limiter events and integrated exactly: each joint is the 4-state system
//!
//! ```text
//! x = (m, m', q, q'),   m'' = a0 (v - m) - a1 m',   q'' = m,   v = (M u)_i
//! ```
//!
//! discretized once by zero-order hold over the sub-step (matrix exponential, `ultrapose-lti`).
//! Without `U1` the state is the bare double integrator `q'' = u`.

use nalgebra::{DMatrix, Matrix3, Matrix4, Vector3, Vector4};
use ultrapose_control::robustness::U1Model;
use ultrapose_kinematics::JointLimits;
use ultrapose_lti::{Method, StateSpace, TimeBase, c2d_ss};

use crate::error::Result;

/// Joint-space plant: exact sub-step propagation of three identical joints.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPlant {
    ad: Matrix4<f64>,
    bd: Vector4<f64>,
    inertia: Matrix3<f64>,
    limits: JointLimits,
    substep_s: f64,
}

/// The plant's state: per joint `(m, m', q, q')` as the columns of a 4 x 3 matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantState {
    /// Column `i` is joint `i`'s `(m, m', q, q')`; rad/s^2, rad/s^3, rad, rad/s.
    pub x: nalgebra::Matrix4x3<f64>,
    /// True when the limiter acted during the last sub-step.
    pub limited: bool,
}

impl PlantState {
    /// The joint positions `q_c`, rad.
    pub fn joints(&self) -> Vector3<f64> {
        self.x.row(2).transpose()
    }

    /// The joint rates, rad/s.
    pub fn joint_rates(&self) -> Vector3<f64> {
        self.x.row(3).transpose()
    }
}

impl JointPlant {
    /// Builds the plant for a sub-step `substep_s` (s), with `U1` or without (`None`: the
    /// nominal double integrators), and the joint box of the limiter.
    ///
    /// # Errors
    /// From the discretization (non-finite coefficients, non-positive sub-step).
    pub fn new(uncertainty: Option<&U1Model>, limits: JointLimits, substep_s: f64) -> Result<Self> {
        let (a, b, inertia) = match uncertainty {
            Some(u) => {
                let (a0, a1) = u.coefficients();
                #[rustfmt::skip]
                let a = DMatrix::from_row_slice(4, 4, &[
                    0.0, 1.0, 0.0, 0.0,
                    -a0, -a1, 0.0, 0.0,
                    0.0, 0.0, 0.0, 1.0,
                    1.0, 0.0, 0.0, 0.0,
                ]);
                (
                    a,
                    DMatrix::from_column_slice(4, 1, &[0.0, a0, 0.0, 0.0]),
                    Matrix3::new(u.f, u.g, u.g, u.g, u.f, u.g, u.g, u.g, u.f),
                )
            }
            None => {
                // The mode states stay at zero; the input drives q'' directly.
                let mut a = DMatrix::zeros(4, 4);
                a[(2, 3)] = 1.0;
                (
                    a,
                    DMatrix::from_column_slice(4, 1, &[0.0, 0.0, 0.0, 1.0]),
                    Matrix3::identity(),
                )
            }
        };
        let sys = StateSpace::new(
            a,
            b,
            DMatrix::zeros(1, 4),
            DMatrix::zeros(1, 1),
            TimeBase::Continuous,
        )?;
        let d = c2d_ss(&sys, substep_s, Method::ZeroOrderHold)?;
        Ok(Self {
            ad: Matrix4::from_iterator(d.a.iter().copied()),
            bd: Vector4::from_iterator(d.b.iter().copied()),
            inertia,
            limits,
            substep_s,
        })
    }

    /// Sub-step length, s.
    pub fn substep_s(&self) -> f64 {
        self.substep_s
    }

    /// A state at rest at joints `q` (inside the limits).
    pub fn rest_state(&self, q: &Vector3<f64>) -> PlantState {
        let mut x = nalgebra::Matrix4x3::zeros();
        x.set_row(2, &q.transpose());
        PlantState { x, limited: false }
    }

    /// Advances one sub-step with the commanded accelerations `u` (rad/s^2) held, then
    /// applies the limiter: a joint beyond its box is put on the boundary and its rate into
    /// the boundary is zeroed (the joint hits its stop).
    pub fn step(&self, state: &mut PlantState, u: &Vector3<f64>) {
        let v = self.inertia * u;
        let mut limited = false;
        for i in 0..3 {
            let col = self.ad * state.x.column(i) + self.bd * v[i];
            state.x.set_column(i, &col);
            let (lo, hi) = (self.limits.lower()[i], self.limits.upper()[i]);
            let q = state.x[(2, i)];
            if q < lo || q > hi {
                limited = true;
                state.x[(2, i)] = q.clamp(lo, hi);
                let rate = state.x[(3, i)];
                if (q < lo && rate < 0.0) || (q > hi && rate > 0.0) {
                    state.x[(3, i)] = 0.0;
                }
            }
        }
        state.limited = limited;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_u1(g: f64) -> U1Model {
        U1Model {
            g,
            ..U1Model::default()
        }
    }

    #[test]
    fn mode_has_a_10_db_peak_at_20_hz() {
        // Thesis Sec. 8.1.2: resonance peak of 10 dB at 20 Hz. Check |G(jw)| on a fine grid.
        let (a0, a1) = thesis_u1(0.1).coefficients();
        let gain = |f: f64| {
            let w = std::f64::consts::TAU * f;
            a0 / ((a0 - w * w).powi(2) + (a1 * w).powi(2)).sqrt()
        };
        let (f_peak, g_peak) = (1000..3000)
            .map(|k| k as f64 * 0.01)
            .map(|f| (f, gain(f)))
            .fold((0.0, 0.0), |b, x| if x.1 > b.1 { x } else { b });
        // Grid resolution 0.01 Hz; the peak value is flat to 1e-6 dB there.
        assert!((f_peak - 20.0f64).abs() <= 0.01, "{f_peak}");
        assert!((20.0 * g_peak.log10() - 10.0).abs() < 1e-4, "{g_peak}");
    }

    #[test]
    fn double_integrator_is_integrated_exactly() {
        // With u constant the exact solution is q = q0 + u t^2 / 2.
        let plant = JointPlant::new(None, JointLimits::unlimited(3), 1e-3).unwrap();
        let mut s = plant.rest_state(&Vector3::new(0.1, 0.2, 0.3));
        let u = Vector3::new(1.0, -2.0, 0.5);
        for _ in 0..1000 {
            plant.step(&mut s, &u);
        }
        let expected = Vector3::new(0.1, 0.2, 0.3) + u * 0.5;
        assert!((s.joints() - expected).amax() < 1e-12, "{}", s.joints());
        assert!((s.joint_rates() - u).amax() < 1e-12);
    }

    #[test]
    fn flexible_mode_has_unit_dc_gain_with_inertia_error() {
        // After the mode settles, q'' = f u on the diagonal (g = 0): check the rate slope.
        let u1 = thesis_u1(0.0);
        let plant = JointPlant::new(Some(&u1), JointLimits::unlimited(3), 1e-3).unwrap();
        let mut s = plant.rest_state(&Vector3::zeros());
        let u = Vector3::new(1.0, 0.0, 0.0);
        for _ in 0..2000 {
            plant.step(&mut s, &u);
        }
        let rate0 = s.joint_rates()[0];
        for _ in 0..1000 {
            plant.step(&mut s, &u);
        }
        // Mode time constant 1/(zeta w_n) = 48 ms: after 2 s its transient is < 1e-15.
        assert!(((s.joint_rates()[0] - rate0) - 1.2).abs() < 1e-9);
        assert_eq!(s.joints()[1], 0.0);
    }

    #[test]
    fn limiter_stops_the_joint_at_its_box() {
        let limits = JointLimits::new(vec![-1.0, -1.0, -1.0], vec![1.0, 1.0, 1.0]).unwrap();
        let plant = JointPlant::new(None, limits, 1e-3).unwrap();
        let mut s = plant.rest_state(&Vector3::new(0.9, 0.0, 0.0));
        for _ in 0..2000 {
            plant.step(&mut s, &Vector3::new(1.0, 0.0, 0.0));
        }
        assert_eq!(s.joints()[0], 1.0);
        assert_eq!(s.joint_rates()[0], 0.0);
        assert!(s.limited);
    }
}
