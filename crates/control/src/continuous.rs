//! Continuous-time designs of thesis Sec. 3.2.2 (type-1 and type-2 Cartesian loops around a
//! PD joint loop) with their prefilters.
//!
//! All gains are in SI units of the joint-space loop: `Kv` in 1/s, `Kp` in 1/s^2, `Ki` in
//! 1/s, `Kc` in 1/s. Transfer functions are in the Laplace variable `s`.

use crate::error::{Result, positive};
use ultrapose_lti::{Poly, TimeBase, TransferFunction};

/// PD joint-loop servo (3.11) `R1(s) = s Kv + Kp` around the double integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLoopPd {
    /// Velocity gain `Kv` (1/s).
    pub kv: f64,
    /// Position gain `Kp` (1/s^2).
    pub kp: f64,
}

impl JointLoopPd {
    /// Both closed-loop poles at `-2 pi bandwidth_hz` (critically damped): `Kv = 2 w`,
    /// `Kp = w^2`. For 2 Hz: `Kv = 8 pi`, `Kp = 16 pi^2` (thesis Sec. 3.2.2).
    pub fn critically_damped(bandwidth_hz: f64) -> Result<Self> {
        let w = 2.0 * std::f64::consts::PI * positive("bandwidth_hz", bandwidth_hz)?;
        Ok(JointLoopPd {
            kv: 2.0 * w,
            kp: w * w,
        })
    }

    /// The (improper) regulator `s Kv + Kp` of (3.11).
    pub fn regulator(&self) -> TransferFunction {
        TransferFunction::continuous(&[self.kv, self.kp], &[1.0]).expect("finite gains")
    }

    /// Nominal closed joint loop (3.12) `h0(s) = (s Kv + Kp) / (s^2 + s Kv + Kp)`.
    pub fn closed_loop(&self) -> TransferFunction {
        TransferFunction::continuous(&[self.kv, self.kp], &[1.0, self.kv, self.kp])
            .expect("finite gains")
    }
}

/// Type-1 Cartesian loop (3.15): `R2(s) = Ki/s h0^-1(s)`, so `l0 = Ki/s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Type1Design {
    /// The inner PD loop.
    pub joint: JointLoopPd,
    /// Integral gain `Ki` (1/s): the single Cartesian pole is at `-Ki`.
    pub ki: f64,
}

impl Type1Design {
    /// The thesis's choice for a bandwidth `f` (2 Hz): joint poles at `f`, `Ki = 2 pi f`
    /// (`4 pi` for 2 Hz).
    pub fn for_bandwidth(bandwidth_hz: f64) -> Result<Self> {
        let joint = JointLoopPd::critically_damped(bandwidth_hz)?;
        Ok(Type1Design {
            joint,
            ki: 2.0 * std::f64::consts::PI * bandwidth_hz,
        })
    }

    /// Regulator `R2(s) = Ki (s^2 + Kv s + Kp) / (s (Kv s + Kp))` (3.15).
    pub fn regulator(&self) -> TransferFunction {
        let JointLoopPd { kv, kp } = self.joint;
        TransferFunction::continuous(&[self.ki, self.ki * kv, self.ki * kp], &[kv, kp, 0.0])
            .expect("finite gains")
    }

    /// Open loop `l0 = h0 R2`.
    pub fn open_loop(&self) -> TransferFunction {
        self.joint
            .closed_loop()
            .series(&self.regulator())
            .expect("continuous")
    }

    /// Nominal sensitivity `S0(s) = s / (s + Ki)`. (The printed (3.16) shows `s Ki` in the
    /// numerator, which would not tend to 1 at high frequency; `1/(1 + Ki/s)` is `s/(s+Ki)`.)
    pub fn sensitivity(&self) -> TransferFunction {
        TransferFunction::continuous(&[1.0, 0.0], &[1.0, self.ki]).expect("finite gains")
    }

    /// Nominal closed loop `1 - S0 = Ki / (s + Ki)`.
    pub fn closed_loop(&self) -> TransferFunction {
        TransferFunction::continuous(&[self.ki], &[1.0, self.ki]).expect("finite gains")
    }

