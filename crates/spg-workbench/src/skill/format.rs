//! `[[phases]]` and `[[guards]]` of a scene file as plain serde structs (documented in
//! `scenes/README.md`, "Phases").

use std::collections::BTreeMap;

use serde::Deserialize;

/// One phase: the scene's stack with some tasks switched on or off and some given new
/// dynamics, and the exits that end it.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// A name unique among the phases.
    pub name: String,
    /// Tasks of the stack that take part in this phase (`active = false` in the stack).
    #[serde(default)]
    pub activate: Vec<String>,
    /// Tasks of the stack that do not.
    #[serde(default)]
    pub deactivate: Vec<String>,
    /// New dynamics of tasks, by task name (`[phases.tasks.<name>]`).
    #[serde(default)]
    pub tasks: BTreeMap<String, TaskChange>,
    /// The exits, tried in order every step; the first that fires ends the phase.
    #[serde(default)]
    pub exits: Vec<ExitSpec>,
}

/// New dynamics of a task in a phase: any of the bound keys replaces the task's bounds (a
/// bound `"initial"` is the task's value when the phase begins; trajectories run on the time
/// since the phase began); `gain` and `feed_forward` replace the task's.
#[derive(Debug, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
pub struct TaskChange {
    /// `σ_d`.
    pub target: Option<spg_core::Bound>,
    /// `σ_m`.
    pub lower: Option<spg_core::Bound>,
    /// `σ_M`.
    pub upper: Option<spg_core::Bound>,
    /// `Λ`.
    pub gain: Option<spg_core::Gain>,
    /// Whether the bounds' rate is fed forward.
    pub feed_forward: Option<bool>,
}

/// An exit of a phase: when its condition holds (once armed), the phase ends with `outcome`
/// and the application goes on with phase `next`, or ends with that outcome.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct ExitSpec {
    /// The condition.
    pub when: ConditionSpec,
    /// The outcome's name.
    pub outcome: String,
    /// The phase that follows; none: the application ends with this outcome.
    pub next: Option<String>,
    /// Seconds into the phase before the exit is armed (default 0).
    #[serde(default)]
    pub after: f64,
}

/// A guard: a condition watched in every phase but its own fallback; when it holds, the
/// application goes to phase `then`, or ends (`then = "stop"`), with the guard's name as the
/// outcome.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct GuardSpec {
    /// The guard's name: the outcome it gives.
    pub name: String,
    /// The condition.
    pub when: ConditionSpec,
    /// A phase's name, or `stop`.
    pub then: String,
}

/// A monitor's condition: one test (a table with one key naming it) or a combination.
#[derive(Debug, Deserialize, Clone)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ConditionSpec {
    /// A row of a task's value σ (any task of the stack, active or not).
    Sigma(RowTest),
    /// The largest distance of a task's rows outside their bounds (0 inside): its error.
    Error(TaskTest),
    /// A component of the static wrench estimate at the tip, `h_s`, base axes: `fx` … `tz`,
    /// or `force` (the norm of its force).
    #[serde(rename = "h_s")]
    WrenchEstimate(AxisTest),
    /// One joint's `τ_s = K (q_v − q)`, or `norm` over the joints (`joint` left out).
    #[serde(rename = "tau_s")]
    TorqueEstimate(JointTest),
    /// The tool tip's position (the measured robot's), base axes: `x`, `y`, `z` — a
    /// workspace box is `any` of such tests.
    Tip(TipTest),
    /// The largest joint speed of the set-point, `|q̇_v|_∞`.
    Speed(Test),
    /// The tool tip's path length since the phase began (m).
    Travelled(Test),
    /// Seconds since the phase began.
    Time(Test),
    /// Every one of these.
    All(Vec<ConditionSpec>),
    /// Any one of these.
    Any(Vec<ConditionSpec>),
}

/// A threshold test: `above` or `below` (one of the two), held for `for` seconds (default 0).
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct Test {
    /// The value exceeds this.
    pub above: Option<f64>,
    /// The value is below this.
    pub below: Option<f64>,
    /// For at least this long (s).
    #[serde(default, rename = "for")]
    pub hold: f64,
}

/// A test on one row of a task.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct RowTest {
    /// The task's name.
    pub task: String,
    /// The row (0-based, within the task's rows).
    pub row: usize,
    /// The value exceeds this.
    pub above: Option<f64>,
    /// The value is below this.
    pub below: Option<f64>,
    /// For at least this long (s).
    #[serde(default, rename = "for")]
    pub hold: f64,
}

/// A test on a whole task.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct TaskTest {
    /// The task's name.
    pub task: String,
    /// The value exceeds this.
    pub above: Option<f64>,
    /// The value is below this.
    pub below: Option<f64>,
    /// For at least this long (s).
    #[serde(default, rename = "for")]
    pub hold: f64,
}

/// A test on a component of `h_s`.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct AxisTest {
    /// `fx`, `fy`, `fz`, `tx`, `ty`, `tz` or `force`.
    pub axis: String,
    /// The value exceeds this.
    pub above: Option<f64>,
    /// The value is below this.
    pub below: Option<f64>,
    /// For at least this long (s).
    #[serde(default, rename = "for")]
    pub hold: f64,
    /// Whether the estimate's friction band must clear the threshold too: the test holds only
    /// when the estimate is past it by more than the band the robot's joint friction can hide in
    /// it (a touch that is surely a touch, a guard that fires only when the force surely passed).
    #[serde(default)]
    pub surely: bool,
}

/// A test on the tip's position.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct TipTest {
    /// `x`, `y` or `z`.
    pub axis: String,
    /// The value exceeds this.
    pub above: Option<f64>,
    /// The value is below this.
    pub below: Option<f64>,
    /// For at least this long (s).
    #[serde(default, rename = "for")]
    pub hold: f64,
}

/// A test on `τ_s`.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct JointTest {
    /// The joint (0-based); left out: the norm over the joints.
    pub joint: Option<usize>,
    /// The value exceeds this.
    pub above: Option<f64>,
    /// The value is below this.
    pub below: Option<f64>,
    /// For at least this long (s).
    #[serde(default, rename = "for")]
    pub hold: f64,
}
