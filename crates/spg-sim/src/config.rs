//! Settings of the simulated IFC robot.

use std::path::PathBuf;

use spg_robot::{RobotModel, damping_for_ratio};

use crate::environment::Obstacle;
use crate::error::SimError;
use crate::ifc::RobotIfc;

/// Everything the simulation is built from.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// The URDF (the same file drives the SPG's model).
    pub urdf: PathBuf,
    /// The chain's base link (fixed at the world origin).
    pub base_link: String,
    /// The task frame: contact wrenches on the tool are expressed at its origin.
    pub tip_link: String,
    /// IFC stiffness `K` per joint (Nm/rad).
    pub stiffness: Vec<f64>,
    /// IFC damping `D` per joint (Nms/rad).
    pub damping: Vec<f64>,
    /// Initial joint configuration, set exactly (rad).
    pub q0: Vec<f64>,
    /// Physics step (s).
    pub dt: f64,
    /// Solver substeps per physics step.
    pub substeps: usize,
    /// Contact-solver (PGS) iterations per substep.
    pub solver_iterations: usize,
    /// How the engine applies the IFC's spring-damper.
    pub drive: JointDrive,
    /// How long a set-point is held (zero-order hold, s): a multiple of `dt`.
    pub setpoint_period: f64,
    /// Whether links fixed to their parent (a flange, a tool) are merged into the parent's
    /// engine body: the same rigid-body dynamics with fewer engine links, a step 4–6 % cheaper
    /// (`sim_step/contact` against `sim_step/contact_separate_links`).
    pub merge_fixed_links: bool,
    /// Whether the contact solver solves friction in both passes of a substep, the bias pass
    /// that resolves penetration as well as the relax pass (rapier's
    /// `IntegrationParameters::friction_in_bias_pass`, off in rapier by default). With friction
    /// in the relax pass only, a tool sliding under a light wrist leaves the table on alternate
    /// steps (the crate documentation, "Step-rate chatter").
    pub friction_in_bias_pass: bool,
    /// Whether a spring-driven joint's limit constraint reaches the engine only near the limit
    /// (within twice a step's travel at its last velocity). rapier builds every limited joint's
    /// constraint every step, and one whose joint starts the step inside its limits is bounded
    /// to a zero impulse: leaving it out is the same step (`tests/physics.rs` compares the two),
    /// 1.11× cheaper on the LBR-IV (`sim_step/contact` against
    /// `sim_step/contact_every_limit_row`, one run).
    pub prune_idle_limits: bool,
    /// The table and obstacles.
    pub obstacles: Vec<Obstacle>,
    /// The robot's own controller, drives and sensors ([`RobotIfc::default`]: the ideal robot).
    pub ifc: RobotIfc,
}

/// How the engine applies the IFC's spring-damper `τ = K(q_v − q) − D q̇` (eq. 1) to a joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum JointDrive {
    /// The multibody's own joint spring and damping, integrated implicitly in the generalized
    /// dynamics (backward Euler: `M + h D + h² K` is factored with the mass matrix), so the torque
    /// over a substep is exactly `K(q_v − q⁺) − D q̇⁺` at its end whatever the solver's
    /// iterations; a joint whose torque exceeds its effort limit at a step's start is handed to
    /// the force-based motor for that step, which clamps it.
    #[default]
    Spring,
    /// rapier's force-based joint motor, a constraint the contact solver iterates on together with
    /// the contacts, clamped at the effort limit (the stepping before spring drives; it needs
    /// 4 substeps for the same closed-loop results).
    Motor,
}

impl SimConfig {
    /// Solver substeps per physics step unless a scene says otherwise.
    pub const DEFAULT_SUBSTEPS: usize = 1;
    /// Contact-solver iterations per substep unless a scene says otherwise.
    pub const DEFAULT_SOLVER_ITERATIONS: usize = 4;
    /// Fixed links merged into their parents' engine bodies ([`SimConfig::merge_fixed_links`]).
    pub const DEFAULT_MERGE_FIXED_LINKS: bool = true;
    /// Friction in both solver passes ([`SimConfig::friction_in_bias_pass`]).
    pub const DEFAULT_FRICTION_IN_BIAS_PASS: bool = true;
    /// Limit constraints only near the limits ([`SimConfig::prune_idle_limits`]).
    pub const DEFAULT_PRUNE_IDLE_LIMITS: bool = true;

