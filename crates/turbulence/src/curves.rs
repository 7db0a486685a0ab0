//! The curves of thesis Ch. 6 as data series (for plots and reports): STD versus distance
//! (Figs. 6.7, 6.8), correlation versus distance ratio (Figs. 6.9, 6.10) with the fully
//! correlated and uncorrelated limits, and correlation versus range angle (Figs. 6.12, 6.13).
//! All model values come from the quadrature of (6.10).

use nalgebra::{Point3, Vector3};

use crate::error::TurbulenceError;
use crate::space::{Ray, SpaceKernel, correlation, p_ii};

/// (x, y) points of a curve.
pub type Points = Vec<(f64, f64)>;

/// One named data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Thesis figure it belongs to, e.g. `"6.7"`.
    pub figure: &'static str,
    /// Legend label, e.g. `"gaussian D2 = 0.38 m"`.
    pub label: String,
    /// Name and unit of x, e.g. `"distance_m"`.
    pub x_name: &'static str,
    /// Name and unit of y, e.g. `"std_ratio"`.
    pub y_name: &'static str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

fn ray_along_x(d: f64) -> Ray {
    Ray::new(Point3::origin(), Point3::new(d, 0.0, 0.0))
}

/// σ(d)/σ(d_ref) under `kernel` for ray lengths `distances_m` (Figs. 6.7, 6.8 normalize at
/// d_ref = 30 cm).
pub fn std_vs_distance(
    kernel: &SpaceKernel,
    distances_m: &[f64],
    reference_m: f64,
) -> Vec<(f64, f64)> {
    let r = ray_along_x(reference_m);
    let s_ref = p_ii(kernel, &r, &r).sqrt();
    distances_m
        .iter()
        .map(|&d| {
            let r = ray_along_x(d);
            (d, p_ii(kernel, &r, &r).sqrt() / s_ref)
        })
        .collect()
}

/// The limits of Sec. 6.2.2 normalized at `reference_m`: fully correlated σ ∝ d (6.11) and
/// uncorrelated σ ∝ sqrt(d) (6.12). Returns (correlated, uncorrelated).
pub fn std_limits(distances_m: &[f64], reference_m: f64) -> (Points, Points) {
    (
        distances_m.iter().map(|&d| (d, d / reference_m)).collect(),
        distances_m
            .iter()
            .map(|&d| (d, (d / reference_m).sqrt()))
            .collect(),
    )
}

/// Correlation between two collinear rays sharing the sender, of lengths d_i and γ d_i
/// (Figs. 6.9, 6.10), for each γ in `gammas`.
pub fn correlation_vs_ratio(kernel: &SpaceKernel, d_i_m: f64, gammas: &[f64]) -> Vec<(f64, f64)> {
    let a = ray_along_x(d_i_m);
    gammas
        .iter()
        .map(|&g| (g, correlation(kernel, &a, &ray_along_x(g * d_i_m))))
        .collect()
}

/// Correlation between two rays of length `range_m` from one sender at angle φ apart
/// (Figs. 6.11-6.13), for each angle (rad) in `angles_rad`.
pub fn correlation_vs_angle(
    kernel: &SpaceKernel,
    range_m: f64,
    angles_rad: &[f64],
) -> Vec<(f64, f64)> {
    let a = ray_along_x(range_m);
    angles_rad
        .iter()
        .map(|&phi| {
            let b = Ray::new(
                Point3::origin(),
                Point3::origin() + Vector3::new(phi.cos(), phi.sin(), 0.0) * range_m,
            );
            (phi, correlation(kernel, &a, &b))
        })
        .collect()
}

