//! The closed loop of Fig. 2: every ΔT the robot hands its joint state to the SPG, which
//! commands a new set-point that the robot's IFC holds until the next period. The loop runs
//! against any robot behind [`spg_ifc::IfcRobot`] — the simulation, or a real one — and hands
//! every step to the observers (recorder, summary, tests), which read what the SPG computed.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use nalgebra::{Isometry3, Vector3, Vector6};
use spg_core::{SetPointGenerator, StepOutcome, StepReport};
use spg_ifc::{Controller, Flow, IfcRobot, LoopReport, RobotError, RobotState};
use spg_robot::{RobotData, RobotModel};

use crate::scene::{Scene, SceneError};
use crate::skill::{Sequencer, Switch, Transition};

/// Everything one SPG step of a run makes known, for observers (recorder, summary, tests).
pub struct Sample<'a> {
    /// Step index.
    pub step: usize,
    /// Time (s).
    pub t: f64,
    /// The SPG's report of this step (task values at `q_v_start`, the new `q_v`).
    pub report: &'a StepReport,
    /// The SPG's kinematics of this step at `q_v_start` (virtual robot)…
    pub virtual_data: &'a RobotData,
    /// … and at the measured `q` (physical robot).
    pub physical_data: &'a RobotData,
    /// The robot's state the SPG read.
    pub state: &'a RobotState<'a>,
    /// The static wrench estimate `h_s = J(q)⁺ᵀ K (q_v − q)` at the tip, base axes, as the SPG
    /// computed it (`report.tip_wrench`): force and moment the springs exert on the environment.
    pub h_s: Vector6<f64>,
    /// The contact wrench the robot's tool exerted on the environment, at the tip, base axes:
    /// its mean over the SPG period before this sample, as the robot measured it
    /// ([`spg_ifc::ContactMeasure`]); zero at the first sample, and where the robot cannot
    /// measure it ([`Sample::contact_measured`]).
    pub contact: Vector6<f64>,
    /// [`Sample::contact`] per obstacle (index into the scene's obstacles).
    pub contact_from: &'a [Vector6<f64>],
    /// Whether the robot measures its contact wrench.
    pub contact_measured: bool,
    /// Tip of the physical robot (the model's kinematics at the measured `q`).
    pub tip_physical: Isometry3<f64>,
    /// Tip of the virtual robot (at the q_v the step started from).
    pub tip_virtual: Isometry3<f64>,
    /// The application's phase this step ran in (0 without phases).
    pub phase: usize,
    /// The phase's end, if this step's monitors ended it (the next step runs in the next
    /// phase), with the monitors' state to describe it.
    pub transition: Option<Switch<'a>>,
}

impl Sample<'_> {
    /// What the robot reports beyond its state, as the type the caller knows it to be (the
    /// simulator's [`spg_sim::Readout`] in a simulated run); `None` if it is not that.
    pub fn details<T: 'static>(&self) -> Option<&T> {
        self.state.details?.downcast_ref()
    }
}

/// The tool counts as in contact above this contact force (N): the summary's contact time and
/// its touchdowns read it.
pub const CONTACT_FORCE: f64 = 0.5;

