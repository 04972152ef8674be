//! Tasks: a *function* `(σ, A, γ)` of the robot state (one module per task type) and its
//! *dynamics* — subspace `S`, bounds `σ_m ≤ σ ≤ σ_M` with feed-forward, and gain `Λ`.
//!
//! | task | σ | A | γ(q̇) | module |
//! |---|---|---|---|---|
//! | joint position | `q_v` | `I_n` (eq. 5) | 0 | [`joint_position`] |
//! | Cartesian pose | `x_v = g(q_v)` | `J(q_v)` (eq. 6) | 0 | [`cartesian_pose`] |
//! | joint torque | `τ_s = K(q_v − q)` | `K` | `K q̇` | [`joint_torque`] |
//! | wrench | `h_s = J(q)⁺ᵀ K(q_v − q)` | `J⁺ᵀK` (eq. 8) | `J⁺ᵀK q̇` (eq. 7) | [`wrench`] |
//!
//! Adding a task type means adding one module with a [`TaskFunction`].

pub mod cartesian_pose;
pub mod joint_position;
pub mod joint_torque;
pub mod wrench;

use nalgebra::{DMatrix, DVector};
use spg_robot::{RobotData, RobotModel};

use crate::error::SpgError;
use crate::subspace::Subspace;
use crate::trajectory::Trajectory;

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
    fn zeros(dim: usize, n: usize) -> TaskValue {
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
    /// Writes `σ`, `A`, `γ` into `out`.
    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue);
}

/// The bounds of a task (in the subspace's coordinates).
#[derive(Clone, Debug, PartialEq)]
pub enum Bounds {
    /// Equality `σ = σ_d(t)` (`σ_m = σ_M`).
    Equal(Trajectory),
    /// `σ_m(t) ≤ σ ≤ σ_M(t)`.
    Range {
        /// `σ_m`.
        lower: Trajectory,
        /// `σ_M`.
        upper: Trajectory,
    },
    /// `σ_m(t) ≤ σ` only.
    Lower(Trajectory),
    /// `σ ≤ σ_M(t)` only.
    Upper(Trajectory),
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

impl Bounds {
    fn kind(&self) -> RowKind {
        match self {
            Bounds::Equal(_) => RowKind::Equality,
            Bounds::Range { .. } => RowKind::Range,
            Bounds::Lower(_) => RowKind::LowerOnly,
            Bounds::Upper(_) => RowKind::UpperOnly,
        }
    }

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
    function: Box<dyn TaskFunction>,
    subspace: Option<Subspace>,
    bounds: Bounds,
    gain: Vec<f64>,
    feed_forward: bool,
    // Per-step buffers, sized at validation.
    full: Option<TaskValue>,
    pub(crate) sigma: Vec<f64>,
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
    gamma: Vec<f64>,
    lower_rate: Vec<f64>,
    upper_rate: Vec<f64>,
    pub(crate) crossed: Vec<bool>,
}

impl Task {
    /// A task from a function and bounds; `S = I` and `Λ = 1` until set.
    pub fn new(name: impl Into<String>, function: Box<dyn TaskFunction>, bounds: Bounds) -> Task {
        Task {
            name: name.into(),
            function,
            subspace: None,
            bounds,
            gain: vec![1.0],
            feed_forward: true,
            full: None,
            sigma: Vec::new(),
            lower: Vec::new(),
            upper: Vec::new(),
            gamma: Vec::new(),
            lower_rate: Vec::new(),
            upper_rate: Vec::new(),
            crossed: Vec::new(),
        }
    }

    /// Sets the subspace `S`.
    pub fn with_subspace(mut self, subspace: Subspace) -> Task {
        self.subspace = Some(subspace);
        self
    }

    /// Sets the gain `Λ`: one value per row, or one value for all rows.
    pub fn with_gain(mut self, gain: Vec<f64>) -> Task {
        self.gain = gain;
        self
    }

    /// Switches the bounds' feed-forward on (default) or off.
    pub fn with_feed_forward(mut self, on: bool) -> Task {
        self.feed_forward = on;
        self
    }

    /// The task's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The function's type name.
    pub fn kind(&self) -> &'static str {
        self.function.kind()
    }

    /// Dimension `m` of the task (columns of `S`).
    pub fn dim(&self) -> usize {
        self.subspace
            .as_ref()
            .map_or(self.function.dim(), Subspace::dim)
    }

    /// The task's row kind.
    pub fn row_kind(&self) -> RowKind {
        self.bounds.kind()
    }

    /// Checks dimensions against a model with `n` joints and sizes the buffers.
    pub(crate) fn prepare(&mut self, n: usize) -> Result<(), SpgError> {
        let full_dim = self.function.dim();
        let subspace = self
            .subspace
            .get_or_insert_with(|| Subspace::full(full_dim));
        if subspace.full_dim() != full_dim {
            return Err(SpgError::task(
                &self.name,
                format!(
                    "S has {} rows, a {} task needs {full_dim}",
                    subspace.full_dim(),
                    self.function.kind()
                ),
            ));
        }
        let m = subspace.dim();
        for t in self.bounds.trajectories() {
            t.validate()
                .map_err(|e| SpgError::task(&self.name, format!("bounds: {e}")))?;
            if t.dim() != m {
                return Err(SpgError::task(
                    &self.name,
                    format!("bounds have {} values, the task has {m} rows", t.dim()),
                ));
            }
            if t.is_infinite() {
                return Err(SpgError::task(
                    &self.name,
                    "an infinite bound: use a one-sided bound instead",
                ));
            }
        }
        if let Bounds::Range {
            lower: Trajectory::Constant(lo),
            upper: Trajectory::Constant(hi),
        } = &self.bounds
            && let Some(i) = (0..m).find(|&i| lo[i] > hi[i])
        {
            return Err(SpgError::task(
                &self.name,
                format!(
                    "lower bound {} exceeds upper bound {} in row {i}",
                    lo[i], hi[i]
                ),
            ));
        }
        if self.gain.len() == 1 {
            self.gain = vec![self.gain[0]; m];
        }
        if self.gain.len() != m {
            return Err(SpgError::task(
                &self.name,
                format!("gain has {} values, the task has {m} rows", self.gain.len()),
            ));
        }
        if let Some(g) = self.gain.iter().find(|g| !(g.is_finite() && **g >= 0.0)) {
            return Err(SpgError::task(
                &self.name,
                format!("gain {g} must be finite and non-negative"),
            ));
        }
        self.full = Some(TaskValue::zeros(full_dim, n));
        for buf in [
            &mut self.sigma,
            &mut self.lower,
            &mut self.upper,
            &mut self.gamma,
            &mut self.lower_rate,
            &mut self.upper_rate,
        ] {
            *buf = vec![0.0; m];
        }
        self.crossed = vec![false; m];
        Ok(())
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
        let full = self.full.as_mut().expect("prepared before use");
        let s = self
            .subspace
            .as_ref()
            .expect("prepared before use")
            .matrix();
        self.function.evaluate(ctx, full);
        a.gemm_tr(1.0, s, &full.jacobian, 0.0);
        let m = s.ncols();
        // σ := Sᵀσ, γ := Sᵀγ, row by row (no temporaries).
        for i in 0..m {
            let col = s.column(i);
            self.sigma[i] = col.dot(&full.sigma);
            self.gamma[i] = col.dot(&full.gamma);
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
