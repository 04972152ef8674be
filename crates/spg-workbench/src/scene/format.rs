//! The TOML scene format as plain serde structs (documented in `scenes/README.md`).
//!
//! Every table refuses unknown keys. Vectors that may be one value for all joints are
//! [`PerJoint`]. The task stack is not mirrored here: `[[levels]]` deserialises straight into
//! `spg_core::Level` (its `serde` feature).

use serde::Deserialize;

/// A whole scene file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Free text shown in summaries.
    #[serde(default)]
    pub description: String,
    /// The robot and its IFC.
    pub robot: RobotSpec,
    /// The static environment.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Set-point generator settings.
    #[serde(default)]
    pub spg: SpgSpec,
    /// The task hierarchy, highest priority first: spg-core's own specification types.
    pub levels: Vec<spg_core::Level>,
    /// Duration and stepping of the run.
    pub run: RunSpec,
    /// Changes of the environment during the run.
    #[serde(default)]
    pub events: Vec<EventSpec>,
    /// The application's phases (`crate::skill`); none: the stack runs for the duration.
    #[serde(default)]
    pub phases: Vec<crate::skill::format::PhaseSpec>,
    /// Monitors watched in every phase.
    #[serde(default)]
    pub guards: Vec<crate::skill::format::GuardSpec>,
}

/// `[[events]]`: at time `t`, remove an obstacle or move it to a new centre.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    /// When (s).
    pub t: f64,
    /// The obstacle's name.
    pub obstacle: String,
    /// Take the obstacle out of the world.
    #[serde(default)]
    pub remove: bool,
    /// Move the obstacle's centre here (m), over `duration` or at `speed` (one of the two).
    pub position: Option<[f64; 3]>,
    /// How long the move takes (s): the obstacle moves at constant speed from where it is.
    pub duration: Option<f64>,
    /// Or the move's speed (m/s).
    pub speed: Option<f64>,
}

/// One value for every joint, or one per joint.
#[derive(Debug, Deserialize, Clone)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value on each joint.
    All(f64),
    /// One value per joint.
    Each(Vec<f64>),
}

/// `[robot]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// URDF path, relative to the scene file.
    pub urdf: String,
    /// Base link.
    #[serde(default = "default_base")]
    pub base: String,
    /// Tip link: the default task frame, and where contact wrenches are expressed.
    #[serde(default = "default_tip")]
    pub tip: String,
    /// IFC stiffness K (Nm/rad).
    pub stiffness: PerJoint,
    /// IFC damping D (Nms/rad); leave out to use `damping_ratio`.
    pub damping: Option<PerJoint>,
    /// Damping ratio at the stretched arm, used when `damping` is left out (default 0.7).
    pub damping_ratio: Option<f64>,
    /// Initial configuration (rad).
    pub q0: Vec<f64>,
    /// Acceleration limits a_M (rad/s²).
    pub acceleration_limit: PerJoint,
    /// Position and velocity limits instead of the URDF's.
    #[serde(default)]
    pub limits: LimitOverrides,
    /// The robot's own controller, drives and sensors: a preset and overrides.
    #[serde(default)]
    pub ifc: IfcSpec,
}

/// `[robot.ifc]`, and a preset file (`assets/ifc/<preset>.toml`, which has every key but
/// `preset`): what the scene gives overrides the preset's. Units and sources in
/// `scenes/README.md` and `assets/README.md`.
#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
pub struct IfcSpec {
    /// `ideal` (the default), `franka` or `lbr`.
    pub preset: Option<String>,
    /// `implicit` or `discrete`.
    pub law: Option<LawName>,
    /// The controller's rate (Hz).
    pub rate_hz: Option<f64>,
    /// Cycles between the state the law reads and its torque acting.
    pub delay_cycles: Option<u32>,
    /// Time from a command to its arrival at the controller (s).
    pub setpoint_latency: Option<f64>,
    /// Largest torque change per second (N m/s); 0: none.
    pub torque_rate_limit: Option<f64>,
    /// Cut-off of a first-order low-pass on the torque (Hz); 0: none.
    pub lowpass_hz: Option<f64>,
    /// Reflected rotor inertia (kg m²).
    pub armature: Option<PerJoint>,
    /// Dry joint friction (N m).
    pub coulomb: Option<PerJoint>,
    /// Viscous joint friction (N m s/rad).
    pub viscous: Option<PerJoint>,
    /// Position quantisation of what the SPG is given (rad); 0: none.
    pub q_resolution: Option<f64>,
    /// White noise on the positions the SPG is given (rad, standard deviation).
    pub q_noise: Option<f64>,
    /// `measured` or `difference`.
    pub qdot: Option<QdotName>,
    /// White noise on measured velocities (rad/s, standard deviation).
    pub qdot_noise: Option<f64>,
    /// Probability that a cycle's set-point packet is lost.
    pub lost_probability: Option<f64>,
    /// Lost packets in a row that stop the robot; 0: never.
    pub max_lost_cycles: Option<u32>,
    /// The error the robot names when it stops for lost packets.
    pub lost_error: Option<String>,
    /// Seed of the noise and the losses.
    pub seed: Option<u64>,
}

