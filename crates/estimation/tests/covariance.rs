//! Covariance analysis of thesis Sec. 8.3.2 and the fusion margins of Sec. 8.3.3 (Fig. 8.12).

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use ultrapose_estimation::covariance::{
    CovarianceAnalysisConfig, FUSION_MARGIN_STD_M, FixKind, fusion_curve, optimal, suboptimal,
};

fn std_mm(traj: &str, qa_scale: f64, noise_mm: f64) -> f64 {
    let mut c = CovarianceAnalysisConfig::for_trajectory(traj).unwrap();
    c.qa_scale = qa_scale;
    c.noise_std_m = noise_mm * 1e-3;
    suboptimal(&c).unwrap().std_m * 1e3
}

/// Tolerance 20 % (issue 7): the thesis's model details (white parts, filter noise level,
/// which STD) are not all stated.
fn within_20_percent(got: f64, want: f64) -> bool {
    (got / want - 1.0).abs() <= 0.2
}

#[test]
fn suboptimal_filter_matches_the_thesis() {
    let cases = [
        // (what, trajectory, qa scale, noise mm, thesis mm) -- thesis Sec. 8.3.2
        ("TC1", "tc1", 1.0, 0.1, 0.11),
        ("TC2", "tc2", 1.0, 0.1, 0.095),
        ("TC4", "tc4", 1.0, 0.1, 0.11),
        ("TC1 q_a 10x larger", "tc1", 10.0, 0.1, 0.10),
        ("TC1 noise 0.2 mm", "tc1", 1.0, 0.2, 0.23),
    ];
    for (what, tr, qs, nm, want) in cases {
        let got = std_mm(tr, qs, nm);
        println!("{what}: ours {got:.4} mm, thesis {want} mm");
        assert!(within_20_percent(got, want), "{what}: {got} vs {want}");
    }
    // Approximately proportional to the noise (Sec. 8.3.2): 0.2 mm noise gives 2x +- 10 %.
    let r = std_mm("tc1", 1.0, 0.2) / std_mm("tc1", 1.0, 0.1);
    assert!((r - 2.0).abs() < 0.2, "ratio {r}");
}

#[test]
fn model_sensitive_cases_side_by_side() {
    // thesis Sec. 8.3.2: "told that the kinematic error acceleration is just a tenth of the
    // true acceleration" -> 0.29 mm. A tenth of the acceleration is q_a / 100 if q_a is an
    // acceleration variance, q_a / 10 if read literally as the factor. Both are printed; both
    // must be worse than the nominal filter (the filter is too narrow), and a 100x smaller
    // q_a must be worse than a 10x smaller one.
    let nominal = std_mm("tc1", 1.0, 0.1);
    let tenth = std_mm("tc1", 0.1, 0.1);
    let hundredth = std_mm("tc1", 0.01, 0.1);
    println!("TC1 q_a x0.1: {tenth:.4} mm, q_a x0.01: {hundredth:.4} mm, thesis 0.29 mm");
    assert!(tenth > nominal && hundredth > tenth);
    // Opening the filter wider does not hurt (Sec. 8.3.2: "even improves slightly").
    assert!(std_mm("tc1", 10.0, 0.1) <= nominal);
    // Full-state optimal filter: thesis TC1 0.067 mm, TC2 0.022 mm (model sensitive). It must
    // not be worse than the suboptimal filter on the same model.
    for (tr, thesis) in [("tc1", 0.067), ("tc2", 0.022), ("tc4", f64::NAN)] {
        let c = CovarianceAnalysisConfig::for_trajectory(tr).unwrap();
        let o = optimal(&c).unwrap().std_m * 1e3;
        let s = suboptimal(&c).unwrap().std_m * 1e3;
        println!("{tr}: optimal {o:.4} mm, suboptimal {s:.4} mm, thesis optimal {thesis} mm");
        assert!(o <= s * (1.0 + 1e-9), "{tr}: optimal {o} > suboptimal {s}");
    }
}

#[test]
fn fusion_margins_of_figure_8_12() {
    // thesis Sec. 8.3.3: TC1 0.5 s (position) and 2 s (position and velocity), TC2 2.5 s and
    // 10 s; "approximately inversely proportional to the angular velocity". Read from a
    // figure: we accept a factor of 2.5 on each and require TC2/TC1 between 2.5 and 10
    // ("about 5x").
    let mut margins = std::collections::HashMap::new();
    for (tr, kind, thesis) in [
        ("tc1", FixKind::Position, 0.5),
        ("tc1", FixKind::PositionAndVelocity, 2.0),
        ("tc2", FixKind::Position, 2.5),
        ("tc2", FixKind::PositionAndVelocity, 10.0),
    ] {
        let c = CovarianceAnalysisConfig::for_trajectory(tr).unwrap();
        let f = fusion_curve(&c, kind, FUSION_MARGIN_STD_M, 100.0).unwrap();
        let m = f.margin_s.expect("the margin is reached");
        println!("{tr} {kind:?}: margin {m:.2} s, thesis about {thesis} s");
        assert!(m > thesis / 2.5 && m < thesis * 2.5, "{tr} {kind:?}: {m}");
        // Starts at zero, converges to the steady state.
        assert_eq!(f.std_m[0], 0.0);
        let steady = suboptimal(&c).unwrap().std_m;
        let last = *f.std_m.last().unwrap();
        assert!(
            (last / steady - 1.0).abs() < 0.01,
            "{tr}: {last} vs {steady}"
        );
        margins.insert((tr, kind), m);
    }
    for kind in [FixKind::Position, FixKind::PositionAndVelocity] {
        let r = margins[&("tc2", kind)] / margins[&("tc1", kind)];
        println!("{kind:?}: TC2/TC1 = {r:.2}");
        assert!((2.5..=10.0).contains(&r));
        // Knowing the velocity too keeps the error small longer.
    }
    for tr in ["tc1", "tc2"] {
        assert!(margins[&(tr, FixKind::PositionAndVelocity)] > margins[&(tr, FixKind::Position)]);
    }
}

