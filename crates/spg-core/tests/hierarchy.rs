//! Analytic cases of the hierarchical QPs (eqs. 10–13).

mod common;

use common::*;
use spg_core::task::spec::JointRows;
use spg_core::{
    Bounds, FunctionSpec, Level, LevelStatus, SetPointGenerator, SolverKind, Stack, StepOutcome,
    TaskSpec,
};

fn spg(model: spg_robot::RobotModel, levels: Vec<Level>, q0: &[f64]) -> SetPointGenerator {
    let config = loose_config(&model);
    SetPointGenerator::new(model, config, Stack { levels }, q0).unwrap()
}

#[test]
fn single_equality_task_is_shrunk_by_rho() {
    // min ½s² + ½ρq̇² s.t. q̇ − s = β  ⇒  q̇ = β/(1+ρ), with β = Λ(q_d − q_v).
    let model = planar(1);
    let (gain, target, q0) = (5.0, 0.8, 0.2);
    let task = joint_task("q", 1, &[0], Bounds::Equal(constant(&[target])), gain);
    let mut spg = spg(model, vec![Level::new("only", vec![task])], &[q0]);
    let r = spg.step(0.0, &[q0], Some(&[0.0]));
    assert_eq!(r.outcome, StepOutcome::Solved);
    let beta = gain * (target - q0);
    let expected = beta / (1.0 + 0.01);
    assert!(
        (r.qdot_v[0] - expected).abs() < 1e-7,
        "{} vs {expected}",
        r.qdot_v[0]
    );
    assert!((r.tasks[0].slack[0] - (expected - beta)).abs() < 1e-7);
    assert!((spg.q_v()[0] - (q0 + expected * 0.002)).abs() < 1e-12);
}

#[test]
fn conflicting_levels_higher_exact_lower_least_squares_in_its_null_space() {
    let model = planar(2);
    let u = nalgebra::DMatrix::from_column_slice(2, 1, &[1.0 / 2f64.sqrt(), 1.0 / 2f64.sqrt()]);
    // Level 1: (q0 + q1)/√2 = 1.0; level 2: q = (1.0, −0.5), which disagrees with level 1.
    let rows = (0..2).map(|i| vec![u[(i, 0)]]).collect();
    let high = TaskSpec::new(
        "sum",
        FunctionSpec::JointPosition(JointRows {
            joints: None,
            subspace: Some(rows),
        }),
        Bounds::Equal(constant(&[1.0])),
    )
    .with_gain(vec![2.0]);
    let low = joint_task(
        "both",
        2,
        &[0, 1],
        Bounds::Equal(constant(&[1.0, -0.5])),
        3.0,
    );
    let q0 = [0.1, 0.3];
    let mut spg = spg(
        model,
        vec![Level::new("high", vec![high]), Level::new("low", vec![low])],
        &q0,
    );
    let r = spg.step(0.0, &q0, Some(&[0.0, 0.0]));
    assert_eq!(r.outcome, StepOutcome::Solved);
    let s = 1.0 / 2f64.sqrt();
    let beta1 = 2.0 * (1.0 - s * (q0[0] + q0[1]));
    let beta2 = [3.0 * (1.0 - q0[0]), 3.0 * (-0.5 - q0[1])];
    let a = beta1 / 1.01; // level 1 alone, along u
    let b = s * (beta2[0] - beta2[1]) / 1.01; // level 2 in the null space w = (1, −1)/√2
    let expected = [s * (a + b), s * (a - b)];
    for i in 0..2 {
        assert!(
            (r.qdot_v[i] - expected[i]).abs() < 1e-5,
            "{:?} vs {expected:?}",
            r.qdot_v
        );
    }
    // Level 1 keeps its own optimum: its task rate is exactly a.
    assert!((s * (r.qdot_v[0] + r.qdot_v[1]) - a).abs() < 1e-5);
    assert!(r.levels[1].slack_norm > 0.1, "level 2 could not be met");
}

