//! Discrete SISO filters with explicit state, direct form II transposed.

use crate::error::{LtiError, Result};
use crate::tf::TransferFunction;

/// A discrete filter `H(z) = (b0 z^n + ... + bn) / (z^n + a1 z^(n-1) + ... + an)`, i.e.
/// `y[k] = b0 u[k] + ... + bn u[k-n] - a1 y[k-1] - ... - an y[k-n]`, realized in direct form II
/// transposed.
///
/// Parameters are immutable; the state lives in a separate [`FilterState`] that the caller
/// owns (the convention of the workspace: `fn step(&self, state, input) -> output`).
/// [`DiscreteFilter::step`] does not allocate.
///
/// Inputs/outputs: one sample `u[k]` in, `y[k]` out, at the filter's sample period.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteFilter {
    b: Vec<f64>,
    a: Vec<f64>,
    sample_period_s: f64,
}

/// The `n` delay registers of a [`DiscreteFilter`].
#[derive(Debug, Clone, PartialEq)]
pub struct FilterState {
    z: Vec<f64>,
}

impl FilterState {
    /// The registers (for inspection and checkpointing).
    pub fn registers(&self) -> &[f64] {
        &self.z
    }

    /// Resets to zero.
    pub fn reset(&mut self) {
        self.z.iter_mut().for_each(|v| *v = 0.0);
    }
}

impl DiscreteFilter {
    /// From a proper discrete transfer function (normalized internally).
    pub fn from_tf(tf: &TransferFunction) -> Result<Self> {
        let Some(ts) = tf.timebase().sample_period_s() else {
            return Err(LtiError::WrongTimebase {
                operation: "DiscreteFilter::from_tf",
                expected: "discrete",
                found: tf.timebase(),
            });
        };
        if !tf.is_proper() {
            return Err(LtiError::Improper {
                num_degree: tf.num().degree(),
                den_degree: tf.den().degree(),
            });
        }
        let tf = tf.normalized();
        let n = tf.den().degree();
        let a: Vec<f64> = (0..=n).map(|i| tf.den().coeff(n - i)).collect();
        let b: Vec<f64> = (0..=n).map(|i| tf.num().coeff(n - i)).collect();
        Ok(DiscreteFilter {
            b,
            a,
            sample_period_s: ts,
        })
    }

    /// Filter order `n`.
    pub fn order(&self) -> usize {
        self.a.len() - 1
    }

    /// Sample period in seconds.
    pub fn sample_period_s(&self) -> f64 {
        self.sample_period_s
    }

    /// A zero state of the right size (the only allocation).
    pub fn new_state(&self) -> FilterState {
        FilterState {
            z: vec![0.0; self.order()],
        }
    }

    /// The state in which a constant input `u` produces the constant output `H(1) u`
    /// (start a loop in equilibrium).
    ///
    /// [`LtiError::InfiniteDcGain`] for a pole at `z = 1` to working precision: the
    /// denominator's value at 1, `sum a_i`, within the rounding-error bound of computing it,
    /// `gamma_2n sum |a_i|` (the test of [`crate::Poly::vanishes_at`]). A denominator that is
    /// merely small at 1, e.g. `(1 - zc)^2 ~ 1.6e-14` for a 1e-6 Hz design at 50 Hz, has a
    /// finite DC gain.
    pub fn steady_state(&self, u: f64) -> Result<FilterState> {
        let n = self.order();
        // Descending order: the same operations as Horner's rule at z = 1.
        let asum: f64 = self.a.iter().sum();
        let bsum: f64 = self.b.iter().sum();
        let abs_sum: f64 = self.a.iter().map(|v| v.abs()).sum();
        if asum.abs() <= crate::poly::gamma(2 * n) * abs_sum {
            return Err(LtiError::InfiniteDcGain);
        }
        let y = bsum / asum * u;
        let mut z = vec![0.0; n];
        for i in (0..n).rev() {
            let next = if i + 1 < n { z[i + 1] } else { 0.0 };
            z[i] = self.b[i + 1] * u - self.a[i + 1] * y + next;
        }
        Ok(FilterState { z })
    }

