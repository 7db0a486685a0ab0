//! Sender position from TOFs to microphones at known positions (Sec. 1.2, 7.1).
//!
//! * [`linear_fix`]: the linear solution (1.2) for 4 or more non-coplanar microphones, solved
//!   in least squares after eliminating `S^T S` (which is exactly the least-squares solution of
//!   (1.2) with `S^T S` as a free fourth unknown).
//! * [`planar_fix`]: 3 (or more coplanar, non-collinear) microphones: two mirror solutions
//!   about the microphone plane (Sec. 1.2); [`choose_by_prior`] picks one.
//! * [`nls_fix`]: weighted nonlinear least squares (Levenberg-Marquardt, which is Gauss-Newton
//!   near the solution) on the TOFs with a [`TofModel`], returning the covariance (7.4)
//!   `P_ss = (H^T Q_n^-1 H)^-1` with `H` the Jacobian of the TOFs (`(1/c)` times the thesis's
//!   matrix of unit directions (7.2)).
//! * [`locate`]: the usual pipeline: linear or planar start, prior disambiguation, NLS,
//!   with further starts (the mirror image, off-plane points) under gross noise, and a
//!   second minimum close in chi-square reported ([`Fix::alternative`]).
//!
//! Missing readings are `None`. Degenerate geometry (too few channels, collinear or coplanar
//! microphones where 4 non-coplanar are needed, sender in the plane of 3 microphones) is an
//! [`AcousticsError`], never a NaN. None of these functions allocates.

use nalgebra::{Matrix3, Point3, Vector3};

use crate::atmosphere::InverseSpeedModel;
use crate::error::AcousticsError;
use crate::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};

/// Relative thickness (RMS off-plane distance over RMS in-plane spread) below which points
/// count as coplanar (and, for the second axis, collinear).
pub const DEGENERACY_TOLERANCE: f64 = 1e-6;

/// The noise-free TOF between a sender and a microphone, as the fix uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TofModel {
    /// `tof = |M - S| / c + HD` (1.1), a homogeneous atmosphere.
    ConstantSpeed {
        /// Speed of sound, m/s.
        sound_speed_m_per_s: f64,
        /// Hardware delay HD contained in the readings (added to the model), s.
        hardware_delay_s: f64,
    },
    /// `tof = |M - S| [n_r + (1/2)(M + S - 2 S_r)_z n_grad] + HD`, (7.6).
    InverseSpeed {
        /// The inverse-speed atmosphere.
        model: InverseSpeedModel,
        /// Hardware delay, s.
        hardware_delay_s: f64,
    },
}

impl TofModel {
    /// The hardware delay HD contained in the readings, s.
    pub fn hardware_delay_s(&self) -> f64 {
        match self {
            TofModel::ConstantSpeed {
                hardware_delay_s, ..
            }
            | TofModel::InverseSpeed {
                hardware_delay_s, ..
            } => *hardware_delay_s,
        }
    }

    /// A homogeneous atmosphere without hardware delay.
    pub fn constant(sound_speed_m_per_s: f64) -> Self {
        TofModel::ConstantSpeed {
            sound_speed_m_per_s,
            hardware_delay_s: 0.0,
        }
    }

    /// Predicted TOF from `sender_m` to `mic_m`, s.
    pub fn tof(&self, sender_m: &Point3<f64>, mic_m: &Point3<f64>) -> f64 {
        match self {
            TofModel::ConstantSpeed {
                sound_speed_m_per_s,
                hardware_delay_s,
            } => (mic_m - sender_m).norm() / sound_speed_m_per_s + hardware_delay_s,
            TofModel::InverseSpeed {
                model,
                hardware_delay_s,
            } => inverse_velocity_tof(model, sender_m, mic_m) + hardware_delay_s,
        }
    }

    /// Gradient of [`Self::tof`] with respect to the sender position, s/m.
    pub fn gradient(&self, sender_m: &Point3<f64>, mic_m: &Point3<f64>) -> Vector3<f64> {
        match self {
            TofModel::ConstantSpeed {
                sound_speed_m_per_s,
                ..
            } => {
                let d = sender_m - mic_m;
                let n = d.norm();
                if n > 0.0 {
                    d / (n * sound_speed_m_per_s)
                } else {
                    Vector3::zeros()
                }
            }
            TofModel::InverseSpeed { model, .. } => {
                inverse_velocity_tof_gradient(model, sender_m, mic_m)
            }
        }
    }

