//! The numbers a run is judged by: per-task bound errors, torques, wrenches, tank, QP timing.

use std::collections::BTreeMap;

use serde::Serialize;

use spg_core::{BoundSource, SolverKind};

use crate::runner::{Observer, RunStats, Sample};

mod sections;

/// Error of one task against its bounds over a run (0 inside the bounds).
#[derive(Debug, Clone, Serialize)]
pub struct TaskSummary {
    /// Task name.
    pub name: String,
    /// Task type.
    pub kind: String,
    /// Priority level (0 = highest).
    pub level: usize,
    /// RMS of the bound violation per row.
    pub rms_error: Vec<f64>,
    /// Largest bound violation per row.
    pub max_error: Vec<f64>,
    /// Steps on which some row's β-bounds crossed and were reconciled to their centre.
    pub crossed_steps: usize,
}

/// One phase of an application's run.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseSummary {
    /// The phase's name.
    pub name: String,
    /// Its first step's time (s).
    pub start: f64,
    /// The time its last step ended (s).
    pub end: f64,
    /// The outcome that ended it; `None`: the run's end (the clock, an interrupt) ended it.
    pub outcome: Option<String>,
    /// What fired, with the values it read (the recording's log line).
    pub ended_by: Option<String>,
    /// Per task that took part in the phase: its bound errors over the phase.
    pub tasks: Vec<PhaseTaskError>,
}

/// A task's bound errors over one phase.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseTaskError {
    /// Task name.
    pub name: String,
    /// RMS of the bound violation per row.
    pub rms_error: Vec<f64>,
    /// Largest bound violation per row.
    pub max_error: Vec<f64>,
}

