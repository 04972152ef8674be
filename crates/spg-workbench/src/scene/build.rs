//! From the raw scene format to the SPG's and the simulator's configurations.

use std::path::Path;

use nalgebra::{DMatrix, Rotation3, UnitQuaternion, Vector3};
use spg_core::task::cartesian_pose::{CartesianPose, OrientationReference};
use spg_core::task::joint_position::JointPosition;
use spg_core::task::joint_torque::JointTorque;
use spg_core::task::wrench::Wrench;
use spg_core::{
    Bounds, JointLimitConfig, Level, SolverConfig, SpgConfig, Stack, Subspace, TankConfig, Task,
    Trajectory,
};
use spg_robot::{PinvDamping, RobotData, RobotModel, forward_kinematics};
use spg_sim::{Obstacle, Shape, SimConfig, damping_for_ratio};

use super::format::{
    BoundSpec, FunctionSpec, OrientationSpec, PerJoint, SceneFile, ShapeKind, TaskKind, TaskSpec,
};
use super::{Scene, SceneError};

fn per_joint(path: &Path, key: &str, v: &PerJoint, n: usize) -> Result<Vec<f64>, SceneError> {
    let values = match v {
        PerJoint::All(x) => vec![*x; n],
        PerJoint::Each(xs) if xs.len() == n => xs.clone(),
        PerJoint::Each(xs) => {
            return Err(SceneError::new(
                path,
                key,
                format!(
                    "expected {n} values (one per joint) or one value, got {}",
                    xs.len()
                ),
            ));
        }
    };
    if let Some(i) = values.iter().position(|x| x.is_nan()) {
        return Err(SceneError::new(path, format!("{key}[{i}]"), "is NaN"));
    }
    Ok(values)
}