    /// A range estimate from a TOF for the linear start, m: `(tof - HD) c` (for the
    /// inverse-speed model with `c = 1/n` at the microphone height, exact only without
    /// gradient; the NLS step removes the difference).
    pub fn range_estimate_m(&self, tof_s: f64, mic_m: &Point3<f64>) -> f64 {
        match self {
            TofModel::ConstantSpeed {
                sound_speed_m_per_s,
                hardware_delay_s,
            } => (tof_s - hardware_delay_s) * sound_speed_m_per_s,
            TofModel::InverseSpeed {
                model,
                hardware_delay_s,
            } => (tof_s - hardware_delay_s) / model.inverse_speed_at(mic_m),
        }
    }

    fn validate(&self) -> Result<(), AcousticsError> {
        match self {
            TofModel::ConstantSpeed {
                sound_speed_m_per_s,
                hardware_delay_s,
            } => {
                crate::error::positive("sound_speed_m_per_s", *sound_speed_m_per_s)?;
                crate::error::finite("hardware_delay_s", *hardware_delay_s)?;
            }
            TofModel::InverseSpeed {
                model,
                hardware_delay_s,
            } => {
                crate::error::positive("n_r_s_per_m", model.n_r_s_per_m)?;
                crate::error::finite("n_grad_s_per_m2", model.n_grad_s_per_m2)?;
                crate::error::finite("hardware_delay_s", *hardware_delay_s)?;
            }
        }
        Ok(())
    }
}

/// Principal-axis shape of a point set: centroid, eigenvectors (columns, ascending
/// eigenvalue) and RMS spread along each.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    pub centroid: Point3<f64>,
    pub axes: Matrix3<f64>,
    pub rms_m: Vector3<f64>,
    pub count: usize,
}

pub(crate) fn shape<'a>(points: impl Iterator<Item = &'a Point3<f64>> + Clone) -> Shape {
    let mut n = 0usize;
    let mut sum = Vector3::zeros();
    for p in points.clone() {
        sum += p.coords;
        n += 1;
    }
    let c = if n > 0 { sum / n as f64 } else { sum };
    let mut scatter = Matrix3::zeros();
    for p in points {
        let q = p.coords - c;
        scatter += q * q.transpose();
    }
    let eig = scatter.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut axes = Matrix3::zeros();
    let mut rms = Vector3::zeros();
    for (j, &i) in idx.iter().enumerate() {
        axes.set_column(j, &eig.eigenvectors.column(i));
        rms[j] = (eig.eigenvalues[i].max(0.0) / n.max(1) as f64).sqrt();
    }
    Shape {
        centroid: Point3::from(c),
        axes,
        rms_m: rms,
        count: n,
    }
}

impl Shape {
    fn check_not_collinear(&self) -> Result<(), AcousticsError> {
        if self.rms_m[1] <= DEGENERACY_TOLERANCE * self.rms_m[2] || self.rms_m[2] == 0.0 {
            return Err(AcousticsError::CollinearPoints {
                count: self.count,
                thickness_m: self.rms_m[1],
                spread_m: self.rms_m[2],
            });
        }
        Ok(())
    }
}

/// Collinearity test from the scatter's eigenvalues only (cheap; no eigenvectors).
fn check_not_collinear<'a>(
    points: impl Iterator<Item = &'a Point3<f64>> + Clone,
    n: usize,
) -> Result<(), AcousticsError> {
    let mut sum = Vector3::zeros();
    for p in points.clone() {
        sum += p.coords;
    }
    let c = sum / n.max(1) as f64;
    let mut scatter = Matrix3::zeros();
    for p in points {
        let q = p.coords - c;
        scatter += q * q.transpose();
    }
    let mut e = scatter.symmetric_eigenvalues();
    e.as_mut_slice().sort_by(f64::total_cmp);
    let rms = e.map(|v| (v.max(0.0) / n.max(1) as f64).sqrt());
    if rms[1] <= DEGENERACY_TOLERANCE * rms[2] || rms[2] == 0.0 {
        return Err(AcousticsError::CollinearPoints {
            count: n,
            thickness_m: rms[1],
            spread_m: rms[2],
        });
    }
    Ok(())
}

