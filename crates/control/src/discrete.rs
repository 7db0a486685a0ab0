//! Discrete-time double-loop design of thesis Sec. 3.2.3 (RST pole placement).
//!
//! # The design
//!
//! *Inner (joint) loop.* Plant: zero-order hold, double integrator and one sample of
//! computational delay, `H(z) = (Ts^2/2)(z + 1) / (z (z - 1)^2)` (computed here with
//! [`ultrapose_lti::c2d_tf`], not typed in). Desired closed loop
//! `Hm(z) = t0 B(z) / Am(z)`, `Am = z (z - zc)^2`, `zc = exp(-2 pi f_bw Ts)` (critically
//! damped at `f_bw`; the plant zero at -1 is kept), observer `Ao = z (z - exp(-w_o1 Ts))`,
//! `T = t0 Ao` for unit DC gain. Solving `A R1 + B S1 = Am Ao` gives
//! `R1b = S1/R1` (feedback) and `R1f = T1/R1` (forward).
//!
//! *Outer (Cartesian) loop.* The inner `Hm` is both the plant and the desired closed loop;
//! `R2` contains the integrator `(z - 1)`; `Ao2 = z^2 (z - exp(-w_o2 Ts))`, so
//! `R2b = S2/R2`, `R2f = T2/R2`.
//!
//! # The thesis's normalisation (thesis Sec. 3.2.3)
//!
//! `R1b`, `R1f` are printed with a monic denominator, exactly as computed here
//! (`R1 = z^2 - 0.4077 z + 0.0557`). `R2b` and `R2f` are printed with numerator and
//! denominator multiplied by the common factor 123.47, which is the inner feedforward gain
//! `t0 = Am(1)/B(1)` (the leading coefficient of `T1`), and `R2b`'s numerator is shown as
//! `1000 (...)`. A common factor does not change the transfer function; this crate keeps `R`
//! monic and the tests multiply by its own computed `t0` before comparing with the printed
//! digits.
//!
//! # Compensating the inner dynamics
//!
//! The thesis replaces `R2f` by `R2f' = R2f Hm^-1 (z + 1)^2 / z`, so the nominal response
//! from `y_d` becomes `(z + 1)^2 / z` instead of `Hm`. As printed that factor has DC gain 4;
//! the thesis says the resulting dynamics "resemble unity quite closely", so we read it
//! normalised to unit DC gain, `(z + 1)^2 / (4 z)` (a zero-phase 3-tap average). `R2f'` is
//! improper (it needs `y_d` some samples ahead, as the thesis notes); see
//! [`DiscreteDesign::compensated_forward`].

use crate::error::{ControlError, Result, positive};
use ultrapose_lti::{Method, Poly, RstController, RstSpec, TransferFunction, rst_place};

/// Parameters of the discrete design (defaults: thesis Sec. 3.2.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteDesignParams {
    /// Controller sample rate in Hz (thesis: 50 Hz, Ts = 20 ms).
    pub sample_rate_hz: f64,
    /// Natural frequency of the critically damped closed-loop poles in Hz (thesis: 2 Hz).
    pub bandwidth_hz: f64,
    /// Inner observer pole in rad/s: `Ao = z (z - exp(-w Ts))` (thesis: 8 rad/s).
    pub inner_observer_rad_s: f64,
    /// Outer observer pole in rad/s: `Ao2 = z^2 (z - exp(-w Ts))` (thesis: 20 rad/s).
    pub outer_observer_rad_s: f64,
}

impl Default for DiscreteDesignParams {
    fn default() -> Self {
        DiscreteDesignParams {
            sample_rate_hz: 50.0,
            bandwidth_hz: 2.0,
            inner_observer_rad_s: 8.0,
            outer_observer_rad_s: 20.0,
        }
    }
}

/// The lowest bandwidth the design resolves at `sample_rate_hz`, Hz: the double closed-loop
/// pole `zc = exp(-2 pi f Ts)` at `1 - 1e-5`, so that `Am(1) = (1 - zc)^2 >= 1e-10` (at 50 Hz:
/// 7.96e-5 Hz, a 33-minute time constant). Below it the Diophantine solution's `S(1)`, a sum
/// of O(1) coefficients equal to `Am(1) Ao(1) / B(1)`, loses digits to cancellation: the outer
/// closed-loop DC gain `T(1) / S(1)` is off by about 1e-5 at the limit, 5e-4 at 1e-5 Hz and
/// 13 % at 1e-6 Hz (50 Hz).
pub fn min_bandwidth_hz(sample_rate_hz: f64) -> f64 {
    -(1.0 - 1e-5f64).ln() * sample_rate_hz / (2.0 * std::f64::consts::PI)
}

