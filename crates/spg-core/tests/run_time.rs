//! The SPG at run time: time-varying bounds that meet and cross, held steps and the tank's
//! ledger, and a property test over random stacks and inputs.

mod common;

use common::{
    Rng, axes, constant, joint_task, lbr4, limited_config, loose_config, torque_limits, torque_task,
};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use spg_core::tank::{min_dissipated, spring_energy_change};
use spg_core::task::cartesian_pose::{self, OrientationSpec};
use spg_core::task::reconcile;
use spg_core::task::spec::JointRows;
use spg_core::task::wrench::{self, Pseudoinverse};
use spg_core::{
    Bounds, FunctionSpec, JointLimitConfig, Level, SetPointGenerator, SolverConfig, SpgConfig,
    Stack, StepOutcome, TankConfig, TaskSpec, Trajectory,
};
use spg_robot::RobotModel;

const Q0: [f64; 7] = [0.0, 0.45, 0.0, -1.85, 0.0, 0.8416, 0.0];

#[test]
fn crossing_beta_bounds_meet_at_their_centre_within_the_feedback_interval() {
    let wide = (-10.0, 10.0);
    assert_eq!(reconcile((1.0, 2.0), wide), (1.0, 2.0, false));
    assert_eq!(reconcile((2.0, 2.0), wide), (2.0, 2.0, false));
    assert_eq!(reconcile((3.0, 1.0), wide), (2.0, 2.0, true));
    // σ at its upper bound (feedback upper side 0): the lower side's feed-forward may not push
    // it across.
    assert_eq!(reconcile((3.0, 1.0), (-0.5, 0.0)), (0.0, 0.0, true));
    assert_eq!(reconcile((3.0, 1.0), (2.5, 4.0)), (2.5, 2.5, true));
    // With σ_m > σ_M the feedback interval is crossed too: the centre.
    assert_eq!(reconcile((3.0, 1.0), (1.0, 0.0)), (2.0, 2.0, true));
    let (lo, hi, crossed) = reconcile((f64::MAX, -f64::MAX / 2.0), (f64::MIN, f64::MAX));
    assert!(crossed && lo == hi && lo.is_finite());
    assert!(reconcile((f64::NAN, 1.0), wide).0.is_nan());
}

/// A ramp of the lower bound from `from` onto the constant upper bound `to` over 1 s.
fn ramp_onto(from: &[f64], to: &[f64]) -> Bounds {
    Bounds::Range {
        lower: Trajectory::Ramp {
            from: from.to_vec(),
            to: to.to_vec(),
            t0: 0.0,
            t1: 1.0,
        },
        upper: constant(to),
    }
}

/// Runs `stack` for 2 s with the robot following its set-point exactly (`q = q_v`), or held at
/// q0 by a rigid environment.
fn run(
    config: SpgConfig,
    stack: Stack,
    rigid: bool,
    mut watch: impl FnMut(&spg_core::StepReport),
) -> (usize, SetPointGenerator) {
    let mut spg = SetPointGenerator::new(lbr4(), config, stack, &Q0).unwrap();
    let mut crossed_steps = 0;
    for k in 0..1000 {
        let q = if rigid {
            Q0.to_vec()
        } else {
            spg.q_v().to_vec()
        };
        let r = spg.step(k as f64 * 0.002, &q, Some(&[0.0; 7]));
        assert_eq!(r.outcome, StepOutcome::Solved, "step {k}");
        for l in &r.levels {
            assert_eq!(l.active_set_failure, None, "step {k}: {l:?}");
            assert!(!l.relaxed, "step {k}");
        }
        crossed_steps += usize::from(r.tasks.iter().any(|t| t.crossed_rows() > 0));
        watch(r);
    }
    (crossed_steps, spg)
}

