//! Desired taskspace trajectories `y_d(t)` with velocity and acceleration (thesis Sec. 8.1.1).
//!
//! Every trajectory gives position (m), velocity (m/s) and acceleration (m/s^2) in the base
//! frame at any time `t >= 0` (s), so every block (prefilter, EKF process noise, metrics) can
//! use them. Before `t = 0` every trajectory is at rest at `y_d(0)` (the closed-loop engine's
//! lead-in samples it there; a circle's `phi = alpha t^2 / 2` must not be run backwards).

use nalgebra::{Point3, Vector3};

use crate::error::{Result, SimError};

/// Position, velocity and acceleration of a trajectory at one instant, base frame, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySample {
    /// `y_d`, m.
    pub position: Point3<f64>,
    /// `dy_d/dt`, m/s.
    pub velocity: Vector3<f64>,
    /// `d^2 y_d/dt^2`, m/s^2.
    pub acceleration: Vector3<f64>,
}

impl TrajectorySample {
    fn at_rest(position: Point3<f64>) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }
}

/// A circle in the x-y plane with a constant-angular-acceleration start (thesis Table 8.1).
///
/// `phi(t) = phi0 + alpha t^2 / 2` for `t < Ta` with `alpha = omega0 / Ta`, then
/// `phi0 + omega0 (t - Ta / 2)`; `y_d = c + r (cos phi, sin phi, 0)`. The thesis prints
/// `alpha t^2`, which would make the rate jump to `2 omega0` at `Ta`; docs/reproduction.md reads it
/// as above (continuous rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre `c`, m.
    pub centre: Point3<f64>,
    /// Radius `r`, m.
    pub radius_m: f64,
    /// Final revolution rate `f0`, Hz.
    pub frequency_hz: f64,
    /// Acceleration time `Ta`, s.
    pub acceleration_time_s: f64,
    /// Initial angle `phi0`, rad.
    pub initial_angle_rad: f64,
}

impl Circle {
    /// TC1: c = (500, 149, 0) mm, r = 200 mm, f0 = 0.02 Hz, Ta = 1 s, phi0 = 0 (Table 8.1).
    pub const TC1: Self = Self::table_8_1(0.500, 0.02);
    /// TC2: as TC1 with f0 = 0.004 Hz.
    pub const TC2: Self = Self::table_8_1(0.500, 0.004);
    /// TC3: c = (319, 149, 0) mm, f0 = 0.02 Hz; passes 3 mm from the shoulder singularity.
    pub const TC3: Self = Self::table_8_1(0.319, 0.02);
    /// TC4: as TC1 with f0 = 0.1 Hz.
    pub const TC4: Self = Self::table_8_1(0.500, 0.1);

    const fn table_8_1(centre_x_m: f64, frequency_hz: f64) -> Self {
        Self {
            centre: Point3::new(centre_x_m, 0.149, 0.0),
            radius_m: 0.2,
            frequency_hz,
            acceleration_time_s: 1.0,
            initial_angle_rad: 0.0,
        }
    }

    fn sample(&self, t: f64) -> TrajectorySample {
        let omega0 = std::f64::consts::TAU * self.frequency_hz;
        let ta = self.acceleration_time_s;
        let (phi, rate, angular_acceleration) = if ta > 0.0 && t < ta {
            let alpha = omega0 / ta;
            (
                self.initial_angle_rad + 0.5 * alpha * t * t,
                alpha * t,
                alpha,
            )
        } else {
            (
                self.initial_angle_rad + omega0 * (t - 0.5 * ta),
                omega0,
                0.0,
            )
        };
        let (s, c) = phi.sin_cos();
        let r = self.radius_m;
        TrajectorySample {
            position: self.centre + Vector3::new(r * c, r * s, 0.0),
            velocity: Vector3::new(-r * rate * s, r * rate * c, 0.0),
            acceleration: Vector3::new(
                -r * angular_acceleration * s - r * rate * rate * c,
                r * angular_acceleration * c - r * rate * rate * s,
                0.0,
            ),
        }
    }
}

/// A step from one point to another at `step_time_s` (TS1 of Sec. 8.1.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Position before the step, m.
    pub from: Point3<f64>,
    /// Position from the step on, m.
    pub to: Point3<f64>,
    /// Time of the step, s.
    pub step_time_s: f64,
}

impl Step {
    /// TS1: (400, 149, 0) mm for t < 0.4 s, (400, 149, 200) mm after (Sec. 8.1.1).
    pub const TS1: Self = Self {
        from: Point3::new(0.400, 0.149, 0.0),
        to: Point3::new(0.400, 0.149, 0.200),
        step_time_s: 0.4,
    };
}

