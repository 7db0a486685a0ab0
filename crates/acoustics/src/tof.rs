//! Time-of-flight models between a sender `S` and a microphone `M` (Sec. 5.2.2).
//!
//! Three forms, from physical truth to filter model:
//!
//! * [`curved_ray_tof`]: the exact travel time along the refracted (curved) ray in a linear
//!   speed profile `c(z) = c_r + c_grad (z - z_r)`, any geometry. Rays in such a medium are
//!   circular arcs centred on the zero-speed plane, and the travel time is the hyperbolic
//!   distance `tof = (2/|c_grad|) asinh(|M - S| / (2 sqrt(h_S h_M)))`, `h = c / |c_grad|`
//!   (the height above that plane). [`curved_ray_tof_horizontal`] is the thesis's special case
//!   (5.8) for a ray that leaves the sender horizontally.
//! * [`straight_ray_tof`]: the integral (5.6) of `1/c` along the straight line, i.e. the
//!   thesis's (5.7) with its missing factor restored (docs/reproduction.md):
//!   `tof = ln(1 + c_grad (e)_z d / c_s) / (c_grad (e)_z)`.
//! * [`inverse_velocity_tof`]: the inverse-speed form (5.9)/(7.6), linear in `n_r`, `n_grad`.

use nalgebra::Point3;

use crate::atmosphere::{InverseSpeedModel, LinearAtmosphere};

/// `ln(1 + x) / x`, accurate also for small `|x|` (series below 1e-4), s.t. `f(0) = 1`.
fn ln1p_over_x(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x / 2.0 + x * x / 3.0 - x * x * x / 4.0
    } else {
        x.ln_1p() / x
    }
}

/// TOF along the straight line from `sender_m` to `mic_m` through a linear speed profile,
/// thesis eq. (5.7) as corrected (docs/reproduction.md): with `c_s` the speed at the sender,
/// `d = |M - S|` and `(e)_z d = (M - S)_z`,
///
/// `tof = d / c_s * ln(1 + x) / x`,  `x = c_grad (M - S)_z / c_s`
///
/// which is `ln(1 + c_grad (e)_z d / c_s) / (c_grad (e)_z)` and tends to `d / c_s` for a
/// horizontal ray (no division by zero). Exact for vertical rays. Returns s.
pub fn straight_ray_tof(
    atmosphere: &LinearAtmosphere,
    sender_m: &Point3<f64>,
    mic_m: &Point3<f64>,
) -> f64 {
    let c_s = atmosphere.speed_at(sender_m);
    let d = (mic_m - sender_m).norm();
    let x = atmosphere.speed_gradient_per_s * (mic_m.z - sender_m.z) / c_s;
    d / c_s * ln1p_over_x(x)
}

/// Exact TOF along the refracted ray (circular arc) from `sender_m` to `mic_m` in a linear
/// speed profile: `tof = (2/|g|) asinh(|M - S| / (2 sqrt(h_S h_M)))`, `h = c/|g|`, which for
/// `g -> 0` tends to `|M - S| / sqrt(c_S c_M)`. It reproduces the thesis's (5.8) for a
/// horizontal start and (5.7) for a vertical ray. Both points must have positive speed.
/// Returns s.
pub fn curved_ray_tof(
    atmosphere: &LinearAtmosphere,
    sender_m: &Point3<f64>,
    mic_m: &Point3<f64>,
) -> f64 {
    let c1 = atmosphere.speed_at(sender_m);
    let c2 = atmosphere.speed_at(mic_m);
    let d = (mic_m - sender_m).norm();
    let g = atmosphere.speed_gradient_per_s.abs();
    let root = (c1 * c2).sqrt();
    if g == 0.0 {
        return d / root;
    }
    // asinh(u)/g with u = d g / (2 root): stable as g -> 0 via the ratio asinh(u)/u.
    let u = d * g / (2.0 * root);
    let ratio = if u < 1e-4 {
        1.0 - u * u / 6.0
    } else {
        u.asinh() / u
    };
    d / root * ratio
}

/// Length of the refracted ray (circular arc centred on the zero-speed plane) from `sender_m`
/// to `mic_m`, m. Equals `|M - S|` without gradient.
pub fn curved_ray_length(
    atmosphere: &LinearAtmosphere,
    sender_m: &Point3<f64>,
    mic_m: &Point3<f64>,
) -> f64 {
    let d = (mic_m - sender_m).norm();
    let g = atmosphere.speed_gradient_per_s.abs();
    if g == 0.0 || d == 0.0 {
        return d;
    }
    // Heights above the zero-speed plane and horizontal separation.
    let h1 = atmosphere.speed_at(sender_m) / g;
    let h2 = atmosphere.speed_at(mic_m) / g;
    let rho = ((mic_m.x - sender_m.x).powi(2) + (mic_m.y - sender_m.y).powi(2)).sqrt();
    if rho < 1e-15 * d.max(1.0) {
        return d; // vertical ray: straight
    }
    // Circle centre x_c on the plane: (x_c)^2 + h1^2 = (rho - x_c)^2 + h2^2.
    let xc = (rho * rho + h2 * h2 - h1 * h1) / (2.0 * rho);
    let radius = (xc * xc + h1 * h1).sqrt();
    let a1 = h1.atan2(-xc);
    let a2 = h2.atan2(rho - xc);
    radius * (a1 - a2).abs()
}

