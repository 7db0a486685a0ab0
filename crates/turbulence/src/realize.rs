//! Noise realization for the simulator (thesis Sec. 8.1.3, Table 8.3).
//!
//! The method of Sec. 8.1.3: the desired sender path is sampled at N_z virtual static
//! senders; with the N_r reference senders and N_m microphones these form
//! N_ch = (N_z + N_r) N_m static channels. Their spatial covariance P_νν comes from (6.10),
//! a factor X_cor with X_cor X_cor^T = P_νν (Cholesky; an eigen-factor if P_νν is only
//! semidefinite), and N_ch independent unit-STD Markov processes y(k) at the coarse period
//! give ν(k) = X_cor y(k). The moving sender's noise at coarse time k interpolates linearly
//! between the two virtual senders that bracket the sender's position on the path; the final
//! noise is a low-pass (Lanczos, a = 4) resampling of the coarse series at any time.
//! Reference senders are channels of their own. White components: receiver background
//! (constant STD) and reverberation (STD proportional to the sender-microphone distance).
//!
//! P_νν is the exact (6.10) by default. [`RealizationCovariance::AppendixAPerMicrophone`]
//! builds it instead with the thesis's closed form of App. A for channels sharing a
//! microphone (the per-microphone arrangement is ours): a reading under which Table 8.4's
//! compensated values lie inside our seed spread, see that variant.

use nalgebra::{DMatrix, DVector, Point3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{TurbulenceError, non_negative, positive};
use crate::rng::{Purpose, stream};
use crate::space::{Ray, SpaceKernel, SpaceModel};
use crate::time::{GaussMarkov, psd_sqrt};

/// A noise parameter set of Table 8.3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSet {
    /// Name (`NC1`, `NC2`).
    pub name: &'static str,
    /// Seed n1 (the thesis's MATLAB seed, used here as the ChaCha seed: the streams differ
    /// from MATLAB's, the statistics do not).
    pub seed: u64,
    /// Receiver background noise STD n2, s.
    pub background_std_s: f64,
    /// Reverberation noise STD at 1 m n3, s (proportional to distance).
    pub reverberation_std_at_1m_s: f64,
    /// Turbulence STD at 1 m n4, s.
    pub turbulence_std_at_1m_s: f64,
    /// Spatial correlation constant n5, m (read as D1 of the exponential kernel (6.6)).
    pub correlation_distance_m: f64,
}

impl NoiseSet {
    /// NC1 of Table 8.3: seed 0, 0.02 us, 0.02 us, 0.29 us, 600 mm.
    pub const NC1: NoiseSet = NoiseSet {
        name: "NC1",
        seed: 0,
        background_std_s: 0.02e-6,
        reverberation_std_at_1m_s: 0.02e-6,
        turbulence_std_at_1m_s: 0.29e-6,
        correlation_distance_m: 0.6,
    };
    /// NC2 of Table 8.3: as NC1 with seed 2e9.
    pub const NC2: NoiseSet = NoiseSet {
        name: "NC2",
        seed: 2_000_000_000,
        ..Self::NC1
    };

    /// The preset of the given name (case-insensitive `nc1`, `nc2`).
    pub fn by_name(name: &str) -> Option<NoiseSet> {
        match name.to_ascii_lowercase().as_str() {
            "nc1" => Some(Self::NC1),
            "nc2" => Some(Self::NC2),
            _ => None,
        }
    }
    /// The space model: exponential kernel with D1 = n5, 1 m STD n4.
    pub fn space_model(&self) -> Result<SpaceModel, TurbulenceError> {
        SpaceModel::new(
            SpaceKernel::exponential(self.correlation_distance_m)?,
            self.turbulence_std_at_1m_s,
        )
    }
    /// The white components.
    pub fn white_noise(&self) -> Result<WhiteNoise, TurbulenceError> {
        WhiteNoise::new(self.background_std_s, self.reverberation_std_at_1m_s)
    }
    /// The realization configuration of the thesis: this space model, the 3rd-order time
    /// model of Sec. 6.2.1, a 5 Hz coarse grid (Sec. 8.1.3 item 6).
    pub fn realization_config(&self) -> Result<RealizationConfig, TurbulenceError> {
        RealizationConfig::new(
            self.space_model()?,
            GaussMarkov::thesis_third_order(1.0)?,
            0.2,
        )
    }
}