/// A straight line between two points with minimum-jerk timing (quintic `s(tau)`, zero
/// velocity and acceleration at both ends), starting at `start_time_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Start point, m.
    pub from: Point3<f64>,
    /// End point, m.
    pub to: Point3<f64>,
    /// Time at which the motion starts, s.
    pub start_time_s: f64,
    /// Duration of the motion, s (> 0).
    pub duration_s: f64,
}

impl Line {
    fn sample(&self, t: f64) -> TrajectorySample {
        let tau = ((t - self.start_time_s) / self.duration_s).clamp(0.0, 1.0);
        let inside = t > self.start_time_s && t < self.start_time_s + self.duration_s;
        // s = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives with respect to t.
        let s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
        let (ds, dds) = if inside {
            let d = self.duration_s;
            (
                30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / d,
                60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (d * d),
            )
        } else {
            (0.0, 0.0)
        };
        let delta = self.to - self.from;
        TrajectorySample {
            position: self.from + delta * s,
            velocity: delta * ds,
            acceleration: delta * dds,
        }
    }
}

/// Timed waypoints joined by a natural cubic spline per axis (continuous position, velocity
/// and acceleration); held at the last point after the last time.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoints {
    times_s: Vec<f64>,
    points: Vec<Point3<f64>>,
    /// Second derivatives at the knots, per axis (natural spline: zero at both ends).
    second_derivatives: Vec<Vector3<f64>>,
}

impl Waypoints {
    /// Builds the spline through `(t_i, p_i)`.
    ///
    /// # Errors
    /// [`SimError::InvalidTrajectory`] for fewer than 2 points, non-increasing or non-finite
    /// times, or non-finite positions.
    pub fn new(times_s: Vec<f64>, points: Vec<Point3<f64>>) -> Result<Self> {
        let bad = |message: String| SimError::InvalidTrajectory { message };
        if times_s.len() != points.len() || times_s.len() < 2 {
            return Err(bad(format!(
                "need at least 2 waypoints with one time each, got {} times and {} points",
                times_s.len(),
                points.len()
            )));
        }
        for (i, w) in times_s.windows(2).enumerate() {
            if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
                return Err(bad(format!(
                    "waypoint times must increase strictly: t[{}] = {} then t[{}] = {}",
                    i,
                    w[0],
                    i + 1,
                    w[1]
                )));
            }
        }
        if let Some(i) = points
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(bad(format!("waypoint {i} has a non-finite coordinate")));
        }
        let n = points.len();
        // Tridiagonal system for the knot second derivatives (Thomas algorithm).
        let mut m = vec![Vector3::zeros(); n];
        if n > 2 {
            let mut c_prime = vec![0.0; n];
            let mut d_prime = vec![Vector3::zeros(); n];
            for i in 1..n - 1 {
                let h0 = times_s[i] - times_s[i - 1];
                let h1 = times_s[i + 1] - times_s[i];
                let rhs =
                    ((points[i + 1] - points[i]) / h1 - (points[i] - points[i - 1]) / h0) * 6.0;
                let diag = 2.0 * (h0 + h1) - h0 * c_prime[i - 1];
                c_prime[i] = h1 / diag;
                d_prime[i] = (rhs - d_prime[i - 1] * h0) / diag;
            }
            for i in (1..n - 1).rev() {
                m[i] = d_prime[i] - m[i + 1] * c_prime[i];
            }
        }
        Ok(Self {
            times_s,
            points,
            second_derivatives: m,
        })
    }

    /// Parses waypoints from CSV text with the header `t_s,x_m,y_m,z_m` (extra whitespace
    /// allowed, `#` comment lines skipped). `source_name` is used in errors.
    ///
    /// # Errors
    /// [`SimError::InvalidFile`] naming the line and column of a malformed value, and the
    /// errors of [`Waypoints::new`].
    pub fn from_csv_str(text: &str, source_name: &str) -> Result<Self> {
        let mut times = Vec::new();
        let mut points = Vec::new();
        let mut header_seen = false;
        for (index, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if !header_seen {
                if fields != ["t_s", "x_m", "y_m", "z_m"] {
                    return Err(SimError::InvalidFile {
                        source_name: source_name.into(),
                        line: index + 1,
                        column: 1,
                        field: "header".into(),
                        message: format!("expected the header t_s,x_m,y_m,z_m, got {line:?}"),
                    });
                }
                header_seen = true;
                continue;
            }
            if fields.len() != 4 {
                return Err(SimError::InvalidFile {
                    source_name: source_name.into(),
                    line: index + 1,
                    column: 1,
                    field: "row".into(),
                    message: format!("expected 4 comma-separated values, got {}", fields.len()),
                });
            }
            let mut v = [0.0; 4];
            let mut column = 1;
            for (k, f) in fields.iter().enumerate() {
                v[k] = f
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| SimError::InvalidFile {
                        source_name: source_name.into(),
                        line: index + 1,
                        column,
                        field: ["t_s", "x_m", "y_m", "z_m"][k].into(),
                        message: format!("{f:?} is not a finite number"),
                    })?;
                column += raw.split(',').nth(k).map_or(0, |s| s.len()) + 1;
            }
            times.push(v[0]);
            points.push(Point3::new(v[1], v[2], v[3]));
        }
        Self::new(times, points).map_err(|e| match e {
            SimError::InvalidTrajectory { message } => SimError::InvalidFile {
                source_name: source_name.into(),
                line: 0,
                column: 0,
                field: "waypoints".into(),
                message,
            },
            other => other,
        })
    }

    fn sample(&self, t: f64) -> TrajectorySample {
        let n = self.times_s.len();
        if t <= self.times_s[0] {
            return TrajectorySample::at_rest(self.points[0]);
        }
        if t >= self.times_s[n - 1] {
            return TrajectorySample::at_rest(self.points[n - 1]);
        }
        let i = self.times_s.partition_point(|&ti| ti <= t) - 1;
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        let h = t1 - t0;
        let (a, b) = ((t1 - t) / h, (t - t0) / h);
        let (p0, p1) = (self.points[i].coords, self.points[i + 1].coords);
        let (m0, m1) = (self.second_derivatives[i], self.second_derivatives[i + 1]);
        let position =
            p0 * a + p1 * b + (m0 * (a * a * a - a) + m1 * (b * b * b - b)) * (h * h / 6.0);
        let velocity =
            (p1 - p0) / h + (m1 * (3.0 * b * b - 1.0) - m0 * (3.0 * a * a - 1.0)) * (h / 6.0);
        let acceleration = m0 * a + m1 * b;
        TrajectorySample {
            position: Point3::from(position),
            velocity,
            acceleration,
        }
    }
}

