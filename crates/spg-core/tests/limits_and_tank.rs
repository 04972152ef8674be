//! Joint-limit shaping and the energy tank over long integrations.

mod common;

use common::*;
use spg_core::limits::{BoundSource, Interval, JointLimit, shape};
use spg_core::tank::{increment_interval, spring_energy_change};
use spg_core::{
    Bounds, JointLimitConfig, Level, SetPointGenerator, Stack, StepOutcome, TankConfig,
};

#[test]
fn limits_hold_against_a_task_that_pulls_past_them() {
    let model = planar(3);
    let mut config = loose_config(&model);
    let (lower, upper, vmax, amax) = (-1.0, 1.2, 0.8, 3.0);
    config.limits = JointLimitConfig {
        lower: vec![lower; 3],
        upper: vec![upper; 3],
        velocity: vec![vmax; 3],
        acceleration: vec![amax; 3],
    };
    // Targets far outside the limits on both sides, with a stiff gain.
    let task = joint_task(
        "pull",
        3,
        &[0, 1, 2],
        Bounds::Equal(constant(&[3.0, -3.0, 2.0])),
        100.0,
    );
    let mut spg = SetPointGenerator::new(
        model,
        config,
        Stack {
            levels: vec![Level::new("pull", vec![task])],
        },
        &[0.0, 0.5, -0.5],
    )
    .unwrap();
    let dt = 0.002;
    let mut prev = [0.0; 3];
    let mut reached = [false; 3];
    for k in 0..5000 {
        let q = spg.q_v().to_vec();
        let r = spg.step(k as f64 * dt, &q, None);
        assert_eq!(r.outcome, StepOutcome::Solved);
        for i in 0..3 {
            let (qv, v) = (r.q_v[i], r.qdot_v[i]);
            assert!(
                qv >= lower - 1e-12 && qv <= upper + 1e-12,
                "step {k} joint {i}: q_v = {qv}"
            );
            assert!(v.abs() <= vmax + 1e-9, "step {k} joint {i}: q̇_v = {v}");
            assert!(
                (v - prev[i]).abs() <= amax * dt + 1e-9,
                "step {k} joint {i}: Δq̇_v = {}",
                v - prev[i]
            );
            reached[i] |= (qv - upper).abs() < 1e-3 || (qv - lower).abs() < 1e-3;
            prev[i] = v;
        }
    }
    assert_eq!(reached, [true; 3], "every joint ends at a limit");
    let bounds = &spg.report().joint_bounds;
    assert!(
        matches!(
            bounds[0].upper_source,
            BoundSource::Position | BoundSource::Braking
        ),
        "{:?}",
        bounds[0]
    );
}

#[test]
fn shaping_prefers_position_and_braking_over_acceleration() {
    let limit = JointLimit {
        lower: -1.0,
        upper: 1.0,
        velocity: 2.0,
        acceleration: 1.0,
    };
    // Just below the upper limit and still moving up fast (a disturbance): braking wins.
    let i = shape(0.99, 1.5, &limit, 0.002, Interval::unbounded());
    assert!(i.upper <= (2.0 * 1.0 * 0.01f64).sqrt() + 1e-12, "{i:?}");
    assert!(i.lower <= i.upper);
    assert_eq!(i.upper_source, BoundSource::Braking);
    // Far from the limits and at rest: velocity and acceleration set the bounds.
    let i = shape(0.0, 0.0, &limit, 0.002, Interval::unbounded());
    assert_eq!(
        (i.lower_source, i.upper_source),
        (BoundSource::Acceleration, BoundSource::Acceleration)
    );
    assert!((i.upper - 0.002).abs() < 1e-15);
    // The tank outranks everything: with an empty tank and no deflection, nothing moves.
    let tank = Interval {
        lower: 0.0,
        upper: 0.0,
        lower_source: BoundSource::Tank,
        upper_source: BoundSource::Tank,
    };
    let i = shape(0.0, 0.5, &limit, 0.002, tank);
    assert_eq!((i.lower, i.upper), (0.0, 0.0));
    assert_eq!(i.upper_source, BoundSource::Tank);
}

#[test]
fn the_tank_interval_is_exactly_the_energy_budget() {
    for &(e, k, dq) in &[
        (1.0, 200.0, 0.0),
        (0.3, 200.0, 0.05),
        (0.0, 500.0, -0.02),
        (2.0, 50.0, 0.3),
    ] {
        let (lo, hi) = increment_interval(e, k, dq);
        assert!(lo <= 0.0 && hi >= 0.0, "the interval always contains 0");
        for d in [lo, hi] {
            let de = spring_energy_change(k, dq, d);
            assert!(de <= e, "ΔE_K = {de} exceeds E_a = {e}");
            assert!(
                de >= e - 1e-6 * (e + 0.5 * k * dq * dq),
                "the ends use the whole budget: {de} vs {e}"
            );
        }
    }
}

