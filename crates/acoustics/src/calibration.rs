//! Microphone calibration (Sec. 7.3): microphone positions from TOFs measured with the sender
//! at known positions, by the linear equations (1.2) with the roles of `S` and `M` exchanged;
//! with enough positions also the hardware delay HD and the speed of sound; then a joint
//! weighted nonlinear least-squares refinement that gives the covariance of everything.
//!
//! Model: `tof_ij = |S_j - M_i| / c + HD + noise`, noise independent with standard deviation
//! `sigma` (the average over the thesis's 2-3 minutes per position).
//!
//! Linear stage, per microphone `i` with `d = c (t - HD)`:
//! `|S_j|^2 = 2 S_j^T M_i + c^2 t_ij^2 - 2 c^2 HD t_ij + (c^2 HD^2 - |M_i|^2)`, linear in
//! `M_i`, `e_i = c^2 HD^2 - |M_i|^2`, `a = c^2` and `b = c^2 HD` (the last two shared by all
//! microphones): `4 m + 2` unknowns when both are estimated. Each microphone needs its own 4
//! non-coplanar positions (as the thesis says for known `c` and HD), and all microphones
//! together one more reading per estimated shared unknown: with both estimated, 5 positions
//! seen by every microphone suffice for two or more microphones, 6 for a single one (the
//! joint system's rank is checked).
//!
//! Vertical gradient (Sec. 5.2.2, (7.6)): with [`CalibrationSetup::estimate_gradient`] the
//! model is `tof_ij = |S_j - M_i| [n_r + (1/2) (M_i + S_j - 2 S_r)_z n_grad] + HD + noise`,
//! the inverse-speed atmosphere of [`crate::atmosphere::InverseSpeedModel`] that the filters
//! and `calibrate-robot` use; the refinement estimates `n_grad` (and `n_r` unless the speed
//! of sound is given, then `n_r = 1/c` at the reference height), starting from the linear
//! stage's constant speed. It is identifiable when the sender positions span enough height:
//! their heights' RMS spread about the mean must be at least [`MIN_GRADIENT_HEIGHT_SPREAD_M`]
//! (a gradient's effect on a TOF is `(1/2) d dz n_grad`, the only thing that separates it
//! from `n_r` and the microphone heights), else the calibration is refused; the covariance
//! gives its standard deviation.

use nalgebra::{DMatrix, DVector, Matrix3, Point3};

use crate::atmosphere::InverseSpeedModel;
use crate::error::{AcousticsError, finite, positive};

/// Least RMS spread of the sender positions' heights about their mean for estimating the
/// vertical gradient, m: below it `n_grad` is not separated from `n_r` and the microphone
/// heights (module docs). For scale: a 3 x 3 x 3 grid 0.2 m apart (spread 0.16 m) with
/// 2e-8 s TOFs over 1-2 m rays gives an sd of 1.3e-7 s/m^2 (4 % of a room's 3e-6 s/m^2;
/// tests/calibration_gradient.rs); the sd grows about as 1/spread, and below 5 cm the
/// estimate is refused rather than reported as a number that means little.
pub const MIN_GRADIENT_HEIGHT_SPREAD_M: f64 = 0.05;

/// What the calibration estimates besides the microphone positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationSetup {
    /// Speed of sound: `Some(c)` known (m/s), `None` estimated.
    pub sound_speed_m_per_s: Option<f64>,
    /// Hardware delay: `Some(hd)` known (s), `None` estimated.
    pub hardware_delay_s: Option<f64>,
    /// Standard deviation of one (averaged) TOF, s.
    pub tof_sigma_s: f64,
    /// LM iteration limit.
    pub max_iterations: usize,
    /// Estimate the vertical gradient `n_grad` of the inverse speed (module docs).
    pub estimate_gradient: bool,
    /// The reference point `S_r` of the gradient model (only its height matters); `None`: the
    /// centroid of the sender positions.
    pub gradient_reference_m: Option<Point3<f64>>,
}

