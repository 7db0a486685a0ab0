//! Continuous-time designs of thesis Sec. 3.2.2 (type-1 and type-2 Cartesian loops around a
//! PD joint loop) with their prefilters.
//!
//! All gains are in SI units of the joint-space loop: `Kv` in 1/s, `Kp` in 1/s^2, `Ki` in
//! 1/s, `Kc` in 1/s. Transfer functions are in the Laplace variable `s`.

use crate::error::{Result, positive};
use ultrapose_lti::{Poly, TimeBase, TransferFunction};

/// PD joint-loop servo (3.11) `R1(s) = s Kv + Kp` around the double integrator.
///
/// The gains are validated on construction (finite and > 0, so that the closed loop
/// `s^2 + Kv s + Kp` is stable) and the transfer functions are formed then, so the accessors
/// cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLoopPd {
    kv: f64,
    kp: f64,
    regulator: TransferFunction,
    closed_loop: TransferFunction,
}

impl JointLoopPd {
    /// From the velocity gain `Kv` (1/s) and the position gain `Kp` (1/s^2), both finite and
    /// positive ([`crate::ControlError::InvalidParameter`]); a gain so large that a
    /// coefficient overflows gives [`crate::ControlError::Lti`].
    pub fn new(kv: f64, kp: f64) -> Result<Self> {
        positive("kv", kv)?;
        positive("kp", kp)?;
        Ok(JointLoopPd {
            kv,
            kp,
            regulator: TransferFunction::continuous(&[kv, kp], &[1.0])?,
            closed_loop: TransferFunction::continuous(&[kv, kp], &[1.0, kv, kp])?,
        })
    }

    /// Both closed-loop poles at `-2 pi bandwidth_hz` (critically damped): `Kv = 2 w`,
    /// `Kp = w^2`. For 2 Hz: `Kv = 8 pi`, `Kp = 16 pi^2` (thesis Sec. 3.2.2).
    pub fn critically_damped(bandwidth_hz: f64) -> Result<Self> {
        let w = 2.0 * std::f64::consts::PI * positive("bandwidth_hz", bandwidth_hz)?;
        Self::new(2.0 * w, w * w)
    }

    /// Velocity gain `Kv` (1/s).
    pub fn kv(&self) -> f64 {
        self.kv
    }

    /// Position gain `Kp` (1/s^2).
    pub fn kp(&self) -> f64 {
        self.kp
    }

    /// The (improper) regulator `s Kv + Kp` of (3.11).
    pub fn regulator(&self) -> TransferFunction {
        self.regulator.clone()
    }

    /// Nominal closed joint loop (3.12) `h0(s) = (s Kv + Kp) / (s^2 + s Kv + Kp)`.
    pub fn closed_loop(&self) -> TransferFunction {
        self.closed_loop.clone()
    }
}

/// Type-1 Cartesian loop (3.15): `R2(s) = Ki/s h0^-1(s)`, so `l0 = Ki/s`.
///
/// Validated on construction (`Ki` finite and > 0, every coefficient finite), so the
/// accessors cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct Type1Design {
    joint: JointLoopPd,
    ki: f64,
    regulator: TransferFunction,
    open_loop: TransferFunction,
    sensitivity: TransferFunction,
    closed_loop: TransferFunction,
    prefilter: TransferFunction,
}

impl Type1Design {
    /// From the inner PD loop and the integral gain `Ki` (1/s, finite and > 0: the single
    /// Cartesian pole is at `-Ki`). [`crate::ControlError::InvalidParameter`] for a bad `Ki`,
    /// [`crate::ControlError::Lti`] if a coefficient (`Ki Kp`, `1/Ki`, ...) is not finite.
    pub fn new(joint: JointLoopPd, ki: f64) -> Result<Self> {
        positive("ki", ki)?;
        let (kv, kp) = (joint.kv, joint.kp);
        let regulator = TransferFunction::continuous(&[ki, ki * kv, ki * kp], &[kv, kp, 0.0])?;
        let open_loop = joint.closed_loop.series(&regulator)?;
        Ok(Type1Design {
            regulator,
            open_loop,
            sensitivity: TransferFunction::continuous(&[1.0, 0.0], &[1.0, ki])?,
            closed_loop: TransferFunction::continuous(&[ki], &[1.0, ki])?,
            prefilter: TransferFunction::continuous(&[1.0 / ki, 1.0], &[1.0])?,
            joint,
            ki,
        })
    }

    /// The thesis's choice for a bandwidth `f` (2 Hz): joint poles at `f`, `Ki = 2 pi f`
    /// (`4 pi` for 2 Hz).
    pub fn for_bandwidth(bandwidth_hz: f64) -> Result<Self> {
        let joint = JointLoopPd::critically_damped(bandwidth_hz)?;
        Self::new(joint, 2.0 * std::f64::consts::PI * bandwidth_hz)
    }