/// White TOF noise: receiver background of constant STD and reverberation with STD
/// proportional to the sender-microphone distance (Sec. 8.1.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhiteNoise {
    background_std_s: f64,
    reverberation_std_at_1m_s: f64,
}

impl WhiteNoise {
    /// Background STD (s) and reverberation STD at 1 m (s), both >= 0.
    pub fn new(
        background_std_s: f64,
        reverberation_std_at_1m_s: f64,
    ) -> Result<Self, TurbulenceError> {
        non_negative("background_std_s", background_std_s)?;
        non_negative("reverberation_std_at_1m_s", reverberation_std_at_1m_s)?;
        Ok(Self {
            background_std_s,
            reverberation_std_at_1m_s,
        })
    }
    /// Total white STD at distance `distance_m`, s.
    pub fn std_s(&self, distance_m: f64) -> f64 {
        self.background_std_s
            .hypot(self.reverberation_std_at_1m_s * distance_m)
    }
    /// One sample (s) at distance `distance_m`, from the caller's stream (see [`crate::rng`]).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, distance_m: f64) -> f64 {
        let a: f64 = StandardNormal.sample(rng);
        let b: f64 = StandardNormal.sample(rng);
        self.background_std_s * a + self.reverberation_std_at_1m_s * distance_m * b
    }
}

/// How the channel covariance P_νν of a realization is evaluated (Sec. 8.1.3 item 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum RealizationCovariance {
    /// (6.10) by quadrature for every pair of channels (the model itself).
    #[default]
    Exact,
    /// App. A's closed form (the 2-norm replaced by the mean of the 1- and ∞-norms) for
    /// channels sharing a microphone, and channels of different microphones uncorrelated.
    ///
    /// App. A is the thesis's own closed form for the covariances of rays sharing an
    /// endpoint (it proposes it for the real-time compensation gains; Sec. 8.1.3 says P_νν
    /// solves (6.10) per element, without saying how). Mixed with the exact integral for the
    /// other pairs, the 39-channel matrix of the circle simulations is indefinite (smallest
    /// eigenvalue -6 % of the largest variance), so it cannot be Cholesky-factored; one block
    /// per microphone, with channels of different microphones uncorrelated, is positive
    /// definite. That arrangement is ours, not the thesis's. App. A underestimates the
    /// covariance of rays sharing a microphone at small angles (0.96 of the exact value at
    /// 11 degrees), which matters where the correlation is near 1: the ideal compensation
    /// residual sqrt(1 - C_r^2) of a sender 0.2 m from the reference, displaced across the
    /// microphone's line of sight, rises from 0.32 to 0.41. With this realization the thesis's
    /// compensated Table 8.4 values lie inside the spread of our seeds (21 of 21 over 300
    /// seeds; with [`Self::Exact`] 17 of 21). The regular errors and the per-microphone
    /// compensation (which uses only the same microphone's reference channels) do not depend
    /// on the cross-microphone correlation in the thesis's geometry. Exponential kernel only.
    AppendixAPerMicrophone,
}

impl RealizationCovariance {
    /// The name used in scenario files, on the command line and in summaries (`exact`,
    /// `appendix-a`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::AppendixAPerMicrophone => "appendix-a",
        }
    }
}

/// Space model, time model and coarse period of a realization.
#[derive(Debug, Clone, PartialEq)]
pub struct RealizationConfig {
    space: SpaceModel,
    time: GaussMarkov,
    coarse_period_s: f64,
    covariance: RealizationCovariance,
    /// The kernel the channel covariances are evaluated with (App. A's for
    /// [`RealizationCovariance::AppendixAPerMicrophone`]).
    channel_kernel: SpaceKernel,
}

impl RealizationConfig {
    /// `time` is rescaled to unit STD (the space model sets the level); `coarse_period_s` > 0.
    pub fn new(
        space: SpaceModel,
        time: GaussMarkov,
        coarse_period_s: f64,
    ) -> Result<Self, TurbulenceError> {
        positive("coarse_period_s", coarse_period_s)?;
        // Exact means the quadrature of (6.10), whatever evaluation `space`'s kernel carries.
        Ok(Self {
            channel_kernel: space
                .kernel()
                .with_evaluation(crate::space::PiiEvaluation::Exact)?,
            space,
            time: time.with_std(1.0)?,
            coarse_period_s,
            covariance: RealizationCovariance::Exact,
        })
    }