/// Something that watches a run step by step.
pub trait Observer {
    /// Called after every SPG step, before the robot holds the new set-point.
    fn observe(&mut self, sample: &Sample<'_>);
}

/// What a run produced besides the observers' records.
#[derive(Debug, Clone)]
pub struct RunStats {
    /// SPG steps taken.
    pub steps: usize,
    /// The run's time (s): SPG steps × ΔT.
    pub duration: f64,
    /// Wall time of the whole loop (s).
    pub wall_seconds: f64,
    /// Wall time from the start of [`run_robot`] (building the SPG, then the robot's own start:
    /// connecting, moving to q0) to the first control period (s).
    pub startup_seconds: f64,
    /// Steps whose outcome was a fallback.
    pub fallbacks: usize,
    /// Steps whose input was refused (set-point held).
    pub held: usize,
    /// Steps in which a lower level was solved only on the relaxed retry.
    pub relaxed: usize,
    /// The first message of an unusual step, if any.
    pub first_problem: Option<String>,
    /// Energy the IFC delivered per joint over the run (J), where the robot knows it (else
    /// empty).
    pub energy: Vec<f64>,
    /// Deepest contact penetration the robot saw (m; 0 where it cannot know).
    pub max_penetration: f64,
    /// Whether the run was stopped before its end ([`run_until`]); `steps` and `duration` are
    /// then what it reached.
    pub interrupted: bool,
    /// The robot driven ([`IfcRobot::describe`]).
    pub robot_name: String,
    /// Whether it is a simulation ([`IfcRobot::simulated`]).
    pub robot_simulated: bool,
    /// What the robot's loop reported at its end.
    pub robot: LoopReport,
    /// The robot's error that ended the run early, if one did: the observers have seen every
    /// step before it.
    pub robot_error: Option<RobotError>,
    /// Whether an outcome of the application's phases ended the run (before its duration).
    pub ended_by_outcome: bool,
    /// Steps whose joint state came more than a period after the last step's (on the robot's
    /// clock), and the periods they let pass: the SPG stepped over them
    /// ([`spg_core::SetPointGenerator::step_after`]), its time the robot's. Zero in a
    /// simulation.
    pub late_steps: u64,
    /// See [`RunStats::late_steps`].
    pub missed_periods: u64,
}

/// Runs a scene on its simulated robot for its duration (or `duration` if given), calling
/// every observer each SPG step.
pub fn run(
    scene: &Scene,
    duration: Option<f64>,
    observers: &mut [&mut dyn Observer],
    progress: impl FnMut(usize, usize),
) -> Result<RunStats, SceneError> {
    run_until(
        scene,
        duration,
        observers,
        progress,
        &AtomicBool::new(false),
    )
}

/// As [`run`], stopping before the next SPG step once `stop` is set (an interrupt): the
/// observers have then seen every step up to the time reached.
pub fn run_until(
    scene: &Scene,
    duration: Option<f64>,
    observers: &mut [&mut dyn Observer],
    progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunStats, SceneError> {
    let mut robot = scene.sim_robot()?;
    let stats = run_robot(&mut robot, scene, duration, observers, progress, stop)?;
    match &stats.robot_error {
        // The simulation fails only on what the scene gave it.
        Some(e) => Err(SceneError::new(&scene.path, "robot", e.to_string())),
        None => Ok(stats),
    }
}

/// The closed loop on any robot: the scene's SPG stepped every `spg.dt` for the scene's
/// duration (or `duration`), every step handed to the observers, until the end, `stop`, or a
/// robot error (reported in [`RunStats::robot_error`], the observers having seen every step
/// before it). The robot must have the scene's joint count.
pub fn run_robot(
    robot: &mut dyn IfcRobot,
    scene: &Scene,
    duration: Option<f64>,
    observers: &mut [&mut dyn Observer],
    mut progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunStats, SceneError> {
    let n = scene.model.dof();
    if robot.dof() != n {
        return Err(SceneError::new(
            &scene.path,
            "robot",
            format!(
                "{}: the scene's robot has {n} joints, this robot {}",
                robot.describe(),
                robot.dof()
            ),
        ));
    }
    let started = Instant::now();
    let spg = scene.spg_generator()?;
    let duration = duration.unwrap_or(scene.file.run.duration);
    let dt = scene.spg.dt;
    let steps = (duration / dt).round() as usize;
    let q_v0 = spg.q_v().to_vec();
    let mut closed = ClosedLoop {
        model: &scene.model,
        spg,
        dt,
        steps,
        step: 0,
        stop,
        started,
        observers,
        progress: &mut progress,
        contact_from: vec![Vector6::zeros(); scene.sim.obstacles.len()],
        period: None,
        stats: RunStats {
            steps,
            duration: steps as f64 * dt,
            wall_seconds: 0.0,
            startup_seconds: 0.0,
            fallbacks: 0,
            held: 0,
            relaxed: 0,
            first_problem: None,
            energy: Vec::new(),
            max_penetration: 0.0,
            interrupted: false,
            robot_name: robot.describe(),
            robot_simulated: robot.simulated(),
            robot: LoopReport::default(),
            robot_error: None,
            ended_by_outcome: false,
            late_steps: 0,
            missed_periods: 0,
        },
        sequencer: scene
            .application
            .as_ref()
            .map(|app| Sequencer::new(app, 0.0)),
    };
    let start = Instant::now();
    let ended = robot.run(dt, &q_v0, &mut closed);
    let time_run = closed.time_run();
    let mut stats = closed.stats;
    stats.wall_seconds = start.elapsed().as_secs_f64();
    match ended {
        Ok(report) => stats.robot = report,
        Err(e) => {
            stats.steps = closed.step;
            stats.duration = time_run;
            stats.robot_error = Some(e);
        }
    }
    Ok(stats)
}

/// The loop's state between two control periods: the SPG, the observers and the counts.
struct ClosedLoop<'a, 'o, 'p> {
    model: &'a RobotModel,
    spg: SetPointGenerator,
    dt: f64,
    steps: usize,
    step: usize,
    stop: &'a AtomicBool,
    /// When [`run_robot`] began: the first period's call ends the start-up.
    started: Instant,
    observers: &'a mut [&'o mut dyn Observer],
    progress: &'p mut dyn FnMut(usize, usize),
    contact_from: Vec<Vector6<f64>>,
    /// The SPG period the last step ran in, on the robot's clock (its time in periods).
    period: Option<usize>,
    stats: RunStats,
    /// The application's monitors, for a scene with phases.
    sequencer: Option<Sequencer<'a>>,
}

impl ClosedLoop<'_, '_, '_> {
    /// The robot's time the steps so far covered (s): up to the end of the last step's period.
    fn time_run(&self) -> f64 {
        self.period.map_or(0, |p| p + 1) as f64 * self.dt
    }
}

