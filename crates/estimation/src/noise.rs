//! Per-channel TOF measurement variance as a function of the sender-microphone distance
//! (thesis Sec. 8.3.1 item 1, Sec. 8.1.3, eq. (6.13)).
//!
//! The TOF noise of one channel is turbulence (time-correlated, STD `sigma_t(d)` from the
//! closed-form ray variance (6.13) (exponential kernel) or its gaussian analogue, scaled so
//! that a 1 m ray has `std_at_1m_s`), receiver background noise (white, constant STD) and
//! reverberation (white, STD proportional to `d`). The main filter models all of it as white
//! (the thesis: "no corrections were made for the fact that the measurement noise is not
//! white") with the variance of the current distance.

use ultrapose_turbulence::realize::NoiseSet;
use ultrapose_turbulence::space::{
    KernelShape, PiiEvaluation, SpaceKernel, variance_exponential_closed, variance_gaussian_closed,
};

use crate::error::{Result, non_negative, positive, turb};

/// Measurement-noise strengths of one TOF channel versus distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelNoise {
    kernel: SpaceKernel,
    turbulence_std_at_1m_s: f64,
    /// Unit-amplitude ray variance of a 1 m ray under `kernel`, m^2.
    p1_m2: f64,
    background_std_s: f64,
    reverberation_std_at_1m_s: f64,
    /// The turbulence variance is the same for every ray length ([`Self::per_reading`]).
    flat: bool,
}

impl ChannelNoise {
    /// Turbulence of STD `turbulence_std_at_1m_s` (s, > 0) at 1 m with spatial kernel
    /// `kernel`; white background STD `background_std_s` (s, >= 0) and reverberation STD
    /// `reverberation_std_at_1m_s` (s at 1 m, >= 0, proportional to distance).
    pub fn new(
        kernel: SpaceKernel,
        turbulence_std_at_1m_s: f64,
        background_std_s: f64,
        reverberation_std_at_1m_s: f64,
    ) -> Result<Self> {
        positive("turbulence_std_at_1m_s", turbulence_std_at_1m_s)?;
        non_negative("background_std_s", background_std_s)?;
        non_negative("reverberation_std_at_1m_s", reverberation_std_at_1m_s)?;
        let p1_m2 = unit_ray_variance(&kernel, 1.0);
        Ok(Self {
            kernel,
            turbulence_std_at_1m_s,
            p1_m2,
            background_std_s,
            reverberation_std_at_1m_s,
            flat: false,
        })
    }

    /// One STD `std_s` (s, > 0) for every reading whatever the ray's length: the meaning of
    /// `tof_std_s` in MICS.toml (the STD of one reading, as `locate` and `calibrate-mics`
    /// use it). All of it is taken as turbulence for the compensation (Sec. 7.2.4: the
    /// variance is scaled by `1 - C_r^2` when compensated, with the gains of `kernel`), but
    /// it does not follow the ray's length ([`Self::turbulence_follows_distance`] is false):
    /// how much of it is slow is not known (the tracker learns it from the innovations).
    pub fn per_reading(kernel: SpaceKernel, std_s: f64) -> Result<Self> {
        positive("tof_std_s", std_s)?;
        Ok(Self {
            kernel,
            turbulence_std_at_1m_s: std_s,
            p1_m2: unit_ray_variance(&kernel, 1.0),
            background_std_s: 0.0,
            reverberation_std_at_1m_s: 0.0,
            flat: true,
        })
    }

    /// Whether the turbulence variance follows the ray's length (6.13) (false for
    /// [`Self::per_reading`]: one variance for every reading).
    pub fn turbulence_follows_distance(&self) -> bool {
        !self.flat
    }

    /// The same model with every STD multiplied by `factor` (> 0).
    ///
    /// # Errors
    /// [`crate::EstimationError::OutOfRange`] for a factor that is not finite and positive.
    pub fn scaled(&self, factor: f64) -> Result<Self> {
        positive("noise scale", factor)?;
        Ok(Self {
            turbulence_std_at_1m_s: self.turbulence_std_at_1m_s * factor,
            background_std_s: self.background_std_s * factor,
            reverberation_std_at_1m_s: self.reverberation_std_at_1m_s * factor,
            ..*self
        })
    }

    /// The strengths of a Table 8.3 noise set (NC1, NC2).
    pub fn from_noise_set(set: &NoiseSet) -> Result<Self> {
        let kernel = SpaceKernel::exponential(set.correlation_distance_m)
            .map_err(turb("noise-set kernel"))?;
        Self::new(
            kernel,
            set.turbulence_std_at_1m_s,
            set.background_std_s,
            set.reverberation_std_at_1m_s,
        )
    }