    /// The same configuration with the channel covariance evaluated as `covariance`.
    ///
    /// # Errors
    /// [`RealizationCovariance::AppendixAPerMicrophone`] with a Gaussian kernel (App. A is
    /// derived for the exponential kernel (6.6)).
    pub fn with_covariance(
        mut self,
        covariance: RealizationCovariance,
    ) -> Result<Self, TurbulenceError> {
        self.channel_kernel = match covariance {
            RealizationCovariance::Exact => self
                .space
                .kernel()
                .with_evaluation(crate::space::PiiEvaluation::Exact)?,
            RealizationCovariance::AppendixAPerMicrophone => self
                .space
                .kernel()
                .with_evaluation(crate::space::PiiEvaluation::AppendixA)?,
        };
        self.covariance = covariance;
        Ok(self)
    }

    /// How the channel covariance is evaluated.
    pub fn covariance(&self) -> RealizationCovariance {
        self.covariance
    }

    /// Covariance of the turbulence noise of two static channels, s^2.
    pub fn channel_covariance_s2(&self, a: &Ray, b: &Ray) -> f64 {
        if self.covariance == RealizationCovariance::AppendixAPerMicrophone
            && a.microphone != b.microphone
        {
            return 0.0;
        }
        self.space.amplitude_s2_per_m2() * crate::space::p_ii(&self.channel_kernel, a, b)
    }

    /// The channel covariance matrix P_νν of `rays`, s^2.
    pub fn channel_covariance_matrix_s2(&self, rays: &[Ray]) -> DMatrix<f64> {
        match self.covariance {
            RealizationCovariance::Exact => {
                crate::space::covariance_matrix(&self.channel_kernel, rays)
                    * self.space.amplitude_s2_per_m2()
            }
            RealizationCovariance::AppendixAPerMicrophone => {
                let n = rays.len();
                let mut p = DMatrix::zeros(n, n);
                for i in 0..n {
                    for j in i..n {
                        let v = self.channel_covariance_s2(&rays[i], &rays[j]);
                        p[(i, j)] = v;
                        p[(j, i)] = v;
                    }
                }
                p
            }
        }
    }
    /// The space model.
    pub fn space(&self) -> &SpaceModel {
        &self.space
    }
    /// The time model (unit STD).
    pub fn time(&self) -> &GaussMarkov {
        &self.time
    }
    /// Coarse period, s.
    pub fn coarse_period_s(&self) -> f64 {
        self.coarse_period_s
    }
}

/// Realizes `n_steps` coarse samples of the turbulence noise of static `rays` (rows = time,
/// columns = rays, s): ν(k) = X_cor y(k), Sec. 8.1.3 items 3-4. Channel j uses the random
/// streams (seed, Turbulence, j) and (seed, TurbulenceInitialState, j); processes start in
/// their stationary distribution.
pub fn realize_static(
    config: &RealizationConfig,
    rays: &[Ray],
    n_steps: usize,
    seed: u64,
) -> Result<DMatrix<f64>, TurbulenceError> {
    let p = config.channel_covariance_matrix_s2(rays);
    let x = factor(&p)?;
    let y = unit_processes(config, rays.len(), n_steps, seed)?;
    Ok(y * x.transpose())
}

/// `n` independent unit-STD Markov processes (columns) over `n_steps` coarse steps (rows),
/// each from its own streams, started in the stationary distribution.
fn unit_processes(
    config: &RealizationConfig,
    n: usize,
    n_steps: usize,
    seed: u64,
) -> Result<DMatrix<f64>, TurbulenceError> {
    let disc = config.time.discretize(config.coarse_period_s)?;
    let mut out = DMatrix::zeros(n_steps, n);
    for j in 0..n {
        let mut rng = stream(seed, Purpose::Turbulence, j as u64);
        let mut state =
            disc.stationary_state(&mut stream(seed, Purpose::TurbulenceInitialState, j as u64));
        for k in 0..n_steps {
            out[(k, j)] = if k == 0 {
                disc.output(&state)
            } else {
                disc.step(&mut state, &mut rng)
            };
        }
    }
    Ok(out)
}

