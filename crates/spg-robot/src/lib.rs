//! The robot model of spg-workbench: a serial kinematic chain read from a URDF (with its links'
//! collision primitives), with forward kinematics, geometric Jacobians, the damped pseudoinverse
//! of `Jᵀ` used for the static wrench `h_s = J⁺ᵀ τ` (paper eq. 4) and its dynamically consistent
//! counterpart, the joint-space mass matrix `M(q)`, the gravity torque `g(q)` and the damping for
//! a damping ratio.
//!
//! The model ([`RobotModel`]) is constant after loading; every per-step result is written into a
//! [`RobotData`] (or a caller-owned matrix), so that a control loop allocates nothing after start-up.
//!
//! This crate must depend on nothing but `nalgebra` and `urdf-rs`: the set-point generator and the
//! simulator both stand on it, and a real robot must be drivable without the simulator or the
//! recorder in its dependency tree.

mod data;
mod dynamics;
mod error;
mod kinematics;
mod model;
mod pinv;
mod urdf;

pub use data::RobotData;
pub use dynamics::{
    damping_for_ratio, free_joint_inertia, gravity_torque, mass_matrix, potential_energy,
    tip_effective_mass,
};
pub use error::ModelError;
pub use kinematics::{forward_kinematics, frame_jacobian};
pub use model::{
    Body, Collision, Frame, FrameId, FrameParent, Geometry, Inertia, Joint, JointKind, JointLimits,
    RobotModel,
};
pub use pinv::{PinvDamping, PinvInfo, dynamically_consistent_pinv, jacobian_transpose_pinv};

/// The Jacobian type: 6 rows (linear velocity first, then angular), one column per joint.
pub type Jacobian = nalgebra::Matrix6xX<f64>;

/// The URDF crate this model reads, re-exported so that users share one `urdf_rs::Robot`.
pub use urdf::read_urdf;
pub use urdf_rs;
