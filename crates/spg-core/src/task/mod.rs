//! Tasks: a *function* `(σ, A, γ)` of the robot state (one module per task type) and its
//! *dynamics* — subspace `S`, bounds `σ_m ≤ σ ≤ σ_M` with feed-forward, and gain `Λ`.
//!
//! | task | σ | A | γ(q̇) | module |
//! |---|---|---|---|---|
//! | joint position | `q_v` | `I_n` (eq. 5) | 0 | [`joint_position`] |
//! | Cartesian pose | `x_v = g(q_v)` | `J(q_v)` (eq. 6) | 0 | [`cartesian_pose`] |
//! | joint torque | `τ_s = K(q_v − q)` | `K` | `K q̇` | [`joint_torque`] |
//! | wrench | `h_s = J(q)⁺ᵀ K(q_v − q)` | `J⁺ᵀK` (eq. 8) | `J⁺ᵀK q̇` (eq. 7) | [`wrench`] |
//! | distance | `d(q_v)` to an obstacle | `−n̂ᵀ J_p(q_v)` | 0 | [`distance`] |
//!
//! What a task *is* lives in [`spec`] as plain data ([`TaskSpec`], one [`FunctionSpec`] variant per
//! type); the SPG builds the runtime [`Task`] with its buffers from it. Adding a task type means
//! one module (its parameters, its `build`, its [`TaskFunction`]) and one variant.

pub mod cartesian_pose;
#[cfg(feature = "serde")]
mod de;
pub mod distance;
pub mod joint_position;
pub mod joint_torque;
pub mod spec;
pub mod wrench;

use nalgebra::{DMatrix, DVector};
use spg_robot::{RobotData, RobotModel};

use crate::environment::Environment;
use crate::error::SpgError;
use crate::subspace::Subspace;
use crate::trajectory::Trajectory;

pub use spec::{Bound, Bounds, FunctionSpec, Gain, Level, Stack, TaskKind, TaskSpec};

/// What building a task function may read: the model and the environment.
pub(crate) struct BuildContext<'a> {
    pub model: &'a RobotModel,
    pub environment: &'a Environment,
}

impl BuildContext<'_> {
    /// The frame of a Cartesian task, the robot's tip when `None`; checked.
    pub fn frame<'n>(&'n self, task: &str, frame: Option<&'n str>) -> Result<&'n str, SpgError> {
        let name = frame.unwrap_or(&self.model.frame(self.model.tip_frame()).name);
        match self.model.frame_id(name) {
            Some(_) => Ok(name),
            None => Err(SpgError::task_field(
                task,
                "frame",
                format!("the robot has no frame '{name}'"),
            )),
        }
    }
}

/// A built task function and its subspace.
pub(crate) type Built = (Box<dyn TaskFunction>, Subspace);

/// What a task function may read: the model, the kinematics at the virtual and the physical
/// configuration, and the joint state.
pub struct TaskContext<'a> {
    /// The robot model.
    pub model: &'a RobotModel,
    /// Kinematics evaluated at `q_v`.
    pub virtual_data: &'a RobotData,
    /// Kinematics evaluated at `q`.
    pub physical_data: &'a RobotData,
    /// Measured joint positions `q`.
    pub q: &'a [f64],
    /// Measured (or estimated) joint velocities `q̇`.
    pub qdot: &'a [f64],
    /// The current set-point `q_v`.
    pub q_v: &'a [f64],
    /// IFC stiffness, the diagonal of `K`.
    pub stiffness: &'a [f64],
    /// IFC damping, the diagonal of `D`.
    pub damping: &'a [f64],
    /// The robot's known joint friction (the wrench estimate's band and compensation).
    pub friction: &'a crate::JointFriction,
}

/// A task's value in its full space (dimension 6 or n), before the subspace projection.
#[derive(Clone, Debug)]
pub struct TaskValue {
    /// `σ`.
    pub sigma: DVector<f64>,
    /// `A`, with `β = A q̇_v`.
    pub jacobian: DMatrix<f64>,
    /// `γ(q̇)`, with `β = σ̇ + γ`.
    pub gamma: DVector<f64>,
}

impl TaskValue {
    pub(crate) fn zeros(dim: usize, n: usize) -> TaskValue {
        TaskValue {
            sigma: DVector::zeros(dim),
            jacobian: DMatrix::zeros(dim, n),
            gamma: DVector::zeros(dim),
        }
    }
}