fn used<'a>(
    mics_m: &'a [Point3<f64>],
    values: &'a [Option<f64>],
) -> impl Iterator<Item = (&'a Point3<f64>, f64)> + Clone {
    mics_m
        .iter()
        .zip(values)
        .filter_map(|(m, v)| v.filter(|x| x.is_finite()).map(|x| (m, x)))
}

fn check_lengths(mics: usize, values: usize, what: &'static str) -> Result<(), AcousticsError> {
    if mics != values {
        return Err(AcousticsError::LengthMismatch {
            what,
            found: values,
            expected: mics,
        });
    }
    Ok(())
}

/// The linear solution (1.2) from ranges `ranges_m[i]` to microphones `mics_m[i]` (`None`:
/// missing). Needs at least 4 non-coplanar microphones with a range.
///
/// With `q_i = M_i - M_bar` and `S = M_bar + s`, subtracting the mean of (1.2) removes
/// `S^T S` and leaves `2 q_i^T s = |q_i|^2 - d_i^2 - mean(...)`, solved in least squares.
pub fn linear_fix(
    mics_m: &[Point3<f64>],
    ranges_m: &[Option<f64>],
) -> Result<Point3<f64>, AcousticsError> {
    check_lengths(mics_m.len(), ranges_m.len(), "ranges_m")?;
    let it = used(mics_m, ranges_m);
    let n = it.clone().count();
    if n < 4 {
        return Err(AcousticsError::TooFewChannels {
            what: "ranges for the linear solution (1.2)",
            available: n,
            required: 4,
        });
    }
    // One pass for the centroid, one for the scatter and right-hand side; the scatter's
    // eigenvalues serve both the degeneracy test and the conditioning (no eigenvectors).
    let mut sum = Vector3::zeros();
    for (m, _) in it.clone() {
        sum += m.coords;
    }
    let centroid = Point3::from(sum / n as f64);
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (m, d) in it {
        let q = m - centroid;
        a += q * q.transpose();
        b += q * (q.norm_squared() - d * d);
    }
    let mut e = a.symmetric_eigenvalues();
    e.as_mut_slice().sort_by(f64::total_cmp);
    let rms = e.map(|v| (v.max(0.0) / n as f64).sqrt());
    if rms[1] <= DEGENERACY_TOLERANCE * rms[2] || rms[2] == 0.0 {
        return Err(AcousticsError::CollinearPoints {
            count: n,
            thickness_m: rms[1],
            spread_m: rms[2],
        });
    }
    if rms[0] <= DEGENERACY_TOLERANCE * rms[2] {
        return Err(AcousticsError::CoplanarPoints {
            count: n,
            thickness_m: rms[0],
            spread_m: rms[2],
        });
    }
    let chol = a.cholesky().ok_or(AcousticsError::Singular {
        what: "linear solution (1.2)",
        rcond: e[0] / e[2],
    })?;
    Ok(centroid + chol.solve(&(b / 2.0)))
}

/// Smallest over largest eigenvalue of a symmetric 3x3 matrix (0 if not positive).
pub(crate) fn rcond3(a: &Matrix3<f64>) -> f64 {
    let e = a.symmetric_eigen().eigenvalues;
    let (lo, hi) = (e.min(), e.max());
    if hi > 0.0 && lo.is_finite() {
        (lo / hi).max(0.0)
    } else {
        0.0
    }
}

