//! Cartesian pose task of the *virtual* robot: `σ = x_v = g(q_v)`, `A = J(q_v)` (eq. 6), `γ = 0`.
//!
//! The position rows are the frame's origin in the base frame (m). The orientation rows are the
//! rotation vector `φ = log(R R_refᵀ)` (rad, base frame) from a reference orientation to the
//! current one, so an orientation equality is `σ_d = 0`. Their rows of `A` are the exact
//! derivative of `φ`: `φ̇ = J_l⁻¹(φ) ω` with the angular velocity `ω = J_ω q̇_v` and the inverse
//! left Jacobian of SO(3) ([`rotation_vector_rate`]); at `φ = 0` it is the identity, so for an
//! orientation held at its reference (Table I) the rows are `J_ω`.

use nalgebra::{Matrix3, Matrix6xX, UnitQuaternion, Vector3};
use spg_robot::{FrameId, RobotModel, frame_jacobian};

use super::{TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;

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

    /// The reference orientation in use (`None` before the first step for `Initial`).
    pub fn reference(&self) -> Option<UnitQuaternion<f64>> {
        self.captured
    }
}

impl TaskFunction for CartesianPose {
    fn kind(&self) -> &'static str {
        "cartesian_pose"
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