/// A stack that pulls hard against a rigid environment: the torque springs load while q stays.
fn pulling_spg(enabled: bool, initial: f64) -> SetPointGenerator {
    let model = lbr4();
    let n = 7;
    let mut config = loose_config(&model);
    config.tank = TankConfig {
        enabled,
        ..TankConfig::uniform(n, initial, 10.0)
    };
    let task = torque_task(
        "press",
        n,
        Bounds::Equal(constant(&[30.0, -20.0, 10.0, 40.0, -5.0, 8.0, 3.0])),
        20.0,
    );
    let q0 = [0.0, 0.4, 0.0, -1.2, 0.0, 0.8, 0.0];
    SetPointGenerator::new(
        model,
        config,
        Stack {
            levels: vec![Level::new("press", vec![task])],
        },
        &q0,
    )
    .unwrap()
}

#[test]
fn with_q_held_the_spring_energy_added_never_exceeds_the_initial_tank() {
    let initial = 0.5;
    let q = [0.0, 0.4, 0.0, -1.2, 0.0, 0.8, 0.0];
    let mut spg = pulling_spg(true, initial);
    for k in 0..3000 {
        let r = spg.step(k as f64 * 0.002, &q, Some(&[0.0; 7]));
        assert_eq!(r.outcome, StepOutcome::Solved);
        assert!(
            r.tank_energy.iter().all(|&e| e >= 0.0),
            "step {k}: {:?}",
            r.tank_energy
        );
    }
    let mut saturated = 0;
    for i in 0..7 {
        let stored = 0.5 * 200.0 * (spg.q_v()[i] - q[i]).powi(2);
        assert!(
            stored <= initial + 1e-12,
            "joint {i} stores {stored} J from a {initial} J tank"
        );
        // The tank, not the task, stopped the joints whose target needs more than 0.5 J.
        let target = [30.0f64, -20.0, 10.0, 40.0, -5.0, 8.0, 3.0][i];
        if target * target / (2.0 * 200.0) > initial {
            saturated += 1;
            assert!(stored > initial * 0.99, "joint {i} used its tank: {stored}");
        }
    }
    assert_eq!(saturated, 3);
    // Without the tank the same stack reaches its torques.
    let mut free = pulling_spg(false, initial);
    for k in 0..3000 {
        free.step(k as f64 * 0.002, &q, Some(&[0.0; 7]));
    }
    let tau = &free.report().tau_s;
    assert!((tau[3] - 40.0).abs() < 0.5, "{tau:?}");
    assert!(
        free.tank_energy()[3] < 0.0,
        "tracked but unbounded: {:?}",
        free.tank_energy()
    );
}

#[test]
fn motion_credits_the_tank_with_the_minimal_dissipated_energy() {
    let mut spg = pulling_spg(true, 0.0);
    let q0 = [0.0, 0.4, 0.0, -1.2, 0.0, 0.8, 0.0];
    spg.step(0.0, &q0, None);
    assert!(
        spg.tank_energy().iter().all(|&e| e == 0.0),
        "an empty tank and no motion: no energy"
    );
    assert_eq!(spg.qdot_v(), [0.0; 7]);
    // Joint 3 moved by 1 mrad in one step: D Δq²/ΔT = 10 · 1e-6 / 0.002 = 5 mJ is credited.
    let mut q1 = q0;
    q1[3] += 1e-3;
    let increment = spg.step(0.002, &q1, None).qdot_v[3] * 0.002;
    let deflection = spg.q_v()[3] - increment - q1[3];
    let spent = spring_energy_change(200.0, deflection, increment);
    assert!((spg.tank_energy()[3] + spent - 5e-3).abs() < 1e-12);
    assert!(spg.tank_energy()[3] >= 0.0);
}

#[test]
fn riding_the_braking_bound_decelerates_by_exactly_a_dt_and_stops_at_the_limit() {
    use spg_core::limits::braking_velocity;
    let (a, dt) = (3.0, 0.002);
    for start in [0.5, 0.0123, 1e-4, 7.77] {
        let mut d: f64 = start;
        let mut v = braking_velocity(d, a, dt);
        let mut steps = 0;
        while v > 0.0 {
            d -= v * dt;
            assert!(d >= -1e-15, "overshoot by {d}");
            let next = braking_velocity(d, a, dt);
            assert!(
                v - next <= a * dt * (1.0 + 1e-9),
                "Δv = {} > a ΔT",
                v - next
            );
            v = next;
            steps += 1;
            assert!(steps < 1_000_000);
        }
        assert!(
            d.abs() < 1e-9 * start.max(1.0),
            "stops at the limit, {d} short"
        );
    }
    // The continuous-time limit is the paper's sqrt(2 a d).
    assert!((braking_velocity(1.0, a, 1e-7) - (2.0 * a).sqrt()).abs() < 1e-5);
    assert_eq!(braking_velocity(0.0, a, dt), 0.0);
    assert_eq!(braking_velocity(0.1, f64::INFINITY, dt), f64::INFINITY);
}