    /// The paper's IFC on a model: K on every joint, D for a damping ratio `zeta` at the
    /// stretched arm (`D_i = 2 ζ sqrt(K_i M_ii(0))`), 1 ms physics steps with the default
    /// substeps, solver iterations and joint drive, set-points held for 2 ms, no obstacles.
    pub fn new(
        urdf: impl Into<PathBuf>,
        model: &RobotModel,
        tip_link: &str,
        stiffness: f64,
        zeta: f64,
        q0: Vec<f64>,
    ) -> Result<SimConfig, SimError> {
        let n = model.dof();
        let damping = damping_for_ratio(model, &vec![stiffness; n], &[], zeta)?;
        Ok(SimConfig {
            urdf: urdf.into(),
            base_link: model.frames()[model.base_frame().index()].name.clone(),
            tip_link: tip_link.to_string(),
            stiffness: vec![stiffness; n],
            damping,
            q0,
            dt: 0.001,
            substeps: SimConfig::DEFAULT_SUBSTEPS,
            solver_iterations: SimConfig::DEFAULT_SOLVER_ITERATIONS,
            drive: JointDrive::default(),
            merge_fixed_links: SimConfig::DEFAULT_MERGE_FIXED_LINKS,
            friction_in_bias_pass: SimConfig::DEFAULT_FRICTION_IN_BIAS_PASS,
            prune_idle_limits: SimConfig::DEFAULT_PRUNE_IDLE_LIMITS,
            setpoint_period: 0.002,
            obstacles: Vec::new(),
            ifc: RobotIfc::default(),
        })
    }

    /// Physics steps per set-point.
    pub fn steps_per_setpoint(&self) -> usize {
        (self.setpoint_period / self.dt).round() as usize
    }

    /// The time constant (s) over which the simulated contact with an obstacle pulls a
    /// penetration out. rapier softens a contact against a fixed body as a spring of natural
    /// frequency f at damping ratio ζ (`IntegrationParameters::static_contact_softness`: 60 Hz,
    /// ζ = 10 in rapier 0.36, which the simulation keeps) and drives the penetration's rate of
    /// change to `ω / (h ω + 2ζ)` times its depth on every substep of length h (ω = 2π f): a
    /// first-order recovery whose time constant is the inverse of that factor, 54 ms at a 1 ms
    /// substep. The MuJoCo models give their obstacles this time constant
    /// (`assets/ifc_preset.py`), so that both engines simulate the same table.
    pub fn obstacle_contact_time_constant(&self) -> f64 {
        let softness = rapier3d::dynamics::IntegrationParameters::default().static_contact_softness;
        let substep = self.dt / self.substeps as f64;
        1.0 / f64::from(softness.erp_inv_dt(substep as f32))
    }

    /// Checks the numbers against a chain of `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), SimError> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SimError::config(
                    field,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        positive("dt", self.dt)?;
        positive("setpoint_period", self.setpoint_period)?;
        if spg_ifc::cycles_per_period(self.setpoint_period, self.dt).is_none() {
            return Err(SimError::config(
                "setpoint_period",
                format!(
                    "{} s is not a whole multiple of dt = {} s",
                    self.setpoint_period, self.dt
                ),
            ));
        }
        if self.substeps == 0 {
            return Err(SimError::config("substeps", "must be at least 1"));
        }
        if self.solver_iterations == 0 {
            return Err(SimError::config("solver_iterations", "must be at least 1"));
        }
        for (name, v, strict) in [
            ("stiffness", &self.stiffness, true),
            ("damping", &self.damping, false),
            ("q0", &self.q0, false),
        ] {
            if v.len() != n {
                return Err(SimError::config(
                    name,
                    format!("expected {n} values, got {}", v.len()),
                ));
            }
            for (i, &x) in v.iter().enumerate() {
                let ok = x.is_finite() && (name == "q0" || if strict { x > 0.0 } else { x >= 0.0 });
                if !ok {
                    return Err(SimError::config(
                        format!("{name}[{i}]"),
                        format!("invalid value {x}"),
                    ));
                }
            }
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            o.validate(&format!("obstacles[{i}] ('{}')", o.name))?;
        }
        self.ifc.validate(n, self.dt)
    }
}
