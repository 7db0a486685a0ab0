//! Space model: covariance kernels (6.6), (6.7) and the covariance P_II (6.10) between the TOF
//! fluctuations of two straight rays, by quadrature and by the closed forms of Ch. 6 / App. A.
//!
//! # The quadrature (how it stays accurate for shared endpoints and collinear rays)
//!
//! With ray a(s) = a0 + s e1, s in [0, d1] and ray b(t) = b0 + t e2, t in [0, d2], the squared
//! distance |a(s) - b(t)|^2 = h^2 + |y|^2 where h is the distance between the two lines and
//! y = (Δs - c Δt, sinθ Δt) are the coordinates, relative to the point of closest approach
//! (s*, t*), in which the quadratic form is Euclidean (c = e1·e2 = cos θ). In polar
//! coordinates around that point the radial integral is elementary for both kernels,
//! G(R) = ∫_h^{sqrt(h²+R²)} k(r) r dr, so (6.10) becomes a sum over the four edges of the
//! parallelogram (the image of the parameter rectangle) of one-dimensional integrals
//!
//! P_II = (1 / sinθ) Σ_edges sign(p) ∫ G(|p| cosh w) / cosh w dw,
//!
//! with p the signed distance from the centre to the edge line and ℓ = |p| sinh w the position
//! along the edge. The integrand is analytic (the kink of the kernel at zero distance has been
//! integrated analytically), edges through the centre contribute nothing (rays sharing an
//! endpoint or intersecting), and the sinh substitution resolves the scale |p| of edges passing
//! close to the centre (nearly collinear rays). Each edge integral uses adaptive
//! Gauss-Kronrod (7, 15). Parallel rays (sinθ max(d1, d2) / D < 1e-11, the tilt counted in
//! the error) reduce to one integral over the difference of parameters with a trapezoidal
//! weight, in closed form for collinear rays under (6.6); nearly parallel rays (sinθ < 2e-3,
//! where the 1/sinθ of the polar sum loses digits) and those whose closest approach is far
//! away use nested adaptive quadrature.
//!
//! Long rays: the kernel is a peak of width D (or less) on rays of length L. Pieces longer
//! than 16 D are integrated in graded coordinates x = x0 + σ sinh(w) from the end where the
//! peak sits (σ the narrowest feature of the kernel), so the quadrature
//! samples the peak for any L/D (GK15 panels straight over [0, L] miss it once L/D > ~2e5).
//!
//! Accuracy: the test suite checks 1e-10 relative agreement with the closed forms (6.13),
//! corrected (6.14), the gaussian variance with erf, and an independent nested quadrature,
//! including shared endpoints at angles from 0 to 180 degrees and L/D from 1e-3 to 1e8. The
//! error estimate includes a bound on the rounding of the geometry in units of D (4 eps times
//! the rays' extent and offset over D: above 1e-10 relative once that exceeds about 1e5).

use nalgebra::{DMatrix, Point3, Vector3};

use crate::error::{TurbulenceError, positive};
use crate::quad::{self, Quad};

/// A straight sound ray from a sender to a microphone (positions in metres, base frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Sender position, m.
    pub sender: Point3<f64>,
    /// Microphone position, m.
    pub microphone: Point3<f64>,
}

impl Ray {
    /// A ray from `sender` to `microphone`.
    pub fn new(sender: Point3<f64>, microphone: Point3<f64>) -> Self {
        Self { sender, microphone }
    }
    /// Length of the ray (sender-microphone distance), m.
    pub fn length_m(&self) -> f64 {
        (self.microphone - self.sender).norm()
    }
}

/// Shape of the spatial covariance kernel P_nn(0, ζ) of the inverse sound speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum KernelShape {
    /// Exponential kernel exp(-|ζ|/D1), thesis eq. (6.6).
    Exponential,
    /// Gaussian kernel exp(-(|ζ|/D2)^2), thesis eq. (6.7).
    Gaussian,
}

/// How [`p_ii`] evaluates the double integral (6.10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum PiiEvaluation {
    /// The integral with the 2-norm, by quadrature to [`DEFAULT_REL_TOL`] (the default).
    #[default]
    Exact,
    /// The thesis's App. A approximation for rays that share an endpoint (a sender or a
    /// microphone): the 2-norm replaced by the mean of the 1-norm and the ∞-norm in the plane
    /// of the two rays ([`app_a_approximation`]); other pairs exact. Exponential kernel only.
    /// It is exact for collinear rays (so every ray's variance is unchanged) and
    /// underestimates the covariance of rays at an angle (by 3.7 % for 1 m rays 11° apart,
    /// D1 = 0.6 m), so it lowers the correlation of channels sharing a microphone: the
    /// alternative reading of how the thesis's simulations evaluated (6.10) (App. A gives the
    /// approximation "because the numerical evaluation of the double integral is
    /// computationally expensive").
    AppendixA,
}

/// A spatial covariance kernel of unit amplitude (c1 = 1 or c2 = 1 in (6.6), (6.7)), with
/// the way (6.10) is evaluated under it ([`PiiEvaluation`], exact by default).
///
/// With unit amplitude, [`p_ii`] returns m^2; multiply by the amplitude (s^2/m^2) to get
/// the TOF covariance in s^2 (see [`SpaceModel`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceKernel {
    shape: KernelShape,
    correlation_distance_m: f64,
    evaluation: PiiEvaluation,
}

