//! Per-step buffers of a [`RobotModel`] (model vs. data, as Pinocchio separates them).

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::model::{FrameId, RobotModel};

/// Everything that changes with `q`: poses of bodies and frames, joint axes, and the scratch
/// space of the dynamics. Created once per model; the per-step functions only overwrite it.
#[derive(Clone, Debug)]
pub struct RobotData {
    /// The joint vector the poses were last computed for.
    pub(crate) q: Vec<f64>,
    /// Pose of each body's frame in the base frame.
    pub(crate) body_poses: Vec<Isometry3<f64>>,
    /// Each joint's unit axis in the base frame.
    pub(crate) axes: Vec<Vector3<f64>>,
    /// Each joint's origin in the base frame.
    pub(crate) origins: Vec<Vector3<f64>>,
    /// Pose of every frame in the base frame.
    pub(crate) frame_poses: Vec<Isometry3<f64>>,
    /// Composite (subtree) mass per body.
    pub(crate) composite_mass: Vec<f64>,
    /// Composite first moment of mass `Σ m c` per body, base frame.
    pub(crate) composite_moment: Vec<Vector3<f64>>,
    /// Composite rotational inertia about the base origin per body, base axes.
    pub(crate) composite_inertia: Vec<Matrix3<f64>>,
}

impl RobotData {
    /// Buffers for `model`, with the poses of `q = 0` not yet computed.
    pub fn new(model: &RobotModel) -> RobotData {
        let n = model.dof();
        RobotData {
            q: vec![f64::NAN; n],
            body_poses: vec![Isometry3::identity(); n],
            axes: vec![Vector3::zeros(); n],
            origins: vec![Vector3::zeros(); n],
            frame_poses: vec![Isometry3::identity(); model.frames().len()],
            composite_mass: vec![0.0; n],
            composite_moment: vec![Vector3::zeros(); n],
            composite_inertia: vec![Matrix3::zeros(); n],
        }
    }

    /// The joint vector of the last [`crate::forward_kinematics`] call.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Pose of a frame in the base frame, as of the last forward kinematics.
    pub fn frame_pose(&self, frame: FrameId) -> &Isometry3<f64> {
        &self.frame_poses[frame.index()]
    }

    /// Poses of all frames, indexed like [`RobotModel::frames`].
    pub fn frame_poses(&self) -> &[Isometry3<f64>] {
        &self.frame_poses
    }

    /// Pose of the body moved by joint `i`, in the base frame.
    pub fn body_pose(&self, i: usize) -> &Isometry3<f64> {
        &self.body_poses[i]
    }

    /// Unit axis of joint `i` in the base frame.
    pub fn joint_axis(&self, i: usize) -> &Vector3<f64> {
        &self.axes[i]
    }

    /// Origin of joint `i` in the base frame.
    pub fn joint_origin(&self, i: usize) -> &Vector3<f64> {
        &self.origins[i]
    }
}