impl Default for CalibrationSetup {
    fn default() -> Self {
        Self {
            sound_speed_m_per_s: None,
            hardware_delay_s: None,
            tof_sigma_s: 1e-7,
            max_iterations: 200,
            estimate_gradient: false,
            gradient_reference_m: None,
        }
    }
}

/// The result of a calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Microphone positions, m.
    pub mics_m: Vec<Point3<f64>>,
    /// Covariance of each microphone position, m^2.
    pub mic_covariances_m2: Vec<Matrix3<f64>>,
    /// Speed of sound (estimated or the given one), m/s.
    pub sound_speed_m_per_s: f64,
    /// Its standard deviation (0 when given), m/s.
    pub sound_speed_std_m_per_s: f64,
    /// Hardware delay (estimated or the given one), s.
    pub hardware_delay_s: f64,
    /// Its standard deviation (0 when given), s.
    pub hardware_delay_std_s: f64,
    /// The linear-stage microphone positions, m (before refinement).
    pub linear_mics_m: Vec<Point3<f64>>,
    /// Weighted residual sum of squares.
    pub chi_square: f64,
    /// Degrees of freedom: readings minus unknowns.
    pub degrees_of_freedom: usize,
    /// RMS TOF residual, s.
    pub residual_rms_s: f64,
    /// Full covariance of the parameter vector `(M_1, ..., M_m, [n = 1/c], [HD], [n_grad])`.
    pub covariance: DMatrix<f64>,
    /// The estimated inverse-speed atmosphere with a vertical gradient, when
    /// [`CalibrationSetup::estimate_gradient`]: `n_r` is then `1 / sound_speed_m_per_s`, the
    /// inverse speed at the reference height.
    pub gradient: Option<GradientEstimate>,
}

/// The vertical gradient of a calibration (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradientEstimate {
    /// `n_r`, `n_grad` and the reference point `S_r`.
    pub model: InverseSpeedModel,
    /// Standard deviation of `n_r`, s/m (0 when the speed of sound was given).
    pub n_r_std_s_per_m: f64,
    /// Standard deviation of `n_grad`, s/m^2.
    pub n_grad_std_s_per_m2: f64,
    /// The RMS spread of the sender heights about their mean, m.
    pub height_spread_m: f64,
}

