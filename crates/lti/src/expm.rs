//! Matrix exponential by scaling and squaring with Padé approximants (Higham 2005,
//! "The scaling and squaring method for the matrix exponential revisited", Alg. 2.3).

use crate::error::{LtiError, Result};
use nalgebra::DMatrix;

const THETA: [(usize, f64); 4] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068),
];
const THETA13: f64 = 5.371_920_351_148_152;

fn pade_coeffs(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[
            17_297_280.0,
            8_648_640.0,
            1_995_840.0,
            277_200.0,
            25_200.0,
            1_512.0,
            56.0,
            1.0,
        ],
        9 => &[
            17_643_225_600.0,
            8_821_612_800.0,
            2_075_673_600.0,
            302_702_400.0,
            30_270_240.0,
            2_162_160.0,
            110_880.0,
            3_960.0,
            90.0,
            1.0,
        ],
        _ => &[
            64_764_752_532_480_000.0,
            32_382_376_266_240_000.0,
            7_771_770_303_897_600.0,
            1_187_353_796_428_800.0,
            129_060_195_264_000.0,
            10_559_470_521_600.0,
            670_442_572_800.0,
            33_522_128_640.0,
            1_323_241_920.0,
            40_840_800.0,
            960_960.0,
            16_380.0,
            182.0,
            1.0,
        ],
    }
}

fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `exp(A)` for a square real matrix.
///
/// Chooses the Padé degree m in {3, 5, 7, 9, 13} from the 1-norm of `A` and, for degree 13,
/// scales `A` by `2^-s` so that `||A||_1 / 2^s <= 5.37`, then squares `s` times. The backward
/// error is below the unit roundoff for every `A` (Higham 2005, Table 2.3).
///
/// Errors: [`LtiError::DimensionMismatch`] for a non-square input,
/// [`LtiError::NonFinite`] for NaN/inf entries (`what: "expm argument"`) and when the result
/// overflows, i.e. some entry of `exp(A)` exceeds `f64::MAX` (`what: "expm result
/// (overflow)"`; e.g. `exp(A)` with an eigenvalue of `A` above `ln(f64::MAX) ~ 709.8`),
/// [`LtiError::Singular`] if the Padé denominator cannot be inverted (not expected for
/// finite input).
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(LtiError::DimensionMismatch {
            what: "expm argument",
            expected_rows: n,
            expected_cols: n,
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(LtiError::NonFinite {
            what: "expm argument",
        });
    }
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let nrm = norm1(a);
    for (m, theta) in THETA {
        if nrm <= theta {
            let b = pade_coeffs(m);
            let a2 = a * a;
            let mut powers = vec![eye.clone()];
            for k in 1..=m / 2 {
                let next = &powers[k - 1] * &a2;
                powers.push(next);
            }
            let mut u = DMatrix::zeros(n, n);
            let mut v = DMatrix::zeros(n, n);
            for k in 0..=m / 2 {
                u += &powers[k] * b[2 * k + 1];
                v += &powers[k] * b[2 * k];
            }
            let u = a * u;
            return finite_result(solve_pade(&u, &v)?);
        }
    }
    let s = if nrm > THETA13 {
        (nrm / THETA13).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    let a = a * 2f64.powi(-s);
    let b = pade_coeffs(13);
    let a2 = &a * &a;
    let a4 = &a2 * &a2;
    let a6 = &a2 * &a4;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &eye * b[1];
    let u = &a * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &eye * b[0];
    let mut r = solve_pade(&u, &v)?;
    for _ in 0..s {
        r = &r * &r;
    }
    finite_result(r)
}

fn finite_result(r: DMatrix<f64>) -> Result<DMatrix<f64>> {
    if r.iter().all(|v| v.is_finite()) {
        Ok(r)
    } else {
        Err(LtiError::NonFinite {
            what: "expm result (overflow)",
        })
    }
}

fn solve_pade(u: &DMatrix<f64>, v: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let p = v + u;
    let q = v - u;
    q.lu().solve(&p).ok_or(LtiError::Singular {
        what: "Padé denominator V - U",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_and_nilpotent() {
        // exp([[0, w], [-w, 0]] t) is a rotation; checks every Padé degree via scaling of t.
        for &t in &[1e-3, 0.1, 0.5, 1.5, 4.0, 30.0] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, t, -t, 0.0]);
            let e = expm(&a).unwrap();
            let expect = DMatrix::from_row_slice(2, 2, &[t.cos(), t.sin(), -t.sin(), t.cos()]);
            // Relative to ||e|| = 1; squaring amplifies roundoff by ~2^s, hence 1e-13.
            let err = (e - expect).norm();
            assert!(err < 1e-13, "t = {t}: {err:e}");
        }
        // Nilpotent: exp([[0,1],[0,0]]) = [[1,1],[0,1]] exactly up to rounding.
        let n = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let e = expm(&n).unwrap();
        assert!((e - DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0])).norm() < 1e-15);
    }

    #[test]
    fn overflow_is_an_error() {
        // exp of [[1000, 1000], [1000, 1000]] has entries e^2000 / 2: used to return Ok(inf).
        let a = DMatrix::from_element(2, 2, 1000.0);
        let want = Err(LtiError::NonFinite {
            what: "expm result (overflow)",
        });
        assert_eq!(expm(&a), want);
        // The scalar edge: exp(709) is finite, exp(710) > f64::MAX is not.
        assert!(expm(&DMatrix::from_element(1, 1, 709.0)).unwrap()[(0, 0)].is_finite());
        assert_eq!(expm(&DMatrix::from_element(1, 1, 710.0)), want);
        // Large but finite results are fine; so is underflow to zero.
        let e = expm(&DMatrix::from_element(1, 1, -800.0)).unwrap();
        assert_eq!(e[(0, 0)], 0.0);
    }

    #[test]
    fn diagonalizable_matches_eigen() {
        // A = V diag(-1, -3, 2) V^-1, exp(A) = V diag(e^-1, e^-3, e^2) V^-1.
        let v = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 3.0]);
        let vi = v.clone().try_inverse().unwrap();
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, -3.0, 2.0]));
        let a = &v * d * &vi;
        let ed = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            (-1.0f64).exp(),
            (-3.0f64).exp(),
            2.0f64.exp(),
        ]));
        let expect = &v * ed * &vi;
        let e = expm(&a).unwrap();
        assert!((&e - &expect).norm() / expect.norm() < 1e-13);
    }
}