    /// The same strengths with the turbulence kernel evaluated as `evaluation` (e.g. the
    /// thesis's App. A approximation for the real-time compensation gains, Sec. 7.2.4).
    ///
    /// # Errors
    /// As [`SpaceKernel::with_evaluation`].
    pub fn with_evaluation(&self, evaluation: PiiEvaluation) -> Result<Self> {
        Ok(Self {
            kernel: self
                .kernel
                .with_evaluation(evaluation)
                .map_err(turb("noise kernel"))?,
            ..*self
        })
    }

    /// The spatial kernel of the turbulence part.
    pub fn kernel(&self) -> &SpaceKernel {
        &self.kernel
    }
    /// Turbulence STD of a 1 m ray, s (of every ray for [`Self::per_reading`]).
    pub fn turbulence_std_at_1m_s(&self) -> f64 {
        self.turbulence_std_at_1m_s
    }
    /// Receiver background STD, s.
    pub fn background_std_s(&self) -> f64 {
        self.background_std_s
    }
    /// Reverberation STD at 1 m, s.
    pub fn reverberation_std_at_1m_s(&self) -> f64 {
        self.reverberation_std_at_1m_s
    }

    /// Turbulence variance of a ray of length `distance_m`, s^2: `sigma_1m^2 P_II(d)/P_II(1 m)`
    /// with the closed form (6.13) (`sigma^2` for every length with [`Self::per_reading`]).
    /// Cheap (a few exponentials), does not allocate.
    #[inline]
    pub fn turbulence_variance_s2(&self, distance_m: f64) -> f64 {
        let s = self.turbulence_std_at_1m_s;
        if self.flat {
            return s * s;
        }
        s * s * unit_ray_variance(&self.kernel, distance_m.abs()) / self.p1_m2
    }

    /// White (background plus reverberation) variance at `distance_m`, s^2.
    #[inline]
    pub fn white_variance_s2(&self, distance_m: f64) -> f64 {
        let r = self.reverberation_std_at_1m_s * distance_m;
        self.background_std_s * self.background_std_s + r * r
    }

    /// Total variance the main filter assumes at `distance_m`, s^2, with the turbulence part
    /// multiplied by `turbulence_ratio` (1 without compensation, `1 - C_r^2` with it) and
    /// `extra_s2` added (the reference filter's estimation error after compensation).
    #[inline]
    pub fn variance_s2(&self, distance_m: f64, turbulence_ratio: f64, extra_s2: f64) -> f64 {
        self.turbulence_variance_s2(distance_m) * turbulence_ratio
            + self.white_variance_s2(distance_m)
            + extra_s2
    }
}

/// Unit-amplitude variance of one ray of length `d_m`, m^2, by the closed forms.
#[inline]
fn unit_ray_variance(kernel: &SpaceKernel, d_m: f64) -> f64 {
    let dc = kernel.correlation_distance_m();
    match kernel.shape() {
        KernelShape::Gaussian => variance_gaussian_closed(d_m, dc),
        _ => variance_exponential_closed(d_m, dc),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ultrapose_turbulence::space::{Ray, SpaceModel};

    #[test]
    fn matches_the_turbulence_space_model() {
        // thesis Table 8.3 NC1; the quadrature of (6.10) in the turbulence crate is the
        // reference, closed form (6.13) must agree to 1e-8 relative.
        let set = NoiseSet::NC1;
        let n = ChannelNoise::from_noise_set(&set).unwrap();
        let m: SpaceModel = set.space_model().unwrap();
        for d in [0.3, 1.0, 1.4, 2.0] {
            let r = Ray::new(
                nalgebra::Point3::origin(),
                nalgebra::Point3::new(d, 0.0, 0.0),
            );
            let want = m.covariance_s2(&r, &r);
            let got = n.turbulence_variance_s2(d);
            assert!((got / want - 1.0).abs() < 1e-8, "d {d}: {got} vs {want}");
        }
        assert!((n.turbulence_variance_s2(1.0).sqrt() - 0.29e-6).abs() < 1e-18);
        // White: 0.02 us background and 0.02 us reverberation at 1 m add in quadrature.
        assert!((n.white_variance_s2(1.0) - 2.0 * 0.02e-6 * 0.02e-6).abs() < 1e-24);
    }

    #[test]
    fn rejects_bad_input() {
        let k = SpaceKernel::exponential(0.6).unwrap();
        assert!(ChannelNoise::new(k, 0.0, 0.0, 0.0).is_err());
        assert!(ChannelNoise::new(k, 1e-7, -1.0, 0.0).is_err());
        assert!(ChannelNoise::new(k, f64::NAN, 0.0, 0.0).is_err());
    }
}