/// Calibrates microphone positions from `tofs_s[j][i]`, the TOF (s, `None` if missing) from the
/// sender at `senders_m[j]` to microphone `i`.
///
/// In steps: the inputs are checked (`check_inputs`) and so is the geometry of the
/// calibration positions (`check_geometry`); the linear stage solves for every microphone
/// and the shared unknowns at once (`linear_stage`); weighted nonlinear least squares refine
/// them (`refine`), and the inverse of their normal matrix is the covariance (`covariance`).
pub fn calibrate(
    senders_m: &[Point3<f64>],
    tofs_s: &[Vec<Option<f64>>],
    setup: &CalibrationSetup,
) -> Result<Calibration, AcousticsError> {
    let m = check_inputs(senders_m, tofs_s, setup)?;
    // Sender geometry: centre for conditioning; must not be coplanar.
    let centre = crate::multilateration::shape(senders_m.iter()).centroid;
    let (z_ref, height_spread_m) = check_geometry(senders_m, tofs_s, m, setup)?;
    let u = Unknowns {
        m,
        est_c: setup.sound_speed_m_per_s.is_none(),
        est_h: setup.hardware_delay_s.is_none(),
        est_g: setup.estimate_gradient,
        c_known: setup.sound_speed_m_per_s.unwrap_or(0.0),
        h_known: setup.hardware_delay_s.unwrap_or(0.0),
        z_ref,
    };
    let n_obs: usize = tofs_s
        .iter()
        .map(|r| r.iter().filter(|t| t.is_some_and(f64::is_finite)).count())
        .sum();
    let (linear_mics, c0, h0) = linear_stage(senders_m, tofs_s, centre, &u, n_obs)?;
    let np = u.parameters();
    if n_obs < np {
        return Err(AcousticsError::TooFewChannels {
            what: "calibration readings in all (3 per microphone and one per estimated speed of sound, hardware delay or gradient)",
            available: n_obs,
            required: np,
        });
    }
    let w = 1.0 / (setup.tof_sigma_s * setup.tof_sigma_s);
    let (theta, jtj, cost) = refine(
        senders_m,
        tofs_s,
        &u,
        Start {
            mics_m: &linear_mics,
            sound_speed_m_per_s: c0,
            hardware_delay_s: h0,
        },
        w,
        setup.max_iterations,
    )?;
    let cov = covariance(jtj, u.est_g)?;
    let (idx_n, idx_h, idx_g) = (u.idx_n(), u.idx_h(), u.idx_g());
    let (c_known, h_known) = (u.c_known, u.h_known);
    let mics_m: Vec<Point3<f64>> = (0..m)
        .map(|i| Point3::new(theta[3 * i], theta[3 * i + 1], theta[3 * i + 2]))
        .collect();
    let mic_covariances_m2 = (0..m)
        .map(|i| cov.fixed_view::<3, 3>(3 * i, 3 * i).into_owned())
        .collect();
    let (c, c_std) = match idx_n {
        Some(k) => (1.0 / theta[k], cov[(k, k)].sqrt() / (theta[k] * theta[k])),
        None => (c_known, 0.0),
    };
    let (hd, hd_std) = match idx_h {
        Some(k) => (theta[k], cov[(k, k)].sqrt()),
        None => (h_known, 0.0),
    };
    let gradient = idx_g.map(|kg| {
        let n_r = idx_n.map_or(1.0 / c_known, |k| theta[k]);
        let reference_m = setup
            .gradient_reference_m
            .unwrap_or(Point3::new(centre.x, centre.y, z_ref));
        GradientEstimate {
            model: InverseSpeedModel {
                reference_m,
                n_r_s_per_m: n_r,
                n_grad_s_per_m2: theta[kg],
            },
            n_r_std_s_per_m: idx_n.map_or(0.0, |k| cov[(k, k)].sqrt()),
            n_grad_std_s_per_m2: cov[(kg, kg)].sqrt(),
            height_spread_m,
        }
    });
    Ok(Calibration {
        mics_m,
        mic_covariances_m2,
        sound_speed_m_per_s: c,
        sound_speed_std_m_per_s: c_std,
        hardware_delay_s: hd,
        hardware_delay_std_s: hd_std,
        linear_mics_m: linear_mics,
        chi_square: cost,
        degrees_of_freedom: n_obs.saturating_sub(np),
        residual_rms_s: (cost / w / n_obs as f64).sqrt(),
        covariance: cov,
        gradient,
    })
}

/// What a calibration estimates besides the microphone positions, and the values it is given
/// for the rest: the layout of the refinement's parameter vector
/// `theta = (M_1..M_m (m), [n = 1/c (s/m)], [HD (s)], [n_grad (s/m^2)])`.
struct Unknowns {
    /// Number of microphones.
    m: usize,
    /// The speed of sound is estimated (else `c_known`, m/s).
    est_c: bool,
    /// The hardware delay is estimated (else `h_known`, s).
    est_h: bool,
    /// The vertical gradient of the inverse speed is estimated (else 0).
    est_g: bool,
    c_known: f64,
    h_known: f64,
    /// Height of the gradient's reference point, m.
    z_ref: f64,
}

impl Unknowns {
    /// Length of `theta`.
    fn parameters(&self) -> usize {
        3 * self.m + usize::from(self.est_c) + usize::from(self.est_h) + usize::from(self.est_g)
    }
    /// Index of `n` in `theta`.
    fn idx_n(&self) -> Option<usize> {
        self.est_c.then_some(3 * self.m)
    }
    /// Index of `HD` in `theta`.
    fn idx_h(&self) -> Option<usize> {
        self.est_h.then_some(3 * self.m + usize::from(self.est_c))
    }
    /// Index of `n_grad` in `theta`.
    fn idx_g(&self) -> Option<usize> {
        self.est_g
            .then_some(3 * self.m + usize::from(self.est_c) + usize::from(self.est_h))
    }
}