/// The thesis's eq. (5.8): TOF along the circular ray that leaves the sender horizontally
/// in a speed gradient `c_grad`, with `c_s` the speed at the sender and `d` the chord
/// length (straight distance) to the microphone:
/// `R = c_s / c_grad`, `phi = 2 arcsin(d / 2R)`, `tof' = ln(tan(pi/4 + phi/2)) / c_grad`.
///
/// Also returns the microphone offset from the sender `(horizontal_m, vertical_m)` at the end
/// of that arc (below the sender for `c_grad > 0`) and the arc length `R phi`, m.
pub fn curved_ray_tof_horizontal(
    sender_speed_m_per_s: f64,
    speed_gradient_per_s: f64,
    chord_m: f64,
) -> HorizontalRay {
    let g = speed_gradient_per_s;
    let radius = sender_speed_m_per_s / g.abs();
    let phi = 2.0 * (chord_m / (2.0 * radius)).asin();
    let tof = (std::f64::consts::FRAC_PI_4 + phi / 2.0).tan().ln() / g.abs();
    HorizontalRay {
        tof_s: tof,
        horizontal_m: radius * phi.sin(),
        vertical_m: -g.signum() * radius * (1.0 - phi.cos()),
        arc_length_m: radius * phi,
    }
}

/// Result of [`curved_ray_tof_horizontal`], thesis eq. (5.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizontalRay {
    /// Travel time along the arc, s.
    pub tof_s: f64,
    /// Horizontal distance from sender to microphone, m.
    pub horizontal_m: f64,
    /// Height of the microphone above the sender (negative: below), m.
    pub vertical_m: f64,
    /// Length of the arc `d'`, m.
    pub arc_length_m: f64,
}

/// The inverse-velocity TOF model, thesis eq. (5.9) in the form (7.6) (noise-free part):
/// `tof = |M - S| [n_r + (1/2) (M + S - 2 S_r)_z n_grad]`. Returns s.
pub fn inverse_velocity_tof(
    model: &InverseSpeedModel,
    sender_m: &Point3<f64>,
    mic_m: &Point3<f64>,
) -> f64 {
    let d = (mic_m - sender_m).norm();
    d * (model.n_r_s_per_m
        + 0.5 * (mic_m.z + sender_m.z - 2.0 * model.reference_m.z) * model.n_grad_s_per_m2)
}

