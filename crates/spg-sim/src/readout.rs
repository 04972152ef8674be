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
    /// The wrench impulse the environment has exerted on the tool since the start, `∫ w dt`
    /// over every physics step, at the task frame's origin in world axes: force (N·s) then
    /// moment (N·m·s) rows. Its change over a window, divided by the window, is the window's mean
    /// wrench whatever the physics step ([`Readout::mean_tool_wrench_since`]): what the
    /// workbench reports between SPG samples, so that a contact the engine resolves on
    /// alternate steps reads as its mean, not as the phase a sample lands on. An impact is an
    /// impulse, and this is how to read it too (the per-step force of an impact is that step's
    /// impulse over `dt`, which grows as `dt` shrinks).
    pub tool_wrench_impulse: Vector6<f64>,
    /// The same per obstacle (index into [`crate::SimConfig::obstacles`]).
    pub tool_wrench_impulse_from: Vec<Vector6<f64>>,
    /// Physics steps taken since the start.
    pub steps: u64,
    /// Physics steps since the start after which the tool touched something: over a window,
    /// the change of `steps` minus the change of this counts the steps the tool spent out of
    /// contact (a contact that chatters at the step rate shows here, not in a mean).
    pub tool_contact_steps: u64,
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

    /// The mean wrench the environment exerted on the tool since the readout that had time
    /// `time` and tool impulse `impulse` (see [`Readout::tool_wrench_impulse`]); zero when no
    /// time has passed.
    pub fn mean_tool_wrench_since(&self, time: f64, impulse: &Vector6<f64>) -> Vector6<f64> {
        mean_over(self.time - time, &self.tool_wrench_impulse, impulse)
    }

    /// [`Readout::mean_tool_wrench_since`] for the wrench from one obstacle.
    pub fn mean_tool_wrench_from_since(
        &self,
        obstacle: usize,
        time: f64,
        impulse: &Vector6<f64>,
    ) -> Vector6<f64> {
        mean_over(
            self.time - time,
            &self.tool_wrench_impulse_from[obstacle],
            impulse,
        )
    }

    /// The deepest penetration of any contact (m).
    pub fn max_penetration(&self) -> f64 {
        self.contacts
            .iter()
            .map(|c| c.penetration)
            .fold(0.0, f64::max)
    }
}

/// `(now − then) / period`, zero for an empty period.
fn mean_over(period: f64, now: &Vector6<f64>, then: &Vector6<f64>) -> Vector6<f64> {
    if period > 0.0 {
        (now - then) / period
    } else {
        Vector6::zeros()
    }
}

use std::ops::AddAssign as _;
