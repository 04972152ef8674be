//! A robot's run replayed in simulation: the same scene on the simulated robot, driven by what
//! the robot was driven by, and the two compared step by step.
//!
//! A run of `spg drive` (FCI or ROS 2) records at every SPG step the joint state the robot
//! reported and the set-point it was sent ([`crate::record::JOINT_Q`] …), and its summary names
//! the robot, the scene file and its joints. [`replay`] rebuilds the scene's simulated robot
//! from the robot's first recorded state and runs it
//!
//! - **open loop** ([`Mode::OpenLoop`]): the recorded set-points applied on the recorded
//!   periods, each held until the next (what the robot's IFC did with them) — the difference
//!   is then the simulated robot's alone: its drives, friction, payload and contact against the
//!   real ones;
//! - **closed loop** ([`Mode::ClosedLoop`]): the scene's SPG running on the simulated robot from
//!   the recorded start — the difference is what the simulation would have made of the whole
//!   run, the SPG's reaction included.
//!
//! It compares per joint q and q̇, the static estimate `h_s = J⁺ᵀ K (q_v − q)` (computed the
//! same way from either side's state and the set-point held, paper eq. 4), and reports the
//! contact the simulation has (a robot without a force sensor measures none). A run of the
//! simulator itself replays to zero difference (the engine is deterministic): a self-check,
//! which [`replay`] does only when asked.
//!
//! What this must not depend on: the command line (the `spg` program, Python and tests all call
//! it), a particular robot's backend.

mod compare;
mod output;
mod record;

pub use compare::Difference;
pub use output::{ReplayOutputs, write_replay};
pub use record::RobotRecord;

use std::path::PathBuf;

use nalgebra::Vector6;
use serde::Serialize;
use spg_ifc::{Controller, Flow, IfcRobot, RobotState};
use spg_robot::{Jacobian, PinvDamping, RobotData, RobotModel};

use crate::runner::{self, Observer, Sample};
use crate::scene::{Scene, SceneError};
use spg_sim::SimConfig;

/// Why a replay could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A file could not be read, or is not what a replay reads.
    #[error("{}: {reason}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// A field of the recording or summary is missing or wrong.
    #[error("{}: {field}: {reason}", file.display())]
    Field {
        /// The file.
        file: PathBuf,
        /// The summary's key or the recording's entity.
        field: String,
        /// Why.
        reason: String,
    },
    /// The run is a simulation's, not a robot's.
    #[error(
        "{}: a run of the simulation ({robot}), not of a robot: replaying it compares the \
         simulator with itself (a self-check, which must be asked for: `--self-check`)", file.display()
    )]
    Simulated {
        /// The summary.
        file: PathBuf,
        /// The robot it names.
        robot: String,
    },
    /// The scene no longer matches the recording.
    #[error("{}: {what} differs from the recording's ({}): {reason}", scene.display(), recording.display())]
    Mismatch {
        /// The scene file.
        scene: PathBuf,
        /// The recording.
        recording: PathBuf,
        /// What differs (`joints`, `spg.dt`).
        what: String,
        /// How.
        reason: String,
    },
    /// The scene or its simulated robot failed.
    #[error(transparent)]
    Scene(#[from] SceneError),
}

/// How the simulated robot is driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The recorded set-points, on the recorded periods.
    OpenLoop,
    /// The scene's SPG on the simulated robot.
    ClosedLoop,
}

impl Mode {
    /// The mode's name (`open_loop`, `closed_loop`).
    pub fn name(self) -> &'static str {
        match self {
            Mode::OpenLoop => "open_loop",
            Mode::ClosedLoop => "closed_loop",
        }
    }

    /// What its files are called after the scene (`<scene>.replay.json`,
    /// `<scene>.replay_closed.json`): the two modes' outputs side by side.
    pub fn file_stem(self) -> &'static str {
        match self {
            Mode::OpenLoop => "replay",
            Mode::ClosedLoop => "replay_closed",
        }
    }
}

/// One side of a replay, step by step at the recorded steps.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Joint positions (rad).
    pub q: Vec<Vec<f64>>,
    /// Joint velocities (rad/s).
    pub qdot: Vec<Vec<f64>>,
    /// The static estimate h_s, base axes (N, Nm).
    pub h_s: Vec<Vec<f64>>,
    /// The contact wrench on the tool, base axes, where this side measures it (N, Nm).
    pub contact: Option<Vec<Vec<f64>>>,
}