/// The starting point of the refinement: the linear stage's microphones (m), speed of sound
/// (m/s) and hardware delay (s).
struct Start<'a> {
    mics_m: &'a [Point3<f64>],
    sound_speed_m_per_s: f64,
    hardware_delay_s: f64,
}

/// Checks the setup's values and the shape of `tofs_s` (one row per sender, as many columns
/// in every row, at least one); returns the number of microphones.
fn check_inputs(
    senders_m: &[Point3<f64>],
    tofs_s: &[Vec<Option<f64>>],
    setup: &CalibrationSetup,
) -> Result<usize, AcousticsError> {
    positive("tof_sigma_s", setup.tof_sigma_s)?;
    if let Some(c) = setup.sound_speed_m_per_s {
        positive("sound_speed_m_per_s", c)?;
    }
    if let Some(h) = setup.hardware_delay_s {
        finite("hardware_delay_s", h)?;
    }
    if tofs_s.len() != senders_m.len() {
        return Err(AcousticsError::LengthMismatch {
            what: "TOF rows",
            found: tofs_s.len(),
            expected: senders_m.len(),
        });
    }
    let m = tofs_s.first().map_or(0, Vec::len);
    if m == 0 {
        return Err(AcousticsError::TooFewChannels {
            what: "microphones",
            available: 0,
            required: 1,
        });
    }
    for row in tofs_s {
        if row.len() != m {
            return Err(AcousticsError::LengthMismatch {
                what: "TOF row",
                found: row.len(),
                expected: m,
            });
        }
    }
    Ok(m)
}

/// Checks the geometry of the calibration positions: a gradient reference with finite
/// coordinates, enough spread in height when the gradient is estimated, and for every
/// microphone at least 4 positions with a reading that are not coplanar. Returns the height of
/// the gradient's reference (m; the senders' centroid unless given) and the RMS spread of the
/// sender heights (m).
fn check_geometry(
    senders_m: &[Point3<f64>],
    tofs_s: &[Vec<Option<f64>>],
    m: usize,
    setup: &CalibrationSetup,
) -> Result<(f64, f64), AcousticsError> {
    // Per microphone its 4 own unknowns; the shared ones are counted over all readings.
    let required = 4;
    let centre = crate::multilateration::shape(senders_m.iter()).centroid;
    let z_ref = match setup.gradient_reference_m {
        Some(r) => {
            for k in 0..3 {
                finite("gradient_reference_m", r[k])?;
            }
            r.z
        }
        None => centre.z,
    };
    let height_spread_m = {
        let n = senders_m.len().max(1) as f64;
        let mean = senders_m.iter().map(|s| s.z).sum::<f64>() / n;
        (senders_m.iter().map(|s| (s.z - mean).powi(2)).sum::<f64>() / n).sqrt()
    };
    if setup.estimate_gradient && !(height_spread_m >= MIN_GRADIENT_HEIGHT_SPREAD_M) {
        return Err(AcousticsError::OutOfRange {
            name: "sender heights' RMS spread for the gradient (m)",
            value: height_spread_m,
            accepted: ">= 0.05 m (MIN_GRADIENT_HEIGHT_SPREAD_M): spread the calibration positions in height",
        });
    }
    for i in 0..m {
        let rows: Vec<&Point3<f64>> = senders_m
            .iter()
            .zip(tofs_s)
            .filter(|(_, r)| r[i].is_some_and(f64::is_finite))
            .map(|(s, _)| s)
            .collect();
        if rows.len() < required {
            return Err(AcousticsError::TooFewChannels {
                what: "calibration positions with a reading",
                available: rows.len(),
                required,
            });
        }
        let s = crate::multilateration::shape(rows.iter().copied());
        if s.rms_m[0] <= crate::multilateration::DEGENERACY_TOLERANCE * s.rms_m[2] {
            return Err(AcousticsError::CoplanarPoints {
                count: rows.len(),
                thickness_m: s.rms_m[0],
                spread_m: s.rms_m[2],
            });
        }
    }
    Ok((z_ref, height_spread_m))
}

