//! Cartesian pose task of the *virtual* robot: `σ = x_v = g(q_v)`, `A = J(q_v)` (eq. 6), `γ = 0`.
//!
//! The position rows are the frame's origin in the base frame (m). The orientation rows are the
//! rotation vector `φ = log(R R_refᵀ)` (rad, base frame) from a reference orientation to the
//! current one, so an orientation equality is `σ_d = 0`. Their rows of `A` are the exact
//! derivative of `φ`: `φ̇ = J_l⁻¹(φ) ω` with the angular velocity `ω = J_ω q̇_v` and the inverse
//! left Jacobian of SO(3) ([`rotation_vector_rate`]); at `φ = 0` it is the identity, so for an
//! orientation held at its reference (Table I) the rows are `J_ω`.

use nalgebra::{Matrix3, Matrix6xX, Quaternion, UnitQuaternion, Vector3};
use spg_robot::{FrameId, RobotModel, frame_jacobian};

use super::spec::{Axis, CartesianRows};
use super::{BuildContext, Built, TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;

/// Parameters of a Cartesian pose task.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Spec {
    /// The frame (URDF link); the robot's tip when left out.
    pub frame: Option<String>,
    /// Axes of the task frame (`x y z` translation, `rx ry rz` rotation); all six by default.
    pub axes: Option<Vec<Axis>>,
    /// Roll, pitch, yaw of the task frame from the base (degrees).
    #[cfg_attr(feature = "serde", serde(default))]
    pub task_frame_rpy_deg: [f64; 3],
    /// An explicit `S` instead of axes (6 rows, orthonormal columns).
    pub subspace: Option<Vec<Vec<f64>>>,
    /// The reference of the rotation rows: `"initial"` (default) or a unit quaternion
    /// `[x, y, z, w]` in the base frame.
    pub orientation: Option<OrientationSpec>,
}

/// The reference orientation as specified.
#[derive(Clone, Debug, PartialEq)]
pub enum OrientationSpec {
    /// `"initial"`.
    Named(String),
    /// `[x, y, z, w]`.
    Quaternion([f64; 4]),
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

    /// The reference orientation, checked.
    pub fn reference(&self, task: &str) -> Result<OrientationReference, SpgError> {
        let field = |reason: &str| SpgError::task_field(task, "orientation", reason);
        match &self.orientation {
            None => Ok(OrientationReference::Initial),
            Some(OrientationSpec::Named(n)) if n == "initial" => Ok(OrientationReference::Initial),
            Some(OrientationSpec::Named(other)) => Err(field(&format!(
                "unknown orientation '{other}' (\"initial\" or [x, y, z, w])"
            ))),
            Some(OrientationSpec::Quaternion([x, y, z, w])) => {
                let q = Quaternion::new(*w, *x, *y, *z);
                if (q.norm() - 1.0).abs() < 1e-6 {
                    Ok(OrientationReference::Fixed(UnitQuaternion::new_normalize(
                        q,
                    )))
                } else {
                    Err(field("the quaternion must have unit length"))
                }
            }
        }
    }
}

pub(crate) fn build(spec: &Spec, task: &str, cx: &BuildContext<'_>) -> Result<Built, SpgError> {
    let frame = cx.frame(task, spec.frame.as_deref())?;
    let f = CartesianPose::new(cx.model, frame, spec.reference(task)?)?;
    Ok((Box::new(f), spec.rows().subspace(task)?))
}

/// The orientation the rotation rows are measured from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OrientationReference {
    /// The frame's orientation at the first step (Table I, task 2: `o_init`).
    Initial,
    /// A given orientation in the base frame.
    Fixed(UnitQuaternion<f64>),
}

/// Pose of a frame of the virtual robot.
pub struct CartesianPose {
    frame: FrameId,
    captured: Option<UnitQuaternion<f64>>,
    jacobian: Matrix6xX<f64>,
}

impl CartesianPose {
    /// The pose of the frame (URDF link) `frame`.
    pub fn new(
        model: &RobotModel,
        frame: &str,
        reference: OrientationReference,
    ) -> Result<CartesianPose, SpgError> {
        let id = model.frame_id(frame).ok_or_else(|| {
            SpgError::config("frame", format!("the robot has no frame '{frame}'"))
        })?;
        Ok(CartesianPose {
            frame: id,
            captured: match reference {
                OrientationReference::Fixed(r) => Some(r),
                OrientationReference::Initial => None,
            },
            jacobian: Matrix6xX::zeros(model.dof()),
        })
    }
}

impl TaskFunction for CartesianPose {
    fn kind(&self) -> &'static str {
        "cartesian_pose"
    }

    fn frame(&self) -> Option<FrameId> {
        Some(self.frame)
    }

    fn dim(&self) -> usize {
        6
    }

    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue) {
        let pose = ctx.virtual_data.frame_pose(self.frame);
        let reference = *self.captured.get_or_insert(pose.rotation);
        let error = (pose.rotation * reference.inverse()).scaled_axis();
        out.sigma
            .fixed_rows_mut::<3>(0)
            .copy_from(&pose.translation.vector);
        out.sigma.fixed_rows_mut::<3>(3).copy_from(&error);
        frame_jacobian(ctx.model, ctx.virtual_data, self.frame, &mut self.jacobian)
            .expect("buffer sized for the model");
        out.jacobian.copy_from(&self.jacobian);
        let rate = rotation_vector_rate(&error);
        for j in 0..self.jacobian.ncols() {
            let omega = self.jacobian.fixed_view::<3, 1>(3, j);
            out.jacobian
                .fixed_view_mut::<3, 1>(3, j)
                .copy_from(&(rate * omega));
        }
        out.gamma.fill(0.0);
    }
}

/// The inverse left Jacobian of SO(3), `J_l⁻¹(φ) = I − ½[φ]× + c(θ)[φ]×²` with `θ = |φ|` and
/// `c(θ) = 1/θ² − (1 + cos θ)/(2θ sin θ)`: the map from the angular velocity `ω` of `R` (base
/// frame) to the rate `φ̇` of the rotation vector `φ = log(R R_refᵀ)`. Finite for `θ ≤ π`
/// (`c(π) = 1/π²`); the series `c = 1/12 + θ²/720` is used near 0.
pub fn rotation_vector_rate(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let c = if theta < 1e-3 {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    let k = phi.cross_matrix();
    Matrix3::identity() - 0.5 * k + c * k * k
}