/// `summary.json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// Simulated time reached (s).
    pub duration: f64,
    /// Whether the run was interrupted before the end of its duration.
    pub interrupted: bool,
    /// SPG steps.
    pub steps: usize,
    /// Per task.
    pub tasks: Vec<TaskSummary>,
    /// max |τ_s| per joint (Nm).
    pub max_abs_tau_s: Vec<f64>,
    /// max |h_s| per base axis (fx, fy, fz, mx, my, mz), the static estimate at the tip.
    pub max_abs_h_s: Vec<f64>,
    /// The largest band per base axis that the robot's known joint friction can hide in `h_s`
    /// (`StepReport::tip_wrench_band`; zeros where the scene's robot has none).
    pub max_h_s_band: Vec<f64>,
    /// max |F| per base axis of the true contact wrench the tool exerts (from the simulator).
    pub max_abs_contact: Vec<f64>,
    /// Minimum tank energy per joint (J).
    pub min_tank_energy: Vec<f64>,
    /// Steps per joint on which `q̇_v` sat on a bound the tank set: the tank limited the motion.
    pub tank_limited_steps: Vec<usize>,
    /// Time per joint with the tank below 1 % of its initial energy (s).
    pub tank_low_seconds: Vec<f64>,
    /// Energy the IFC delivered to the robot per joint, `∫ τ q̇ dt` (J).
    pub ifc_energy: Vec<f64>,
    /// Deepest contact penetration (m).
    pub max_penetration: f64,
    /// The level solver the scene asked for (`active_set` or `clarabel`).
    pub solver: String,
    /// Wall time from the start of the run (building the SPG, the robot's own start) to the
    /// first control period (s).
    pub startup_seconds: f64,
    /// Wall time of the first SPG step (s): the first period's, apart from the loop's below.
    pub first_step: f64,
    /// Wall time of the whole SPG step over the loop, every step after the first (s): median.
    pub step_p50: f64,
    /// 99th percentile.
    pub step_p99: f64,
    /// Maximum.
    pub step_max: f64,
    /// QP time per SPG step, all levels, every step after the first (s): median.
    pub qp_p50: f64,
    /// 99th percentile.
    pub qp_p99: f64,
    /// Maximum.
    pub qp_max: f64,
    /// Level solves the active-set method handed to Clarabel, over the run.
    pub clarabel_fallbacks: usize,
    /// The same, by the reason the active-set method gave.
    pub clarabel_fallback_reasons: BTreeMap<String, usize>,
    /// Level solves the active-set method certified from the previous step's working set, as a
    /// fraction of the level solves it certified (0 with Clarabel).
    pub hot_start_fraction: f64,
    /// Most working-set factorisations the active-set method spent on one level.
    pub active_set_max_iterations: u32,
    /// Steps that fell back.
    pub fallbacks: usize,
    /// Steps whose input was refused.
    pub held: usize,
    /// Steps in which a lower level needed the relaxed retry.
    pub relaxed: usize,
    /// The first unusual step, if any.
    pub first_problem: Option<String>,
    /// Simulated time over wall time.
    pub real_time_factor: f64,
    /// Wall time (s).
    pub wall_seconds: f64,
    /// Size of the recording (bytes), 0 without one.
    pub output_bytes: u64,
    /// Time the tool was in contact (its contact force above [`CONTACT_FORCE`]) (s).
    pub contact_seconds: f64,
    /// RMS over those steps of |h_s − f| (N): the static estimate's force against the true
    /// contact force, base axes (0 without contact).
    pub estimate_error_rms: f64,
    /// Over those steps but the first [`BAND_SETTLE`] seconds of each contact and of each phase
    /// (a touchdown, and the change of motion a new phase makes, are the arm's inertia, which no
    /// static estimate sees: the peak contact force is its measure), per base axis (fx, fy, fz), the most by which the estimate's force was off the
    /// true force beyond its friction band, `max(|h_s − f| − band)` (N; 0 or less: always
    /// within; what is left is the arm's dynamics and the damper, which the band does not count).
    pub estimate_beyond_band_max: Vec<f64>,
    /// Physics steps inside the SPG periods that began and ended with the tool in contact, and
    /// those of them after which the tool touched nothing: contact chatter at the physics step,
    /// which a period's mean force hides (`None` on a robot that reports no physics steps).
    pub contact_held_steps: Option<u64>,
    /// See [`Summary::contact_held_steps`].
    pub contact_lost_steps: Option<u64>,
    /// The largest mean contact force on the tool over any [`CONTACT_WINDOW`] (N): the change of
    /// the simulator's tool impulse over the window, divided by it. Unlike `max_abs_contact`
    /// (one physics step's impulse over its `dt`, which for an impact grows as `dt` shrinks),
    /// it does not depend on the physics step.
    pub peak_contact_force: f64,
    /// The largest contact impulse on the tool over any [`CONTACT_WINDOW`] (N·s): an impact's
    /// size (`peak_contact_force` × the window).
    pub peak_contact_impulse: f64,
    /// When that window ended (s).
    pub peak_contact_time: f64,
    /// The robot driven (`rapier simulation of …`, `franka://HOST`).
    pub robot: String,
    /// Whether the robot measures its contact wrench (the contact fields are zero where not).
    pub contact_measured: bool,
    /// The robot's error that ended the run early, if one did.
    pub robot_error: Option<String>,
    /// The robot's real-time cycle, where it has one: the work per cycle (controller and IFC
    /// law, s) as median, 99th percentile and maximum, and the cycles over their period.
    pub cycle_p50: Option<f64>,
    /// 99th percentile.
    pub cycle_p99: Option<f64>,
    /// Maximum.
    pub cycle_max: Option<f64>,
    /// Cycles whose work overran the period.
    pub cycle_overruns: Option<u64>,
    /// What the cycle's timing measures (`controller + IFC law`; on ROS 2 `joint state in to
    /// set-point out`).
    pub cycle_timed: Option<String>,
    /// Control periods no fresh joint state started in time, where the robot's states arrive on
    /// their own clock (ROS 2; on other robots where any state came late). The SPG stepped over
    /// them: its time is the robot's.
    pub stale_periods: Option<u64>,
    /// Joint states that started their period late (more than half a period after it was due),
    /// where the robot's states arrive on their own clock (ROS 2).
    pub late_states: Option<u64>,
    /// The robot's command success rate at the end (the fraction of commands it received in
    /// time), where it reports one.
    pub command_success_rate: Option<f64>,
    /// Samples the observers missed on a real robot (they fell behind its loop; 0 in
    /// simulation).
    pub dropped_samples: u64,
    /// The period of the robot's joint states measured before the run, where they come on the
    /// robot's own clock (ROS 2) (s).
    pub robot_state_period: Option<f64>,
    /// Whether the SPG ran at that period instead of the scene's `spg.dt` (`spg drive
    /// --at-robot-rate`).
    pub at_robot_rate: bool,
    /// The outcome that ended the application, for a scene with phases (`None`: the run's
    /// duration, or an interrupt, ended it first; and for a scene without phases). Not
    /// `outcome`: a sweep's results table has that column for its points.
    pub application_outcome: Option<String>,
    /// The phases in the order they ran (empty for a scene without phases).
    pub phases: Vec<PhaseSummary>,
    /// The tool's first touch of each obstacle it touched, with the peak its surface's law
    /// predicts beside the one measured (`crate::touchdown`); empty where the robot does not
    /// measure its contact.
    pub touchdowns: Vec<crate::touchdown::TouchdownSummary>,
    /// Whether the robot was a simulation (a replay refuses such a run as a robot's).
    pub simulated: bool,
    /// The scene file the run started from (absolute where it could be resolved).
    pub scene_file: String,
    /// The robot's joints, in order.
    pub joints: Vec<String>,
    /// The SPG's period ΔT (s).
    pub spg_dt: f64,
}

