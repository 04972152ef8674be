//! The set-point generator: the step pipeline over the tasks, the limit shaping, the tank and
//! the level QPs.

use std::time::Instant;

use spg_robot::{PinvDamping, RobotData, RobotModel, forward_kinematics};

use crate::bound::{self, StepBound};
use crate::config::SpgConfig;
use crate::environment::Environment;
use crate::error::SpgError;
use crate::limits::{self, Interval, JointLimit};
use crate::qp::{LevelProblem, LevelQp, Rows};
use crate::report::{JointBoundReport, StepOutcome, StepReport};
use crate::tank::{self, Tank};
use crate::task::wrench::Wrench;
use crate::task::{Stack, Task, TaskContext, TaskFunction, TaskValue};

mod build;

use build::{build_levels, check_start, empty_report};

/// One level at run time: its tasks, where their rows sit in the stacked rows, its QP.
struct LevelState {
    name: String,
    tasks: Vec<Task>,
    offset: usize,
    rows: usize,
    qp: LevelQp,
}

/// The measured state of one step: `q` and `q̇` (measured or estimated), and the interval
/// since the last usable `q`.
struct Measured {
    /// The last usable measured `q` (meaningful once `has_prev`; the buffer exists from the
    /// start so that the first step allocates nothing).
    q_prev: Vec<f64>,
    has_prev: bool,
    /// SPG periods since `q_prev` was measured (1 unless steps were held in between).
    periods: u32,
    qdot: Vec<f64>,
}

/// The static wrench at the tip, `h_s = J(q)⁺ᵀ τ_s`, for observers: the wrench task's own
/// function, evaluated with the step's context — with the friction compensation where the
/// configuration asks for it ([`crate::JointFriction::compensate_above`]; the wrench tasks
/// regulate the paper's estimate either way).
struct TipWrench {
    function: Wrench,
    value: TaskValue,
}

/// One stack at run time: its levels (tasks and QPs), their stacked rows, and the report of
/// its last step. Built with the generator for every stack; the active one steps.
struct StackState {
    levels: Vec<LevelState>,
    rows: Rows,
    report: StepReport,
}

/// The hierarchical set-point generator for one robot.
///
/// What is constant — the model, the configuration, the stacks as specified and the joint
/// limits — is apart from what a step changes. Every stack is built with the generator into
/// its own [`StackState`] (levels, rows, report); the active stack is an index into them, so a
/// stage runs on the stack it is handed and nothing is swapped
/// ([`SetPointGenerator::switch_stack`] moves the index, and the hot starts). The per-step data
/// — kinematics, set-point, measured state, bounds, tank — is owned here and reused step after
/// step (a step allocates nothing).
pub struct SetPointGenerator {
    // The model: constant after construction.
    model: RobotModel,
    config: SpgConfig,
    stacks: Vec<Stack>,
    joint_limits: Vec<JointLimit>,
    // The stacks at run time, one per stack, and the active one (index) with the time its
    // phase began: its bounds are functions of the time since then.
    runtime: Vec<StackState>,
    active: usize,
    origin: f64,
    // The per-step data.
    /// Where a switch puts the last measured `q` to evaluate the new stack's `"initial"` bounds.
    q_scratch: Vec<f64>,
    virtual_data: RobotData,
    physical_data: RobotData,
    q_v: Vec<f64>,
    qdot_v: Vec<f64>,
    measured: Measured,
    bounds: Vec<Interval>,
    tank: Tank,
    tip: TipWrench,
}

impl SetPointGenerator {
    /// Builds the SPG for `model` with the task `stack`, starting at the set-point `q_v0`, with
    /// no obstacles known.
    pub fn new(
        model: RobotModel,
        config: SpgConfig,
        stack: Stack,
        q_v0: &[f64],
    ) -> Result<SetPointGenerator, SpgError> {
        SetPointGenerator::with_environment(model, config, stack, &Environment::default(), q_v0)
    }

