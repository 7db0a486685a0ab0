//! A small derivative-free minimizer (Nelder-Mead with the dimension-adaptive coefficients of
//! Gao & Han 2012) and a deterministic seedable generator for multi-start searches.
//!
//! The thesis used Matlab's Nelder-Mead (Sec. 7.1). We implement it here rather than pull in
//! an optimization framework so that the crate stays a leaf (nalgebra + thiserror); the
//! method is the same.

/// Result of [`nelder_mead`].
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// The best point found.
    pub x: Vec<f64>,
    /// The function value there.
    pub value: f64,
    /// Function evaluations used.
    pub evaluations: usize,
}

/// Options of [`nelder_mead`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NelderMeadOptions {
    /// Edge length of the initial simplex (same units as `x`).
    pub initial_step: f64,
    /// Stop when the spread of function values across the simplex is below this.
    pub value_tolerance: f64,
    /// ... and the simplex diameter is below this.
    pub x_tolerance: f64,
    /// Evaluation budget.
    pub max_evaluations: usize,
}

impl Default for NelderMeadOptions {
    fn default() -> Self {
        Self {
            initial_step: 0.5,
            value_tolerance: 1e-12,
            x_tolerance: 1e-9,
            max_evaluations: 20_000,
        }
    }
}

/// Minimizes `f` from `x0` with the Nelder-Mead simplex method (adaptive coefficients
/// `alpha = 1, beta = 1 + 2/n, gamma = 0.75 - 1/(2n), delta = 1 - 1/n`).
pub fn nelder_mead(
    mut f: impl FnMut(&[f64]) -> f64,
    x0: &[f64],
    options: &NelderMeadOptions,
) -> Minimum {
    let n = x0.len();
    if n == 0 {
        let v = f(x0);
        return Minimum {
            x: vec![],
            value: v,
            evaluations: 1,
        };
    }
    let nf = n as f64;
    let (alpha, beta, gamma, delta) =
        (1.0, 1.0 + 2.0 / nf, 0.75 - 1.0 / (2.0 * nf), 1.0 - 1.0 / nf);
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_nan() { f64::INFINITY } else { v }
    };
    let mut simplex: Vec<Vec<f64>> = Vec::with_capacity(n + 1);
    simplex.push(x0.to_vec());
    for i in 0..n {
        let mut p = x0.to_vec();
        p[i] += options.initial_step;
        simplex.push(p);
    }
    let mut values: Vec<f64> = simplex.iter().map(|p| eval(p, &mut evals)).collect();
    let mut centroid = vec![0.0; n];
    let mut xr = vec![0.0; n];
    let mut xe = vec![0.0; n];
    let mut order: Vec<usize> = (0..=n).collect();
    loop {
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        let (best, worst, second) = (order[0], order[n], order[n - 1]);
        let spread = values[worst] - values[best];
        let diameter = simplex
            .iter()
            .map(|p| {
                p.iter()
                    .zip(&simplex[best])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if (spread <= options.value_tolerance && diameter <= options.x_tolerance)
            || evals >= options.max_evaluations
        {
            return Minimum {
                x: simplex[best].clone(),
                value: values[best],
                evaluations: evals,
            };
        }
        centroid.iter_mut().for_each(|c| *c = 0.0);
        for &i in &order[..n] {
            for (c, v) in centroid.iter_mut().zip(&simplex[i]) {
                *c += v / nf;
            }
        }
        for k in 0..n {
            xr[k] = centroid[k] + alpha * (centroid[k] - simplex[worst][k]);
        }
        let fr = eval(&xr, &mut evals);
        if fr < values[best] {
            for k in 0..n {
                xe[k] = centroid[k] + beta * (xr[k] - centroid[k]);
            }
            let fe = eval(&xe, &mut evals);
            if fe < fr {
                simplex[worst].copy_from_slice(&xe);
                values[worst] = fe;
            } else {
                simplex[worst].copy_from_slice(&xr);
                values[worst] = fr;
            }
            continue;
        }
        if fr < values[second] {
            simplex[worst].copy_from_slice(&xr);
            values[worst] = fr;
            continue;
        }
        // Contraction (outside if the reflection improved on the worst, else inside).
        let outside = fr < values[worst];
        for k in 0..n {
            let target = if outside { xr[k] } else { simplex[worst][k] };
            xe[k] = centroid[k] + gamma * (target - centroid[k]);
        }
        let fc = eval(&xe, &mut evals);
        if (outside && fc <= fr) || (!outside && fc < values[worst]) {
            simplex[worst].copy_from_slice(&xe);
            values[worst] = fc;
            continue;
        }
        // Shrink towards the best vertex.
        let b = simplex[best].clone();
        for &i in &order[1..] {
            for k in 0..n {
                simplex[i][k] = b[k] + delta * (simplex[i][k] - b[k]);
            }
            values[i] = eval(&simplex[i], &mut evals);
        }
    }
}

/// SplitMix64: a tiny, seedable, portable generator for multi-start points (bit-identical on
/// every platform). Not for statistics; the tests use ChaCha.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimizes_rosenbrock() {
        let r = nelder_mead(
            |x| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2),
            &[-1.2, 1.0],
            &NelderMeadOptions::default(),
        );
        assert!(
            (r.x[0] - 1.0).abs() < 1e-5 && (r.x[1] - 1.0).abs() < 1e-5,
            "{r:?}"
        );
    }

    #[test]
    fn minimizes_a_shifted_quadratic_in_6d() {
        let r = nelder_mead(
            |x| {
                x.iter()
                    .enumerate()
                    .map(|(i, v)| (i as f64 + 1.0) * (v - i as f64).powi(2))
                    .sum()
            },
            &[0.0; 6],
            &NelderMeadOptions::default(),
        );
        for (i, v) in r.x.iter().enumerate() {
            assert!((v - i as f64).abs() < 1e-5, "{i}: {v}");
        }
    }
}