/// Angles (rad) of the transversal experiment of Fig. 6.11: microphones on a circle of radius
/// `range_m` with neighbours `spacing_m` apart; returns the angles of 1, 2, 3 neighbour steps.
pub fn transversal_experiment_angles(range_m: f64, spacing_m: f64) -> [f64; 3] {
    let step = 2.0 * (0.5 * spacing_m / range_m).asin();
    [step, 2.0 * step, 3.0 * step]
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

/// All series of Figs. 6.7-6.10, 6.12 and 6.13 with the thesis's fitted correlation
/// distances: large room D2 = 38 cm (gaussian, drawn) and D1 = 24 cm (exponential, "fits
/// equally well"), small room D1 = D2 = 90 cm (Sec. 6.2.2); ranges 20-200 cm normalized at
/// 30 cm; senders at d_i = 30 and 65 cm; transversal ranges 1.0 and 1.4 m with 30 cm spacing.
pub fn thesis_figures() -> Result<Vec<Series>, TurbulenceError> {
    let rooms: [(&str, &str, Vec<SpaceKernel>); 2] = [
        (
            "6.7",
            "6.9",
            vec![
                SpaceKernel::gaussian(0.38)?,
                SpaceKernel::exponential(0.24)?,
            ],
        ),
        (
            "6.8",
            "6.10",
            vec![SpaceKernel::gaussian(0.9)?, SpaceKernel::exponential(0.9)?],
        ),
    ];
    let transversal = [("6.12", rooms[0].2.clone()), ("6.13", rooms[1].2.clone())];
    let label = |k: &SpaceKernel| {
        let name = match k.shape() {
            crate::space::KernelShape::Exponential => "exponential D1",
            _ => "gaussian D2",
        };
        format!("{name} = {} m", k.correlation_distance_m())
    };
    let mut out = Vec::new();
    let d = linspace(0.2, 2.0, 46);
    let gammas = linspace(1.0, 6.0, 51);
    for (fig_std, fig_corr, kernels) in &rooms {
        for k in kernels {
            out.push(Series {
                figure: fig_std,
                label: label(k),
                x_name: "distance_m",
                y_name: "std_ratio",
                points: std_vs_distance(k, &d, 0.3),
            });
        }
        let (c, u) = std_limits(&d, 0.3);
        out.push(Series {
            figure: fig_std,
            label: "fully correlated (6.11)".into(),
            x_name: "distance_m",
            y_name: "std_ratio",
            points: c,
        });
        out.push(Series {
            figure: fig_std,
            label: "uncorrelated (6.12)".into(),
            x_name: "distance_m",
            y_name: "std_ratio",
            points: u,
        });
        for k in kernels {
            for di in [0.3, 0.65] {
                out.push(Series {
                    figure: fig_corr,
                    label: format!("{}, d_i = {di} m", label(k)),
                    x_name: "distance_ratio",
                    y_name: "correlation",
                    points: correlation_vs_ratio(k, di, &gammas),
                });
            }
        }
        out.push(Series {
            figure: fig_corr,
            label: "fully correlated".into(),
            x_name: "distance_ratio",
            y_name: "correlation",
            points: gammas.iter().map(|&g| (g, 1.0)).collect(),
        });
        out.push(Series {
            figure: fig_corr,
            label: "uncorrelated sqrt(1/gamma)".into(),
            x_name: "distance_ratio",
            y_name: "correlation",
            points: gammas.iter().map(|&g| (g, (1.0 / g).sqrt())).collect(),
        });
    }
    for (fig, kernels) in &transversal {
        for k in kernels {
            for range in [1.0, 1.4] {
                let max = transversal_experiment_angles(range, 0.3)[2] * 1.1;
                let angles = linspace(0.0, max, 41);
                let pts = correlation_vs_angle(k, range, &angles)
                    .into_iter()
                    .map(|(a, c)| (a.to_degrees(), c))
                    .collect();
                out.push(Series {
                    figure: fig,
                    label: format!("{}, range {range} m", label(k)),
                    x_name: "angle_deg",
                    y_name: "correlation",
                    points: pts,
                });
            }
        }
    }
    Ok(out)
}
