//! Survey of Lyapunov and DARE relative residuals over seeded random systems.
//!
//! `cargo run -p ultrapose-lti --release --example residual_survey [count]`
//!
//! Prints the worst relative residual per solver; the acceptance bound is 1e-10.

use nalgebra::DMatrix;
use ultrapose_lti::*;

/// SplitMix64: a tiny deterministic generator so the survey is reproducible.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn matrix(&mut self, n: usize, m: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, m, |_, _| self.uniform())
    }
}

fn main() -> Result<()> {
    let count: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let mut rng = Rng(20261213);
    let (mut wc, mut wd, mut wr) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..count {
        let n = 1 + k % 10;
        let m = 1 + k % 3;
        let a = rng.matrix(n, n);
        let l = rng.matrix(n, n);
        let q = &l * l.transpose() + DMatrix::identity(n, n) * 1e-3;
        let eig = a.complex_eigenvalues();
        let abscissa = eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        let rho = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let margin = 0.01 + 0.99 * (rng.uniform() + 1.0) / 2.0;
        let ac = &a - DMatrix::identity(n, n) * (abscissa + margin);
        let x = lyap_continuous(&ac, &q)?;
        wc = wc.max(lyap_continuous_residual(&ac, &q, &x));
        let ad = &a * ((1.0 - margin * 0.5) / rho.max(1e-3));
        let x = lyap_discrete(&ad, &q)?;
        wd = wd.max(lyap_discrete_residual(&ad, &q, &x));
        let au = &a * ((0.2 + 1.3 * (rng.uniform() + 1.0) / 2.0) / rho.max(1e-3));
        let b = rng.matrix(n, m);
        let r = DMatrix::identity(m, m);
        let s = dare(&au, &b, &q, &r)?;
        wr = wr.max(s.relative_residual);
    }
    println!("{count} random systems (n = 1..10):");
    println!("  continuous Lyapunov worst relative residual {wc:.2e}");
    println!("  discrete Lyapunov   worst relative residual {wd:.2e}");
    println!("  DARE                worst relative residual {wr:.2e}");
    Ok(())
}
