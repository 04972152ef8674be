//! Skills: a scene's application as a sequence of phases (`[[phases]]`), each the scene's stack
//! with tasks switched on or off and given new dynamics, ended by monitors on what the SPG
//! estimates (its tasks' σ and errors, `h_s`, `τ_s`, the set-point's speed, the path travelled,
//! the time in the phase), with guards (`[[guards]]`) watched in every phase. Format in
//! `scenes/README.md` ("Phases").
//!
//! [`Application::build`] checks the phases against the stack and compiles them: every phase's
//! stack is built with the generator ([`spg_core::SetPointGenerator::with_stacks`]), so a switch
//! allocates nothing; the [`Sequencer`] watches the monitors step by step (allocation-free) and
//! says when to switch. Every phase's stack has the stack's tasks in the stack's levels (a task
//! a phase leaves out is inactive: evaluated, not constraining), so observers see one layout.

pub mod format;
mod sequencer;

use std::collections::HashMap;
use std::path::Path;

use spg_core::{Stack, StepReport};

pub use sequencer::{
    Firing, Sequencer, Switch, Transition, describe, leaf_value, outcome, signal_value,
};

use self::format::{ConditionSpec, GuardSpec, PhaseSpec};
use crate::error::SceneError;

/// What a monitor reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Signal {
    /// σ of a row.
    Sigma {
        /// The task's index in the report.
        task: usize,
        /// The row.
        row: usize,
    },
    /// A task's largest distance outside its bounds.
    Error {
        /// The task's index in the report.
        task: usize,
    },
    /// A component of `h_s` (0–5: fx … tz).
    Wrench(usize),
    /// `|f|` of `h_s`.
    Force,
    /// One joint's `τ_s`.
    Torque(usize),
    /// `|τ_s|`.
    TorqueNorm,
    /// The tip's position along a base axis (0–2).
    Tip(usize),
    /// `|q̇_v|_∞`.
    Speed,
    /// The tip's path length in the phase.
    Travelled,
    /// Time in the phase.
    Time,
}

/// One threshold test of a signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Leaf {
    /// What it reads.
    pub signal: Signal,
    /// `true`: fires above `threshold`; `false`: below.
    pub above: bool,
    /// The threshold.
    pub threshold: f64,
    /// Seconds the test must hold.
    pub hold: f64,
    /// How the scene says it (`h_s.fz below -5`), for logs.
    pub text: String,
    /// Whether the signal's band must clear the threshold ([`Leaf::tested_value`]).
    pub surely: bool,
}

impl Leaf {
    /// The value the test compares: the signal's, or with `surely` its band's far edge from the
    /// threshold (`value − band` for `above`, `value + band` for `below`).
    pub fn tested_value(&self, value: f64, band: f64) -> f64 {
        match (self.surely, self.above) {
            (false, _) => value,
            (true, true) => value - band,
            (true, false) => value + band,
        }
    }

    /// Whether the test holds for `value` (its hold time aside).
    pub fn holds(&self, value: f64) -> bool {
        if self.above {
            value > self.threshold
        } else {
            value < self.threshold
        }
    }
}

/// A condition over leaves (indices into [`Application::leaves`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Condition {
    /// One test.
    Leaf(usize),
    /// Every one.
    All(Vec<Condition>),
    /// Any one.
    Any(Vec<Condition>),
}

