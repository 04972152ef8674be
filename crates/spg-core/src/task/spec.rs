//! What a task is, as plain data: the stack a scene file states or a program builds. Cloneable,
//! comparable, free of per-step buffers; [`crate::SetPointGenerator::new`] turns it into the
//! runtime tasks it owns.
//!
//! With the `serde` feature a [`Stack`] deserialises straight from a scene file: a task table
//! holds its `name`, its function (`type = "…"` and that type's keys, see [`FunctionSpec`]) and its
//! dynamics (`target` or `lower`/`upper`, `gain`, `feed_forward`).

use nalgebra::{DMatrix, Rotation3};

use super::{cartesian_pose, distance, joint_position, joint_torque, wrench};
use crate::error::SpgError;
use crate::subspace::Subspace;
use crate::trajectory::Trajectory;

/// The task hierarchy, highest priority first.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Stack {
    /// The levels.
    pub levels: Vec<Level>,
}

/// One priority level: tasks solved together in one QP.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Level {
    /// A name for reports.
    pub name: String,
    /// The level's tasks; their rows are stacked in this order.
    pub tasks: Vec<TaskSpec>,
}

impl Level {
    /// A level of the given tasks.
    pub fn new(name: impl Into<String>, tasks: Vec<TaskSpec>) -> Level {
        Level {
            name: name.into(),
            tasks,
        }
    }
}

/// One task: its function and its dynamics (TVM's split). With the `serde` feature it reads from
/// a task table (`task::de`).
#[derive(Clone, Debug, PartialEq)]
pub struct TaskSpec {
    /// A name unique in the stack.
    pub name: String,
    /// What `σ` is: the task type and its parameters.
    pub function: FunctionSpec,
    /// Equality bound `σ_d` (`σ_m = σ_M`) …
    pub target: Option<Bound>,
    /// … or a lower bound `σ_m` …
    pub lower: Option<Bound>,
    /// … and/or an upper bound `σ_M`.
    pub upper: Option<Bound>,
    /// The gain `Λ` (1/s): one value for every row or one per row.
    pub gain: Gain,
    /// Whether the bounds' time derivative is fed forward (default true).
    pub feed_forward: bool,
    /// Whether the task takes part (default true). An inactive task is evaluated and reported
    /// (its `σ` can be watched) but constrains nothing: its rows enter its level's QP without
    /// bounds, and it may leave its bounds out. An application's phases switch tasks on and off
    /// this way, keeping every phase's stack the same shape for observers.
    pub active: bool,
}

impl TaskSpec {
    /// A task of `function` with `bounds`, gain 1 and feed-forward.
    pub fn new(name: impl Into<String>, function: FunctionSpec, bounds: Bounds) -> TaskSpec {
        let (target, lower, upper) = match bounds.map(|t| Some(Bound::Given(t))) {
            Bounds::Equal(d) => (d, None, None),
            Bounds::Range { lower, upper } => (None, lower, upper),
            Bounds::Lower(l) => (None, l, None),
            Bounds::Upper(u) => (None, None, u),
        };
        TaskSpec {
            name: name.into(),
            function,
            target,
            lower,
            upper,
            gain: Gain::All(1.0),
            feed_forward: true,
            active: true,
        }
    }

    /// Switches the task on or off ([`TaskSpec::active`]).
    pub fn with_active(mut self, on: bool) -> TaskSpec {
        self.active = on;
        self
    }

    /// Sets the gain `Λ`: one value per row, or one value for all rows.
    pub fn with_gain(mut self, gain: Vec<f64>) -> TaskSpec {
        self.gain = match gain.as_slice() {
            [g] => Gain::All(*g),
            _ => Gain::Each(gain),
        };
        self
    }

    /// Switches the bounds' feed-forward on or off.
    pub fn with_feed_forward(mut self, on: bool) -> TaskSpec {
        self.feed_forward = on;
        self
    }

    /// The bounds as specified, `initial` still unresolved.
    pub(crate) fn sides(&self) -> Result<Bounds<&Bound>, SpgError> {
        let field = |f: &'static str, reason: &str| SpgError::task_field(&self.name, f, reason);
        match (&self.target, &self.lower, &self.upper) {
            (Some(d), None, None) => Ok(Bounds::Equal(d)),
            (None, Some(l), Some(u)) => Ok(Bounds::Range { lower: l, upper: u }),
            (None, Some(l), None) => Ok(Bounds::Lower(l)),
            (None, None, Some(u)) => Ok(Bounds::Upper(u)),
            (None, None, None) => Err(field(
                "target",
                "a task needs `target`, or `lower` and/or `upper`",
            )),
            _ => Err(field(
                "target",
                "give either `target` or `lower`/`upper`, not both",
            )),
        }
    }
}

