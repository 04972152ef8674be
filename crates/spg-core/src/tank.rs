//! The per-joint energy tank of Sec. V (passive set-point modulation after Lee & Huang), read as
//! in the project's notes on eqs. 17–20.
//!
//! Per joint and SPG step i, with spring deflection `Δq = q_v − q` and increment `δ = q̇_v ΔT`:
//! - minimal dissipated energy `ΔE_D,min = D (q[i] − q[i−1])² / ΔT` (Cauchy–Schwarz on
//!   `∫ D q̇² dt` over the interval). When steps were held for unusable input, `q[i−1]` is the
//!   last usable measurement and the interval is `kΔT` long: `ΔE_D,min = D Δq² / (kΔT)`;
//! - available energy `E_a = E_r[i−1] + ΔE_D,min + ΔE_shuffle`;
//! - spring energy change `ΔE_K = ½K((Δq + δ)² − Δq²)` (eq. 17);
//! - the constraint `ΔE_K ≤ E_a` is the interval
//!   `−sqrt(2E_a/K + Δq²) − Δq ≤ δ ≤ sqrt(2E_a/K + Δq²) − Δq` (eqs. 19–20 as one interval,
//!   which always contains 0);
//! - afterwards `E_r[i] = min(E_r,max, E_a − ΔE_K)` with the increment actually applied.

use crate::limits::{BoundSource, Interval};

/// Relative shrinkage of the tank interval towards 0 (which it always contains; `ΔE_K` is convex
/// in `δ` and 0 at `δ = 0`), so that rounding in `ΔE_K` can never take the tank below zero.
const MARGIN: f64 = 1e-9;

/// `ΔE_D,min = D Δq_meas² / ΔT`: the least energy the IFC damper can have dissipated while the
/// joint moved by `dq_measured` in `dt`.
pub fn min_dissipated(damping: f64, dq_measured: f64, dt: f64) -> f64 {
    damping * dq_measured * dq_measured / dt
}

/// `ΔE_K = ½K((Δq + δ)² − Δq²)` (eq. 17), evaluated as `½Kδ(2Δq + δ)`, which has no
/// cancellation when `δ` is tiny against `Δq`.
pub fn spring_energy_change(stiffness: f64, deflection: f64, increment: f64) -> f64 {
    0.5 * stiffness * increment * (2.0 * deflection + increment)
}

/// The interval of increments `δ` with `ΔE_K ≤ available` (eqs. 19–20), shrunk towards 0 by a
/// relative `1e-9`.
///
/// With `a = 2E_a/K` and `s = sqrt(Δq² + a)` the ends are `s − Δq` and `−s − Δq`; the one
/// near zero is evaluated as `±a/(s + |Δq|)` so that it stays accurate (and inside the budget)
/// when `E_a` is tiny against the spring energy.
pub fn increment_interval(available: f64, stiffness: f64, deflection: f64) -> (f64, f64) {
    // Below the normal range of f64 (1e-308 J) the relative margin means nothing: rounding in
    // subnormal numbers is absolute. Such a tank is empty.
    let available = if available >= f64::MIN_POSITIVE {
        available
    } else {
        0.0
    };
    let a = 2.0 * available / stiffness;
    let s = (deflection * deflection + a).sqrt();
    let far = s + deflection.abs();
    // `far` is 0 only with an empty tank and no deflection: then nothing may move.
    let near = if far > 0.0 { a / far } else { 0.0 };
    let (lower, upper) = if deflection >= 0.0 {
        (-far, near)
    } else {
        (-near, far)
    };
    (lower * (1.0 - MARGIN), upper * (1.0 - MARGIN))
}

/// The tank state of every joint.
#[derive(Clone, Debug)]
pub struct Tank {
    energy: Vec<f64>,
    available: Vec<f64>,
    max: Vec<f64>,
}

impl Tank {
    /// Tanks filled with `initial`, with ceilings `max`.
    pub fn new(initial: &[f64], max: &[f64]) -> Tank {
        Tank {
            energy: initial.to_vec(),
            available: initial.to_vec(),
            max: max.to_vec(),
        }
    }

    /// `E_r` per joint (J).
    pub fn energy(&self) -> &[f64] {
        &self.energy
    }

    /// Credits joint i with `ΔE_D,min + ΔE_shuffle` and returns its `q̇_v` interval for this
    /// step (`δ` interval divided by `dt`).
    pub fn credit(
        &mut self,
        i: usize,
        credit: f64,
        stiffness: f64,
        deflection: f64,
        dt: f64,
    ) -> Interval {
        self.available[i] = self.energy[i] + credit;
        let (lo, hi) = increment_interval(self.available[i], stiffness, deflection);
        Interval {
            lower: lo / dt,
            upper: hi / dt,
            lower_source: BoundSource::Tank,
            upper_source: BoundSource::Tank,
        }
    }

    /// Debits joint i with the spring energy the applied increment stored, caps at the ceiling.
    pub fn debit(&mut self, i: usize, stiffness: f64, deflection: f64, increment: f64) {
        let de = spring_energy_change(stiffness, deflection, increment);
        self.energy[i] = (self.available[i] - de).min(self.max[i]);
    }
}