impl Summary {
    /// The names of `summary.json`'s top-level fields (what sweeps may collect).
    pub fn fields() -> Vec<String> {
        match serde_json::to_value(Summary::default()) {
            Ok(serde_json::Value::Object(map)) => map.keys().cloned().collect(),
            _ => Vec::new(),
        }
    }
}

/// A tank below this fraction of its initial energy counts as low in [`Summary::tank_low_seconds`].
pub const TANK_LOW_FRACTION: f64 = 0.01;

pub use crate::runner::CONTACT_FORCE;

/// The window of [`Summary::peak_contact_force`] (s): long against a physics step, short against
/// the tracking (10 ms = 5 SPG steps at 500 Hz).
pub const CONTACT_WINDOW: f64 = 0.01;

/// How long after a contact begins its estimate is held to its friction band
/// ([`Summary::estimate_beyond_band_max`]), and after a phase begins: a touchdown's transient
/// (s).
pub const BAND_SETTLE: f64 = 0.5;

/// Accumulates a [`Summary`] step by step: one observer per section, each filling its own
/// fields ([`sections`]), joined into one `summary.json`.
pub struct SummaryObserver {
    tasks: sections::Tasks,
    wrenches: sections::Wrenches,
    contact: sections::Contact,
    tanks: sections::Tanks,
    solving: sections::Solving,
    application: sections::Application,
    /// The touchdown section (a scene's run: its obstacles).
    touchdown: Option<crate::touchdown::TouchdownObserver>,
    /// The scene's file and joints (a scene's run).
    scene: Option<(String, Vec<String>)>,
    /// The SPG's period (s).
    dt: f64,
}

impl SummaryObserver {
    /// An observer of SPG steps `dt` apart whose tanks start with `tank_initial` (J per joint).
    pub fn new(dt: f64, tank_initial: &[f64]) -> SummaryObserver {
        SummaryObserver {
            tasks: Default::default(),
            wrenches: Default::default(),
            contact: sections::Contact::new(dt),
            tanks: sections::Tanks::new(dt, tank_initial),
            solving: Default::default(),
            application: sections::Application::new(dt, Vec::new()),
            touchdown: None,
            scene: None,
            dt,
        }
    }

    /// The observer of a run of `scene`, with its phases' names and its obstacles' touchdowns.
    pub fn for_scene(scene: &crate::scene::Scene) -> SummaryObserver {
        let mut s = SummaryObserver::new(scene.spg.dt, &scene.spg.tank.initial);
        if let Some(app) = &scene.application {
            let names = app.phases.iter().map(|p| p.name.clone()).collect();
            s.application = sections::Application::new(scene.spg.dt, names);
        }
        s.touchdown = Some(crate::touchdown::TouchdownObserver::for_scene(scene));
        let file = std::fs::canonicalize(&scene.path).unwrap_or_else(|_| scene.path.clone());
        s.scene = Some((
            file.display().to_string(),
            crate::replay::joint_names(&scene.model),
        ));
        s
    }
}

