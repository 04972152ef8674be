//! Joint position task: `σ = q_v`, `A = I_n` (eq. 5), `γ = 0`.

use super::spec::JointRows;
use super::{BuildContext, Built, TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;

/// Parameters: the joints (rows) the task acts on.
pub type Spec = JointRows;

pub(crate) fn build(spec: &Spec, task: &str, cx: &BuildContext<'_>) -> Result<Built, SpgError> {
    let n = cx.model.dof();
    Ok((Box::new(JointPosition::new(n)), spec.subspace(task, n)?))
}

/// The virtual joint positions.
pub struct JointPosition {
    n: usize,
}

impl JointPosition {
    /// For a robot with `n` joints.
    pub fn new(n: usize) -> JointPosition {
        JointPosition { n }
    }
}

impl TaskFunction for JointPosition {
    fn kind(&self) -> &'static str {
        "joint_position"
    }

    fn dim(&self) -> usize {
        self.n
    }

    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue) {
        out.sigma.as_mut_slice().copy_from_slice(ctx.q_v);
        out.jacobian.fill_with_identity();
        out.gamma.fill(0.0);
    }
}