impl Condition {
    /// How far it is from holding, given each leaf's value: per leaf the distance of its value
    /// from its threshold on the side that does not fire, relative to `1 + |threshold|` (≤ 0:
    /// the test holds, its hold time aside); the largest of an `all`, the least of an `any`.
    pub fn distance(&self, leaves: &[Leaf], values: &[f64]) -> f64 {
        match self {
            Condition::Leaf(l) => {
                let leaf = &leaves[*l];
                let margin = if leaf.above {
                    leaf.threshold - values[*l]
                } else {
                    values[*l] - leaf.threshold
                };
                margin / (1.0 + leaf.threshold.abs())
            }
            Condition::All(c) => c
                .iter()
                .map(|c| c.distance(leaves, values))
                .fold(f64::NEG_INFINITY, f64::max),
            Condition::Any(c) => c
                .iter()
                .map(|c| c.distance(leaves, values))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// The leaves it reads.
    fn leaves(&self, out: &mut Vec<usize>) {
        match self {
            Condition::Leaf(i) => out.push(*i),
            Condition::All(c) | Condition::Any(c) => c.iter().for_each(|c| c.leaves(out)),
        }
    }
}

/// An exit of a phase.
#[derive(Debug, Clone, PartialEq)]
pub struct Exit {
    /// When.
    pub condition: Condition,
    /// Its leaves (for arming and logs).
    pub leaves: Vec<usize>,
    /// The outcome.
    pub outcome: String,
    /// The next phase; `None`: the application ends.
    pub next: Option<usize>,
    /// Seconds into the phase before it is armed.
    pub after: f64,
}

/// One phase.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// Its name.
    pub name: String,
    /// Its exits, tried in order.
    pub exits: Vec<Exit>,
}

/// A guard.
#[derive(Debug, Clone, PartialEq)]
pub struct Guard {
    /// Its name (the outcome it gives).
    pub name: String,
    /// When.
    pub condition: Condition,
    /// Its leaves.
    pub leaves: Vec<usize>,
    /// The fallback phase; `None`: the application ends.
    pub then: Option<usize>,
}

/// A scene's phases and guards, checked and compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct Application {
    /// The phases; the first is where the application starts.
    pub phases: Vec<Phase>,
    /// The guards.
    pub guards: Vec<Guard>,
    /// Every test of every exit and guard.
    pub leaves: Vec<Leaf>,
    /// Each phase's stack.
    pub stacks: Vec<Stack>,
}

/// The `h_s` axes a monitor may name.
const AXES: [&str; 6] = ["fx", "fy", "fz", "tx", "ty", "tz"];

impl Application {
    /// Checks `phases` and `guards` against `stack` (whose tasks the generator reports as
    /// `layout`'s tasks, for their rows) and compiles them; `None` without phases. Every problem
    /// names the key (`phases[i]…`, `guards[j]…`).
    pub fn build(
        path: &Path,
        phases: &[PhaseSpec],
        guards: &[GuardSpec],
        stack: &Stack,
        layout: &StepReport,
    ) -> Result<Option<Application>, SceneError> {
        let err = |key: String, reason: String| SceneError::new(path, key, reason);
        if phases.is_empty() {
            if !guards.is_empty() {
                return Err(err(
                    "guards".into(),
                    "guards watch phases: the scene has no `[[phases]]`".into(),
                ));
            }
            return Ok(None);
        }
        let mut index = HashMap::new();
        for (i, p) in phases.iter().enumerate() {
            if p.name.is_empty() || p.name == "stop" {
                return Err(err(
                    format!("phases[{i}].name"),
                    format!("'{}' cannot name a phase", p.name),
                ));
            }
            if index.insert(p.name.as_str(), i).is_some() {
                return Err(err(
                    format!("phases[{i}].name"),
                    format!("phase '{}' is named twice", p.name),
                ));
            }
        }
        let tasks = task_index(layout);
        let mut compiler = Compiler {
            layout,
            tasks: &tasks,
            leaves: Vec::new(),
            path,
        };
        let mut compiled = Vec::new();
        let mut stacks = Vec::new();
        for (i, p) in phases.iter().enumerate() {
            stacks.push(phase_stack(path, i, p, stack, &tasks)?);
            if p.exits.is_empty() {
                return Err(err(
                    format!("phases[{i}].exits"),
                    format!(
                        "phase '{}' has no exit: give it one (a time-out, `when = {{ time = {{ \
                         above = T }} }}`, at least)",
                        p.name
                    ),
                ));
            }
            let mut exits = Vec::new();
            for (j, e) in p.exits.iter().enumerate() {
                let key = format!("phases[{i}].exits[{j}]");
                if e.outcome.is_empty() {
                    return Err(err(format!("{key}.outcome"), "an empty outcome".into()));
                }
                if !(e.after.is_finite() && e.after >= 0.0) {
                    return Err(err(
                        format!("{key}.after"),
                        format!("{} must be a non-negative number of seconds", e.after),
                    ));
                }
                let next = match &e.next {
                    None => None,
                    Some(n) => Some(*index.get(n.as_str()).ok_or_else(|| {
                        err(
                            format!("{key}.next"),
                            format!("no phase '{n}' (phases: {})", names(phases)),
                        )
                    })?),
                };
                let (condition, leaves) = compiler.monitor(&e.when, &format!("{key}.when"))?;
                exits.push(Exit {
                    condition,
                    leaves,
                    outcome: e.outcome.clone(),
                    next,
                    after: e.after,
                });
            }
            compiled.push(Phase {
                name: p.name.clone(),
                exits,
            });
        }
        let mut compiled_guards = Vec::new();
        for (g, spec) in guards.iter().enumerate() {
            let key = format!("guards[{g}]");
            if spec.name.is_empty() {
                return Err(err(format!("{key}.name"), "an empty name".into()));
            }
            let then = match spec.then.as_str() {
                "stop" => None,
                n => Some(*index.get(n).ok_or_else(|| {
                    err(
                        format!("{key}.then"),
                        format!("no phase '{n}' (phases: {}; or `stop`)", names(phases)),
                    )
                })?),
            };
            let (condition, leaves) = compiler.monitor(&spec.when, &format!("{key}.when"))?;
            compiled_guards.push(Guard {
                name: spec.name.clone(),
                condition,
                leaves,
                then,
            });
        }
        let app = Application {
            phases: compiled,
            guards: compiled_guards,
            leaves: compiler.leaves,
            stacks,
        };
        app.check_reachability(path)?;
        Ok(Some(app))
    }

