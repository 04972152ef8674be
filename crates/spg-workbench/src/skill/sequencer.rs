//! The monitors at run time: after every SPG step, the guards and then the active phase's
//! exits are tried on what the step reported; the first that fires ends the phase. Nothing
//! here allocates after [`Sequencer::new`] (it runs in a robot's 1 kHz callback).

use nalgebra::Vector3;
use spg_core::StepReport;

use super::{Application, Condition, Leaf, Signal};

/// What ended a phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Firing {
    /// Exit `j` of the phase.
    Exit(usize),
    /// Guard `g`.
    Guard(usize),
}

/// A phase's end, as the step that saw it reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The phase that ended.
    pub from: usize,
    /// The phase that follows; `None`: the application ends.
    pub to: Option<usize>,
    /// What fired.
    pub by: Firing,
    /// The time of the step that saw it (s); the next phase begins at the next step.
    pub t: f64,
}

/// A phase's end as observers see it: the transition, the application and the values its
/// monitors read.
#[derive(Clone, Copy)]
pub struct Switch<'a> {
    /// The transition.
    pub transition: Transition,
    /// The application.
    pub app: &'a Application,
    /// Every leaf's last value ([`Sequencer::values`]).
    pub values: &'a [f64],
}

impl Switch<'_> {
    /// The log line: the phase, what fired and the values it read.
    pub fn describe(&self) -> String {
        describe(self.app, &self.transition, self.values)
    }

    /// The outcome.
    pub fn outcome(&self) -> &str {
        outcome(self.app, &self.transition)
    }
}

/// The application's state between steps.
pub struct Sequencer<'a> {
    app: &'a Application,
    phase: usize,
    /// When the active phase began (its first step's time).
    start: f64,
    /// Per leaf: since when its test has held (`None`: it does not).
    since: Vec<Option<f64>>,
    /// Per leaf: the value it read at the last step it was tried.
    values: Vec<f64>,
    travelled: f64,
    last_tip: Option<Vector3<f64>>,
    ended: bool,
}

