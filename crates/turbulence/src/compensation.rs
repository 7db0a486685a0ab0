//! Compensation of the moving sender's turbulence noise with reference senders
//! (thesis Sec. 7.2.4).
//!
//! For microphone i, η_i is the noise of the moving sender's channel and
//! v_i = (η_ri,1, ..., η_ri,Nr) the noises of the reference channels (taken as known, the
//! thesis's η̂_r = η_r). The optimal gain is K = E{η v^T} E{v v^T}^-1 and the residual
//! variance E{ζ^2} = E{η^2} (1 - C_r^2), C_r^2 = K E{v η} / E{η^2}. With the separable model
//! (6.9) all expectations are P_II values (6.10) and the amplitude cancels.

use nalgebra::{DMatrix, DVector, Point3};

use crate::error::TurbulenceError;
use crate::space::{Ray, SpaceKernel, p_ii};

/// Optimal compensation of one microphone's channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensation {
    /// Optimal gain K, one entry per reference sender (dimensionless).
    pub gain: DVector<f64>,
    /// Multiple correlation C_r between η and the reference noises (the correlation
    /// coefficient for one reference).
    pub correlation: f64,
    /// sqrt(1 - C_r^2): residual STD over the uncompensated STD.
    pub residual_std_ratio: f64,
}

/// Optimal compensation of the channel `sender -> microphone` by the channels
/// `references[j] -> microphone`, under the spatial kernel `kernel` (Sec. 7.2.4).
/// Coincident references are handled by a pseudo-inverse. No references: no reduction.
pub fn compensation(
    kernel: &SpaceKernel,
    sender: &Point3<f64>,
    references: &[Point3<f64>],
    microphone: &Point3<f64>,
) -> Result<Compensation, TurbulenceError> {
    let main = Ray::new(*sender, *microphone);
    let var = p_ii(kernel, &main, &main);
    let nr = references.len();
    if var <= 0.0 || nr == 0 {
        return Ok(Compensation {
            gain: DVector::zeros(nr),
            correlation: 0.0,
            residual_std_ratio: 1.0,
        });
    }
    let refs: Vec<Ray> = references
        .iter()
        .map(|r| Ray::new(*r, *microphone))
        .collect();
    let cross = DVector::from_iterator(nr, refs.iter().map(|r| p_ii(kernel, &main, r)));
    let mut vv = DMatrix::zeros(nr, nr);
    for i in 0..nr {
        for j in i..nr {
            let v = p_ii(kernel, &refs[i], &refs[j]);
            vv[(i, j)] = v;
            vv[(j, i)] = v;
        }
    }
    let svd = vv.svd(true, true);
    let eps = 1e-12 * svd.singular_values.max();
    let inv = svd
        .pseudo_inverse(eps)
        .map_err(|_| TurbulenceError::NotPositiveSemiDefinite {
            what: "reference channels",
            min_eigenvalue: f64::NAN,
        })?;
    let gain = &inv * &cross; // K^T (symmetric E{vv^T})
    let explained = (gain.dot(&cross) / var).clamp(0.0, 1.0);
    Ok(Compensation {
        gain,
        correlation: explained.sqrt(),
        residual_std_ratio: (1.0 - explained).sqrt(),
    })
}
