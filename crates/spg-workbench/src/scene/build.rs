//! From the raw scene format to the SPG's and the simulator's configurations.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use spg_core::{
    Environment, JointFriction, JointLimitConfig, Obstacle as SpgObstacle, SolverConfig, SpgConfig,
    Stack, TankConfig,
};
use spg_robot::damping_for_ratio;
use spg_robot::{RobotModel, read_urdf, urdf_rs};
use spg_sim::{DiscreteLaw, Law, Obstacle, QdotSource, RobotIfc, Sensing, Shape, SimConfig};

use super::format::{IfcSpec, LawName, PerJoint, QdotName, SceneFile, ShapeKind};
use super::surface::SurfaceContext;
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

/// The damping ratio a scene gets when it gives neither `damping` nor `damping_ratio`.
const DEFAULT_DAMPING_RATIO: f64 = 0.7;

/// The physics step when the scene gives none and the robot's controller is not faster (s).
const DEFAULT_PHYSICS_DT: f64 = 0.001;

/// Checks a parsed scene file section by section and builds what the runner couples.
pub(super) fn scene(path: &Path, file: SceneFile) -> Result<Scene, SceneError> {
    let (model, urdf, parsed) = robot_model(path, &file)?;
    let ifc = robot_ifc(path, &file.robot.ifc, model.dof())?;
    let (stiffness, damping) = ifc_gains(path, &file, &model, &ifc.armature)?;
    // The robot's residual joint friction the SPG knows of: its preset's (the estimate's band).
    let friction = JointFriction {
        coulomb: ifc.coulomb.clone(),
        viscous: ifc.viscous.clone(),
        compensate_above: file.spg.friction_compensation,
    };
    let spg = spg_config(path, &file, &model, (&stiffness, &damping), friction)?;
    let surfaces = SurfaceContext {
        path,
        model: &model,
        q0: &file.robot.q0,
        armature: &ifc.armature,
    };
    let obstacles = obstacles(path, &file, &surfaces)?;
    let sim = sim_config(path, &file, urdf, &model, &spg, obstacles, ifc)?;
    positive(path, "run.duration", file.run.duration)?;
    events(path, &file, &sim.obstacles)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let stack = Stack {
        levels: file.levels.clone(),
    };
    let environment = environment(&sim.obstacles);
    Ok(Scene {
        path: path.to_path_buf(),
        name,
        file,
        model,
        spg,
        sim,
        stack,
        application: None,
        environment,
        urdf: parsed,
    })
}

/// `[robot]`: the chain from the URDF (relative to the scene file) and a checked `q0`.
fn robot_model(
    path: &Path,
    file: &SceneFile,
) -> Result<(RobotModel, PathBuf, urdf_rs::Robot), SceneError> {
    let robot = &file.robot;
    let urdf = path.parent().unwrap_or(Path::new(".")).join(&robot.urdf);
    let urdf_err = |e: spg_robot::ModelError| SceneError::new(path, "robot.urdf", e.to_string());
    let parsed = read_urdf(&urdf).map_err(urdf_err)?;
    let model = RobotModel::from_urdf(&parsed, &robot.base, &robot.tip).map_err(urdf_err)?;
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
    Ok((model, urdf, parsed))
}

/// The IFC presets (`robot.ifc.preset`): name, file (for messages) and contents. One source
/// for both engines: the MuJoCo models read the same files.
pub const IFC_PRESETS: [(&str, &str, &str); 3] = [
    (
        "ideal",
        "assets/ifc/ideal.toml",
        include_str!("../../../../assets/ifc/ideal.toml"),
    ),
    (
        "franka",
        "assets/ifc/franka.toml",
        include_str!("../../../../assets/ifc/franka.toml"),
    ),
    (
        "lbr",
        "assets/ifc/lbr.toml",
        include_str!("../../../../assets/ifc/lbr.toml"),
    ),
];

/// The preset a scene gets when it names none.
pub const DEFAULT_IFC_PRESET: &str = "ideal";

