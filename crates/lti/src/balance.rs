//! Parlett-Reinsch balancing: the diagonal similarity by powers of two that LAPACK's `gebal`
//! applies before an eigenvalue iteration (exact, so the eigenvalues are unchanged).

use nalgebra::DMatrix;

/// Parlett-Reinsch balancing (diagonal similarity by powers of 2), in place.
pub(crate) fn balance(m: &mut DMatrix<f64>) {
    balance_scaling(m);
}

/// [`balance`], returning the diagonal `d` of the similarity: the result is
/// `diag(d)^-1 M diag(d)` (each `d_i` a power of 2).
pub(crate) fn balance_scaling(m: &mut DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let mut scaling = vec![1.0; n];
    let radix = 2.0f64;
    let mut done = false;
    let mut iter = 0;
    while !done && iter < 100 {
        done = true;
        iter += 1;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / radix;
            while c < g {
                f *= radix;
                c *= radix * radix;
            }
            g = r * radix;
            while c > g {
                f /= radix;
                c /= radix * radix;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                }
                for j in 0..n {
                    m[(j, i)] *= f;
                }
                scaling[i] *= f;
            }
        }
    }
    scaling
}