impl SpaceKernel {
    /// A kernel of the given shape and correlation distance D (m, > 0).
    pub fn new(shape: KernelShape, correlation_distance_m: f64) -> Result<Self, TurbulenceError> {
        positive("correlation_distance_m", correlation_distance_m)?;
        Ok(Self {
            shape,
            correlation_distance_m,
            evaluation: PiiEvaluation::Exact,
        })
    }
    /// The same kernel with (6.10) evaluated by `evaluation`.
    ///
    /// # Errors
    /// [`TurbulenceError::OutOfRange`] for [`PiiEvaluation::AppendixA`] with a gaussian
    /// kernel (App. A is derived for the exponential kernel (6.6)).
    pub fn with_evaluation(self, evaluation: PiiEvaluation) -> Result<Self, TurbulenceError> {
        if evaluation == PiiEvaluation::AppendixA && self.shape != KernelShape::Exponential {
            return Err(TurbulenceError::OutOfRange {
                name: "evaluation (App. A needs the exponential kernel (6.6))",
                value: self.correlation_distance_m,
                accepted: "an exponential kernel",
            });
        }
        Ok(Self { evaluation, ..self })
    }
    /// How (6.10) is evaluated under this kernel.
    pub fn evaluation(&self) -> PiiEvaluation {
        self.evaluation
    }
    /// Exponential kernel (6.6) with D1 in metres.
    pub fn exponential(d1_m: f64) -> Result<Self, TurbulenceError> {
        Self::new(KernelShape::Exponential, d1_m)
    }
    /// Gaussian kernel (6.7) with D2 in metres.
    pub fn gaussian(d2_m: f64) -> Result<Self, TurbulenceError> {
        Self::new(KernelShape::Gaussian, d2_m)
    }
    /// The kernel shape.
    pub fn shape(&self) -> KernelShape {
        self.shape
    }
    /// Correlation distance D, m.
    pub fn correlation_distance_m(&self) -> f64 {
        self.correlation_distance_m
    }
    /// Kernel value at distance `zeta_m` (dimensionless, 1 at 0): (6.6) or (6.7).
    #[inline]
    pub fn value(&self, zeta_m: f64) -> f64 {
        let x = zeta_m.abs() / self.correlation_distance_m;
        match self.shape {
            KernelShape::Exponential => (-x).exp(),
            KernelShape::Gaussian => (-x * x).exp(),
        }
    }

    /// G(R) = ∫_h^{sqrt(h^2+R^2)} k(r) r dr, evaluated without cancellation, m^2.
    #[inline]
    fn radial(&self, h: f64, r_sq: f64, exp_h: f64) -> f64 {
        let d = self.correlation_distance_m;
        match self.shape {
            KernelShape::Exponential => {
                let r1 = (h * h + r_sq).sqrt();
                let delta = r_sq / (r1 + h) / d;
                let a = h / d;
                d * d * exp_h * (-a * libm::expm1(-delta) + one_minus_exp_1p(delta))
            }
            KernelShape::Gaussian => 0.5 * d * d * exp_h * (-libm::expm1(-r_sq / (d * d))),
        }
    }
    /// Width (m) of the narrowest feature of the kernel along a line at distance `h` from
    /// the peak, with a safety factor: the rounded kink of (6.6) (width h, floored at 1e-9 D
    /// where its effect on (6.10) is below rounding), else D (6.6), or the steepest slope of
    /// (6.7) where it does not underflow (width D^2 / (2 * 27 D)).
    fn feature_scale(&self, h: f64) -> f64 {
        let d = self.correlation_distance_m;
        match self.shape {
            KernelShape::Exponential => h.clamp(1e-9 * d, d) / 8.0,
            KernelShape::Gaussian => d / 64.0,
        }
    }
    /// The factor exp(-h/D) or exp(-h^2/D^2) used by [`Self::radial`].
    fn exp_h(&self, h: f64) -> f64 {
        let x = h / self.correlation_distance_m;
        match self.shape {
            KernelShape::Exponential => (-x).exp(),
            KernelShape::Gaussian => (-x * x).exp(),
        }
    }
}

/// 1 - e^{-x} (1 + x) for x >= 0, accurate for small x.
#[inline]
fn one_minus_exp_1p(x: f64) -> f64 {
    if x < 0.5 {
        // Σ_{n>=2} (-1)^n (n-1)/n! x^n
        let mut term = x * x / 2.0; // x^n / n! for n = 2
        let mut sum = term; // (n-1) = 1
        let mut n = 2.0;
        while n < 24.0 {
            n += 1.0;
            term *= -x / n;
            sum += (n - 1.0) * term;
        }
        sum
    } else {
        1.0 - (-x).exp() * (1.0 + x)
    }
}

/// Which algorithm evaluated a [`PiiEstimate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PiiMethod {
    /// A ray of zero length: the covariance is zero.
    Degenerate,
    /// Polar decomposition around the point of closest approach (general case).
    Polar,
    /// Parallel or collinear rays: one integral over the parameter difference.
    Parallel,
    /// Nearly parallel rays with a distant closest approach: nested adaptive quadrature.
    Nested,
    /// Rays sharing an endpoint under [`PiiEvaluation::AppendixA`]: the closed form of the
    /// approximation (`error_m2` is that of the evaluation, not of the approximation).
    AppendixA,
}

/// A covariance (6.10) with its estimated error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiiEstimate {
    /// P_II with unit kernel amplitude, m^2.
    pub value_m2: f64,
    /// Estimated absolute quadrature error, m^2.
    pub error_m2: f64,
    /// Kernel (or radial primitive) evaluations used.
    pub evaluations: usize,
    /// Algorithm used.
    pub method: PiiMethod,
}

/// Below this sine of the angle between the rays, [`p_ii`] uses the nested quadrature.
const NEARLY_PARALLEL_SIN: f64 = 2e-3;

/// Default relative tolerance of [`p_ii`].
pub const DEFAULT_REL_TOL: f64 = 1e-10;

/// P_II(Γa, Γb) of thesis eq. (6.10) with unit kernel amplitude, m^2, to relative accuracy
/// [`DEFAULT_REL_TOL`]. Symmetric in its ray arguments and in each ray's direction. A ray
/// with a non-finite end point gives NaN (a ray of length zero gives 0).
pub fn p_ii(kernel: &SpaceKernel, a: &Ray, b: &Ray) -> f64 {
    p_ii_with_tolerance(kernel, a, b, DEFAULT_REL_TOL).value_m2
}

