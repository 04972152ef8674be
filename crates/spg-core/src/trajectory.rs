//! Task bounds as functions of time; their time derivative is the feed-forward `σ̇_ff`.

use std::f64::consts::TAU;

/// A vector-valued function of time for task bounds `σ_m(t)`, `σ_M(t)`.
///
/// With the `serde` feature it reads as a list (a constant) or a one-key table
/// `{ ramp = {…} }`, `{ circle = {…} }` (the phase in degrees, `phase_deg`), `{ waypoints = {…} }`.
#[derive(Clone, Debug, PartialEq)]
pub enum Trajectory {
    /// A linear ramp from `from` at `t0` to `to` at `t1`, constant before and after.
    Ramp {
        /// Value until `t0`.
        from: Vec<f64>,
        /// Value from `t1` on.
        to: Vec<f64>,
        /// Start time (s).
        t0: f64,
        /// End time (s), after `t0`.
        t1: f64,
    },
    /// `center + radius (cos θ u + sin θ v)` with `θ = phase + 2π f · max(t − t0, 0)`.
    Circle {
        /// Centre.
        center: Vec<f64>,
        /// First in-plane unit direction.
        u: Vec<f64>,
        /// Second in-plane unit direction, orthogonal to `u`.
        v: Vec<f64>,
        /// Radius.
        radius: f64,
        /// Revolutions per second (negative: the other way round).
        frequency: f64,
        /// Angle at `t0` (rad; `phase_deg` in degrees in a scene file, default 0).
        phase: f64,
        /// Time at which the motion starts (s, default 0).
        t0: f64,
    },
    /// Piecewise-linear interpolation between `points` at increasing `times`; constant before
    /// the first and after the last.
    Waypoints {
        /// Strictly increasing times (s).
        times: Vec<f64>,
        /// One point per time, all of the same length.
        points: Vec<Vec<f64>>,
    },
    /// A constant value (derivative 0).
    Constant(Vec<f64>),
}

impl Trajectory {
    /// The length of the values.
    pub fn dim(&self) -> usize {
        match self {
            Trajectory::Constant(v) => v.len(),
            Trajectory::Ramp { from, .. } => from.len(),
            Trajectory::Circle { center, .. } => center.len(),
            Trajectory::Waypoints { points, .. } => points.first().map_or(0, |p| p.len()),
        }
    }

    /// Checks the parameters; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            Trajectory::Constant(v) => {
                if v.iter().any(|x| x.is_nan()) {
                    return Err("constant bound has a NaN".into());
                }
            }
            Trajectory::Ramp { from, to, t0, t1 } => {
                if from.len() != to.len() {
                    return Err(format!(
                        "ramp: from has {} values, to has {}",
                        from.len(),
                        to.len()
                    ));
                }
                if !(finite(from) && finite(to) && t0.is_finite() && t1.is_finite()) {
                    return Err("ramp: values and times must be finite".into());
                }
                if t1 <= t0 {
                    return Err(format!("ramp: t1 = {t1} must be after t0 = {t0}"));
                }
            }
            Trajectory::Circle {
                center,
                u,
                v,
                radius,
                frequency,
                phase,
                t0,
            } => {
                if u.len() != center.len() || v.len() != center.len() {
                    return Err("circle: center, u and v must have the same length".into());
                }
                let scalars = [*radius, *frequency, *phase, *t0];
                if !(finite(center) && finite(u) && finite(v) && finite(&scalars)) {
                    return Err("circle: parameters must be finite".into());
                }
                let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
                if (dot(u, u) - 1.0).abs() > 1e-9
                    || (dot(v, v) - 1.0).abs() > 1e-9
                    || dot(u, v).abs() > 1e-9
                {
                    return Err("circle: u and v must be orthogonal unit vectors".into());
                }
                if *radius < 0.0 {
                    return Err(format!("circle: radius {radius} is negative"));
                }
            }
            Trajectory::Waypoints { times, points } => {
                if times.is_empty() || times.len() != points.len() {
                    return Err(format!(
                        "waypoints: need as many times as points, at least one (got {} and {})",
                        times.len(),
                        points.len()
                    ));
                }
                if !finite(times) || times.windows(2).any(|w| w[1] <= w[0]) {
                    return Err("waypoints: times must be finite and strictly increasing".into());
                }
                let m = points[0].len();
                if points.iter().any(|p| p.len() != m || !finite(p)) {
                    return Err("waypoints: points must be finite and of equal length".into());
                }
            }
        }
        Ok(())
    }

    /// Whether every component is `+∞` (an upper bound that bounds nothing) or `−∞`.
    pub fn is_infinite(&self) -> bool {
        matches!(self, Trajectory::Constant(v) if !v.is_empty() && v.iter().all(|x| x.is_infinite()))
    }

    /// Writes the value at `t` into `value` and its time derivative into `rate`.
    pub fn evaluate(&self, t: f64, value: &mut [f64], rate: &mut [f64]) {
        match self {
            Trajectory::Constant(v) => {
                value.copy_from_slice(v);
                rate.fill(0.0);
            }
            Trajectory::Ramp { from, to, t0, t1 } => {
                let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                let moving = t > *t0 && t < *t1;
                for i in 0..value.len() {
                    // Exactly `to` once reached: a ramp onto a constant bound meets it.
                    value[i] = if s >= 1.0 {
                        to[i]
                    } else {
                        from[i] + (to[i] - from[i]) * s
                    };
                    rate[i] = if moving {
                        (to[i] - from[i]) / (t1 - t0)
                    } else {
                        0.0
                    };
                }
            }
            Trajectory::Circle {
                center,
                u,
                v,
                radius,
                frequency,
                phase,
                t0,
            } => {
                let omega = TAU * frequency;
                let theta = phase + omega * (t - t0).max(0.0);
                let w = if t > *t0 { omega } else { 0.0 };
                let (s, c) = theta.sin_cos();
                for i in 0..value.len() {
                    value[i] = center[i] + radius * (c * u[i] + s * v[i]);
                    rate[i] = radius * w * (-s * u[i] + c * v[i]);
                }
            }
            Trajectory::Waypoints { times, points } => {
                let last = times.len() - 1;
                if t <= times[0] || last == 0 {
                    let p = if t <= times[0] {
                        &points[0]
                    } else {
                        &points[last]
                    };
                    value.copy_from_slice(p);
                    rate.fill(0.0);
                } else if t >= times[last] {
                    value.copy_from_slice(&points[last]);
                    rate.fill(0.0);
                } else {
                    let k = times.partition_point(|&x| x <= t) - 1;
                    let (ta, tb) = (times[k], times[k + 1]);
                    let s = (t - ta) / (tb - ta);
                    for i in 0..value.len() {
                        let (a, b) = (points[k][i], points[k + 1][i]);
                        value[i] = a + (b - a) * s;
                        rate[i] = (b - a) / (tb - ta);
                    }
                }
            }
        }
    }
}