fn positive(path: &Path, key: &str, v: f64) -> Result<f64, SceneError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SceneError::new(
            path,
            key,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

fn rotation_deg(rpy: [f64; 3]) -> Rotation3<f64> {
    let r = rpy.map(f64::to_radians);
    Rotation3::from_euler_angles(r[0], r[1], r[2])
}

pub(super) fn scene(path: &Path, file: SceneFile) -> Result<Scene, SceneError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let robot = &file.robot;
    let urdf = dir.join(&robot.urdf);
    let model = RobotModel::from_urdf_file(&urdf, &robot.base, &robot.tip)
        .map_err(|e| SceneError::new(path, "robot.urdf", e.to_string()))?;
    let n = model.dof();
    if robot.q0.len() != n {
        return Err(SceneError::new(
            path,
            "robot.q0",
            format!("expected {n} values, got {}", robot.q0.len()),
        ));
    }
    if let Some(i) = robot.q0.iter().position(|q| !q.is_finite()) {
        return Err(SceneError::new(
            path,
            format!("robot.q0[{i}]"),
            "is not finite",
        ));
    }
    let stiffness = per_joint(path, "robot.stiffness", &robot.stiffness, n)?;
    for (i, k) in stiffness.iter().enumerate() {
        positive(path, &format!("robot.stiffness[{i}]"), *k)?;
    }
    let damping = match (&robot.damping, robot.damping_ratio) {
        (Some(_), Some(_)) => {
            return Err(SceneError::new(
                path,
                "robot.damping",
                "give either damping or damping_ratio, not both",
            ));
        }
        (Some(d), None) => per_joint(path, "robot.damping", d, n)?,
        (None, ratio) => {
            let zeta = positive(path, "robot.damping_ratio", ratio.unwrap_or(0.7))?;
            damping_for_ratio(&model, &stiffness, zeta)
                .map_err(|e| SceneError::new(path, "robot.damping_ratio", e.to_string()))?
        }
    };
    let mut limits = JointLimitConfig::from_model(&model, 0.0);
    limits.acceleration = per_joint(
        path,
        "robot.acceleration_limit",
        &robot.acceleration_limit,
        n,
    )?;
    if let Some(v) = &robot.limits.lower {
        limits.lower = per_joint(path, "robot.limits.lower", v, n)?;
    }
    if let Some(v) = &robot.limits.upper {
        limits.upper = per_joint(path, "robot.limits.upper", v, n)?;
    }
    if let Some(v) = &robot.limits.velocity {
        limits.velocity = per_joint(path, "robot.limits.velocity", v, n)?;
    }
    let tank = &file.spg.tank;
    let spg = SpgConfig {
        dt: positive(path, "spg.dt", file.spg.dt)?,
        rho: positive(path, "spg.rho", file.spg.rho)?,
        stiffness: stiffness.clone(),
        damping: damping.clone(),
        limits,
        tank: TankConfig {
            enabled: tank.enabled,
            initial: per_joint(path, "spg.tank.initial", &tank.initial, n)?,
            max: per_joint(path, "spg.tank.max", &tank.max, n)?,
            shuffle_power: per_joint(path, "spg.tank.shuffle_power", &tank.shuffle_power, n)?,
        },
        solver: SolverConfig::with_kind(file.spg.solver.map(Into::into).unwrap_or_default()),
    };

    let run = &file.run;
    let mut obstacles = Vec::new();
    for (i, o) in file.obstacles.iter().enumerate() {
        let key = format!("obstacles[{i}]");
        let need = |v: Option<f64>, field: &str| {
            v.ok_or_else(|| {
                SceneError::new(
                    path,
                    format!("{key}.{field}"),
                    format!("a {:?} needs `{field}`", o.shape).to_lowercase(),
                )
            })
        };
        let shape = match o.shape {
            ShapeKind::Box => Shape::Box {
                size: Vector3::from(o.size.ok_or_else(|| {
                    SceneError::new(path, format!("{key}.size"), "a box needs `size`")
                })?),
            },
            ShapeKind::Cylinder => Shape::Cylinder {
                radius: need(o.radius, "radius")?,
                length: need(o.length, "length")?,
            },
            ShapeKind::Sphere => Shape::Sphere {
                radius: need(o.radius, "radius")?,
            },
        };
        let r = o.rpy_deg.map(f64::to_radians);
        let obstacle = Obstacle {
            name: o.name.clone(),
            shape,
            position: Vector3::from(o.position),
            rotation: UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
            friction: o.friction,
            restitution: o.restitution,
        };
        obstacle.validate(&key).map_err(|e| match e {
            spg_sim::SimError::Config { field, reason } => SceneError::new(
                path,
                field.replace(&format!("{key} ('{}')", o.name), &key),
                reason,
            ),
            other => SceneError::new(path, key.clone(), other.to_string()),
        })?;
        obstacles.push(obstacle);
    }
    let sim = SimConfig {
        urdf: urdf.clone(),
        base_link: robot.base.clone(),
        tip_link: robot.tip.clone(),
        stiffness,
        damping,
        q0: robot.q0.clone(),
        dt: positive(path, "run.physics_dt", run.physics_dt)?,
        substeps: run.substeps,
        setpoint_period: spg.dt,
        obstacles,
    };
    sim.validate(n).map_err(|e| match e {
        spg_sim::SimError::Config { field, reason } => {
            let key = match field.as_str() {
                "setpoint_period" => "spg.dt".to_string(),
                "substeps" => "run.substeps".to_string(),
                "dt" => "run.physics_dt".to_string(),
                f => format!("robot.{f}"),
            };
            SceneError::new(path, key, reason)
        }
        other => SceneError::new(path, "robot", other.to_string()),
    })?;
    positive(path, "run.duration", run.duration)?;
    for (i, e) in file.events.iter().enumerate() {
        let key = format!("events[{i}]");
        if !(e.t.is_finite() && e.t >= 0.0) {
            return Err(SceneError::new(
                path,
                format!("{key}.t"),
                format!("must be a time ≥ 0, got {}", e.t),
            ));
        }
        if !sim.obstacles.iter().any(|o| o.name == e.obstacle) {
            return Err(SceneError::new(
                path,
                format!("{key}.obstacle"),
                format!("no obstacle named '{}'", e.obstacle),
            ));
        }
        if e.remove == e.position.is_some() {
            return Err(SceneError::new(
                path,
                key,
                "an event either removes an obstacle or gives it a new position",
            ));
        }
        if e.position.is_some_and(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(SceneError::new(
                path,
                format!("{key}.position"),
                "must be finite",
            ));
        }
    }
    if file.levels.is_empty() {
        return Err(SceneError::new(
            path,
            "levels",
            "the stack needs at least one level",
        ));
    }
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let scene = Scene {
        path: path.to_path_buf(),
        name,
        file,
        model,
        spg,
        sim,
    };
    // Tasks: checked by building them once.
    stack(&scene)?;
    Ok(scene)
}

const AXES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