/// A preset alone, for a chain of `n` joints (what a scene with only `[robot.ifc] preset =
/// name` gets; benches and tools build a robot with it).
pub fn ifc_preset(name: &str, n: usize) -> Result<RobotIfc, SceneError> {
    let spec = IfcSpec {
        preset: Some(name.to_string()),
        ..IfcSpec::default()
    };
    robot_ifc(Path::new(&format!("assets/ifc/{name}.toml")), &spec, n)
}

/// A preset's file (for messages) and text: a shipped one by name, or a preset file of the
/// user's (a path ending in `.toml`, relative to the scene's folder; what `spg identify`
/// writes), which names no preset of its own.
fn preset_text(path: &Path, name: &str) -> Result<(String, String), SceneError> {
    let err = |reason: String| SceneError::new(path, "robot.ifc.preset", reason);
    if name.ends_with(".toml") {
        let file = path.parent().unwrap_or(Path::new(".")).join(name);
        let text = std::fs::read_to_string(&file).map_err(|e| {
            err(format!(
                "{}: cannot read the preset file: {e}",
                file.display()
            ))
        })?;
        return Ok((file.display().to_string(), text));
    }
    match IFC_PRESETS.iter().find(|(p, _, _)| *p == name) {
        Some(&(_, file, text)) => Ok((file.to_string(), text.to_string())),
        None => {
            let names: Vec<&str> = IFC_PRESETS.iter().map(|(p, _, _)| *p).collect();
            Err(err(format!(
                "no preset '{name}' (there are: {}; or a preset file, `<path>.toml`)",
                names.join(", ")
            )))
        }
    }
}

/// `[robot.ifc]` over its preset: the robot's controller, drives and sensors.
fn robot_ifc(path: &Path, spec: &IfcSpec, n: usize) -> Result<RobotIfc, SceneError> {
    let name = spec.preset.as_deref().unwrap_or(DEFAULT_IFC_PRESET);
    let (file, text) = preset_text(path, name)?;
    let preset: IfcSpec = toml::from_str(&text).map_err(|e| {
        SceneError::new(path, "robot.ifc.preset", format!("{file}: {}", e.message()))
    })?;
    if let Some(inner) = &preset.preset {
        return Err(SceneError::new(
            path,
            "robot.ifc.preset",
            format!("{file}: a preset file gives every key itself; it names no preset ('{inner}')"),
        ));
    }
    let given = spec.clone();
    let merged = spec.clone().or(preset);
    // A per-joint value of the scene's, or the preset's (named so in an error).
    let joints = |key: &str, scene: &Option<PerJoint>, value: &Option<PerJoint>| {
        let full = format!("robot.ifc.{key}");
        let Some(v) = value else {
            return Ok(Vec::new());
        };
        let values = per_joint(path, &full, v, n).map_err(|e| {
            if scene.is_none() {
                SceneError::new(
                    path,
                    full.clone(),
                    format!(
                        "{} (from the '{name}' preset, {file}: give robot.ifc.{key} for this \
                         robot)",
                        e.reason
                    ),
                )
            } else {
                e
            }
        })?;
        Ok::<_, SceneError>(values)
    };
    let off_if_zero = |key: &str, v: Option<f64>| -> Result<Option<f64>, SceneError> {
        match v {
            None => Ok(None),
            Some(0.0) => Ok(None),
            Some(x) if x.is_finite() && x > 0.0 => Ok(Some(x)),
            Some(x) => Err(SceneError::new(
                path,
                format!("robot.ifc.{key}"),
                format!("must be positive (0: none), got {x}"),
            )),
        }
    };
    let law = match merged.law.unwrap_or(LawName::Implicit) {
        LawName::Implicit => Law::Implicit,
        LawName::Discrete => Law::Discrete(DiscreteLaw {
            rate_hz: merged.rate_hz.ok_or_else(|| {
                SceneError::new(path, "robot.ifc.rate_hz", "the discrete law needs its rate")
            })?,
            delay_cycles: merged.delay_cycles.unwrap_or(0),
            setpoint_latency: merged.setpoint_latency.unwrap_or(0.0),
            torque_rate_limit: off_if_zero("torque_rate_limit", merged.torque_rate_limit)?,
            lowpass_hz: off_if_zero("lowpass_hz", merged.lowpass_hz)?,
        }),
    };
    let defaults = Sensing::default();
    Ok(RobotIfc {
        law,
        armature: joints("armature", &given.armature, &merged.armature)?,
        coulomb: joints("coulomb", &given.coulomb, &merged.coulomb)?,
        viscous: joints("viscous", &given.viscous, &merged.viscous)?,
        sensing: Sensing {
            q_resolution: merged.q_resolution.unwrap_or(defaults.q_resolution),
            q_noise: merged.q_noise.unwrap_or(defaults.q_noise),
            qdot: match merged.qdot {
                Some(QdotName::Difference) => QdotSource::Difference,
                Some(QdotName::Measured) | None => QdotSource::Measured,
            },
            qdot_noise: merged.qdot_noise.unwrap_or(defaults.qdot_noise),
            lost_probability: merged.lost_probability.unwrap_or(defaults.lost_probability),
            max_lost_cycles: merged.max_lost_cycles.unwrap_or(defaults.max_lost_cycles),
            lost_error: merged.lost_error.unwrap_or(defaults.lost_error),
            seed: merged.seed.unwrap_or(defaults.seed),
        },
    })
}

