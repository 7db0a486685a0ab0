//! Compensation with reference senders (thesis Sec. 7.2.4).

use nalgebra::{Point3, Vector3};
use ultrapose_turbulence::compensation::compensation;
use ultrapose_turbulence::space::{Ray, SpaceKernel, correlation, p_ii};

#[test]
fn one_reference_gain_and_residual() {
    let k = SpaceKernel::exponential(0.24).unwrap();
    let mic = Point3::new(1.0, 0.0, 0.0);
    let s = Point3::new(0.0, 0.1, 0.0);
    let r = Point3::new(0.0, -0.05, 0.0);
    let c = compensation(&k, &s, &[r], &mic).unwrap();
    let (rs, rr) = (Ray::new(s, mic), Ray::new(r, mic));
    // K = E{η v} / E{v v}; C_r is the correlation coefficient; residual sqrt(1 - C_r^2).
    assert!((c.gain[0] - p_ii(&k, &rs, &rr) / p_ii(&k, &rr, &rr)).abs() < 1e-12);
    assert!((c.correlation - correlation(&k, &rs, &rr)).abs() < 1e-12);
    assert!((c.residual_std_ratio - (1.0 - c.correlation.powi(2)).sqrt()).abs() < 1e-12);
    // A reference at the sender removes the noise entirely.
    let at = compensation(&k, &s, &[s], &mic).unwrap();
    assert!(at.residual_std_ratio < 1e-6 && (at.gain[0] - 1.0).abs() < 1e-9);
    // A duplicated reference adds nothing (pseudo-inverse), gains split evenly.
    let dup = compensation(&k, &s, &[r, r], &mic).unwrap();
    assert!((dup.residual_std_ratio - c.residual_std_ratio).abs() < 1e-9);
    assert!((dup.gain[0] - dup.gain[1]).abs() < 1e-9);
    // More references never hurt.
    let two = compensation(&k, &s, &[r, Point3::new(0.0, 0.3, 0.1)], &mic).unwrap();
    assert!(two.residual_std_ratio <= c.residual_std_ratio + 1e-12);
    // No reference: no reduction.
    assert_eq!(
        compensation(&k, &s, &[], &mic).unwrap().residual_std_ratio,
        1.0
    );
}

#[test]
fn thesis_numbers_of_sec_7_2_4() {
    // thesis Sec. 7.2.4: C_r = 0.9 reduces the maximal estimation error by 56 %:
    // 1 - sqrt(1 - 0.9^2) = 0.564 (tolerance 0.005: the thesis prints two digits).
    let red = 1.0 - (1.0 - 0.9f64.powi(2)).sqrt();
    assert!((red - 0.56).abs() < 0.005);
    // "this is about the same correlation that the measurement noise was found to have if
    // y_r and y_c are separated by the spatial correlation distance b" (b = 24 cm, large
    // room), and a path 20 cm from the reference reduces +-0.5 mm to "ca. +-0.2 mm". Both
    // 1 m from the microphone, separated transversally. The large-room kernel the thesis
    // plots is the gaussian D2 = 38 cm (Figs. 6.7, 6.9); with it:
    let mic = Point3::new(1.0, 0.0, 0.0);
    let pair = |k: &SpaceKernel, sep: f64| {
        let dir = Vector3::new(0.0, 1.0, 0.0);
        compensation(
            k,
            &(Point3::origin() + dir * (sep / 2.0)),
            &[Point3::origin() - dir * (sep / 2.0)],
            &mic,
        )
        .unwrap()
    };
    let g = SpaceKernel::gaussian(0.38).unwrap();
    let c24 = pair(&g, 0.24);
    let c20 = pair(&g, 0.20);
    eprintln!(
        "gaussian D2 = 38 cm: C(24 cm) = {:.3}, 0.5 mm -> {:.3} mm at 20 cm",
        c24.correlation,
        0.5 * c20.residual_std_ratio
    );
    // Tolerances: "about 0.9" -> 0.87..0.93; "ca. 0.2 mm" -> 0.17..0.23 mm.
    assert!(
        (0.87..=0.93).contains(&c24.correlation),
        "{}",
        c24.correlation
    );
    assert!((0.17..=0.23).contains(&(0.5 * c20.residual_std_ratio)));
    // The exponential D1 = 24 cm, which fits the longitudinal data equally well (Sec. 6.2.2),
    // decorrelates faster across rays: C(24 cm) = 0.81 (reported, not a thesis number).
    let e = pair(&SpaceKernel::exponential(0.24).unwrap(), 0.24);
    eprintln!("exponential D1 = 24 cm: C(24 cm) = {:.3}", e.correlation);
    assert!(e.correlation < c24.correlation);
}

#[test]
fn gains_match_the_svd_pseudo_inverse() {
    // Independent check of the allocation-free Jacobi solve: K^T = pinv(E{vv^T}) E{v η}
    // by nalgebra's SVD, for 1-4 references scattered around the sender (one duplicated).
    use nalgebra::{DMatrix, DVector};
    use ultrapose_turbulence::compensation::CompensationWorkspace;
    let k = SpaceKernel::exponential(0.6).unwrap();
    let mic = Point3::new(1.0, 0.2, 0.3);
    let s = Point3::new(0.1, 0.0, 0.0);
    let all = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(0.0, 0.25, -0.1),
        Point3::new(0.3, -0.2, 0.1),
        Point3::new(0.0, 0.25, -0.1),
    ];
    for n in 1..=all.len() {
        let refs = &all[..n];
        let mut ws = CompensationWorkspace::new(n);
        let explained = ws.compute(&k, &s, refs, &mic).unwrap();
        let main = Ray::new(s, mic);
        let rays: Vec<Ray> = refs.iter().map(|r| Ray::new(*r, mic)).collect();
        let vv = DMatrix::from_fn(n, n, |i, j| p_ii(&k, &rays[i], &rays[j]));
        let cross = DVector::from_fn(n, |i, _| p_ii(&k, &main, &rays[i]));
        let svd_gain = vv.svd(true, true).pseudo_inverse(1e-13).unwrap() * &cross;
        for j in 0..n {
            assert!(
                (ws.gain()[j] - svd_gain[j]).abs() < 1e-8,
                "{n} refs, gain {j}: {} vs {}",
                ws.gain()[j],
                svd_gain[j]
            );
        }
        let var = p_ii(&k, &main, &main);
        assert!((explained - svd_gain.dot(&cross) / var).abs() < 1e-9);
    }
}
