//! Switching between stacks (an application's phases) between steps: bumpless — `q_v`
//! continuous, `q̇_v` changing by at most `a_M ΔT` — allocation-free, with the unchanged levels'
//! hot starts kept, the new stack's `"initial"` bounds taken where the robot is and its bounds
//! running on the time since the switch.

mod common;

use common::*;
use spg_alloc_count::{Counting, allocations_during};
use spg_core::{
    Bound, Bounds, Environment, Level, SetPointGenerator, SpgError, Stack, StepOutcome, TaskSpec,
    Trajectory,
};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A configuration away from singularities and limits.
const Q0: [f64; 7] = [0.2, 0.6, -0.1, -1.3, 0.1, 0.9, 0.0];

fn position(bound: Bound) -> TaskSpec {
    let mut task = pose_task(
        &lbr4(),
        "position",
        "tool_tip",
        &[0, 1, 2],
        Bounds::Equal(constant(&[0.0; 3])),
        5.0,
    );
    task.target = Some(bound);
    task
}

fn posture(target: Trajectory) -> TaskSpec {
    joint_task(
        "posture",
        7,
        &[0, 1, 2, 3, 4, 5, 6],
        Bounds::Equal(target),
        1.0,
    )
}

/// Holding the tip where it is, with the posture below.
fn hold() -> Stack {
    Stack {
        levels: vec![
            torque_limits(50.0, 10.0),
            Level::new("position", vec![position(Bound::Initial)]),
            Level::new("posture", vec![posture(constant(&Q0))]),
        ],
    }
}

/// The same torque level; the tip 5 cm down from `tip` within the phase's first second.
fn lower(tip: [f64; 3]) -> Stack {
    let to = [tip[0], tip[1], tip[2] - 0.05];
    let ramp = Trajectory::Ramp {
        from: tip.to_vec(),
        to: to.to_vec(),
        t0: 0.0,
        t1: 1.0,
    };
    Stack {
        levels: vec![
            torque_limits(50.0, 10.0),
            Level::new("position", vec![position(Bound::Given(ramp))]),
            Level::new("posture", vec![posture(constant(&Q0))]),
        ],
    }
}

/// The robot follows the set-point one period late.
struct Follower {
    q: Vec<f64>,
    qdot: Vec<f64>,
}

impl Follower {
    fn step(&mut self, spg: &mut SetPointGenerator, t: f64) {
        spg.step(t, &self.q, Some(&self.qdot));
        assert_eq!(spg.report().outcome, StepOutcome::Solved, "t = {t}");
        let dt = spg.config().dt;
        for ((q, v), q_v) in self.q.iter_mut().zip(&mut self.qdot).zip(spg.q_v()) {
            *v = (q_v - *q) / dt;
            *q = *q_v;
        }
    }
}

fn tip_at(q: &[f64]) -> [f64; 3] {
    let model = lbr4();
    let mut data = spg_robot::RobotData::new(&model);
    spg_robot::forward_kinematics(&model, &mut data, q).unwrap();
    let p = data.frame_pose(model.tip_frame()).translation.vector;
    [p.x, p.y, p.z]
}

fn generator(stacks: Vec<Stack>) -> SetPointGenerator {
    let model = lbr4();
    let config = limited_config(&model);
    SetPointGenerator::with_stacks(model, config, stacks, &Environment::default(), &Q0).unwrap()
}

#[test]
fn a_switch_is_bumpless_allocation_free_and_keeps_the_unchanged_levels_hot_starts() {
    let mut spg = generator(vec![hold(), lower(tip_at(&Q0))]);
    let dt = spg.config().dt;
    let a_max = spg.config().limits.acceleration.clone();
    let mut robot = Follower {
        q: Q0.to_vec(),
        qdot: vec![0.0; 7],
    };
    let switch_at = 100;
    let mut previous_qdot_v = [0.0; 7];
    let mut previous_q_v = Q0.to_vec();
    let mut around = 0;
    for k in 0..1000 {
        let t = k as f64 * dt;
        if k == switch_at {
            let (r, allocations) = allocations_during(|| spg.switch_stack(1, t));
            r.unwrap();
            assert_eq!(allocations, 0, "the switch allocates");
            assert_eq!(spg.active_stack(), 1);
        }
        let (_, allocations) = allocations_during(|| robot.step(&mut spg, t));
        if (switch_at - 10..switch_at + 10).contains(&k) {
            around += allocations;
        }
        let r = spg.report();
        // q_v continuous: each step starts where the last one ended.
        assert_eq!(r.q_v_start, previous_q_v, "step {k}");
        for j in 0..7 {
            let change = (r.qdot_v[j] - previous_qdot_v[j]).abs();
            assert!(
                change <= a_max[j] * dt * (1.0 + 1e-9),
                "step {k}, joint {j}: q̇_v changed by {change}, a_M ΔT = {}",
                a_max[j] * dt
            );
        }
        if k == switch_at {
            // The torque level is the same in both stacks: its solvers (and hot start) came along.
            assert!(r.levels[0].hot_started, "{:?}", r.levels[0]);
            assert_eq!(r.levels[1].name, "position");
        }
        previous_qdot_v.copy_from_slice(&r.qdot_v);
        previous_q_v.copy_from_slice(&r.q_v);
    }
    assert_eq!(around, 0, "allocations in the steps around the switch");
    // The new phase did what it says: the tip 5 cm lower, the rest where it was.
    let start = tip_at(&Q0);
    let end = tip_at(spg.q_v());
    assert!(
        (end[2] - (start[2] - 0.05)).abs() < 2e-3,
        "{start:?} → {end:?}"
    );
    assert!((end[0] - start[0]).abs() < 2e-3 && (end[1] - start[1]).abs() < 2e-3);
}