impl Controller for ClosedLoop<'_, '_, '_> {
    fn control(&mut self, state: &RobotState<'_>, q_v: &mut [f64]) -> Flow {
        // What the robot saw over the period that just ended.
        if let Some(c) = state.contact {
            self.stats.max_penetration = self.stats.max_penetration.max(c.max_penetration);
        }
        if let Some(e) = state.energy {
            self.stats.energy.clear();
            self.stats.energy.extend_from_slice(e);
        }
        // The period this state starts, on the robot's clock: its time in SPG periods, at least
        // the one after the last (a simulation's states come one period apart; a real robot's
        // that came late let periods pass, over which the SPG then steps).
        let now = (state.time / self.dt).round().max(0.0) as usize;
        let period = self.period.map_or(now, |last| now.max(last + 1));
        if period >= self.steps {
            self.stats.steps = self.step;
            return Flow::Finish;
        }
        if self.stop.load(Ordering::SeqCst) {
            self.stats.interrupted = true;
            self.stats.steps = self.step;
            self.stats.duration = self.time_run();
            return Flow::Finish;
        }
        if self.step == 0 {
            self.stats.startup_seconds = self.started.elapsed().as_secs_f64();
        }
        let passed = self.period.map_or(1, |last| period - last);
        if passed > 1 {
            self.stats.late_steps += 1;
            self.stats.missed_periods += (passed - 1) as u64;
        }
        self.period = Some(period);
        let t = period as f64 * self.dt;
        self.spg.step_after(
            t,
            u32::try_from(passed).unwrap_or(u32::MAX),
            state.q,
            Some(state.qdot),
        );
        let report = self.spg.report();
        count_outcome(&mut self.stats, report, t);
        let tip_physical = *self.spg.physical_data().frame_pose(self.model.tip_frame());
        let phase = self.sequencer.as_ref().map_or(0, |s| s.phase());
        let transition = self
            .sequencer
            .as_mut()
            .and_then(|s| s.observe(t, t + self.dt, report, &tip_physical.translation.vector));
        let mut contact = Vector6::zeros();
        if let Some(c) = state.contact {
            contact = Vector6::from_column_slice(&c.tool);
            for (to, from) in self.contact_from.iter_mut().zip(&c.from) {
                *to = Vector6::from_column_slice(from);
            }
        }
        let sample = Sample {
            step: self.step,
            t,
            report,
            virtual_data: self.spg.virtual_data(),
            physical_data: self.spg.physical_data(),
            state,
            h_s: Vector6::from(report.tip_wrench),
            contact,
            contact_from: &self.contact_from,
            contact_measured: state.contact.is_some(),
            tip_physical,
            tip_virtual: *self.spg.virtual_data().frame_pose(self.model.tip_frame()),
            phase,
            transition: transition
                .zip(self.sequencer.as_ref())
                .map(|(t, s)| Switch {
                    transition: t,
                    app: s.application(),
                    values: s.values(),
                }),
        };
        for o in self.observers.iter_mut() {
            o.observe(&sample);
        }
        q_v.copy_from_slice(self.spg.q_v());
        self.step += 1;
        match transition {
            Some(Transition { to: Some(next), .. }) => self
                .spg
                .switch_stack(next, t + self.dt)
                .expect("the application's phases are the generator's stacks"),
            Some(Transition { to: None, .. }) => {
                // The application's end: this was the last step.
                self.stats.ended_by_outcome = true;
                self.steps = period + 1;
                self.stats.steps = self.step;
                self.stats.duration = (period + 1) as f64 * self.dt;
            }
            None => {}
        }
        (self.progress)(period + 1, self.steps);
        Flow::Continue
    }
}

/// Counts a step's outcome into the run's statistics.
fn count_outcome(stats: &mut RunStats, report: &StepReport, t: f64) {
    if report.levels.iter().any(|l| l.relaxed) {
        stats.relaxed += 1;
    }
    match &report.outcome {
        StepOutcome::Solved => {}
        StepOutcome::Fallback { failed_level } => {
            stats.fallbacks += 1;
            stats.first_problem.get_or_insert_with(|| {
                format!(
                    "t = {t:.3} s: level {failed_level} not solved ({:?}); fell back",
                    report.levels[*failed_level].status
                )
            });
        }
        StepOutcome::Held { reason } => {
            stats.held += 1;
            stats
                .first_problem
                .get_or_insert_with(|| format!("t = {t:.3} s: set-point held: {reason}"));
        }
    }
}

/// Position of an isometry as a vector.
pub fn position(p: &Isometry3<f64>) -> Vector3<f64> {
    p.translation.vector
}