/// The two mirror solutions for microphones that lie on one plane (3 microphones, or more
/// coplanar ones), Sec. 1.2: `[above, below]` with respect to the plane normal `n` chosen so
/// that `above = foot + h n` has `h >= 0` (`n` is the plane's unit normal, sign fixed by
/// making its largest component positive). If the sender lies on the plane both are equal.
///
/// Errors for fewer than 3 ranges, collinear microphones, or spheres that miss each other by
/// more than noise (`NoIntersection`): a small negative squared height (up to 1e-3 of the
/// mean squared range, or 1e-6 m^2) is clamped to zero.
pub fn planar_fix(
    mics_m: &[Point3<f64>],
    ranges_m: &[Option<f64>],
) -> Result<[Point3<f64>; 2], AcousticsError> {
    check_lengths(mics_m.len(), ranges_m.len(), "ranges_m")?;
    let it = used(mics_m, ranges_m);
    let n = it.clone().count();
    if n < 3 {
        return Err(AcousticsError::TooFewChannels {
            what: "ranges for the planar solution",
            available: n,
            required: 3,
        });
    }
    let sh = shape(it.clone().map(|(m, _)| m));
    sh.check_not_collinear()?;
    let (u, v) = (
        sh.axes.column(2).into_owned(),
        sh.axes.column(1).into_owned(),
    );
    let mut normal = sh.axes.column(0).into_owned();
    let imax = normal.iamax();
    if normal[imax] < 0.0 {
        normal = -normal;
    }
    // In-plane: 2 (a_i x + b_i y) = a_i^2 + b_i^2 - d_i^2 (centred: the mean terms vanish).
    let mut a = nalgebra::Matrix2::zeros();
    let mut rhs = nalgebra::Vector2::zeros();
    let mut mean_d2 = 0.0;
    for (m, d) in it.clone() {
        let q = m - sh.centroid;
        let ab = nalgebra::Vector2::new(q.dot(&u), q.dot(&v));
        a += ab * ab.transpose();
        rhs += ab * ((ab.norm_squared() - d * d) / 2.0);
        mean_d2 += d * d;
    }
    mean_d2 /= n as f64;
    let xy = a
        .cholesky()
        .ok_or(AcousticsError::Singular {
            what: "planar solution",
            rcond: 0.0,
        })?
        .solve(&rhs);
    let foot = sh.centroid + u * xy[0] + v * xy[1];
    let mut h2 = 0.0;
    for (m, d) in it {
        h2 += d * d - (foot - m).norm_squared();
    }
    h2 /= n as f64;
    if h2 < 0.0 {
        let tol = (1e-3 * mean_d2).max(1e-6);
        if h2 < -tol {
            return Err(AcousticsError::NoIntersection { deficit_m: -h2 });
        }
        h2 = 0.0;
    }
    let h = h2.sqrt();
    Ok([foot + normal * h, foot - normal * h])
}

/// Picks the candidate nearest `prior_m` (Sec. 1.2: "crude a priori knowledge ... can easily
/// exclude one of the two solutions").
pub fn choose_by_prior(candidates: &[Point3<f64>; 2], prior_m: &Point3<f64>) -> Point3<f64> {
    if (candidates[0] - prior_m).norm_squared() <= (candidates[1] - prior_m).norm_squared() {
        candidates[0]
    } else {
        candidates[1]
    }
}

/// Options of the nonlinear least-squares fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlsOptions {
    /// Stop when the step is below this, m.
    pub step_tolerance_m: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl Default for NlsOptions {
    fn default() -> Self {
        Self {
            step_tolerance_m: 1e-12,
            max_iterations: 100,
        }
    }
}

/// A position fix with its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// Estimated sender position, m.
    pub position_m: Point3<f64>,
    /// Covariance (7.4) of the position given the stated TOF noise, m^2.
    pub covariance_m2: Matrix3<f64>,
    /// Weighted residual sum of squares `sum ((tof_i - model_i) / sigma_i)^2` (chi-square
    /// with `channels - 3` degrees of freedom if the noise model is right).
    pub chi_square: f64,
    /// RMS of the unweighted TOF residuals, s.
    pub residual_rms_s: f64,
    /// Number of TOF readings used.
    pub channels: usize,
    /// NLS iterations taken.
    pub iterations: usize,
    /// Another local minimum of the chi-square that [`locate`] found from another start
    /// and did not choose, when its chi-square exceeds this fix's by less than
    /// [`AMBIGUOUS_CHI_SQUARE`]: the data cannot tell the two apart (the mirror image about
    /// a nearly flat microphone array, say). `None` from [`nls_fix`].
    pub alternative: Option<AlternativeMinimum>,
}

/// A local minimum of the fix's chi-square other than the chosen one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlternativeMinimum {
    /// Position of the other minimum, m.
    pub position_m: Point3<f64>,
    /// Its chi-square (at least the chosen fix's).
    pub chi_square: f64,
}

