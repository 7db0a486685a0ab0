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
/// Coincident references share the gain evenly (minimum-norm solution). No references: no
/// reduction. Allocates the result; [`CompensationWorkspace`] computes the same without
/// allocating.
pub fn compensation(
    kernel: &SpaceKernel,
    sender: &Point3<f64>,
    references: &[Point3<f64>],
    microphone: &Point3<f64>,
) -> Result<Compensation, TurbulenceError> {
    let mut ws = CompensationWorkspace::new(references.len());
    let explained = ws.compute(kernel, sender, references, microphone)?;
    Ok(Compensation {
        gain: ws.gain.clone(),
        correlation: explained.sqrt(),
        residual_std_ratio: (1.0 - explained).sqrt(),
    })
}

/// Preallocated storage for [`compensation`] with a fixed number of reference senders, so
/// that an estimator can recompute the gains as the sender moves without allocating.
#[derive(Debug, Clone)]
pub struct CompensationWorkspace {
    /// E{η v_j}, m^2 (unit kernel amplitude).
    cross: DVector<f64>,
    /// E{v v^T}, diagonalized in place by Jacobi rotations.
    vv: DMatrix<f64>,
    /// Eigenvectors of E{v v^T} (columns).
    vecs: DMatrix<f64>,
    /// The optimal gain K^T of the last [`CompensationWorkspace::compute`].
    gain: DVector<f64>,
}

/// Eigenvalues below this fraction of the largest are treated as zero (pseudo-inverse), as
/// coincident references make E{v v^T} singular.
const PINV_TOL: f64 = 1e-12;

impl CompensationWorkspace {
    /// Storage for `n_references` reference senders.
    pub fn new(n_references: usize) -> Self {
        Self {
            cross: DVector::zeros(n_references),
            vv: DMatrix::zeros(n_references, n_references),
            vecs: DMatrix::zeros(n_references, n_references),
            gain: DVector::zeros(n_references),
        }
    }

    /// The number of reference senders this workspace holds.
    pub fn n_references(&self) -> usize {
        self.gain.len()
    }

    /// The gain of the last [`CompensationWorkspace::compute`], one entry per reference.
    pub fn gain(&self) -> &DVector<f64> {
        &self.gain
    }

    /// Computes the optimal gain (read it with [`CompensationWorkspace::gain`]) and returns
    /// the explained fraction C_r^2 of the variance (residual variance ratio 1 - C_r^2).
    /// Does not allocate.
    ///
    /// # Errors
    /// [`TurbulenceError::DimensionMismatch`] if `references` does not have
    /// [`CompensationWorkspace::n_references`] entries;
    /// [`TurbulenceError::NotPositiveSemiDefinite`] if the reference covariance is not.
    pub fn compute(
        &mut self,
        kernel: &SpaceKernel,
        sender: &Point3<f64>,
        references: &[Point3<f64>],
        microphone: &Point3<f64>,
    ) -> Result<f64, TurbulenceError> {
        let nr = self.n_references();
        if references.len() != nr {
            return Err(TurbulenceError::DimensionMismatch {
                what: "reference senders of the compensation workspace",
                expected: nr,
                got: references.len(),
            });
        }
        self.gain.fill(0.0);
        let main = Ray::new(*sender, *microphone);
        let var = p_ii(kernel, &main, &main);
        if var <= 0.0 || nr == 0 {
            return Ok(0.0);
        }
        for (i, ri) in references.iter().enumerate() {
            let rai = Ray::new(*ri, *microphone);
            self.cross[i] = p_ii(kernel, &main, &rai);
            for (j, rj) in references.iter().enumerate().take(i + 1) {
                let v = p_ii(kernel, &rai, &Ray::new(*rj, *microphone));
                self.vv[(i, j)] = v;
                self.vv[(j, i)] = v;
            }
        }
        let scale = (0..nr).map(|i| self.vv[(i, i)]).fold(0.0, f64::max);
        if scale <= 0.0 {
            // Every reference ray has zero length: nothing to compensate with.
            return Ok(0.0);
        }
        // Minimum-norm K^T = pinv(E{vv^T}) cross through the eigendecomposition: coincident
        // references share the gain evenly.
        self.jacobi_eigen();
        let max = (0..nr).map(|i| self.vv[(i, i)]).fold(0.0, f64::max);
        for i in 0..nr {
            let lambda = self.vv[(i, i)];
            // The quadrature's relative error (1e-10 per P_II) leaves eigenvalues of nearly
            // coincident references slightly negative; only a clearly negative one is an error.
            if lambda < -1e-6 * max {
                return Err(TurbulenceError::NotPositiveSemiDefinite {
                    what: "reference channels",
                    min_eigenvalue: lambda,
                });
            }
            if lambda <= PINV_TOL * max {
                continue;
            }
            let mut proj = 0.0;
            for k in 0..nr {
                proj += self.vecs[(k, i)] * self.cross[k];
            }
            let w = proj / lambda;
            for k in 0..nr {
                self.gain[k] += w * self.vecs[(k, i)];
            }
        }
        Ok((self.gain.dot(&self.cross) / var).clamp(0.0, 1.0))
    }
}

impl CompensationWorkspace {
    /// Cyclic Jacobi diagonalization of the symmetric `vv` in place (eigenvalues on the
    /// diagonal, eigenvectors in the columns of `vecs`); exact to rounding for the few
    /// references an installation has, and allocation-free.
    fn jacobi_eigen(&mut self) {
        let n = self.vv.nrows();
        self.vecs.fill_with_identity();
        for _sweep in 0..64 {
            let mut off = 0.0;
            let mut diag = 0.0;
            for i in 0..n {
                diag += self.vv[(i, i)] * self.vv[(i, i)];
                for j in i + 1..n {
                    off += self.vv[(i, j)] * self.vv[(i, j)];
                }
            }
            if off <= 1e-32 * diag {
                return;
            }
            for p in 0..n {
                for q in p + 1..n {
                    let apq = self.vv[(p, q)];
                    if apq == 0.0 {
                        continue;
                    }
                    let theta = (self.vv[(q, q)] - self.vv[(p, p)]) / (2.0 * apq);
                    let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                    let c = 1.0 / (t * t + 1.0).sqrt();
                    let s = t * c;
                    for k in 0..n {
                        let (akp, akq) = (self.vv[(k, p)], self.vv[(k, q)]);
                        self.vv[(k, p)] = c * akp - s * akq;
                        self.vv[(k, q)] = s * akp + c * akq;
                    }
                    for k in 0..n {
                        let (apk, aqk) = (self.vv[(p, k)], self.vv[(q, k)]);
                        self.vv[(p, k)] = c * apk - s * aqk;
                        self.vv[(q, k)] = s * apk + c * aqk;
                    }
                    for k in 0..n {
                        let (vkp, vkq) = (self.vecs[(k, p)], self.vecs[(k, q)]);
                        self.vecs[(k, p)] = c * vkp - s * vkq;
                        self.vecs[(k, q)] = s * vkp + c * vkq;
                    }
                }
            }
        }
    }
}