/// Independent cross-check of the Lyapunov analysis: a Monte Carlo simulation of the same
/// linear model (one axis: white-noise-driven resonant acceleration, double integration,
/// 3rd-order noise from its own Van Loan discretization here, white noise) through the
/// suboptimal filter with its steady-state gain. 40 runs x 300 s after a 100 s burn-in: the
/// sample STD of the posterior position error must agree with the analysis within 10 %
/// (the noise is correlated over ~10 s: about 1200 independent samples, relative SE of the
/// STD about 2 %, plus the run-to-run spread of a 30 s-correlated process).
#[test]
fn lyapunov_analysis_agrees_with_monte_carlo() {
    let c = CovarianceAnalysisConfig::for_trajectory("tc1").unwrap();
    let an = suboptimal(&c).unwrap();
    let k = (an.gain[0], an.gain[1]);
    let ts = c.sample_period_s;
    let w = std::f64::consts::TAU * c.trajectory_frequency_hz;
    let zeta = c.damping_ratio();
    let a_rms = c.rms_acceleration_m_per_s2();
    let q_u = a_rms * a_rms / (w / (4.0 * zeta));
    let tm = c.time_model.with_std(c.noise_std_m).unwrap();
    let p = tm.order();
    let n = 4 + p;
    let mut a = DMatrix::zeros(n, n);
    let mut qc = DMatrix::zeros(n, n);
    a[(0, 1)] = 1.0;
    a[(1, 2)] = w * w;
    a[(2, 3)] = 1.0;
    a[(3, 2)] = -w * w;
    a[(3, 3)] = -2.0 * zeta * w;
    qc[(3, 3)] = q_u;
    a.view_mut((4, 4), (p, p)).copy_from(tm.a());
    qc.view_mut((4, 4), (p, p))
        .copy_from(&(tm.b() * tm.b().transpose()));
    let dn = ultrapose_lti::van_loan(&a, &qc, ts).unwrap();
    let l = dn
        .qd
        .clone()
        .cholesky()
        .map(|ch| ch.l())
        .unwrap_or_else(|| {
            let e = dn.qd.clone().symmetric_eigen();
            let mut v = e.eigenvectors.clone();
            for (j, lam) in e.eigenvalues.iter().enumerate() {
                v.column_mut(j).scale_mut(lam.max(0.0).sqrt());
            }
            v
        });
    let cn: Vec<f64> = tm.c().iter().copied().collect();
    let mut rng = ChaCha20Rng::seed_from_u64(42);
    let (burn, len) = ((100.0 / ts) as usize, (300.0 / ts) as usize);
    let mut sum2 = 0.0;
    let mut count = 0usize;
    for _run in 0..40 {
        let mut x = nalgebra::DVector::<f64>::zeros(n);
        // Stationary start of the stable parts is approximated by the burn-in.
        let (mut xe, mut xv) = (0.0, 0.0);
        for step in 0..burn + len {
            let z: nalgebra::DVector<f64> =
                nalgebra::DVector::from_fn(n, |_, _| StandardNormal.sample(&mut rng));
            x = &dn.ad * &x + &l * z;
            let noise: f64 = (0..p).map(|j| cn[j] * x[4 + j]).sum::<f64>()
                + c.white_std_m
                    * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng);
            // Filter: predict, update.
            xe += ts * xv;
            let nu = x[0] + noise - xe;
            xe += k.0 * nu;
            xv += k.1 * nu;
            if step >= burn {
                let e = xe - x[0];
                sum2 += e * e;
                count += 1;
            }
        }
    }
    let mc = (sum2 / count as f64).sqrt();
    println!(
        "TC1: Lyapunov {:.4} mm, Monte Carlo {:.4} mm",
        an.std_m * 1e3,
        mc * 1e3
    );
    assert!((mc / an.std_m - 1.0).abs() < 0.1);
}

#[test]
fn bad_input_is_an_error() {
    assert!(CovarianceAnalysisConfig::for_trajectory("tc9").is_err());
    let mut c = CovarianceAnalysisConfig::for_trajectory("tc1").unwrap();
    c.qa_scale = -1.0;
    assert!(suboptimal(&c).is_err());
    c.qa_scale = f64::NAN;
    assert!(suboptimal(&c).is_err());
    let c = CovarianceAnalysisConfig::for_trajectory("tc1").unwrap();
    assert!(fusion_curve(&c, FixKind::Position, 0.0, 10.0).is_err());
}
