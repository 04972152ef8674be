//! The IFC robot as an interface — the "IFC robot" block of the paper's Fig. 2 as the
//! set-point generator sees it: a robot under joint impedance control
//! `τ = K(q_v − q) − D q̇ + τ_g` (eq. 1) that reports its joint state and holds the set-point
//! `q_v` it was last given.
//!
//! A robot runs the closed loop ([`IfcRobot::run`]): every control period of its own time it
//! hands its state to a [`Controller`] — the workbench's runner: the SPG step and the
//! observers — which writes the next set-point. A simulated robot steps its physics in between;
//! a real one calls the controller from its real-time loop, so a controller must be quick and
//! must not block. The runner, recorder and summary see only this interface, and do not know
//! which robot they drive.
//!
//! [`stability`] says whether a robot's own sampled, delayed joint impedance law is stable on a
//! joint (before a run, for `spg check`); [`rate`] how often a robot's states come, from their
//! times. What every real robot's backend shares: the move to the start configuration
//! ([`motion`]) and the histogram its cycles are timed in ([`latency`]).
//!
//! Plain data and one trait: this crate depends on no other crate of the workbench (nor on a
//! simulator, a recorder or a robot's client library; thiserror and hdrhistogram only), and the
//! SPG (`spg-core`) does not depend on it.

pub mod latency;
pub mod motion;
pub mod rate;
pub mod stability;

use std::any::Any;

/// What a robot reports at the start of a control period.
#[derive(Clone, Copy, Debug)]
pub struct RobotState<'a> {
    /// The robot's own time since the loop started (s): simulated time, or the real robot's
    /// clock.
    pub time: f64,
    /// Joint positions `q` (rad).
    pub q: &'a [f64],
    /// Joint velocities `q̇` (rad/s).
    pub qdot: &'a [f64],
    /// The IFC torque `K(q_v − q) − D q̇` applied at the end of the last period, where the robot
    /// knows it (Nm).
    pub tau: Option<&'a [f64]>,
    /// Energy the IFC delivered so far, `∫ τ q̇ dt` per joint, where the robot knows it (J).
    pub energy: Option<&'a [f64]>,
    /// The contact wrench the tool exerted over the last period, where the robot can measure
    /// it (a simulation knows it exactly; a real robot without a force sensor does not).
    pub contact: Option<&'a ContactMeasure>,
    /// What a particular robot reports beyond this (the simulator's full readout), for tests
    /// and tools that know which robot they drive.
    pub details: Option<&'a dyn Any>,
}

/// The contact wrench the robot's tool exerted on its environment, as its mean over the last
/// control period (the accumulated impulse over the period, divided by it): force (N) then
/// moment (Nm) about the tool tip, base axes.
#[derive(Debug, Default, PartialEq)]
pub struct ContactMeasure {
    /// On everything the tool touched.
    pub tool: [f64; 6],
    /// On each known obstacle (in the order of the robot's environment).
    pub from: Vec<[f64; 6]>,
    /// The deepest penetration of any contact during the period (m), where it means something.
    pub max_penetration: f64,
    /// Where the robot steps a physics engine (a simulation): its steps so far and those after
    /// which the tool touched something — contact that comes and goes between the engine's
    /// steps, which the period's mean hides.
    pub engine_steps: Option<EngineSteps>,
}

/// A physics engine's step counts since the start ([`ContactMeasure::engine_steps`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EngineSteps {
    /// Steps taken.
    pub steps: u64,
    /// Of them, those after which the tool touched something.
    pub touching: u64,
}

impl Clone for ContactMeasure {
    fn clone(&self) -> ContactMeasure {
        ContactMeasure {
            tool: self.tool,
            from: self.from.clone(),
            max_penetration: self.max_penetration,
            engine_steps: self.engine_steps,
        }
    }

    /// Reuses the per-obstacle buffer (a copy per control period allocates nothing).
    fn clone_from(&mut self, s: &ContactMeasure) {
        self.tool = s.tool;
        self.from.clone_from(&s.from);
        self.max_penetration = s.max_penetration;
        self.engine_steps = s.engine_steps;
    }
}

/// Whether the loop goes on after a control period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Hold the new set-point and call again next period.
    Continue,
    /// The run is over: the robot ends its motion (holding the last set-point) and
    /// [`IfcRobot::run`] returns.
    Finish,
}

/// What drives a robot: called once per control period with the robot's state, it writes the
/// set-point `q_v` the IFC holds until the next call.
pub trait Controller {
    /// One control period: read `state`, write `q_v` (as long as the robot has joints; it holds
    /// the previous set-point on entry).
    fn control(&mut self, state: &RobotState<'_>, q_v: &mut [f64]) -> Flow;
}

/// How many of a robot's cycles of `cycle` seconds make a control period of `period` seconds,
/// if it is a whole number of them (at least one, to 1e-9 of a cycle); `None` if it is not.
pub fn cycles_per_period(period: f64, cycle: f64) -> Option<u64> {
    let ratio = period / cycle;
    let n = ratio.round();
    (n >= 1.0 && (ratio - n).abs() <= 1e-9).then_some(n as u64)
}

/// A robot under joint impedance control that a set-point generator can drive.
pub trait IfcRobot {
    /// What it is, for messages (`rapier simulation`, `franka://10.0.0.2`).
    fn describe(&self) -> String;