/// Chi-square difference below which [`locate`] reports a second minimum
/// ([`Fix::alternative`]): a likelihood ratio of `exp(4 / 2) = 7.4`, the two-sigma level of
/// one parameter.
pub const AMBIGUOUS_CHI_SQUARE: f64 = 4.0;

/// Weighted nonlinear least-squares fix from TOFs (`None`: missing), starting at `initial_m`.
///
/// Minimizes `sum ((tof_i - model(S, M_i)) / sigma_i)^2` with Levenberg-Marquardt (Gauss-Newton
/// steps when they reduce the cost, damped otherwise); `sigma_s` is one standard deviation per
/// microphone (a slice of the microphones' length) or a single value for all (length 1).
/// The covariance is `(J^T Q^-1 J)^-1` at the solution, (7.3)/(7.4) with `Q = diag(sigma^2)`.
pub fn nls_fix(
    mics_m: &[Point3<f64>],
    tofs_s: &[Option<f64>],
    sigma_s: &[f64],
    model: &TofModel,
    initial_m: Point3<f64>,
    options: &NlsOptions,
) -> Result<Fix, AcousticsError> {
    check_lengths(mics_m.len(), tofs_s.len(), "tofs_s")?;
    if sigma_s.len() != 1 {
        check_lengths(mics_m.len(), sigma_s.len(), "sigma_s")?;
    }
    for &s in sigma_s {
        crate::error::positive("sigma_s", s)?;
    }
    model.validate()?;
    for k in 0..3 {
        crate::error::finite("initial position", initial_m[k])?;
    }
    let sig = |i: usize| {
        if sigma_s.len() == 1 {
            sigma_s[0]
        } else {
            sigma_s[i]
        }
    };
    let n = tofs_s
        .iter()
        .filter(|t| t.is_some_and(f64::is_finite))
        .count();
    if n < 3 {
        return Err(AcousticsError::TooFewChannels {
            what: "TOF readings",
            available: n,
            required: 3,
        });
    }
    check_not_collinear(used(mics_m, tofs_s).map(|(m, _)| m), n)?;

    // Normal equations and cost at a point; no allocation.
    let eval = |s: &Point3<f64>| {
        let mut nmat = Matrix3::zeros();
        let mut g = Vector3::zeros();
        let mut cost = 0.0;
        for (i, (m, t)) in mics_m.iter().zip(tofs_s).enumerate() {
            let Some(t) = t.filter(|x| x.is_finite()) else {
                continue;
            };
            let w = 1.0 / (sig(i) * sig(i));
            let r = t - model.tof(s, m);
            let grad = model.gradient(s, m);
            nmat += grad * grad.transpose() * w;
            g += grad * (r * w);
            cost += r * r * w;
        }
        (nmat, g, cost)
    };
    let (nmat, g, cost) = eval(&initial_m);
    let mut at = Descent {
        s: initial_m,
        nmat,
        g,
        cost,
        last_step: f64::INFINITY,
    };
    let (mut iterations, mut converged) =
        damped_descent(&eval, |_, nmat| Some(*nmat), &mut at, options);
    if !converged {
        // Large residuals (gross noise) make Gauss-Newton converge only linearly: go on
        // with Newton steps on the full Hessian of the cost (the Gauss-Newton matrix plus
        // the residual-weighted curvature of the TOFs, by central differences of the
        // gradient), damped as above, which converge quadratically to the minimum.
        let (k, c) = damped_descent(&eval, |s, _| full_hessian(&eval, s), &mut at, options);
        iterations += k;
        converged = c;
    }
    let Descent {
        s,
        nmat,
        cost,
        last_step,
        ..
    } = at;
    let rcond = rcond3(&nmat);
    if !converged && rcond > 1e-12 {
        return Err(AcousticsError::NoConvergence {
            what: "NLS fix",
            iterations,
            last_step,
        });
    }
    if !(rcond > 1e-12) {
        return Err(AcousticsError::Singular {
            what: "NLS fix covariance (sender in the microphone plane?)",
            rcond,
        });
    }
    let cov = nmat.try_inverse().ok_or(AcousticsError::Singular {
        what: "NLS fix covariance",
        rcond,
    })?;
    let mut sq = 0.0;
    for (m, t) in used(mics_m, tofs_s) {
        let r = t - model.tof(&s, m);
        sq += r * r;
    }
    Ok(Fix {
        position_m: s,
        covariance_m2: (cov + cov.transpose()) / 2.0,
        chi_square: cost,
        residual_rms_s: (sq / n as f64).sqrt(),
        channels: n,
        iterations,
        alternative: None,
    })
}