    /// Every phase is reached from the first, and from every phase reached an end can be
    /// reached (an exit without `next`, or a guard that stops): a cycle of phases is a retry,
    /// one that nothing leaves would run until the clock.
    fn check_reachability(&self, path: &Path) -> Result<(), SceneError> {
        let n = self.phases.len();
        let successors = |p: usize| -> Vec<Option<usize>> {
            let mut s: Vec<Option<usize>> = self.phases[p].exits.iter().map(|e| e.next).collect();
            s.extend(
                self.guards
                    .iter()
                    .filter(|g| g.then != Some(p))
                    .map(|g| g.then),
            );
            s
        };
        let mut reached = vec![false; n];
        let mut todo = vec![0];
        reached[0] = true;
        while let Some(p) = todo.pop() {
            for q in successors(p).into_iter().flatten() {
                if !reached[q] {
                    reached[q] = true;
                    todo.push(q);
                }
            }
        }
        if let Some(p) = (0..n).find(|&p| !reached[p]) {
            return Err(SceneError::new(
                path,
                format!("phases[{p}]"),
                format!(
                    "phase '{}' is never reached: no exit or guard leads to it from '{}'",
                    self.phases[p].name, self.phases[0].name
                ),
            ));
        }
        // Phases from which an end is reachable, by fixed point.
        let mut ends = vec![false; n];
        loop {
            let mut changed = false;
            for p in 0..n {
                if !ends[p] && successors(p).into_iter().any(|s| s.is_none_or(|q| ends[q])) {
                    ends[p] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        if let Some(p) = (0..n).find(|&p| !ends[p]) {
            return Err(SceneError::new(
                path,
                format!("phases[{p}].exits"),
                format!(
                    "from phase '{}' no exit ever ends the application: its exits only lead \
                     through phases that lead back (give one an exit without `next`)",
                    self.phases[p].name
                ),
            ));
        }
        Ok(())
    }

    /// The phase of a name.
    pub fn phase(&self, name: &str) -> Option<usize> {
        self.phases.iter().position(|p| p.name == name)
    }

    /// `spg check`'s lines: each phase with its exits and the guards.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let target = |next: Option<usize>| match next {
            Some(q) => format!("→ {}", self.phases[q].name),
            None => "→ end".to_string(),
        };
        for p in &self.phases {
            s += &format!("  phase '{}':", p.name);
            for e in &p.exits {
                let when: Vec<&str> = e
                    .leaves
                    .iter()
                    .map(|&l| self.leaves[l].text.as_str())
                    .collect();
                s += &format!(" [{}: {} {}]", e.outcome, when.join(", "), target(e.next));
            }
            s += "\n";
        }
        for g in &self.guards {
            let when: Vec<&str> = g
                .leaves
                .iter()
                .map(|&l| self.leaves[l].text.as_str())
                .collect();
            s += &format!(
                "  guard '{}': {} {}\n",
                g.name,
                when.join(", "),
                target(g.then)
            );
        }
        s
    }
}

/// The stacks of `phases` — the scene's `stack` with each phase's activations and new dynamics —
/// for a caller that switches them itself (its own state machine: no exits, no guards). Every
/// problem names its key (`phases[i]…`); a phase with exits is refused (monitors are a scene's).
pub fn phase_stacks(
    path: &Path,
    phases: &[PhaseSpec],
    stack: &Stack,
    layout: &StepReport,
) -> Result<Vec<Stack>, SceneError> {
    let tasks = task_index(layout);
    let mut names = std::collections::HashSet::new();
    phases
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if !names.insert(p.name.as_str()) {
                return Err(SceneError::new(
                    path,
                    format!("phases[{i}].name"),
                    format!("phase '{}' is named twice", p.name),
                ));
            }
            if !p.exits.is_empty() {
                return Err(SceneError::new(
                    path,
                    format!("phases[{i}].exits"),
                    "the caller switches these phases: exits are a scene's monitors".to_string(),
                ));
            }
            phase_stack(path, i, p, stack, &tasks)
        })
        .collect()
}