/// X with X X^T = P: Cholesky if positive definite, else a symmetric eigen-factor.
fn factor(p: &DMatrix<f64>) -> Result<DMatrix<f64>, TurbulenceError> {
    if let Some(ch) = p.clone().cholesky() {
        return Ok(ch.l());
    }
    let min = p.clone().symmetric_eigen().eigenvalues.min();
    if min < -1e-9 * p.diagonal().max().abs() {
        return Err(TurbulenceError::NotPositiveSemiDefinite {
            what: "channel covariance P_vv",
            min_eigenvalue: min,
        });
    }
    Ok(psd_sqrt(p))
}

/// The virtual static senders along the sender path (Sec. 8.1.3 item 2): a polyline, open
/// or closed.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualPath {
    points: Vec<Point3<f64>>,
    closed: bool,
}

impl VirtualPath {
    /// A polyline through `points` (at least 1), closed back to the first point if `closed`.
    pub fn new(points: Vec<Point3<f64>>, closed: bool) -> Result<Self, TurbulenceError> {
        if points.is_empty() {
            return Err(TurbulenceError::DimensionMismatch {
                what: "virtual senders",
                expected: 1,
                got: 0,
            });
        }
        Ok(Self { points, closed })
    }
    /// `count` (>= 3) equally spaced points on the circle of `radius_m` about `centre` in the
    /// plane z = centre.z, the first at angle `phase_rad` from +x (thesis: 12, Sec. 8.1.3).
    pub fn circle(
        centre: Point3<f64>,
        radius_m: f64,
        count: usize,
        phase_rad: f64,
    ) -> Result<Self, TurbulenceError> {
        positive("radius_m", radius_m)?;
        if count < 3 {
            return Err(TurbulenceError::DimensionMismatch {
                what: "virtual senders on a circle (at least)",
                expected: 3,
                got: count,
            });
        }
        let points = (0..count)
            .map(|k| {
                let a = phase_rad + 2.0 * std::f64::consts::PI * k as f64 / count as f64;
                centre + nalgebra::Vector3::new(radius_m * a.cos(), radius_m * a.sin(), 0.0)
            })
            .collect();
        Ok(Self {
            points,
            closed: true,
        })
    }
    /// Points every `spacing_m` (> 0) of arc length along `trajectory` over [0, `duration_s`]
    /// (sampled at 1 ms to measure arc length), for arbitrary open paths. Revisited places
    /// give coincident virtual senders, which the realization handles (semidefinite P_νν).
    pub fn along_trajectory<F: Fn(f64) -> Point3<f64>>(
        trajectory: F,
        duration_s: f64,
        spacing_m: f64,
    ) -> Result<Self, TurbulenceError> {
        positive("duration_s", duration_s)?;
        positive("spacing_m", spacing_m)?;
        let steps = (duration_s / 1e-3).ceil().max(1.0) as usize;
        let mut pts = vec![trajectory(0.0)];
        let mut since = 0.0;
        let mut prev = pts[0];
        for i in 1..=steps {
            let p = trajectory(duration_s * i as f64 / steps as f64);
            since += (p - prev).norm();
            prev = p;
            if since >= spacing_m {
                pts.push(p);
                since = 0.0;
            }
        }
        if since > 0.0 {
            pts.push(prev);
        }
        Self::new(pts, false)
    }
    /// A net of virtual senders covering the places `trajectory` visits over
    /// [0, `duration_s`]: a visited point becomes a virtual sender when it is at least
    /// `spacing_m` (> 0) from all others (sampled at 1 ms). For [`Interpolation::Kriging`],
    /// which needs no ordering, on paths that revisit places; the polyline order (first
    /// visit) is not meaningful for [`Interpolation::Linear`].
    pub fn covering<F: Fn(f64) -> Point3<f64>>(
        trajectory: F,
        duration_s: f64,
        spacing_m: f64,
    ) -> Result<Self, TurbulenceError> {
        positive("duration_s", duration_s)?;
        positive("spacing_m", spacing_m)?;
        let steps = (duration_s / 1e-3).ceil().max(1.0) as usize;
        let mut pts = vec![trajectory(0.0)];
        let mut checked = pts[0];
        let s2 = spacing_m * spacing_m;
        for i in 1..=steps {
            let p = trajectory(duration_s * i as f64 / steps as f64);
            // Only look again once the sender has moved a quarter spacing.
            if (p - checked).norm_squared() < s2 / 16.0 {
                continue;
            }
            checked = p;
            if pts.iter().all(|q| (q - p).norm_squared() >= s2) {
                pts.push(p);
            }
        }
        Self::new(pts, false)
    }
    /// The virtual sender positions, m.
    pub fn points(&self) -> &[Point3<f64>] {
        &self.points
    }
    /// Whether the polyline closes.
    pub fn is_closed(&self) -> bool {
        self.closed
    }
    /// The segment nearest to `p`: (index a, index b, fraction from a to b in [0, 1]).
    pub fn locate(&self, p: &Point3<f64>) -> (usize, usize, f64) {
        let n = self.points.len();
        if n == 1 {
            return (0, 0, 0.0);
        }
        let segs = if self.closed { n } else { n - 1 };
        let mut best = (0, 1, 0.0, f64::INFINITY);
        for i in 0..segs {
            let j = (i + 1) % n;
            let (a, b) = (self.points[i], self.points[j]);
            let ab = b - a;
            let l2 = ab.norm_squared();
            let f = if l2 > 0.0 {
                ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + ab * f - p).norm_squared();
            if d < best.3 {
                best = (i, j, f, d);
            }
        }
        (best.0, best.1, best.2)
    }
}