fn subspace(
    path: &Path,
    key: &str,
    t: &TaskSpec,
    model: &RobotModel,
) -> Result<Subspace, SceneError> {
    let n = model.dof();
    let cartesian = matches!(t.kind, TaskKind::CartesianPose | TaskKind::Wrench);
    let err = |field: &str, reason: String| SceneError::new(path, format!("{key}.{field}"), reason);
    if let Some(rows) = &t.subspace {
        if t.axes.is_some() || t.joints.is_some() {
            return Err(err(
                "subspace",
                "give either subspace or axes/joints, not both".into(),
            ));
        }
        let full = if cartesian { 6 } else { n };
        let m = rows.first().map_or(0, Vec::len);
        if rows.len() != full || rows.iter().any(|r| r.len() != m) {
            return Err(err(
                "subspace",
                format!("must be {full} rows of equal length"),
            ));
        }
        let matrix = DMatrix::from_fn(full, m, |i, j| rows[i][j]);
        return Subspace::explicit(matrix).map_err(|e| err("subspace", e));
    }
    if cartesian {
        if t.joints.is_some() {
            return Err(err(
                "joints",
                "Cartesian tasks select `axes`, not `joints`".into(),
            ));
        }
        let names: Vec<String> = t
            .axes
            .clone()
            .unwrap_or_else(|| AXES.iter().map(|s| s.to_string()).collect());
        let mut axes = Vec::new();
        for (i, a) in names.iter().enumerate() {
            let k = AXES.iter().position(|x| x == a).ok_or_else(|| {
                err(
                    &format!("axes[{i}]"),
                    format!("unknown axis '{a}' (x, y, z, rx, ry, rz)"),
                )
            })?;
            axes.push(k);
        }
        Subspace::cartesian(&rotation_deg(t.task_frame_rpy_deg), &axes).map_err(|e| err("axes", e))
    } else {
        if t.axes.is_some() {
            return Err(err(
                "axes",
                "joint tasks select `joints`, not `axes`".into(),
            ));
        }
        if t.task_frame_rpy_deg != [0.0; 3] {
            return Err(err(
                "task_frame_rpy_deg",
                "joint tasks have no task frame".into(),
            ));
        }
        let joints: Vec<usize> = t.joints.clone().unwrap_or_else(|| (0..n).collect());
        Subspace::rows(n, &joints).map_err(|e| err("joints", e))
    }
}

/// The task's value at the start, for `"initial"` bounds.
fn initial_value(
    scene: &Scene,
    t: &TaskSpec,
    s: &Subspace,
    reference: Option<UnitQuaternion<f64>>,
) -> Vec<f64> {
    let model = &scene.model;
    let q0 = &scene.file.robot.q0;
    let full: Vec<f64> = match t.kind {
        TaskKind::JointPosition => q0.clone(),
        TaskKind::JointTorque => vec![0.0; model.dof()],
        TaskKind::Wrench => vec![0.0; 6],
        TaskKind::CartesianPose => {
            let mut data = RobotData::new(model);
            forward_kinematics(model, &mut data, q0).expect("q0 is checked");
            let frame = model
                .frame_id(t.frame.as_deref().unwrap_or(&scene.file.robot.tip))
                .expect("frame is checked");
            let pose = data.frame_pose(frame);
            let err = reference.map_or(Vector3::zeros(), |r| {
                (pose.rotation * r.inverse()).scaled_axis()
            });
            let p = pose.translation.vector;
            vec![p.x, p.y, p.z, err.x, err.y, err.z]
        }
    };
    let full = nalgebra::DVector::from_vec(full);
    (s.matrix().transpose() * full).iter().copied().collect()
}

fn trajectory(
    path: &Path,
    key: &str,
    spec: &BoundSpec,
    initial: &dyn Fn() -> Vec<f64>,
) -> Result<Trajectory, SceneError> {
    Ok(match spec {
        BoundSpec::Constant(v) => Trajectory::Constant(v.clone()),
        BoundSpec::Named(name) if name == "initial" => Trajectory::Constant(initial()),
        BoundSpec::Named(other) => {
            return Err(SceneError::new(
                path,
                key,
                format!(
                    "unknown bound '{other}' (a vector, \"initial\", or a ramp, circle or waypoints table)"
                ),
            ));
        }
        BoundSpec::Function(FunctionSpec::Ramp { from, to, t0, t1 }) => Trajectory::Ramp {
            from: from.clone(),
            to: to.clone(),
            t0: *t0,
            t1: *t1,
        },
        BoundSpec::Function(FunctionSpec::Circle {
            center,
            u,
            v,
            radius,
            frequency,
            phase_deg,
            t0,
        }) => Trajectory::Circle {
            center: center.clone(),
            u: u.clone(),
            v: v.clone(),
            radius: *radius,
            frequency: *frequency,
            phase: phase_deg.to_radians(),
            t0: *t0,
        },
        BoundSpec::Function(FunctionSpec::Waypoints { times, points }) => Trajectory::Waypoints {
            times: times.clone(),
            points: points.clone(),
        },
    })
}