    /// As [`SetPointGenerator::new`], with the obstacles the stack's distance tasks refer to.
    pub fn with_environment(
        model: RobotModel,
        config: SpgConfig,
        stack: Stack,
        environment: &Environment,
        q_v0: &[f64],
    ) -> Result<SetPointGenerator, SpgError> {
        SetPointGenerator::with_stacks(model, config, vec![stack], environment, q_v0)
    }

    /// The SPG with several stacks — an application's phases — of which the first is active.
    /// Every stack is built and prepared here, so that [`SetPointGenerator::switch_stack`]
    /// allocates nothing. An error names the stack (`stacks[k]`) it comes from.
    pub fn with_stacks(
        model: RobotModel,
        config: SpgConfig,
        stacks: Vec<Stack>,
        environment: &Environment,
        q_v0: &[f64],
    ) -> Result<SetPointGenerator, SpgError> {
        let n = model.dof();
        config.validate(n)?;
        check_start(&model, &config, q_v0)?;
        if stacks.is_empty() {
            return Err(SpgError::config("stacks", "no stack given"));
        }
        let mut virtual_data = RobotData::new(&model);
        forward_kinematics(&model, &mut virtual_data, q_v0)?;
        let mut built = Vec::with_capacity(stacks.len());
        for (k, stack) in stacks.iter().enumerate() {
            let levels = build_levels(&model, &config, stack, environment, &virtual_data);
            built.push(levels.map_err(|e| if stacks.len() > 1 { e.in_stack(k) } else { e })?);
        }
        let runtime: Vec<StackState> = built
            .into_iter()
            .map(|(levels, rows)| StackState {
                report: empty_report(&model, &levels, &config, q_v0),
                levels,
                rows,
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
        let mut spg = SetPointGenerator {
            tank: Tank::new(&config.tank.initial, &config.tank.max),
            physical_data: virtual_data.clone(),
            virtual_data,
            tip: TipWrench {
                function: Wrench::new(
                    &model,
                    &model.frame(model.tip_frame()).name,
                    PinvDamping::default(),
                )?
                .compensated(),
                value: TaskValue::zeros(6, n),
            },
            model,
            config,
            stacks,
            runtime,
            active: 0,
            origin: 0.0,
            q_scratch: vec![0.0; n],
            joint_limits,
            q_v: q_v0.to_vec(),
            qdot_v: vec![0.0; n],
            measured: Measured {
                q_prev: vec![0.0; n],
                has_prev: false,
                periods: 1,
                qdot: vec![0.0; n],
            },
            bounds: vec![Interval::unbounded(); n],
        };
        spg.prepare();
        Ok(spg)
    }

    /// The stacks, as specified.
    pub fn stacks(&self) -> &[Stack] {
        &self.stacks
    }

    /// The active stack's index.
    pub fn active_stack(&self) -> usize {
        self.active
    }

    /// Makes stack `k` the active one from time `t` on (between steps; `k` may be the active
    /// stack, which restarts its phase). Bumpless by construction:
    /// - `q_v`, the last applied `q̇_v` (which the acceleration limit shapes the next step's
    ///   bounds from), the tank and the measured state carry over: the next step's `q̇_v` differs
    ///   from the last by at most `a_M ΔT` per joint;
    /// - the new stack's bounds are functions of the time since `t`, and its `"initial"` bounds
    ///   take its tasks' values now — the kinematics at the set-point `q_v` and at the last
    ///   measured `q` — so that a phase's reference starts where the robot is;
    /// - a level whose QP has the shape of the outgoing stack's level at the same place (the
    ///   same row kinds, and the same rows above it) takes over that level's solvers, and with
    ///   them its hot start.
    ///
    /// Allocates nothing. The report is the new stack's from the next step on.
    pub fn switch_stack(&mut self, k: usize, t: f64) -> Result<(), SpgError> {
        if k >= self.stacks.len() {
            return Err(SpgError::config(
                "stack",
                format!("no stack {k}: there are {}", self.stacks.len()),
            ));
        }
        if !t.is_finite() {
            return Err(SpgError::config("t", format!("time {t} is not finite")));
        }
        if k != self.active {
            let (outgoing, incoming) = pair_mut(&mut self.runtime, self.active, k);
            hand_over_solvers(outgoing, incoming);
            self.active = k;
        }
        self.origin = t;
        self.anchor_initial_bounds();
        Ok(())
    }

    /// The active stack's `"initial"` bounds at the set-point and the last measured `q` (or
    /// `q_v`, before any was measured).
    fn anchor_initial_bounds(&mut self) {
        if self.measured.has_prev {
            self.q_scratch.copy_from_slice(&self.measured.q_prev);
        } else {
            self.q_scratch.copy_from_slice(&self.q_v);
        }
        forward_kinematics(&self.model, &mut self.virtual_data, &self.q_v)
            .expect("q_v is checked and finite");
        forward_kinematics(&self.model, &mut self.physical_data, &self.q_scratch)
            .expect("a measured q is checked");
        let ctx = TaskContext {
            model: &self.model,
            virtual_data: &self.virtual_data,
            physical_data: &self.physical_data,
            q: &self.q_scratch,
            qdot: &self.measured.qdot,
            q_v: &self.q_v,
            stiffness: &self.config.stiffness,
            damping: &self.config.damping,
            friction: &self.config.friction,
        };
        let levels = &mut self.runtime[self.active].levels;
        for task in levels.iter_mut().flat_map(|l| l.tasks.iter_mut()) {
            task.anchor_initial(&ctx);
        }
    }

    /// Builds what the steps need beyond the buffers, so that the first step costs what later
    /// steps cost and allocates nothing: every level's Clarabel solver (its symbolic analysis and
    /// equilibration, see [`crate::qp`]), on the problem of the start — the robot at rest at
    /// `q_v0`, at t = 0. Leaves no trace in the steps: the tasks' values and the bounds are
    /// computed afresh by every step, the tank's energy is only read, and no `q` is taken as
    /// measured.
    /// Every stack's.
    fn prepare(&mut self) {
        let q = self.q_v.clone();
        for k in 0..self.stacks.len() {
            self.kinematics(&q);
            self.evaluate_tasks(k, 0.0, &q);
            self.measured.q_prev.copy_from_slice(&q);
            self.shape_bounds(&q, self.config.dt, self.config.dt);
            let st = &mut self.runtime[k];
            for level in &mut st.levels {
                level.qp.prepare(&st.rows, self.config.rho, &self.bounds);
            }
            // The report still describes no step.
            st.report.tip_wrench = [0.0; 6];
            st.report.tip_wrench_band = [0.0; 6];
        }
    }

    /// Measures the worst-case step on this machine ([`crate::bound`]): per level, the active
    /// set's iteration cap and its most expensive iteration for the level's sizes, and the
    /// stages outside the QPs — of the costliest of the stacks ([`StepBound::stack`]). Takes a
    /// few tens of milliseconds per level; builds its own solvers, so the levels' hot starts
    /// are untouched. Like the generator's construction, it evaluates the stages at the
    /// set-point `q_v` at rest, which the kinematics and the report then describe until the next
    /// step: call it before the first step.
    pub fn step_bound(&mut self) -> StepBound {
        self.stack_bounds()
            .into_iter()
            .reduce(|worst, b| {
                if b.seconds() > worst.seconds() {
                    b
                } else {
                    worst
                }
            })
            .expect("one stack at least")
    }

    /// [`SetPointGenerator::step_bound`] of every stack, in the stacks' order.
    pub fn stack_bounds(&mut self) -> Vec<StepBound> {
        (0..self.stacks.len())
            .map(|k| self.stack_step_bound(k))
            .collect()
    }

    /// [`SetPointGenerator::step_bound`] of stack `k`.
    fn stack_step_bound(&mut self, k: usize) -> StepBound {
        let q = self.q_v.clone();
        let report = &self.runtime[k].report;
        let (tip_wrench, band) = (report.tip_wrench, report.tip_wrench_band);
        let mut outside_qp = f64::INFINITY;
        for _ in 0..20 {
            let clock = Instant::now();
            self.kinematics(&q);
            self.evaluate_tasks(k, 0.0, &q);
            self.shape_bounds(&q, self.config.dt, self.config.dt);
            self.fill_report(k);
            outside_qp = outside_qp.min(clock.elapsed().as_secs_f64());
        }
        let st = &mut self.runtime[k];
        st.report.tip_wrench = tip_wrench;
        st.report.tip_wrench_band = band;
        let n = self.model.dof();
        let levels = st
            .levels
            .iter()
            .map(|l| {
                bound::measure_level(
                    &l.name,
                    &st.rows.kinds,
                    l.offset..l.offset + l.rows,
                    n,
                    self.config.rho,
                    &self.config.solver,
                )
            })
            .collect();
        StepBound {
            outside_qp_seconds: outside_qp,
            levels,
            stack: k,
            iteration_budget: self.config.solver.step_iteration_budget(st.levels.len()),
        }
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &SpgConfig {
        &self.config
    }

    /// The active stack as specified.
    pub fn stack(&self) -> &Stack {
        &self.stacks[self.active]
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
        &self.runtime[self.active].report
    }

    /// The kinematics of the last step at the set-point it started from (`report().q_v_start`).
    pub fn virtual_data(&self) -> &RobotData {
        &self.virtual_data
    }

    /// The kinematics of the last step at the measured `q`.
    pub fn physical_data(&self) -> &RobotData {
        &self.physical_data
    }

    /// The QP of level `k` as its solvers saw it at the last step: own rows, held rows with
    /// the hold band of the first attempt, joint bounds. (Held rows of a level above that failed
    /// are meaningless; the level was skipped.)
    pub fn level_problem(&self, k: usize) -> LevelProblem<'_> {
        let st = &self.runtime[self.active];
        st.levels[k]
            .qp
            .problem(&st.rows, self.config.rho, &self.bounds)
    }

    /// The tasks of every level, highest priority first.
    pub fn tasks(&self) -> impl Iterator<Item = &Task> {
        self.runtime[self.active]
            .levels
            .iter()
            .flat_map(|l| l.tasks.iter())
    }

    /// One SPG step at time `t` with the measured `q` (and `q̇`, or `None` to estimate it from
    /// the previous `q`). Returns the report; the new set-point is [`SetPointGenerator::q_v`].
    /// The stages are those of the crate documentation.
    ///
    /// Never fails: unusable input holds the set-point, a failing level falls back (see
    /// [`StepOutcome`]).
    pub fn step(&mut self, t: f64, q: &[f64], qdot: Option<&[f64]>) -> &StepReport {
        self.step_after(t, 1, q, qdot)
    }

    /// [`SetPointGenerator::step`] `periods` SPG periods after the last step (1: on time): for a
    /// robot on its own clock whose joint state came late, the set-point held meanwhile. The
    /// step then runs over the time that passed, `periods · ΔT`: its bounds are shaped for it
    /// (joint limits, acceleration, the tank's interval) and `q_v` is integrated over it, so
    /// that the set-point keeps the robot's time instead of falling behind by the periods
    /// missed; the tank debits what the longer step takes. `periods` of 0 counts as 1.
    pub fn step_after(
        &mut self,
        t: f64,
        periods: u32,
        q: &[f64],
        qdot: Option<&[f64]>,
    ) -> &StepReport {
        let clock = Instant::now();
        let (k, periods) = (self.active, periods.max(1));
        let report = &mut self.runtime[k].report;
        report.t = t;
        report.q_v_start.copy_from_slice(&self.q_v);
        if let Err(reason) = self.check_input(t, q, qdot) {
            self.hold(k, reason, periods);
        } else {
            let dt = f64::from(periods) * self.config.dt;
            let elapsed = self.measure(q, qdot, periods);
            self.kinematics(q);
            self.evaluate_tasks(k, t - self.origin, q);
            self.shape_bounds(q, elapsed, dt);
            let outcome = self.solve_levels(k);
            self.apply(k, q, outcome, dt);
        }
        let report = &mut self.runtime[k].report;
        report.seconds = clock.elapsed().as_secs_f64();
        report
    }

    /// Stage 1a: refuses a non-finite time, or `q`, `q̇` of the wrong length or not finite.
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

    /// Stage 1b: `q̇` (measured, or estimated over the interval since the last usable `q`,
    /// `periods` more SPG periods on). Returns that interval (s).
    fn measure(&mut self, q: &[f64], qdot: Option<&[f64]>, periods: u32) -> f64 {
        let m = &mut self.measured;
        if !m.has_prev {
            m.q_prev.copy_from_slice(q);
            m.has_prev = true;
        }
        let q_prev = &m.q_prev;
        let elapsed = f64::from(m.periods.saturating_add(periods - 1)) * self.config.dt;
        for i in 0..q.len() {
            m.qdot[i] = match qdot {
                Some(v) => v[i],
                None => (q[i] - q_prev[i]) / elapsed,
            };
        }
        elapsed
    }

    /// Stage 1c: forward kinematics at `q_v` (virtual) and `q` (physical).
    fn kinematics(&mut self, q: &[f64]) {
        forward_kinematics(&self.model, &mut self.virtual_data, &self.q_v)
            .expect("q_v is checked and finite");
        forward_kinematics(&self.model, &mut self.physical_data, q).expect("q is checked");
    }

    /// Stage 2: every task's rows `A` and bounds `[β_m, β_M]`, of stack `k`.
    fn evaluate_tasks(&mut self, k: usize, t: f64, q: &[f64]) {
        let ctx = TaskContext {
            model: &self.model,
            virtual_data: &self.virtual_data,
            physical_data: &self.physical_data,
            q,
            qdot: &self.measured.qdot,
            q_v: &self.q_v,
            stiffness: &self.config.stiffness,
            damping: &self.config.damping,
            friction: &self.config.friction,
        };
        let StackState {
            levels,
            rows,
            report,
        } = &mut self.runtime[k];
        for level in levels {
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
        // The tip wrench observers read, at the same state as the tasks.
        self.tip.function.evaluate(&ctx, &mut self.tip.value);
        report
            .tip_wrench
            .copy_from_slice(self.tip.value.sigma.as_slice());
        self.tip.function.friction_band(
            &self.config.friction,
            ctx.qdot,
            &mut report.tip_wrench_band,
        );
    }

    /// Stage 3: the bounds on `q̇_v` per joint over a step of `dt` — the tank's interval
    /// (credited with the damper's least dissipation over `elapsed` and the shuffle), then the
    /// joint limits.
    fn shape_bounds(&mut self, q: &[f64], elapsed: f64, dt: f64) {
        let cfg = &self.config;
        let q_prev = &self.measured.q_prev;
        for i in 0..q.len() {
            let credit = tank::min_dissipated(cfg.damping[i], q[i] - q_prev[i], elapsed)
                + cfg.tank.shuffle_power[i] * dt;
            let tank_interval =
                self.tank
                    .credit(i, credit, cfg.stiffness[i], self.q_v[i] - q[i], dt);
            let start = if cfg.tank.enabled {
                // The tank's far side can be huge: the solvers get finite numbers.
                tank_interval.within_solver_range()
            } else {
                Interval::unbounded()
            };
            self.bounds[i] = limits::shape(
                self.q_v[i],
                self.qdot_v[i],
                &self.joint_limits[i],
                dt,
                start,
            );
        }
    }

    /// Stage 4: the levels, highest first, each holding the ones above; the first that fails
    /// ends the cascade (the step uses the level above's `q̇_v`).
    /// The active set's working-set solves of all levels together share the step's budget
    /// ([`crate::SolverConfig::step_iterations_per_level`] per level): each level may spend what
    /// the levels above it left.
    fn solve_levels(&mut self, stack: usize) -> StepOutcome {
        let mut outcome = StepOutcome::Solved;
        self.qdot_v.fill(0.0);
        let StackState {
            levels,
            rows,
            report: step_report,
        } = &mut self.runtime[stack];
        let mut budget = self.config.solver.step_iteration_budget(levels.len());
        for (k, level) in levels.iter_mut().enumerate() {
            let report = &mut step_report.levels[k];
            if outcome != StepOutcome::Solved {
                report.skip();
                continue;
            }
            let result = level
                .qp
                .solve(rows, self.config.rho, &self.bounds, &self.qdot_v, budget);
            budget = budget.saturating_sub(result.active_set_iterations);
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
        outcome
    }

    /// Stage 5: clamps `q̇_v` into its bounds (solver tolerance), debits the tank, integrates
    /// `q_v` over `dt`, and fills the report.
    fn apply(&mut self, k: usize, q: &[f64], outcome: StepOutcome, dt: f64) {
        let cfg = &self.config;
        let report = &mut self.runtime[k].report;
        for (i, &q_i) in q.iter().enumerate() {
            report.tau_s[i] = cfg.stiffness[i] * (self.q_v[i] - q_i);
            let qdot_v = self.bounds[i].clamp(self.qdot_v[i]);
            self.qdot_v[i] = qdot_v;
            let delta = qdot_v * dt;
            self.tank
                .debit(i, cfg.stiffness[i], self.q_v[i] - q_i, delta);
            self.q_v[i] += delta;
        }
        let m = &mut self.measured;
        m.q_prev.copy_from_slice(q);
        m.periods = 1;
        report.outcome = outcome;
        self.fill_report(k);
    }

    /// Holds the set-point. The tank is left alone and `q_prev` kept: the next usable step
    /// credits the damper's dissipation over the whole interval since `q_prev` was measured
    /// (`ΔE_D,min = D Δq²/(k ΔT)` over k periods; crediting `D Δq²/ΔT` would be k times too much).
    fn hold(&mut self, k: usize, reason: String, periods: u32) {
        if self.measured.has_prev {
            self.measured.periods = self.measured.periods.saturating_add(periods);
        }
        self.qdot_v.fill(0.0);
        let report = &mut self.runtime[k].report;
        report.outcome = StepOutcome::Held { reason };
        for level in &mut report.levels {
            level.skip();
        }
        self.fill_report(k);
    }

    /// The report of stack `k`'s step: what the stages computed.
    fn fill_report(&mut self, k: usize) {
        let StackState {
            levels,
            rows,
            report: r,
        } = &mut self.runtime[k];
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
        for level in levels.iter() {
            let mut offset = level.offset;
            for task in &level.tasks {
                let m = task.dim();
                let out = &mut r.tasks[k];
                out.sigma.copy_from_slice(&task.sigma);
                out.lower.copy_from_slice(&task.lower);
                out.upper.copy_from_slice(&task.upper);
                out.crossed.copy_from_slice(&task.crossed);
                out.slack.copy_from_slice(&rows.slack[offset..offset + m]);
                offset += m;
                k += 1;
            }
        }
    }
}

/// After a switch from the `outgoing` stack to the `incoming` one: each incoming level whose QP
/// has the shape and row kinds of the outgoing level at its place, with the same rows above,
/// takes that level's solvers (their hot starts); the outgoing level keeps the
/// incoming one's, for its next turn. Moves, no allocation.
fn hand_over_solvers(outgoing: &mut StackState, incoming: &mut StackState) {
    for (old, new) in outgoing.levels.iter_mut().zip(incoming.levels.iter_mut()) {
        let end = new.offset + new.rows;
        if old.qp.shape() != new.qp.shape()
            || old.offset != new.offset
            || outgoing.rows.kinds[..end] != incoming.rows.kinds[..end]
        {
            // The levels below hold different rows: their working sets mean something else.
            break;
        }
        std::mem::swap(&mut old.qp, &mut new.qp);
    }
}

/// Elements `a` and `b` (different) of `v`, both mutable.
fn pair_mut<T>(v: &mut [T], a: usize, b: usize) -> (&mut T, &mut T) {
    assert_ne!(a, b, "two different elements");
    if a < b {
        let (left, right) = v.split_at_mut(b);
        (&mut left[a], &mut right[0])
    } else {
        let (left, right) = v.split_at_mut(a);
        (&mut right[0], &mut left[b])
    }
}