/// `[robot]`: the IFC's K and D (D given, or from a damping ratio of each joint's inertia with
/// its drive's rotor inertia).
fn ifc_gains(
    path: &Path,
    file: &SceneFile,
    model: &RobotModel,
    armature: &[f64],
) -> Result<(Vec<f64>, Vec<f64>), SceneError> {
    let robot = &file.robot;
    let n = model.dof();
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
            let zeta = positive(
                path,
                "robot.damping_ratio",
                ratio.unwrap_or(DEFAULT_DAMPING_RATIO),
            )?;
            damping_for_ratio(model, &stiffness, armature, zeta)
                .map_err(|e| SceneError::new(path, "robot.damping_ratio", e.to_string()))?
        }
    };
    Ok((stiffness, damping))
}

/// `[spg]` with the robot's gains and limits.
fn spg_config(
    path: &Path,
    file: &SceneFile,
    model: &RobotModel,
    (stiffness, damping): (&[f64], &[f64]),
    friction: JointFriction,
) -> Result<SpgConfig, SceneError> {
    let robot = &file.robot;
    let n = model.dof();
    let mut limits = JointLimitConfig::from_model(model, 0.0);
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
    Ok(SpgConfig {
        dt: positive(path, "spg.dt", file.spg.dt)?,
        rho: positive(path, "spg.rho", file.spg.rho)?,
        stiffness: stiffness.to_vec(),
        damping: damping.to_vec(),
        limits,
        tank: TankConfig {
            enabled: tank.enabled,
            initial: per_joint(path, "spg.tank.initial", &tank.initial, n)?,
            max: per_joint(path, "spg.tank.max", &tank.max, n)?,
            shuffle_power: per_joint(path, "spg.tank.shuffle_power", &tank.shuffle_power, n)?,
        },
        solver: SolverConfig::with_kind(file.spg.solver.map(Into::into).unwrap_or_default()),
        friction,
    })
}

/// `[[obstacles]]`.
fn obstacles(
    path: &Path,
    file: &SceneFile,
    surfaces: &SurfaceContext,
) -> Result<Vec<Obstacle>, SceneError> {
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
            ShapeKind::Capsule => Shape::Capsule {
                radius: need(o.radius, "radius")?,
                length: need(o.length, "length")?,
            },
        };
        let r = o.rpy_deg.map(f64::to_radians);
        let rotation = UnitQuaternion::from_euler_angles(r[0], r[1], r[2]);
        let (surface, friction) = surfaces.resolve(&key, o, &rotation)?;
        let obstacle = Obstacle {
            name: o.name.clone(),
            shape,
            position: Vector3::from(o.position),
            rotation,
            friction,
            restitution: o.restitution,
            surface,
        };
        // The obstacle names its fields under the prefix it is given: the scene key.
        obstacle.validate(&key).map_err(|e| match e {
            spg_sim::SimError::Config { field, reason } => SceneError::new(path, field, reason),
            other => SceneError::new(path, key.clone(), other.to_string()),
        })?;
        obstacles.push(obstacle);
    }
    Ok(obstacles)
}

