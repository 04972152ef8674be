//! Building a [`RobotModel`] from a URDF: chain extraction, fixed-joint folding, inertia lumping.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use urdf_rs::{JointType, Robot};

use crate::error::ModelError;
use crate::model::{
    Body, Collision, Frame, FrameId, FrameParent, Geometry, Inertia, Joint, JointKind, JointLimits,
    RobotModel,
};

/// Reads and parses a URDF file; errors name the file.
pub fn read_urdf(path: impl AsRef<Path>) -> Result<Robot, ModelError> {
    let path = path.as_ref();
    // urdf-rs reports a missing file with a bare io message; name the file ourselves.
    let text = std::fs::read_to_string(path).map_err(|e| ModelError::Urdf {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    urdf_rs::read_from_string(&text).map_err(|e| ModelError::Urdf {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

impl RobotModel {
    /// Reads a URDF file and builds the chain from `base` to `tip`.
    pub fn from_urdf_file(
        path: impl AsRef<Path>,
        base: &str,
        tip: &str,
    ) -> Result<RobotModel, ModelError> {
        RobotModel::from_urdf(&read_urdf(path)?, base, tip)
    }

    /// Parses URDF text and builds the chain from `base` to `tip`.
    pub fn from_urdf_str(urdf: &str, base: &str, tip: &str) -> Result<RobotModel, ModelError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| ModelError::Urdf {
            path: PathBuf::from("<string>"),
            message: e.to_string(),
        })?;
        RobotModel::from_urdf(&robot, base, tip)
    }

    /// Builds the chain from `base` to `tip` of a parsed URDF.
    ///
    /// Fixed joints on the chain are folded into the next actuated joint's origin; links hung
    /// below chain links by fixed joints become frames of the body they are attached to and
    /// contribute their inertials to it. Branches attached by moving joints are ignored.
    pub fn from_urdf(robot: &Robot, base: &str, tip: &str) -> Result<RobotModel, ModelError> {
        let links: HashMap<&str, &urdf_rs::Link> =
            robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        for (link, role) in [(base, "base"), (tip, "tip")] {
            if !links.contains_key(link) {
                return Err(ModelError::UnknownLink {
                    robot: robot.name.clone(),
                    link: link.to_string(),
                    role,
                });
            }
        }
        let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for joint in &robot.joints {
            if parent_joint.insert(&joint.child.link, joint).is_some() {
                return Err(ModelError::NotATree {
                    link: joint.child.link.clone(),
                });
            }
        }

        // Walk up from the tip to the base.
        let mut path: Vec<&urdf_rs::Joint> = Vec::new();
        let mut link = tip;
        while link != base {
            match parent_joint.get(link) {
                Some(joint) if path.len() <= robot.joints.len() => {
                    path.push(joint);
                    link = &joint.parent.link;
                }
                _ => {
                    return Err(ModelError::TipNotBelowBase {
                        robot: robot.name.clone(),
                        base: base.to_string(),
                        tip: tip.to_string(),
                    });
                }
            }
        }
        path.reverse();

        let mut builder = ChainBuilder::default();
        builder.add_frame(base, FrameParent::Base, Isometry3::identity());
        // Pose of the current link in the frame of the current body.
        let mut link_in_body = Isometry3::identity();
        for joint in path {
            check_finite_pose(&joint.name, &joint.origin)?;
            let origin = link_in_body * pose(&joint.origin);
            let child = joint.child.link.as_str();
            match joint_kind(joint)? {
                None => {
                    link_in_body = origin;
                    let parent = builder.current_parent();
                    builder.add_frame(child, parent, origin);
                }
                Some(kind) => {
                    builder.joints.push(Joint {
                        name: joint.name.clone(),
                        child_link: child.to_string(),
                        kind,
                        axis: axis(joint)?,
                        origin,
                        limits: limits(joint, kind)?,
                    });
                    builder.bodies.push(Body {
                        links: Vec::new(),
                        inertia: None,
                    });
                    link_in_body = Isometry3::identity();
                    let parent = builder.current_parent();
                    builder.add_frame(child, parent, link_in_body);
                }
            }
        }

        // Hang the fixed subtrees below every chain link, then lump the inertials.
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for joint in &robot.joints {
            children.entry(&joint.parent.link).or_default().push(joint);
        }
        let mut next = 0;
        while next < builder.frames.len() {
            let (name, parent, offset) = {
                let f = &builder.frames[next];
                (f.name.clone(), f.parent, f.offset)
            };
            for joint in children.get(name.as_str()).into_iter().flatten() {
                if joint.joint_type == JointType::Fixed && !builder.has_frame(&joint.child.link) {
                    check_finite_pose(&joint.name, &joint.origin)?;
                    builder.add_frame(&joint.child.link, parent, offset * pose(&joint.origin));
                }
            }
            next += 1;
        }
        for frame in &builder.frames {
            let FrameParent::Body(b) = frame.parent else {
                continue;
            };
            let body = &mut builder.bodies[b];
            body.links.push(frame.name.clone());
            if let Some(inertia) = link_inertia(links[frame.name.as_str()])? {
                let inertia = inertia.transformed(&frame.offset);
                body.inertia = Some(match &body.inertia {
                    Some(existing) => existing.combine(&inertia),
                    None => inertia,
                });
            }
        }

        let mut collisions = Vec::new();
        for (f, frame) in builder.frames.iter().enumerate() {
            for c in &links[frame.name.as_str()].collision {
                if let Some(geometry) = primitive(&c.geometry) {
                    collisions.push(Collision {
                        frame: FrameId(f),
                        origin: pose(&c.origin),
                        geometry,
                    });
                }
            }
        }
        let tip_id = builder.frame_index(tip);
        Ok(RobotModel {
            collisions,
            name: robot.name.clone(),
            joints: builder.joints,
            bodies: builder.bodies,
            frames: builder.frames,
            base: FrameId(0),
            tip: FrameId(tip_id),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        })
    }
}

#[derive(Default)]
struct ChainBuilder {
    joints: Vec<Joint>,
    bodies: Vec<Body>,
    frames: Vec<Frame>,
}

impl ChainBuilder {
    fn current_parent(&self) -> FrameParent {
        match self.joints.len() {
            0 => FrameParent::Base,
            n => FrameParent::Body(n - 1),
        }
    }

    fn add_frame(&mut self, name: &str, parent: FrameParent, offset: Isometry3<f64>) {
        self.frames.push(Frame {
            name: name.to_string(),
            parent,
            offset,
        });
    }

    fn has_frame(&self, name: &str) -> bool {
        self.frames.iter().any(|f| f.name == name)
    }

    fn frame_index(&self, name: &str) -> usize {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .expect("the tip link is on the chain by construction")
    }
}

/// The URDF pose `xyz rpy` as an isometry (rpy: fixed-axis roll, pitch, yaw: `Rz Ry Rx`).
/// A URDF primitive as a [`Geometry`]; `None` for meshes.
fn primitive(g: &urdf_rs::Geometry) -> Option<Geometry> {
    match g {
        urdf_rs::Geometry::Box { size } => Some(Geometry::Box {
            size: Vector3::from(size.0),
        }),
        urdf_rs::Geometry::Cylinder { radius, length } => Some(Geometry::Cylinder {
            radius: *radius,
            length: *length,
        }),
        urdf_rs::Geometry::Capsule { radius, length } => Some(Geometry::Capsule {
            radius: *radius,
            length: *length,
        }),
        urdf_rs::Geometry::Sphere { radius } => Some(Geometry::Sphere { radius: *radius }),
        urdf_rs::Geometry::Mesh { .. } => None,
    }
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

fn check_finite_pose(joint: &str, p: &urdf_rs::Pose) -> Result<(), ModelError> {
    if p.xyz.0.iter().chain(p.rpy.0.iter()).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NotFinite {
            element: "joint",
            name: joint.to_string(),
            field: "origin",
        })
    }
}

fn joint_kind(joint: &urdf_rs::Joint) -> Result<Option<JointKind>, ModelError> {
    Ok(match joint.joint_type {
        JointType::Fixed => None,
        JointType::Revolute => Some(JointKind::Revolute),
        JointType::Continuous => Some(JointKind::Continuous),
        JointType::Prismatic => Some(JointKind::Prismatic),
        ref other => {
            return Err(ModelError::UnsupportedJoint {
                joint: joint.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            });
        }
    })
}

fn axis(joint: &urdf_rs::Joint) -> Result<Unit<Vector3<f64>>, ModelError> {
    let a = joint.axis.xyz.0;
    let v = Vector3::new(a[0], a[1], a[2]);
    match v.iter().all(|x| x.is_finite()) && v.norm() > 1e-12 {
        true => Ok(Unit::new_normalize(v)),
        false => Err(ModelError::InvalidAxis {
            joint: joint.name.clone(),
            axis: a,
        }),
    }
}

fn limits(joint: &urdf_rs::Joint, kind: JointKind) -> Result<JointLimits, ModelError> {
    let l = &joint.limit;
    let bad = |reason: String| ModelError::InvalidLimits {
        joint: joint.name.clone(),
        reason,
    };
    for (field, v) in [
        ("lower", l.lower),
        ("upper", l.upper),
        ("velocity", l.velocity),
        ("effort", l.effort),
    ] {
        if !v.is_finite() {
            return Err(bad(format!("limit {field} = {v} is not finite")));
        }
        if (field == "velocity" || field == "effort") && v < 0.0 {
            return Err(bad(format!("limit {field} = {v} is negative")));
        }
    }
    let unlimited_if_zero = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    let (lower, upper) = match kind {
        JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ if l.lower < l.upper => (l.lower, l.upper),
        _ => {
            return Err(bad(format!(
                "limit lower = {} must be below upper = {} (a {:?} joint needs a <limit lower upper>)",
                l.lower, l.upper, kind
            )));
        }
    };
    Ok(JointLimits {
        lower,
        upper,
        velocity: unlimited_if_zero(l.velocity),
        effort: unlimited_if_zero(l.effort),
    })
}

/// The link's `<inertial>` in the link frame, `None` when it has no positive mass.
fn link_inertia(link: &urdf_rs::Link) -> Result<Option<Inertia>, ModelError> {
    let i = &link.inertial;
    let bad = |reason: &str| ModelError::InvalidInertial {
        link: link.name.clone(),
        reason: reason.to_string(),
    };
    let values = [i.mass.value, i.inertia.ixx, i.inertia.ixy, i.inertia.ixz]
        .into_iter()
        .chain([i.inertia.iyy, i.inertia.iyz, i.inertia.izz])
        .chain(i.origin.xyz.0)
        .chain(i.origin.rpy.0);
    if values.into_iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NotFinite {
            element: "link",
            name: link.name.clone(),
            field: "inertial",
        });
    }
    if i.mass.value < 0.0 {
        return Err(bad("inertial mass is negative"));
    }
    if i.mass.value == 0.0 {
        return Ok(None);
    }
    let t = &i.inertia;
    let rotational = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    let eig = rotational.symmetric_eigenvalues();
    if eig.iter().any(|&e| e < -1e-12) {
        return Err(bad("inertia tensor is not positive semi-definite"));
    }
    let inertia = Inertia {
        mass: i.mass.value,
        com: Vector3::zeros(),
        rotational,
    };
    Ok(Some(inertia.transformed(&pose(&i.origin))))
}
