//! Microphone placement (Sec. 7.1): directions from the sender that minimize
//! `J = trace(P_ss)`, `P_ss = (H^T H)^-1` (7.4)-(7.5) with unit, uncorrelated noise and
//! equidistant microphones; optionally constrained to common-mode insensitivity (the unit
//! directions sum to zero, so `(1, ..., 1)^T` is in the null space of `H^T`). Beyond the
//! thesis: microphones on mounting surfaces placed to be best over a whole region or
//! trajectory of sender positions (mean or worst-case `trace(P_ss)`).
//!
//! Parametrization as in the thesis: spherical angles `(phi, theta)` with `(0, 0)` the x axis,
//! `(0, 90 deg)` the z axis, `(90 deg, 0)` the y axis; microphone 1 is fixed on the z axis and
//! microphone 2 in the x-z plane (no loss of generality: `J` is rotation invariant). With the
//! common-mode constraint, the last two directions are determined by the others up to one
//! rotation angle: `h_{m-1}, h_m = r/2 +- sqrt(1 - |r|^2/4) t(psi)`, `r = -sum_{i<m-1} h_i`.

use nalgebra::{Matrix3, Point3, Unit, Vector3};

use crate::error::AcousticsError;
use crate::multilateration::rcond3;
use crate::optimize::{NelderMeadOptions, SplitMix64, nelder_mead};

/// Cost returned for singular geometries (larger than any reachable `J`).
const SINGULAR_COST: f64 = 1e9;

/// `trace((H^T H)^-1)` for the rows `directions` (normalized here), i.e. the thesis's `J` (7.5)
/// for unit noise. `None` if `H^T H` is singular (fewer than 3 independent directions).
pub fn trace_pss(directions: &[Vector3<f64>]) -> Option<f64> {
    let mut n = Matrix3::zeros();
    for d in directions {
        let u = d / d.norm();
        n += u * u.transpose();
    }
    trace_inverse(&n)
}

fn trace_inverse(n: &Matrix3<f64>) -> Option<f64> {
    if !(rcond3(n) > 1e-12) {
        return None;
    }
    n.try_inverse().map(|m| m.trace())
}

/// Unit direction from the thesis's spherical angles (rad).
pub fn direction_from_angles(phi_rad: f64, theta_rad: f64) -> Vector3<f64> {
    Vector3::new(
        theta_rad.cos() * phi_rad.cos(),
        theta_rad.cos() * phi_rad.sin(),
        theta_rad.sin(),
    )
}

/// An optimal set of directions.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// `J = trace(P_ss)` for unit noise (Table 7.1).
    pub cost: f64,
    /// Unit directions from the sender to the microphones.
    pub directions: Vec<Unit<Vector3<f64>>>,
}

impl Placement {
    /// `|sum of directions|`: 0 for a configuration insensitive to a common-mode delay.
    pub fn common_mode_residual(&self) -> f64 {
        self.directions
            .iter()
            .fold(Vector3::zeros(), |a, d| a + d.into_inner())
            .norm()
    }
}

/// Options of the placement searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementOptions {
    /// Number of random starts of Nelder-Mead.
    pub starts: usize,
    /// Seed of the start points.
    pub seed: u64,
    /// Options of each Nelder-Mead run (each run is restarted once from its result).
    pub nelder_mead: NelderMeadOptions,
}

impl Default for PlacementOptions {
    fn default() -> Self {
        Self {
            starts: 40,
            seed: 1990,
            nelder_mead: NelderMeadOptions {
                initial_step: 0.6,
                value_tolerance: 1e-13,
                x_tolerance: 1e-9,
                max_evaluations: 20_000,
            },
        }
    }
}

/// Directions from the parameter vector; returns `(directions, penalty)` where the penalty is
/// positive when the common-mode closure is infeasible (|r| > 2).
fn directions_from_params(
    count: usize,
    common_mode: bool,
    p: &[f64],
    out: &mut Vec<Vector3<f64>>,
) -> f64 {
    out.clear();
    let free = if common_mode { count - 2 } else { count };
    out.push(Vector3::z());
    if free >= 2 {
        out.push(direction_from_angles(0.0, p[0]));
    }
    for i in 2..free {
        out.push(direction_from_angles(
            p[1 + 2 * (i - 2)],
            p[2 + 2 * (i - 2)],
        ));
    }
    if !common_mode {
        return 0.0;
    }
    let psi = p[p.len() - 1];
    let r: Vector3<f64> = -out.iter().fold(Vector3::zeros(), |a, d| a + d);
    let rn = r.norm();
    if rn > 2.0 {
        return rn - 2.0;
    }
    // Orthonormal pair perpendicular to r (any r != 0; r = 0 uses the x-y plane).
    let axis = if rn > 1e-12 { r / rn } else { Vector3::z() };
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = axis.cross(&helper).normalize();
    let e2 = axis.cross(&e1);
    let t = e1 * psi.cos() + e2 * psi.sin();
    let half = (1.0 - rn * rn / 4.0).max(0.0).sqrt();
    out.push(r / 2.0 + t * half);
    out.push(r / 2.0 - t * half);
    0.0
}

