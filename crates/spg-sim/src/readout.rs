//! What the simulation reports after each physics step.

use nalgebra::{Vector3, Vector6};

/// The contact between one robot link and one obstacle during the last physics step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactReading {
    /// Index of the obstacle in [`crate::SimConfig::obstacles`].
    pub obstacle: usize,
    /// Index of the robot link in [`crate::Simulation::link_names`].
    pub link: usize,
    /// Whether the link belongs to the tool (the body that carries the task frame).
    pub on_tool: bool,
    /// Force on the robot (normal and friction), world frame (N).
    pub force: Vector3<f64>,
    /// Moment of that force about the task frame's origin, world axes (Nm).
    pub moment_at_tip: Vector3<f64>,
    /// Deepest penetration among the contact points (m, ≥ 0).
    pub penetration: f64,
    /// Number of contact points that carried an impulse.
    pub points: usize,
}

/// The state after the last physics step.
#[derive(Clone, Debug, Default)]
pub struct Readout {
    /// Simulated time (s).
    pub time: f64,
    /// Joint positions `q` (rad).
    pub q: Vec<f64>,
    /// Joint velocities `q̇` (rad/s).
    pub qdot: Vec<f64>,
    /// The IFC torque `τ = K(q_v − q) − D q̇` as the motor applies it (clamped at the effort
    /// limit), evaluated at the end of the step like the engine's implicit spring (Nm).
    pub tau: Vec<f64>,
    /// Energy the IFC delivered to the robot so far, `∫ τ q̇ dt` per joint (J).
    pub energy: Vec<f64>,
    /// Every touching (link, obstacle) pair.
    pub contacts: Vec<ContactReading>,
    /// The force impulse the environment has exerted on the tool since the start, `∫ f dt`
    /// over every physics step, world axes (N·s). Its change over a window is the window's mean
    /// force times its length whatever the physics step: an impact is an impulse, and this is
    /// how to read it (the per-step force of an impact is that step's impulse over `dt`, which
    /// grows as `dt` shrinks).
    pub tool_impulse: Vector3<f64>,
}

impl Readout {
    /// The total wrench the environment exerts on the tool, at the task frame's origin in world
    /// axes: `(force, moment)` (N, Nm).
    pub fn tool_wrench(&self) -> Vector6<f64> {
        let mut w = Vector6::zeros();
        for c in self.contacts.iter().filter(|c| c.on_tool) {
            w.fixed_rows_mut::<3>(0).add_assign(&c.force);
            w.fixed_rows_mut::<3>(3).add_assign(&c.moment_at_tip);
        }
        w
    }

    /// The total wrench the environment exerts on the tool from one obstacle.
    pub fn tool_wrench_from(&self, obstacle: usize) -> Vector6<f64> {
        let mut w = Vector6::zeros();
        for c in self
            .contacts
            .iter()
            .filter(|c| c.on_tool && c.obstacle == obstacle)
        {
            w.fixed_rows_mut::<3>(0).add_assign(&c.force);
            w.fixed_rows_mut::<3>(3).add_assign(&c.moment_at_tip);
        }
        w
    }

    /// The deepest penetration of any contact (m).
    pub fn max_penetration(&self) -> f64 {
        self.contacts
            .iter()
            .map(|c| c.penetration)
            .fold(0.0, f64::max)
    }
}

use std::ops::AddAssign as _;
