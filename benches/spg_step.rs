//! `spg_step/table1_c` and `spg_step/table1_c_clarabel`: one SPG step of the paper's Table I,
//! specification c — five levels (torque limits ±50 Nm, orientation, wrench with x equality and
//! y/z inequality, circular position trajectory, joint posture) on the 7-joint LBR-IV, in contact
//! (q held by a rigid table while the springs press on it) — with the default active-set solver
//! and with Clarabel on every level, side by side in one binary. An earlier version of the
//! solver (or of anything else) is compared with `benches/baseline.sh REV spg_step`, which runs
//! this bench as built at git revision REV and as it stands, interleaved.
//!
//! Before measuring, it prints for each solver the median per-level time (over 2000 steps), the
//! whole step's median, p99 and maximum, and the heap allocations per step.
//!
//! `spg_step/first_step_<scene>` and `spg_step/steady_step_<scene>`: the first step of a freshly
//! built generator (the robot at rest at q0, t = 0) against the steps of a run in progress (the
//! robot following the set-point 2 mrad behind), on a shipped scene of each arm (Table I c on the
//! LBR-IV, the FR3 press). Before measuring it prints the first step's median and maximum over
//! 200 fresh generators against the steady steps' median, p99 and maximum over 2000, and the
//! first step's allocations.
//!
//! `spg_step/fr3_wipe_moving` and `spg_step/fr3_wipe_moving_compensated`: the FR3 wipe's stack
//! stepping with the joints moving, without and with the estimate's friction compensation.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::Rotation3;
use spg_alloc_count::{Counting, allocations_during};
use spg_core::task::spec::{Axis, JointRows};
use spg_core::task::{cartesian_pose, wrench};
use spg_core::{
    Bounds, FunctionSpec, Level, SetPointGenerator, SolverKind, SpgConfig, Stack, StepOutcome,
    TaskSpec, Trajectory,
};
use spg_robot::{RobotData, RobotModel, forward_kinematics};
use spg_workbench::scene::Scene;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Task frame: x along the table normal into the table (−z of the base), y along the base y.
const TASK_FRAME_RPY_DEG: [f64; 3] = [0.0, 90.0, 0.0];

/// Tool pointing down onto a table at x = 0.54 m in front of the robot.
const Q_CONTACT: [f64; 7] = [0.0, 0.6, 0.0, -1.6, 0.0, 0.9416, 0.0];

fn table1_c(solver: SolverKind) -> SetPointGenerator {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/lbr4/lbr4.urdf");
    let model = RobotModel::from_urdf_file(path, "base_link", "tool_tip").unwrap();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &Q_CONTACT).unwrap();
    let tip = data.frame_pose(model.tip_frame()).translation.vector;
    let r = TASK_FRAME_RPY_DEG.map(f64::to_radians);
    let task_frame = Rotation3::from_euler_angles(r[0], r[1], r[2]);
    let in_task = task_frame.inverse() * tip;
    let n = model.dof();
    let range = |lo: Vec<f64>, hi: Vec<f64>| Bounds::Range {
        lower: Trajectory::Constant(lo),
        upper: Trajectory::Constant(hi),
    };
    let torque = TaskSpec::new(
        "torque_limits",
        FunctionSpec::JointTorque(JointRows::default()),
        range(vec![-50.0; n], vec![50.0; n]),
    )
    .with_gain(vec![20.0]);
    let orientation = TaskSpec::new(
        "orientation",
        FunctionSpec::CartesianPose(cartesian_pose::Spec {
            axes: Some(vec![Axis::Rx, Axis::Ry, Axis::Rz]),
            ..cartesian_pose::Spec::default()
        }),
        Bounds::Equal(Trajectory::Constant(vec![0.0; 3])),
    )
    .with_gain(vec![10.0]);
    let wrench = TaskSpec::new(
        "wrench",
        FunctionSpec::Wrench(wrench::Spec {
            axes: Some(vec![Axis::X, Axis::Y, Axis::Z]),
            task_frame_rpy_deg: TASK_FRAME_RPY_DEG,
            ..wrench::Spec::default()
        }),
        range(vec![10.0, -10.0, -10.0], vec![10.0, 10.0, 10.0]),
    )
    .with_gain(vec![5.0]);
    let circle = Trajectory::Circle {
        center: vec![in_task.x, in_task.y - 0.1, in_task.z],
        u: vec![0.0, 1.0, 0.0],
        v: vec![0.0, 0.0, 1.0],
        radius: 0.1,
        frequency: 0.1,
        phase: 0.0,
        t0: 0.0,
    };
    let position = TaskSpec::new(
        "position",
        FunctionSpec::CartesianPose(cartesian_pose::Spec {
            axes: Some(vec![Axis::X, Axis::Y, Axis::Z]),
            task_frame_rpy_deg: TASK_FRAME_RPY_DEG,
            ..cartesian_pose::Spec::default()
        }),
        Bounds::Equal(circle),
    )
    .with_gain(vec![10.0]);
    let posture = TaskSpec::new(
        "posture",
        FunctionSpec::JointPosition(JointRows::default()),
        Bounds::Equal(Trajectory::Constant(vec![0.0; n])),
    )
    .with_gain(vec![1.0]);
    let levels = vec![
        Level::new("1 torque limits", vec![torque]),
        Level::new("2 orientation", vec![orientation]),
        Level::new("3 wrench", vec![wrench]),
        Level::new("4 position", vec![position]),
        Level::new("5 posture", vec![posture]),
    ];
    let mut config = SpgConfig::paper(&model, 200.0, 10.0);
    config.solver.kind = solver;
    SetPointGenerator::new(model, config, Stack { levels }, &Q_CONTACT).unwrap()
}