/// The report's tasks by name: their index.
fn task_index(layout: &StepReport) -> HashMap<&str, usize> {
    layout
        .tasks
        .iter()
        .enumerate()
        .map(|(k, t)| (t.name.as_str(), k))
        .collect()
}

fn names(phases: &[PhaseSpec]) -> String {
    phases
        .iter()
        .map(|p| format!("'{}'", p.name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Phase `i`'s stack: the scene's, with its activations and new dynamics.
fn phase_stack(
    path: &Path,
    i: usize,
    phase: &PhaseSpec,
    stack: &Stack,
    tasks: &HashMap<&str, usize>,
) -> Result<Stack, SceneError> {
    let mut stack = stack.clone();
    let unknown = |key: String, name: &str| {
        SceneError::new(path, key, format!("no task '{name}' in the stack"))
    };
    for (list, on, field) in [
        (&phase.activate, true, "activate"),
        (&phase.deactivate, false, "deactivate"),
    ] {
        for (j, name) in list.iter().enumerate() {
            if !tasks.contains_key(name.as_str()) {
                return Err(unknown(format!("phases[{i}].{field}[{j}]"), name));
            }
            if on && phase.deactivate.contains(name) {
                return Err(SceneError::new(
                    path,
                    format!("phases[{i}].{field}[{j}]"),
                    format!("task '{name}' is both activated and deactivated"),
                ));
            }
            task_mut(&mut stack, name).active = on;
        }
    }
    for (name, change) in &phase.tasks {
        if !tasks.contains_key(name.as_str()) {
            return Err(unknown(format!("phases[{i}].tasks.{name}"), name));
        }
        let task = task_mut(&mut stack, name);
        if change.target.is_some() || change.lower.is_some() || change.upper.is_some() {
            task.target = change.target.clone();
            task.lower = change.lower.clone();
            task.upper = change.upper.clone();
        }
        if let Some(g) = &change.gain {
            task.gain = g.clone();
        }
        if let Some(f) = change.feed_forward {
            task.feed_forward = f;
        }
    }
    Ok(stack)
}

fn task_mut<'s>(stack: &'s mut Stack, name: &str) -> &'s mut spg_core::TaskSpec {
    stack
        .levels
        .iter_mut()
        .flat_map(|l| l.tasks.iter_mut())
        .find(|t| t.name == name)
        .expect("checked against the stack's tasks")
}

/// Compiles conditions into leaves, checking what they name.
struct Compiler<'a> {
    layout: &'a StepReport,
    tasks: &'a HashMap<&'a str, usize>,
    leaves: Vec<Leaf>,
    path: &'a Path,
}