/// How well linear interpolation between virtual senders reproduces the model at one place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterpolationFidelity {
    /// Variance of the interpolated noise over the model variance of the true ray.
    pub variance_ratio: f64,
    /// Correlation between the interpolated noise and the true ray's noise under the model.
    pub correlation_with_true: f64,
}

/// Covariance check of the interpolation of Sec. 8.1.3 item 5 for a sender at `position`
/// and microphone `mic`: exact under the model (from (6.10)), no sampling involved.
pub fn interpolation_fidelity(
    kernel: &SpaceKernel,
    path: &VirtualPath,
    mic: &Point3<f64>,
    position: &Point3<f64>,
) -> InterpolationFidelity {
    use crate::space::p_ii;
    let (a, b, f) = path.locate(position);
    let ra = Ray::new(path.points[a], *mic);
    let rb = Ray::new(path.points[b], *mic);
    let rt = Ray::new(*position, *mic);
    let (wa, wb) = (1.0 - f, f);
    let var_i = wa * wa * p_ii(kernel, &ra, &ra)
        + wb * wb * p_ii(kernel, &rb, &rb)
        + 2.0 * wa * wb * p_ii(kernel, &ra, &rb);
    let var_t = p_ii(kernel, &rt, &rt);
    let cov = wa * p_ii(kernel, &ra, &rt) + wb * p_ii(kernel, &rb, &rt);
    InterpolationFidelity {
        variance_ratio: var_i / var_t,
        correlation_with_true: cov / (var_i * var_t).sqrt(),
    }
}

