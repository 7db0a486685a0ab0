//! Joint limits and the limiter `L_Q` of thesis Sec. 2.1.3.

use std::f64::consts::TAU;

use crate::error::{KinematicsError, Result};

/// The joint box `Q = prod [a_i, b_i]` (thesis Sec. 2.1.3): one closed interval per joint,
/// radians for revolute and metres for prismatic joints.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointLimits {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl JointLimits {
    /// Builds the box from lower and upper bounds.
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] when the lengths differ, a bound is NaN, or a lower
    /// bound exceeds its upper bound (infinite bounds are allowed: an unlimited joint).
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        if lower.len() != upper.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "limits".into(),
                message: format!(
                    "{} lower but {} upper bounds; give one pair per joint",
                    lower.len(),
                    upper.len()
                ),
            });
        }
        for (i, (&lo, &hi)) in lower.iter().zip(&upper).enumerate() {
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(KinematicsError::InvalidParameter {
                    field: format!("limits[{i}]"),
                    message: format!("need lower <= upper (not NaN), got [{lo}, {hi}]"),
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// A box with no limits on `n` joints.
    pub fn unlimited(n: usize) -> Self {
        Self {
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
        }
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.lower.len()
    }

    /// True for a box over zero joints.
    pub fn is_empty(&self) -> bool {
        self.lower.is_empty()
    }

    /// Lower bounds (rad or m).
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper bounds (rad or m).
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// True when every joint lies in its interval.
    pub fn contains(&self, q: &[f64]) -> bool {
        q.len() == self.len()
            && q.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(v, (lo, hi))| lo <= v && v <= hi)
    }

    /// The limiter `L_Q(q) = argmin_{p in Q} ||p - q||` (thesis Sec. 2.1.3), in place.
    ///
    /// For a box the Euclidean projection is the per-joint clamp. Returns true when any joint
    /// was clamped (the limiter acted, which a controller with an integrator must know to
    /// avoid windup, Sec. 3.1).
    ///
    /// # Panics
    /// When `q.len()` differs from the number of joints (a programmer error).
    pub fn limit_in_place(&self, q: &mut [f64]) -> bool {
        assert_eq!(
            q.len(),
            self.len(),
            "joint vector length must match the limits"
        );
        let mut acted = false;
        for (v, (&lo, &hi)) in q.iter_mut().zip(self.lower.iter().zip(&self.upper)) {
            let clamped = v.clamp(lo, hi);
            acted |= clamped != *v;
            *v = clamped;
        }
        acted
    }

    /// Checks `q` against the box.
    ///
    /// # Errors
    /// [`KinematicsError::JointLimit`] naming the first joint outside, or
    /// [`KinematicsError::JointCount`].
    pub fn check(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.len() {
            return Err(KinematicsError::JointCount {
                expected: self.len(),
                got: q.len(),
            });
        }
        for (i, (&v, (&lo, &hi))) in q.iter().zip(self.lower.iter().zip(&self.upper)).enumerate() {
            if !(lo <= v && v <= hi) {
                return Err(KinematicsError::JointLimit {
                    joint: i + 1,
                    value: v,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        Ok(())
    }

    /// Moves revolute joint `i` (0-based) by whole turns into its interval. An angle already
    /// inside is returned unchanged (for IK the closed form's principal angle is kept, so a
    /// solution near q = 0 stays there); otherwise the representative `angle + 2 pi k`
    /// nearest to the middle of the interval that fits (with infinite bounds, nearest to 0).
    ///
    /// # Errors
    /// [`KinematicsError::JointLimit`] when no angle `angle + 2 pi k` lies inside.
    pub fn wrap_into(&self, i: usize, angle: f64) -> Result<f64> {
        let (lo, hi) = (self.lower[i], self.upper[i]);
        if lo <= angle && angle <= hi {
            return Ok(angle);
        }
        let centre = if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        };
        let k = ((centre - angle) / TAU).round();
        for candidate in [
            angle + k * TAU,
            angle + (k - 1.0) * TAU,
            angle + (k + 1.0) * TAU,
        ] {
            if lo <= candidate && candidate <= hi {
                return Ok(candidate);
            }
        }
        Err(KinematicsError::JointLimit {
            joint: i + 1,
            value: angle,
            lower: lo,
            upper: hi,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiter_is_the_euclidean_projection() {
        let limits = JointLimits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).unwrap();
        let mut q = [1.5, -0.5];
        assert!(limits.limit_in_place(&mut q));
        assert_eq!(q, [1.0, 0.0]);
        let mut inside = [0.3, 1.0];
        assert!(!limits.limit_in_place(&mut inside));
        assert_eq!(inside, [0.3, 1.0]);
    }

    #[test]
    fn rejects_inverted_and_nan_bounds() {
        assert!(JointLimits::new(vec![1.0], vec![0.0]).is_err());
        // Field paths count from 0, as the setup files' (the second pair is limits[1]).
        let e = JointLimits::new(vec![0.0, 1.0], vec![1.0, 0.0]).unwrap_err();
        assert!(
            matches!(&e, KinematicsError::InvalidParameter { field, .. } if field == "limits[1]"),
            "{e:?}"
        );
        assert!(JointLimits::new(vec![f64::NAN], vec![0.0]).is_err());
        assert!(JointLimits::new(vec![0.0, 1.0], vec![0.0]).is_err());
    }

    #[test]
    fn wraps_by_whole_turns() {
        let limits = JointLimits::new(vec![-0.5], vec![4.0]).unwrap();
        let w = limits.wrap_into(0, 3.5 - TAU).unwrap();
        assert!((w - 3.5).abs() < 1e-15);
        // Inside: kept, though 3.5 - 2 pi would be nearer to the middle 1.75.
        assert_eq!(limits.wrap_into(0, 3.9).unwrap(), 3.9);
        // Outside: the fitting representative nearest to the middle.
        let wide = JointLimits::new(vec![-10.0], vec![10.0]).unwrap();
        let w = wide.wrap_into(0, 12.0).unwrap();
        assert!((w - (12.0 - 2.0 * TAU)).abs() < 1e-14, "{w}");
        let narrow = JointLimits::new(vec![0.0], vec![1.0]).unwrap();
        assert!(matches!(
            narrow.wrap_into(0, 2.0),
            Err(KinematicsError::JointLimit { joint: 1, .. })
        ));
    }
}