/// The function part of a task: computes `σ`, `A` and `γ` in its full space. Must not allocate.
pub trait TaskFunction: Send {
    /// A short type name for reports (`joint_position`, `wrench`, …).
    fn kind(&self) -> &'static str;
    /// Dimension of the full task space (6 for Cartesian tasks, n for joint tasks).
    fn dim(&self) -> usize;
    /// Writes `σ`, `A`, `γ` into `out`. Called once per step, and once when the SPG is built
    /// (at the start: `q = q_v0`, `q̇ = 0`, to prepare the solvers on real data).
    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue);
    /// The robot frame a Cartesian or distance task refers to (`None` for joint tasks).
    fn frame(&self) -> Option<spg_robot::FrameId> {
        None
    }
}

/// Which sides of a task row bound it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowKind {
    /// `σ = σ_d`.
    Equality,
    /// Both sides.
    Range,
    /// `σ_m ≤ σ` only.
    LowerOnly,
    /// `σ ≤ σ_M` only.
    UpperOnly,
}

impl RowKind {
    /// Whether the row has a lower side.
    pub fn has_lower(self) -> bool {
        !matches!(self, RowKind::UpperOnly)
    }
    /// Whether the row has an upper side.
    pub fn has_upper(self) -> bool {
        !matches!(self, RowKind::LowerOnly)
    }
}

impl<T> Bounds<T> {
    fn kind(&self) -> RowKind {
        match self {
            Bounds::Equal(_) => RowKind::Equality,
            Bounds::Range { .. } => RowKind::Range,
            Bounds::Lower(_) => RowKind::LowerOnly,
            Bounds::Upper(_) => RowKind::UpperOnly,
        }
    }
}

impl Bounds {
    fn trajectories(&self) -> Vec<&Trajectory> {
        match self {
            Bounds::Equal(a) | Bounds::Lower(a) | Bounds::Upper(a) => vec![a],
            Bounds::Range { lower, upper } => vec![lower, upper],
        }
    }
}

/// A task: its function and its dynamics.
///
/// With the task value `σ` (projected on `S`), the bounds are turned into bounds on the
/// compensated differential task variable `β = A q̇_v` (Sec. IV):
/// `β_m = Λ(σ_m − σ) + σ̇_mff + γ`, `β_M = Λ(σ_M − σ) + σ̇_Mff + γ`,
/// where the feed-forward `σ̇_ff` is the bounds' time derivative and `Λ` (`gain`) is diagonal.
///
/// **Crossing β-bounds.** `β_m − β_M = Λ(σ_m − σ_M) + σ̇_mff − σ̇_Mff` can be positive while
/// `σ_m ≤ σ_M`: a lower bound ramping onto the upper one asks for more rate than the upper side
/// allows. No `q̇_v` meets both sides, and one slack per row (eq. 11) cannot either. Such a row is
/// reconciled before the QP ([`reconcile`]) into an equality: the centre `(β_m + β_M)/2` (the
/// tracking law of the band's centre `(σ_m + σ_M)/2`, the compromise of two equally weighted
/// slacks), limited to the feedback-only interval `[Λ(σ_m − σ) + γ, Λ(σ_M − σ) + γ]`, which is
/// not crossed while `σ_m ≤ σ_M`. The limit keeps the row from driving `σ` across a bound it sits
/// on or beyond: a posture at its upper bound stays there while the lower one ramps up to it,
/// instead of being pushed past it by the ramp's feed-forward. With `σ_m > σ_M` the centre is
/// used as it is. The step's [`crate::TaskReport::crossed`] says which rows were reconciled.
pub struct Task {
    name: String,
    kind: TaskKind,
    function: Box<dyn TaskFunction>,
    subspace: Subspace,
    bounds: Bounds,
    /// Which of the bounds' sides were `"initial"` (in the order of `Bounds::trajectories`): a
    /// switch to the task's stack anchors them anew ([`Task::anchor_initial`]).
    initial: [bool; 2],
    /// The offsets of the sides that are [`Bound::Relative`] (the task's value where the stack
    /// began), in the same order; `None` for the others.
    relative: [Option<Vec<f64>>; 2],
    /// See [`crate::TaskSpec::active`].
    active: bool,
    gain: Vec<f64>,
    feed_forward: bool,
    // Per-step buffers.
    full: TaskValue,
    pub(crate) sigma: Vec<f64>,
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
    gamma: Vec<f64>,
    lower_rate: Vec<f64>,
    upper_rate: Vec<f64>,
    pub(crate) crossed: Vec<bool>,
}

