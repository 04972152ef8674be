//! A Franka arm — FR3 (FCI v10) or Panda / FER (FCI v5) — as an IFC robot
//! ([`spg_ifc::IfcRobot`]) over its real protocol, the Franka Control Interface, with the
//! pure-Rust client franka-rs.
//!
//! Two ways to be the paper's IFC robot ([`Mode`]):
//! - **torque** (default): the joint-impedance law `τ = K(q_v − q) − D q̇` is computed in the
//!   robot's 1 kHz torque callback (the robot adds gravity: its `τ_g`), with the scene's K and
//!   D — exactly eq. 1, so the SPG's static estimates (`τ_s = K(q_v − q)`, `h_s`) mean what
//!   they mean in simulation;
//! - **joint position**: `q_v` is the robot's own joint-position command, followed by its
//!   internal joint impedance (whose K is not the scene's: the estimates are then only
//!   indicative).
//!
//! The controller (the SPG) is called every control period (1 or 2 ms: every cycle or every
//! other one), and the set-point held in between. On the 1 kHz path nothing allocates, locks,
//! or does I/O: the callback reads the state, calls the controller when a period starts,
//! evaluates the law and records its own duration into a preallocated histogram. What the
//! controller does with its samples (the workbench hands them to another thread) is its part;
//! the SPG's own first step, which builds each level's fallback solver, is the one step on this
//! path that allocates.
//!
//! Before a run, [`Franka::move_to`] brings the arm to the scene's `q0` with a
//! bounded-velocity joint move (the robot's own position control). A robot error — a reflex
//! such as `communication_constraints_violation` after missed cycles — ends the run with
//! [`RobotError::Stopped`] naming the robot's errors.
//!
//! Depends on the robot interface and franka-rs only; it must not depend on the
//! SPG, the simulator or the recorder (the workbench couples them).

use std::time::{Duration, Instant};

use franka::{
    ControllerMode, FrankaError, JointPositions, RealtimeConfig, Robot, RobotOptions, Torques,
};
use spg_ifc::motion::JointMove;
use spg_ifc::{Controller, Flow, IfcRobot, LoopReport, RobotError, RobotState};

/// The arm's joint count.
pub const JOINTS: usize = 7;

/// The robot's cycle (s): FCI runs at 1 kHz.
pub const CYCLE: f64 = 0.001;

/// How the IFC is realised.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// `τ = K(q_v − q) − D q̇` in the torque callback, with the scene's K and D.
    #[default]
    Torque,
    /// `q_v` as the robot's joint-position command (its own joint impedance).
    JointPosition,
}

/// A test-only fault: the callback sleeps once, for `duration`, at cycle `cycle` (what a
/// client that misses cycles looks like to the robot).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stall {
    /// The cycle (counted from the run's start).
    pub cycle: u64,
    /// How long.
    pub duration: Duration,
}

/// How to reach and drive the arm.
#[derive(Clone, Debug)]
pub struct FrankaOptions {
    /// `HOST` or `HOST:PORT` (port 1337 by default).
    pub address: String,
    /// Torque or joint-position mode.
    pub mode: Mode,
    /// IFC stiffness K per joint (Nm/rad), torque mode.
    pub stiffness: [f64; JOINTS],
    /// IFC damping D per joint (Nms/rad), torque mode.
    pub damping: [f64; JOINTS],
    /// Each joint's torque is clamped to ± this (Nm), the URDF's effort limits.
    pub torque_limit: [f64; JOINTS],
    /// Ask for real-time scheduling (needs a real-time kernel and the permission); off: the
    /// loop runs as an ordinary thread (a simulated robot, a test).
    pub realtime: bool,
    /// A test-only fault.
    pub stall: Option<Stall>,
}

/// A connected arm.
pub struct Franka {
    robot: Robot,
    options: FrankaOptions,
}

/// The robot's name for messages.
fn name(address: &str) -> String {
    format!("franka://{address}")
}

impl Franka {
    /// Connects (FCI handshake, version negotiated: FR3 or FER). Fails within about a second
    /// when nothing answers.
    pub fn connect(options: FrankaOptions) -> Result<Franka, RobotError> {
        let realtime = if options.realtime {
            RealtimeConfig::Enforce
        } else {
            RealtimeConfig::Ignore
        };
        let robot =
            Robot::with_options(&options.address, RobotOptions::new(realtime)).map_err(|e| {
                RobotError::Connection {
                    address: name(&options.address),
                    message: e.to_string(),
                }
            })?;
        Ok(Franka { robot, options })
    }