/// `Interval::narrow`: a tie keeps the term that set the side first (the higher priority); a new
/// interval that misses the current one collapses it to the current side nearest to the new
/// interval, with that side's term.
#[test]
fn narrowing_keeps_ties_with_the_first_term_and_collapses_to_the_nearest_side() {
    use BoundSource::*;
    let current = Interval::unbounded().narrow(-1.0, Tank, 2.0, Velocity);
    // Ties: the values stay, so do the terms that set them.
    let tied = current.narrow(-1.0, Position, 2.0, Acceleration);
    assert_eq!((tied.lower, tied.upper), (-1.0, 2.0));
    assert_eq!((tied.lower_source, tied.upper_source), (Tank, Velocity));
    // Strictly inside: the new terms take over.
    let inside = current.narrow(-0.5, Position, 1.5, Acceleration);
    assert_eq!(
        (inside.lower_source, inside.upper_source),
        (Position, Acceleration)
    );
    // Entirely below: the current lower side, with its term, on both sides.
    let below = current.narrow(-5.0, Position, -3.0, Acceleration);
    assert_eq!((below.lower, below.upper), (-1.0, -1.0));
    assert_eq!((below.lower_source, below.upper_source), (Tank, Tank));
    // Entirely above: the current upper side.
    let above = current.narrow(3.0, Position, 5.0, Acceleration);
    assert_eq!((above.lower, above.upper), (2.0, 2.0));
    assert_eq!(
        (above.lower_source, above.upper_source),
        (Velocity, Velocity)
    );
    // Touching from below (one common point, an overlap): the interval shrinks to it; the lower
    // side keeps its term, the upper side takes the new one.
    let touching = current.narrow(-3.0, Position, -1.0, Acceleration);
    assert_eq!((touching.lower, touching.upper), (-1.0, -1.0));
    assert_eq!(
        (touching.lower_source, touching.upper_source),
        (Tank, Acceleration)
    );
}

/// Near a limit, without braking (infinite acceleration), the position term sets the bound on
/// that side: `(q_m − q_v)/ΔT` below, `(q_M − q_v)/ΔT` above; at the limit an infinitely strong
/// brake still gives 0 towards it.
#[test]
fn the_position_term_bounds_both_sides_near_the_limits() {
    let limit = JointLimit {
        lower: -1.0,
        upper: 1.0,
        velocity: f64::INFINITY,
        acceleration: f64::INFINITY,
    };
    let dt = 0.002;
    let low = shape(-0.999, 0.0, &limit, dt, Interval::unbounded());
    assert!((low.lower - (-1.0 - -0.999) / dt).abs() < 1e-9, "{low:?}");
    assert_eq!(low.lower_source, BoundSource::Position);
    let high = shape(0.998, 0.0, &limit, dt, Interval::unbounded());
    assert!((high.upper - (1.0 - 0.998) / dt).abs() < 1e-9, "{high:?}");
    assert_eq!(high.upper_source, BoundSource::Position);
    assert_eq!(
        spg_core::limits::braking_velocity(0.0, f64::INFINITY, dt),
        0.0
    );
    assert_eq!(
        spg_core::limits::braking_velocity(1e-9, f64::INFINITY, dt),
        f64::INFINITY
    );
}

/// `braking_velocity` inverts the braking distance `D(v) = ΔT Σ_k max(v − k aΔT, 0)` exactly,
/// also where the square root's rounding puts the first estimate of the whole number of steps
/// off by one (distances just below and at triangular numbers of `aΔT²`, up to 10⁸ steps):
/// its guards must correct it.
#[test]
fn braking_velocity_inverts_the_braking_distance_at_every_scale() {
    use spg_core::limits::braking_velocity;
    let (a, dt) = (20.0, 0.002);
    let step = a * dt;
    // D(v) in closed form: with N = ⌊v/(aΔT)⌋ whole steps, ΔT (N + 1)(v − N aΔT/2).
    let distance = |v: f64| {
        let n = (v / step).floor();
        dt * (n + 1.0) * (v - n * step / 2.0)
    };
    let mut checked = 0;
    for exponent in 0..=8 {
        for n in [
            10f64.powi(exponent),
            10f64.powi(exponent) + 1.0,
            3.0 * 10f64.powi(exponent),
        ] {
            let triangular = n * (n + 1.0) / 2.0 * step * dt;
            for d in [
                triangular,
                triangular * (1.0 - 1e-15),
                triangular * (1.0 + 1e-15),
            ] {
                let v = braking_velocity(d, a, dt);
                let back = distance(v);
                assert!(
                    (back - d).abs() <= 1e-9 * d,
                    "d = {d}: v = {v}, D(v) = {back}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 81);
}