/// Where a descent of [`nls_fix`] stands: the position `s` (m), the Gauss-Newton matrix
/// `nmat = J^T W J` (1/m^2 in TOF-weighted units), the vector `g = J^T W r` and the cost
/// `sum w r^2` there, and the length of the last step taken (m; infinite before the first).
struct Descent {
    s: Point3<f64>,
    nmat: Matrix3<f64>,
    g: Vector3<f64>,
    cost: f64,
    last_step: f64,
}

/// Damped Newton-type descent (Levenberg-Marquardt with Marquardt scaling) of the weighted
/// TOF cost from `at`, which it moves. Each iteration damps the matrix
/// `M = curvature(s, nmat)` as `M + mu diag(max(|M_kk|, 1e-12 |tr M| / 3))` (the floor damps
/// directions the data do not see), solves `(damped) step = g` by Cholesky and takes the step
/// when the cost does not grow or the step is below `options.step_tolerance_m` (then
/// `mu /= 10`, at least 1e-12), else refuses it (`mu *= 10`). A damped matrix that is not
/// positive definite raises `mu` too. It stops converged after a step below the tolerance,
/// or when `mu` passes 1e12 (no descent left: converged if that refused step was below
/// 1 um), and unconverged after `options.max_iterations` or when `curvature` gives `None`.
/// Returns (iterations used, converged). No allocation.
fn damped_descent<E, C>(
    eval: &E,
    curvature: C,
    at: &mut Descent,
    options: &NlsOptions,
) -> (usize, bool)
where
    E: Fn(&Point3<f64>) -> (Matrix3<f64>, Vector3<f64>, f64),
    C: Fn(&Point3<f64>, &Matrix3<f64>) -> Option<Matrix3<f64>>,
{
    let mut mu = 1e-6;
    let mut k = 0;
    while k < options.max_iterations {
        k += 1;
        let Some(m) = curvature(&at.s, &at.nmat) else {
            return (k, false);
        };
        let floor = 1e-12 * m.trace().abs() / 3.0;
        let mut damped = m;
        for j in 0..3 {
            damped[(j, j)] += mu * m[(j, j)].abs().max(floor);
        }
        let Some(chol) = damped.cholesky() else {
            mu *= 10.0;
            if mu > 1e12 {
                return (k, false);
            }
            continue;
        };
        let step = chol.solve(&at.g);
        let trial = at.s + step;
        let (n2, g2, c2) = eval(&trial);
        if c2 <= at.cost || step.norm() < options.step_tolerance_m {
            *at = Descent {
                s: trial,
                nmat: n2,
                g: g2,
                cost: c2,
                last_step: step.norm(),
            };
            mu = (mu / 10.0).max(1e-12);
            if at.last_step < options.step_tolerance_m {
                return (k, true);
            }
        } else {
            mu *= 10.0;
            if mu > 1e12 {
                // No descent left: at a minimum to rounding.
                return (k, step.norm() < 1e-6);
            }
        }
    }
    (k, false)
}

/// Hessian of half the weighted cost at `s`: `-(d g / d s)` with `g = J^T W r` the vector
/// [`nls_fix`]'s normal equations use, by central differences with a step of `1e-6` of the
/// position scale (at least 1 um). `None` unless symmetric positive definite.
fn full_hessian(
    eval: &impl Fn(&Point3<f64>) -> (Matrix3<f64>, Vector3<f64>, f64),
    s: &Point3<f64>,
) -> Option<Matrix3<f64>> {
    let h = 1e-6 * s.coords.norm().max(1.0);
    let mut m = Matrix3::zeros();
    for j in 0..3 {
        let mut e = Vector3::zeros();
        e[j] = h;
        let gp = eval(&(s + e)).1;
        let gm = eval(&(s - e)).1;
        m.set_column(j, &(-(gp - gm) / (2.0 * h)));
    }
    let m = (m + m.transpose()) / 2.0;
    if !m.iter().all(|v| v.is_finite()) || m.cholesky().is_none() {
        return None;
    }
    Some(m)
}