/// P_II (6.10) to the requested relative tolerance (clamped to [1e-13, 1e-2]).
///
/// The relative accuracy holds while the kernel values along the rays are normal floating-point
/// numbers: for rays tens of correlation distances apart (P_II below about 1e-250 m^2, zero for
/// every use) the kernel underflows into subnormal numbers and only the absolute error is small.
pub fn p_ii_with_tolerance(kernel: &SpaceKernel, a: &Ray, b: &Ray, rel_tol: f64) -> PiiEstimate {
    let rel_tol = if rel_tol.is_finite() {
        rel_tol.clamp(1e-13, 1e-2)
    } else {
        DEFAULT_REL_TOL
    };
    let d1 = a.length_m();
    let d2 = b.length_m();
    if !(d1.is_finite() && d2.is_finite()) {
        return PiiEstimate {
            value_m2: f64::NAN,
            error_m2: f64::NAN,
            evaluations: 0,
            method: PiiMethod::Degenerate,
        };
    }
    if d1 == 0.0 || d2 == 0.0 {
        return PiiEstimate {
            value_m2: 0.0,
            error_m2: 0.0,
            evaluations: 0,
            method: PiiMethod::Degenerate,
        };
    }
    if kernel.evaluation == PiiEvaluation::AppendixA
        && let Some(value_m2) = appendix_a_shared_endpoint(kernel, a, b)
    {
        return PiiEstimate {
            value_m2,
            error_m2: 1e-14 * value_m2.abs(),
            evaluations: 0,
            method: PiiMethod::AppendixA,
        };
    }
    let e1 = (a.microphone - a.sender) / d1;
    let e2 = (b.microphone - b.sender) / d2;
    let w0 = a.sender - b.sender;
    let cross = e1.cross(&e2);
    // Take sin and cos so that sin^2 + cos^2 = 1 to rounding: the polar map relies on it.
    let (sin, c) = {
        let dot = e1.dot(&e2);
        if dot.abs() > 0.7 {
            let s = cross.norm().min(1.0);
            (s, dot.signum() * (1.0 - s * s).sqrt())
        } else {
            let c = dot.clamp(-1.0, 1.0);
            ((1.0 - c * c).sqrt(), c)
        }
    };
    // Treating the rays as parallel moves ray b by up to sin * d2 (first order in the
    // covariance: relative sin * max(d1, d2) / D); allowed below 1e-11 and counted in the error.
    let tilt = sin * d1.max(d2) / kernel.correlation_distance_m;
    if tilt < 1e-11 {
        let mut est = parallel(kernel, e1, d1, d2, w0, c, b, rel_tol);
        est.error_m2 += tilt * est.value_m2.abs();
        return est;
    }
    // Nearly parallel rays (below ~0.1 degree) lose accuracy in the polar sum (up to 5e-10
    // relative at 1e-4 rad, 0.6 at 1e-9 rad, rounding in the 1/sin terms; 1e-11 at 1e-3 rad):
    // the nested quadrature, which needs no 1/sin, takes them.
    if sin < NEARLY_PARALLEL_SIN {
        return nested(kernel, a.sender, e1, d1, b.sender, e2, d2, rel_tol);
    }
    // Closest approach of the two lines.
    let we1 = w0.dot(&e1);
    let we2 = w0.dot(&e2);
    let det = sin * sin;
    let s_star = (-we1 + c * we2) / det;
    let t_star = (we2 - c * we1) / det;
    let scale = d1.min(d2);
    if s_star.abs().max(t_star.abs()) * f64::EPSILON > 1e-3 * rel_tol * scale {
        return nested(kernel, a.sender, e1, d1, b.sender, e2, d2, rel_tol);
    }
    // Distance of the lines from the residual at the closest approach: first-order
    // insensitive to rounding errors in (s*, t*), unlike a projection on e1 x e2.
    let h = (w0 + e1 * s_star - e2 * t_star).norm();
    let exp_h = kernel.exp_h(h);
    let map = |s: f64, t: f64| -> (f64, f64) {
        let ds = s - s_star;
        let dt = t - t_star;
        (ds - c * dt, sin * dt)
    };
    let v = [map(0.0, 0.0), map(d1, 0.0), map(d1, d2), map(0.0, d2)];
    let tiny = 1e-13 * (d1 + d2);
    let mut edges = [(0.0_f64, 0.0_f64, 0.0_f64); 4]; // (|p|, wa, wb) with sign in |p| slot
    for k in 0..4 {
        let (vx, vy) = v[k];
        let (wx, wy) = v[(k + 1) % 4];
        let (ex, ey) = (wx - vx, wy - vy);
        let len = ex.hypot(ey);
        let (ux, uy) = (ex / len, ey / len);
        let p = uy * vx - ux * vy;
        if p.abs() <= tiny {
            continue;
        }
        let la = ux * vx + uy * vy;
        let lb = ux * wx + uy * wy;
        edges[k] = (p, (la / p.abs()).asinh(), (lb / p.abs()).asinh());
    }
    let edge_integral = |p: f64, wa: f64, wb: f64, tol: f64| -> Quad {
        let pa = p.abs();
        let n = ((wb - wa).abs() / 2.5).ceil() as usize;
        let mut q = quad::integrate(
            |w: f64| {
                let ch = w.cosh();
                let r = pa * ch;
                kernel.radial(h, r * r, exp_h) / ch
            },
            wa,
            wb,
            n.max(1),
            0.0,
            tol,
        );
        if p < 0.0 {
            q.value = -q.value;
        }
        q
    };
    let mut tol = rel_tol * 0.5;
    let mut evaluations = 0;
    for _attempt in 0..3 {
        let mut sum = 0.0;
        let mut sum_abs = 0.0;
        let mut err = 0.0;
        for &(p, wa, wb) in &edges {
            if p == 0.0 {
                continue;
            }
            let q = edge_integral(p, wa, wb, tol);
            evaluations += q.evaluations;
            sum += q.value;
            sum_abs += q.value.abs();
            err += q.error;
        }
        // Rounding in the signed sum of edge terms (the centre outside the parallelogram and
        // far from it in units of D makes the terms cancel): count it in the error.
        let err = err + 32.0 * f64::EPSILON * sum_abs;
        if err <= rel_tol * sum.abs() {
            // Plus the rounding of the geometry in units of D, as in the nested quadrature.
            let geometry =
                4.0 * f64::EPSILON * (w0.norm() + d1 + d2) / kernel.correlation_distance_m;
            return PiiEstimate {
                value_m2: sum / sin,
                error_m2: err / sin + geometry * (sum / sin).abs(),
                evaluations,
                method: PiiMethod::Polar,
            };
        }
        let cancellation = sum_abs / sum.abs();
        if !cancellation.is_finite() || 32.0 * f64::EPSILON * cancellation > 0.5 * rel_tol {
            break; // rounding-limited: refining the edge integrals cannot help
        }
        tol = (rel_tol / cancellation * 0.5).max(1e-15);
    }
    // The integrand is positive, so nested quadrature keeps its relative accuracy here.
    nested(kernel, a.sender, e1, d1, b.sender, e2, d2, rel_tol)
}

