//! Cartesian pose task of the *virtual* robot: `σ = x_v = g(q_v)`, `A = J(q_v)` (eq. 6), `γ = 0`.
//!
//! The position rows are the frame's origin in the base frame (m). The orientation rows are the
//! rotation vector `log(R R_refᵀ)` (rad, base frame) from a reference orientation to the current
//! one, so an orientation equality is `σ_d = 0` and its error rate is the angular velocity.

use nalgebra::{Matrix6xX, UnitQuaternion};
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
        out.gamma.fill(0.0);
    }
}