    /// The joint state now: `(q, q̇)`.
    pub fn read(&self) -> Result<([f64; JOINTS], [f64; JOINTS]), RobotError> {
        let s = self.robot.read_once().map_err(|e| self.error(e))?;
        Ok((s.q, s.dq))
    }

    /// Whether the robot is ready for a motion: not stopped by a reflex or a safety function.
    /// With `recover`, a reflex is cleared by the robot's automatic error recovery (as after a
    /// collision, once the cause is gone); without, it is an error naming the robot's errors.
    pub fn ensure_ready(&self, recover: bool) -> Result<(), RobotError> {
        let s = self.robot.read_once().map_err(|e| self.error(e))?;
        let stopped = matches!(s.robot_mode, franka::RobotMode::Reflex) || s.current_errors.any();
        if !stopped {
            return Ok(());
        }
        let errors = {
            let mut names = s.current_errors.names();
            names.extend(s.last_motion_errors.names());
            names.dedup();
            names.join(", ")
        };
        if !recover {
            return Err(RobotError::Stopped {
                robot: self.describe(),
                errors,
                message:
                    "the robot is stopped; clear it on the robot or pass --recover (automatic \
                          error recovery)"
                        .into(),
            });
        }
        self.robot
            .automatic_error_recovery()
            .map_err(|e| self.error(e))
    }

    /// Moves to `q0` with the robot's own position control: a cosine-shaped joint move whose
    /// fastest joint peaks at `max_velocity` (rad/s), then holds still for a moment.
    pub fn move_to(&mut self, q0: &[f64], max_velocity: f64) -> Result<(), RobotError> {
        let target = self.joint_vector("q0", q0)?;
        let (start, _) = self.read()?;
        let motion = JointMove::new(&start, &target, max_velocity).map_err(|m| self.command(m))?;
        let mut time = 0.0;
        self.robot
            .control_joint_positions(
                |_state, period| {
                    time += period.as_secs_f64();
                    let mut q = [0.0; JOINTS];
                    motion.at(time, &mut q);
                    let mut out = JointPositions::new(q);
                    out.motion_finished = motion.finished(time);
                    out
                },
                ControllerMode::JointImpedance,
                true,
                franka::lowpass_filter::MAX_CUTOFF_FREQUENCY,
            )
            .map_err(|e| self.error(e))
    }

    /// A joint vector of the arm's length, finite.
    fn joint_vector(&self, what: &str, v: &[f64]) -> Result<[f64; JOINTS], RobotError> {
        if v.len() != JOINTS {
            return Err(RobotError::Mismatch {
                robot: self.describe(),
                what: format!("{what}: joints"),
                expected: v.len().to_string(),
                found: JOINTS.to_string(),
            });
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(RobotError::SetPoint {
                robot: self.describe(),
                reason: format!("{what}[{i}] is {}", v[i]),
            });
        }
        let mut out = [0.0; JOINTS];
        out.copy_from_slice(v);
        Ok(out)
    }

    fn command(&self, message: String) -> RobotError {
        RobotError::Command {
            robot: self.describe(),
            message,
        }
    }

    /// The robot's error as the interface's: a stopped motion names the robot's own errors.
    fn error(&self, e: FrankaError) -> RobotError {
        match e {
            FrankaError::Control(c) => RobotError::Stopped {
                robot: self.describe(),
                errors: c.last_motion_errors.names().join(", "),
                message: c.message.lines().next().unwrap_or_default().to_string(),
            },
            FrankaError::Network(m) => RobotError::Connection {
                address: self.describe(),
                message: m,
            },
            other => self.command(other.to_string()),
        }
    }
}

/// `τ = K(q_v − q) − D q̇`, each joint clamped to ± its limit.
pub fn ifc_torque(
    stiffness: &[f64; JOINTS],
    damping: &[f64; JOINTS],
    limit: &[f64; JOINTS],
    q_v: &[f64; JOINTS],
    q: &[f64; JOINTS],
    dq: &[f64; JOINTS],
) -> [f64; JOINTS] {
    let mut tau = [0.0; JOINTS];
    for i in 0..JOINTS {
        tau[i] = (stiffness[i] * (q_v[i] - q[i]) - damping[i] * dq[i]).clamp(-limit[i], limit[i]);
    }
    tau
}