/// Gradient of [`inverse_velocity_tof`] with respect to the sender position, s/m:
/// `e_S [n_r + (1/2)(M + S - 2 S_r)_z n_grad] + (1/2) d n_grad z_hat`, with `e_S = (S - M)/d`.
pub fn inverse_velocity_tof_gradient(
    model: &InverseSpeedModel,
    sender_m: &Point3<f64>,
    mic_m: &Point3<f64>,
) -> nalgebra::Vector3<f64> {
    let diff = sender_m - mic_m;
    let d = diff.norm();
    let n_mean = model.n_r_s_per_m
        + 0.5 * (mic_m.z + sender_m.z - 2.0 * model.reference_m.z) * model.n_grad_s_per_m2;
    let mut g = if d > 0.0 {
        diff * (n_mean / d)
    } else {
        nalgebra::Vector3::zeros()
    };
    g.z += 0.5 * d * model.n_grad_s_per_m2;
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn referring_the_atmosphere_elsewhere_keeps_every_tof() {
        let a = InverseSpeedModel {
            reference_m: Point3::new(0.5, 0.149, 0.0),
            n_r_s_per_m: 1.0 / 342.0,
            n_grad_s_per_m2: 4.4e-6,
        };
        let b = a.at_reference(Point3::new(0.8, 0.5, 0.333));
        // n_r moves along the gradient: 4.4e-6 s/m^2 * 0.333 m.
        assert!((b.n_r_s_per_m - (1.0 / 342.0 + 4.4e-6 * 0.333)).abs() < 1e-18);
        let (s, m) = (Point3::new(0.7, 0.15, -0.1), Point3::new(0.5, 0.149, 1.0));
        let (ta, tb) = (
            inverse_velocity_tof(&a, &s, &m),
            inverse_velocity_tof(&b, &s, &m),
        );
        assert!((ta - tb).abs() < 1e-17, "{ta} {tb}");
    }

    /// Simpson quadrature of `int ds / c` along the straight line: an independent check of
    /// (5.6)/(5.7).
    fn quadrature(atm: &LinearAtmosphere, s: &Point3<f64>, m: &Point3<f64>) -> f64 {
        let n = 2000;
        let d = (m - s).norm();
        let h = 1.0 / n as f64;
        let f = |t: f64| 1.0 / atm.speed_at(&(s + (m - s) * t));
        let mut acc = f(0.0) + f(1.0);
        for k in 1..n {
            acc += if k % 2 == 1 { 4.0 } else { 2.0 } * f(k as f64 * h);
        }
        acc * h / 3.0 * d
    }

    #[test]
    fn straight_ray_matches_quadrature_and_limits() {
        let atm = LinearAtmosphere {
            reference_m: Point3::new(0.0, 0.0, 1.0),
            reference_speed_m_per_s: 343.0,
            speed_gradient_per_s: 0.8,
        };
        let s = Point3::new(0.1, 0.2, 0.3);
        for m in [
            Point3::new(1.5, -0.4, 2.1),
            Point3::new(1.0, 1.0, 0.3),
            Point3::new(0.1, 0.2, 2.3),
        ] {
            let a = straight_ray_tof(&atm, &s, &m);
            let b = quadrature(&atm, &s, &m);
            // Simpson with 2000 panels on a smooth integrand: error far below 1e-15 s.
            assert!((a - b).abs() < 1e-14, "{a} {b}");
        }
        // The inverse-velocity form is exact when 1/c is linear, i.e. for a profile built from
        // it; and for a vertical ray the straight and curved TOF coincide.
        let v = Point3::new(0.1, 0.2, 2.3);
        assert!((straight_ray_tof(&atm, &s, &v) - curved_ray_tof(&atm, &s, &v)).abs() < 1e-15);
    }

    #[test]
    fn hyperbolic_curved_ray_reproduces_eq_5_8() {
        // thesis eq. (5.8) vs the general closed form at the end of the horizontal-start arc.
        let ray = curved_ray_tof_horizontal(331.6, 1.0, 2.0);
        let atm = LinearAtmosphere {
            reference_m: Point3::origin(),
            reference_speed_m_per_s: 331.6,
            speed_gradient_per_s: 1.0,
        };
        let m = Point3::new(ray.horizontal_m, 0.0, ray.vertical_m);
        assert!(((m - Point3::origin()).norm() - 2.0).abs() < 1e-12);
        let t = curved_ray_tof(&atm, &Point3::origin(), &m);
        // Both are closed forms of the same integral: agreement to rounding (1e-16 s).
        assert!((t - ray.tof_s).abs() < 1e-15, "{t} {}", ray.tof_s);
        assert!((curved_ray_length(&atm, &Point3::origin(), &m) - ray.arc_length_m).abs() < 1e-12);
        // A curved ray is the least-time path (Fermat): never slower than the straight one.
        assert!(t <= straight_ray_tof(&atm, &Point3::origin(), &m));
    }

    #[test]
    fn small_gradient_limits_are_continuous() {
        let s = Point3::new(0.0, 0.0, 0.0);
        let m = Point3::new(1.0, 0.5, 0.7);
        let u = LinearAtmosphere::uniform(340.0);
        let d = (m - s).norm();
        assert!((straight_ray_tof(&u, &s, &m) - d / 340.0).abs() < 1e-18);
        assert!((curved_ray_tof(&u, &s, &m) - d / 340.0).abs() < 1e-18);
        let tiny = LinearAtmosphere {
            speed_gradient_per_s: 1e-9,
            ..u
        };
        // A 1e-9 1/s gradient changes the TOF by ~1e-12 relative: tolerance 1e-11 relative.
        assert!((straight_ray_tof(&tiny, &s, &m) / (d / 340.0) - 1.0).abs() < 1e-11);
        assert!((curved_ray_tof(&tiny, &s, &m) / (d / 340.0) - 1.0).abs() < 1e-11);
        // and the series branch joins the closed-form branch continuously (x around 1e-4)
        for g in [0.0339, 0.0340, 0.0341] {
            let a = LinearAtmosphere {
                speed_gradient_per_s: g,
                ..u
            };
            let v = Point3::new(0.0, 0.0, 1.0);
            let exact = (g / 340.0).ln_1p() / g; // ln(c_M / c_S) / g, vertical ray
            assert!((straight_ray_tof(&a, &s, &v) - exact).abs() < 1e-16, "{g}");
        }
    }

    #[test]
    fn inverse_velocity_gradient_matches_finite_differences() {
        let model = InverseSpeedModel {
            reference_m: Point3::new(0.5, 0.1, 0.0),
            n_r_s_per_m: 1.0 / 342.0,
            n_grad_s_per_m2: 4.4e-6,
        };
        let m = Point3::new(1.5, 0.2, 1.0);
        let s = Point3::new(0.4, 0.3, -0.2);
        let g = inverse_velocity_tof_gradient(&model, &s, &m);
        for k in 0..3 {
            let mut sp = s;
            let mut sm = s;
            sp[k] += 1e-6;
            sm[k] -= 1e-6;
            let fd = (inverse_velocity_tof(&model, &sp, &m)
                - inverse_velocity_tof(&model, &sm, &m))
                / 2e-6;
            // central differences on a smooth function: truncation ~1e-14 s/m
            assert!((fd - g[k]).abs() < 1e-10, "{k}: {fd} {}", g[k]);
        }
    }
}