/// `[run]` and the robot as the simulator needs them.
fn sim_config(
    path: &Path,
    file: &SceneFile,
    urdf: PathBuf,
    model: &RobotModel,
    spg: &SpgConfig,
    obstacles: Vec<Obstacle>,
    ifc: RobotIfc,
) -> Result<SimConfig, SceneError> {
    let robot = &file.robot;
    let run = &file.run;
    // 1 ms steps, or the robot controller's cycle where it is shorter.
    let physics_dt = match (run.physics_dt, &ifc.law) {
        (Some(dt), _) => dt,
        (None, Law::Discrete(l)) => l.period().min(DEFAULT_PHYSICS_DT),
        (None, Law::Implicit) => DEFAULT_PHYSICS_DT,
    };
    let sim = SimConfig {
        urdf,
        base_link: robot.base.clone(),
        tip_link: robot.tip.clone(),
        stiffness: spg.stiffness.clone(),
        damping: spg.damping.clone(),
        q0: robot.q0.clone(),
        dt: positive(path, "run.physics_dt", physics_dt)?,
        substeps: run.substeps,
        solver_iterations: run.solver_iterations,
        drive: run.joint_drive.into(),
        setpoint_period: spg.dt,
        merge_fixed_links: SimConfig::DEFAULT_MERGE_FIXED_LINKS,
        friction_in_bias_pass: SimConfig::DEFAULT_FRICTION_IN_BIAS_PASS,
        prune_idle_limits: SimConfig::DEFAULT_PRUNE_IDLE_LIMITS,
        obstacles,
        ifc,
    };
    sim.validate(model.dof()).map_err(|e| match e {
        spg_sim::SimError::Config { field, reason } => {
            // The simulator's field names and the scene keys they come from.
            let key = match field.as_str() {
                "setpoint_period" => "spg.dt".to_string(),
                "substeps" => "run.substeps".to_string(),
                "solver_iterations" => "run.solver_iterations".to_string(),
                "dt" => "run.physics_dt".to_string(),
                f => format!("robot.{f}"),
            };
            SceneError::new(path, key, reason)
        }
        other => SceneError::new(path, "robot", other.to_string()),
    })?;
    Ok(sim)
}

/// `[[events]]`: times, obstacles that exist, one change each.
fn events(path: &Path, file: &SceneFile, obstacles: &[Obstacle]) -> Result<(), SceneError> {
    for (i, e) in file.events.iter().enumerate() {
        let key = format!("events[{i}]");
        if !(e.t.is_finite() && e.t >= 0.0) {
            return Err(SceneError::new(
                path,
                format!("{key}.t"),
                format!("must be a time ≥ 0, got {}", e.t),
            ));
        }
        if !obstacles.iter().any(|o| o.name == e.obstacle) {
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
        match (e.position.is_some(), e.duration, e.speed) {
            (false, None, None) => {}
            (false, _, _) => {
                return Err(SceneError::new(
                    path,
                    key,
                    "a removal takes no `duration` or `speed`",
                ));
            }
            (true, None, None) => {
                return Err(SceneError::new(
                    path,
                    key,
                    "a move needs `duration` (s) or `speed` (m/s): obstacles move as real ones \
                     do, not in one physics step",
                ));
            }
            (true, Some(_), Some(_)) => {
                return Err(SceneError::new(
                    path,
                    key,
                    "give `duration` or `speed`, not both",
                ));
            }
            (true, duration, speed) => {
                let (field, v) = duration.map_or(("speed", speed), |d| ("duration", Some(d)));
                let v = v.expect("one of the two");
                if !(v.is_finite() && v > 0.0) {
                    return Err(SceneError::new(
                        path,
                        format!("{key}.{field}"),
                        format!("must be positive and finite, got {v}"),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The obstacles as the SPG knows them: shape and pose, nothing of the physics.
fn environment(obstacles: &[Obstacle]) -> Environment {
    Environment {
        obstacles: obstacles
            .iter()
            .map(|o| SpgObstacle {
                name: o.name.clone(),
                geometry: o.shape,
                pose: Isometry3::from_parts(Translation3::from(o.position), o.rotation),
            })
            .collect(),
    }
}
