//! Time model: Gauss-Markov processes, the thesis's 3rd-order fit and its 2nd-order
//! approximation, autocovariance (6.8) and spectra.

use nalgebra::Complex;
use ultrapose_turbulence::TurbulenceError;
use ultrapose_turbulence::identify::fit_spectrum;
use ultrapose_turbulence::time::*;

fn integrate_psd(f: impl Fn(f64) -> f64, fmax: f64) -> f64 {
    // Two-sided: 2 ∫_0^fmax on a log grid plus the first interval (trapezoid, fine grid).
    let n = 200_000;
    let mut sum = 0.0;
    let h = fmax / n as f64;
    for i in 0..n {
        let (a, b) = (i as f64 * h, (i + 1) as f64 * h);
        sum += 0.5 * (f(a) + f(b)) * h;
    }
    2.0 * sum
}

#[test]
fn thesis_third_order_is_normalized_and_consistent() {
    let m = GaussMarkov::thesis_third_order(0.29e-6).unwrap();
    assert_eq!(m.order(), 3);
    // Stationary variance = std^2 (relative 1e-12: Lyapunov solve and rounding).
    assert!((m.autocovariance(0.0) / 0.29e-6f64.powi(2) - 1.0).abs() < 1e-12);
    // Parseval: the two-sided PSD integrates to the variance. The PSD decays as f^-2 above
    // 1.5 Hz, so the tail beyond 200 Hz is ~ 1e-4 of the total: tolerance 5e-4.
    let unit = m.with_std(1.0).unwrap();
    let total = integrate_psd(|f| unit.psd_two_sided(f), 200.0);
    assert!((total - 1.0).abs() < 5e-4, "{total}");
}

#[test]
fn hz_reading_matches_the_stated_bandwidth() {
    // thesis Sec. 6.2.1: "The bandwidth of the noise in Fig. 6.4 is ca 0.03-0.05 Hz".
    let m = GaussMarkov::thesis_third_order(1.0).unwrap();
    let f3 = m.half_power_frequency_hz();
    eprintln!(
        "3rd-order half-power frequency {f3:.4} Hz, dominant time constant {:.3} s, integral time scale {:.3} s",
        m.dominant_time_constant_s(),
        m.integral_time_scale_s()
    );
    assert!((0.03..=0.05).contains(&f3), "{f3}");
    // Reading the numbers as rad/s instead (poles/zeros / 2π in Hz) misses the stated band.
    let s = 1.0 / (2.0 * std::f64::consts::PI);
    let c = |(re, im): (f64, f64)| Complex::new(re * s, im * s);
    let alt =
        GaussMarkov::from_poles_zeros_hz(&THESIS_POLES_HZ.map(c), &THESIS_ZEROS_HZ.map(c), 1.0)
            .unwrap();
    assert!(alt.half_power_frequency_hz() < 0.01);
    // Envelope time constant of the -0.03 Hz pair: 1/(2π 0.03) s (exact by definition); the
    // pair also carries most of the variance.
    assert!(
        (m.dominant_time_constant_s() - 1.0 / (2.0 * std::f64::consts::PI * 0.03)).abs() < 1e-12
    );
    let shares = m.modal_variance_shares();
    eprintln!("modal variance shares: {shares:?}");
    assert!((shares.iter().map(|s| s.1).sum::<f64>() - 1.0).abs() < 1e-12);
    assert!((m.principal_time_constant_s() - m.dominant_time_constant_s()).abs() < 1e-9);
}

#[test]
fn discretization_is_exact_for_the_sampled_process() {
    let m = GaussMarkov::thesis_third_order(1.0).unwrap();
    for &t in &[0.02, 0.2, 0.5, 2.0] {
        let d = m.discretize(t).unwrap();
        // (6.8): C Ad^k P C^T equals the continuous autocovariance at kT.
        for k in [0i64, 1, 5, 50] {
            let a = d.autocovariance(k);
            let b = m.autocovariance(k as f64 * t);
            assert!((a - b).abs() < 1e-11, "T={t} k={k}: {a} vs {b}");
        }
        // Stationarity: P = Ad P Ad^T + Qd (Van Loan), relative residual 1e-10.
        let p = d.stationary_covariance();
        let r = p - d.ad() * p * d.ad().transpose() - d.qd();
        assert!(r.amax() < 1e-10 * p.amax(), "{}", r.amax());
        // The sampled spectrum integrates to the variance over one Nyquist band.
        let ny = 0.5 / t;
        let n = 20_000;
        let h = 2.0 * ny / n as f64;
        let total: f64 = (0..n)
            .map(|i| d.psd_two_sided(-ny + (i as f64 + 0.5) * h) * h)
            .sum();
        assert!((total - 1.0).abs() < 1e-6, "T={t}: {total}");
    }
}