/// A replay: the robot's run and the simulation's at the same steps, and how they differ.
#[derive(Debug, Clone)]
pub struct Replay {
    /// How the simulation was driven.
    pub mode: Mode,
    /// The steps compared (s).
    pub times: Vec<f64>,
    /// The robot, as recorded (h_s computed from its state).
    pub robot: Trace,
    /// The simulated robot.
    pub simulation: Trace,
    /// The differences.
    pub comparison: Comparison,
}

/// How far the simulation was from the robot (`<scene>.replay.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The scene.
    pub scene: String,
    /// The recording replayed.
    pub recording: String,
    /// The robot it recorded.
    pub robot: String,
    /// How the simulation was driven.
    pub mode: Mode,
    /// The steps compared.
    pub steps: usize,
    /// Their span (s).
    pub duration: f64,
    /// The joints, in order.
    pub joints: Vec<String>,
    /// Joint positions (rad).
    pub q: Difference,
    /// Joint velocities (rad/s).
    pub qdot: Difference,
    /// The static estimate h_s (N, Nm; fx fy fz mx my mz).
    pub h_s: Difference,
    /// The joints' position RMS over all joints together (rad).
    pub q_rms: f64,
    /// The simulation's largest contact force on the tool (N), where it had contact.
    pub simulation_max_contact_force: f64,
    /// The contact's difference, where the recording has one to compare (a simulated run).
    pub contact: Option<Difference>,
}

impl Comparison {
    /// The comparison as a table (what `spg replay` prints).
    pub fn describe(&self) -> String {
        use std::fmt::Write as _;
        let mut out = format!(
            "replay of {} ({}) on the simulated robot, {}: {} steps over {:.2} s\n",
            self.recording,
            self.robot,
            self.mode.name(),
            self.steps,
            self.duration
        );
        let _ = writeln!(
            out,
            "  {:<20} {:>12} {:>12} {:>14} {:>14}",
            "joint", "q RMS (mrad)", "q max (mrad)", "q̇ RMS (mrad/s)", "q̇ max (mrad/s)"
        );
        for (j, name) in self.joints.iter().enumerate() {
            let _ = writeln!(
                out,
                "  {:<20} {:>12.3} {:>12.3} {:>14.3} {:>14.3}",
                name,
                self.q.rms[j] * 1e3,
                self.q.max[j] * 1e3,
                self.qdot.rms[j] * 1e3,
                self.qdot.max[j] * 1e3
            );
        }
        let _ = writeln!(
            out,
            "  all joints: q RMS {:.3} mrad, largest {:.3} mrad at t = {:.3} s",
            self.q_rms * 1e3,
            self.q.max.iter().copied().fold(0.0, f64::max) * 1e3,
            self.q.max_time
        );
        let _ = writeln!(
            out,
            "  h_s (fx fy fz): RMS {:.3} {:.3} {:.3} N, largest {:.3} {:.3} {:.3} N",
            self.h_s.rms[0],
            self.h_s.rms[1],
            self.h_s.rms[2],
            self.h_s.max[0],
            self.h_s.max[1],
            self.h_s.max[2]
        );
        if self.simulation_max_contact_force > 0.0 {
            let _ = writeln!(
                out,
                "  the simulation's largest contact force on the tool: {:.2} N",
                self.simulation_max_contact_force
            );
        }
        out
    }
}

