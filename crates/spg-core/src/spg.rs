//! The set-point generator: the step pipeline over the tasks, the limit shaping, the tank and
//! the level QPs.

use std::time::Instant;

use spg_robot::{RobotData, RobotModel, forward_kinematics};

use crate::config::SpgConfig;
use crate::error::SpgError;
use crate::limits::{self, Interval, JointLimit};
use crate::qp::{LevelProblem, LevelQp, Rows};
use crate::report::{JointBoundReport, LevelReport, StepOutcome, StepReport, TaskReport};
use crate::tank::{self, Tank};
use crate::task::{Task, TaskContext};

/// One priority level: tasks solved together in one QP.
pub struct Level {
    /// A name for reports.
    pub name: String,
    /// The level's tasks; their rows are stacked in this order.
    pub tasks: Vec<Task>,
}

impl Level {
    /// A level of the given tasks.
    pub fn new(name: impl Into<String>, tasks: Vec<Task>) -> Level {
        Level {
            name: name.into(),
            tasks,
        }
    }
}

/// The task hierarchy, highest priority first.
pub struct Stack {
    /// The levels.
    pub levels: Vec<Level>,
}

struct LevelState {
    name: String,
    tasks: Vec<Task>,
    offset: usize,
    rows: usize,
    qp: LevelQp,
}

/// The hierarchical set-point generator for one robot.
pub struct SetPointGenerator {
    model: RobotModel,
    config: SpgConfig,
    joint_limits: Vec<JointLimit>,
    levels: Vec<LevelState>,
    rows: Rows,
    virtual_data: RobotData,
    physical_data: RobotData,
    q_v: Vec<f64>,
    qdot_v: Vec<f64>,
    /// The last usable measurement of `q`, and the SPG periods since it was taken (1 unless
    /// steps were held in between).
    q_prev: Option<Vec<f64>>,
    periods_since_q_prev: u32,
    qdot: Vec<f64>,
    bounds: Vec<Interval>,
    tank: Tank,
    report: StepReport,
}

impl SetPointGenerator {
    /// Builds the SPG for `model` with the task `stack`, starting at the set-point `q_v0`.
    pub fn new(
        model: RobotModel,
        config: SpgConfig,
        stack: Stack,
        q_v0: &[f64],
    ) -> Result<SetPointGenerator, SpgError> {
        let n = model.dof();
        config.validate(n)?;
        model.check_joint_vector("initial set-point q_v0", q_v0)?;
        for (i, &q) in q_v0.iter().enumerate() {
            if q < config.limits.lower[i] || q > config.limits.upper[i] {
                return Err(SpgError::config(
                    format!("q_v0[{i}]"),
                    format!(
                        "{q} is outside the joint limits [{}, {}]",
                        config.limits.lower[i], config.limits.upper[i]
                    ),
                ));
            }
        }
        if stack.levels.is_empty() {
            return Err(SpgError::config("stack", "has no levels"));
        }
        let mut names = std::collections::HashSet::new();
        let mut kinds = Vec::new();
        let mut prepared = Vec::new();
        for (k, mut level) in stack.levels.into_iter().enumerate() {
            if level.tasks.is_empty() {
                return Err(SpgError::config(
                    format!("stack level {k} ('{}')", level.name),
                    "has no tasks",
                ));
            }
            let offset = kinds.len();
            for task in &mut level.tasks {
                if !names.insert(task.name().to_string()) {
                    return Err(SpgError::task(
                        task.name(),
                        "the name is used twice in the stack",
                    ));
                }
                task.prepare(n)?;
                kinds.extend(std::iter::repeat_n(task.row_kind(), task.dim()));
            }
            prepared.push((level, offset, kinds.len() - offset));
        }
        let rows = Rows::new(kinds, n);
        let levels: Vec<LevelState> = prepared
            .into_iter()
            .map(|(level, offset, m)| LevelState {
                qp: LevelQp::new(&rows, offset..offset + m, &config.solver),
                name: level.name,
                tasks: level.tasks,
                offset,
                rows: m,
            })
            .collect();
        let joint_limits = (0..n)
            .map(|i| JointLimit {
                lower: config.limits.lower[i],
                upper: config.limits.upper[i],
                velocity: config.limits.velocity[i],
                acceleration: config.limits.acceleration[i],
            })
            .collect();
        let report = StepReport {
            t: 0.0,
            outcome: StepOutcome::Solved,
            levels: levels
                .iter()
                .map(|l| LevelReport {
                    name: l.name.clone(),
                    solution: vec![0.0; n],
                    ..LevelReport::default()
                })
                .collect(),
            tasks: levels
                .iter()
                .enumerate()
                .flat_map(|(k, l)| {
                    l.tasks.iter().map(move |t| TaskReport {
                        name: t.name().to_string(),
                        kind: t.kind(),
                        level: k,
                        sigma: vec![0.0; t.dim()],
                        lower: vec![0.0; t.dim()],
                        upper: vec![0.0; t.dim()],
                        slack: vec![0.0; t.dim()],
                        crossed: vec![false; t.dim()],
                    })
                })
                .collect(),
            joint_bounds: vec![JointBoundReport::default(); n],
            qdot_v: vec![0.0; n],
            q_v: q_v0.to_vec(),
            tau_s: vec![0.0; n],
            tank_energy: config.tank.initial.clone(),
            seconds: 0.0,
        };
        Ok(SetPointGenerator {
            tank: Tank::new(&config.tank.initial, &config.tank.max),
            virtual_data: RobotData::new(&model),
            physical_data: RobotData::new(&model),
            model,
            config,
            joint_limits,
            levels,
            rows,
            q_v: q_v0.to_vec(),
            qdot_v: vec![0.0; n],
            q_prev: None,
            periods_since_q_prev: 1,
            qdot: vec![0.0; n],
            bounds: vec![Interval::unbounded(); n],
            report,
        })
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &SpgConfig {
        &self.config
    }

    /// The current set-point `q_v` to command.
    pub fn q_v(&self) -> &[f64] {
        &self.q_v
    }

    /// The last applied `q̇_v`.
    pub fn qdot_v(&self) -> &[f64] {
        &self.qdot_v
    }

    /// Tank energy `E_r` per joint (J).
    pub fn tank_energy(&self) -> &[f64] {
        self.tank.energy()
    }

    /// The report of the last step.
    pub fn report(&self) -> &StepReport {
        &self.report
    }

    /// The QP of level `k` as its solvers saw it at the last step: own rows, held rows with
    /// the hold band of the first attempt, joint bounds. (Held rows of a level above that failed
    /// are meaningless; the level was skipped.)
    pub fn level_problem(&self, k: usize) -> LevelProblem<'_> {
        self.levels[k]
            .qp
            .problem(&self.rows, self.config.rho, &self.bounds)
    }