    /// Number of joints.
    fn dof(&self) -> usize;

    /// Whether the robot is a simulation: a run of it records no real robot (a replay of it
    /// compares the simulator with itself). Real robots keep the default, `false`.
    fn simulated(&self) -> bool {
        false
    }

    /// Runs the closed loop: holding `q_v0` first, every `period` seconds of robot time
    /// calls `controller` with the state and holds the set-point it writes, until the
    /// controller returns [`Flow::Finish`] or the robot fails. On a failure the robot is left
    /// stopped (a real robot in its own safe state) and the error names what happened.
    fn run(
        &mut self,
        period: f64,
        q_v0: &[f64],
        controller: &mut dyn Controller,
    ) -> Result<LoopReport, RobotError>;
}

/// What a loop reports about itself when it ends.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopReport {
    /// Control periods run (controller calls).
    pub periods: u64,
    /// The robot's time at the end (s).
    pub robot_time: f64,
    /// The robot's own cycles (physics steps, or a real robot's 1 kHz cycles).
    pub cycles: u64,
    /// Timing of the robot's real-time cycle, where it has one.
    pub timing: Option<CycleTiming>,
    /// The fraction of commands the robot received in time (the last reported), where it
    /// reports one.
    pub command_success_rate: Option<f64>,
    /// Control periods no fresh state started in time (the robot's states came late or were
    /// lost), where the robot's states arrive on their own clock.
    pub stale_periods: Option<u64>,
    /// States that started their period late (more than half a period after it was due),
    /// where the robot's states arrive on their own clock.
    pub late_states: Option<u64>,
}

/// The work of a real-time cycle (the controller and the IFC law), measured on the robot's
/// thread.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CycleTiming {
    /// What is timed, for messages (`controller + IFC law`).
    pub what: &'static str,
    /// The cycle's period (s).
    pub period: f64,
    /// Median work per cycle (s).
    pub p50: f64,
    /// 99th percentile (s).
    pub p99: f64,
    /// Maximum (s).
    pub max: f64,
    /// Cycles whose work took longer than the period.
    pub overruns: u64,
}

/// What can go wrong with a robot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The robot cannot be reached.
    #[error("{address}: cannot connect: {message}")]
    Connection {
        /// Where it was looked for.
        address: String,
        /// Why it failed.
        message: String,
    },
    /// The connection to the robot ended during a motion: the robot vanished (its controller
    /// was stopped, the network went down), `at` seconds of robot time into the motion.
    #[error("{robot}: robot lost at t = {at:.3} s into the motion: {message}")]
    Lost {
        /// The robot.
        robot: String,
        /// Robot time into the motion when the connection ended (s).
        at: f64,
        /// What the connection said.
        message: String,
    },
    /// The robot is not the one the scene describes.
    #[error("{robot}: {what}: the scene says {expected}, the robot has {found}")]
    Mismatch {
        /// The robot.
        robot: String,
        /// What differs (`joints`, `q0[3]` …).
        what: String,
        /// What the scene says.
        expected: String,
        /// What the robot reports.
        found: String,
    },
    /// The robot stopped itself (a reflex, a safety stop): its own error names.
    #[error("{robot}: the robot stopped: {errors} ({message})")]
    Stopped {
        /// The robot.
        robot: String,
        /// The robot's names of its errors (e.g. `communication_constraints_violation`).
        errors: String,
        /// The robot's message.
        message: String,
    },
    /// A command was refused or could not be sent.
    #[error("{robot}: {message}")]
    Command {
        /// The robot.
        robot: String,
        /// What happened.
        message: String,
    },
    /// A set-point the robot cannot take (wrong length, not finite).
    #[error("{robot}: set-point refused: {reason}")]
    SetPoint {
        /// The robot.
        robot: String,
        /// Why.
        reason: String,
    },
}

#[cfg(test)]
mod tests {
    use super::cycles_per_period;

    #[test]
    fn a_period_is_a_whole_number_of_cycles_or_none() {
        assert_eq!(cycles_per_period(0.002, 0.001), Some(2));
        assert_eq!(cycles_per_period(0.001, 0.001), Some(1));
        assert_eq!(cycles_per_period(0.002, 0.0005), Some(4));
        assert_eq!(cycles_per_period(0.0015, 0.001), None);
        assert_eq!(cycles_per_period(0.0004, 0.001), None);
        assert_eq!(cycles_per_period(0.0, 0.001), None);
        assert_eq!(cycles_per_period(f64::NAN, 0.001), None);
    }
}
