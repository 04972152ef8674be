//! The summary's sections, each computed by its own observer from what the SPG computed and
//! what the robot reported, and each filling its own fields of [`Summary`].

use std::collections::{BTreeMap, VecDeque};

use nalgebra::Vector3;
use spg_core::{LevelStatus, SolverKind};

use super::{
    BAND_SETTLE, CONTACT_FORCE, CONTACT_WINDOW, PhaseSummary, PhaseTaskError, Summary,
    TANK_LOW_FRACTION, TaskSummary, Timing, on_tank_bound, violation,
};
use crate::runner::Sample;

/// Per task: its bound errors (sums of squares until [`Tasks::fill`]) and crossed steps.
#[derive(Default)]
pub(super) struct Tasks {
    pub(super) tasks: Vec<TaskSummary>,
    samples: usize,
}

impl Tasks {
    pub(super) fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        if self.tasks.is_empty() {
            self.tasks = r
                .tasks
                .iter()
                .map(|t| TaskSummary {
                    name: t.name.clone(),
                    kind: t.kind.name().to_string(),
                    level: t.level,
                    rms_error: vec![0.0; t.sigma.len()],
                    max_error: vec![0.0; t.sigma.len()],
                    crossed_steps: 0,
                })
                .collect();
        }
        self.samples += 1;
        for (acc, t) in self.tasks.iter_mut().zip(&r.tasks) {
            for i in 0..t.sigma.len() {
                let e = violation(t.sigma[i], t.lower[i], t.upper[i]);
                acc.rms_error[i] += e * e;
                acc.max_error[i] = acc.max_error[i].max(e);
            }
            acc.crossed_steps += usize::from(t.crossed_rows() > 0);
        }
    }

    pub(super) fn fill(&self, out: &mut Summary) {
        let n = self.samples.max(1) as f64;
        out.tasks = self
            .tasks
            .iter()
            .map(|t| TaskSummary {
                rms_error: t.rms_error.iter().map(|sq| (sq / n).sqrt()).collect(),
                ..t.clone()
            })
            .collect();
    }
}

/// The largest spring torques, estimate, its band and the measured contact wrench.
#[derive(Default)]
pub(super) struct Wrenches {
    tau: Vec<f64>,
    h_s: [f64; 6],
    h_s_band: [f64; 6],
    contact: [f64; 6],
    contact_measured: bool,
}

impl Wrenches {
    pub(super) fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        if self.tau.is_empty() {
            self.tau = vec![0.0; r.tau_s.len()];
        }
        self.contact_measured |= s.contact_measured;
        for (m, v) in self.tau.iter_mut().zip(&r.tau_s) {
            *m = m.max(v.abs());
        }
        for i in 0..6 {
            self.h_s[i] = self.h_s[i].max(s.h_s[i].abs());
            self.contact[i] = self.contact[i].max(s.contact[i].abs());
        }
        for (m, b) in self.h_s_band.iter_mut().zip(&r.tip_wrench_band) {
            *m = m.max(*b);
        }
    }

    pub(super) fn fill(&self, out: &mut Summary) {
        out.max_abs_tau_s = self.tau.clone();
        out.max_abs_h_s = self.h_s.to_vec();
        out.max_h_s_band = self.h_s_band.to_vec();
        out.max_abs_contact = self.contact.to_vec();
        out.contact_measured = self.contact_measured;
    }
}

/// The contact: time in it, the estimate against it and its band, the peak impulse, and the
/// engine's steps without contact inside periods in contact (where the robot steps one).
pub(super) struct Contact {
    dt: f64,
    /// Steps in contact, and the sum of squared estimate errors over them.
    steps: usize,
    estimate_error: f64,
    beyond_band: [f64; 3],
    /// When the current contact began, and the running phase.
    contact_since: Option<f64>,
    phase_since: f64,
    /// The engine's step counts at the last sample and whether the tool was then in contact.
    engine_last: Option<(u64, u64, bool)>,
    held: Option<u64>,
    lost: u64,
    /// `(t, tool impulse)` of the last [`CONTACT_WINDOW`], the largest change over it.
    impulses: VecDeque<(f64, Vector3<f64>)>,
    peak_impulse: f64,
    peak_time: f64,
    /// The tool's contact impulse since the start (N·s).
    impulse: Vector3<f64>,
}

impl Contact {
    pub(super) fn new(dt: f64) -> Contact {
        Contact {
            dt,
            steps: 0,
            estimate_error: 0.0,
            beyond_band: [f64::NEG_INFINITY; 3],
            contact_since: None,
            phase_since: f64::NEG_INFINITY,
            engine_last: None,
            held: None,
            lost: 0,
            impulses: VecDeque::new(),
            peak_impulse: 0.0,
            peak_time: 0.0,
            impulse: Vector3::zeros(),
        }
    }

