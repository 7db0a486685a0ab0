//! Non-ideal transducers (Sec. 4.4): the misalignment shift of a vibrating disk, computed by
//! numerical integration of the field of a uniformly moving circular membrane (Sec. 4.4.2,
//! Fig. 4.4).
//!
//! Each surface element of the disk radiates a damped spherical wave
//! `exp(-gamma r) / r * exp(i (omega t - k r))` (the point source of Sec. 4.4.1); the field at
//! `P` is their sum (the Rayleigh integral of a baffled piston, with damping as the thesis
//! adds). Writing it as `A sin(omega (t - d/c + G/c))` with `d` the distance from the disk
//! centre defines the misalignment shift `G` (m): positive `G` is an early (shorter) apparent
//! range.

use crate::error::{AcousticsError, positive};

/// Damping of 40 kHz ultrasound in air, neper/m (Sec. 4.4.1: gamma ~ 0.0219).
pub const DAMPING_NP_PER_M: f64 = 0.0219;

/// Gauss-Legendre nodes and weights on `[0, 1]` (Newton on the Legendre recurrence).
fn gauss_legendre_01(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        // Chebyshev-like initial guess for the i-th root on [-1, 1].
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            // p1 = P_n(x), p0 = P_{n-1}(x) (also for n = 1: the loop does not run).
            let (pn, pm) = (p1, p0);
            dp = n as f64 * (x * pn - pm) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push(((x + 1.0) / 2.0, w / 2.0));
    }
    out
}

/// Parameters of the misalignment computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiskTransducer {
    /// Membrane radius, m (3.5 mm for the thesis's 7 mm transducer).
    pub radius_m: f64,
    /// Wavelength, m (8.5 mm at 40 kHz, Sec. 4.2.1).
    pub wavelength_m: f64,
    /// Amplitude damping, neper/m.
    pub damping_np_per_m: f64,
    /// Gauss-Legendre nodes along the radius (the angular rule uses 4x as many equally
    /// spaced nodes, which is spectrally accurate for the periodic integrand).
    pub radial_nodes: usize,
}

impl DiskTransducer {
    /// A disk of the given diameter with the thesis's wavelength and damping, 48 radial nodes.
    pub fn with_diameter(diameter_m: f64) -> Self {
        Self {
            radius_m: diameter_m / 2.0,
            wavelength_m: crate::hardware::WAVELENGTH_M,
            damping_np_per_m: DAMPING_NP_PER_M,
            radial_nodes: 48,
        }
    }

    /// The complex field (re, im), relative to the phase of the centre path, at distance
    /// `distance_m` from the disk centre and angle `angle_rad` from its axis.
    fn field(&self, distance_m: f64, angle_rad: f64) -> (f64, f64) {
        let k = 2.0 * std::f64::consts::PI / self.wavelength_m;
        let (px, pz) = (distance_m * angle_rad.sin(), distance_m * angle_rad.cos());
        let radial = gauss_legendre_01(self.radial_nodes);
        let n_theta = 4 * self.radial_nodes;
        let (mut re, mut im) = (0.0, 0.0);
        for &(u, w) in &radial {
            let rho = u * self.radius_m;
            for j in 0..n_theta {
                let th = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n_theta as f64;
                let (x, y) = (rho * th.cos(), rho * th.sin());
                let r = ((px - x).powi(2) + y * y + pz * pz).sqrt();
                let amp = w * rho * (-self.damping_np_per_m * r).exp() / r;
                let ph = -k * (r - distance_m);
                re += amp * ph.cos();
                im += amp * ph.sin();
            }
        }
        (re, im)
    }

    /// Misalignment shift `G`, m, at distance `distance_m` (from the disk centre) and angle
    /// `angle_rad` from the disk axis (Sec. 4.4.2). Negative on the axis (a delay).
    pub fn misalignment_shift_m(
        &self,
        distance_m: f64,
        angle_rad: f64,
    ) -> Result<f64, AcousticsError> {
        positive("distance_m", distance_m)?;
        positive("radius_m", self.radius_m)?;
        positive("wavelength_m", self.wavelength_m)?;
        let (re, im) = self.field(distance_m, angle_rad);
        if re == 0.0 && im == 0.0 {
            return Err(AcousticsError::Singular {
                what: "misalignment shift (field null)",
                rcond: 0.0,
            });
        }
        let k = 2.0 * std::f64::consts::PI / self.wavelength_m;
        Ok(im.atan2(re) / k)
    }

    /// Field level at `angle_rad` relative to the axis at the same distance, dB (the
    /// radiation pattern of the model; 0 on the axis).
    pub fn relative_level_db(
        &self,
        distance_m: f64,
        angle_rad: f64,
    ) -> Result<f64, AcousticsError> {
        positive("distance_m", distance_m)?;
        let (r0, i0) = self.field(distance_m, 0.0);
        let (r1, i1) = self.field(distance_m, angle_rad);
        Ok(10.0 * ((r1 * r1 + i1 * i1) / (r0 * r0 + i0 * i0)).log10())
    }

    /// Range (max - min) of `G` over angles `0..=max_angle_rad` sampled at `steps + 1`
    /// equally spaced points, m (Fig. 4.4's "G varies by ... from 0 to 90 deg").
    pub fn misalignment_variation_m(
        &self,
        distance_m: f64,
        max_angle_rad: f64,
        steps: usize,
    ) -> Result<f64, AcousticsError> {
        let steps = steps.max(1);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..=steps {
            let g =
                self.misalignment_shift_m(distance_m, max_angle_rad * i as f64 / steps as f64)?;
            lo = lo.min(g);
            hi = hi.max(g);
        }
        Ok(hi - lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials() {
        let q = gauss_legendre_01(8);
        for p in 0..16 {
            let s: f64 = q.iter().map(|(x, w)| w * x.powi(p)).sum();
            assert!((s - 1.0 / (p as f64 + 1.0)).abs() < 1e-14, "{p}: {s}");
        }
    }

    #[test]
    fn on_axis_matches_closed_form() {
        // On the axis, int exp(-(gamma + i k) r) / r dA = 2 pi int_d^R exp(-(gamma + i k) r) dr
        // with R = sqrt(d^2 + a^2): an independent closed form for the quadrature.
        let t = DiskTransducer::with_diameter(7e-3);
        let d = 0.2;
        let k = 2.0 * std::f64::consts::PI / t.wavelength_m;
        let big_r = (d * d + t.radius_m * t.radius_m).sqrt();
        // (exp(-s d) - exp(-s R)) / s with s = gamma + i k, times exp(i k d)
        let (g, kk) = (t.damping_np_per_m, k);
        let ex = |r: f64| {
            let m = (-g * r).exp();
            (m * (-kk * r).cos(), m * (-kk * r).sin())
        };
        let (a, b) = ex(d);
        let (c, e) = ex(big_r);
        let (nr, ni) = (a - c, b - e);
        let den = g * g + kk * kk;
        let (qr, qi) = ((nr * g + ni * kk) / den, (ni * g - nr * kk) / den);
        let (cr, ci) = ((kk * d).cos(), (kk * d).sin());
        let (fr, fi) = (qr * cr - qi * ci, qr * ci + qi * cr);
        let expected = fi.atan2(fr) / k;
        let got = t.misalignment_shift_m(d, 0.0).unwrap();
        // 48-node Gauss rule on a smooth integrand: agreement to 1e-12 m.
        assert!((got - expected).abs() < 1e-12, "{got} {expected}");
        assert!(got < 0.0, "a delay on the axis (Sec. 4.4.2)");
    }
}