impl IfcSpec {
    /// `self` with every key it leaves out taken from `base`.
    pub fn or(self, base: IfcSpec) -> IfcSpec {
        IfcSpec {
            preset: self.preset.or(base.preset),
            law: self.law.or(base.law),
            rate_hz: self.rate_hz.or(base.rate_hz),
            delay_cycles: self.delay_cycles.or(base.delay_cycles),
            setpoint_latency: self.setpoint_latency.or(base.setpoint_latency),
            torque_rate_limit: self.torque_rate_limit.or(base.torque_rate_limit),
            lowpass_hz: self.lowpass_hz.or(base.lowpass_hz),
            armature: self.armature.or(base.armature),
            coulomb: self.coulomb.or(base.coulomb),
            viscous: self.viscous.or(base.viscous),
            q_resolution: self.q_resolution.or(base.q_resolution),
            q_noise: self.q_noise.or(base.q_noise),
            qdot: self.qdot.or(base.qdot),
            qdot_noise: self.qdot_noise.or(base.qdot_noise),
            lost_probability: self.lost_probability.or(base.lost_probability),
            max_lost_cycles: self.max_lost_cycles.or(base.max_lost_cycles),
            lost_error: self.lost_error.or(base.lost_error),
            seed: self.seed.or(base.seed),
        }
    }
}

/// `robot.ifc.law`.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LawName {
    /// The engine's implicit spring-damper: the ideal robot.
    Implicit,
    /// The robot's controller at its rate, late and held.
    Discrete,
}

/// `robot.ifc.qdot`.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum QdotName {
    /// The robot measures joint velocities.
    Measured,
    /// The robot reports none: differences of reported positions.
    Difference,
}

fn default_base() -> String {
    "base_link".into()
}

fn default_tip() -> String {
    "tool_tip".into()
}

/// `[robot.limits]`.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LimitOverrides {
    /// Lower position limits (rad).
    pub lower: Option<PerJoint>,
    /// Upper position limits (rad).
    pub upper: Option<PerJoint>,
    /// Velocity limits (rad/s).
    pub velocity: Option<PerJoint>,
}

/// `[[obstacles]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Name used in readouts (`table`, `obstacle`, …).
    pub name: String,
    /// `box`, `cylinder`, `sphere` or `capsule`.
    pub shape: ShapeKind,
    /// Box side lengths (m).
    pub size: Option<[f64; 3]>,
    /// Cylinder, sphere or capsule radius (m).
    pub radius: Option<f64>,
    /// Cylinder or capsule length along its z axis (m; a capsule's cylindrical part).
    pub length: Option<f64>,
    /// Centre (m, world = robot base frame).
    pub position: [f64; 3],
    /// Orientation as roll, pitch, yaw (degrees, fixed axes x-y-z).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Coulomb friction coefficient (default: the material's, else 0.5).
    pub friction: Option<f64>,
    /// Restitution (default 0).
    #[serde(default)]
    pub restitution: f64,
    /// A named surface of `assets/surfaces.toml` (its stiffness, damping and friction).
    pub material: Option<String>,
    /// The surface's normal stiffness (N/m; over the material's).
    pub stiffness: Option<f64>,
    /// The surface's normal damping (N s/m; over the material's).
    pub damping: Option<f64>,
    /// The surface's damping as a ratio for the tool's mass along the normal at `q0`.
    pub damping_ratio: Option<f64>,
    /// The largest touchdown force the scene allows on this obstacle (N): `spg check` refuses
    /// a scene whose predicted touchdown passes it, and a run's summary flags a measured one.
    pub touchdown_limit: Option<f64>,
}