    pub(super) fn observe(&mut self, s: &Sample<'_>) {
        self.observe_impulse(s);
        let force = s.contact.fixed_rows::<3>(0);
        let in_contact = force.norm() > CONTACT_FORCE;
        let band = &s.report.tip_wrench_band;
        if in_contact {
            self.steps += 1;
            self.estimate_error += (s.h_s.fixed_rows::<3>(0) - force).norm_squared();
            let since = *self.contact_since.get_or_insert(s.t);
            if s.t - since >= BAND_SETTLE && s.t - self.phase_since >= BAND_SETTLE {
                for (i, beyond) in self.beyond_band.iter_mut().enumerate() {
                    *beyond = beyond.max((s.h_s[i] - force[i]).abs() - band[i]);
                }
            }
        } else {
            self.contact_since = None;
        }
        if s.transition.is_some() {
            self.phase_since = s.t;
        }
        if let Some(now) = s.state.contact.and_then(|c| c.engine_steps) {
            let held = self.held.get_or_insert(0);
            if let Some((steps, touching, was_in_contact)) = self.engine_last
                && was_in_contact
                && in_contact
            {
                let period = now.steps - steps;
                *held += period;
                self.lost += period - (now.touching - touching);
            }
            self.engine_last = Some((now.steps, now.touching, in_contact));
        }
    }

    /// The tool's accumulated contact impulse (the sum of the period means times the period:
    /// each mean is the period's impulse over its length) and its largest change over a window.
    fn observe_impulse(&mut self, s: &Sample<'_>) {
        self.impulse += s.contact.fixed_rows::<3>(0) * self.dt;
        let impulse = self.impulse;
        while self
            .impulses
            .front()
            .is_some_and(|(t0, _)| s.t - t0 > CONTACT_WINDOW + 1e-9)
        {
            self.impulses.pop_front();
        }
        if let Some((t0, i0)) = self.impulses.front()
            && s.t - t0 > CONTACT_WINDOW - 1e-9
        {
            let window = (impulse - i0).norm();
            if window > self.peak_impulse {
                self.peak_impulse = window;
                self.peak_time = s.t;
            }
        }
        self.impulses.push_back((s.t, impulse));
    }

    pub(super) fn fill(&self, out: &mut Summary) {
        out.contact_seconds = self.steps as f64 * self.dt;
        out.estimate_error_rms = (self.estimate_error / self.steps.max(1) as f64).sqrt();
        out.estimate_beyond_band_max = self
            .beyond_band
            .iter()
            .map(|b| if b.is_finite() { *b } else { 0.0 })
            .collect();
        out.contact_held_steps = self.held;
        out.contact_lost_steps = self.held.map(|_| self.lost);
        out.peak_contact_force = self.peak_impulse / CONTACT_WINDOW;
        out.peak_contact_impulse = self.peak_impulse;
        out.peak_contact_time = self.peak_time;
    }
}

/// The tanks: their lowest energy, steps on a tank's bound and time below
/// [`TANK_LOW_FRACTION`] of the start.
pub(super) struct Tanks {
    dt: f64,
    low: Vec<f64>,
    limited: Vec<usize>,
    low_steps: Vec<usize>,
    min: Vec<f64>,
}

impl Tanks {
    pub(super) fn new(dt: f64, initial: &[f64]) -> Tanks {
        let n = initial.len();
        Tanks {
            dt,
            low: initial.iter().map(|e| TANK_LOW_FRACTION * e).collect(),
            limited: vec![0; n],
            low_steps: vec![0; n],
            min: Vec::new(),
        }
    }

    pub(super) fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        if self.min.is_empty() {
            self.min = vec![f64::INFINITY; r.tank_energy.len()];
        }
        for (i, (v, b)) in r.qdot_v.iter().zip(&r.joint_bounds).enumerate() {
            self.limited[i] += usize::from(on_tank_bound(*v, b));
            self.low_steps[i] += usize::from(r.tank_energy[i] < self.low[i]);
        }
        for (m, e) in self.min.iter_mut().zip(&r.tank_energy) {
            *m = m.min(*e);
        }
    }

    pub(super) fn fill(&self, out: &mut Summary) {
        out.min_tank_energy = self.min.clone();
        out.tank_limited_steps = self.limited.clone();
        out.tank_low_seconds = self.low_steps.iter().map(|&k| k as f64 * self.dt).collect();
    }
}

/// The step's and the QPs' wall times, and what the active set did.
#[derive(Default)]
pub(super) struct Solving {
    /// QP and whole-step wall times of the steps after the first.
    qp: Timing,
    step: Timing,
    first_step: f64,
    fallback_reasons: BTreeMap<String, usize>,
    active_set_solves: usize,
    hot_starts: usize,
    max_iterations: u32,
}