#[allow(clippy::too_many_arguments)]
fn parallel(
    kernel: &SpaceKernel,
    e: Vector3<f64>,
    d1: f64,
    d2: f64,
    w0_in: Vector3<f64>,
    c: f64,
    b: &Ray,
    rel_tol: f64,
) -> PiiEstimate {
    // Parametrize ray b along +e (reverse it if antiparallel; P_II does not depend on it).
    let w0 = if c >= 0.0 {
        w0_in
    } else {
        w0_in - (b.microphone - b.sender)
    };
    let along = w0.dot(&e);
    let h = (w0 - e * along).norm();
    let o = -along;
    // A distance between the lines at the rounding level of the end points is collinear.
    let h = if h <= 8.0 * f64::EPSILON * (w0.norm() + d1 + d2) {
        0.0
    } else {
        h
    };
    if h == 0.0 && kernel.shape == KernelShape::Exponential {
        // Collinear: ray a is [0, d1] and ray b [o, o + d2] on one line; closed form.
        // Ray b's sender along e, from the unshifted offset (exact when the rays share it).
        let ob = -w0_in.dot(&e);
        let (b0, b1) = if c >= 0.0 {
            (ob, ob + d2)
        } else {
            (ob - d2, ob)
        };
        let value_m2 = collinear_exponential(d1, b0, b1, kernel.correlation_distance_m);
        return PiiEstimate {
            value_m2,
            // Rounding, and the rounding of the end points in units of D (a gap of 0.6 m
            // between points 3 km from the origin is known to 5e-13 relative).
            error_m2: value_m2
                * (1e-14
                    + 8.0 * f64::EPSILON * (d1 + d2 + o.abs()) / kernel.correlation_distance_m),
            evaluations: 0,
            method: PiiMethod::Parallel,
        };
    }
    // |a(s) - b(t)|^2 = h^2 + (u - o)^2 with u = s - t; weight = overlap length.
    let weight = |u: f64| (d1.min(u + d2) - u.max(0.0)).max(0.0);
    let mut br = [-d2, 0.0, d1 - d2, d1, o.clamp(-d2, d1)];
    br.sort_by(f64::total_cmp);
    let f = |u: f64| {
        let du = u - o;
        kernel.value((h * h + du * du).sqrt()) * weight(u)
    };
    // Between breaks the weight is linear and the kernel monotone, with its narrowest
    // feature (width D, or h for the rounded kink of (6.6)) at the end nearest to o.
    let sigma = kernel.feature_scale(h);
    let mut q = Quad::default();
    for w in br.windows(2) {
        if w[1] > w[0] {
            let from_lo = (w[0] - o).abs() <= (w[1] - o).abs();
            q += integrate_graded(&f, w[0], w[1], from_lo, sigma, kernel, 0.0, rel_tol * 0.5);
        }
    }
    PiiEstimate {
        value_m2: q.value,
        error_m2: q.error,
        evaluations: q.evaluations,
        method: PiiMethod::Parallel,
    }
}

#[allow(clippy::too_many_arguments)]
fn nested(
    kernel: &SpaceKernel,
    a0: Point3<f64>,
    e1: Vector3<f64>,
    d1: f64,
    b0: Point3<f64>,
    e2: Vector3<f64>,
    d2: f64,
    rel_tol: f64,
) -> PiiEstimate {
    let w0 = a0 - b0;
    let c = e1.dot(&e2);
    // t0(s): projection of a(s) on line b; breaks of the outer integral where t0 hits 0 or d2
    // and at the closest approach of the lines (where the distance to line b is smallest).
    let t0 = |s: f64| w0.dot(&e2) + s * c;
    let mut br = [0.0, d1, 0.0, 0.0, 0.0];
    let mut n = 2;
    if c.abs() > 1e-300 {
        for target in [0.0, d2] {
            let s = (target - w0.dot(&e2)) / c;
            if s > 0.0 && s < d1 {
                br[n] = s;
                n += 1;
            }
        }
    }
    let perp_e1 = e1 - e2 * c;
    let perp_w0 = w0 - e2 * w0.dot(&e2);
    let sin2 = perp_e1.norm_squared();
    let mut h_lines = perp_w0.norm();
    if sin2 > 0.0 {
        let s_star = -perp_w0.dot(&perp_e1) / sin2;
        if s_star.is_finite() {
            h_lines = (perp_w0 + perp_e1 * s_star).norm();
            if s_star > 0.0 && s_star < d1 {
                br[n] = s_star;
                n += 1;
            }
        }
    }
    br[..n].sort_by(f64::total_cmp);
    let sigma_outer = kernel.feature_scale(h_lines);
    let mut evals = 0usize;
    let mut inner_rel_err = 0.0_f64;
    let mut outer_f = |s: f64| {
        let p = w0 + e1 * s;
        let tp = t0(s);
        let tc = tp.clamp(0.0, d2);
        // The inner integrand peaks at tc with the width of the kernel at distance rho.
        let sigma = kernel.feature_scale((p - e2 * tp).norm());
        let g = |t: f64| kernel.value((p - e2 * t).norm());
        let inner = if d2 <= GRADED_ABOVE_D * kernel.correlation_distance_m {
            quad::integrate_pieces(&g, &[0.0, tc, d2], 0.0, rel_tol * 0.1)
        } else {
            let mut q = integrate_graded(&g, 0.0, tc, false, sigma, kernel, 0.0, rel_tol * 0.1);
            q += integrate_graded(&g, tc, d2, true, sigma, kernel, 0.0, rel_tol * 0.1);
            q
        };
        evals += inner.evaluations;
        if inner.value > 0.0 {
            inner_rel_err = inner_rel_err.max(inner.error / inner.value);
        }
        inner.value
    };
    let mut outer = Quad::default();
    for w in br[..n].windows(2) {
        if w[1] > w[0] {
            let len = w[1] - w[0];
            if len <= GRADED_ABOVE_D * kernel.correlation_distance_m {
                outer += quad::integrate(&mut outer_f, w[0], w[1], 1, 0.0, rel_tol * 0.5);
            } else {
                // Features at both ends (a break, the closest approach): grade from each.
                let mid = 0.5 * (w[0] + w[1]);
                let tol = rel_tol * 0.5;
                let so = sigma_outer;
                outer += integrate_graded(&mut outer_f, w[0], mid, true, so, kernel, 0.0, tol);
                outer += integrate_graded(&mut outer_f, mid, w[1], false, so, kernel, 0.0, tol);
            }
        }
    }
    PiiEstimate {
        value_m2: outer.value,
        // The inner integrals' errors (relative, each at most inner_rel_err) add to the outer.
        // Distances are computed from positions up to |w0| + d1 + d2 away: their rounding,
        // in units of D, is a relative error of the kernel.
        error_m2: outer.error
            + (inner_rel_err
                + 4.0 * f64::EPSILON * (w0.norm() + d1 + d2) / kernel.correlation_distance_m)
                * outer.value.abs(),
        evaluations: evals,
        method: PiiMethod::Nested,
    }
}