/// The callback's bookkeeping, all preallocated before the loop starts.
struct Cycle {
    per_period: u64,
    cycle: u64,
    periods: u64,
    time: f64,
    finished: bool,
    q_v: [f64; JOINTS],
    work: spg_ifc::latency::Latencies,
    success_rate: f64,
}

impl Cycle {
    fn new(per_period: u64, q_v0: [f64; JOINTS]) -> Cycle {
        Cycle {
            per_period,
            cycle: 0,
            periods: 0,
            time: 0.0,
            finished: false,
            q_v: q_v0,
            work: spg_ifc::latency::Latencies::new(),
            success_rate: 0.0,
        }
    }

    /// One robot cycle: the controller when a period starts, then the set-point to hold.
    fn step(
        &mut self,
        state: &franka::RobotState,
        period: f64,
        controller: &mut dyn Controller,
        stall: Option<Stall>,
    ) -> &[f64; JOINTS] {
        self.time += period;
        self.success_rate = state.control_command_success_rate;
        if !self.finished && self.cycle.is_multiple_of(self.per_period) {
            let s = RobotState {
                time: self.time,
                q: &state.q,
                qdot: &state.dq,
                tau: None,
                energy: None,
                contact: None,
                details: Some(state),
            };
            self.finished = controller.control(&s, &mut self.q_v) == Flow::Finish;
            self.periods += u64::from(!self.finished);
        }
        if let Some(s) = stall
            && s.cycle == self.cycle
        {
            std::thread::sleep(s.duration);
        }
        self.cycle += 1;
        &self.q_v
    }

    fn time_work(&mut self, started: Instant) {
        let ns = started.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64;
        self.work.record_cycle(ns, CYCLE);
    }

    fn report(&self) -> LoopReport {
        LoopReport {
            periods: self.periods,
            robot_time: self.time,
            cycles: self.cycle,
            timing: Some(self.work.cycle_timing("controller + IFC law", CYCLE)),
            command_success_rate: Some(self.success_rate),
            stale_periods: None,
            late_states: None,
        }
    }
}

impl IfcRobot for Franka {
    fn describe(&self) -> String {
        name(&self.options.address)
    }

    fn dof(&self) -> usize {
        JOINTS
    }

    fn run(
        &mut self,
        period: f64,
        q_v0: &[f64],
        controller: &mut dyn Controller,
    ) -> Result<LoopReport, RobotError> {
        let Some(per_period) = spg_ifc::cycles_per_period(period, CYCLE) else {
            return Err(self.command(format!(
                "a control period of {period} s is not a whole number of the robot's 1 ms cycles"
            )));
        };
        let q_v0 = self.joint_vector("q_v", q_v0)?;
        let mut cycle = Cycle::new(per_period, q_v0);
        let (stall, o) = (self.options.stall, &self.options);
        let (k, d, limit) = (o.stiffness, o.damping, o.torque_limit);
        let ended = match o.mode {
            Mode::Torque => self.robot.control_torques(
                |state, dt| {
                    let started = Instant::now();
                    let q_v = *cycle.step(state, dt.as_secs_f64(), controller, stall);
                    let tau = ifc_torque(&k, &d, &limit, &q_v, &state.q, &state.dq);
                    let mut out = Torques::new(tau);
                    out.motion_finished = cycle.finished;
                    cycle.time_work(started);
                    out
                },
                true,
                franka::lowpass_filter::MAX_CUTOFF_FREQUENCY,
            ),
            Mode::JointPosition => self.robot.control_joint_positions(
                |state, dt| {
                    let started = Instant::now();
                    let q_v = *cycle.step(state, dt.as_secs_f64(), controller, stall);
                    let mut out = JointPositions::new(q_v);
                    out.motion_finished = cycle.finished;
                    cycle.time_work(started);
                    out
                },
                ControllerMode::JointImpedance,
                true,
                franka::lowpass_filter::MAX_CUTOFF_FREQUENCY,
            ),
        };
        ended.map_err(|e| match e {
            // Once cycles ran, a network error is the robot gone mid-motion, not a connection
            // that never was.
            FrankaError::Network(message) if cycle.cycle > 0 => RobotError::Lost {
                robot: self.describe(),
                at: cycle.time,
                message,
            },
            e => self.error(e),
        })?;
        Ok(cycle.report())
    }
}