#[test]
fn a_lower_bound_ramping_onto_the_upper_one_costs_no_fallback() {
    // The posture task at the lowest level: its lower bound rises 0.8 rad/s onto the upper
    // bound with a gain of 0.5: β_m − β_M = 0.5(σ_m − σ_M) + 0.8 > 0 throughout the ramp.
    let model = lbr4();
    let n = 7;
    let top = [0.3; 7];
    let from = [-0.5, -0.5, -0.5, -2.5, -0.5, -0.5, -0.5];
    let config = limited_config(&model);
    let stack = Stack {
        levels: vec![
            torque_limits(50.0, 20.0),
            Level::new(
                "posture",
                vec![joint_task(
                    "posture",
                    n,
                    &[0, 1, 2, 3, 4, 5, 6],
                    ramp_onto(&from, &top),
                    0.5,
                )],
            ),
        ],
    };
    // Joints 1 and 5 start above the band (0.45, 0.84 > 0.3): their σ may only come down.
    let mut previous = Q0.to_vec();
    let mut max_above = 0.0_f64;
    let mut at_ramp_end = Vec::new();
    let (crossed, spg) = run(config, stack, false, |r| {
        let sigma = &r.tasks[1].sigma;
        if at_ramp_end.is_empty() && r.t >= 1.0 {
            at_ramp_end = sigma.iter().map(|s| (s - 0.3).abs()).collect();
        }
        for i in 0..7 {
            max_above = max_above.max(sigma[i] - previous[i].max(0.3));
            previous[i] = sigma[i];
        }
    });
    // Crossed during the ramp (500 steps, the first at t = 0 included), never after it.
    assert!((400..=500).contains(&crossed), "{crossed}");
    let posture = &spg.report().tasks[1];
    assert_eq!(posture.crossed_rows(), 0);
    assert_eq!(
        posture.lower, posture.upper,
        "the ramp ends exactly on the upper bound"
    );
    // A joint above the band is brought down to it, never pushed further up by the ramp; after
    // the ramp the row is an equality the posture converges to.
    assert!(
        max_above < 1e-9,
        "σ rose {max_above} above its start or bound"
    );
    // (Gain 0.5 for the last second: the error shrinks at least to e^−0.5 ≈ 0.61 of what it was.)
    for (i, s) in posture.sigma.iter().enumerate() {
        let e = (s - 0.3).abs();
        assert!(
            e <= 0.62 * at_ramp_end[i] + 1e-6,
            "joint {i}: {e} after {}",
            at_ramp_end[i]
        );
    }
}

#[test]
fn a_torque_lower_bound_ramping_onto_the_upper_one_at_the_first_level_costs_no_fallback() {
    let model = lbr4();
    let n = 7;
    let config = limited_config(&model);
    let stack = Stack {
        levels: vec![
            Level::new(
                "torque",
                vec![torque_task(
                    "torque",
                    n,
                    ramp_onto(&[-5.0; 7], &[5.0; 7]),
                    20.0,
                )],
            ),
            Level::new(
                "posture",
                vec![joint_task(
                    "posture",
                    n,
                    &[0, 1, 2, 3, 4, 5, 6],
                    Bounds::Equal(constant(&Q0)),
                    0.5,
                )],
            ),
        ],
    };
    let (crossed, spg) = run(config, stack, true, |_| {});
    assert!(
        crossed > 0,
        "the gain-20 torque rows cross near the meeting"
    );
    for (i, tau) in spg.report().tau_s.iter().enumerate() {
        assert!((tau - 5.0).abs() < 0.5, "joint {i}: τ_s = {tau}");
    }
}

/// One task holding joint 3... at q0 in an otherwise empty SPG with an empty tank.
fn idle_spg() -> SetPointGenerator {
    let model = lbr4();
    let mut config = loose_config(&model);
    config.damping = vec![10.0; 7];
    config.tank = TankConfig {
        enabled: true,
        ..TankConfig::uniform(7, 0.0, 10.0)
    };
    let stack = Stack {
        levels: vec![Level::new(
            "hold",
            vec![joint_task(
                "hold",
                7,
                &[0, 1, 2, 3, 4, 5, 6],
                Bounds::Equal(constant(&Q0)),
                1.0,
            )],
        )],
    };
    SetPointGenerator::new(model, config, stack, &Q0).unwrap()
}

