//! A scene's stated worst-case SPG step ([`spg_core::bound`]) as `spg check`, `spg step --json`
//! and `spg drive` report it: measured on this machine, set against the SPG period and the
//! robot's cycle, and checked against a budget a user gives.

use std::fmt::Write as _;

use serde::Serialize;
use spg_core::{SetPointGenerator, StepBound};

use crate::scene::{Scene, SceneError};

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
    /// Its most expensive iteration measured for the level's sizes (s).
    pub iteration_seconds: f64,
    /// Clarabel's iteration cap.
    pub clarabel_iteration_cap: u32,
    /// Clarabel's most expensive iteration (s).
    pub clarabel_iteration_seconds: f64,
    /// The level's bound when its first solver answers (s).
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
    /// Per level, highest priority first.
    pub levels: Vec<LevelBoundReport>,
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
                    iteration_seconds: l.iteration_seconds,
                    clarabel_iteration_cap: l.clarabel_iteration_cap,
                    clarabel_iteration_seconds: l.clarabel_iteration_seconds,
                    seconds: l.seconds,
                    fallback_seconds: l.fallback_seconds,
                })
                .collect(),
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
        let _ = writeln!(
            s,
            "  step bound: {} worst case on this machine (SPG period {}{cycle}); {} outside the \
             QPs, {} if every level is handed to Clarabel and retried",
            us(self.seconds),
            us(self.spg_period),
            us(self.outside_qp_seconds),
            us(self.fallback_seconds)
        );
        for (k, l) in self.levels.iter().enumerate() {
            let how = if l.solver == "active_set" {
                format!(
                    "active set ≤ {} iterations × {:.1} µs",
                    l.iteration_cap + 3,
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

/// Seconds in microseconds, or milliseconds past 10 ms.
fn us(seconds: f64) -> String {
    if seconds >= 0.01 {
        format!("{:.1} ms", seconds * 1e3)
    } else {
        format!("{:.0} µs", seconds * 1e6)
    }
}