impl DiscreteDesignParams {
    /// Checks ranges: all values finite and positive, bandwidth below Nyquist and at least
    /// [`min_bandwidth_hz`].
    pub fn validate(&self) -> Result<()> {
        positive("sample_rate_hz", self.sample_rate_hz)?;
        positive("bandwidth_hz", self.bandwidth_hz)?;
        positive("inner_observer_rad_s", self.inner_observer_rad_s)?;
        positive("outer_observer_rad_s", self.outer_observer_rad_s)?;
        let nyquist_hz = self.sample_rate_hz / 2.0;
        if self.bandwidth_hz >= nyquist_hz {
            return Err(ControlError::BandwidthAboveNyquist {
                bandwidth_hz: self.bandwidth_hz,
                nyquist_hz,
                sample_rate_hz: self.sample_rate_hz,
            });
        }
        let min_hz = min_bandwidth_hz(self.sample_rate_hz);
        if self.bandwidth_hz < min_hz {
            return Err(ControlError::BandwidthTooLow {
                bandwidth_hz: self.bandwidth_hz,
                min_hz,
                sample_rate_hz: self.sample_rate_hz,
            });
        }
        Ok(())
    }

    /// Sample period `Ts = 1 / sample_rate_hz` in seconds.
    pub fn sample_period_s(&self) -> f64 {
        1.0 / self.sample_rate_hz
    }
}

/// The result of the Sec. 3.2.3 design (one channel; the thesis uses three identical ones).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteDesign {
    /// The parameters used.
    pub params: DiscreteDesignParams,
    /// Inner plant `H(z) = (Ts^2/2)(z+1)/(z (z-1)^2)`: ZOH, `1/s^2`, one-sample delay.
    pub inner_plant: TransferFunction,
    /// Critically damped closed-loop pole `zc = exp(-2 pi f_bw Ts)` (double).
    pub zc: f64,
    /// `Am = z (z - zc)^2`.
    pub am: Poly,
    /// Inner RST controller (`R1b = S/R`, `R1f = T/R`).
    pub inner: RstController,
    /// Nominal inner closed loop `Hm = t0 B / Am` (also the outer plant and model).
    pub hm: TransferFunction,
    /// Inner observer polynomial `Ao = z (z - exp(-w_o1 Ts))`.
    pub inner_observer: Poly,
    /// Outer RST controller (`R2b = S/R`, `R2f = T/R`, `R` contains `z - 1`).
    pub outer: RstController,
    /// Outer observer polynomial `Ao2 = z^2 (z - exp(-w_o2 Ts))`.
    pub outer_observer: Poly,
}

/// Designs both loops (thesis Sec. 3.2.3).
///
/// Errors: [`ControlError::InvalidParameter`] / [`ControlError::BandwidthAboveNyquist`] /
/// [`ControlError::BandwidthTooLow`] from
/// [`DiscreteDesignParams::validate`], [`ControlError::Lti`] from the RST designs, and
/// [`ControlError::CompensationNotPolynomial`] if the compensated forward filter cannot be
/// formed ([`DiscreteDesign::compensated_forward_t`]).
pub fn design(params: &DiscreteDesignParams) -> Result<DiscreteDesign> {
    params.validate()?;
    let ts = params.sample_period_s();
    let double_integrator = TransferFunction::continuous(&[1.0], &[1.0, 0.0, 0.0])?;
    let inner_plant = double_integrator
        .c2d(ts, Method::ZeroOrderHold)?
        .series(&TransferFunction::delay(1, ts)?)?
        .normalized();
    let zc = (-2.0 * std::f64::consts::PI * params.bandwidth_hz * ts).exp();
    let z = Poly::monomial(1);
    let am = &z * &Poly::from_roots(&[zc, zc]);
    let ao1 = &z * &Poly::from_roots(&[(-params.inner_observer_rad_s * ts).exp()]);
    let inner = rst_place(&inner_plant, &RstSpec::new(am.clone(), ao1.clone()))?;
    let t0 = inner.t.leading() / ao1.leading();
    let hm = TransferFunction::new(
        inner_plant.num().scale(t0),
        am.clone(),
        inner_plant.timebase(),
    )?;
    let ao2 = &Poly::monomial(2) * &Poly::from_roots(&[(-params.outer_observer_rad_s * ts).exp()]);
    let outer = rst_place(
        &hm,
        &RstSpec::new(am.clone(), ao2.clone()).with_r_factor(Poly::from_roots(&[1.0])),
    )?;
    let d = DiscreteDesign {
        params: *params,
        inner_plant,
        zc,
        am,
        inner,
        inner_observer: ao1,
        hm,
        outer,
        outer_observer: ao2,
    };
    // The compensated forward filter's accessors rely on this check.
    d.try_compensated_forward()?;
    Ok(d)
}

/// Largest accepted remainder of the division in
/// [`DiscreteDesign::compensated_forward_t`], relative to the dividend's largest coefficient.
pub const COMPENSATION_REMAINDER_TOL: f64 = 1e-9;

impl DiscreteDesign {
    /// Inner feedforward gain `t0 = Am(1)/B(1)`; the thesis's printed scale factor of `R2`
    /// (123.47 for the default design).
    pub fn inner_t0(&self) -> f64 {
        self.inner.t.leading()
    }

    /// `R1b = S1/R1` (feedback from `q_c`).
    pub fn r1b(&self) -> TransferFunction {
        self.inner.feedback_tf().expect("R is monic, never zero")
    }