/// Loads the springs against the table (q held) until the wrench task is in contact, then
/// prints per-level and whole-step statistics over 2000 steps. Returns the time reached.
fn warm_up(name: &str, spg: &mut SetPointGenerator) -> f64 {
    let mut t = 0.0;
    for _ in 0..500 {
        let r = spg.step(t, &Q_CONTACT, Some(&[0.0; 7]));
        assert_eq!(r.outcome, StepOutcome::Solved);
        t += 0.002;
    }
    let steps = 2000;
    let mut per_level: Vec<Vec<f64>> = vec![Vec::new(); spg.report().levels.len()];
    let mut whole = Vec::new();
    let mut iterations = vec![0u32; spg.report().levels.len()];
    let mut handed = vec![0u32; spg.report().levels.len()];
    let mut allocations = 0;
    for _ in 0..steps {
        let (r, a) = allocations_during(|| spg.step(t, &Q_CONTACT, Some(&[0.0; 7])));
        allocations += a;
        for (((acc, l), it), h) in per_level
            .iter_mut()
            .zip(&r.levels)
            .zip(&mut iterations)
            .zip(&mut handed)
        {
            acc.push(l.seconds);
            *it = (*it).max(l.iterations);
            *h += u32::from(l.active_set_failure.is_some());
        }
        whole.push(r.seconds);
        t += 0.002;
    }
    let allocations = allocations as f64 / steps as f64;
    whole.sort_by(f64::total_cmp);
    eprintln!(
        "spg_step/{name}: whole step median {:.1} µs, p99 {:.1} µs, max {:.1} µs; heap \
         allocations per step: {allocations:.1}",
        whole[steps / 2] * 1e6,
        whole[steps * 99 / 100] * 1e6,
        whole[steps - 1] * 1e6
    );
    for (((l, times), it), h) in spg
        .report()
        .levels
        .iter()
        .zip(&mut per_level)
        .zip(&iterations)
        .zip(&handed)
    {
        times.sort_by(f64::total_cmp);
        eprintln!(
            "  {:<16} median {:>6.1} µs, at most {it} iterations, {h} of {steps} handed to \
             Clarabel",
            l.name,
            times[times.len() / 2] * 1e6,
        );
    }
    t
}

fn spg_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("spg_step");
    for (name, solver) in [
        ("table1_c", SolverKind::ActiveSet),
        ("table1_c_clarabel", SolverKind::Clarabel),
    ] {
        let mut spg = table1_c(solver);
        let mut t = warm_up(name, &mut spg);
        group.bench_function(name, |b| {
            b.iter(|| {
                t += 0.002;
                let r = spg.step(t, black_box(&Q_CONTACT), Some(&[0.0; 7]));
                black_box(r.qdot_v[0]);
            })
        });
    }
    group.finish();
}