impl Task {
    /// Builds the task `spec` for a model with `n` joints; `start` is the state at which
    /// `"initial"` bounds take the task's own value.
    pub(crate) fn build(
        spec: &TaskSpec,
        cx: &BuildContext<'_>,
        start: &TaskContext<'_>,
    ) -> Result<Task, SpgError> {
        let name = spec.name.as_str();
        let (function, subspace) = match &spec.function {
            FunctionSpec::JointPosition(s) => joint_position::build(s, name, cx)?,
            FunctionSpec::CartesianPose(s) => cartesian_pose::build(s, name, cx)?,
            FunctionSpec::JointTorque(s) => joint_torque::build(s, name, cx)?,
            FunctionSpec::Wrench(s) => wrench::build(s, name, cx)?,
            FunctionSpec::Distance(s) => distance::build(s, name, cx)?,
            FunctionSpec::Custom(f) => {
                let function = (f.0)(cx.model);
                let dim = function.dim();
                (function, Subspace::full(dim))
            }
        };
        let full_dim = function.dim();
        if subspace.full_dim() != full_dim {
            return Err(SpgError::task_field(
                name,
                "subspace",
                format!(
                    "S has {} rows, a {} task needs {full_dim}",
                    subspace.full_dim(),
                    function.kind()
                ),
            ));
        }
        let m = subspace.dim();
        let n = cx.model.dof();
        let mut task = Task {
            name: spec.name.clone(),
            kind: spec.function.kind(),
            function,
            subspace,
            // Replaced below, once the task can evaluate its own initial value.
            bounds: Bounds::Lower(Trajectory::Constant(Vec::new())),
            initial: [false; 2],
            relative: [None, None],
            active: spec.active,
            gain: spec.gain.per_row(name, m)?,
            feed_forward: spec.feed_forward,
            full: TaskValue::zeros(full_dim, n),
            sigma: vec![0.0; m],
            lower: vec![0.0; m],
            upper: vec![0.0; m],
            gamma: vec![0.0; m],
            lower_rate: vec![0.0; m],
            upper_rate: vec![0.0; m],
            crossed: vec![false; m],
        };
        if !spec.active && spec.target.is_none() && spec.lower.is_none() && spec.upper.is_none() {
            // An inactive task without bounds: nothing to resolve, nothing ever read.
            task.bounds = Bounds::Lower(Trajectory::Constant(vec![0.0; m]));
            return Ok(task);
        }
        let sides = spec.sides()?;
        let initial_side = |b: &Bound| matches!(b, Bound::Initial);
        task.initial = match &sides {
            Bounds::Equal(a) | Bounds::Lower(a) | Bounds::Upper(a) => [initial_side(a), false],
            Bounds::Range { lower, upper } => [initial_side(lower), initial_side(upper)],
        };
        // The task's value at the start, evaluated only where a bound needs it (a function is
        // evaluated no more often than its bounds ask).
        let needs_start = [&spec.target, &spec.lower, &spec.upper]
            .iter()
            .any(|b| matches!(b, Some(Bound::Initial | Bound::Relative(_))));
        let start_value = if needs_start {
            task.value(start)
        } else {
            Vec::new()
        };
        let relative_side =
            |b: &Bound| matches!(b, Bound::Relative(_)).then(|| start_value.clone());
        task.relative = match &sides {
            Bounds::Equal(a) | Bounds::Lower(a) | Bounds::Upper(a) => [relative_side(a), None],
            Bounds::Range { lower, upper } => [relative_side(lower), relative_side(upper)],
        };
        let resolve = |b: &Bound| -> Trajectory {
            match b {
                Bound::Given(t) | Bound::Relative(t) => t.clone(),
                Bound::Initial => Trajectory::Constant(start_value.clone()),
            }
        };
        let bounds = sides.map(resolve);
        check_bounds(name, &bounds, m)?;
        task.bounds = bounds;
        Ok(task)
    }