    /// `R1f = T1/R1` (forward from `q_d`).
    pub fn r1f(&self) -> TransferFunction {
        self.inner.feedforward_tf().expect("R is monic, never zero")
    }

    /// `R2b = S2/R2` (feedback from `q_hat_c`).
    pub fn r2b(&self) -> TransferFunction {
        self.outer.feedback_tf().expect("R is monic, never zero")
    }

    /// `R2f = T2/R2` (forward from `T^-1(y_d)`).
    pub fn r2f(&self) -> TransferFunction {
        self.outer.feedforward_tf().expect("R is monic, never zero")
    }

    /// The compensating factor `(z + 1)^2 / (4 z)` (unit DC gain; see the module docs).
    pub fn compensation_factor(&self) -> TransferFunction {
        TransferFunction::new(
            Poly::from_descending(&[0.25, 0.5, 0.25]),
            Poly::monomial(1),
            self.hm.timebase(),
        )
        .expect("constant, valid")
    }

    /// Numerator `T'` of the compensated forward filter `R2f' = T'/R2`:
    /// `T' = T2 Am (z + 1)^2 / (4 z Bm)` with `Hm = Bm/Am`, `Bm = bm (z + 1)`. The division is
    /// exact in exact arithmetic (`z` divides `Am`, `z + 1` divides `(z + 1)^2`); it is done by
    /// polynomial long division, and the remainder, which must be pure rounding, is checked:
    /// above [`COMPENSATION_REMAINDER_TOL`] relative to the dividend (or for a zero `Bm`) it
    /// is [`ControlError::CompensationNotPolynomial`]. A design returned by [`design`] has
    /// passed this check.
    pub fn compensated_forward_t(&self) -> Result<Poly> {
        let num = &(&self.outer.t * self.hm.den()) * &Poly::from_descending(&[0.25, 0.5, 0.25]);
        let den = &Poly::monomial(1) * self.hm.num();
        if den.is_zero() {
            return Err(ControlError::CompensationNotPolynomial {
                relative_remainder: f64::INFINITY,
            });
        }
        let (q, rem) = num.div_rem(&den);
        let relative_remainder = rem.norm_inf() / num.norm_inf();
        if relative_remainder.is_nan() || relative_remainder > COMPENSATION_REMAINDER_TOL {
            return Err(ControlError::CompensationNotPolynomial { relative_remainder });
        }
        Ok(q)
    }

    /// Compensated forward filter `R2f' = R2f Hm^-1 (z + 1)^2 / (4 z) = T'/R2` (thesis
    /// Sec. 3.2.3, normalised to unit DC gain; see [`DiscreteDesign::compensated_forward_t`]),
    /// with its errors.
    ///
    /// It is improper by [`DiscreteDesign::compensated_forward_preview`] samples: the output
    /// at step `k` needs `y_d` up to step `k + preview`.
    pub fn try_compensated_forward(&self) -> Result<TransferFunction> {
        Ok(TransferFunction::new(
            self.compensated_forward_t()?,
            self.outer.r.clone(),
            self.hm.timebase(),
        )?)
    }

    /// [`DiscreteDesign::try_compensated_forward`] for a design made by [`design`], which
    /// has checked it.
    ///
    /// # Panics
    /// Only if the public fields were changed after [`design`] so that `T'` is no longer a
    /// polynomial (a programmer error); use [`DiscreteDesign::try_compensated_forward`] for
    /// such values.
    pub fn compensated_forward(&self) -> TransferFunction {
        self.try_compensated_forward()
            .expect("design() checked the compensated forward filter")
    }

    /// Number of samples of look-ahead `R2f'` needs (`deg num - deg den`, >= 0). Panics as
    /// [`DiscreteDesign::compensated_forward`].
    pub fn compensated_forward_preview(&self) -> usize {
        (-self.compensated_forward().relative_degree()).max(0) as usize
    }

    /// The causal filter `z^-p R2f'` (p = preview): fed with `y_d[k + p]` it outputs what
    /// `R2f'` would output from `y_d[k]`. Panics as [`DiscreteDesign::compensated_forward`].
    pub fn compensated_forward_causal(&self) -> TransferFunction {
        let g = self.compensated_forward();
        let p = self.compensated_forward_preview();
        let ts = self.params.sample_period_s();
        g.series(&TransferFunction::delay(p, ts).expect("valid Ts"))
            .expect("same time base")
    }

    /// Nominal outer closed loop from the reference through `R2f` (equals `Hm`).
    pub fn outer_closed_loop(&self) -> TransferFunction {
        self.outer.closed_loop(&self.hm).expect("same time base")
    }

    /// Nominal outer complementary sensitivity `h'(z) = Bm S2 / (Am R2 + Bm S2)`, the `H'` of
    /// (3.1) used in the robust stability condition (3.13).
    pub fn outer_complementary(&self) -> TransferFunction {
        self.outer
            .complementary_sensitivity(&self.hm)
            .expect("same time base")
    }

    /// Nominal outer open loop `l0(z) = Bm S2 / (Am R2)` of (3.14).
    pub fn outer_loop_gain(&self) -> TransferFunction {
        self.outer.loop_tf(&self.hm).expect("same time base")
    }
}