#[test]
fn an_inactive_inequality_changes_nothing() {
    let q0 = [0.1, -0.2];
    let target = Bounds::Equal(constant(&[0.5, 0.3]));
    let mut plain = spg(
        planar(2),
        vec![Level::new(
            "goal",
            vec![joint_task("goal", 2, &[0, 1], target.clone(), 4.0)],
        )],
        &q0,
    );
    let fence = Bounds::Range {
        lower: constant(&[-1.0]),
        upper: constant(&[1.0]),
    };
    let mut fenced = spg(
        planar(2),
        vec![
            Level::new("fence", vec![joint_task("fence", 2, &[0], fence, 4.0)]),
            Level::new("goal", vec![joint_task("goal", 2, &[0, 1], target, 4.0)]),
        ],
        &q0,
    );
    for k in 0..200 {
        let t = k as f64 * 0.002;
        let qa = plain.q_v().to_vec();
        let qb = fenced.q_v().to_vec();
        let a = plain.step(t, &qa, None).qdot_v.clone();
        let b = fenced.step(t, &qb, None).qdot_v.clone();
        for i in 0..2 {
            assert!((a[i] - b[i]).abs() < 1e-5, "step {k}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn an_active_inequality_holds_its_bound() {
    let q0 = [0.1, -0.2];
    let fence = Bounds::Range {
        lower: constant(&[-1.0]),
        upper: constant(&[1.0]),
    };
    let mut spg = spg(
        planar(2),
        vec![
            Level::new("fence", vec![joint_task("fence", 2, &[0], fence, 50.0)]),
            Level::new(
                "goal",
                vec![joint_task(
                    "goal",
                    2,
                    &[0, 1],
                    Bounds::Equal(constant(&[2.0, 0.7])),
                    20.0,
                )],
            ),
        ],
        &q0,
    );
    let mut max_q0 = f64::MIN;
    for k in 0..2000 {
        let q = spg.q_v().to_vec();
        let r = spg.step(k as f64 * 0.002, &q, None);
        assert_eq!(r.outcome, StepOutcome::Solved);
        max_q0 = max_q0.max(r.q_v[0]);
    }
    assert!(max_q0 <= 1.0 + 1e-6, "fence crossed: {max_q0}");
    assert!(
        max_q0 > 0.999,
        "the goal pulls joint 0 up to the fence: {max_q0}"
    );
    assert!(
        (spg.q_v()[1] - 0.7).abs() < 1e-3,
        "joint 1 is free: {}",
        spg.q_v()[1]
    );
}

#[test]
fn lower_levels_are_skipped_when_a_level_fails_and_the_first_level_failing_holds() {
    // One interior-point iteration is never enough: every QP "fails" with MaxIterations.
    let model = planar(1);
    let mut config = loose_config(&model);
    config.solver.kind = SolverKind::Clarabel;
    config.solver.clarabel_max_iterations = 1;
    let task = joint_task("q", 1, &[0], Bounds::Equal(constant(&[1.0])), 5.0);
    let mut spg = SetPointGenerator::new(
        model,
        config,
        Stack {
            levels: vec![Level::new("only", vec![task])],
        },
        &[0.0],
    )
    .unwrap();
    let r = spg.step(0.0, &[0.0], Some(&[0.0]));
    assert_eq!(r.outcome, StepOutcome::Fallback { failed_level: 0 });
    assert!(matches!(r.levels[0].status, LevelStatus::Failed(_)));
    assert_eq!(r.qdot_v, [0.0]);
    assert_eq!(spg.q_v(), [0.0]);
}

#[test]
fn a_level_the_active_set_cannot_certify_goes_to_clarabel_and_the_report_says_so() {
    // One working-set factorisation is not enough for a level with an active joint bound and an
    // unreachable target: the active set stops at its cap and Clarabel solves the level.
    let model = planar(2);
    let mut config = loose_config(&model);
    config.solver.active_set_max_iterations = 1;
    config.limits.velocity = vec![0.5; 2];
    let task = joint_task("q", 2, &[0, 1], Bounds::Equal(constant(&[1.0, -1.0])), 5.0);
    let mut spg = SetPointGenerator::new(
        model,
        config,
        Stack {
            levels: vec![Level::new("only", vec![task])],
        },
        &[0.0, 0.0],
    )
    .unwrap();
    let r = spg.step(0.0, &[0.0, 0.0], Some(&[0.0, 0.0]));
    assert_eq!(r.outcome, StepOutcome::Solved);
    let level = &r.levels[0];
    assert_eq!(level.solver, SolverKind::Clarabel);
    assert!(level.active_set_failure.is_some(), "{level:?}");
    assert_eq!(r.clarabel_fallbacks(), 1);
    // Clarabel's answer: both joints at their velocity limit.
    assert!(
        (r.qdot_v[0] - 0.5).abs() < 1e-6 && (r.qdot_v[1] + 0.5).abs() < 1e-6,
        "{:?}",
        r.qdot_v
    );
    // With the default cap the active set certifies the same answer, hot-started the step after.
    let mut config = loose_config(&planar(2));
    config.limits.velocity = vec![0.5; 2];
    let task = joint_task("q", 2, &[0, 1], Bounds::Equal(constant(&[1.0, -1.0])), 5.0);
    let mut spg = SetPointGenerator::new(
        planar(2),
        config,
        Stack {
            levels: vec![Level::new("only", vec![task])],
        },
        &[0.0, 0.0],
    )
    .unwrap();
    spg.step(0.0, &[0.0, 0.0], Some(&[0.0, 0.0]));
    let r = spg.step(0.002, &[0.0, 0.0], Some(&[0.0, 0.0]));
    let level = &r.levels[0];
    assert_eq!(level.solver, SolverKind::ActiveSet);
    assert!(level.hot_started && level.iterations == 1, "{level:?}");
    // Two equality rows and the two velocity bounds.
    assert_eq!(level.working_set, 4);
    assert!(
        (r.qdot_v[0] - 0.5).abs() < 1e-12 && (r.qdot_v[1] + 0.5).abs() < 1e-12,
        "{:?}",
        r.qdot_v
    );
}