fn parameter_count(count: usize, common_mode: bool) -> usize {
    let free = if common_mode { count - 2 } else { count };
    let base = if free >= 2 { 1 + 2 * (free - 2) } else { 0 };
    base + usize::from(common_mode)
}

/// Minimizes `J = trace(P_ss)` over `count >= 3` unit directions (Sec. 7.1, Table 7.1), with
/// Nelder-Mead from `options.starts` random starts; `common_mode` adds the constraint that the
/// directions sum to zero (needs `count >= 4`: three unit vectors summing to zero are coplanar).
///
/// For `count` unconstrained directions `J >= 9 / count` (`trace(H^T H) = count`), reached by
/// any unit-norm tight frame (`H^T H = (count/3) I`).
pub fn optimize_directions(
    count: usize,
    common_mode: bool,
    options: &PlacementOptions,
) -> Result<Placement, AcousticsError> {
    if count < 3 {
        return Err(AcousticsError::TooFewChannels {
            what: "microphones",
            available: count,
            required: 3,
        });
    }
    if common_mode && count < 4 {
        return Err(AcousticsError::OutOfRange {
            name: "count",
            value: count as f64,
            accepted: ">= 4 with the common-mode constraint",
        });
    }
    if count > 64 {
        return Err(AcousticsError::OutOfRange {
            name: "count",
            value: count as f64,
            accepted: "3..=64",
        });
    }
    let np = parameter_count(count, common_mode);
    let mut rng = SplitMix64::new(options.seed);
    let mut dirs = Vec::with_capacity(count);
    let mut cost = |p: &[f64]| {
        let pen = directions_from_params(count, common_mode, p, &mut dirs);
        if pen > 0.0 {
            return SINGULAR_COST * (1.0 + pen);
        }
        trace_pss(&dirs).unwrap_or(SINGULAR_COST)
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    for _ in 0..options.starts.max(1) {
        let x0: Vec<f64> = (0..np)
            .map(|_| (rng.next_f64() * 2.0 - 1.0) * std::f64::consts::PI)
            .collect();
        let mut m = nelder_mead(&mut cost, &x0, &options.nelder_mead);
        let m2 = nelder_mead(
            &mut cost,
            &m.x,
            &NelderMeadOptions {
                initial_step: 0.05,
                ..options.nelder_mead
            },
        );
        if m2.value <= m.value {
            m = m2;
        }
        if best.as_ref().is_none_or(|(v, _)| m.value < *v) {
            best = Some((m.value, m.x));
        }
    }
    let (value, x) = best.expect("at least one start");
    if value >= SINGULAR_COST {
        return Err(AcousticsError::NoConvergence {
            what: "placement search",
            iterations: options.starts,
            last_step: f64::NAN,
        });
    }
    directions_from_params(count, common_mode, &x, &mut dirs);
    Ok(Placement {
        cost: value,
        directions: dirs.iter().map(|d| Unit::new_normalize(*d)).collect(),
    })
}

/// Where a microphone may be mounted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mount {
    /// Anywhere on a sphere (e.g. at a fixed distance from the workspace centre).
    Sphere {
        /// Centre, m.
        center_m: Point3<f64>,
        /// Radius, m.
        radius_m: f64,
    },
    /// On a rectangle `origin + a u + b v`, `|a| <= 1`, `|b| <= 1` (a wall or ceiling patch;
    /// `u`, `v` are the half-edge vectors, m).
    Rectangle {
        /// Centre of the rectangle, m.
        origin_m: Point3<f64>,
        /// First half-edge vector, m.
        half_u_m: Vector3<f64>,
        /// Second half-edge vector, m.
        half_v_m: Vector3<f64>,
    },
    /// A fixed, already installed microphone.
    Fixed(Point3<f64>),
}

impl Mount {
    fn parameters(&self) -> usize {
        match self {
            Mount::Sphere { .. } | Mount::Rectangle { .. } => 2,
            Mount::Fixed(_) => 0,
        }
    }
    fn position(&self, p: &[f64]) -> Point3<f64> {
        match self {
            Mount::Sphere { center_m, radius_m } => {
                center_m + direction_from_angles(p[0], p[1]) * *radius_m
            }
            // sin() maps R onto [-1, 1] smoothly: the search stays unconstrained.
            Mount::Rectangle {
                origin_m,
                half_u_m,
                half_v_m,
            } => origin_m + half_u_m * p[0].sin() + half_v_m * p[1].sin(),
            Mount::Fixed(m) => *m,
        }
    }
}

