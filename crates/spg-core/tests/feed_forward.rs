//! The bounds' feed-forward (Sec. IV): with it a moving target is tracked without steady lag
//! (up to ρ's shrinkage of eq. 10), without it the first-order law lags by rate / gain. And the
//! circle's values and rates at θ = 0 and π/2, against the definition.

mod common;

use common::{joint_task, loose_config, planar};
use spg_core::{Bounds, Level, SetPointGenerator, Stack, Trajectory};

const DT: f64 = 0.002;
const GAIN: f64 = 5.0;
const RHO: f64 = 0.01;

/// Runs a 2-joint position task with `target` for `seconds` (the robot follows its set-point)
/// and returns the largest |σ_d − σ| per joint over the last `window` seconds.
fn lag(target: Trajectory, feed_forward: bool, seconds: f64, window: f64) -> Vec<f64> {
    let model = planar(2);
    let task = joint_task("q", 2, &[0, 1], Bounds::Equal(target.clone()), GAIN)
        .with_feed_forward(feed_forward);
    let stack = Stack {
        levels: vec![Level::new("only", vec![task])],
    };
    let mut config = loose_config(&model);
    config.rho = RHO;
    let mut spg = SetPointGenerator::new(model, config, stack, &[0.0, 0.0]).unwrap();
    let (mut value, mut rate) = (vec![0.0; 2], vec![0.0; 2]);
    let mut worst = vec![0.0_f64; 2];
    let steps = (seconds / DT) as usize;
    let samples = (window / DT) as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let q = spg.q_v().to_vec();
        let r = spg.step(t, &q, Some(&[0.0, 0.0]));
        if k >= steps - samples {
            target.evaluate(t, &mut value, &mut rate);
            for i in 0..2 {
                worst[i] = worst[i].max((value[i] - r.tasks[0].sigma[i]).abs());
            }
        }
    }
    worst
}

#[test]
fn a_ramp_is_tracked_without_lag_with_feed_forward_and_lags_rate_over_gain_without() {
    let rate = [0.1, -0.2];
    let ramp = Trajectory::Ramp {
        from: vec![0.0, 0.0],
        to: vec![rate[0] * 10.0, rate[1] * 10.0],
        t0: 0.0,
        t1: 10.0,
    };
    let with = lag(ramp.clone(), true, 8.0, 1.0);
    let without = lag(ramp, false, 8.0, 1.0);
    for i in 0..2 {
        let r = f64::abs(rate[i]);
        // q̇ = (Λe + ṙ)/(1 + ρ) = ṙ in steady state: e = ρṙ/Λ with the feed-forward, …
        let expected_with = RHO * r / GAIN;
        assert!(
            (with[i] - expected_with).abs() <= 0.05 * expected_with,
            "joint {i}: lag {} with feed-forward, expected {expected_with}",
            with[i]
        );
        // … and e = (1 + ρ)ṙ/Λ without it (plus half a step of the discrete integration).
        let expected_without = (1.0 + RHO) * r / GAIN;
        assert!(
            (without[i] - expected_without).abs() <= 0.02 * expected_without,
            "joint {i}: lag {} without feed-forward, expected {expected_without}",
            without[i]
        );
    }
}

#[test]
fn a_circle_is_tracked_without_lag_with_feed_forward_and_lags_without() {
    let (radius, frequency) = (0.2, 0.2);
    let circle = Trajectory::Circle {
        center: vec![0.1, -0.1],
        u: vec![1.0, 0.0],
        v: vec![0.0, 1.0],
        radius,
        frequency,
        phase: 0.0,
        t0: 0.0,
    };
    let with = lag(circle.clone(), true, 8.0, 3.0);
    let without = lag(circle, false, 8.0, 3.0);
    let omega = std::f64::consts::TAU * frequency;
    let gain = GAIN / (1.0 + RHO);
    // First-order tracking of a sinusoid: amplitude of the error R ω / sqrt(Λ'² + ω²) without the
    // feed-forward; with it only ρ's shrinkage of the rate is left, ρ/(1 + ρ) of that.
    let expected_without = radius * omega / (gain * gain + omega * omega).sqrt();
    let expected_with = RHO / (1.0 + RHO) * expected_without;
    for i in 0..2 {
        assert!(
            (without[i] - expected_without).abs() <= 0.03 * expected_without,
            "joint {i}: lag {} without feed-forward, expected {expected_without}",
            without[i]
        );
        assert!(
            with[i] <= 1.5 * expected_with,
            "joint {i}: lag {} with feed-forward, expected at most {expected_with}",
            with[i]
        );
    }
}

#[test]
fn the_circle_is_at_u_for_theta_zero_and_at_v_for_a_quarter_turn() {
    let (radius, frequency, t0) = (0.5, 0.25, 1.0);
    let circle = Trajectory::Circle {
        center: vec![1.0, 2.0, 3.0],
        u: vec![0.0, 1.0, 0.0],
        v: vec![0.0, 0.0, -1.0],
        radius,
        frequency,
        phase: 0.0,
        t0,
    };
    let (mut p, mut v) = (vec![0.0; 3], vec![0.0; 3]);
    let w = std::f64::consts::TAU * frequency;
    // θ = 0 (after t0): centre + r u, moving along v at r ω.
    circle.evaluate(t0 + 1e-12, &mut p, &mut v);
    for (got, want) in p.iter().zip([1.0, 2.5, 3.0]) {
        assert!((got - want).abs() < 1e-9, "{p:?}");
    }
    for (got, want) in v.iter().zip([0.0, 0.0, -radius * w]) {
        assert!((got - want).abs() < 1e-9, "{v:?}");
    }
    // θ = π/2 (a quarter turn later): centre + r v, moving along −u.
    circle.evaluate(t0 + 0.25 / frequency, &mut p, &mut v);
    for (got, want) in p.iter().zip([1.0, 2.0, 2.5]) {
        assert!((got - want).abs() < 1e-9, "{p:?}");
    }
    for (got, want) in v.iter().zip([0.0, -radius * w, 0.0]) {
        assert!((got - want).abs() < 1e-9, "{v:?}");
    }
    // Before t0 it rests at θ = phase.
    circle.evaluate(0.0, &mut p, &mut v);
    assert_eq!(v, [0.0; 3]);
}
