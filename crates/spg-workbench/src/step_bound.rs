//! A scene's stated worst-case SPG step ([`spg_core::bound`]) as `spg check`, `spg step --json`
//! and `spg drive` report it: measured on this machine, set against the SPG period and the
//! robot's cycle, and checked against a budget a user gives.

use std::fmt::Write as _;

use serde::Serialize;
use spg_core::{SetPointGenerator, StepBound};

use crate::runner::{self, Observer, Sample};
use crate::scene::{Scene, SceneError};
use crate::summary::Timing;

/// One level's worst case, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct LevelBoundReport {
    /// Level name.
    pub name: String,
    /// Joints, the level's own rows, the held rows of the levels above.
    pub joints: usize,
    /// See above.
    pub own_rows: usize,
    /// See above.
    pub held_rows: usize,
    /// The solver tried first (`active_set` or `clarabel`).
    pub solver: &'static str,
    /// The active set's iteration cap.
    pub iteration_cap: u32,
    /// Its fixed part of a solve for the level's sizes (s): loading the data, the start, the
    /// certificate.
    pub fixed_seconds: f64,
    /// One of its iterations for the level's sizes (s).
    pub iteration_seconds: f64,
    /// Clarabel's iteration cap.
    pub clarabel_iteration_cap: u32,
    /// Clarabel's most expensive iteration (s).
    pub clarabel_iteration_seconds: f64,
    /// The level's bound alone when its first solver answers, at its cap (s).
    pub seconds: f64,
    /// The level's bound through every attempt (Clarabel, the relaxed retry) (s).
    pub fallback_seconds: f64,
}

/// A stack's worst-case step, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct BoundReport {
    /// The step's bound when every level's first solver answers (s).
    pub seconds: f64,
    /// The step's bound when every level runs through all its attempts (s).
    pub fallback_seconds: f64,
    /// The stages outside the QPs (s).
    pub outside_qp_seconds: f64,
    /// The SPG period ΔT (s).
    pub spg_period: f64,
    /// The robot's controller cycle (s): the scene robot's discrete law's, or the real robot's
    /// callback cycle (`spg drive`), inside which a robot's client steps the SPG; null for an
    /// ideal simulated robot.
    pub robot_cycle: Option<f64>,
    /// The active set's iterations of all levels of a step together.
    pub iteration_budget: u32,
    /// Per level, highest priority first.
    pub levels: Vec<LevelBoundReport>,
    /// The stack the bound is of (of several, the costliest: an application's phase).
    pub stack: usize,
    #[serde(skip)]
    bound: StepBound,
}

impl BoundReport {
    /// The report of `bound` for a loop with the SPG period `spg_period` and the robot's cycle.
    pub fn new(bound: StepBound, spg_period: f64, robot_cycle: Option<f64>) -> BoundReport {
        BoundReport {
            seconds: bound.seconds(),
            fallback_seconds: bound.fallback_seconds(),
            outside_qp_seconds: bound.outside_qp_seconds,
            spg_period,
            robot_cycle,
            iteration_budget: bound.iteration_budget,
            levels: bound
                .levels
                .iter()
                .map(|l| LevelBoundReport {
                    name: l.name.clone(),
                    joints: l.shape.joints,
                    own_rows: l.shape.own_rows,
                    held_rows: l.shape.held_rows,
                    solver: l.solver.name(),
                    iteration_cap: l.iteration_cap,
                    fixed_seconds: l.fixed_seconds,
                    iteration_seconds: l.iteration_seconds,
                    clarabel_iteration_cap: l.clarabel_iteration_cap,
                    clarabel_iteration_seconds: l.clarabel_iteration_seconds,
                    seconds: l.seconds,
                    fallback_seconds: l.fallback_seconds,
                })
                .collect(),
            stack: bound.stack,
            bound,
        }
    }

    /// The same bound, set against a real robot's callback cycle (`spg drive`).
    pub fn for_robot_cycle(mut self, cycle: f64) -> BoundReport {
        self.robot_cycle = Some(cycle);
        self
    }