/// The linear stage (joint, with the shared unknowns `a = c^2` and `b = c^2 HD`):
/// `|S|^2 = 2 S.M_i + e_i + a t^2 - 2 b t` for every reading, positions relative to the
/// senders' `centre`, columns scaled, solved by SVD least squares. Returns the microphones (m),
/// the speed of sound (m/s) and the hardware delay (s), the given values where they are not
/// estimated.
fn linear_stage(
    senders_m: &[Point3<f64>],
    tofs_s: &[Vec<Option<f64>>],
    centre: Point3<f64>,
    u: &Unknowns,
    n_obs: usize,
) -> Result<(Vec<Point3<f64>>, f64, f64), AcousticsError> {
    let Unknowns {
        m,
        est_c,
        est_h,
        c_known,
        h_known,
        ..
    } = *u;
    let shared = usize::from(est_c) + usize::from(est_h);
    let n_lin = 4 * m + shared;
    if n_obs < n_lin {
        return Err(AcousticsError::TooFewChannels {
            what: "calibration readings in all (4 per microphone and one per estimated speed of sound or hardware delay)",
            available: n_obs,
            required: n_lin,
        });
    }
    let mut a = DMatrix::<f64>::zeros(n_obs, n_lin);
    let mut y = DVector::<f64>::zeros(n_obs);
    let mut row = 0;
    for (s, r) in senders_m.iter().zip(tofs_s) {
        let sc = s - centre;
        for (i, t) in r.iter().enumerate() {
            let Some(t) = t.filter(|x| x.is_finite()) else {
                continue;
            };
            // |S|^2 = 2 S.M + e_i + [a t^2 - 2 b t]   (terms with known values moved left)
            let mut lhs = sc.norm_squared();
            for k in 0..3 {
                a[(row, 4 * i + k)] = 2.0 * sc[k];
            }
            a[(row, 4 * i + 3)] = 1.0;
            let col = 4 * m;
            match (est_c, est_h) {
                (true, true) => {
                    a[(row, col)] = t * t;
                    a[(row, col + 1)] = -2.0 * t;
                }
                (true, false) => {
                    a[(row, col)] = (t - h_known).powi(2);
                }
                (false, true) => {
                    // c known: |S|^2 - c^2 t^2 = 2 S.M + e - 2 c^2 HD t
                    lhs -= c_known * c_known * t * t;
                    a[(row, col)] = -2.0 * c_known * c_known * t;
                }
                (false, false) => {
                    lhs -= (c_known * (t - h_known)).powi(2);
                }
            }
            y[row] = lhs;
            row += 1;
        }
    }
    // Column scaling, then SVD least squares.
    let scales: Vec<f64> = (0..n_lin)
        .map(|j| a.column(j).norm().max(f64::MIN_POSITIVE))
        .collect();
    for (j, sj) in scales.iter().enumerate() {
        a.column_mut(j).scale_mut(1.0 / sj);
    }
    // nalgebra's SVD does not return on a matrix with NaN (3x3 and larger): check first, and
    // bound the iterations.
    let singular = AcousticsError::Singular {
        what: "calibration linear stage",
        rcond: 0.0,
    };
    if a.iter().chain(y.iter()).any(|v| !v.is_finite()) {
        return Err(singular);
    }
    let iterations = 100 * a.ncols().max(10);
    let svd =
        nalgebra::linalg::SVD::try_new(a, true, true, f64::EPSILON, iterations).ok_or(singular)?;
    let sv = &svd.singular_values;
    let rcond = sv.min() / sv.max();
    if !(rcond > 1e-13) {
        return Err(AcousticsError::Singular {
            what: "calibration linear stage",
            rcond: if rcond.is_finite() { rcond } else { 0.0 },
        });
    }
    let mut x = svd.solve(&y, 0.0).map_err(|_| AcousticsError::Singular {
        what: "calibration linear stage",
        rcond,
    })?;
    for (xj, sj) in x.iter_mut().zip(&scales) {
        *xj /= sj;
    }
    let linear_mics: Vec<Point3<f64>> = (0..m)
        .map(|i| centre + nalgebra::Vector3::new(x[4 * i], x[4 * i + 1], x[4 * i + 2]))
        .collect();
    let (c0, h0) = match (est_c, est_h) {
        (true, true) => {
            let aa = x[4 * m];
            if !(aa > 0.0) {
                return Err(AcousticsError::Singular {
                    what: "calibration linear stage (c^2 <= 0)",
                    rcond,
                });
            }
            (aa.sqrt(), x[4 * m + 1] / aa)
        }
        (true, false) => {
            let aa = x[4 * m];
            if !(aa > 0.0) {
                return Err(AcousticsError::Singular {
                    what: "calibration linear stage (c^2 <= 0)",
                    rcond,
                });
            }
            (aa.sqrt(), h_known)
        }
        (false, true) => (c_known, x[4 * m]),
        (false, false) => (c_known, h_known),
    };
    Ok((linear_mics, c0, h0))
}

