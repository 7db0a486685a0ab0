//! The Ch. 6 curves: limits, ordering and agreement with the closed forms.

use ultrapose_turbulence::curves::*;
use ultrapose_turbulence::space::*;

#[test]
fn std_curves_lie_between_the_limits_and_match_eq_6_13() {
    let d: Vec<f64> = (1..=20).map(|i| 0.1 * i as f64).collect();
    let (corr, unc) = std_limits(&d, 0.3);
    for k in [
        SpaceKernel::exponential(0.24).unwrap(),
        SpaceKernel::gaussian(0.38).unwrap(),
        SpaceKernel::exponential(0.9).unwrap(),
    ] {
        let s = std_vs_distance(&k, &d, 0.3);
        for i in 0..d.len() {
            let (lo, hi) = if d[i] >= 0.3 {
                (unc[i].1, corr[i].1)
            } else {
                (corr[i].1, unc[i].1)
            };
            assert!(
                s[i].1 >= lo - 1e-9 && s[i].1 <= hi + 1e-9,
                "{k:?} d={}",
                d[i]
            );
        }
    }
    // thesis eq. (6.13) for the exponential kernel: σ(d)/σ(0.3) from the closed form.
    let k = SpaceKernel::exponential(0.24).unwrap();
    for (x, y) in std_vs_distance(&k, &d, 0.3) {
        let c =
            (variance_exponential_closed(x, 0.24) / variance_exponential_closed(0.3, 0.24)).sqrt();
        assert!((y - c).abs() < 1e-9);
    }
}

#[test]
fn correlation_curves_match_corrected_eq_6_14_and_limits() {
    let gammas: Vec<f64> = (0..=25).map(|i| 1.0 + 0.2 * i as f64).collect();
    for (d1, di) in [(0.24, 0.3), (0.24, 0.65), (0.9, 0.3)] {
        let k = SpaceKernel::exponential(d1).unwrap();
        for (g, c) in correlation_vs_ratio(&k, di, &gammas) {
            // thesis eq. (6.14) with the REPRODUCTION.md sign correction; 1e-9 covers the quadrature.
            assert!((c - correlation_collinear_closed(di, g, d1)).abs() < 1e-9);
            assert!(c <= 1.0 + 1e-12 && c >= (1.0 / g).sqrt() - 1e-12);
        }
    }
    // Sec. 6.2.2: "smaller ranges lead to higher correlations" and the small room (D = 90 cm)
    // is more correlated than the large room.
    let k = SpaceKernel::gaussian(0.38).unwrap();
    let a = correlation_vs_ratio(&k, 0.3, &[2.0])[0].1;
    let b = correlation_vs_ratio(&k, 0.65, &[2.0])[0].1;
    let small = correlation_vs_ratio(&SpaceKernel::gaussian(0.9).unwrap(), 0.65, &[2.0])[0].1;
    assert!(a > b && small > b);
    eprintln!("gaussian 0.38: C(gamma=2) d_i=0.3: {a:.3}, d_i=0.65: {b:.3}; small room {small:.3}");
}

#[test]
fn transversal_correlation_decreases_with_angle_and_thesis_figures_build() {
    let angles = transversal_experiment_angles(1.0, 0.3);
    // 30 cm chord on a 1 m circle: 2 asin(0.15) = 17.25 deg per step (Fig. 6.11 layout).
    assert!((angles[0].to_degrees() - 17.25).abs() < 0.01);
    let k = SpaceKernel::gaussian(0.38).unwrap();
    let c = correlation_vs_angle(&k, 1.0, &angles);
    assert!(c[0].1 > c[1].1 && c[1].1 > c[2].1);
    // Sec. 6.2.2: the longitudinal correlation is higher than the transversal one.
    let long = correlation_vs_ratio(&k, 1.0, &[1.3])[0].1;
    let trans = correlation_vs_angle(&k, 1.0, &[0.3])[0].1;
    assert!(long > trans);
    let figs = thesis_figures().unwrap();
    for f in ["6.7", "6.8", "6.9", "6.10", "6.12", "6.13"] {
        assert!(
            figs.iter().any(|s| s.figure == f && !s.points.is_empty()),
            "{f}"
        );
    }
}