/// Replays `record` on `scene`'s simulated robot in `mode`. The scene must have the
/// recording's joints (names and order) and SPG period.
pub fn replay(scene: &Scene, record: &RobotRecord, mode: Mode) -> Result<Replay, ReplayError> {
    let mut simulation = simulate(scene, scene.sim.clone(), record, mode)?;
    let q_v0 = &scene.file.robot.q0;
    if mode == Mode::OpenLoop {
        simulation.h_s = estimates(scene, &simulation.q, |k| held_before(record, q_v0, k))?;
    }
    let robot_trace = Trace {
        h_s: estimates(scene, &record.q, |k| held_before(record, q_v0, k))?,
        q: record.q.clone(),
        qdot: record.qdot.clone(),
        contact: None,
    };
    let steps = simulation.q.len();
    let times = record.times[..steps].to_vec();
    let comparison = Comparison {
        scene: scene.name.clone(),
        recording: record.recording.display().to_string(),
        robot: record.robot.clone(),
        mode,
        steps,
        duration: times.last().copied().unwrap_or(0.0) - times[0] + record.dt,
        joints: record.joints.clone(),
        q: Difference::of(&times, &robot_trace.q, &simulation.q),
        qdot: Difference::of(&times, &robot_trace.qdot, &simulation.qdot),
        h_s: Difference::of(&times, &robot_trace.h_s, &simulation.h_s),
        q_rms: Difference::of(&times, &robot_trace.q, &simulation.q).overall_rms(),
        simulation_max_contact_force: simulation.contact.as_ref().map_or(0.0, |c| {
            c.iter()
                .map(|w| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt())
                .fold(0.0, f64::max)
        }),
        contact: None,
    };
    Ok(Replay {
        mode,
        times,
        robot: robot_trace,
        simulation,
        comparison,
    })
}

/// The simulated side of a replay alone, on the simulator's settings `sim` (the scene's, or an
/// identification's drives): the scene's simulated robot from the recording's first state,
/// driven in `mode`, its state at every recorded step (open loop: q and q̇ and the contact, no
/// estimate). The scene must match the recording ([`replay`]).
pub fn simulate(
    scene: &Scene,
    mut sim: SimConfig,
    record: &RobotRecord,
    mode: Mode,
) -> Result<Trace, ReplayError> {
    check_scene(scene, record)?;
    sim.q0.clone_from(&record.q[0]);
    let mut robot = scene.sim_robot_with(sim)?;
    match mode {
        Mode::OpenLoop => open_loop(&mut robot, scene, record),
        Mode::ClosedLoop => closed_loop(&mut robot, scene, record),
    }
}

/// The scene against the recording: the same joints in the same order, the same SPG period.
fn check_scene(scene: &Scene, record: &RobotRecord) -> Result<(), ReplayError> {
    let mismatch = |what: &str, reason: String| ReplayError::Mismatch {
        scene: scene.path.clone(),
        recording: record.recording.clone(),
        what: what.to_string(),
        reason,
    };
    let names = joint_names(&scene.model);
    if names != record.joints {
        return Err(mismatch(
            "joints",
            format!(
                "the scene's robot has {} joints [{}], the recording {} [{}]",
                names.len(),
                names.join(", "),
                record.joints.len(),
                record.joints.join(", ")
            ),
        ));
    }
    if (scene.spg.dt - record.dt).abs() > 1e-9 * record.dt {
        return Err(mismatch(
            "spg.dt",
            format!(
                "the scene steps every {} s, the recorded run every {} s",
                scene.spg.dt, record.dt
            ),
        ));
    }
    Ok(())
}

/// The model's joint names, in order.
pub fn joint_names(model: &RobotModel) -> Vec<String> {
    model.joints().iter().map(|j| j.name.clone()).collect()
}

/// The simulated robot driven by the recorded set-points, each from its recorded period on
/// until the next's.
fn open_loop(
    robot: &mut dyn IfcRobot,
    scene: &Scene,
    record: &RobotRecord,
) -> Result<Trace, ReplayError> {
    struct OpenLoop<'a> {
        record: &'a RobotRecord,
        next: usize,
        q: Vec<Vec<f64>>,
        qdot: Vec<Vec<f64>>,
        contact: Vec<Vec<f64>>,
        measured: bool,
    }
    impl Controller for OpenLoop<'_> {
        fn control(&mut self, state: &RobotState<'_>, q_v: &mut [f64]) -> Flow {
            let period = self.record.period_at(state.time);
            // Recorded steps the simulation's periods passed (none: it steps every period).
            if self.next >= self.record.len() {
                return Flow::Finish;
            }
            if let Some(k) = self.record.step_in(period, &mut self.next) {
                self.q.push(state.q.to_vec());
                self.qdot.push(state.qdot.to_vec());
                self.measured = state.contact.is_some();
                self.contact.push(
                    state
                        .contact
                        .map_or_else(|| vec![0.0; 6], |c| c.tool.to_vec()),
                );
                q_v.copy_from_slice(&self.record.q_v[k]);
            }
            Flow::Continue
        }
    }
    let mut driver = OpenLoop {
        record,
        next: 0,
        q: Vec::with_capacity(record.len()),
        qdot: Vec::with_capacity(record.len()),
        contact: Vec::with_capacity(record.len()),
        measured: false,
    };
    let q_v0 = scene.file.robot.q0.clone();
    robot
        .run(record.dt, &q_v0, &mut driver)
        .map_err(|e| SceneError::new(&scene.path, "robot", e.to_string()))?;
    Ok(Trace {
        q: driver.q,
        qdot: driver.qdot,
        h_s: Vec::new(),
        contact: driver.measured.then_some(driver.contact),
    })
}