/// Any desired trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// Hold one point.
    Hold(Point3<f64>),
    /// A step (TS1).
    Step(Step),
    /// A circle (TC1-TC4).
    Circle(Circle),
    /// A straight point-to-point move.
    Line(Line),
    /// A spline through timed waypoints.
    Waypoints(Waypoints),
}

impl Trajectory {
    /// Position, velocity and acceleration at time `t` (s); for `t < 0` at rest at `y_d(0)`.
    pub fn sample(&self, t: f64) -> TrajectorySample {
        if t < 0.0 {
            return TrajectorySample::at_rest(self.sample(0.0).position);
        }
        match self {
            Trajectory::Hold(p) => TrajectorySample::at_rest(*p),
            Trajectory::Step(s) => {
                TrajectorySample::at_rest(if t < s.step_time_s { s.from } else { s.to })
            }
            Trajectory::Circle(c) => c.sample(t),
            Trajectory::Line(l) => l.sample(t),
            Trajectory::Waypoints(w) => w.sample(t),
        }
    }

    /// The time after which the trajectory's start-up transient is over (end of the circle's
    /// acceleration phase, of a line's motion, the step time), s. Metrics report a second
    /// window from here.
    pub fn settle_time_s(&self) -> f64 {
        match self {
            Trajectory::Hold(_) | Trajectory::Waypoints(_) => 0.0,
            Trajectory::Step(s) => s.step_time_s,
            Trajectory::Circle(c) => c.acceleration_time_s,
            Trajectory::Line(l) => l.start_time_s + l.duration_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central-difference check of velocity and acceleration. Tolerance: h = 1e-4 s gives a
    /// truncation error ~ h^2 |y'''| / 6, below 1e-6 of the values for these trajectories.
    fn check_derivatives(traj: &Trajectory, times: &[f64], tol: f64) {
        let h = 1e-4;
        for &t in times {
            let (a, b, c) = (traj.sample(t - h), traj.sample(t), traj.sample(t + h));
            let v = (c.position - a.position) / (2.0 * h);
            let acc = (c.velocity - a.velocity) / (2.0 * h);
            assert!(
                (v - b.velocity).norm() < tol,
                "velocity at {t}: {v} vs {}",
                b.velocity
            );
            assert!(
                (acc - b.acceleration).norm() < tol,
                "acceleration at {t}: {acc} vs {}",
                b.acceleration
            );
        }
    }

    #[test]
    fn circle_derivatives_and_continuity() {
        let tc4 = Trajectory::Circle(Circle::TC4);
        check_derivatives(&tc4, &[0.3, 0.7, 1.5, 12.3], 1e-6);
        // Rate continuous at Ta: the velocity just before and after matches (no 2 omega0 jump).
        let (before, after) = (tc4.sample(1.0 - 1e-9), tc4.sample(1.0 + 1e-9));
        assert!((before.velocity - after.velocity).norm() < 1e-8);
        // After Ta the speed is r omega0 = 0.2 * 2 pi 0.1 m/s.
        let speed = tc4.sample(5.0).velocity.norm();
        assert!((speed - 0.2 * std::f64::consts::TAU * 0.1).abs() < 1e-12);
        // Starts at c + (r, 0, 0) at rest.
        let s0 = tc4.sample(0.0);
        assert!((s0.position - Point3::new(0.7, 0.149, 0.0)).norm() < 1e-15);
        assert!(s0.velocity.norm() < 1e-15);
    }

    #[test]
    fn before_the_start_every_trajectory_holds_its_start_at_rest() {
        // The circle's phi = alpha t^2 / 2 would run backwards up the circle at t < 0; a
        // circle without acceleration phase starts at full speed, and is still at rest before.
        let no_ramp = Circle {
            acceleration_time_s: 0.0,
            ..Circle::TC1
        };
        let step = Step {
            from: Point3::new(0.4, 0.1, 0.0),
            to: Point3::new(0.5, 0.1, 0.0),
            step_time_s: 0.0,
        };
        for traj in [
            Trajectory::Circle(Circle::TC4),
            Trajectory::Circle(no_ramp),
            Trajectory::Step(step),
        ] {
            let start = traj.sample(0.0).position;
            for t in [-1e-9, -0.02, -0.06, -5.0] {
                let s = traj.sample(t);
                assert_eq!(s.position, start, "{traj:?} at {t}");
                assert_eq!(s.velocity, Vector3::zeros());
                assert_eq!(s.acceleration, Vector3::zeros());
            }
        }
    }

    #[test]
    fn line_is_smooth_and_reaches_the_end() {
        let line = Trajectory::Line(Line {
            from: Point3::new(0.4, 0.1, 0.0),
            to: Point3::new(0.5, 0.3, 0.1),
            start_time_s: 0.5,
            duration_s: 2.0,
        });
        check_derivatives(&line, &[0.9, 1.5, 2.2], 1e-6);
        assert_eq!(line.sample(0.0).position, Point3::new(0.4, 0.1, 0.0));
        assert!((line.sample(3.0).position - Point3::new(0.5, 0.3, 0.1)).norm() < 1e-15);
        assert!(line.sample(2.5).velocity.norm() < 1e-12);
    }

    #[test]
    fn waypoint_spline_interpolates_and_is_c2() {
        let w = Waypoints::new(
            vec![0.0, 1.0, 2.5, 4.0],
            vec![
                Point3::new(0.4, 0.1, 0.0),
                Point3::new(0.45, 0.2, 0.0),
                Point3::new(0.5, 0.2, 0.1),
                Point3::new(0.5, 0.1, 0.1),
            ],
        )
        .unwrap();
        let traj = Trajectory::Waypoints(w.clone());
        for (t, p) in w.times_s.iter().zip(&w.points) {
            assert!((traj.sample(*t).position - p).norm() < 1e-12);
        }
        check_derivatives(&traj, &[0.5, 1.7, 3.1], 1e-5);
        // Acceleration continuous across a knot.
        let (a, b) = (
            traj.sample(1.0 - 1e-9).acceleration,
            traj.sample(1.0 + 1e-9).acceleration,
        );
        assert!((a - b).norm() < 1e-6);
    }

    #[test]
    fn waypoint_csv_errors_name_line_and_field() {
        let e = Waypoints::from_csv_str("t_s,x_m,y_m,z_m\n0,0.4,0.1,0\n1,0.5,oops,0\n", "path.csv")
            .unwrap_err();
        let SimError::InvalidFile {
            line,
            column,
            field,
            ..
        } = e
        else {
            panic!("{e:?}")
        };
        assert_eq!((line, column, field.as_str()), (3, 7, "y_m"));
        let e =
            Waypoints::from_csv_str("t_s,x_m,y_m,z_m\n1,0.4,0.1,0\n0.5,0.5,0.1,0\n", "path.csv")
                .unwrap_err();
        assert!(e.to_string().contains("increase"), "{e}");
        assert!(Waypoints::from_csv_str("time,x,y,z\n", "p.csv").is_err());
        let ok = Waypoints::from_csv_str(
            "# comment\nt_s, x_m, y_m, z_m\n0,0.4,0.1,0\n2,0.5,0.1,0\n",
            "p.csv",
        )
        .unwrap();
        assert_eq!(ok.points.len(), 2);
    }
}