/// How the moving sender's noise is obtained from the channels of the virtual senders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Interpolation {
    /// Linear interpolation between the two virtual senders bracketing the sender's
    /// position on the path (thesis Sec. 8.1.3 item 5). Loses a little variance between
    /// virtual senders (1.6 % at worst on TC1 with 12 senders).
    Linear,
    /// Best linear prediction (simple kriging) of the sender's actual ray noise from the
    /// channels of the `neighbours` virtual senders nearest to it and of all reference
    /// senders (all microphones): η = p^T P_sub^-1 ν_sub, with p the model covariances
    /// (6.10) between the actual ray and those channels.
    ///
    /// This is the conditional mean, not an exact realization of the model: a conditional
    /// simulation would add an independent residual of variance
    /// var_model - p^T P_sub^-1 p, and this one does not. Its covariance with every channel
    /// it uses (the reference channels included) is the model's, and it has the model's
    /// time correlation, but its variance falls short of the model's by that prediction
    /// variance everywhere except at a virtual sender (where it returns that channel). The
    /// shortfall is computed from the model, no sampling involved, and reported by
    /// [`PathNoise::min_variance_ratio`]. Measured, in the test
    /// `kriging_interpolation_reproduces_the_model_on_arbitrary_paths` (tests/realize.rs):
    /// 0.9971 on TC1 with 12 virtual senders and the reference at the circle centre (0.29 %
    /// short; linear interpolation 0.9838, 1.6 % short), and 0.9966 (0.34 % short) on an
    /// open figure-eight path with a virtual sender every 5 cm and 8 neighbours. That test
    /// asserts that the ratio never exceeds 1 and that the shortfall is under a quarter of
    /// linear interpolation's. Its sampled variance checks (4 sd = 7 % and 31 %) cannot
    /// resolve 0.3 %. `kriged_noise_of_a_sender_between_virtual_senders_has_the_predicted_variance`
    /// checks that the realized variance matches this reduced prediction, not the model's,
    /// within sampling error.
    ///
    /// It needs no ordering of the virtual senders, so it serves any path: use
    /// [`VirtualPath::covering`] for paths that revisit places. Each coarse step while the
    /// sender moves costs (neighbours + N_r) N_m^2 P_II evaluations. The neighbour set changes
    /// as the sender moves, which puts small steps in the coarse series; the resampling
    /// smooths them.
    Kriging {
        /// Number of nearest virtual senders used (>= 1).
        neighbours: usize,
    },
}

/// (position, channel indices, per-microphone weights, per-microphone variance ratios).
type KrigingWeights = (Point3<f64>, Vec<usize>, Vec<DVector<f64>>, Vec<f64>);

/// Kriging weights for a sender at `pos`: channels of the nearest `neighbours` virtual
/// senders and all references (all microphones), weights per microphone, variance ratios.
#[allow(clippy::too_many_arguments)]
fn kriging_weights(
    config: &RealizationConfig,
    p: &DMatrix<f64>,
    rays: &[Ray],
    path: &VirtualPath,
    n_refs: usize,
    mics: &[Point3<f64>],
    pos: &Point3<f64>,
    neighbours: usize,
) -> Result<KrigingWeights, TurbulenceError> {
    let nm = mics.len();
    let nz = path.points.len();
    let mut order: Vec<usize> = (0..nz).collect();
    order.sort_by(|&a, &b| {
        (path.points[a] - pos)
            .norm_squared()
            .total_cmp(&(path.points[b] - pos).norm_squared())
    });
    order.truncate(neighbours.clamp(1, nz));
    order.sort_unstable();
    let senders = order.into_iter().chain(nz..nz + n_refs);
    let channels: Vec<usize> = senders
        .flat_map(|s| (0..nm).map(move |l| s * nm + l))
        .collect();
    let n = channels.len();
    let sub = DMatrix::from_fn(n, n, |i, j| p[(channels[i], channels[j])]);
    let scale = sub.diagonal().max();
    let mut load = 0.0;
    let mut chol = None;
    for _ in 0..6 {
        if let Some(c) = (&sub + DMatrix::identity(n, n) * load).cholesky() {
            chol = Some(c);
            break;
        }
        load = if load == 0.0 {
            1e-13 * scale
        } else {
            load * 100.0
        };
    }
    let chol = chol.ok_or(TurbulenceError::NotPositiveSemiDefinite {
        what: "kriging channel covariance",
        min_eigenvalue: sub.clone().symmetric_eigen().eigenvalues.min(),
    })?;
    let mut weights = Vec::with_capacity(nm);
    let mut ratios = Vec::with_capacity(nm);
    for m in mics {
        let ray = Ray::new(*pos, *m);
        let var = config.channel_covariance_s2(&ray, &ray);
        let pv = DVector::from_iterator(
            n,
            channels
                .iter()
                .map(|&j| config.channel_covariance_s2(&ray, &rays[j])),
        );
        let w = chol.solve(&pv);
        ratios.push(if var > 0.0 { w.dot(&pv) / var } else { 1.0 });
        weights.push(w);
    }
    Ok((*pos, channels, weights, ratios))
}

/// Half-width of the Lanczos resampling kernel, in coarse samples.
const LANCZOS_A: i64 = 4;