/// The scene's SPG on the simulated robot, for the recording's span.
fn closed_loop(
    robot: &mut dyn IfcRobot,
    scene: &Scene,
    record: &RobotRecord,
) -> Result<Trace, ReplayError> {
    /// The simulated robot's state at the recorded steps' periods.
    struct AtRecordedSteps<'a> {
        record: &'a RobotRecord,
        next: usize,
        trace: Trace,
        /// The set-point held over the period before each step.
        held: Vec<Vec<f64>>,
        contact: Vec<Vec<f64>>,
        measured: bool,
    }
    impl Observer for AtRecordedSteps<'_> {
        fn observe(&mut self, s: &Sample<'_>) {
            let period = self.record.period_at(s.t);
            if self.record.step_in(period, &mut self.next).is_some() {
                self.trace.q.push(s.state.q.to_vec());
                self.trace.qdot.push(s.state.qdot.to_vec());
                self.held.push(s.report.q_v_start.clone());
                self.measured = s.contact_measured;
                self.contact.push(s.contact.as_slice().to_vec());
            }
        }
    }
    let mut at = AtRecordedSteps {
        record,
        next: 0,
        trace: Trace::default(),
        held: Vec::new(),
        contact: Vec::new(),
        measured: false,
    };
    let duration = (record.period(record.len() - 1) + 1) as f64 * record.dt;
    let stats = runner::run_robot(
        robot,
        scene,
        Some(duration),
        &mut [&mut at],
        |_, _| {},
        &std::sync::atomic::AtomicBool::new(false),
    )?;
    if let Some(e) = stats.robot_error {
        return Err(SceneError::new(&scene.path, "robot", e.to_string()).into());
    }
    // The SPG's own h_s may compensate friction: the comparison's is the plain estimate, from
    // the set-point each step held, as the robot's.
    let mut trace = at.trace;
    trace.h_s = estimates(scene, &trace.q, |k| &at.held[k])?;
    trace.contact = at.measured.then_some(at.contact);
    Ok(trace)
}

/// The set-point the robot held over the period before recorded step `k`: the step before's,
/// the start's `q_v0` at the first.
fn held_before<'a>(record: &'a RobotRecord, q_v0: &'a [f64], k: usize) -> &'a [f64] {
    if k == 0 { q_v0 } else { &record.q_v[k - 1] }
}

/// The static estimate along a run: `h_s = J⁺ᵀ(q_k) K (q_v,held − q_k)` at the tool tip, base
/// axes (paper eq. 4), for each state `q[k]` and the set-point `held(k)` the robot held over the
/// period before it.
fn estimates<'a>(
    scene: &Scene,
    q: &[Vec<f64>],
    held: impl Fn(usize) -> &'a [f64],
) -> Result<Vec<Vec<f64>>, ReplayError> {
    let model = &scene.model;
    let n = model.dof();
    let mut data = RobotData::new(model);
    let mut jacobian = Jacobian::zeros(n);
    let mut pinv = Jacobian::zeros(n);
    let err = |e: spg_robot::ModelError| SceneError::new(&scene.path, "robot", e.to_string());
    let mut out = Vec::with_capacity(q.len());
    for (k, q) in q.iter().enumerate() {
        let held = held(k);
        spg_robot::forward_kinematics(model, &mut data, q).map_err(err)?;
        spg_robot::frame_jacobian(model, &data, model.tip_frame(), &mut jacobian).map_err(err)?;
        spg_robot::jacobian_transpose_pinv(&jacobian, PinvDamping::default(), &mut pinv);
        let mut h = Vector6::zeros();
        for j in 0..n {
            let torque = scene.spg.stiffness[j] * (held[j] - q[j]);
            h += pinv.column(j) * torque;
        }
        out.push(h.as_slice().to_vec());
    }
    Ok(out)
}