/// One step of a run in progress at `t`: the robot 2 mrad behind the set-point, at rest.
fn follow(spg: &mut SetPointGenerator, t: f64, q: &mut [f64], qdot: &[f64]) -> f64 {
    let seconds = spg.step(t, q, Some(qdot)).seconds;
    for (q, v) in q.iter_mut().zip(spg.q_v()) {
        *q = v - 0.002;
    }
    seconds
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn first_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("spg_step");
    for (name, file) in [
        ("table1_c", "scenes/table1_c.toml"),
        ("fr3_press", "scenes/fr3/press_circle.toml"),
    ] {
        let scene = Scene::load(format!("{}/../../{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let q0 = scene.file.robot.q0.clone();
        let zeros = vec![0.0; q0.len()];
        let (mut firsts, mut allocations) = (Vec::new(), 0);
        for _ in 0..200 {
            let mut spg = scene.spg_generator().unwrap();
            let (seconds, a) = allocations_during(|| spg.step(0.0, &q0, Some(&zeros)).seconds);
            firsts.push(seconds);
            allocations += a;
        }
        let mut spg = scene.spg_generator().unwrap();
        let (mut q, mut t) = (q0.clone(), 0.0);
        for _ in 0..500 {
            follow(&mut spg, t, &mut q, &zeros);
            t += scene.spg.dt;
        }
        let mut steady: Vec<f64> = (0..2000)
            .map(|_| {
                t += scene.spg.dt;
                follow(&mut spg, t, &mut q, &zeros)
            })
            .collect();
        firsts.sort_by(f64::total_cmp);
        steady.sort_by(f64::total_cmp);
        let p99 = quantile(&steady, 0.99);
        eprintln!(
            "spg_step/{name} scene: first step median {:.1} µs, max {:.1} µs ({} allocations in \
             200); steady steps median {:.1} µs, p99 {:.1} µs, max {:.1} µs; first step's median \
             / steady p99 = {:.2}",
            quantile(&firsts, 0.5) * 1e6,
            firsts[firsts.len() - 1] * 1e6,
            allocations,
            quantile(&steady, 0.5) * 1e6,
            p99 * 1e6,
            steady[steady.len() - 1] * 1e6,
            quantile(&firsts, 0.5) / p99
        );
        group.bench_function(format!("first_step_{name}"), |b| {
            b.iter_batched(
                || scene.spg_generator().unwrap(),
                |mut spg| {
                    black_box(spg.step(0.0, black_box(&q0), Some(&zeros)).qdot_v[0]);
                    spg
                },
                BatchSize::SmallInput,
            )
        });
        group.bench_function(format!("steady_step_{name}"), |b| {
            b.iter(|| {
                t += scene.spg.dt;
                black_box(follow(&mut spg, t, &mut q, &zeros))
            })
        });
    }
    group.finish();
}

/// `spg_step/fr3_wipe_moving` and `…_compensated`: a step of the FR3 wipe's stack with every
/// joint moving at 0.05 rad/s (above the 5 mrad/s threshold), the paper's estimate against the
/// one that takes out the moving joints' friction and the damper (`spg.friction_compensation`).
fn compensation(c: &mut Criterion) {
    let mut group = c.benchmark_group("spg_step");
    let file = "scenes/skills/fr3_wipe.toml";
    for (name, compensate) in [
        ("fr3_wipe_moving", None),
        ("fr3_wipe_moving_compensated", Some(0.005)),
    ] {
        let mut scene =
            Scene::load(format!("{}/../../{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        scene.spg.friction.compensate_above = compensate;
        let mut spg = scene.spg_generator().unwrap();
        let qdot = vec![0.05; scene.file.robot.q0.len()];
        let (mut q, mut t) = (scene.file.robot.q0.clone(), 0.0);
        for _ in 0..500 {
            follow(&mut spg, t, &mut q, &qdot);
            t += scene.spg.dt;
        }
        group.bench_function(name, |b| {
            b.iter(|| {
                t += scene.spg.dt;
                black_box(follow(&mut spg, t, &mut q, &qdot))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, spg_step, first_step, compensation);
criterion_main!(benches);
