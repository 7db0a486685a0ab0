//! The kinematic error along TC1 with KP1 (Sec. 8.3.1, Fig. 8.7 curve A) and the TC3
//! singularity distance (Sec. 8.1.1).

use nalgebra::Vector3;
use ultrapose_kinematics::{Configuration, KinematicErrorParams, Puma600};
use ultrapose_sim::{Circle, Trajectory};

use crate::check::{Check, Tolerance};
use crate::error::{ReportError, Result};
use crate::plot::{Panel, Series, render_svg};
use crate::{Figure, Section};

/// Time step of the kinematic-error curve, s.
const STEP_S: f64 = 0.05;
/// Length of the curve: the TC1 presets' 62 s (more than one revolution at 0.02 Hz).
const DURATION_S: f64 = 62.0;

pub(crate) fn section() -> Result<Section> {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let tc1 = Trajectory::Circle(Circle::TC1);
    let n = (DURATION_S / STEP_S).round() as usize;
    let mut t_s = Vec::with_capacity(n + 1);
    let mut errors: Vec<Vector3<f64>> = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = k as f64 * STEP_S;
        let y_d = tc1.sample(t).position;
        let q = nominal.inverse(&y_d, Configuration::LEFT_UP).map_err(|e| {
            ReportError::Computation {
                experiment: "kinematic error along TC1",
                message: format!("nominal inverse at t = {t} s: {e}"),
            }
        })?;
        t_s.push(t);
        errors.push((truth.forward(&q) - y_d) * 1e3);
    }
    let norms: Vec<f64> = errors.iter().map(|e| e.norm()).collect();
    let min_norm = norms.iter().copied().fold(f64::INFINITY, f64::min);
    let max_norm = norms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (ymin, ymax) = errors
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e.y), b.max(e.y))
        });
    let z_mean = errors.iter().map(|e| e.z).sum::<f64>() / errors.len() as f64;
    let (zmin, zmax) = errors
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e.z), b.max(e.z))
        });

    let range_reason =
        "\"varying between 3 mm and 6 mm\", checked as 3-7 mm (docs/reproduction.md, intervals)";
    let mut checks = vec![
        Check::new(
            "tc1-kp1-kinematic-error-norm-min",
            "Sec. 8.3.1, Fig. 8.7",
            "TC1-KP1: smallest |T(q) - T_hat(q)| along the circle",
            "varying between 3 mm and 6 mm",
            Some(3.0),
            min_norm,
            "mm",
            Tolerance::Within {
                low: 3.0,
                high: 7.0,
            },
            range_reason,
        ),
        Check::new(
            "tc1-kp1-kinematic-error-norm-max",
            "Sec. 8.3.1, Fig. 8.7",
            "TC1-KP1: largest |T(q) - T_hat(q)| along the circle",
            "varying between 3 mm and 6 mm",
            Some(6.0),
            max_norm,
            "mm",
            Tolerance::Within {
                low: 3.0,
                high: 7.0,
            },
            range_reason,
        ),
        Check::new(
            "tc1-kp1-kinematic-error-y-amplitude",
            "Sec. 8.3.1, Fig. 8.7 (curve A)",
            "TC1-KP1: half the peak-to-peak of e_y (near-sinusoid at 0.02 Hz)",
            "amplitude of ca. 1.5 mm",
            Some(1.5),
            0.5 * (ymax - ymin),
            "mm",
            Tolerance::Within {
                low: 1.0,
                high: 2.0,
            },
            "\"ca. 1.5 mm\", checked as 1-2 mm (docs/reproduction.md, intervals)",
        ),
        Check::new(
            "tc1-kp1-kinematic-error-z-mean",
            "Sec. 8.2.2 (Fig. 8.3 right), docs/reproduction.md (robot)",
            "TC1-KP1: mean e_z along the circle",
            "\"very small\"",
            None,
            z_mean,
            "mm",
            Tolerance::None,
            "reported: the thesis's \"very small\" is of the control error (docs/reproduction.md, robot)",
        )
        .with_note(&format!(
            "Under the Table 8.2 reading, e_z is a bias of {z_mean:.2} mm varying within \
             [{zmin:.2}, {zmax:.2}] mm; the loop's integrator removes the bias, which is \
             why the thesis's z control error is very small."
        )),
    ];

    // Sec. 8.3.1 on Fig. 8.7 (left: the y-component): "amplitude of ca. 1.5 mm, varying
    // between 3 mm and 6 mm". Read as the range of e_y itself (the other reading, the norm,
    // is checked above).
    for (id, what, thesis, ours) in [
        ("tc1-kp1-kinematic-error-y-min", "smallest", 3.0, ymin),
        ("tc1-kp1-kinematic-error-y-max", "largest", 6.0, ymax),
    ] {
        checks.push(
            Check::new(
                id,
                "Sec. 8.3.1, Fig. 8.7 (left, curve A)",
                &format!("TC1-KP1: {what} e_y along the circle"),
                "varying between 3 mm and 6 mm",
                Some(thesis),
                ours,
                "mm",
                Tolerance::about(),
                "\"ca.\": +-20 %",
            )
            .with_note(
                "The sentence describes the y-component plotted in Fig. 8.7; docs/reproduction.md \
                 reads the 3-6 mm as the norm (checked above). Both readings hold.",
            ),
        );
    }

    // Sec. 8.1.1: TC3 passes the shoulder singularity at ca. 3 mm.
    let tc3 = Trajectory::Circle(Circle::TC3);
    let closest_mm = (0..3600)
        .map(|k| {
            // One revolution after the acceleration phase: phi covers 2 pi.
            let t = 1.0 + 50.0 * k as f64 / 3600.0;
            nominal
                .singularity_distances(&tc3.sample(t).position)
                .shoulder_m
                * 1e3
        })
        .fold(f64::INFINITY, f64::min);
    checks.push(Check::new(
        "tc3-singularity-distance",
        "Sec. 8.1.1",
        "TC3: closest approach to the shoulder-singular cylinder",
        "at ca. 3 mm distance",
        Some(3.0),
        closest_mm,
        "mm",
        Tolerance::about(),
        "\"ca.\": +-20 %",
    ));

    let series = |label: &str, f: &dyn Fn(&Vector3<f64>) -> f64| {
        Series::new(
            label,
            t_s.iter().zip(&errors).map(|(&t, e)| (t, f(e))).collect(),
        )
    };
    let panel = Panel::new(
        "Kinematic error T(q) - T_hat(q) along TC1 with KP1",
        "time (s)",
        "kinematic error (mm)",
        vec![
            series("e_x", &|e| e.x),
            series("e_y (Fig. 8.7 curve A)", &|e| e.y),
            series("e_z", &|e| e.z),
            series("|e|", &|e| e.norm()),
        ],
    );
    let figure = Figure {
        number: "8.7 (A)".into(),
        file_name: "fig8_7_kinematic_error.svg".into(),
        title: "Kinematic error along TC1-KP1".into(),
        caption: "The open-loop kinematic error of KP1 (Table 8.2) along TC1, joints from the \
                  nominal inverse of y_d (left arm, elbow up). The EKF estimate (curve B) \
                  comes with the open-loop experiment."
            .into(),
        svg: render_svg("fig8_7_kinematic_error.svg", &[panel], 900, 380)?,
    };
    Ok(Section {
        title: "Kinematics (Sec. 8.1, 8.3.1)".into(),
        checks,
        figures: vec![figure],
        tables: Vec::new(),
        missing: Vec::new(),
    })
}