/// The usual pipeline: a linear start ((1.2) for 4+ non-coplanar microphones, else the
/// planar two-solution case with `prior_m` to choose), then [`nls_fix`].
///
/// `prior_m` is needed only when the readings come from coplanar microphones (e.g. 3); it is
/// then also used to pick between the two NLS minima.
///
/// Gross noise can leave the chi-square with several minima, and the linear start near the
/// wrong one. So NLS also starts from the linear fix's mirror image about the microphones'
/// best-fit plane and, when a start fails or the chi-square is implausibly large (beyond
/// `dof + 6 sqrt(2 dof)`), from the microphones' centroid pushed out along the plane's
/// normal on either side by their largest RMS spread. The fix with the smallest
/// chi-square is returned (the linear start's when it is that minimum to 1e-9 relative);
/// with coplanar microphones and a prior, the prior's choice. Another minimum within
/// [`AMBIGUOUS_CHI_SQUARE`] is reported in [`Fix::alternative`].
pub fn locate(
    mics_m: &[Point3<f64>],
    tofs_s: &[Option<f64>],
    sigma_s: &[f64],
    model: &TofModel,
    prior_m: Option<Point3<f64>>,
    options: &NlsOptions,
) -> Result<Fix, AcousticsError> {
    check_lengths(mics_m.len(), tofs_s.len(), "tofs_s")?;
    model.validate()?;
    let n = tofs_s
        .iter()
        .filter(|t| t.is_some_and(f64::is_finite))
        .count();
    if n < 3 {
        return Err(AcousticsError::TooFewChannels {
            what: "TOF readings",
            available: n,
            required: 3,
        });
    }
    // Ranges for the linear start; kept on the stack for up to 16 microphones.
    let mut buf = [None; 16];
    let start = if mics_m.len() <= buf.len() {
        for (i, (m, t)) in mics_m.iter().zip(tofs_s).enumerate() {
            buf[i] = t
                .filter(|x| x.is_finite())
                .map(|t| model.range_estimate_m(t, m));
        }
        linear_start(mics_m, &buf[..mics_m.len()], prior_m)?
    } else {
        let ranges: Vec<Option<f64>> = mics_m
            .iter()
            .zip(tofs_s)
            .map(|(m, t)| {
                t.filter(|x| x.is_finite())
                    .map(|t| model.range_estimate_m(t, m))
            })
            .collect();
        linear_start(mics_m, &ranges, prior_m)?
    };
    let first = nls_fix(mics_m, tofs_s, sigma_s, model, start.position, options);
    let sh = shape(used(mics_m, tofs_s).map(|(m, _)| m));
    let normal = sh.axes.column(0).into_owned();
    let mirror = |p: Point3<f64>| p - normal * (2.0 * normal.dot(&(p - sh.centroid)));
    let dof = n.saturating_sub(3) as f64;
    let large = |f: &Fix| f.chi_square > dof + 6.0 * (2.0 * dof).sqrt();
    // Other starts: the mirror image (or, coplanar, the other planar solution), and the
    // centroid off the plane on both sides when needed.
    let second = start.other.unwrap_or_else(|| mirror(start.position));
    let mut others: [Option<Result<Fix, AcousticsError>>; 3] = [None, None, None];
    others[0] = Some(nls_fix(mics_m, tofs_s, sigma_s, model, second, options));
    let any_failed = first.is_err() || others[0].as_ref().is_some_and(|r| r.is_err());
    let any_large = first.as_ref().is_ok_and(large)
        && others[0]
            .as_ref()
            .is_some_and(|r| r.as_ref().is_ok_and(large));
    if start.other.is_none() && (any_failed || any_large) {
        let off = normal * sh.rms_m[2].max(f64::MIN_POSITIVE);
        others[1] = Some(nls_fix(
            mics_m,
            tofs_s,
            sigma_s,
            model,
            sh.centroid + off,
            options,
        ));
        others[2] = Some(nls_fix(
            mics_m,
            tofs_s,
            sigma_s,
            model,
            sh.centroid - off,
            options,
        ));
    }
    let ok_others = || others.iter().flatten().filter_map(|r| r.as_ref().ok());
    let mut chosen = match (&first, start.other.is_some() && prior_m.is_some()) {
        // Coplanar with a prior: the prior decides, as documented.
        (Ok(f), true) => *f,
        _ => {
            let best = first
                .as_ref()
                .ok()
                .into_iter()
                .chain(ok_others())
                .min_by(|a, b| a.chi_square.total_cmp(&b.chi_square))
                .copied();
            match (best, &first) {
                (Some(b), Ok(f)) if f.chi_square <= b.chi_square * (1.0 + 1e-9) => *f,
                (Some(b), _) => b,
                (None, _) => return first,
            }
        }
    };
    let scale = 1e-6 * chosen.position_m.coords.norm().max(1.0);
    chosen.alternative = first
        .as_ref()
        .ok()
        .into_iter()
        .chain(ok_others())
        .filter(|f| (f.position_m - chosen.position_m).norm() > scale)
        .filter(|f| f.chi_square - chosen.chi_square < AMBIGUOUS_CHI_SQUARE)
        .min_by(|a, b| a.chi_square.total_cmp(&b.chi_square))
        .map(|f| AlternativeMinimum {
            position_m: f.position_m,
            chi_square: f.chi_square.max(chosen.chi_square),
        });
    Ok(chosen)
}