/// Obstacle shapes.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// A box (`size`).
    Box,
    /// A cylinder along its z axis (`radius`, `length`).
    Cylinder,
    /// A sphere (`radius`).
    Sphere,
    /// A capsule along its z axis (`radius`, `length` of the cylindrical part).
    Capsule,
}

/// `[spg]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpgSpec {
    /// Sample time ΔT (s).
    #[serde(default = "default_spg_dt")]
    pub dt: f64,
    /// Regularisation ρ.
    #[serde(default = "default_rho")]
    pub rho: f64,
    /// The level solver; `spg_core::SolverKind::default()` when left out.
    pub solver: Option<SolverName>,
    /// The energy tank.
    #[serde(default)]
    pub tank: TankSpec,
    /// The joint speed (rad/s) above which the static estimate takes out the robot's known
    /// friction (its IFC preset's) of the joints that move; off when left out (the paper's
    /// estimate).
    pub friction_compensation: Option<f64>,
}

impl Default for SpgSpec {
    fn default() -> Self {
        SpgSpec {
            dt: default_spg_dt(),
            rho: default_rho(),
            solver: None,
            tank: TankSpec::default(),
            friction_compensation: None,
        }
    }
}

/// `spg.solver`: `active_set` or `clarabel`.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SolverName {
    /// The hot-started active-set method, Clarabel as its fallback.
    ActiveSet,
    /// Clarabel on every level.
    Clarabel,
}

impl From<SolverName> for spg_core::SolverKind {
    fn from(s: SolverName) -> spg_core::SolverKind {
        match s {
            SolverName::ActiveSet => spg_core::SolverKind::ActiveSet,
            SolverName::Clarabel => spg_core::SolverKind::Clarabel,
        }
    }
}

fn default_spg_dt() -> f64 {
    spg_core::SpgConfig::DEFAULT_DT
}

fn default_rho() -> f64 {
    spg_core::SpgConfig::DEFAULT_RHO
}

/// `[spg.tank]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TankSpec {
    /// Whether the tank bounds q̇_v.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Initial energy per joint (J).
    #[serde(default = "default_tank_initial")]
    pub initial: PerJoint,
    /// Ceiling per joint (J).
    #[serde(default = "default_tank_max")]
    pub max: PerJoint,
    /// Shuffle power per joint (W).
    #[serde(default = "zero")]
    pub shuffle_power: PerJoint,
}

impl Default for TankSpec {
    fn default() -> Self {
        TankSpec {
            enabled: true,
            initial: default_tank_initial(),
            max: default_tank_max(),
            shuffle_power: zero(),
        }
    }
}

fn yes() -> bool {
    true
}

fn default_tank_initial() -> PerJoint {
    PerJoint::All(spg_core::SpgConfig::DEFAULT_TANK_INITIAL)
}

fn default_tank_max() -> PerJoint {
    PerJoint::All(spg_core::SpgConfig::DEFAULT_TANK_MAX)
}

fn zero() -> PerJoint {
    PerJoint::All(0.0)
}

/// `[run]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated duration (s).
    pub duration: f64,
    /// Physics step (s); left out: 1 ms, or the robot controller's cycle where it is shorter.
    pub physics_dt: Option<f64>,
    /// Solver substeps per physics step.
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// Contact-solver iterations per substep.
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: usize,
    /// How the engine applies the IFC's spring-damper: `spring` or `motor`.
    #[serde(default)]
    pub joint_drive: DriveName,
    /// Output folder, relative to the working directory (default `recordings`).
    #[serde(default = "default_output")]
    pub output: String,
}

fn default_substeps() -> usize {
    spg_sim::SimConfig::DEFAULT_SUBSTEPS
}

fn default_solver_iterations() -> usize {
    spg_sim::SimConfig::DEFAULT_SOLVER_ITERATIONS
}

/// `run.joint_drive`: `spring` (the default) or `motor` (see [`spg_sim::JointDrive`]).
#[derive(Debug, Deserialize, Clone, Copy, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DriveName {
    /// The multibody's implicit joint spring and damping.
    #[default]
    Spring,
    /// The engine's force-based joint motor.
    Motor,
}

impl From<DriveName> for spg_sim::JointDrive {
    fn from(d: DriveName) -> spg_sim::JointDrive {
        match d {
            DriveName::Spring => spg_sim::JointDrive::Spring,
            DriveName::Motor => spg_sim::JointDrive::Motor,
        }
    }
}

fn default_output() -> String {
    "recordings".into()
}