/// A task's bounds: which sides it has, each a `T` — by default a function of time (the form
/// the SPG evaluates; while it builds a task, the sides as specified, `initial` unresolved).
#[derive(Clone, Debug, PartialEq)]
pub enum Bounds<T = Trajectory> {
    /// Equality `σ = σ_d(t)` (`σ_m = σ_M`).
    Equal(T),
    /// `σ_m(t) ≤ σ ≤ σ_M(t)`.
    Range {
        /// `σ_m`.
        lower: T,
        /// `σ_M`.
        upper: T,
    },
    /// `σ_m(t) ≤ σ` only.
    Lower(T),
    /// `σ ≤ σ_M(t)` only.
    Upper(T),
}

impl<T> Bounds<T> {
    /// The same sides, each mapped by `f`.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> Bounds<U> {
        match self {
            Bounds::Equal(d) => Bounds::Equal(f(d)),
            Bounds::Range { lower, upper } => Bounds::Range {
                lower: f(lower),
                upper: f(upper),
            },
            Bounds::Lower(l) => Bounds::Lower(f(l)),
            Bounds::Upper(u) => Bounds::Upper(f(u)),
        }
    }
}

/// One side of a task's bounds.
#[derive(Clone, Debug, PartialEq)]
pub enum Bound {
    /// The task's own value at the start (`"initial"` in a scene file), evaluated by the SPG.
    Initial,
    /// A function of time.
    Given(Trajectory),
    /// A function of time added to the task's own value at the start (`{ relative = … }` in a
    /// scene file): in an application's phase, where the phase began — "5 cm down from where
    /// the tool touched".
    Relative(Trajectory),
}

/// The gain `Λ`: one value for every row, or one per row.
#[derive(Clone, Debug, PartialEq)]
pub enum Gain {
    /// The same gain on every row.
    All(f64),
    /// One gain per row.
    Each(Vec<f64>),
}

impl Gain {
    /// `Λ = 1`.
    pub fn one() -> Gain {
        Gain::All(1.0)
    }

    /// One value per row of a task with `m` rows.
    pub(crate) fn per_row(&self, task: &str, m: usize) -> Result<Vec<f64>, SpgError> {
        let values = match self {
            Gain::All(g) => vec![*g; m],
            Gain::Each(g) if g.len() == m => g.clone(),
            Gain::Each(g) => {
                return Err(SpgError::task_field(
                    task,
                    "gain",
                    format!("gain has {} values, the task has {m} rows", g.len()),
                ));
            }
        };
        if let Some(g) = values.iter().find(|g| !(g.is_finite() && **g >= 0.0)) {
            return Err(SpgError::task_field(
                task,
                "gain",
                format!("gain {g} must be finite and non-negative"),
            ));
        }
        Ok(values)
    }
}

/// What a task's `σ` is: one variant per task type, each holding that type's parameters (its
/// module documents them). `type = "joint_position"` etc. in a scene file.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)
)]
pub enum FunctionSpec {
    /// `σ = q_v` ([`joint_position`]).
    JointPosition(joint_position::Spec),
    /// `σ = x_v`: position and rotation vector of a frame of the virtual robot
    /// ([`cartesian_pose`]).
    CartesianPose(cartesian_pose::Spec),
    /// `σ = τ_s = K(q_v − q)` ([`joint_torque`]).
    JointTorque(joint_torque::Spec),
    /// `σ = h_s`, the static wrench estimate ([`wrench`]).
    Wrench(wrench::Spec),
    /// `σ = d`, the signed distance of a robot link from an obstacle ([`distance`]).
    Distance(distance::Spec),
    /// A function a program supplies (never from a scene file), in its full space (`S = I`).
    #[cfg_attr(feature = "serde", serde(skip))]
    Custom(CustomFunction),
}

/// Makes a task function for a model.
pub type FunctionFactory =
    dyn Fn(&spg_robot::RobotModel) -> Box<dyn super::TaskFunction> + Send + Sync;

/// A program's own task function: a factory the SPG calls once when it builds the task.
#[derive(Clone)]
pub struct CustomFunction(pub std::sync::Arc<FunctionFactory>);

impl std::fmt::Debug for CustomFunction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CustomFunction")
    }
}

impl PartialEq for CustomFunction {
    fn eq(&self, other: &CustomFunction) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl FunctionSpec {
    /// The task type.
    pub fn kind(&self) -> TaskKind {
        match self {
            FunctionSpec::JointPosition(_) => TaskKind::JointPosition,
            FunctionSpec::CartesianPose(_) => TaskKind::CartesianPose,
            FunctionSpec::JointTorque(_) => TaskKind::JointTorque,
            FunctionSpec::Wrench(_) => TaskKind::Wrench,
            FunctionSpec::Distance(_) => TaskKind::Distance,
            FunctionSpec::Custom(_) => TaskKind::Custom,
        }
    }
}

/// The type of a task, for reports and observers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TaskKind {
    /// [`FunctionSpec::JointPosition`].
    #[default]
    JointPosition,
    /// [`FunctionSpec::CartesianPose`].
    CartesianPose,
    /// [`FunctionSpec::JointTorque`].
    JointTorque,
    /// [`FunctionSpec::Wrench`].
    Wrench,
    /// [`FunctionSpec::Distance`].
    Distance,
    /// [`FunctionSpec::Custom`].
    Custom,
}