impl<'a> Sequencer<'a> {
    /// At the start of the first phase, at time `t0`.
    pub fn new(app: &'a Application, t0: f64) -> Sequencer<'a> {
        Sequencer {
            app,
            phase: 0,
            start: t0,
            since: vec![None; app.leaves.len()],
            values: vec![f64::NAN; app.leaves.len()],
            travelled: 0.0,
            last_tip: None,
            ended: false,
        }
    }

    /// At the start of phase `phase`, at time `t0` (a program that resumes an application, a
    /// bench that watches one phase).
    pub fn starting_in(app: &'a Application, phase: usize, t0: f64) -> Sequencer<'a> {
        let mut s = Sequencer::new(app, t0);
        s.phase = phase.min(app.phases.len() - 1);
        s
    }

    /// The active phase.
    pub fn phase(&self) -> usize {
        self.phase
    }

    /// Whether an outcome has ended the application.
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// Every leaf's value when it was last tried (NaN before).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The application.
    pub fn application(&self) -> &'a Application {
        self.app
    }

    /// Tries the guards (except one whose fallback is the active phase) and then the active
    /// phase's armed exits on the step at time `t` (its report and the tool tip's position);
    /// returns the phase's end if one fired. The next phase begins at `next_t`, the next step's
    /// time: the caller switches the generator's stack to it for that step.
    pub fn observe(
        &mut self,
        t: f64,
        next_t: f64,
        report: &StepReport,
        tip: &Vector3<f64>,
    ) -> Option<Transition> {
        if self.ended {
            return None;
        }
        if let Some(last) = self.last_tip {
            self.travelled += (tip - last).norm();
        }
        self.last_tip = Some(*tip);
        let app = self.app;
        let mut fired = None;
        for (g, guard) in app.guards.iter().enumerate() {
            if guard.then == Some(self.phase) {
                continue;
            }
            self.update(&guard.leaves, t, report);
            if fired.is_none() && self.holds(&guard.condition, t) {
                fired = Some((Firing::Guard(g), guard.then));
            }
        }
        let in_phase = t - self.start;
        for (j, exit) in app.phases[self.phase].exits.iter().enumerate() {
            if fired.is_some() {
                break;
            }
            if in_phase + 1e-12 < exit.after {
                continue;
            }
            self.update(&exit.leaves, t, report);
            if self.holds(&exit.condition, t) {
                fired = Some((Firing::Exit(j), exit.next));
            }
        }
        let (by, to) = fired?;
        let transition = Transition {
            from: self.phase,
            to,
            by,
            t,
        };
        match to {
            Some(next) => self.begin(next, next_t),
            None => self.ended = true,
        }
        Some(transition)
    }

    /// Phase `p` begins at `t`: every test starts afresh.
    fn begin(&mut self, p: usize, t: f64) {
        self.phase = p;
        self.start = t;
        self.since.fill(None);
        self.travelled = 0.0;
    }

    /// Reads the leaves' signals and updates since when their tests hold.
    fn update(&mut self, leaves: &[usize], t: f64, report: &StepReport) {
        for &l in leaves {
            let leaf = &self.app.leaves[l];
            let tip = self.last_tip.unwrap_or_else(|| Vector3::repeat(f64::NAN));
            let v = leaf_value(leaf, t - self.start, self.travelled, &tip, report);
            self.values[l] = v;
            self.since[l] = if leaf.holds(v) {
                self.since[l].or(Some(t))
            } else {
                None
            };
        }
    }

    fn holds(&self, c: &Condition, t: f64) -> bool {
        match c {
            Condition::Leaf(l) => {
                self.since[*l].is_some_and(|s| t - s + 1e-12 >= self.app.leaves[*l].hold)
            }
            Condition::All(cs) => cs.iter().all(|c| self.holds(c, t)),
            Condition::Any(cs) => cs.iter().any(|c| self.holds(c, t)),
        }
    }
}

/// What `signal` reads in a step's report, `time_in_phase` into the phase, the tool tip at
/// `tip` (base axes; the report does not hold it) and `travelled` metres along.
pub fn signal_value(
    signal: Signal,
    time_in_phase: f64,
    travelled: f64,
    tip: &Vector3<f64>,
    r: &StepReport,
) -> f64 {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    match signal {
        Signal::Sigma { task, row } => r.tasks[task].sigma[row],
        Signal::Error { task } => {
            let task = &r.tasks[task];
            task.sigma
                .iter()
                .zip(task.lower.iter().zip(&task.upper))
                .map(|(s, (lo, hi))| (lo - s).max(s - hi).max(0.0))
                .fold(0.0, f64::max)
        }
        Signal::Wrench(i) => r.tip_wrench[i],
        Signal::Force => norm(&r.tip_wrench[..3]),
        Signal::Torque(j) => r.tau_s[j],
        Signal::TorqueNorm => norm(&r.tau_s),
        Signal::Speed => r.qdot_v.iter().fold(0.0, |a, v| a.max(v.abs())),
        Signal::Travelled => travelled,
        Signal::Tip(axis) => tip[axis],
        Signal::Time => time_in_phase,
    }
}

/// What a leaf's test compares in a step's report: its signal's value
/// ([`signal_value`]), or with `surely` the far edge of its friction band
/// ([`Leaf::tested_value`]).
pub fn leaf_value(
    leaf: &Leaf,
    time_in_phase: f64,
    travelled: f64,
    tip: &Vector3<f64>,
    r: &StepReport,
) -> f64 {
    let value = signal_value(leaf.signal, time_in_phase, travelled, tip, r);
    leaf.tested_value(value, signal_band(leaf.signal, r))
}

/// The band the robot's known joint friction can hide in a signal (`h_s`'s components and
/// norm; zero for the others, which the friction does not enter).
fn signal_band(signal: Signal, r: &StepReport) -> f64 {
    match signal {
        Signal::Wrench(i) => r.tip_wrench_band[i],
        Signal::Force => r.tip_wrench_band[..3]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt(),
        _ => 0.0,
    }
}

/// The log line of a transition: the phase, what fired and the values (`values`, per leaf) it
/// read.
pub fn describe(app: &Application, tr: &Transition, values: &[f64]) -> String {
    let (what, leaves, outcome) = match tr.by {
        Firing::Exit(j) => {
            let e = &app.phases[tr.from].exits[j];
            (format!("exit {j}"), &e.leaves, e.outcome.as_str())
        }
        Firing::Guard(g) => {
            let guard = &app.guards[g];
            (
                format!("guard '{}'", guard.name),
                &guard.leaves,
                guard.name.as_str(),
            )
        }
    };
    let values: Vec<String> = leaves
        .iter()
        .map(|&l| format!("{} (read {:.4})", app.leaves[l].text, values[l]))
        .collect();
    let next = match tr.to {
        Some(q) => format!("→ '{}'", app.phases[q].name),
        None => "→ end".into(),
    };
    format!(
        "t = {:.3} s: phase '{}' ended with '{outcome}' by {what}: {} {next}",
        tr.t,
        app.phases[tr.from].name,
        values.join(", ")
    )
}

/// The outcome a transition gives.
pub fn outcome<'a>(app: &'a Application, tr: &Transition) -> &'a str {
    match tr.by {
        Firing::Exit(j) => &app.phases[tr.from].exits[j].outcome,
        Firing::Guard(g) => &app.guards[g].name,
    }
}