/// Pieces longer than this many correlation distances are integrated in the graded
/// coordinates of [`integrate_graded`]; shorter ones directly (GK15 resolves the kernel there).
const GRADED_ABOVE_D: f64 = 16.0;

/// ∫_a^b f for an integrand whose narrowest feature, of width about `sigma` (m), sits at the
/// end `a` (`from_a`) or `b` and whose scales grow away from it (a kernel peak of width D on
/// a ray of length L >> D). Pieces longer than [`GRADED_ABOVE_D`] D are integrated in
/// x = a + sigma sinh(w) (or b - sigma sinh(w)), which resolves every scale from sigma to
/// b - a with about one GK15 panel per factor 12, so a peak is sampled for any L/D; shorter
/// pieces directly.
#[allow(clippy::too_many_arguments)]
fn integrate_graded<F: FnMut(f64) -> f64>(
    mut f: F,
    a: f64,
    b: f64,
    from_a: bool,
    sigma: f64,
    kernel: &SpaceKernel,
    abs_tol: f64,
    rel_tol: f64,
) -> Quad {
    let len = b - a;
    if len.is_nan() || len <= 0.0 {
        return Quad::default();
    }
    if len <= GRADED_ABOVE_D * kernel.correlation_distance_m {
        return quad::integrate(f, a, b, 1, abs_tol, rel_tol);
    }
    let w_max = (len / sigma).asinh();
    let panels = (w_max / 2.5).ceil() as usize;
    quad::integrate(
        |w: f64| {
            let d = (sigma * w.sinh()).min(len);
            let x = if from_a { a + d } else { b - d };
            f(x) * sigma * w.cosh()
        },
        0.0,
        w_max,
        panels.max(1),
        abs_tol,
        rel_tol,
    )
}

/// ∫_0^{d1} ∫_{b0}^{b1} exp(-|s - t| / D) dt ds (m^2, b0 <= b1): collinear rays under (6.6) in
/// closed form. Both intervals are split at all four endpoints; the result is a sum of
/// positive terms (a segment with itself: the variance (6.13); two segments a gap g apart:
/// D^2 e^{-g/D} (1 - e^{-l1/D}) (1 - e^{-l2/D})), so it is accurate to rounding for any
/// length / D, overlapping, nested or disjoint.
fn collinear_exponential(d1: f64, b0: f64, b1: f64, d: f64) -> f64 {
    let mut pts = [0.0, d1, b0, b1];
    pts.sort_by(f64::total_cmp);
    // (lo, hi, in ray a, in ray b) of the elementary segments.
    let mut segs = [(0.0_f64, 0.0_f64, false, false); 3];
    for (k, seg) in segs.iter_mut().enumerate() {
        let (lo, hi) = (pts[k], pts[k + 1]);
        let mid = 0.5 * (lo + hi);
        *seg = (
            lo,
            hi,
            hi > lo && (0.0..=d1).contains(&mid),
            hi > lo && (b0..=b1).contains(&mid),
        );
    }
    let one_minus_exp = |l: f64| -libm::expm1(-l / d);
    let mut total = 0.0;
    for (i, &(lo_i, hi_i, in_a, _)) in segs.iter().enumerate() {
        if !in_a {
            continue;
        }
        for (j, &(lo_j, hi_j, _, in_b)) in segs.iter().enumerate() {
            if !in_b {
                continue;
            }
            total += if i == j {
                2.0 * d * d_times_phi(hi_i - lo_i, d)
            } else {
                let gap = if hi_i <= lo_j {
                    lo_j - hi_i
                } else {
                    lo_i - hi_j
                };
                (d * one_minus_exp(hi_i - lo_i))
                    * (d * one_minus_exp(hi_j - lo_j))
                    * (-gap / d).exp()
            };
        }
    }
    total
}

/// Nested adaptive quadrature of (6.10), independent of the polar method; slow but simple.
/// Exposed as a cross-check (used by the tests and the benches).
pub fn p_ii_nested(kernel: &SpaceKernel, a: &Ray, b: &Ray, rel_tol: f64) -> PiiEstimate {
    let d1 = a.length_m();
    let d2 = b.length_m();
    if d1 == 0.0 || d2 == 0.0 {
        return PiiEstimate {
            value_m2: 0.0,
            error_m2: 0.0,
            evaluations: 0,
            method: PiiMethod::Degenerate,
        };
    }
    let e1 = (a.microphone - a.sender) / d1;
    let e2 = (b.microphone - b.sender) / d2;
    nested(kernel, a.sender, e1, d1, b.sender, e2, d2, rel_tol)
}

/// Correlation coefficient C = P_II(a, b) / sqrt(P_II(a, a) P_II(b, b)) between the TOF
/// fluctuations of two rays (Sec. 6.2.2, "Longitudinal Correlation"). Zero-length rays give 0.
pub fn correlation(kernel: &SpaceKernel, a: &Ray, b: &Ray) -> f64 {
    let den = (p_ii(kernel, a, a) * p_ii(kernel, b, b)).sqrt();
    if den > 0.0 {
        p_ii(kernel, a, b) / den
    } else {
        0.0
    }
}

