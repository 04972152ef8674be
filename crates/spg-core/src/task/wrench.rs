//! Static wrench task: `σ = h_s = J(q)⁺ᵀ K(q_v − q)` (Sec. III-B), `A = J⁺ᵀK` (eq. 8),
//! `γ = J⁺ᵀK q̇` (eq. 7). `J` is the Jacobian of the *physical* robot at the task frame, `J⁺ᵀ` a
//! generalised inverse of `Jᵀ` ([`Pseudoinverse`]); the `J̇⁺ᵀ` term is neglected as in the paper.
//! Rows 0–2 are the force (N), rows 3–5 the moment (Nm) the robot's springs exert on the
//! environment at the frame's origin, in base-frame axes.

use nalgebra::{DMatrix, Matrix6xX};
use spg_robot::{
    FrameId, PinvDamping, PinvInfo, RobotData, RobotModel, dynamically_consistent_pinv,
    forward_kinematics, frame_jacobian, jacobian_transpose_pinv, mass_matrix,
};

use super::spec::{Axis, CartesianRows};
use super::{BuildContext, Built, TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;

/// Which generalised inverse of `Jᵀ` maps the spring torques to the wrench.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Pseudoinverse {
    /// The damped Moore–Penrose pseudoinverse `J⁺ᵀ = (J Jᵀ)⁻¹ J` (the paper's choice).
    #[default]
    MoorePenrose,
    /// Khatib's dynamically consistent inverse `(J M⁻¹ Jᵀ)⁻¹ J M⁻¹`, with `M(q)` from the URDF
    /// inertials ([`spg_robot::dynamically_consistent_pinv`]), damped the same way.
    DynamicallyConsistent,
}

/// Parameters of a wrench task.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Spec {
    /// The frame (URDF link) the wrench acts at; the robot's tip when left out.
    pub frame: Option<String>,
    /// Axes of the task frame (`x y z` force, `rx ry rz` moment); all six by default.
    pub axes: Option<Vec<Axis>>,
    /// Roll, pitch, yaw of the task frame from the base (degrees).
    #[cfg_attr(feature = "serde", serde(default))]
    pub task_frame_rpy_deg: [f64; 3],
    /// An explicit `S` instead of axes (6 rows, orthonormal columns).
    pub subspace: Option<Vec<Vec<f64>>>,
    /// The generalised inverse (default `moore_penrose`).
    #[cfg_attr(feature = "serde", serde(default))]
    pub pseudoinverse: Pseudoinverse,
}

impl Spec {
    /// The rows: the axes of the task frame, or the explicit `S`.
    pub fn rows(&self) -> CartesianRows {
        CartesianRows {
            axes: self.axes.clone(),
            task_frame_rpy_deg: self.task_frame_rpy_deg,
            subspace: self.subspace.clone(),
        }
    }
}

pub(crate) fn build(spec: &Spec, task: &str, cx: &BuildContext<'_>) -> Result<Built, SpgError> {
    let frame = cx.frame(task, spec.frame.as_deref())?;
    if spec.pseudoinverse == Pseudoinverse::DynamicallyConsistent {
        cx.model
            .check_dynamics()
            .map_err(|e| SpgError::task_field(task, "pseudoinverse", e.to_string()))?;
    }
    let f = Wrench::new(cx.model, frame, PinvDamping::default())?
        .with_pseudoinverse(spec.pseudoinverse, cx.model);
    Ok((Box::new(f), spec.rows().subspace(task)?))
}

/// Buffers of the dynamically consistent inverse.
struct Inertial {
    data: RobotData,
    mass: DMatrix<f64>,
    scratch: Matrix6xX<f64>,
}

/// The static interaction wrench at a frame.
pub struct Wrench {
    frame: FrameId,
    damping: PinvDamping,
    inertial: Option<Inertial>,
    jacobian: Matrix6xX<f64>,
    pinv: Matrix6xX<f64>,
    last: Option<PinvInfo>,
    /// Whether it takes out what the joints' motion takes of the springs' torque where the
    /// configuration asks for it ([`crate::JointFriction::compensate_above`]).
    compensate: bool,
}

