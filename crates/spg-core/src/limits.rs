//! Joint-limit shaping of the `q̇_v` bounds (paper, after eq. 13, as corrected in the project's
//! reading notes) and their intersection with the energy tank's interval.
//!
//! For joint i with set-point `q_v`, last commanded velocity `q̇_v`, limits `q_m, q_M, v_M, a_M`
//! and sample time `ΔT`:
//! ```text
//! q̇_vm = max{ (q_m − q_v)/ΔT, −v_M, q̇_v − a_M ΔT, −sqrt(2 a_M (q_v − q_m)) }
//! q̇_vM = min{ (q_M − q_v)/ΔT,  v_M, q̇_v + a_M ΔT,  sqrt(2 a_M (q_M − q_v)) }
//! ```
//! The square roots are braking velocities: the fastest motion from which the joint can still
//! stop at its limit decelerating at `a_M`. They are implemented in their exact discrete-time
//! form ([`braking_velocity`]), which tends to `sqrt(2 a_M d)` as `ΔT → 0` but, unlike it, can
//! be followed step by step without ever decelerating harder than `a_M`. When terms contradict each
//! other the more important one wins, in this order: the energy tank (passivity), then position
//! and braking (a joint never leaves its limits), then velocity, then acceleration. Every term but
//! the acceleration one contains 0 while `q_v` is within its limits, so in normal operation only
//! the acceleration bound can be overruled (after a disturbance, as the notes foresee).

/// The term that set a bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BoundSource {
    /// Nothing bounds this side (the solver sees `±UNBOUNDED`).
    #[default]
    Unbounded,
    /// The energy tank (eqs. 19–20).
    Tank,
    /// The position limit reached within one sample.
    Position,
    /// The braking distance to the position limit.
    Braking,
    /// The velocity limit.
    Velocity,
    /// The acceleration limit.
    Acceleration,
}

/// The magnitude standing in for "no bound" on `q̇_v` (rad/s) in the QPs.
pub const UNBOUNDED: f64 = 1e6;

/// An interval on one joint's `q̇_v`, with the term that set each side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// What set the lower bound.
    pub lower_source: BoundSource,
    /// What set the upper bound.
    pub upper_source: BoundSource,
}

impl Interval {
    /// `[−UNBOUNDED, UNBOUNDED]`.
    pub fn unbounded() -> Interval {
        Interval {
            lower: -UNBOUNDED,
            upper: UNBOUNDED,
            lower_source: BoundSource::Unbounded,
            upper_source: BoundSource::Unbounded,
        }
    }

    /// Narrows the interval by `[lower, upper]`, set by `lower_source` and `upper_source`. If the
    /// two do not overlap, the current interval wins: it collapses to its point nearest the new
    /// one.
    pub fn narrow(
        self,
        lower: f64,
        lower_source: BoundSource,
        upper: f64,
        upper_source: BoundSource,
    ) -> Interval {
        let mut out = self;
        if lower > self.lower {
            out.lower = lower;
            out.lower_source = lower_source;
        }
        if upper < self.upper {
            out.upper = upper;
            out.upper_source = upper_source;
        }
        if out.lower <= out.upper {
            return out;
        }
        // No overlap: keep the higher-priority interval's nearest point. (A new interval with
        // `lower ≤ upper` that only touches the current one, `upper == self.lower`, overlaps it
        // in that point and returned above, so `<` and `<=` agree here.)
        let (point, src) = if upper < self.lower {
            (self.lower, self.lower_source)
        } else {
            (self.upper, self.upper_source)
        };
        Interval {
            lower: point,
            upper: point,
            lower_source: src,
            upper_source: src,
        }
    }

    /// The interval narrowed to `[−UNBOUNDED, UNBOUNDED]`, the range the solvers work in (the
    /// tank's far side can be astronomically large with a full tank and a tiny stiffness).
    pub fn within_solver_range(self) -> Interval {
        self.narrow(
            -UNBOUNDED,
            BoundSource::Unbounded,
            UNBOUNDED,
            BoundSource::Unbounded,
        )
    }

    /// Clamps a value into the interval.
    pub fn clamp(&self, v: f64) -> f64 {
        // max/min rather than f64::clamp, which panics on crossed or NaN bounds.
        v.max(self.lower).min(self.upper)
    }
}

/// The limits of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// `q_m`.
    pub lower: f64,
    /// `q_M`.
    pub upper: f64,
    /// `v_M`.
    pub velocity: f64,
    /// `a_M`.
    pub acceleration: f64,
}

/// The bounds on one joint's next `q̇_v`, starting from the tank's interval `tank` (or
/// [`Interval::unbounded`] without a tank).
pub fn shape(q_v: f64, qdot_v: f64, limit: &JointLimit, dt: f64, tank: Interval) -> Interval {
    let a = limit.acceleration;
    let brake_lower = -braking_velocity(q_v - limit.lower, a, dt);
    let brake_upper = braking_velocity(limit.upper - q_v, a, dt);
    let pos_lower = (limit.lower - q_v) / dt;
    let pos_upper = (limit.upper - q_v) / dt;
    // Position and braking have the same rank: take the tighter of the two per side.
    let (lower, lower_src) = if pos_lower >= brake_lower {
        (pos_lower, BoundSource::Position)
    } else {
        (brake_lower, BoundSource::Braking)
    };
    let (upper, upper_src) = if pos_upper <= brake_upper {
        (pos_upper, BoundSource::Position)
    } else {
        (brake_upper, BoundSource::Braking)
    };
    use BoundSource::{Acceleration, Velocity};
    tank.narrow(lower, lower_src, upper, upper_src)
        .narrow(-limit.velocity, Velocity, limit.velocity, Velocity)
        .narrow(qdot_v - a * dt, Acceleration, qdot_v + a * dt, Acceleration)
}

/// The largest velocity `v` for this step from which a joint `distance` away from its limit can
/// still stop before it, changing velocity by at most `a ΔT` per step.
///
/// Commanding `v` and then `v − aΔT, v − 2aΔT, …` covers `D(v) = ΔT Σ_k max(v − k aΔT, 0)`; this
/// returns the inverse `D⁻¹(distance)`. Because `D(v) − vΔT = D(v − aΔT)`, a joint that rides this
/// bound slows down by exactly `aΔT` per step and comes to rest at the limit. For `ΔT → 0` it is
/// the paper's `sqrt(2 a d)`. Infinite `a`: unbounded; `distance ≤ 0`: 0.
pub fn braking_velocity(distance: f64, a: f64, dt: f64) -> f64 {
    if a.is_infinite() {
        return if distance > 0.0 { f64::INFINITY } else { 0.0 };
    }
    if distance.is_nan() || distance <= 0.0 {
        return 0.0;
    }
    if distance.is_infinite() {
        return f64::INFINITY;
    }
    let step = a * dt; // velocity change per step
    let u = distance / (step * dt); // distance in units of a ΔT²
    // v = (N + f) aΔT covers aΔT²(N + 1)(N/2 + f) with N whole and 0 ≤ f < 1.
    let mut whole = ((1.0 + 8.0 * u).sqrt() - 1.0) / 2.0;
    whole = whole.floor();
    // Guard the floor against rounding: (N+1)N/2 ≤ u < (N+1)(N+2)/2.
    while whole > 0.0 && (whole + 1.0) * whole / 2.0 > u {
        whole -= 1.0;
    }
    while (whole + 2.0) * (whole + 1.0) / 2.0 <= u {
        whole += 1.0;
    }
    let frac = (u / (whole + 1.0) - whole / 2.0).clamp(0.0, 1.0);
    (whole + frac) * step
}
