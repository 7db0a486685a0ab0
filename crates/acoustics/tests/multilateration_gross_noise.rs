//! `locate` under gross (1 ms, 0.34 m of range) TOF noise: it converges wherever a minimum
//! exists (several starts: the linear fix, its mirror through the microphones' best-fit
//! plane, and the microphones' centroid pushed out along the plane's normal on both sides),
//! and says which minimum it chose when another one is close in chi-square.
//! Run: `cargo test -p ultrapose-acoustics --release --test multilateration_gross_noise`.

use nalgebra::{Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};
use ultrapose_acoustics::multilateration::{NlsOptions, TofModel, locate, nls_fix};

const C: f64 = 343.0;

fn flatness(points: &[Point3<f64>]) -> f64 {
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f64;
    let mut s = Matrix3::zeros();
    for p in points {
        let q = p.coords - c;
        s += q * q.transpose();
    }
    let e = s.symmetric_eigenvalues();
    (e.min() / e.max()).sqrt()
}

struct Case {
    mics: Vec<Point3<f64>>,
    tofs: Vec<Option<f64>>,
    sender: Point3<f64>,
}

/// 60 cases from seed 22: 4..=6 microphones uniform in a 4 m cube (flatness >= 0.1), a
/// sender in the cube at least 0.3 m from every microphone, TOF noise N(0, (1 ms)^2).
fn cases() -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let noise = Normal::new(0.0, 1e-3).unwrap();
    let cube = Uniform::new(-2.0, 2.0).unwrap();
    let mut out = Vec::new();
    while out.len() < 60 {
        let k = 4 + out.len() % 3;
        let mut p = || {
            Point3::new(
                cube.sample(&mut rng),
                cube.sample(&mut rng),
                cube.sample(&mut rng),
            )
        };
        let mics: Vec<Point3<f64>> = (0..k).map(|_| p()).collect();
        let sender = p();
        if flatness(&mics) < 0.1 || mics.iter().any(|m| (m - sender).norm() < 0.3) {
            continue;
        }
        let tofs = mics
            .iter()
            .map(|m| Some((m - sender).norm() / C + noise.sample(&mut rng)))
            .collect();
        out.push(Case { mics, tofs, sender });
    }
    out
}

/// Every case converges, to a minimum at least as good as the one NLS finds from the true
/// position (1e-9 relative in chi-square: the same minimum to rounding, or a better one).
#[test]
fn converges_in_all_sixty_gross_noise_cases() {
    let model = TofModel::constant(C);
    let opts = NlsOptions::default();
    let mut failures = Vec::new();
    for (i, c) in cases().iter().enumerate() {
        match locate(&c.mics, &c.tofs, &[1e-3], &model, None, &opts) {
            Ok(fix) => {
                if let Ok(from_truth) = nls_fix(&c.mics, &c.tofs, &[1e-3], &model, c.sender, &opts)
                {
                    assert!(
                        fix.chi_square <= from_truth.chi_square * (1.0 + 1e-9) + 1e-12,
                        "case {i}: chi-square {} vs {} from the truth",
                        fix.chi_square,
                        from_truth.chi_square
                    );
                }
            }
            Err(e) => failures.push(format!("case {i} ({} mics): {e}", c.mics.len())),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of 60 failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// A nearly flat array (four microphones within +-1 cm of z = 0) and a sender 1 m above:
/// its mirror image 1 m below explains the readings almost as well. With a 1 ms noise
/// model the two minima differ by far less than `AMBIGUOUS_CHI_SQUARE` in chi-square:
/// `locate` returns the better one and names the other.
#[test]
fn a_close_second_minimum_is_reported() {
    let model = TofModel::constant(C);
    let mics = [
        Point3::new(-1.0, -1.0, 0.01),
        Point3::new(1.0, -1.0, -0.01),
        Point3::new(1.0, 1.0, 0.01),
        Point3::new(-1.0, 1.0, -0.01),
        Point3::new(0.0, 0.0, 0.0),
    ];
    let sender = Point3::new(0.2, 0.1, 1.0);
    let tofs: Vec<Option<f64>> = mics
        .iter()
        .enumerate()
        .map(|(i, m)| Some((m - sender).norm() / C + [3e-4, -2e-4, 1e-4, 0.0, -1e-4][i]))
        .collect();
    let fix = locate(&mics, &tofs, &[1e-3], &model, None, &NlsOptions::default()).unwrap();
    let alt = fix
        .alternative
        .expect("the mirror minimum is close in chi-square");
    assert!(alt.chi_square >= fix.chi_square);
    assert!(
        alt.chi_square - fix.chi_square
            < ultrapose_acoustics::multilateration::AMBIGUOUS_CHI_SQUARE
    );
    // One above, one below the array.
    assert!(fix.position_m.z * alt.position_m.z < 0.0, "{fix:?}");
    // Each is a minimum: NLS from it stays.
    for p in [fix.position_m, alt.position_m] {
        let again = nls_fix(&mics, &tofs, &[1e-3], &model, p, &NlsOptions::default()).unwrap();
        assert!((again.position_m - p).norm() < 1e-6);
    }
    // With a precise noise model the mirror is far worse: no alternative.
    let exact: Vec<Option<f64>> = mics.iter().map(|m| Some((m - sender).norm() / C)).collect();
    let fix = locate(&mics, &exact, &[1e-7], &model, None, &NlsOptions::default()).unwrap();
    assert!(fix.alternative.is_none(), "{fix:?}");
    assert!((fix.position_m - sender).norm() < 1e-9);
}