/// A realized noise for a moving sender and static reference senders (Sec. 8.1.3): coarse
/// series per microphone, resampled on demand at any time in [0, duration].
#[derive(Debug, Clone, PartialEq)]
pub struct PathNoise {
    n_mics: usize,
    n_refs: usize,
    coarse_period_s: f64,
    duration_s: f64,
    /// Coarse index of row 0 (negative: padding for the resampling kernel).
    first_index: i64,
    n_rows: usize,
    /// Row-major [row][mic], s.
    moving: Vec<f64>,
    /// Row-major [row][ref][mic], s.
    reference: Vec<f64>,
    /// Smallest ratio of realized to model variance of the moving sender's noise over the
    /// coarse grid and microphones.
    min_variance_ratio: f64,
}

impl PathNoise {
    /// Realizes the turbulence noise of the moving sender, whose desired position at time t
    /// (s) is `trajectory(t)`, for microphones `mics` and reference senders `references`,
    /// over [0, `duration_s`], with the virtual senders `path`, from `seed`.
    pub fn realize<F: Fn(f64) -> Point3<f64>>(
        config: &RealizationConfig,
        path: &VirtualPath,
        references: &[Point3<f64>],
        mics: &[Point3<f64>],
        trajectory: F,
        duration_s: f64,
        seed: u64,
    ) -> Result<Self, TurbulenceError> {
        Self::realize_with(
            config,
            path,
            references,
            mics,
            trajectory,
            duration_s,
            seed,
            Interpolation::Linear,
        )
    }

    /// As [`Self::realize`] with a choice of [`Interpolation`].
    #[allow(clippy::too_many_arguments)]
    pub fn realize_with<F: Fn(f64) -> Point3<f64>>(
        config: &RealizationConfig,
        path: &VirtualPath,
        references: &[Point3<f64>],
        mics: &[Point3<f64>],
        trajectory: F,
        duration_s: f64,
        seed: u64,
        interpolation: Interpolation,
    ) -> Result<Self, TurbulenceError> {
        positive("duration_s", duration_s)?;
        if mics.is_empty() {
            return Err(TurbulenceError::DimensionMismatch {
                what: "microphones (at least)",
                expected: 1,
                got: 0,
            });
        }
        let nm = mics.len();
        let nz = path.points.len();
        let nr = references.len();
        let mut rays = Vec::with_capacity((nz + nr) * nm);
        for s in path.points.iter().chain(references) {
            for m in mics {
                rays.push(Ray::new(*s, *m));
            }
        }
        let t = config.coarse_period_s;
        let first_index = -LANCZOS_A;
        let last_index = (duration_s / t).ceil() as i64 + LANCZOS_A + 1;
        let n_rows = (last_index - first_index + 1) as usize;
        let p = config.channel_covariance_matrix_s2(&rays);
        let x = factor(&p)?;
        let y = unit_processes(config, rays.len(), n_rows, seed)?;
        let nu = &y * x.transpose();
        let mut moving = vec![0.0; n_rows * nm];
        let mut reference = vec![0.0; n_rows * nr * nm];
        let mut min_variance_ratio = f64::INFINITY;
        // Kriging weights of the last position (reused while the sender stands still).
        let mut last: Option<KrigingWeights> = None;
        for row in 0..n_rows {
            let time = (first_index + row as i64) as f64 * t;
            let pos = trajectory(time.clamp(0.0, duration_s));
            if let Interpolation::Kriging { neighbours } = interpolation {
                if !matches!(&last, Some((q, ..)) if *q == pos) {
                    last = Some(kriging_weights(
                        config,
                        &p,
                        &rays,
                        path,
                        references.len(),
                        mics,
                        &pos,
                        neighbours,
                    )?);
                }
                let (_, channels, weights, ratios) = last.as_ref().expect("set above");
                for l in 0..nm {
                    moving[row * nm + l] = channels
                        .iter()
                        .zip(weights[l].iter())
                        .map(|(&j, w)| w * nu[(row, j)])
                        .sum();
                    min_variance_ratio = min_variance_ratio.min(ratios[l]);
                }
                for r in 0..nr {
                    for l in 0..nm {
                        reference[(row * nr + r) * nm + l] = nu[(row, (nz + r) * nm + l)];
                    }
                }
                continue;
            }
            let (a, b, f) = path.locate(&pos);
            for (l, m) in mics.iter().enumerate() {
                let (ia, ib) = (a * nm + l, b * nm + l);
                let va = nu[(row, ia)];
                let vb = nu[(row, ib)];
                moving[row * nm + l] = va + (vb - va) * f;
                let ray = Ray::new(pos, *m);
                let var = config.channel_covariance_s2(&ray, &ray);
                let wa = 1.0 - f;
                let vi = wa * wa * p[(ia, ia)] + f * f * p[(ib, ib)] + 2.0 * wa * f * p[(ia, ib)];
                if var > 0.0 {
                    min_variance_ratio = min_variance_ratio.min(vi / var);
                }
            }
            for r in 0..nr {
                for l in 0..nm {
                    reference[(row * nr + r) * nm + l] = nu[(row, (nz + r) * nm + l)];
                }
            }
        }
        Ok(Self {
            n_mics: nm,
            n_refs: nr,
            coarse_period_s: t,
            duration_s,
            first_index,
            n_rows,
            moving,
            reference,
            min_variance_ratio,
        })
    }