fn task(scene: &Scene, key: &str, t: &TaskSpec) -> Result<Task, SceneError> {
    let path = &scene.path;
    let model = &scene.model;
    let n = model.dof();
    let frame = t.frame.as_deref().unwrap_or(&scene.file.robot.tip);
    let cartesian = matches!(t.kind, TaskKind::CartesianPose | TaskKind::Wrench);
    if cartesian && model.frame_id(frame).is_none() {
        return Err(SceneError::new(
            path,
            format!("{key}.frame"),
            format!("the robot has no frame '{frame}'"),
        ));
    }
    if !cartesian && t.frame.is_some() {
        return Err(SceneError::new(
            path,
            format!("{key}.frame"),
            "joint tasks have no frame",
        ));
    }
    if t.orientation.is_some() && t.kind != TaskKind::CartesianPose {
        return Err(SceneError::new(
            path,
            format!("{key}.orientation"),
            "only Cartesian pose tasks have a reference orientation",
        ));
    }
    let s = subspace(path, key, t, model)?;
    let reference = match &t.orientation {
        None => OrientationReference::Initial,
        Some(OrientationSpec::Named(name)) if name == "initial" => OrientationReference::Initial,
        Some(OrientationSpec::Named(other)) => {
            return Err(SceneError::new(
                path,
                format!("{key}.orientation"),
                format!("unknown orientation '{other}' (\"initial\" or [x, y, z, w])"),
            ));
        }
        Some(OrientationSpec::Quaternion([x, y, z, w])) => {
            let q = nalgebra::Quaternion::new(*w, *x, *y, *z);
            if !(q.norm() - 1.0).abs().lt(&1e-6) {
                return Err(SceneError::new(
                    path,
                    format!("{key}.orientation"),
                    "the quaternion must have unit length",
                ));
            }
            OrientationReference::Fixed(UnitQuaternion::new_normalize(q))
        }
    };
    let fixed_reference = match reference {
        OrientationReference::Fixed(r) => Some(r),
        OrientationReference::Initial => None,
    };
    let initial = || initial_value(scene, t, &s, fixed_reference);
    let bound =
        |field: &str, spec: &BoundSpec| trajectory(path, &format!("{key}.{field}"), spec, &initial);
    let bounds = match (&t.target, &t.lower, &t.upper) {
        (Some(d), None, None) => Bounds::Equal(bound("target", d)?),
        (None, Some(l), Some(u)) => Bounds::Range {
            lower: bound("lower", l)?,
            upper: bound("upper", u)?,
        },
        (None, Some(l), None) => Bounds::Lower(bound("lower", l)?),
        (None, None, Some(u)) => Bounds::Upper(bound("upper", u)?),
        (None, None, None) => {
            return Err(SceneError::new(
                path,
                key,
                "a task needs `target`, or `lower` and/or `upper`",
            ));
        }
        _ => {
            return Err(SceneError::new(
                path,
                format!("{key}.target"),
                "give either `target` or `lower`/`upper`, not both",
            ));
        }
    };
    let gain = match &t.gain {
        PerJoint::All(g) => vec![*g],
        PerJoint::Each(g) => g.clone(),
    };
    let function: Box<dyn spg_core::task::TaskFunction> = match t.kind {
        TaskKind::JointPosition => Box::new(JointPosition::new(n)),
        TaskKind::JointTorque => Box::new(JointTorque::new(n)),
        TaskKind::CartesianPose => {
            Box::new(CartesianPose::new(model, frame, reference).expect("frame is checked"))
        }
        TaskKind::Wrench => {
            Box::new(Wrench::new(model, frame, PinvDamping::default()).expect("frame is checked"))
        }
    };
    Ok(Task::new(t.name.clone(), function, bounds)
        .with_subspace(s)
        .with_gain(gain)
        .with_feed_forward(t.feed_forward))
}

pub(super) fn stack(scene: &Scene) -> Result<Stack, SceneError> {
    let mut levels = Vec::new();
    for (l, level) in scene.file.levels.iter().enumerate() {
        if level.tasks.is_empty() {
            return Err(SceneError::new(
                &scene.path,
                format!("levels[{l}].tasks"),
                "a level needs at least one task",
            ));
        }
        let tasks = level
            .tasks
            .iter()
            .enumerate()
            .map(|(k, t)| task(scene, &format!("levels[{l}].tasks[{k}]"), t))
            .collect::<Result<Vec<_>, _>>()?;
        levels.push(Level::new(level.name.clone(), tasks));
    }
    Ok(Stack { levels })
}
