//! Static wrench task: `σ = h_s = J(q)⁺ᵀ K(q_v − q)` (Sec. III-B), `A = J⁺ᵀK` (eq. 8),
//! `γ = J⁺ᵀK q̇` (eq. 7). `J` is the Jacobian of the *physical* robot at the task frame, `J⁺ᵀ` its
//! damped transpose pseudoinverse ([`spg_robot::PinvDamping`]); the `J̇⁺ᵀ` term is neglected as in
//! the paper. Rows 0–2 are the force (N), rows 3–5 the moment (Nm) the robot's springs exert on the
//! environment at the frame's origin, in base-frame axes.

use nalgebra::Matrix6xX;
use spg_robot::{
    FrameId, PinvDamping, PinvInfo, RobotModel, frame_jacobian, jacobian_transpose_pinv,
};

use super::{TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;

/// The static interaction wrench at a frame.
pub struct Wrench {
    frame: FrameId,
    damping: PinvDamping,
    jacobian: Matrix6xX<f64>,
    pinv: Matrix6xX<f64>,
    last: Option<PinvInfo>,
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
            jacobian: Matrix6xX::zeros(model.dof()),
            pinv: Matrix6xX::zeros(model.dof()),
            last: None,
        })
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

    fn dim(&self) -> usize {
        6
    }

    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue) {
        frame_jacobian(ctx.model, ctx.physical_data, self.frame, &mut self.jacobian)
            .expect("buffer sized for the model");
        self.last = Some(jacobian_transpose_pinv(
            &self.jacobian,
            self.damping,
            &mut self.pinv,
        ));
        out.sigma.fill(0.0);
        out.gamma.fill(0.0);
        for j in 0..ctx.q.len() {
            let k = ctx.stiffness[j];
            let col = self.pinv.column(j);
            out.jacobian.column_mut(j).copy_from(&(col * k));
            out.sigma.axpy(k * (ctx.q_v[j] - ctx.q[j]), &col, 1.0);
            out.gamma.axpy(k * ctx.qdot[j], &col, 1.0);
        }
    }
}