    /// Smallest ratio, over the coarse grid and the microphones, of the variance of the
    /// realized moving-sender noise to the model variance (6.10) of the sender's actual ray:
    /// 1 means the realization reproduces the model there; below 1 it lacks variance.
    pub fn min_variance_ratio(&self) -> f64 {
        self.min_variance_ratio
    }

    /// Number of microphones.
    pub fn n_mics(&self) -> usize {
        self.n_mics
    }
    /// Number of reference senders.
    pub fn n_references(&self) -> usize {
        self.n_refs
    }
    /// Duration covered, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }
    /// Coarse period, s.
    pub fn coarse_period_s(&self) -> f64 {
        self.coarse_period_s
    }
    /// The coarse moving-sender noise of microphone `mic` at coarse index k >= 0 (time k T), s.
    pub fn coarse_moving(&self, k: usize, mic: usize) -> f64 {
        self.moving[(k as i64 - self.first_index) as usize * self.n_mics + mic]
    }

    /// The turbulence TOF noise (s) at `time_s` (clamped to [0, duration]) of the moving
    /// sender for each microphone into `moving_out` (len n_mics) and of each reference
    /// sender for each microphone into `reference_out` (len n_refs * n_mics, reference-major),
    /// by Lanczos (a = 4) low-pass resampling of the coarse series. Does not allocate.
    ///
    /// # Panics
    /// If the output slices have the wrong lengths (a programmer error).
    pub fn sample_into(&self, time_s: f64, moving_out: &mut [f64], reference_out: &mut [f64]) {
        assert_eq!(moving_out.len(), self.n_mics, "moving_out length");
        assert_eq!(
            reference_out.len(),
            self.n_refs * self.n_mics,
            "reference_out length"
        );
        let u = time_s.clamp(0.0, self.duration_s) / self.coarse_period_s;
        let k0 = u.floor() as i64;
        let mut w = [0.0_f64; (2 * LANCZOS_A) as usize];
        let mut rows = [0usize; (2 * LANCZOS_A) as usize];
        let mut wsum = 0.0;
        for (i, k) in (k0 - LANCZOS_A + 1..=k0 + LANCZOS_A).enumerate() {
            let x = u - k as f64;
            w[i] = lanczos(x);
            wsum += w[i];
            rows[i] = (k - self.first_index).clamp(0, self.n_rows as i64 - 1) as usize;
        }
        // Normalize the weights so constants are reproduced exactly.
        for wi in &mut w {
            *wi /= wsum;
        }
        moving_out.fill(0.0);
        reference_out.fill(0.0);
        let rm = self.n_refs * self.n_mics;
        for (wi, &row) in w.iter().zip(&rows) {
            for (o, v) in moving_out
                .iter_mut()
                .zip(&self.moving[row * self.n_mics..(row + 1) * self.n_mics])
            {
                *o += wi * v;
            }
            for (o, v) in reference_out
                .iter_mut()
                .zip(&self.reference[row * rm..(row + 1) * rm])
            {
                *o += wi * v;
            }
        }
    }
}

fn lanczos(x: f64) -> f64 {
    let a = LANCZOS_A as f64;
    if x.abs() < 1e-12 {
        1.0
    } else if x.abs() >= a {
        0.0
    } else {
        let px = std::f64::consts::PI * x;
        a * px.sin() * (px / a).sin() / (px * px)
    }
}