    /// Sets the `"initial"` sides of the bounds to the task's value `Sᵀσ` at the state of
    /// `ctx` (a switch to the task's stack: its phase starts where the robot is). In place: no
    /// allocation.
    pub(crate) fn anchor_initial(&mut self, ctx: &TaskContext<'_>) {
        if self.initial == [false; 2] && self.relative.iter().all(Option::is_none) {
            return;
        }
        self.function.evaluate(ctx, &mut self.full);
        let s = self.subspace.matrix();
        for i in 0..s.ncols() {
            self.sigma[i] = s.column(i).dot(&self.full.sigma);
        }
        let sides: [Option<&mut Trajectory>; 2] = match &mut self.bounds {
            Bounds::Equal(a) | Bounds::Lower(a) | Bounds::Upper(a) => [Some(a), None],
            Bounds::Range { lower, upper } => [Some(lower), Some(upper)],
        };
        for (side, initial) in sides.into_iter().zip(self.initial) {
            if let (Some(Trajectory::Constant(v)), true) = (side, initial) {
                v.copy_from_slice(&self.sigma);
            }
        }
        for offset in self.relative.iter_mut().flatten() {
            offset.copy_from_slice(&self.sigma);
        }
    }

    /// `Sᵀσ` at the state of `ctx`.
    fn value(&mut self, ctx: &TaskContext<'_>) -> Vec<f64> {
        self.function.evaluate(ctx, &mut self.full);
        (self.subspace.matrix().transpose() * &self.full.sigma)
            .iter()
            .copied()
            .collect()
    }

    /// The task's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The task's type.
    pub fn kind(&self) -> TaskKind {
        self.kind
    }

    /// Dimension `m` of the task (columns of `S`).
    pub fn dim(&self) -> usize {
        self.subspace.dim()
    }

    /// The subspace `S`.
    pub fn subspace(&self) -> &Subspace {
        &self.subspace
    }

    /// The robot frame the task refers to, if it is a Cartesian or distance task.
    pub fn frame(&self) -> Option<spg_robot::FrameId> {
        self.function.frame()
    }

    /// The resolved bounds (`"initial"` replaced by the value at the start).
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The task's row kind: an inactive task's rows are two-sided without bounds.
    pub fn row_kind(&self) -> RowKind {
        if self.active {
            self.bounds.kind()
        } else {
            RowKind::Range
        }
    }

    /// Whether the task takes part ([`crate::TaskSpec::active`]).
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Evaluates the task at time `t` and writes its projected Jacobian `SᵀA` into `a` (m × n)
    /// and its bounds on `β` into `beta_lower`, `beta_upper` (±∞ on missing sides).
    pub(crate) fn evaluate(
        &mut self,
        t: f64,
        ctx: &TaskContext<'_>,
        mut a: nalgebra::DMatrixViewMut<'_, f64>,
        beta_lower: &mut [f64],
        beta_upper: &mut [f64],
    ) {
        let full = &mut self.full;
        let s = self.subspace.matrix();
        self.function.evaluate(ctx, full);
        a.gemm_tr(1.0, s, &full.jacobian, 0.0);
        let m = s.ncols();
        // σ := Sᵀσ, γ := Sᵀγ, row by row (no temporaries).
        for i in 0..m {
            let col = s.column(i);
            self.sigma[i] = col.dot(&full.sigma);
            self.gamma[i] = col.dot(&full.gamma);
        }
        if !self.active {
            // Evaluated for its σ; its rows are free.
            self.lower.fill(f64::NEG_INFINITY);
            self.upper.fill(f64::INFINITY);
            beta_lower[..m].fill(f64::NEG_INFINITY);
            beta_upper[..m].fill(f64::INFINITY);
            self.crossed.fill(false);
            return;
        }
        let (lower_traj, upper_traj) = match &self.bounds {
            Bounds::Equal(d) => (Some(d), Some(d)),
            Bounds::Range { lower, upper } => (Some(lower), Some(upper)),
            Bounds::Lower(l) => (Some(l), None),
            Bounds::Upper(u) => (None, Some(u)),
        };
        match lower_traj {
            Some(tr) => tr.evaluate(t, &mut self.lower, &mut self.lower_rate),
            None => self.lower.fill(f64::NEG_INFINITY),
        }
        match upper_traj {
            Some(tr) => tr.evaluate(t, &mut self.upper, &mut self.upper_rate),
            None => self.upper.fill(f64::INFINITY),
        }
        // Relative sides: the offset of where the stack began (the first trajectory is the
        // lower side, or the target; a range's second its upper side).
        let (first, second) = match &self.bounds {
            Bounds::Equal(_) => (Some(0), None),
            Bounds::Range { .. } => (Some(0), Some(1)),
            Bounds::Lower(_) => (Some(0), None),
            Bounds::Upper(_) => (None, Some(0)),
        };
        if let Some(off) = first.and_then(|i| self.relative[i].as_ref()) {
            for (v, o) in self.lower.iter_mut().zip(off) {
                *v += o;
            }
            if matches!(self.bounds, Bounds::Equal(_)) {
                self.upper.copy_from_slice(&self.lower);
            }
        }
        if let Some(off) = second.and_then(|i| self.relative[i].as_ref()) {
            for (v, o) in self.upper.iter_mut().zip(off) {
                *v += o;
            }
        }
        let ff = if self.feed_forward { 1.0 } else { 0.0 };
        for i in 0..m {
            let (g, gamma) = (self.gain[i], self.gamma[i]);
            // Λ(σ_b − σ) + γ, and with the feed-forward σ̇_b: ±∞ on a missing side.
            let feedback = |bound: f64| g * (bound - self.sigma[i]) + gamma;
            let feedback_lower = if lower_traj.is_some() {
                feedback(self.lower[i])
            } else {
                f64::NEG_INFINITY
            };
            let feedback_upper = if upper_traj.is_some() {
                feedback(self.upper[i])
            } else {
                f64::INFINITY
            };
            let beta = (
                feedback_lower + ff * self.lower_rate[i],
                feedback_upper + ff * self.upper_rate[i],
            );
            let (lo, hi, crossed) = reconcile(beta, (feedback_lower, feedback_upper));
            beta_lower[i] = lo;
            beta_upper[i] = hi;
            self.crossed[i] = crossed;
        }
    }
}