    /// One sample: returns `y[k]` for input `u[k]` and advances the state.
    ///
    /// # Panics
    /// If `state` was made for a filter of another order (programmer error).
    #[inline]
    pub fn step(&self, state: &mut FilterState, u: f64) -> f64 {
        let n = self.order();
        assert_eq!(state.z.len(), n, "FilterState of the wrong order");
        if n == 0 {
            return self.b[0] * u;
        }
        let y = self.b[0] * u + state.z[0];
        for i in 0..n - 1 {
            state.z[i] = self.b[i + 1] * u + state.z[i + 1] - self.a[i + 1] * y;
        }
        state.z[n - 1] = self.b[n] * u - self.a[n] * y;
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly::Poly;

    #[test]
    fn impulse_response_matches_difference_equation() {
        // H = (z + 0.5) / (z^2 - 0.9 z + 0.2): y[k] = u[k-1] + 0.5 u[k-2] + 0.9 y[k-1] - 0.2 y[k-2].
        let tf = TransferFunction::discrete(&[1.0, 0.5], &[1.0, -0.9, 0.2], 0.1).unwrap();
        let f = DiscreteFilter::from_tf(&tf).unwrap();
        let mut s = f.new_state();
        let u: Vec<f64> = (0..20)
            .map(|k| if k == 0 { 1.0 } else { (k as f64).sin() })
            .collect();
        let mut y_ref = [0.0; 20];
        for k in 0..20 {
            let um1 = if k >= 1 { u[k - 1] } else { 0.0 };
            let um2 = if k >= 2 { u[k - 2] } else { 0.0 };
            let ym1 = if k >= 1 { y_ref[k - 1] } else { 0.0 };
            let ym2 = if k >= 2 { y_ref[k - 2] } else { 0.0 };
            y_ref[k] = um1 + 0.5 * um2 + 0.9 * ym1 - 0.2 * ym2;
        }
        for k in 0..20 {
            let y = f.step(&mut s, u[k]);
            assert!((y - y_ref[k]).abs() < 1e-13, "k = {k}");
        }
    }

    #[test]
    fn steady_state_of_a_very_slow_filter_and_of_an_integrator() {
        // Hm = t0 (Ts^2/2)(z + 1) / (z (z - zc)^2) for a 1e-6 Hz bandwidth at 50 Hz:
        // Am(1) = (1 - zc)^2 ~ 1.6e-14 is small but not zero; t0 = Am(1)/B(1) as in the
        // design, so num(1) and den(1) come from the same stored coefficients and the DC gain
        // is 1 to a few ulps. The double pole at 1 - 1.3e-7 amplifies the state's rounding
        // only slowly: 1e-10 over 20 samples is generous.
        let ts = 0.02;
        let zc = (-2.0 * std::f64::consts::PI * 1e-6 * ts).exp();
        let am = &Poly::monomial(1) * &Poly::from_roots(&[zc, zc]);
        let b = Poly::from_descending(&[ts * ts / 2.0, ts * ts / 2.0]);
        let t0 = am.eval(1.0) / b.eval(1.0);
        let hm = TransferFunction::new(b.scale(t0), am, crate::tf::TimeBase::discrete(ts).unwrap())
            .unwrap();
        assert!((hm.dc_gain().unwrap() - 1.0).abs() < 1e-12);
        let f = DiscreteFilter::from_tf(&hm).unwrap();
        let mut s = f.steady_state(0.7).unwrap();
        for _ in 0..20 {
            assert!((f.step(&mut s, 0.7) - 0.7).abs() < 1e-10);
        }
        // Integrators (exact, and formed with rounding) have no steady state.
        for den in [Poly::from_roots(&[1.0]), Poly::from_roots(&[0.3, 1.0, 0.7])] {
            let tf = TransferFunction::new(
                Poly::constant(1.0),
                den,
                crate::tf::TimeBase::discrete(ts).unwrap(),
            )
            .unwrap();
            let f = DiscreteFilter::from_tf(&tf).unwrap();
            assert_eq!(f.steady_state(1.0), Err(LtiError::InfiniteDcGain));
            assert_eq!(tf.dc_gain(), Err(LtiError::InfiniteDcGain));
        }
    }

    #[test]
    fn steady_state_start() {
        let tf = TransferFunction::discrete(&[0.3, 0.1], &[1.0, -0.6], 0.1).unwrap();
        let f = DiscreteFilter::from_tf(&tf).unwrap();
        let mut s = f.steady_state(2.0).unwrap();
        for _ in 0..5 {
            assert!((f.step(&mut s, 2.0) - 2.0).abs() < 1e-14);
        }
    }
}
