//! The closed loop of Fig. 2: the SPG reads the simulated robot's joint state every ΔT and
//! commands a new set-point, which the IFC holds while the physics steps.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use nalgebra::{Isometry3, Vector3, Vector6};
use spg_core::{SetPointGenerator, StepOutcome, StepReport};
use spg_robot::RobotData;
use spg_sim::{Readout, Simulation};

use crate::scene::{Scene, SceneError};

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
    /// The simulator's state the SPG read.
    pub readout: &'a Readout,
    /// The static wrench estimate `h_s = J(q)⁺ᵀ K (q_v − q)` at the tip, base axes, as the SPG
    /// computed it (`report.tip_wrench`): force and moment the springs exert on the environment.
    pub h_s: Vector6<f64>,
    /// The contact wrench the robot's tool exerts on the environment, at the tip, base axes:
    /// its mean over the SPG period before this sample (minus the change of the readout's
    /// [`spg_sim::Readout::tool_wrench_impulse`] over the period, divided by it; zero at the
    /// first sample). The last physics step's wrench alone is `-readout.tool_wrench()`.
    pub contact: Vector6<f64>,
    /// [`Sample::contact`] per obstacle (index into the scene's obstacles).
    pub contact_from: &'a [Vector6<f64>],
    /// Tip of the physical robot.
    pub tip_physical: Isometry3<f64>,
    /// Tip of the virtual robot (at the q_v the step started from).
    pub tip_virtual: Isometry3<f64>,
    /// The simulation (for link poses).
    pub sim: &'a Simulation,
}

/// Something that watches a run step by step.
pub trait Observer {
    /// Called after every SPG step, before the physics advances.
    fn observe(&mut self, sample: &Sample<'_>);
}

/// What a run produced besides the observers' records.
#[derive(Debug, Clone)]
pub struct RunStats {
    /// SPG steps taken.
    pub steps: usize,
    /// Simulated time (s).
    pub duration: f64,
    /// Wall time of the whole loop (s).
    pub wall_seconds: f64,
    /// Steps whose outcome was a fallback.
    pub fallbacks: usize,
    /// Steps whose input was refused (set-point held).
    pub held: usize,
    /// Steps in which a lower level was solved only on the relaxed retry.
    pub relaxed: usize,
    /// The first message of an unusual step, if any.
    pub first_problem: Option<String>,
    /// Energy the IFC delivered per joint over the run (J).
    pub energy: Vec<f64>,
    /// Deepest contact penetration seen in any physics step (m).
    pub max_penetration: f64,
    /// Whether the run was stopped before its end ([`run_until`]); `steps` and `duration` are
    /// then what it reached.
    pub interrupted: bool,
}

/// Runs a scene for its duration (or `duration` if given), calling every observer each SPG step.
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
    mut progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunStats, SceneError> {
    let mut spg: SetPointGenerator = scene.spg_generator()?;
    let mut sim = Simulation::from_robot(scene.sim.clone(), &scene.urdf)
        .map_err(|e| SceneError::new(&scene.path, "robot", e.to_string()))?;
    let model = &scene.model;
    let duration = duration.unwrap_or(scene.file.run.duration);
    let dt = scene.spg.dt;
    let steps = (duration / dt).round() as usize;
    let mut stats = RunStats {
        steps,
        duration: steps as f64 * dt,
        wall_seconds: 0.0,
        fallbacks: 0,
        held: 0,
        relaxed: 0,
        first_problem: None,
        energy: Vec::new(),
        max_penetration: 0.0,
        interrupted: false,
    };
    let mut events: Vec<_> = scene.file.events.iter().collect();
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    let mut next_event = 0;
    let start = Instant::now();
    // The readout's impulses at the last sample: the period means are taken from them.
    let mut mark = PeriodMark::new(sim.readout());
    let mut contact_from = vec![Vector6::zeros(); scene.sim.obstacles.len()];
    for step in 0..steps {
        if stop.load(Ordering::SeqCst) {
            stats.interrupted = true;
            stats.steps = step;
            stats.duration = step as f64 * dt;
            break;
        }
        let t = step as f64 * dt;
        while next_event < events.len() && events[next_event].t <= t + 1e-12 {
            let e = events[next_event];
            let k = scene
                .sim
                .obstacles
                .iter()
                .position(|o| o.name == e.obstacle)
                .expect("checked at load");
            match e.position {
                Some(p) => {
                    sim.set_obstacle_pose(k, Vector3::from(p), scene.sim.obstacles[k].rotation)
                }
                None => sim.set_obstacle_enabled(k, false),
            }
            next_event += 1;
        }
        let (q, qdot) = {
            let r = sim.readout();
            (r.q.clone(), r.qdot.clone())
        };
        spg.step(t, &q, Some(&qdot));
        let report = spg.report();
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
        let contact = -mark.mean(sim.readout(), &mut contact_from);
        let sample = Sample {
            step,
            t,
            report,
            virtual_data: spg.virtual_data(),
            physical_data: spg.physical_data(),
            readout: sim.readout(),
            h_s: Vector6::from(report.tip_wrench),
            contact,
            contact_from: &contact_from,
            tip_physical: sim.tip_pose(),
            tip_virtual: *spg.virtual_data().frame_pose(model.tip_frame()),
            sim: &sim,
        };
        for o in observers.iter_mut() {
            o.observe(&sample);
        }
        mark.set(sim.readout());
        let q_v = spg.q_v().to_vec();
        sim.set_setpoint(&q_v)
            .map_err(|e| SceneError::new(&scene.path, "", e.to_string()))?;
        for _ in 0..scene.sim.steps_per_setpoint() {
            let r = sim.step();
            stats.max_penetration = stats.max_penetration.max(r.max_penetration());
        }
        progress(step + 1, steps);
    }
    stats.wall_seconds = start.elapsed().as_secs_f64();
    stats.energy = sim.readout().energy.clone();
    Ok(stats)
}

/// The time and the tool's wrench impulses of the readout at the last sample.
struct PeriodMark {
    time: f64,
    tool: Vector6<f64>,
    from: Vec<Vector6<f64>>,
}

impl PeriodMark {
    fn new(r: &Readout) -> PeriodMark {
        PeriodMark {
            time: r.time,
            tool: r.tool_wrench_impulse,
            from: r.tool_wrench_impulse_from.clone(),
        }
    }

    fn set(&mut self, r: &Readout) {
        self.time = r.time;
        self.tool = r.tool_wrench_impulse;
        self.from.copy_from_slice(&r.tool_wrench_impulse_from);
    }

    /// The mean wrench on the tool since the mark, and per obstacle into `from` (each negated:
    /// what the tool exerts on the environment).
    fn mean(&self, r: &Readout, from: &mut [Vector6<f64>]) -> Vector6<f64> {
        for (k, f) in from.iter_mut().enumerate() {
            *f = -r.mean_tool_wrench_from_since(k, self.time, &self.from[k]);
        }
        r.mean_tool_wrench_since(self.time, &self.tool)
    }
}

/// Position of an isometry as a vector.
pub fn position(p: &Isometry3<f64>) -> Vector3<f64> {
    p.translation.vector
}