#[test]
fn initial_bounds_are_taken_when_the_phase_begins_and_bounds_run_on_the_phases_time() {
    // Phase 0 moves the first joint 0.1 rad; phase 1 holds the tip wherever it then is while its
    // posture ramps over its own first second.
    let moving = Trajectory::Ramp {
        from: Q0.to_vec(),
        to: [Q0[0] + 0.1, Q0[1], Q0[2], Q0[3], Q0[4], Q0[5], Q0[6]].to_vec(),
        t0: 0.0,
        t1: 0.2,
    };
    let later = Trajectory::Ramp {
        from: Q0.to_vec(),
        to: Q0.iter().map(|q| q + 0.1).collect(),
        t0: 0.0,
        t1: 1.0,
    };
    let stacks = vec![
        Stack {
            levels: vec![Level::new("posture", vec![posture(moving)])],
        },
        Stack {
            levels: vec![
                Level::new("position", vec![position(Bound::Initial)]),
                Level::new("posture", vec![posture(later)]),
            ],
        },
    ];
    let mut spg = generator(stacks);
    let dt = spg.config().dt;
    let mut robot = Follower {
        q: Q0.to_vec(),
        qdot: vec![0.0; 7],
    };
    for k in 0..200 {
        robot.step(&mut spg, k as f64 * dt);
    }
    let switched = 200.0 * dt;
    let tip = tip_at(spg.q_v());
    assert!(
        (tip_at(&Q0)[1] - tip[1]).abs() > 0.01,
        "phase 0 moved the tip"
    );
    spg.switch_stack(1, switched).unwrap();
    robot.step(&mut spg, switched);
    let position = &spg.report().tasks[0];
    assert_eq!(position.name, "position");
    // The target is the tip where the switch found it (σ at the same set-point: exactly).
    assert_eq!(position.lower, position.sigma);
    for (b, p) in position.lower.iter().zip(tip) {
        assert!((b - p).abs() < 1e-12, "{:?} vs {tip:?}", position.lower);
    }
    // Half a second into the phase, its posture ramp is half-way, whatever the run's clock says.
    for k in 1..=250 {
        robot.step(&mut spg, switched + k as f64 * dt);
    }
    let posture = &spg.report().tasks[1];
    for (b, q) in posture.lower.iter().zip(Q0) {
        assert!((b - (q + 0.05)).abs() < 1e-12, "{:?}", posture.lower);
    }
    // Back to phase 0, whose ramp is over from its start: the posture's target is the ramp's end.
    spg.switch_stack(0, switched + 0.5).unwrap();
    robot.step(&mut spg, switched + 0.5 + dt);
    let target = &spg.report().tasks[0].lower;
    assert!(
        (target[0] - (Q0[0] + 0.1 * dt / 0.2)).abs() < 1e-12,
        "{target:?}"
    );
}

#[test]
fn a_switch_to_a_stack_that_does_not_exist_and_a_bad_stack_are_errors() {
    let mut spg = generator(vec![hold(), lower(tip_at(&Q0))]);
    let e = spg.switch_stack(2, 0.0).unwrap_err();
    assert_eq!(e.to_string(), "stack: no stack 2: there are 2");
    assert!(spg.switch_stack(1, f64::NAN).is_err());
    assert_eq!(spg.active_stack(), 0, "a refused switch changes nothing");
    let model = lbr4();
    let config = limited_config(&model);
    let empty = SetPointGenerator::with_stacks(
        model.clone(),
        config.clone(),
        vec![],
        &Environment::default(),
        &Q0,
    );
    assert!(matches!(
        empty,
        Err(SpgError::Config {
            field: "stacks",
            ..
        })
    ));
    let bad = Stack {
        levels: vec![Level::new("nothing", vec![])],
    };
    let e = SetPointGenerator::with_stacks(
        model,
        config,
        vec![hold(), bad],
        &Environment::default(),
        &Q0,
    )
    .err()
    .unwrap();
    assert!(matches!(&e, SpgError::InStack { stack: 1, .. }), "{e}");
    assert!(e.to_string().starts_with("stack 1: "), "{e}");
}

#[test]
fn a_level_below_a_changed_one_starts_cold_and_a_return_finds_its_own_levels() {
    // Stack 1 has no torque level: its first level is another QP, and nothing is handed over.
    let tip = tip_at(&Q0);
    let mut without_torque = lower(tip);
    without_torque.levels.remove(0);
    let mut spg = generator(vec![hold(), without_torque]);
    let dt = spg.config().dt;
    let mut robot = Follower {
        q: Q0.to_vec(),
        qdot: vec![0.0; 7],
    };
    for k in 0..50 {
        robot.step(&mut spg, k as f64 * dt);
    }
    assert!(spg.report().levels.iter().all(|l| l.hot_started));
    spg.switch_stack(1, 50.0 * dt).unwrap();
    robot.step(&mut spg, 50.0 * dt);
    let r = spg.report();
    assert_eq!(r.levels.len(), 2);
    assert!(r.levels.iter().all(|l| !l.hot_started), "{:?}", r.levels);
    // Back in stack 0: its own levels and report again.
    for k in 51..60 {
        robot.step(&mut spg, k as f64 * dt);
    }
    spg.switch_stack(0, 60.0 * dt).unwrap();
    robot.step(&mut spg, 60.0 * dt);
    let names: Vec<&str> = spg
        .report()
        .levels
        .iter()
        .map(|l| l.name.as_str())
        .collect();
    assert_eq!(names, ["torque", "position", "posture"]);
    assert_eq!(spg.stack().levels.len(), 3);
}