#[test]
fn spectrum_fit_recovers_an_exact_model_and_gives_the_2nd_order_preset() {
    let m = GaussMarkov::thesis_third_order(1.0).unwrap();
    let freqs: Vec<f64> = (0..120)
        .map(|i| 1e-3 * 2000f64.powf(i as f64 / 119.0))
        .collect();
    let psd: Vec<f64> = freqs.iter().map(|&f| m.psd_two_sided(f)).collect();
    let fit = fit_spectrum(&freqs, &psd, 3, 2, None).unwrap();
    eprintln!(
        "3rd-order self-fit: rms {:.2e} dB, poles {:?}, zeros {:?}",
        fit.rms_error_db,
        fit.model.poles_hz(),
        fit.model.zeros_hz()
    );
    assert!(fit.rms_error_db < 0.05, "{}", fit.rms_error_db);
    assert!(
        (fit.model.dominant_time_constant_s() / m.dominant_time_constant_s() - 1.0).abs() < 0.02
    );
    assert!((fit.model.std() - 1.0).abs() < 0.01);
    let two = GaussMarkov::thesis_second_order(1.0).unwrap();
    let rms2: f64 = (freqs
        .iter()
        .map(|&f| (10.0 * (two.psd_two_sided(f) / m.psd_two_sided(f)).log10()).powi(2))
        .sum::<f64>()
        / freqs.len() as f64)
        .sqrt();
    eprintln!(
        "2nd-order preset: poles {:?} Hz, zeros {:?} Hz, rms {rms2:.2} dB vs 3rd order",
        two.poles_hz(),
        two.zeros_hz()
    );
    // thesis Sec. 6.2.1: the 2nd-order fit "is not as good as the 3rd order fit" but usable.
    assert!(rms2 > 0.05 && rms2 < 3.0, "{rms2}");
    assert_eq!(two.order(), 2);
}

/// The 2nd-order preset's constants are the output of the fit their doc comment names. The
/// fit is Nelder-Mead, whose vertices depend on the objective's values only through
/// comparisons: perturbing the data by up to 1e-6 relative left its output bit-identical
/// (measured), and once comparisons flip (data perturbed by 1e-5 to 1e-4) the roots moved by
/// 6e-7 to 1.6e-6 relative, the size of the final simplex. 1e-5 relative therefore admits a
/// platform whose `powf`/`ln`/`exp` round differently and still fails a wrong constant.
#[test]
fn thesis_second_order_constants_are_the_fit() {
    let third = GaussMarkov::thesis_third_order(1.0).unwrap();
    let freqs: Vec<f64> = (0..200)
        .map(|i| 1e-3 * 2000f64.powf(i as f64 / 199.0))
        .collect();
    let psd: Vec<f64> = freqs.iter().map(|&f| third.psd_two_sided(f)).collect();
    let fit = fit_spectrum(&freqs, &psd, 2, 1, None).unwrap();
    let c = |(re, im): (f64, f64)| Complex::new(re, im);
    let close = |a: &[Complex<f64>], b: &[Complex<f64>]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).norm() <= 1e-5 * y.norm())
    };
    let (poles, zeros) = (
        THESIS_SECOND_ORDER_POLES_HZ.map(c),
        THESIS_SECOND_ORDER_ZEROS_HZ.map(c),
    );
    assert!(
        close(fit.model.poles_hz(), &poles),
        "{:?}",
        fit.model.poles_hz()
    );
    assert!(
        close(fit.model.zeros_hz(), &zeros),
        "{:?}",
        fit.model.zeros_hz()
    );
    let preset = GaussMarkov::thesis_second_order(1.0).unwrap();
    assert_eq!(preset.poles_hz(), &poles[..]);
    assert_eq!(preset.zeros_hz(), &zeros[..]);
}

#[test]
fn invalid_models_are_rejected_with_structured_errors() {
    let p = [Complex::new(0.01, 0.0)];
    assert!(matches!(
        GaussMarkov::from_poles_zeros_hz(&p, &[], 1.0),
        Err(TurbulenceError::InvalidRoot {
            what: "pole",
            index: 0,
            ..
        })
    ));
    let p = [Complex::new(-0.1, 0.2), Complex::new(-0.1, 0.3)];
    assert!(matches!(
        GaussMarkov::from_poles_zeros_hz(&p, &[], 1.0),
        Err(TurbulenceError::InvalidRoot { .. })
    ));
    let p = [Complex::new(-0.1, 0.0)];
    let z = [Complex::new(-0.2, 0.0)];
    assert!(matches!(
        GaussMarkov::from_poles_zeros_hz(&p, &z, 1.0),
        Err(TurbulenceError::NotStrictlyProper { poles: 1, zeros: 1 })
    ));
    assert!(matches!(
        GaussMarkov::from_poles_zeros_hz(&p, &[], -1.0),
        Err(TurbulenceError::OutOfRange { name: "std", .. })
    ));
    let m = GaussMarkov::thesis_third_order(1.0).unwrap();
    assert!(m.discretize(0.0).is_err());
}