/// Normal equations of the refinement at `theta` (layout [`Unknowns`]): `J^T W J`, `J^T W r`
/// and the cost `sum w r^2`, with the TOF model `t = n_mean |M_i - S| + HD` where `n_mean` is
/// the mean inverse speed along the ray, (7.6) (`n` without a gradient), and `w` the weight
/// 1/sigma^2 (1/s^2) of every reading.
fn normal_equations(
    theta: &DVector<f64>,
    senders_m: &[Point3<f64>],
    tofs_s: &[Vec<Option<f64>>],
    u: &Unknowns,
    w: f64,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let np = u.parameters();
    let (idx_n, idx_h, idx_g) = (u.idx_n(), u.idx_h(), u.idx_g());
    let (c_known, h_known, z_ref) = (u.c_known, u.h_known, u.z_ref);
    let mut jtj = DMatrix::<f64>::zeros(np, np);
    let mut jtr = DVector::<f64>::zeros(np);
    let mut cost = 0.0;
    let n_inv = idx_n.map_or(1.0 / c_known, |k| theta[k]);
    let hd = idx_h.map_or(h_known, |k| theta[k]);
    let n_grad = idx_g.map_or(0.0, |k| theta[k]);
    let mut g = [0.0f64; 6];
    let mut gi = [0usize; 6];
    for (s, r) in senders_m.iter().zip(tofs_s) {
        for (i, t) in r.iter().enumerate() {
            let Some(t) = t.filter(|x| x.is_finite()) else {
                continue;
            };
            let mi = Point3::new(theta[3 * i], theta[3 * i + 1], theta[3 * i + 2]);
            let dv = mi - s;
            let d = dv.norm();
            // (7.6): the mean inverse speed along the ray; without gradient n_inv.
            let half_height = 0.5 * (mi.z + s.z - 2.0 * z_ref);
            let n_mean = n_inv + half_height * n_grad;
            let res = t - (n_mean * d + hd);
            let mut len = 0;
            for k in 0..3 {
                g[len] = if d > 0.0 { n_mean * dv[k] / d } else { 0.0 };
                if k == 2 {
                    g[len] += 0.5 * d * n_grad;
                }
                gi[len] = 3 * i + k;
                len += 1;
            }
            if let Some(k) = idx_n {
                g[len] = d;
                gi[len] = k;
                len += 1;
            }
            if let Some(k) = idx_h {
                g[len] = 1.0;
                gi[len] = k;
                len += 1;
            }
            if let Some(k) = idx_g {
                g[len] = half_height * d;
                gi[len] = k;
                len += 1;
            }
            for a_ in 0..len {
                jtr[gi[a_]] += g[a_] * res * w;
                for b_ in 0..len {
                    jtj[(gi[a_], gi[b_])] += g[a_] * g[b_] * w;
                }
            }
            cost += res * res * w;
        }
    }
    (jtj, jtr, cost)
}