    /// The tasks of every level, highest priority first.
    pub fn tasks(&self) -> impl Iterator<Item = &Task> {
        self.levels.iter().flat_map(|l| l.tasks.iter())
    }

    fn check_input(&self, t: f64, q: &[f64], qdot: Option<&[f64]>) -> Result<(), String> {
        if !t.is_finite() {
            return Err(format!("time t = {t} is not finite"));
        }
        self.model
            .check_joint_vector("measured q", q)
            .map_err(|e| e.to_string())?;
        if let Some(v) = qdot {
            self.model
                .check_joint_vector("measured q̇", v)
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// One SPG step at time `t` with the measured `q` (and `q̇`, or `None` to estimate it from
    /// the previous `q`). Returns the report; the new set-point is [`SetPointGenerator::q_v`].
    ///
    /// Never fails: unusable input holds the set-point, a failing level falls back (see
    /// [`StepOutcome`]).
    pub fn step(&mut self, t: f64, q: &[f64], qdot: Option<&[f64]>) -> &StepReport {
        let clock = Instant::now();
        self.report.t = t;
        if let Err(reason) = self.check_input(t, q, qdot) {
            self.hold(reason);
            self.report.seconds = clock.elapsed().as_secs_f64();
            return &self.report;
        }
        let n = self.model.dof();
        let dt = self.config.dt;
        let q_prev = self.q_prev.get_or_insert_with(|| q.to_vec());
        // The interval since the last usable q: held steps in between lengthen it.
        let elapsed = f64::from(self.periods_since_q_prev) * dt;
        self.periods_since_q_prev = 1;
        for i in 0..n {
            self.qdot[i] = match qdot {
                Some(v) => v[i],
                None => (q[i] - q_prev[i]) / elapsed,
            };
        }
        forward_kinematics(&self.model, &mut self.virtual_data, &self.q_v)
            .expect("q_v is checked and finite");
        forward_kinematics(&self.model, &mut self.physical_data, q).expect("q is checked");

        // Task rows.
        let ctx = TaskContext {
            model: &self.model,
            virtual_data: &self.virtual_data,
            physical_data: &self.physical_data,
            q,
            qdot: &self.qdot,
            q_v: &self.q_v,
            stiffness: &self.config.stiffness,
        };
        let rows = &mut self.rows;
        for level in &mut self.levels {
            let mut offset = level.offset;
            for task in &mut level.tasks {
                let m = task.dim();
                task.evaluate(
                    t,
                    &ctx,
                    rows.a.rows_mut(offset, m),
                    &mut rows.lower[offset..offset + m],
                    &mut rows.upper[offset..offset + m],
                );
                offset += m;
            }
        }
        rows.slack.fill(0.0);

        // Bounds on q̇_v: tank first, then the joint limits.
        let cfg = &self.config;
        for i in 0..n {
            let deflection = self.q_v[i] - q[i];
            let credit = tank::min_dissipated(cfg.damping[i], q[i] - q_prev[i], elapsed)
                + cfg.tank.shuffle_power[i] * dt;
            let tank_interval = self
                .tank
                .credit(i, credit, cfg.stiffness[i], deflection, dt);
            let start = if cfg.tank.enabled {
                tank_interval
            } else {
                Interval::unbounded()
            };
            let start = start.narrow(
                -limits::UNBOUNDED,
                Default::default(),
                limits::UNBOUNDED,
                Default::default(),
            );
            self.bounds[i] = limits::shape(
                self.q_v[i],
                self.qdot_v[i],
                &self.joint_limits[i],
                dt,
                start,
            );
        }

        // The levels, highest first.
        let mut outcome = StepOutcome::Solved;
        self.qdot_v.fill(0.0);
        for (k, level) in self.levels.iter_mut().enumerate() {
            let report = &mut self.report.levels[k];
            if outcome != StepOutcome::Solved {
                report.skip();
                continue;
            }
            let result = level.qp.solve(rows, cfg.rho, &self.bounds, &self.qdot_v);
            report.record(&result);
            if !result.status.is_solved() {
                outcome = StepOutcome::Fallback { failed_level: k };
                report.slack_norm = f64::NAN;
                continue;
            }
            let slack = &rows.slack[level.offset..level.offset + level.rows];
            report.slack_norm = slack.iter().map(|s| s * s).sum::<f64>().sqrt();
            self.qdot_v.copy_from_slice(&level.qp.solution);
            report.solution.copy_from_slice(&level.qp.solution);
        }

        // Apply: clamp into the bounds (solver tolerance), debit the tank, integrate q_v.
        for (i, &q_i) in q.iter().enumerate() {
            self.report.tau_s[i] = cfg.stiffness[i] * (self.q_v[i] - q_i);
            let qdot_v = self.bounds[i].clamp(self.qdot_v[i]);
            self.qdot_v[i] = qdot_v;
            let delta = qdot_v * dt;
            self.tank
                .debit(i, cfg.stiffness[i], self.q_v[i] - q_i, delta);
            self.q_v[i] += delta;
        }
        q_prev.copy_from_slice(q);
        self.report.outcome = outcome;
        self.fill_report();
        self.report.seconds = clock.elapsed().as_secs_f64();
        &self.report
    }

    /// Holds the set-point. The tank is left alone and `q_prev` kept: the next usable step
    /// credits the damper's dissipation over the whole interval since `q_prev` was measured
    /// (`ΔE_D,min = D Δq²/(k ΔT)` over k periods; crediting `D Δq²/ΔT` would be k times too much).
    fn hold(&mut self, reason: String) {
        if self.q_prev.is_some() {
            self.periods_since_q_prev = self.periods_since_q_prev.saturating_add(1);
        }
        self.qdot_v.fill(0.0);
        self.report.outcome = StepOutcome::Held { reason };
        for level in &mut self.report.levels {
            level.skip();
        }
        self.fill_report();
    }

    fn fill_report(&mut self) {
        let r = &mut self.report;
        r.qdot_v.copy_from_slice(&self.qdot_v);
        r.q_v.copy_from_slice(&self.q_v);
        r.tank_energy.copy_from_slice(self.tank.energy());
        for (out, b) in r.joint_bounds.iter_mut().zip(&self.bounds) {
            *out = JointBoundReport {
                lower: b.lower,
                upper: b.upper,
                lower_source: b.lower_source,
                upper_source: b.upper_source,
            };
        }
        let mut k = 0;
        for level in &self.levels {
            let mut offset = level.offset;
            for task in &level.tasks {
                let m = task.dim();
                let out = &mut r.tasks[k];
                out.sigma.copy_from_slice(&task.sigma);
                out.lower.copy_from_slice(&task.lower);
                out.upper.copy_from_slice(&task.upper);
                out.crossed.copy_from_slice(&task.crossed);
                out.slack
                    .copy_from_slice(&self.rows.slack[offset..offset + m]);
                offset += m;
                k += 1;
            }
        }
    }
}
