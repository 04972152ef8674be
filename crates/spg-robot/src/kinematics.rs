//! Forward kinematics and geometric Jacobians (paper eqs. 2–3).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::Jacobian;
use crate::data::RobotData;
use crate::error::ModelError;
use crate::model::{FrameId, FrameParent, JointKind, RobotModel};

/// Computes the pose of every body and frame, and the joint axes, at `q`. Allocates nothing.
pub fn forward_kinematics(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
) -> Result<(), ModelError> {
    model.check_joint_vector("joint vector q", q)?;
    let mut parent = Isometry3::identity();
    for (i, joint) in model.joints.iter().enumerate() {
        let frame = parent * joint.origin;
        let axis_local = joint.axis.into_inner();
        let motion = match joint.kind {
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&joint.axis, q[i]),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(axis_local * q[i]),
                UnitQuaternion::identity(),
            ),
        };
        data.axes[i] = frame.rotation * axis_local;
        data.origins[i] = frame.translation.vector;
        parent = frame * motion;
        data.body_poses[i] = parent;
    }
    for (pose, frame) in data.frame_poses.iter_mut().zip(&model.frames) {
        *pose = match frame.parent {
            FrameParent::Base => frame.offset,
            FrameParent::Body(b) => data.body_poses[b] * frame.offset,
        };
    }
    data.q.copy_from_slice(q);
    Ok(())
}

/// Writes the geometric Jacobian of `frame`'s origin, in the base frame, into `jacobian`
/// (6 × n: rows 0–2 the linear velocity of the origin, rows 3–5 the angular velocity).
///
/// Uses the poses of the last [`forward_kinematics`]. Allocates nothing.
pub fn frame_jacobian(
    model: &RobotModel,
    data: &RobotData,
    frame: FrameId,
    jacobian: &mut Jacobian,
) -> Result<(), ModelError> {
    let n = model.dof();
    if jacobian.ncols() != n {
        return Err(ModelError::Dimension {
            what: "Jacobian columns",
            expected: n,
            got: jacobian.ncols(),
        });
    }
    let moved_by = match model.frames[frame.index()].parent {
        FrameParent::Base => 0,
        FrameParent::Body(b) => b + 1,
    };
    let p = data.frame_poses[frame.index()].translation.vector;
    for j in 0..n {
        let mut col = jacobian.column_mut(j);
        if j >= moved_by {
            col.fill(0.0);
            continue;
        }
        let z = data.axes[j];
        let (linear, angular) = match model.joints[j].kind {
            JointKind::Prismatic => (z, Vector3::zeros()),
            _ => (z.cross(&(p - data.origins[j])), z),
        };
        col.fixed_rows_mut::<3>(0).copy_from(&linear);
        col.fixed_rows_mut::<3>(3).copy_from(&angular);
    }
    Ok(())
}