/// How costs over several sender positions are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aggregate {
    /// Mean of `trace(P_ss)` over the positions.
    Mean,
    /// Largest `trace(P_ss)` over the positions (min-max design).
    Worst,
}

/// Microphone positions optimized over a set of sender positions.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionPlacement {
    /// The aggregated cost (unit noise in range units, m^2 per m^2: dimensionless).
    pub cost: f64,
    /// The microphone positions, m, one per mount.
    pub mics_m: Vec<Point3<f64>>,
    /// `trace(P_ss)` at each sender position.
    pub per_position: Vec<f64>,
}

/// `trace(P_ss)` (unit range noise) at each of `senders_m` for microphones at `mics_m`
/// (directions are not assumed equidistant: `H` rows are the unit directions).
pub fn region_costs(mics_m: &[Point3<f64>], senders_m: &[Point3<f64>]) -> Vec<f64> {
    senders_m
        .iter()
        .map(|s| {
            let mut n = Matrix3::zeros();
            for m in mics_m {
                let d = m - s;
                let l = d.norm();
                if l > 0.0 {
                    let u = d / l;
                    n += u * u.transpose();
                }
            }
            trace_inverse(&n).unwrap_or(SINGULAR_COST)
        })
        .collect()
}

/// Places one microphone per mount so that `trace(P_ss)` aggregated over `senders_m` (a
/// region sampled by points, or a trajectory) is minimal. Beyond the thesis, which optimizes
/// for a single nominal sender position and notes any other position is suboptimal (Sec. 7.1).
///
/// Microphones closer than `min_distance_m` to any sender position are penalized (the
/// transducer needs some range).
pub fn optimize_for_region(
    mounts: &[Mount],
    senders_m: &[Point3<f64>],
    aggregate: Aggregate,
    min_distance_m: f64,
    options: &PlacementOptions,
) -> Result<RegionPlacement, AcousticsError> {
    if mounts.len() < 3 {
        return Err(AcousticsError::TooFewChannels {
            what: "microphone mounts",
            available: mounts.len(),
            required: 3,
        });
    }
    if senders_m.is_empty() {
        return Err(AcousticsError::TooFewChannels {
            what: "sender positions",
            available: 0,
            required: 1,
        });
    }
    let np: usize = mounts.iter().map(Mount::parameters).sum();
    let mut mics = vec![Point3::origin(); mounts.len()];
    let place = |p: &[f64], mics: &mut Vec<Point3<f64>>| {
        let mut k = 0;
        for (i, m) in mounts.iter().enumerate() {
            mics[i] = m.position(&p[k..k + m.parameters()]);
            k += m.parameters();
        }
    };
    let mut cost = |p: &[f64]| {
        place(p, &mut mics);
        let mut acc = 0.0f64;
        for s in senders_m {
            let mut n = Matrix3::zeros();
            let mut penalty = 0.0;
            for m in &mics {
                let d = m - s;
                let l = d.norm();
                if l < min_distance_m {
                    penalty += min_distance_m - l;
                }
                if l > 0.0 {
                    let u = d / l;
                    n += u * u.transpose();
                }
            }
            let c = trace_inverse(&n).unwrap_or(SINGULAR_COST) + SINGULAR_COST * penalty;
            acc = match aggregate {
                Aggregate::Mean => acc + c / senders_m.len() as f64,
                Aggregate::Worst => acc.max(c),
            };
        }
        acc
    };
    let mut rng = SplitMix64::new(options.seed);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for _ in 0..options.starts.max(1) {
        let x0: Vec<f64> = (0..np)
            .map(|_| (rng.next_f64() * 2.0 - 1.0) * std::f64::consts::PI)
            .collect();
        let mut m = nelder_mead(&mut cost, &x0, &options.nelder_mead);
        let m2 = nelder_mead(
            &mut cost,
            &m.x,
            &NelderMeadOptions {
                initial_step: 0.05,
                ..options.nelder_mead
            },
        );
        if m2.value <= m.value {
            m = m2;
        }
        if best.as_ref().is_none_or(|(v, _)| m.value < *v) {
            best = Some((m.value, m.x));
        }
    }
    let (value, x) = best.expect("at least one start");
    let mut mics_out = vec![Point3::origin(); mounts.len()];
    place(&x, &mut mics_out);
    let per_position = region_costs(&mics_out, senders_m);
    Ok(RegionPlacement {
        cost: value,
        mics_m: mics_out,
        per_position,
    })
}