    /// Zero-tracking-error prefilter `P2(s) = s/Ki + 1` (improper; thesis Sec. 3.2.2).
    pub fn prefilter(&self) -> TransferFunction {
        TransferFunction::continuous(&[1.0 / self.ki, 1.0], &[1.0]).expect("finite gains")
    }
}

/// Type-2 Cartesian loop: `R2(s) = Ki (s + Kc) / s^2 h0^-1(s)`, `l0 = Ki (s + Kc)/s^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Type2Design {
    /// The inner PD loop.
    pub joint: JointLoopPd,
    /// Gain `Ki` (1/s).
    pub ki: f64,
    /// Zero `Kc` (1/s).
    pub kc: f64,
}

impl Type2Design {
    /// The thesis's choice: joint loop as for type 1, `Ki = Kv`, `Kc = Kp/Ki`, which puts
    /// both Cartesian poles at the bandwidth (`s^2 + Ki s + Ki Kc = (s + w)^2`).
    pub fn for_bandwidth(bandwidth_hz: f64) -> Result<Self> {
        let joint = JointLoopPd::critically_damped(bandwidth_hz)?;
        Ok(Type2Design {
            joint,
            ki: joint.kv,
            kc: joint.kp / joint.kv,
        })
    }

    /// Regulator `Ki (s + Kc)(s^2 + Kv s + Kp) / (s^2 (Kv s + Kp))`.
    pub fn regulator(&self) -> TransferFunction {
        let JointLoopPd { kv, kp } = self.joint;
        let num = &Poly::from_descending(&[self.ki, self.ki * self.kc])
            * &Poly::from_descending(&[1.0, kv, kp]);
        let den = &Poly::monomial(2) * &Poly::from_descending(&[kv, kp]);
        TransferFunction::new(num, den, TimeBase::Continuous).expect("finite gains")
    }

    /// Open loop `l0 = h0 R2`.
    pub fn open_loop(&self) -> TransferFunction {
        self.joint
            .closed_loop()
            .series(&self.regulator())
            .expect("continuous")
    }

    /// Nominal sensitivity (3.17) `S0(s) = s^2 / (s^2 + Ki s + Ki Kc)`.
    pub fn sensitivity(&self) -> TransferFunction {
        TransferFunction::continuous(&[1.0, 0.0, 0.0], &[1.0, self.ki, self.ki * self.kc])
            .expect("finite gains")
    }

    /// Nominal closed loop `1 - S0 = Ki (s + Kc) / (s^2 + Ki s + Ki Kc)`.
    pub fn closed_loop(&self) -> TransferFunction {
        TransferFunction::continuous(
            &[self.ki, self.ki * self.kc],
            &[1.0, self.ki, self.ki * self.kc],
        )
        .expect("finite gains")
    }

    /// Zero-tracking-error prefilter `P = (1 - S0)^-1 = (s^2 + Ki s + Ki Kc) / (Ki s + Ki Kc)`.
    ///
    /// The printed (3.18) has `Ki s + Kc` in the denominator; that does not invert
    /// `1 - S0` (its DC gain would be `Ki` instead of 1), so we read it as a slip for
    /// `Ki s + Ki Kc`. Tested: `(1 - S0) P = 1`.
    pub fn prefilter(&self) -> TransferFunction {
        TransferFunction::continuous(
            &[1.0, self.ki, self.ki * self.kc],
            &[self.ki, self.ki * self.kc],
        )
        .expect("finite gains")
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
        assert!((t1.joint.kv - 8.0 * PI).abs() < 1e-12);
        assert!((t1.joint.kp - 16.0 * PI * PI).abs() < 1e-10);
        assert!((t1.ki - 4.0 * PI).abs() < 1e-12);
        let t2 = Type2Design::for_bandwidth(2.0).unwrap();
        assert!((t2.ki - 8.0 * PI).abs() < 1e-12 && (t2.kc - 2.0 * PI).abs() < 1e-12);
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
        for p in t2.sensitivity().poles() {
            assert!((p.re + 4.0 * PI).abs() < 1e-6 && p.im.abs() < 1e-6);
        }
        for p in t1.joint.closed_loop().poles() {
            assert!((p.re + 4.0 * PI).abs() < 1e-6);
        }
    }
}