impl Compiler<'_> {
    /// A monitor's condition, and the leaves it reads.
    fn monitor(
        &mut self,
        spec: &ConditionSpec,
        key: &str,
    ) -> Result<(Condition, Vec<usize>), SceneError> {
        let condition = self.condition(spec, key)?;
        let mut leaves = Vec::new();
        condition.leaves(&mut leaves);
        Ok((condition, leaves))
    }

    fn condition(&mut self, spec: &ConditionSpec, key: &str) -> Result<Condition, SceneError> {
        let err = |k: String, reason: String| SceneError::new(self.path, k, reason);
        let mut surely = false;
        let (signal, above, below, hold, name, key) = match spec {
            ConditionSpec::All(list) | ConditionSpec::Any(list) => {
                let which = if matches!(spec, ConditionSpec::All(_)) {
                    "all"
                } else {
                    "any"
                };
                if list.is_empty() {
                    return Err(err(format!("{key}.{which}"), "an empty list".into()));
                }
                let mut out = Vec::new();
                for (k, c) in list.iter().enumerate() {
                    out.push(self.condition(c, &format!("{key}.{which}[{k}]"))?);
                }
                return Ok(if which == "all" {
                    Condition::All(out)
                } else {
                    Condition::Any(out)
                });
            }
            ConditionSpec::Sigma(t) => {
                let key = format!("{key}.sigma");
                let task = self.task(&t.task, &format!("{key}.task"))?;
                let rows = self.layout.tasks[task].sigma.len();
                if t.row >= rows {
                    return Err(err(
                        format!("{key}.row"),
                        format!("task '{}' has {rows} rows (0 to {})", t.task, rows - 1),
                    ));
                }
                let name = format!("{}[{}]", t.task, t.row);
                (
                    Signal::Sigma { task, row: t.row },
                    t.above,
                    t.below,
                    t.hold,
                    name,
                    key,
                )
            }
            ConditionSpec::Error(t) => {
                let key = format!("{key}.error");
                let task = self.task(&t.task, &format!("{key}.task"))?;
                let name = format!("error of {}", t.task);
                (Signal::Error { task }, t.above, t.below, t.hold, name, key)
            }
            ConditionSpec::WrenchEstimate(t) => {
                surely = t.surely;
                let key = format!("{key}.h_s");
                let signal = match t.axis.as_str() {
                    "force" => Signal::Force,
                    a => Signal::Wrench(AXES.iter().position(|x| *x == a).ok_or_else(|| {
                        err(
                            format!("{key}.axis"),
                            format!("unknown axis '{a}': fx, fy, fz, tx, ty, tz or force"),
                        )
                    })?),
                };
                (
                    signal,
                    t.above,
                    t.below,
                    t.hold,
                    format!("h_s.{}", t.axis),
                    key,
                )
            }
            ConditionSpec::TorqueEstimate(t) => {
                let key = format!("{key}.tau_s");
                let n = self.layout.tau_s.len();
                let (signal, name) = match t.joint {
                    None => (Signal::TorqueNorm, "|tau_s|".to_string()),
                    Some(j) if j < n => (Signal::Torque(j), format!("tau_s[{j}]")),
                    Some(j) => {
                        return Err(err(
                            format!("{key}.joint"),
                            format!("joint {j}: the robot has {n} joints (0 to {})", n - 1),
                        ));
                    }
                };
                (signal, t.above, t.below, t.hold, name, key)
            }
            ConditionSpec::Tip(t) => {
                let key = format!("{key}.tip");
                let axis = ["x", "y", "z"]
                    .iter()
                    .position(|a| *a == t.axis)
                    .ok_or_else(|| {
                        err(
                            format!("{key}.axis"),
                            format!("unknown axis '{}': x, y or z", t.axis),
                        )
                    })?;
                (
                    Signal::Tip(axis),
                    t.above,
                    t.below,
                    t.hold,
                    format!("tip.{}", t.axis),
                    key,
                )
            }
            ConditionSpec::Speed(t) => (
                Signal::Speed,
                t.above,
                t.below,
                t.hold,
                "|qdot_v|".into(),
                format!("{key}.speed"),
            ),
            ConditionSpec::Travelled(t) => (
                Signal::Travelled,
                t.above,
                t.below,
                t.hold,
                "travelled".into(),
                format!("{key}.travelled"),
            ),
            ConditionSpec::Time(t) => (
                Signal::Time,
                t.above,
                t.below,
                t.hold,
                "time".into(),
                format!("{key}.time"),
            ),
        };
        let (is_above, threshold) = match (above, below) {
            (Some(a), None) => (true, a),
            (None, Some(b)) => (false, b),
            _ => {
                return Err(err(
                    key,
                    "give one of `above` and `below` (a band is `all` of two tests)".into(),
                ));
            }
        };
        if !threshold.is_finite() {
            return Err(err(key, format!("threshold {threshold} is not finite")));
        }
        if !(hold.is_finite() && hold >= 0.0) {
            return Err(err(
                format!("{key}.for"),
                format!("{hold} must be a non-negative number of seconds"),
            ));
        }
        let mut text = format!(
            "{name} {} {threshold}",
            if is_above { "above" } else { "below" }
        );
        if surely {
            text += " beyond its friction band";
        }
        if hold > 0.0 {
            text += &format!(" for {hold} s");
        }
        self.leaves.push(Leaf {
            signal,
            above: is_above,
            threshold,
            hold,
            text,
            surely,
        });
        Ok(Condition::Leaf(self.leaves.len() - 1))
    }

    fn task(&self, name: &str, key: &str) -> Result<usize, SceneError> {
        self.tasks.get(name).copied().ok_or_else(|| {
            SceneError::new(self.path, key, format!("no task '{name}' in the stack"))
        })
    }
}