/// Whether `v` sits on a side of `bound` that the tank set (relative tolerance 1e-9).
pub fn on_tank_bound(v: f64, bound: &spg_core::JointBoundReport) -> bool {
    let on = |b: f64| (v - b).abs() <= 1e-9 * (1.0 + b.abs());
    (bound.lower_source == BoundSource::Tank && on(bound.lower))
        || (bound.upper_source == BoundSource::Tank && on(bound.upper))
}

impl Observer for SummaryObserver {
    fn observe(&mut self, s: &Sample<'_>) {
        if let Some(t) = &mut self.touchdown {
            t.observe(s);
        }
        self.tasks.observe(s);
        self.wrenches.observe(s);
        self.contact.observe(s);
        self.tanks.observe(s);
        self.solving.observe(s);
        self.application.observe(s, &self.tasks.tasks);
    }
}

/// How far `v` is outside `[lower, upper]`.
pub fn violation(v: f64, lower: f64, upper: f64) -> f64 {
    (v - upper).max(lower - v).max(0.0)
}

/// Durations in a fixed-size histogram (the robot backends' own, [`spg_ifc::latency`]).
pub type Timing = spg_ifc::latency::Latencies;

impl SummaryObserver {
    /// The summary, with the run's own numbers: the run's and the robot's, then each
    /// section's.
    pub fn finish(
        &self,
        scene: &str,
        solver: SolverKind,
        stats: &RunStats,
        output_bytes: u64,
    ) -> Summary {
        let timing = stats.robot.timing.as_ref();
        let mut out = Summary {
            scene: scene.to_string(),
            duration: stats.duration,
            interrupted: stats.interrupted,
            steps: stats.steps,
            ifc_energy: stats.energy.clone(),
            max_penetration: stats.max_penetration,
            solver: solver.name().to_string(),
            startup_seconds: stats.startup_seconds,
            fallbacks: stats.fallbacks,
            held: stats.held,
            relaxed: stats.relaxed,
            first_problem: stats.first_problem.clone(),
            real_time_factor: stats.duration / stats.wall_seconds.max(1e-9),
            wall_seconds: stats.wall_seconds,
            output_bytes,
            robot: stats.robot_name.clone(),
            robot_error: stats.robot_error.as_ref().map(|e| e.to_string()),
            cycle_p50: timing.map(|t| t.p50),
            cycle_p99: timing.map(|t| t.p99),
            cycle_max: timing.map(|t| t.max),
            cycle_overruns: timing.map(|t| t.overruns),
            cycle_timed: timing.map(|t| t.what.to_string()),
            // The robot's own counts where it keeps them (ROS 2); else the runner's, where a
            // state came late at all (a Franka whose cycles passed without a call).
            stale_periods: stats
                .robot
                .stale_periods
                .or((stats.late_steps > 0).then_some(stats.missed_periods)),
            late_states: stats
                .robot
                .late_states
                .or((stats.late_steps > 0).then_some(stats.late_steps)),
            command_success_rate: stats.robot.command_success_rate,
            touchdowns: self
                .touchdown
                .as_ref()
                .map_or_else(Vec::new, |t| t.touchdowns()),
            simulated: stats.robot_simulated,
            scene_file: self
                .scene
                .as_ref()
                .map_or_else(String::new, |s| s.0.clone()),
            joints: self.scene.as_ref().map_or_else(Vec::new, |s| s.1.clone()),
            spg_dt: self.dt,
            ..Summary::default()
        };
        self.tasks.fill(&mut out);
        self.wrenches.fill(&mut out);
        self.contact.fill(&mut out);
        self.tanks.fill(&mut out);
        self.solving.fill(&mut out);
        self.application
            .fill(&mut out, &self.tasks.tasks, stats.duration);
        out
    }
}