impl Solving {
    pub(super) fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        if s.step == 0 {
            self.first_step = r.seconds;
        } else {
            self.qp.record(r.qp_seconds());
            self.step.record(r.seconds);
        }
        for l in &r.levels {
            if let Some(why) = l.active_set_failure {
                *self.fallback_reasons.entry(format!("{why:?}")).or_default() += 1;
            }
            if l.solver == SolverKind::ActiveSet && l.status != LevelStatus::Skipped {
                self.active_set_solves += 1;
                self.hot_starts += usize::from(l.hot_started);
                self.max_iterations = self.max_iterations.max(l.iterations);
            }
        }
    }

    pub(super) fn fill(&self, out: &mut Summary) {
        (out.qp_p50, out.qp_p99, out.qp_max) = self.qp.tail();
        (out.step_p50, out.step_p99, out.step_max) = self.step.tail();
        out.first_step = self.first_step;
        out.clarabel_fallbacks = self.fallback_reasons.values().sum();
        out.clarabel_fallback_reasons = self.fallback_reasons.clone();
        out.hot_start_fraction = self.hot_starts as f64 / self.active_set_solves.max(1) as f64;
        out.active_set_max_iterations = self.max_iterations;
    }
}

/// The running phase's numbers: which, since when, its steps, and per task row the sum of
/// squared and the largest bound errors.
struct OpenPhase {
    phase: usize,
    start: f64,
    steps: usize,
    rows: Vec<Vec<(f64, f64)>>,
}

/// The application's phases: per phase its time, outcome and task errors, and the outcome that
/// ended it.
pub(super) struct Application {
    dt: f64,
    names: Vec<String>,
    phases: Vec<PhaseSummary>,
    open: Option<OpenPhase>,
    /// Which tasks took part in the last step.
    active: Vec<bool>,
    outcome: Option<String>,
}

impl Application {
    /// The section of a run whose phases are `names` (none: a scene without phases).
    pub(super) fn new(dt: f64, names: Vec<String>) -> Application {
        Application {
            dt,
            names,
            phases: Vec::new(),
            open: None,
            active: Vec::new(),
            outcome: None,
        }
    }

    /// Per-phase errors of the step, and the phase's end at a transition; `tasks` names the
    /// stack's tasks.
    pub(super) fn observe(&mut self, s: &Sample<'_>, tasks: &[TaskSummary]) {
        if self.names.is_empty() {
            return;
        }
        let r = s.report;
        let open = self.open.get_or_insert_with(|| OpenPhase {
            phase: s.phase,
            start: s.t,
            steps: 0,
            rows: r
                .tasks
                .iter()
                .map(|t| vec![(0.0, 0.0); t.sigma.len()])
                .collect(),
        });
        open.steps += 1;
        self.active.clear();
        self.active.extend(r.tasks.iter().map(|t| t.active));
        for (acc, t) in open.rows.iter_mut().zip(&r.tasks) {
            for (i, a) in acc.iter_mut().enumerate() {
                let e = violation(t.sigma[i], t.lower[i], t.upper[i]);
                a.0 += e * e;
                a.1 = a.1.max(e);
            }
        }
        if let Some(sw) = &s.transition {
            let outcome = sw.outcome().to_string();
            let ended_by = sw.describe();
            if let Some(open) = self.open.take() {
                let phase = self.phase_summary(
                    &open,
                    tasks,
                    s.t + self.dt,
                    Some(outcome.clone()),
                    Some(ended_by),
                );
                self.phases.push(phase);
            }
            if sw.transition.to.is_none() {
                self.outcome = Some(outcome);
            }
        }
    }

    /// The summary of a phase from its running numbers, the tasks that took part in its last
    /// step (an inactive task's bounds read ±∞).
    fn phase_summary(
        &self,
        open: &OpenPhase,
        tasks: &[TaskSummary],
        end: f64,
        outcome: Option<String>,
        ended_by: Option<String>,
    ) -> PhaseSummary {
        let n = open.steps.max(1) as f64;
        let tasks = open
            .rows
            .iter()
            .zip(tasks)
            .zip(&self.active)
            .filter(|(_, active)| **active)
            .map(|((acc, t), _)| PhaseTaskError {
                name: t.name.clone(),
                rms_error: acc.iter().map(|a| (a.0 / n).sqrt()).collect(),
                max_error: acc.iter().map(|a| a.1).collect(),
            })
            .collect();
        PhaseSummary {
            name: self.names.get(open.phase).cloned().unwrap_or_default(),
            start: open.start,
            end,
            outcome,
            ended_by,
            tasks,
        }
    }

    /// The phases, the running one ending at `end`.
    pub(super) fn fill(&self, out: &mut Summary, tasks: &[TaskSummary], end: f64) {
        out.application_outcome = self.outcome.clone();
        out.phases = self
            .phases
            .iter()
            .cloned()
            .chain(
                self.open
                    .as_ref()
                    .map(|open| self.phase_summary(open, tasks, end, None, None)),
            )
            .collect();
    }
}