    /// `spg check`'s lines: the bound against the period and the cycle, one line per level, and
    /// a warning where the bound exceeds the SPG period (a step that must be done before the
    /// next set-point is due). Against a real robot's callback cycle, `spg drive` warns.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let cycle = match self.robot_cycle {
            Some(c) => format!(", robot cycle {}", us(c)),
            None => String::new(),
        };
        let budget = if self.levels.iter().any(|l| l.solver == "active_set") {
            format!(", the levels' {} iterations at most", self.iteration_budget)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "  step bound: {} worst case on this machine (SPG period {}{cycle}); {} outside the \
             QPs{budget}, {} if every level is handed to Clarabel and retried",
            us(self.seconds),
            us(self.spg_period),
            us(self.outside_qp_seconds),
            us(self.fallback_seconds)
        );
        for (k, l) in self.levels.iter().enumerate() {
            let how = if l.solver == "active_set" {
                format!(
                    "active set {:.1} µs + ≤ {} iterations × {:.1} µs",
                    2.0 * l.fixed_seconds * 1e6,
                    l.iteration_cap,
                    l.iteration_seconds * 1e6
                )
            } else {
                format!(
                    "Clarabel ≤ {} iterations × {:.1} µs",
                    l.clarabel_iteration_cap,
                    l.clarabel_iteration_seconds * 1e6
                )
            };
            let _ = writeln!(
                s,
                "    level {k} '{}' ({} own rows, {} held, {} joints): {} = {}",
                l.name,
                l.own_rows,
                l.held_rows,
                l.joints,
                how,
                us(l.seconds)
            );
        }
        if let Some(warning) = self.over(self.spg_period, "the SPG period") {
            let _ = writeln!(s, "  warning: {warning}");
        }
        s
    }

    /// Where the bound exceeds `budget` (named `what`): the first level at which the running
    /// total (the stages outside the QPs, then each level's bound in order) passes it.
    pub fn over(&self, budget: f64, what: &str) -> Option<String> {
        let (k, level, total) = self.bound.first_level_over(budget)?;
        Some(format!(
            "the step's worst case {} exceeds {what} ({}): at level {k} '{}' the levels so far \
             take up to {} (that level alone {})",
            us(self.seconds),
            us(budget),
            level.name,
            us(total),
            us(level.seconds)
        ))
    }
}

/// Measures the worst-case step of `scene`'s stack on a generator of its own (the runs build
/// theirs).
pub fn measure(scene: &Scene) -> Result<BoundReport, SceneError> {
    Ok(measure_on(scene, &mut scene.spg_generator()?))
}

/// Measures the worst-case step of `scene`'s stack on `spg`, a generator of it that has not
/// stepped yet ([`SetPointGenerator::step_bound`]).
pub fn measure_on(scene: &Scene, spg: &mut SetPointGenerator) -> BoundReport {
    let robot_cycle = if let spg_sim::Law::Discrete(law) = &scene.sim.ifc.law {
        Some(law.period())
    } else {
        None
    };
    BoundReport::new(spg.step_bound(), scene.spg.dt, robot_cycle)
}

/// The steps of a short closed-loop run of a scene on its simulated robot on this machine, wall
/// time each: what a real robot's loop can expect of the SPG here, beside the bound.
#[derive(Debug, Clone, Serialize)]
pub struct DryRun {
    /// Steps measured.
    pub steps: usize,
    /// Median step (s).
    pub p50: f64,
    /// 99th percentile (s).
    pub p99: f64,
    /// 99.9th percentile (s).
    pub p999: f64,
    /// Costliest step (s).
    pub max: f64,
}

impl DryRun {
    /// Steps [`dry_run`] takes (fewer where the scene is shorter): enough for a 99.9th
    /// percentile that is not the maximum.
    pub const STEPS: usize = 2000;

    /// The line that states it, against the robot's cycle.
    pub fn describe(&self, cycle: f64) -> String {
        format!(
            "  dry run: {} SPG steps of the scene on its simulated robot on this machine: median \
             {}, p99 {}, p99.9 {}, max {} (robot cycle {})\n",
            self.steps,
            us(self.p50),
            us(self.p99),
            us(self.p999),
            us(self.max),
            us(cycle)
        )
    }

    /// The warning for steps that will miss `cycle` (named `what`): where the 99.9th percentile
    /// passes it.
    pub fn misses(&self, cycle: f64, what: &str) -> Option<String> {
        (self.p999 > cycle).then(|| {
            format!(
                "1 in 1000 of the dry run's SPG steps took {} or more on this machine, past \
                 {what}: expect missed cycles (--realtime prepares the loop's thread; or a \
                 lighter stack, a longer spg.dt)",
                us(self.p999)
            )
        })
    }
}

/// Wall times of every step.
struct StepTimes(Timing);

impl Observer for StepTimes {
    fn observe(&mut self, sample: &Sample<'_>) {
        self.0.record(sample.report.seconds);
    }
}

/// Runs `scene` closed loop on its simulated robot for [`DryRun::STEPS`] steps (at most its
/// duration) and returns its steps' wall times' distribution.
pub fn dry_run(scene: &Scene) -> Result<DryRun, SceneError> {
    let mut times = StepTimes(Timing::new());
    let duration = scene
        .file
        .run
        .duration
        .min(DryRun::STEPS as f64 * scene.spg.dt);
    runner::run(scene, Some(duration), &mut [&mut times], |_, _| {})?;
    let t = &times.0;
    Ok(DryRun {
        steps: t.count() as usize,
        p50: t.quantile(0.5),
        p99: t.quantile(0.99),
        p999: t.quantile(0.999),
        max: t.quantile(1.0),
    })
}

/// Seconds in microseconds, or milliseconds past 10 ms.
pub fn us(seconds: f64) -> String {
    if seconds >= 0.01 {
        format!("{:.1} ms", seconds * 1e3)
    } else {
        format!("{:.0} µs", seconds * 1e6)
    }
}