impl TaskKind {
    /// The name in scene files and reports (`joint_position`, …).
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::JointPosition => "joint_position",
            TaskKind::CartesianPose => "cartesian_pose",
            TaskKind::JointTorque => "joint_torque",
            TaskKind::Wrench => "wrench",
            TaskKind::Distance => "distance",
            TaskKind::Custom => "custom",
        }
    }
}

/// The rows a joint task acts on: listed joints, an explicit `S`, or all joints.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct JointRows {
    /// Joint indices (0-based); all joints when left out.
    pub joints: Option<Vec<usize>>,
    /// An explicit `S` instead: n rows, orthonormal columns.
    pub subspace: Option<Vec<Vec<f64>>>,
}

impl JointRows {
    /// The listed joints.
    pub fn joints(joints: &[usize]) -> JointRows {
        JointRows {
            joints: Some(joints.to_vec()),
            subspace: None,
        }
    }

    /// `S` for a robot with `n` joints.
    pub(crate) fn subspace(&self, task: &str, n: usize) -> Result<Subspace, SpgError> {
        if let Some(rows) = &self.subspace {
            if self.joints.is_some() {
                return Err(SpgError::task_field(
                    task,
                    "subspace",
                    "give either subspace or joints, not both",
                ));
            }
            return explicit(task, rows, n);
        }
        let joints: Vec<usize> = self.joints.clone().unwrap_or_else(|| (0..n).collect());
        Subspace::rows(n, &joints).map_err(|e| SpgError::task_field(task, "joints", e))
    }
}

/// A Cartesian axis of a task frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Axis {
    /// Translation (force) along x.
    X,
    /// … y.
    Y,
    /// … z.
    Z,
    /// Rotation (moment) about x.
    Rx,
    /// … y.
    Ry,
    /// … z.
    Rz,
}

impl Axis {
    /// All six, in the rows' order.
    pub const ALL: [Axis; 6] = [Axis::X, Axis::Y, Axis::Z, Axis::Rx, Axis::Ry, Axis::Rz];

    /// The row of the 6-dimensional task space (0–2 translation, 3–5 rotation).
    pub fn row(self) -> usize {
        self as usize
    }
}

/// The rows a Cartesian task acts on: axes of a task frame rotated from the base, or an explicit
/// `S`. Part of every Cartesian task's parameters.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct CartesianRows {
    /// The axes; all six when left out.
    pub axes: Option<Vec<Axis>>,
    /// Roll, pitch, yaw of the task frame from the base (degrees, fixed axes x-y-z).
    pub task_frame_rpy_deg: [f64; 3],
    /// An explicit `S` instead: 6 rows, orthonormal columns.
    pub subspace: Option<Vec<Vec<f64>>>,
}

impl CartesianRows {
    /// The task frame's rotation from the base.
    pub fn task_frame(&self) -> Rotation3<f64> {
        let r = self.task_frame_rpy_deg.map(f64::to_radians);
        Rotation3::from_euler_angles(r[0], r[1], r[2])
    }

    /// `S` (6 rows).
    pub(crate) fn subspace(&self, task: &str) -> Result<Subspace, SpgError> {
        if let Some(rows) = &self.subspace {
            if self.axes.is_some() || self.task_frame_rpy_deg != [0.0; 3] {
                return Err(SpgError::task_field(
                    task,
                    "subspace",
                    "give either subspace or axes and task_frame_rpy_deg, not both",
                ));
            }
            return explicit(task, rows, 6);
        }
        let axes: Vec<usize> = self
            .axes
            .as_deref()
            .unwrap_or(&Axis::ALL)
            .iter()
            .map(|a| a.row())
            .collect();
        Subspace::cartesian(&self.task_frame(), &axes)
            .map_err(|e| SpgError::task_field(task, "axes", e))
    }
}

fn explicit(task: &str, rows: &[Vec<f64>], full: usize) -> Result<Subspace, SpgError> {
    let m = rows.first().map_or(0, Vec::len);
    if rows.len() != full || rows.iter().any(|r| r.len() != m) {
        return Err(SpgError::task_field(
            task,
            "subspace",
            format!("must be {full} rows of equal length"),
        ));
    }
    Subspace::explicit(DMatrix::from_fn(full, m, |i, j| rows[i][j]))
        .map_err(|e| SpgError::task_field(task, "subspace", e))
}