impl Wrench {
    /// The wrench at the frame (URDF link) `frame`.
    pub fn new(model: &RobotModel, frame: &str, damping: PinvDamping) -> Result<Wrench, SpgError> {
        let id = model.frame_id(frame).ok_or_else(|| {
            SpgError::config("frame", format!("the robot has no frame '{frame}'"))
        })?;
        Ok(Wrench {
            frame: id,
            damping,
            inertial: None,
            jacobian: Matrix6xX::zeros(model.dof()),
            pinv: Matrix6xX::zeros(model.dof()),
            last: None,
            compensate: false,
        })
    }

    /// The estimate the monitors read: with compensation on, it takes out the moving joints'
    /// friction and the IFC's damper `D q̇` from the springs' torque. A wrench task's estimate
    /// stays the paper's (its σ continuous where a joint reverses; the compensation's sign is
    /// not).
    pub fn compensated(mut self) -> Wrench {
        self.compensate = true;
        self
    }

    /// Uses the given generalised inverse (the model must have inertials for the dynamically
    /// consistent one).
    pub fn with_pseudoinverse(mut self, p: Pseudoinverse, model: &RobotModel) -> Wrench {
        let n = model.dof();
        self.inertial = (p == Pseudoinverse::DynamicallyConsistent).then(|| Inertial {
            data: RobotData::new(model),
            mass: DMatrix::zeros(n, n),
            scratch: Matrix6xX::zeros(n),
        });
        self
    }

    /// The band the joints' friction can hide in the last evaluation's `h_s`, per row (N, Nm):
    /// `Σ_j |(J⁺ᵀ)_rj| τ_f,j` with `τ_f,j` joint j's friction bound at its speed `qdot[j]`
    /// ([`crate::JointFriction`]) — none for a joint a compensating estimate takes it out of.
    pub fn friction_band(&self, friction: &crate::JointFriction, qdot: &[f64], out: &mut [f64; 6]) {
        *out = [0.0; 6];
        for (j, &v) in qdot.iter().enumerate() {
            let compensated = self.compensate && friction.compensation(j, v).is_some();
            let torque = if compensated {
                0.0
            } else {
                friction.bound(j, v)
            };
            if torque == 0.0 {
                continue;
            }
            for (r, o) in out.iter_mut().enumerate() {
                *o += self.pinv[(r, j)].abs() * torque;
            }
        }
    }

    /// What the pseudoinverse saw at the last evaluation (smallest singular value, damping).
    pub fn last_pinv(&self) -> Option<PinvInfo> {
        self.last
    }
}

impl TaskFunction for Wrench {
    fn kind(&self) -> &'static str {
        "wrench"
    }

    fn frame(&self) -> Option<FrameId> {
        Some(self.frame)
    }

    fn dim(&self) -> usize {
        6
    }

    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue) {
        frame_jacobian(ctx.model, ctx.physical_data, self.frame, &mut self.jacobian)
            .expect("buffer sized for the model");
        self.last = match &mut self.inertial {
            None => Some(jacobian_transpose_pinv(
                &self.jacobian,
                self.damping,
                &mut self.pinv,
            )),
            Some(b) => {
                forward_kinematics(ctx.model, &mut b.data, ctx.q).expect("q is checked");
                mass_matrix(ctx.model, &mut b.data, &mut b.mass).expect("inertials are checked");
                // A mass matrix that is not positive definite leaves no estimate: zero.
                dynamically_consistent_pinv(
                    &self.jacobian,
                    &mut b.mass,
                    self.damping,
                    &mut b.scratch,
                    &mut self.pinv,
                )
                .inspect_err(|_| self.pinv.fill(0.0))
                .ok()
            }
        };
        out.sigma.fill(0.0);
        out.gamma.fill(0.0);
        for j in 0..ctx.q.len() {
            let k = ctx.stiffness[j];
            let col = self.pinv.column(j);
            out.jacobian.column_mut(j).copy_from(&(col * k));
            // The spring torque, less (with compensation on) what the joint's motion takes of it:
            // its friction and the IFC's damper `D q̇` (the paper's estimate keeps both in).
            let mut torque = k * (ctx.q_v[j] - ctx.q[j]);
            if self.compensate && ctx.friction.compensate_above.is_some() {
                torque -= ctx.friction.compensation(j, ctx.qdot[j]).unwrap_or(0.0)
                    + ctx.damping[j] * ctx.qdot[j];
            }
            out.sigma.axpy(torque, &col, 1.0);
            out.gamma.axpy(k * ctx.qdot[j], &col, 1.0);
        }
    }
}