    /// The inner PD loop.
    pub fn joint(&self) -> &JointLoopPd {
        &self.joint
    }

    /// Integral gain `Ki` (1/s).
    pub fn ki(&self) -> f64 {
        self.ki
    }

    /// Regulator `R2(s) = Ki (s^2 + Kv s + Kp) / (s (Kv s + Kp))` (3.15).
    pub fn regulator(&self) -> TransferFunction {
        self.regulator.clone()
    }

    /// Open loop `l0 = h0 R2`.
    pub fn open_loop(&self) -> TransferFunction {
        self.open_loop.clone()
    }

    /// Nominal sensitivity `S0(s) = s / (s + Ki)`. (The printed (3.16) shows `s Ki` in the
    /// numerator, which would not tend to 1 at high frequency; `1/(1 + Ki/s)` is `s/(s+Ki)`.)
    pub fn sensitivity(&self) -> TransferFunction {
        self.sensitivity.clone()
    }

    /// Nominal closed loop `1 - S0 = Ki / (s + Ki)`.
    pub fn closed_loop(&self) -> TransferFunction {
        self.closed_loop.clone()
    }

    /// Zero-tracking-error prefilter `P2(s) = s/Ki + 1` (improper; thesis Sec. 3.2.2).
    pub fn prefilter(&self) -> TransferFunction {
        self.prefilter.clone()
    }
}

/// Type-2 Cartesian loop: `R2(s) = Ki (s + Kc) / s^2 h0^-1(s)`, `l0 = Ki (s + Kc)/s^2`.
///
/// Validated on construction (`Ki`, `Kc` finite and > 0, every coefficient finite), so the
/// accessors cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct Type2Design {
    joint: JointLoopPd,
    ki: f64,
    kc: f64,
    regulator: TransferFunction,
    open_loop: TransferFunction,
    sensitivity: TransferFunction,
    closed_loop: TransferFunction,
    prefilter: TransferFunction,
}

impl Type2Design {
    /// From the inner PD loop, the gain `Ki` (1/s) and the zero `Kc` (1/s), both finite and
    /// positive (then `s^2 + Ki s + Ki Kc` is stable and the prefilter exists).
    /// [`crate::ControlError::InvalidParameter`] for a bad gain, [`crate::ControlError::Lti`]
    /// if a coefficient (`Ki Kc`, ...) is not finite.
    pub fn new(joint: JointLoopPd, ki: f64, kc: f64) -> Result<Self> {
        positive("ki", ki)?;
        positive("kc", kc)?;
        let (kv, kp) = (joint.kv, joint.kp);
        let kikc = ki * kc;
        let num = &Poly::from_descending(&[ki, kikc]) * &Poly::from_descending(&[1.0, kv, kp]);
        let den = &Poly::monomial(2) * &Poly::from_descending(&[kv, kp]);
        let regulator = TransferFunction::new(num, den, TimeBase::Continuous)?;
        let open_loop = joint.closed_loop.series(&regulator)?;
        Ok(Type2Design {
            regulator,
            open_loop,
            sensitivity: TransferFunction::continuous(&[1.0, 0.0, 0.0], &[1.0, ki, kikc])?,
            closed_loop: TransferFunction::continuous(&[ki, kikc], &[1.0, ki, kikc])?,
            prefilter: TransferFunction::continuous(&[1.0, ki, kikc], &[ki, kikc])?,
            joint,
            ki,
            kc,
        })
    }

    /// The thesis's choice: joint loop as for type 1, `Ki = Kv`, `Kc = Kp/Ki`, which puts
    /// both Cartesian poles at the bandwidth (`s^2 + Ki s + Ki Kc = (s + w)^2`).
    pub fn for_bandwidth(bandwidth_hz: f64) -> Result<Self> {
        let joint = JointLoopPd::critically_damped(bandwidth_hz)?;
        let (ki, kc) = (joint.kv, joint.kp / joint.kv);
        Self::new(joint, ki, kc)
    }

    /// The inner PD loop.
    pub fn joint(&self) -> &JointLoopPd {
        &self.joint
    }

    /// Gain `Ki` (1/s).
    pub fn ki(&self) -> f64 {
        self.ki
    }

    /// Zero `Kc` (1/s).
    pub fn kc(&self) -> f64 {
        self.kc
    }

    /// Regulator `Ki (s + Kc)(s^2 + Kv s + Kp) / (s^2 (Kv s + Kp))`.
    pub fn regulator(&self) -> TransferFunction {
        self.regulator.clone()
    }

    /// Open loop `l0 = h0 R2`.
    pub fn open_loop(&self) -> TransferFunction {
        self.open_loop.clone()
    }

