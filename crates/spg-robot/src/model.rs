//! The constant description of a serial chain: joints, rigid bodies, named frames.

use nalgebra::{Isometry3, Matrix3, Unit, Vector3};

use crate::error::ModelError;

/// How an actuated joint moves its child body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis, without position limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

impl JointKind {
    /// Whether the joint rotates (revolute or continuous).
    pub fn is_rotational(self) -> bool {
        !matches!(self, JointKind::Prismatic)
    }
}

/// Joint limits as given in the URDF `<limit>` element.
///
/// Position limits of continuous joints are infinite. A velocity or effort limit written as 0
/// (or left out) means "not limited" and is stored as `f64::INFINITY`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s), symmetric.
    pub velocity: f64,
    /// Effort limit (Nm or N), symmetric.
    pub effort: f64,
}

/// One actuated joint of the chain.
#[derive(Clone, Debug)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// The URDF name of the link it moves.
    pub child_link: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Pose of the joint frame in the frame of the previous body (the base for the first joint),
    /// all fixed joints in between folded in.
    pub origin: Isometry3<f64>,
    /// Position, velocity and effort limits.
    pub limits: JointLimits,
}

/// Mass properties of a rigid body, in the body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in body-frame axes (kg m²).
    pub rotational: Matrix3<f64>,
}

impl Inertia {
    /// Combines two sets of mass properties expressed in the same frame (parallel-axis theorem).
    pub fn combine(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia {
                mass: 0.0,
                com: Vector3::zeros(),
                rotational: Matrix3::zeros(),
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shifted = |i: &Inertia| {
            let d = i.com - com;
            i.rotational + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Inertia {
            mass,
            com,
            rotational: shifted(self) + shifted(other),
        }
    }

    /// The same mass properties seen from a frame in which the current one has pose `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Inertia {
        let r = pose.rotation.to_rotation_matrix();
        Inertia {
            mass: self.mass,
            com: pose * nalgebra::Point3::from(self.com) - nalgebra::Point3::origin(),
            rotational: r.matrix() * self.rotational * r.matrix().transpose(),
        }
    }
}

/// The rigid body moved by one actuated joint: the joint's child link and every link rigidly
/// attached to it by fixed joints.
#[derive(Clone, Debug)]
pub struct Body {
    /// The links lumped into this body, the joint's child link first.
    pub links: Vec<String>,
    /// Lumped mass properties, `None` when no link of the body has a positive mass.
    pub inertia: Option<Inertia>,
}

/// Index of a named frame of a [`RobotModel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameId(pub(crate) usize);

impl FrameId {
    /// The index into [`RobotModel::frames`] and [`crate::RobotData::frame_poses`].
    pub fn index(self) -> usize {
        self.0
    }
}

/// What a frame is rigidly attached to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameParent {
    /// The base link (does not move).
    Base,
    /// The body moved by the joint with this index.
    Body(usize),
}

/// A named frame: a URDF link on the chain or hung below it by fixed joints.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The URDF link name.
    pub name: String,
    /// The body it moves with.
    pub parent: FrameParent,
    /// Its pose in the parent body's frame.
    pub offset: Isometry3<f64>,
}

/// A primitive shape, centred at its frame's origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Geometry {
    /// A box with these side lengths (m).
    Box {
        /// Side lengths along x, y, z.
        size: Vector3<f64>,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A capsule along z: a cylinder of `length` with hemispheres on its ends.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
}

/// A collision primitive of a frame's URDF link (`<collision>`; meshes are not read).
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    /// The frame (link) it belongs to.
    pub frame: FrameId,
    /// Its pose in the frame.
    pub origin: Isometry3<f64>,
    /// Its shape.
    pub geometry: Geometry,
}

/// A serial chain from a base link to a tip link, read from a URDF.
///
/// Constant after construction; per-step results live in [`crate::RobotData`].
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub(crate) name: String,
    pub(crate) joints: Vec<Joint>,
    pub(crate) bodies: Vec<Body>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) base: FrameId,
    pub(crate) tip: FrameId,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) collisions: Vec<Collision>,
}

impl RobotModel {
    /// The collision primitives of the chain's frames.
    pub fn collisions(&self) -> &[Collision] {
        &self.collisions
    }

    /// The URDF robot name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of actuated joints `n`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The actuated joints from base to tip.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The moving bodies, `bodies()[i]` moved by `joints()[i]`.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Every named frame: the chain's links and the fixed frames hung below them.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The base link's frame (identity pose).
    pub fn base_frame(&self) -> FrameId {
        self.base
    }

    /// The tip link's frame.
    pub fn tip_frame(&self) -> FrameId {
        self.tip
    }

    /// The frame of the link with this URDF name, if the model has one.
    pub fn frame_id(&self, link: &str) -> Option<FrameId> {
        self.frames.iter().position(|f| f.name == link).map(FrameId)
    }

    /// The frame with this id.
    pub fn frame(&self, id: FrameId) -> &Frame {
        &self.frames[id.0]
    }

    /// Gravity acceleration in the base frame (default `(0, 0, −9.81)` m/s²).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Sets the gravity acceleration in the base frame.
    pub fn set_gravity(&mut self, gravity: Vector3<f64>) {
        self.gravity = gravity;
    }

    /// Checks that every moving body has mass, as the mass matrix and gravity torque need.
    pub fn check_dynamics(&self) -> Result<(), ModelError> {
        for (joint, body) in self.joints.iter().zip(&self.bodies) {
            if body.inertia.is_none() {
                return Err(ModelError::MissingInertial {
                    link: body.links[0].clone(),
                    joint: joint.name.clone(),
                });
            }
        }
        Ok(())
    }

    /// Lower position limits, one per joint.
    pub fn lower_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.lower).collect()
    }

    /// Upper position limits, one per joint.
    pub fn upper_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.upper).collect()
    }

    /// Checks a joint vector's length and that its values are finite.
    pub fn check_joint_vector(&self, what: &'static str, q: &[f64]) -> Result<(), ModelError> {
        if q.len() != self.dof() {
            return Err(ModelError::Dimension {
                what,
                expected: self.dof(),
                got: q.len(),
            });
        }
        match q.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(ModelError::NonFinite {
                what,
                index,
                value: q[index],
            }),
            None => Ok(()),
        }
    }
}
