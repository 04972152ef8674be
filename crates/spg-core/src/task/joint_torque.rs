//! Static joint torque task: `σ = τ_s = K(q_v − q)`, `A = K`, `γ = K q̇` (Sec. III-C: the
//! compensated differential torque `β_τ = τ̇_s + K q̇ = K q̇_v`).

use super::spec::JointRows;
use super::{BuildContext, Built, TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;

/// Parameters: the joints (rows) the task acts on.
pub type Spec = JointRows;

pub(crate) fn build(spec: &Spec, task: &str, cx: &BuildContext<'_>) -> Result<Built, SpgError> {
    let n = cx.model.dof();
    Ok((Box::new(JointTorque::new(n)), spec.subspace(task, n)?))
}

/// The static interaction torques of the IFC springs.
pub struct JointTorque {
    n: usize,
}

impl JointTorque {
    /// For a robot with `n` joints.
    pub fn new(n: usize) -> JointTorque {
        JointTorque { n }
    }
}

impl TaskFunction for JointTorque {
    fn kind(&self) -> &'static str {
        "joint_torque"
    }

    fn dim(&self) -> usize {
        self.n
    }

    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue) {
        out.jacobian.fill(0.0);
        for i in 0..self.n {
            let k = ctx.stiffness[i];
            out.sigma[i] = k * (ctx.q_v[i] - ctx.q[i]);
            out.jacobian[(i, i)] = k;
            out.gamma[i] = k * ctx.qdot[i];
        }
    }
}