#[test]
fn after_held_steps_the_tank_is_credited_for_the_whole_interval_once() {
    let mut q1 = Q0;
    q1[3] += 1e-3;
    let (d, dt) = (10.0, 0.002);
    for held in 0..4 {
        let mut spg = idle_spg();
        spg.step(0.0, &Q0, None);
        for k in 0..held {
            let mut bad = Q0;
            bad[2] = f64::NAN;
            let r = spg.step((k + 1) as f64 * dt, &bad, None);
            assert!(matches!(r.outcome, StepOutcome::Held { .. }));
        }
        let r = spg.step((held + 1) as f64 * dt, &q1, None);
        assert_eq!(r.outcome, StepOutcome::Solved);
        // q_v = q0 is the task's target: nothing moves, ΔE_K = 0, and the tank holds exactly
        // the least energy the damper dissipated over (held + 1) periods.
        assert_eq!(r.qdot_v, [0.0; 7]);
        let periods = (held + 1) as f64;
        let expected = min_dissipated(d, q1[3] - Q0[3], periods * dt);
        assert!(
            (r.tank_energy[3] - expected).abs() <= 1e-15,
            "{held} held: {} J, expected {expected} J",
            r.tank_energy[3]
        );
        assert!(r.tank_energy[3] <= d * 1e-6 / dt + 1e-15);
    }
}