    /// Nominal sensitivity (3.17) `S0(s) = s^2 / (s^2 + Ki s + Ki Kc)`.
    pub fn sensitivity(&self) -> TransferFunction {
        self.sensitivity.clone()
    }

    /// Nominal closed loop `1 - S0 = Ki (s + Kc) / (s^2 + Ki s + Ki Kc)`.
    pub fn closed_loop(&self) -> TransferFunction {
        self.closed_loop.clone()
    }

    /// Zero-tracking-error prefilter `P = (1 - S0)^-1 = (s^2 + Ki s + Ki Kc) / (Ki s + Ki Kc)`.
    ///
    /// The printed (3.18) has `Ki s + Kc` in the denominator; that does not invert
    /// `1 - S0` (its DC gain would be `Ki` instead of 1), so we read it as a slip for
    /// `Ki s + Ki Kc`. Tested: `(1 - S0) P = 1`.
    pub fn prefilter(&self) -> TransferFunction {
        self.prefilter.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn thesis_gains() {
        // thesis Sec. 3.2.2: Kv = 8 pi, Kp = 16 pi^2, Ki = 4 pi; type 2: Ki = Kv, Kc = Kp/Ki.
        // Exact formulas, so only rounding (1e-12 relative) is allowed.
        let t1 = Type1Design::for_bandwidth(2.0).unwrap();
        assert!((t1.joint().kv() - 8.0 * PI).abs() < 1e-12);
        assert!((t1.joint().kp() - 16.0 * PI * PI).abs() < 1e-10);
        assert!((t1.ki() - 4.0 * PI).abs() < 1e-12);
        let t2 = Type2Design::for_bandwidth(2.0).unwrap();
        assert!((t2.ki() - 8.0 * PI).abs() < 1e-12 && (t2.kc() - 2.0 * PI).abs() < 1e-12);
    }

    #[test]
    fn loops_close_as_stated() {
        let t1 = Type1Design::for_bandwidth(2.0).unwrap();
        let t2 = Type2Design::for_bandwidth(2.0).unwrap();
        for w in [0.01, 0.3, 3.0, 12.0, 100.0] {
            // S0 = 1/(1 + l0), and the prefilter makes the nominal tracking error zero.
            let s1 = 1.0 / (1.0 + t1.open_loop().freq_response(w));
            assert!((s1 - t1.sensitivity().freq_response(w)).norm() < 1e-12);
            let e1 = t1.closed_loop().freq_response(w) * t1.prefilter().freq_response(w);
            assert!((e1 - 1.0).norm() < 1e-12);
            let s2 = 1.0 / (1.0 + t2.open_loop().freq_response(w));
            assert!((s2 - t2.sensitivity().freq_response(w)).norm() < 1e-12);
            let e2 = t2.closed_loop().freq_response(w) * t2.prefilter().freq_response(w);
            assert!((e2 - 1.0).norm() < 1e-12);
        }
        // Both type-2 poles at -4 pi rad/s (2 Hz); double root, so ~sqrt(eps) accuracy.
        for p in t2.sensitivity().poles().unwrap() {
            assert!((p.re + 4.0 * PI).abs() < 1e-6 && p.im.abs() < 1e-6);
        }
        for p in t1.joint().closed_loop().poles().unwrap() {
            assert!((p.re + 4.0 * PI).abs() < 1e-6);
        }
    }

    #[test]
    fn invalid_gains_are_refused_not_panicked_on() {
        use crate::ControlError;
        let joint = JointLoopPd::critically_damped(2.0).unwrap();
        // These used to build and then panic in prefilter() / closed_loop().
        assert!(matches!(
            Type2Design::new(joint.clone(), 0.0, 1.0),
            Err(ControlError::InvalidParameter { name: "ki", .. })
        ));
        assert!(matches!(
            Type1Design::new(joint.clone(), 0.0),
            Err(ControlError::InvalidParameter { name: "ki", .. })
        ));
        assert!(matches!(
            JointLoopPd::new(f64::NAN, 1.0),
            Err(ControlError::InvalidParameter { name: "kv", .. })
        ));
        assert!(matches!(
            Type2Design::new(joint.clone(), 1.0, -1.0),
            Err(ControlError::InvalidParameter { name: "kc", .. })
        ));
        // Finite gains whose products overflow: an error, not a panic.
        let huge = JointLoopPd::new(1e200, 1e200).unwrap();
        assert!(matches!(
            Type1Design::new(huge.clone(), 1e200),
            Err(ControlError::Lti(_))
        ));
        assert!(Type2Design::new(huge, 1e200, 1e200).is_err());
        assert!(JointLoopPd::critically_damped(1e300).is_err());
        // A valid design's accessors agree with its parameters.
        let t2 = Type2Design::new(joint, 3.0, 2.0).unwrap();
        assert_eq!(t2.prefilter().den().descending(), vec![3.0, 6.0]);
    }
}