/// A start for [`locate`]: the position, and for coplanar microphones the other planar
/// solution.
struct Start {
    position: Point3<f64>,
    other: Option<Point3<f64>>,
}

fn linear_start(
    mics_m: &[Point3<f64>],
    ranges: &[Option<f64>],
    prior_m: Option<Point3<f64>>,
) -> Result<Start, AcousticsError> {
    match linear_fix(mics_m, ranges) {
        Ok(p) => Ok(Start {
            position: p,
            other: None,
        }),
        Err(AcousticsError::CoplanarPoints { .. })
        | Err(AcousticsError::TooFewChannels { available: 3, .. }) => {
            let sols = planar_fix(mics_m, ranges)?;
            let position = match prior_m {
                Some(p) => choose_by_prior(&sols, &p),
                None if (sols[0] - sols[1]).norm() < 1e-9 => sols[0],
                None => {
                    return Err(AcousticsError::AmbiguousSolution {
                        first: sols[0],
                        second: sols[1],
                    });
                }
            };
            let other = if position == sols[0] {
                sols[1]
            } else {
                sols[0]
            };
            Ok(Start {
                position,
                other: Some(other),
            })
        }
        Err(e) => Err(e),
    }
}

/// The covariance (7.4) of a position fix at `sender_m`, `P_ss = (H^T Q^-1 H)^-1`, for
/// independent TOF noise `sigma_s` per microphone (or one value) and a homogeneous
/// atmosphere, m^2. This is what [`nls_fix`] reports at a noise-free solution.
pub fn position_covariance(
    mics_m: &[Point3<f64>],
    sender_m: &Point3<f64>,
    sigma_s: &[f64],
    sound_speed_m_per_s: f64,
) -> Result<Matrix3<f64>, AcousticsError> {
    if sigma_s.len() != 1 {
        check_lengths(mics_m.len(), sigma_s.len(), "sigma_s")?;
    }
    let mut n = Matrix3::zeros();
    for (i, m) in mics_m.iter().enumerate() {
        let s = if sigma_s.len() == 1 {
            sigma_s[0]
        } else {
            sigma_s[i]
        };
        crate::error::positive("sigma_s", s)?;
        let d = sender_m - m;
        let e = d / d.norm() / sound_speed_m_per_s;
        n += e * e.transpose() / (s * s);
    }
    let rcond = rcond3(&n);
    if !(rcond > 1e-12) {
        return Err(AcousticsError::Singular {
            what: "position covariance (7.4)",
            rcond,
        });
    }
    n.try_inverse().ok_or(AcousticsError::Singular {
        what: "position covariance (7.4)",
        rcond,
    })
}