#[test]
fn without_a_measured_joint_rate_the_spg_takes_the_difference_quotient() {
    // A joint-torque task's γ = K q̇ enters β (σ̇ = K(q̇_v − q̇)): β with q̇ left out must equal
    // β with q̇ = Δq/(kΔT) given, after one period and after held ones.
    let model = lbr4();
    let dt = loose_config(&model).dt;
    let spg = || {
        let stack = Stack {
            levels: vec![Level::new(
                "torque",
                vec![torque_task(
                    "torque",
                    7,
                    Bounds::Equal(constant(&[0.0; 7])),
                    10.0,
                )],
            )],
        };
        SetPointGenerator::new(model.clone(), loose_config(&model), stack, &Q0).unwrap()
    };
    let betas = |spg: &SetPointGenerator| {
        let p = spg.level_problem(0);
        p.own_rows().map(|r| p.own_bounds(r)).collect::<Vec<_>>()
    };
    let mut q1 = Q0;
    q1[3] += 1e-3;
    for held in 0..3 {
        let mut rate = [0.0; 7];
        rate[3] = 1e-3 / ((held + 1) as f64 * dt);
        let (mut estimated, mut measured, mut still) = (spg(), spg(), spg());
        for (spg, qdot) in [
            (&mut estimated, None),
            (&mut measured, Some(rate)),
            (&mut still, Some([0.0; 7])),
        ] {
            spg.step(0.0, &Q0, Some(&[0.0; 7]));
            let mut bad = Q0;
            bad[2] = f64::NAN;
            for k in 0..held {
                spg.step((k + 1) as f64 * dt, &bad, None);
            }
            let r = spg.step((held + 1) as f64 * dt, &q1, qdot.as_ref().map(|v| &v[..]));
            assert_eq!(r.outcome, StepOutcome::Solved);
        }
        let (e, m, z) = (betas(&estimated), betas(&measured), betas(&still));
        for r in 0..7 {
            let scale = 1.0 + m[r].0.abs();
            assert!(
                (e[r].0 - m[r].0).abs() <= 1e-12 * scale
                    && (e[r].1 - m[r].1).abs() <= 1e-12 * scale,
                "{held} held, row {r}: β {:?} estimated, {:?} measured",
                e[r],
                m[r]
            );
        }
        // Not vacuous: the joint's rate moves its row's β by K q̇₃ = 200 × 0.5 / (held + 1).
        assert!(
            (m[3].0 - z[3].0).abs() > 1.0,
            "{:?} against {:?}",
            m[3],
            z[3]
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Property test.

/// Random bounds of one task with `m` rows around the values `centre`, spread `spread`.
fn random_bounds(rng: &mut Rng, centre: &[f64], spread: f64) -> Bounds {
    let m = centre.len();
    let around = |rng: &mut Rng, s: f64| -> Vec<f64> {
        centre
            .iter()
            .map(|c| c + s * spread * rng.range(-1.0, 1.0))
            .collect()
    };
    let trajectory = |rng: &mut Rng| -> Trajectory {
        match rng.below(4) {
            0 => Trajectory::Constant(around(rng, 1.0)),
            1 => Trajectory::Ramp {
                from: around(rng, 1.0),
                to: around(rng, 1.0),
                t0: rng.range(0.0, 0.3),
                t1: rng.range(0.35, 0.8),
            },
            2 if m == 3 => {
                // A circle in a random plane.
                let axis = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 1.0);
                let r = Rotation3::from_scaled_axis(axis);
                Trajectory::Circle {
                    center: around(rng, 0.5),
                    u: r.matrix().column(0).iter().copied().collect(),
                    v: r.matrix().column(1).iter().copied().collect(),
                    radius: spread * rng.range(0.1, 1.0),
                    frequency: rng.range(-2.0, 2.0),
                    phase: rng.range(0.0, 6.0),
                    t0: rng.range(0.0, 0.3),
                }
            }
            _ => {
                let k = 2 + rng.below(3);
                let mut t = 0.0;
                let times = (0..k)
                    .map(|_| {
                        t += rng.range(0.05, 0.3);
                        t
                    })
                    .collect();
                Trajectory::Waypoints {
                    times,
                    points: (0..k).map(|_| around(rng, 1.0)).collect(),
                }
            }
        }
    };
    match rng.below(5) {
        0 => Bounds::Equal(trajectory(rng)),
        1 => Bounds::Lower(trajectory(rng)),
        2 => Bounds::Upper(trajectory(rng)),
        3 => {
            // A range whose lower side ramps onto (or across) a constant upper side.
            let upper = around(rng, 1.0);
            let over = if rng.chance(0.5) { 0.0 } else { 0.1 * spread };
            Bounds::Range {
                lower: Trajectory::Ramp {
                    from: upper.iter().map(|u| u - 2.0 * spread).collect(),
                    to: upper.iter().map(|u| u + over).collect(),
                    t0: 0.0,
                    t1: rng.range(0.1, 0.6),
                },
                upper: Trajectory::Constant(upper),
            }
        }
        _ => {
            // A range of two independent trajectories (they may cross).
            let lower = trajectory(rng);
            let upper = match &lower {
                Trajectory::Constant(lo) => {
                    Trajectory::Constant(lo.iter().map(|v| v + spread * rng.unit()).collect())
                }
                _ => trajectory(rng),
            };
            Bounds::Range { lower, upper }
        }
    }
}

fn random_axes(rng: &mut Rng, of: usize) -> Vec<usize> {
    let mut axes: Vec<usize> = (0..of).filter(|_| rng.chance(0.6)).collect();
    if axes.is_empty() {
        axes.push(rng.below(of));
    }
    axes
}

fn random_rotation(rng: &mut Rng) -> Rotation3<f64> {
    Rotation3::from_scaled_axis(Vector3::new(
        rng.range(-2.0, 2.0),
        rng.range(-2.0, 2.0),
        rng.range(-2.0, 2.0),
    ))
}

/// Roll, pitch, yaw of a random task frame (degrees).
fn random_rpy(rng: &mut Rng) -> [f64; 3] {
    [
        rng.range(-180.0, 180.0),
        rng.range(-90.0, 90.0),
        rng.range(-180.0, 180.0),
    ]
}

fn random_task(rng: &mut Rng, model: &RobotModel, name: String) -> TaskSpec {
    let n = model.dof();
    let gain = vec![[0.0, 1.0, 10.0, 50.0][rng.below(4)]];
    let task = match rng.below(4) {
        0 => {
            let rows = random_axes(rng, n);
            let centre = vec![0.0; rows.len()];
            TaskSpec::new(
                name,
                FunctionSpec::JointPosition(JointRows::joints(&rows)),
                random_bounds(rng, &centre, 1.0),
            )
        }
        1 => {
            let rows = random_axes(rng, n);
            let centre = vec![0.0; rows.len()];
            TaskSpec::new(
                name,
                FunctionSpec::JointTorque(JointRows::joints(&rows)),
                random_bounds(rng, &centre, 30.0),
            )
        }
        2 => {
            let position = rng.chance(0.5);
            let rows: Vec<usize> = if position {
                vec![0, 1, 2]
            } else {
                random_axes(rng, 6)
            };
            let orientation = if rng.chance(0.5) {
                None
            } else {
                let q = UnitQuaternion::from_rotation_matrix(&random_rotation(rng));
                Some(OrientationSpec::Quaternion([q.i, q.j, q.k, q.w]))
            };
            let centre: Vec<f64> = rows
                .iter()
                .map(|&a| [0.5, 0.0, 0.4, 0.0, 0.0, 0.0][a])
                .collect();
            let f = FunctionSpec::CartesianPose(cartesian_pose::Spec {
                axes: axes(&rows),
                task_frame_rpy_deg: random_rpy(rng),
                orientation,
                ..cartesian_pose::Spec::default()
            });
            TaskSpec::new(name, f, random_bounds(rng, &centre, 0.3))
        }
        _ => {
            let rows = random_axes(rng, 6);
            let centre = vec![0.0; rows.len()];
            let f = FunctionSpec::Wrench(wrench::Spec {
                axes: axes(&rows),
                task_frame_rpy_deg: random_rpy(rng),
                pseudoinverse: if rng.chance(0.5) {
                    Pseudoinverse::MoorePenrose
                } else {
                    Pseudoinverse::DynamicallyConsistent
                },
                ..wrench::Spec::default()
            });
            TaskSpec::new(name, f, random_bounds(rng, &centre, 20.0))
        }
    };
    task.with_gain(gain).with_feed_forward(!rng.chance(0.2))
}

/// The tank's ledger, kept by the test from what it fed the SPG and what the SPG applied.
struct Ledger {
    energy: Vec<f64>,
    q_prev: Option<Vec<f64>>,
    periods: f64,
}

#[test]
fn random_stacks_never_panic_stay_in_their_bounds_and_keep_the_tank_ledger() {
    let model = lbr4();
    let n = model.dof();
    let mut rng = Rng(0x5EED_0010);
    let limits = JointLimitConfig::from_model(&model, 20.0);
    let (mut steps, mut held, mut crossed, mut handed) = (0, 0, 0, 0);
    for case in 0..150 {
        let dt = 0.002;
        let damping: Vec<f64> = (0..n).map(|_| rng.range(0.0, 20.0)).collect();
        let initial: Vec<f64> = (0..n).map(|_| rng.range(0.0, 1.0)).collect();
        let shuffle = if rng.chance(0.5) { 0.05 } else { 0.0 };
        let config = SpgConfig {
            dt,
            rho: 0.01,
            stiffness: (0..n).map(|_| rng.range(50.0, 500.0)).collect(),
            damping: damping.clone(),
            limits: limits.clone(),
            tank: TankConfig {
                enabled: rng.chance(0.8),
                initial: initial.clone(),
                max: vec![2.0; n],
                shuffle_power: vec![shuffle; n],
            },
            solver: SolverConfig::default(),
            friction: Default::default(),
        };
        let levels = (0..1 + rng.below(4))
            .map(|k| {
                Level::new(
                    format!("level {k}"),
                    (0..1 + rng.below(2))
                        .map(|i| random_task(&mut rng, &model, format!("task {k}.{i}")))
                        .collect(),
                )
            })
            .collect();
        let inside = |rng: &mut Rng, i: usize| {
            let (lo, hi) = (limits.lower[i], limits.upper[i]);
            lo + (hi - lo) * rng.range(0.1, 0.9)
        };
        let mut q: Vec<f64> = (0..n).map(|i| inside(&mut rng, i)).collect();
        let q_v0: Vec<f64> = q.iter().map(|v| v + rng.range(-0.05, 0.05)).collect();
        let mut spg =
            SetPointGenerator::new(model.clone(), config.clone(), Stack { levels }, &q_v0)
                .unwrap_or_else(|e| panic!("case {case}: {e}"));
        let mut ledger = Ledger {
            energy: initial.clone(),
            q_prev: None,
            periods: 1.0,
        };
        for k in 0..250 {
            let t = k as f64 * dt;
            // Held steps: NaN in q or q̇, or a NaN time.
            let bad = rng.chance(0.04);
            let estimate = rng.chance(0.3);
            let mut q_in = q.clone();
            let mut qdot: Vec<f64> = (0..n).map(|_| rng.range(-0.5, 0.5)).collect();
            let mut t_in = t;
            if bad {
                match rng.below(3) {
                    0 => q_in[rng.below(n)] = f64::NAN,
                    1 if !estimate => qdot[rng.below(n)] = f64::INFINITY,
                    _ => t_in = f64::NAN,
                }
            }
            let q_v_before = spg.q_v().to_vec();
            let r = spg.step(t_in, &q_in, if estimate { None } else { Some(&qdot) });
            steps += 1;
            if bad {
                held += 1;
                assert!(matches!(r.outcome, StepOutcome::Held { .. }), "case {case}");
                assert_eq!(r.q_v, q_v_before);
                if ledger.q_prev.is_some() {
                    ledger.periods += 1.0;
                }
            } else {
                // Own rows are soft and the held rows are met by the level above's answer: every
                // level has a solution, and a fallback would be a defect.
                assert_eq!(r.outcome, StepOutcome::Solved, "case {case} step {k}");
                handed += r.clarabel_fallbacks();
                crossed += usize::from(r.tasks.iter().any(|t| t.crossed_rows() > 0));
                let q_prev = ledger.q_prev.get_or_insert_with(|| q.clone());
                for i in 0..n {
                    let v = r.qdot_v[i];
                    let b = r.joint_bounds[i];
                    assert!(v.is_finite(), "case {case} step {k}: q̇_v = {:?}", r.qdot_v);
                    assert!(
                        b.lower <= v && v <= b.upper,
                        "case {case} step {k} joint {i}: {v} outside [{}, {}]",
                        b.lower,
                        b.upper
                    );
                    assert!(
                        limits.lower[i] - 1e-12 <= r.q_v[i] && r.q_v[i] <= limits.upper[i] + 1e-12,
                        "case {case} step {k}: q_v[{i}] = {}",
                        r.q_v[i]
                    );
                    if config.tank.enabled {
                        let credit =
                            min_dissipated(damping[i], q[i] - q_prev[i], ledger.periods * dt)
                                + shuffle * dt;
                        let spent =
                            spring_energy_change(config.stiffness[i], q_v_before[i] - q[i], v * dt);
                        let e = (ledger.energy[i] + credit - spent).min(2.0);
                        ledger.energy[i] = e;
                        assert!(
                            r.tank_energy[i] >= 0.0,
                            "case {case} step {k} joint {i}: E_r = {}",
                            r.tank_energy[i]
                        );
                        assert!(
                            (r.tank_energy[i] - e).abs() <= 1e-9 * (1.0 + e.abs()),
                            "case {case} step {k} joint {i}: E_r = {} J, the ledger says {e} J",
                            r.tank_energy[i]
                        );
                    }
                }
                q_prev.copy_from_slice(&q);
                ledger.periods = 1.0;
            }
            // The robot: follows its set-point with a lag and some noise, inside its limits.
            for (i, q_i) in q.iter_mut().enumerate() {
                let target = spg.q_v()[i] + rng.range(-2e-3, 2e-3);
                *q_i = (*q_i + 0.3 * (target - *q_i))
                    .clamp(limits.lower[i] + 1e-3, limits.upper[i] - 1e-3);
            }
        }
    }
    // The cases exercise what they are meant to.
    assert!(held > 500, "{held} held steps");
    assert!(crossed > 1000, "{crossed} steps with crossed bounds");
    eprintln!(
        "{steps} steps, {held} held, {crossed} with crossed bounds, {handed} levels handed to Clarabel"
    );
}

/// A robot on its own clock whose states come late: `step_after` steps over the periods that
/// passed, so the set-point keeps the trajectory's time. Joints tracking a ramp (0.3 rad in 1 s)
/// with states every 20 ms instead of every 2 ms end where the on-time run ends; stepping one
/// period per state (the trajectory's time right, the integration a tenth of it) leaves them
/// about half way (0.16 of 0.3 rad at 1.2 s, the feedback catching up what it can).
#[test]
fn a_step_after_late_states_integrates_over_the_periods_that_passed() {
    let model = lbr4();
    let to: Vec<f64> = Q0.iter().map(|q| q + 0.3).collect();
    let ramp = Trajectory::Ramp {
        from: Q0.to_vec(),
        to,
        t0: 0.0,
        t1: 1.0,
    };
    let stack = || Stack {
        levels: vec![Level::new(
            "ramp",
            vec![joint_task(
                "ramp",
                7,
                &[0, 1, 2, 3, 4, 5, 6],
                Bounds::Equal(ramp.clone()),
                10.0,
            )],
        )],
    };
    // Until 1.2 s, a state every `every` periods, stepped over them or not.
    let run = |every: usize, over: bool| {
        let mut spg =
            SetPointGenerator::new(model.clone(), loose_config(&model), stack(), &Q0).unwrap();
        for k in (0..600).step_by(every) {
            let q = spg.q_v().to_vec();
            let periods = if over { every as u32 } else { 1 };
            let r = spg.step_after(k as f64 * 0.002, periods, &q, Some(&[0.0; 7]));
            assert_eq!(r.outcome, StepOutcome::Solved, "period {k}");
        }
        spg.q_v()[0] - Q0[0]
    };
    let on_time = run(1, true);
    let stepped_over = run(10, true);
    let counted = run(10, false);
    println!(
        "joint 1 moved {on_time:.4} rad on time, {stepped_over:.4} late, {counted:.4} counted"
    );
    assert!((on_time - 0.3).abs() < 0.01, "{on_time}");
    assert!(
        (stepped_over - on_time).abs() < 0.01,
        "{stepped_over} against {on_time}"
    );
    assert!(counted < 0.2, "{counted}");
    // One period is the plain step, bit for bit.
    let mut a = SetPointGenerator::new(model.clone(), loose_config(&model), stack(), &Q0).unwrap();
    let mut b = SetPointGenerator::new(model.clone(), loose_config(&model), stack(), &Q0).unwrap();
    for k in 0..50 {
        let (qa, qb) = (a.q_v().to_vec(), b.q_v().to_vec());
        a.step(k as f64 * 0.002, &qa, None);
        b.step_after(k as f64 * 0.002, 1, &qb, None);
        assert_eq!(a.q_v(), b.q_v(), "period {k}");
        assert_eq!(a.tank_energy(), b.tank_energy(), "period {k}");
    }
}