/// Checks resolved bounds against a task of `m` rows.
fn check_bounds(task: &str, bounds: &Bounds, m: usize) -> Result<(), SpgError> {
    let field = match bounds {
        Bounds::Equal(_) => "target",
        Bounds::Range { .. } | Bounds::Lower(_) => "lower",
        Bounds::Upper(_) => "upper",
    };
    for t in bounds.trajectories() {
        t.validate()
            .map_err(|e| SpgError::task_field(task, field, format!("bounds: {e}")))?;
        if t.dim() != m {
            return Err(SpgError::task_field(
                task,
                field,
                format!("bounds have {} values, the task has {m} rows", t.dim()),
            ));
        }
        if t.is_infinite() {
            return Err(SpgError::task_field(
                task,
                field,
                "an infinite bound: use a one-sided bound instead",
            ));
        }
    }
    if let Bounds::Range {
        lower: Trajectory::Constant(lo),
        upper: Trajectory::Constant(hi),
    } = bounds
        && let Some(i) = (0..m).find(|&i| lo[i] > hi[i])
    {
        return Err(SpgError::task_field(
            task,
            "upper",
            format!(
                "lower bound {} exceeds upper bound {} in row {i}",
                lo[i], hi[i]
            ),
        ));
    }
    Ok(())
}

/// The β-bounds `(β_m, β_M)` of one row as the QP gets them, with the row's feedback-only
/// interval `(Λ(σ_m − σ) + γ, Λ(σ_M − σ) + γ)`: unchanged when `β_m ≤ β_M`; otherwise both at
/// the centre `(β_m + β_M)/2` clamped into the feedback interval (the centre alone when that
/// interval is crossed too). See [`Task`]. Returns `(β_m, β_M, crossed)`. NaN passes through
/// (the solver refuses it).
pub fn reconcile(beta: (f64, f64), feedback: (f64, f64)) -> (f64, f64, bool) {
    let (lower, upper) = beta;
    // Only a strict crossing is reconciled (NaN compares false and passes through).
    if lower.partial_cmp(&upper) != Some(std::cmp::Ordering::Greater) {
        return (lower, upper, false);
    }
    let centre = 0.5 * lower + 0.5 * upper;
    let value = if feedback.0 <= feedback.1 {
        centre.max(feedback.0).min(feedback.1)
    } else {
        centre
    };
    (value, value, true)
}