/// Matrix of P_II (m^2, unit kernel amplitude) between all pairs of `rays`.
pub fn covariance_matrix(kernel: &SpaceKernel, rays: &[Ray]) -> DMatrix<f64> {
    let n = rays.len();
    let mut m = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in i..n {
            let v = p_ii(kernel, &rays[i], &rays[j]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
    m
}

/// x + e^{-x} - 1 for x >= 0, accurate for small x.
fn x_plus_expm1_neg(x: f64) -> f64 {
    if x < 0.1 {
        // Σ_{n>=2} (-x)^n / n!
        let mut term = x * x / 2.0;
        let mut sum = term;
        for n in 3..20 {
            term *= -x / n as f64;
            sum += term;
        }
        sum
    } else {
        x + libm::expm1(-x)
    }
}

/// Variance of one ray of length `d_m` under the exponential kernel with unit amplitude,
/// thesis eq. (6.13) divided by c1: 2 D1^2 (d/D1 + exp(-d/D1) - 1), m^2.
pub fn variance_exponential_closed(d_m: f64, d1_m: f64) -> f64 {
    2.0 * d1_m * d_times_phi(d_m.abs(), d1_m)
}

/// D φ(len/D) = len - D + D e^{-len/D} (len >= 0), without cancellation for small len/D and
/// without overflow of len/D (or underflow of D^2 in the callers) for tiny D, m.
fn d_times_phi(len: f64, d: f64) -> f64 {
    let x = len / d;
    if x > 1e15 {
        len - d
    } else {
        d * x_plus_expm1_neg(x)
    }
}

/// Variance of one ray of length `d_m` under the gaussian kernel (6.7) with unit amplitude,
/// m^2: d D2 sqrt(pi) erf(d/D2) - D2^2 (1 - exp(-(d/D2)^2)). The thesis states that no
/// closed form exists for (6.7); with the error function one does.
pub fn variance_gaussian_closed(d_m: f64, d2_m: f64) -> f64 {
    let x = d_m / d2_m;
    d_m * d2_m * std::f64::consts::PI.sqrt() * libm::erf(x) + d2_m * d2_m * libm::expm1(-x * x)
}

/// Covariance (unit amplitude, m^2) of two collinear rays that share the sender and point the
/// same way, of lengths `d_m` and `gamma * d_m` (gamma >= 1), exponential kernel: the numerator
/// of thesis eq. (6.14) times D1^2, with the sign of exp(-(gamma-1) d/D1) corrected as in
/// docs/reproduction.md: D1^2 (2 d/D1 - 1 + exp(-d/D1) + exp(-gamma d/D1) - exp(-(gamma-1) d/D1)).
/// This is also App. A's F0(gamma) (with the same correction).
pub fn covariance_collinear_closed(d_m: f64, gamma: f64, d1_m: f64) -> f64 {
    let x = d_m / d1_m;
    let a = -libm::expm1(-x); // 1 - e^{-x}
    let b = -libm::expm1(-(gamma - 1.0) * x); // 1 - e^{-(γ-1)x}
    // 2x - 1 + e^{-x} + e^{-γx} - e^{-(γ-1)x} = 2(x + e^{-x} - 1) + (1 - e^{-x}) b
    d1_m * d1_m * (2.0 * x_plus_expm1_neg(x) + a * b)
}

/// Correlation of the collinear rays of [`covariance_collinear_closed`]: thesis eq. (6.14)
/// with the sign correction of docs/reproduction.md.
pub fn correlation_collinear_closed(d_m: f64, gamma: f64, d1_m: f64) -> f64 {
    let num = covariance_collinear_closed(d_m, gamma, d1_m);
    let den = (variance_exponential_closed(d_m, d1_m)
        * variance_exponential_closed(gamma * d_m, d1_m))
    .sqrt();
    num / den
}

/// App. A's P_II of two rays of nonzero length if they share an endpoint (to 1e-12 of their
/// lengths), measured from that endpoint; `None` otherwise.
fn appendix_a_shared_endpoint(kernel: &SpaceKernel, a: &Ray, b: &Ray) -> Option<f64> {
    let tol = 1e-12 * (a.length_m() + b.length_m());
    let pairs = [
        (a.sender, a.microphone, b.sender, b.microphone),
        (a.microphone, a.sender, b.microphone, b.sender),
        (a.sender, a.microphone, b.microphone, b.sender),
        (a.microphone, a.sender, b.sender, b.microphone),
    ];
    let (shared, end_a, _, end_b) = pairs.into_iter().find(|p| (p.0 - p.2).norm() <= tol)?;
    let (u, v) = (end_a - shared, end_b - shared);
    let (du, dv) = (u.norm(), v.norm());
    let phi = u.cross(&v).norm().atan2(u.dot(&v));
    let (short, long) = (du.min(dv), du.max(dv));
    Some(app_a_approximation(
        short,
        long / short,
        phi,
        kernel.correlation_distance_m,
    ))
}

/// Thesis App. A: P_II (unit amplitude, m^2, exponential kernel) of two rays sharing an
/// endpoint, of lengths `d_i_m` and `gamma * d_i_m` (gamma >= 1), at angle `phi_rad` between
/// them, with the 2-norm replaced by the average of the 1-norm and the ∞-norm in the plane of
/// the rays, the x axis along the longer ray (the frame in which App. A's printed closed form
/// holds, see [`app_a_printed`]). Evaluated exactly: the parameter rectangle is split into
/// the polygons on which the approximate norm is linear and the exponential of a linear
/// function is integrated over each triangle in closed form. Valid for every γ and φ.
/// At φ = 0 this equals the corrected F0 (the approximate norm is exact on collinear
/// vectors); against the quadrature of (6.10) it errs by up to 16 % (D1 = 24 cm, 1 m rays)
/// and never exceeds it, since max + min/2 >= the 2-norm.
pub fn app_a_approximation(d_i_m: f64, gamma: f64, phi_rad: f64, d1_m: f64) -> f64 {
    let alpha = 1.0 / d1_m;
    let (sn, cs) = phi_rad.sin_cos();
    let sn = sn.abs();
    // x axis along the longer ray (parameter s), the other ray at angle φ (parameter t).
    let d1 = d_i_m * gamma.max(1.0);
    let d2 = d_i_m * gamma.min(1.0);
    // v = (s - t cs, t sn); approximate norm N = (|vx| + |vy| + max(|vx|, |vy|)) / 2.
    // Linear forms whose signs select the pieces: vx, vx - vy, vx + vy (vy >= 0 on the domain).
    let forms = [(1.0, -cs), (1.0, -cs - sn), (1.0, -cs + sn)];
    let rect = [(0.0, 0.0), (d1, 0.0), (d1, d2), (0.0, d2)];
    let mut total = 0.0;
    for mask in 0..8u32 {
        let mut clipped = SmallPolygon::new(&rect);
        for (k, &(fs, ft)) in forms.iter().enumerate() {
            let sign = if mask & (1 << k) != 0 { 1.0 } else { -1.0 };
            clipped = clip(&clipped, sign * fs, sign * ft);
            if clipped.len < 3 {
                break;
            }
        }
        if clipped.len < 3 {
            continue;
        }
        let poly = clipped.as_slice();
        // Pick the linear norm on this piece from a centroid sample.
        let (cx, cy) = centroid(poly);
        let vx = cx - cy * cs;
        let vy = cy * sn;
        let sx = if vx >= 0.0 { 1.0 } else { -1.0 };
        // N = (sx vx + vy + max) / 2, max = sx vx if |vx| >= vy else vy.
        let (ns, nt) = if vx.abs() >= vy {
            (sx, -sx * cs + 0.5 * sn) // (2 sx vx + vy)/2 in (s, t)
        } else {
            (0.5 * sx, -0.5 * sx * cs + sn) // (sx vx + 2 vy)/2
        };
        let z = |(s, t): (f64, f64)| -alpha * (ns * s + nt * t);
        for i in 1..poly.len() - 1 {
            let (p0, p1, p2) = (poly[0], poly[i], poly[i + 1]);
            let area2 = ((p1.0 - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (p1.1 - p0.1)).abs();
            total += area2 * exp_divided_difference(z(p0), z(p1), z(p2));
        }
    }
    total
}

/// The closed form printed in thesis App. A for the approximation of
/// [`app_a_approximation`], with F0's sign corrected as in docs/reproduction.md and the
/// |φ| = arctan 2 case taken as the continuous limit of the 45-90° branch (as printed):
///
/// P = F0(γ) at φ = 0; 2F(3/2|s|) - 4F(|s|) + F(b_p1) + F(b_m1) e^{-αγd_i} for 0 < |φ| <= 45°;
/// F(3/2|s|) - 4F(|s|) + 2F(b_p2) + F(b_m1) e^{-αγd_i} for 45° < |φ| <= 90°;
/// F(3/2|s|) - 2F(b_p2) + F(b_p1) e^{-αγd_i} for 90° < |φ| <= 135°;
/// F(b_p1) (e^{-αγd_i} - 1) for 135° < |φ| <= 180°; with F(x) = D1^2 (e^{-α d_i x} - 1)/x,
/// α = 1/D1, b_p1 = |s|/2 + |c|, b_p2 = |s| + |c|/2, b_m1 = |s|/2 - |c|.
///
/// Checked against the exact evaluation: equal to rounding for γ >= 1.5 at every angle;
/// for γ close to 1 the printed branches do not hold near 40° (0.46 % off at γ = 1, 6e-5 at
/// γ = 1.3), because the region boundaries then leave the parameter rectangle through other
/// sides than the branches assume. `phi_rad` is folded into [0, π].
pub fn app_a_printed(d_i_m: f64, gamma: f64, phi_rad: f64, d1_m: f64) -> f64 {
    let alpha = 1.0 / d1_m;
    let phi = phi_rad.rem_euclid(2.0 * std::f64::consts::PI);
    let phi = if phi > std::f64::consts::PI {
        2.0 * std::f64::consts::PI - phi
    } else {
        phi
    };
    let (sn, cs) = (phi.sin().abs(), phi.cos().abs());
    let dd = d1_m * d1_m;
    // F(x) = D^2 (e^{-α d x} - 1)/x = -D^2 α d expm1(z)/z, z = -α d x (limit -D^2 α d at x = 0).
    let f = |x: f64| {
        let z = -alpha * d_i_m * x;
        let r = if z.abs() < 1e-10 {
            1.0 + 0.5 * z
        } else {
            libm::expm1(z) / z
        };
        -dd * alpha * d_i_m * r
    };
    let (bp1, bp2, bm1) = (sn / 2.0 + cs, sn + cs / 2.0, sn / 2.0 - cs);
    let e = (-alpha * gamma * d_i_m).exp();
    let deg = phi.to_degrees();
    if phi == 0.0 {
        covariance_collinear_closed(d_i_m, gamma, d1_m)
    } else if deg <= 45.0 {
        2.0 * f(1.5 * sn) - 4.0 * f(sn) + f(bp1) + f(bm1) * e
    } else if deg <= 90.0 {
        f(1.5 * sn) - 4.0 * f(sn) + 2.0 * f(bp2) + f(bm1) * e
    } else if deg <= 135.0 {
        f(1.5 * sn) - 2.0 * f(bp2) + f(bp1) * e
    } else {
        f(bp1) * (e - 1.0)
    }
}

/// A convex polygon of at most 8 vertices (a rectangle clipped by three half planes has at
/// most 7): fixed storage, so the App. A evaluation does not allocate.
#[derive(Clone, Copy)]
struct SmallPolygon {
    points: [(f64, f64); 8],
    len: usize,
}

impl SmallPolygon {
    fn new(points: &[(f64, f64)]) -> Self {
        let mut p = Self {
            points: [(0.0, 0.0); 8],
            len: points.len(),
        };
        p.points[..points.len()].copy_from_slice(points);
        p
    }
    fn as_slice(&self) -> &[(f64, f64)] {
        &self.points[..self.len]
    }
}

/// Sutherland-Hodgman clip of a convex polygon to the half plane fs*s + ft*t >= 0.
fn clip(poly: &SmallPolygon, fs: f64, ft: f64) -> SmallPolygon {
    let mut out = SmallPolygon {
        points: [(0.0, 0.0); 8],
        len: 0,
    };
    let mut push = |p: (f64, f64)| {
        if out.len < out.points.len() {
            out.points[out.len] = p;
            out.len += 1;
        }
    };
    let f = |p: (f64, f64)| fs * p.0 + ft * p.1;
    let pts = poly.as_slice();
    for i in 0..pts.len() {
        let p = pts[i];
        let q = pts[(i + 1) % pts.len()];
        let (fp, fq) = (f(p), f(q));
        if fp >= 0.0 {
            push(p);
        }
        if (fp >= 0.0) != (fq >= 0.0) {
            let r = fp / (fp - fq);
            push((p.0 + r * (q.0 - p.0), p.1 + r * (q.1 - p.1)));
        }
    }
    out
}

fn centroid(poly: &[(f64, f64)]) -> (f64, f64) {
    let n = poly.len() as f64;
    let (sx, sy) = poly.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    (sx / n, sy / n)
}

/// exp[z0, z1, z2]: the second divided difference of exp, i.e. the integral of
/// exp(z0 + (z1-z0) u + (z2-z0) v) over the unit simplex (area 1/2).
fn exp_divided_difference(z0: f64, z1: f64, z2: f64) -> f64 {
    let mut z = [z0, z1, z2];
    z.sort_by(f64::total_cmp);
    let [x0, x1, x2] = z;
    if x2 - x0 < 0.5 {
        // Taylor around x0: Σ_n h_n(0, a, b) / (n + 2)!, h_n complete homogeneous.
        let a = x1 - x0;
        let b = x2 - x0;
        let mut sum = 0.0;
        let mut fact = 2.0; // (n+2)! for n = 0
        let mut a_pow = [1.0_f64; 32];
        for k in 1..32 {
            a_pow[k] = a_pow[k - 1] * a;
        }
        // h_n = Σ_{k=0}^n a^k b^{n-k}
        let mut h = [0.0_f64; 30];
        for (n, hn) in h.iter_mut().enumerate() {
            let mut s = 0.0;
            let mut bp = 1.0;
            for k in (0..=n).rev() {
                s += a_pow[k] * bp;
                bp *= b;
            }
            *hn = s;
        }
        for (n, hn) in h.iter().enumerate() {
            if n > 0 {
                fact *= (n + 2) as f64;
            }
            sum += hn / fact;
        }
        return x0.exp() * sum;
    }
    let dd1 = |p: f64, q: f64| -> f64 {
        // exp[p, q] = e^p (e^{q-p} - 1)/(q - p)
        let d = q - p;
        if d.abs() < 1e-300 {
            p.exp()
        } else {
            p.exp() * libm::expm1(d) / d
        }
    };
    (dd1(x1, x2) - dd1(x0, x1)) / (x2 - x0)
}

/// Turbulence space model with amplitude: the TOF covariance in s^2 between two rays is
/// `amplitude_s2_per_m2 * P_II`, the amplitude chosen so a 1 m ray has the given STD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceModel {
    kernel: SpaceKernel,
    std_at_1m_s: f64,
    amplitude_s2_per_m2: f64,
}

impl SpaceModel {
    /// A model with the given kernel and TOF standard deviation of a 1 m ray, s (> 0).
    pub fn new(kernel: SpaceKernel, std_at_1m_s: f64) -> Result<Self, TurbulenceError> {
        positive("std_at_1m_s", std_at_1m_s)?;
        let one = Ray::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
        let p1 = p_ii(&kernel, &one, &one);
        Ok(Self {
            kernel,
            std_at_1m_s,
            amplitude_s2_per_m2: std_at_1m_s * std_at_1m_s / p1,
        })
    }
    /// The kernel.
    pub fn kernel(&self) -> &SpaceKernel {
        &self.kernel
    }
    /// STD of the TOF fluctuation of a 1 m ray, s.
    pub fn std_at_1m_s(&self) -> f64 {
        self.std_at_1m_s
    }
    /// Kernel amplitude c1 (or c2), s^2/m^2.
    pub fn amplitude_s2_per_m2(&self) -> f64 {
        self.amplitude_s2_per_m2
    }
    /// TOF covariance between two rays, s^2: (6.10) times the amplitude.
    pub fn covariance_s2(&self, a: &Ray, b: &Ray) -> f64 {
        self.amplitude_s2_per_m2 * p_ii(&self.kernel, a, b)
    }
    /// TOF standard deviation of a ray of length `d_m`, s.
    pub fn std_s(&self, d_m: f64) -> f64 {
        let r = Ray::new(Point3::origin(), Point3::new(d_m.abs(), 0.0, 0.0));
        self.covariance_s2(&r, &r).sqrt()
    }
    /// TOF covariance matrix of `rays`, s^2.
    pub fn covariance_matrix_s2(&self, rays: &[Ray]) -> DMatrix<f64> {
        covariance_matrix(&self.kernel, rays) * self.amplitude_s2_per_m2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stable_helpers_match_direct_formulas() {
        // Series and direct branches agree where both are accurate (relative 1e-13).
        for &x in &[0.3_f64, 0.49, 0.51, 0.8, 2.0] {
            let direct = 1.0 - (-x).exp() * (1.0 + x);
            assert!((one_minus_exp_1p(x) - direct).abs() < 1e-13 * direct);
        }
        for &x in &[0.05_f64, 0.099, 0.101, 0.5, 3.0] {
            let direct = x + (-x).exp() - 1.0;
            assert!((x_plus_expm1_neg(x) - direct).abs() < 1e-12 * direct);
        }
        // Tiny arguments: leading terms x^2/2 (no cancellation to zero).
        assert!((one_minus_exp_1p(1e-9) / 5e-19 - 1.0).abs() < 1e-8);
        assert!((x_plus_expm1_neg(1e-9) / 5e-19 - 1.0).abs() < 1e-8);
    }

    #[test]
    fn exp_divided_difference_is_the_simplex_integral() {
        // ∫_simplex exp(z0 + a u + b v) = e^{z0} T(a, b), checked with distinct and nearly
        // coincident nodes against the closed form for distinct nodes.
        let closed = |z0: f64, z1: f64, z2: f64| {
            let d = |p: f64, q: f64| (q.exp() - p.exp()) / (q - p);
            (d(z1, z2) - d(z0, z1)) / (z2 - z0)
        };
        for &(a, b, c) in &[(-1.0, -2.5, -4.0), (0.0, -0.3, -3.0), (-2.0, -2.2, -2.6)] {
            assert!((exp_divided_difference(a, b, c) - closed(a, b, c)).abs() < 1e-13);
        }
        // All equal: e^z / 2.
        assert!((exp_divided_difference(-1.0, -1.0, -1.0) - 0.5 * (-1f64).exp()).abs() < 1e-15);
        // Nearly equal nodes take the series branch and stay continuous.
        let near = exp_divided_difference(-1.0, -1.0 + 1e-7, -1.0 + 2e-7);
        assert!((near - 0.5 * (-1f64 + 1e-7).exp()).abs() < 1e-12);
    }
}