/// The nonlinear refinement of `theta` (layout [`Unknowns`]) from `start` by
/// Levenberg-Marquardt on the normal equations ([`normal_equations`]), the diagonal scaled by
/// `1 + lambda`; a step is measured in metres (positions as they are, `n`, `HD` and `n_grad`
/// times the starting speed of sound). Returns `theta`, `J^T W J` and the cost at the
/// solution, or [`AcousticsError::NoConvergence`] after `max_iterations`.
fn refine(
    senders_m: &[Point3<f64>],
    tofs_s: &[Vec<Option<f64>>],
    u: &Unknowns,
    start: Start<'_>,
    w: f64,
    max_iterations: usize,
) -> Result<(DVector<f64>, DMatrix<f64>, f64), AcousticsError> {
    let np = u.parameters();
    let (idx_n, idx_h, idx_g) = (u.idx_n(), u.idx_h(), u.idx_g());
    let c0 = start.sound_speed_m_per_s;
    let mut theta = DVector::<f64>::zeros(np);
    for (i, p) in start.mics_m.iter().enumerate() {
        for k in 0..3 {
            theta[3 * i + k] = p[k];
        }
    }
    if let Some(k) = idx_n {
        theta[k] = 1.0 / c0;
    }
    if let Some(k) = idx_h {
        theta[k] = start.hardware_delay_s;
    }
    let normal = |theta: &DVector<f64>| normal_equations(theta, senders_m, tofs_s, u, w);
    let (mut jtj, mut jtr, mut cost) = normal(&theta);
    let mut lambda = 1e-8;
    let mut converged = false;
    let mut last_step = f64::INFINITY;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let mut damped = jtj.clone();
        for k in 0..np {
            damped[(k, k)] *= 1.0 + lambda;
        }
        let Some(chol) = damped.cholesky() else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
            continue;
        };
        let step = chol.solve(&jtr);
        let trial = &theta + &step;
        let (j2, r2, c2) = normal(&trial);
        // step in metres: positions as they are; n (s/m) and HD (s) times c (relative n
        // change, and HD as a range)
        let mut rel = 0.0f64;
        for k in 0..np {
            // n_grad (s/m^2) times c and 1 m of height: the relative n change per metre
            let scale = if Some(k) == idx_n || Some(k) == idx_h || Some(k) == idx_g {
                c0
            } else {
                1.0
            };
            rel = rel.max((step[k] * scale).abs());
        }
        if c2 <= cost {
            theta = trial;
            jtj = j2;
            jtr = r2;
            let improvement = cost - c2;
            cost = c2;
            last_step = rel;
            lambda = (lambda / 10.0).max(1e-14);
            if rel < 1e-12 || improvement < 1e-12 * cost.max(1.0) && rel < 1e-9 {
                converged = true;
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                converged = rel < 1e-7;
                break;
            }
        }
    }
    if !converged {
        return Err(AcousticsError::NoConvergence {
            what: "calibration refinement",
            iterations,
            last_step,
        });
    }
    Ok((theta, jtj, cost))
}

/// The covariance of the refined parameters: the inverse of `J^T W J`. With the gradient
/// estimated, a covariance whose diagonal is not positive and finite means the data do not
/// separate the gradient from the speed of sound and the microphone heights: an error.
fn covariance(jtj: DMatrix<f64>, est_g: bool) -> Result<DMatrix<f64>, AcousticsError> {
    let np = jtj.nrows();
    let cov = jtj.try_inverse().ok_or(AcousticsError::Singular {
        what: if est_g {
            "calibration covariance (the gradient is not separated from the speed of sound and \
             the microphone heights: spread the sender positions in height)"
        } else {
            "calibration covariance"
        },
        rcond: 0.0,
    })?;
    if est_g {
        // A gradient the data cannot separate shows as a covariance that is not positive.
        let bad = (0..np).any(|k| !(cov[(k, k)] > 0.0 && cov[(k, k)].is_finite()));
        if bad {
            return Err(AcousticsError::Singular {
                what: "calibration covariance (the gradient is not separated from the speed of \
                       sound and the microphone heights: spread the sender positions in height)",
                rcond: 0.0,
            });
        }
    }
    Ok(cov)
}
