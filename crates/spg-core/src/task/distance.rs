//! Distance task: `σ = d(q_v)`, the signed distance between a link of the *virtual* robot (its
//! URDF collision primitives; optionally of the physical robot, see [`Robot`]) and a named obstacle of the [`crate::Environment`] — positive when
//! apart, minus the penetration depth when they overlap — computed with parry's closest points
//! and contact queries. With the witness point `p` on the link and the unit normal `n̂` from the
//! link towards the obstacle, `A = −n̂ᵀ J_p(q_v)` where `J_p = J_v − [p − o]× J_ω` is the
//! Jacobian of the link point `p` (frame origin `o`); `γ = 0`. As a lower bound `d ≥ d_min` it
//! keeps the link clear of the obstacle (collision avoidance), at any priority.
//!
//! Over several primitives `d` is the smallest distance; its gradient is that primitive's (the
//! function is then only piecewise smooth, as any minimum is).

use nalgebra::{Isometry3, Matrix6xX, Vector3};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, Shape};
use spg_robot::{FrameId, Geometry, RobotModel, frame_jacobian};

use super::{BuildContext, Built, TaskContext, TaskFunction, TaskValue};
use crate::error::SpgError;
use crate::subspace::Subspace;

/// Parameters of a distance task.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Spec {
    /// The robot link (URDF link with collision primitives); the robot's tip when left out.
    pub frame: Option<String>,
    /// The obstacle's name in the environment.
    pub obstacle: String,
    /// Which robot's link is measured (default `virtual`).
    #[cfg_attr(feature = "serde", serde(default))]
    pub robot: Robot,
}

/// Which robot a distance task measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Robot {
    /// The virtual robot at `q_v`: `σ = d(q_v)`, `A = ∂d/∂q_v` exactly. The physical link lags
    /// its set-point by the springs' deflection (a few millimetres against friction).
    #[default]
    Virtual,
    /// The physical robot at the measured `q`: `σ = d(q)`, `A = −n̂ᵀ J_p(q)`, the rate the link
    /// would have if it followed its set-point. Like the force tasks, the row then closes the
    /// loop through the springs: the set-point moves until the *physical* link keeps the bound.
    Physical,
}

pub(crate) fn build(spec: &Spec, task: &str, cx: &BuildContext<'_>) -> Result<Built, SpgError> {
    let frame = cx.frame(task, spec.frame.as_deref())?;
    let obstacle = cx.environment.obstacle(&spec.obstacle).ok_or_else(|| {
        SpgError::task_field(
            task,
            "obstacle",
            format!("no obstacle named '{}' is known to the SPG", spec.obstacle),
        )
    })?;
    let mut f = Distance::new(cx.model, frame, &obstacle.geometry, &obstacle.pose)
        .map_err(|reason| SpgError::task_field(task, "frame", reason))?;
    f.robot = spec.robot;
    Ok((Box::new(f), Subspace::full(1)))
}

/// A parry shape with its pose in its parent (link frame or base).
struct Placed {
    shape: Box<dyn Shape>,
    offset: Pose,
}

/// The signed distance of a link from an obstacle.
pub struct Distance {
    frame: FrameId,
    link: Vec<Placed>,
    obstacle: Placed,
    robot: Robot,
    jacobian: Matrix6xX<f64>,
}

/// What the distance query found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Signed distance (m): negative when overlapping.
    pub distance: f64,
    /// The witness point on the link (base frame).
    pub on_link: Vector3<f64>,
    /// The unit normal from the link towards the obstacle (base frame).
    pub normal: Vector3<f64>,
}

impl Distance {
    /// The distance of frame `frame`'s collision primitives from an obstacle of `geometry` at
    /// `pose` (base frame). Fails when the frame is unknown or has no primitives.
    pub fn new(
        model: &RobotModel,
        frame: &str,
        geometry: &Geometry,
        pose: &Isometry3<f64>,
    ) -> Result<Distance, String> {
        let id = model
            .frame_id(frame)
            .ok_or_else(|| format!("the robot has no frame '{frame}'"))?;
        let link: Vec<Placed> = model
            .collisions()
            .iter()
            .filter(|c| c.frame == id)
            .map(|c| placed(&c.geometry, &c.origin))
            .collect();
        if link.is_empty() {
            return Err(format!(
                "link '{frame}' has no collision primitive (box, cylinder, sphere, capsule)"
            ));
        }
        Ok(Distance {
            frame: id,
            link,
            obstacle: placed(geometry, pose),
            robot: Robot::Virtual,
            jacobian: Matrix6xX::zeros(model.dof()),
        })
    }

    /// The closest pair between the link at pose `link_pose` (base frame) and the obstacle.
    pub fn closest(&self, link_pose: &Isometry3<f64>) -> Closest {
        let frame = pose(link_pose);
        let mut best: Option<Closest> = None;
        for part in &self.link {
            let at = frame * part.offset;
            // A prediction this large returns the closest points of separated shapes too.
            let contact = query::contact(
                &at,
                part.shape.as_ref(),
                &self.obstacle.offset,
                self.obstacle.shape.as_ref(),
                1e3,
            )
            .ok()
            .flatten();
            if let Some(c) = contact
                && best.is_none_or(|b| c.dist < b.distance)
            {
                best = Some(Closest {
                    distance: c.dist,
                    on_link: Vector3::new(c.point1.x, c.point1.y, c.point1.z),
                    normal: Vector3::new(c.normal1.x, c.normal1.y, c.normal1.z),
                });
            }
        }
        best.unwrap_or(Closest {
            distance: 1e3,
            on_link: link_pose.translation.vector,
            normal: Vector3::z(),
        })
    }
}

impl TaskFunction for Distance {
    fn kind(&self) -> &'static str {
        "distance"
    }

    fn frame(&self) -> Option<FrameId> {
        Some(self.frame)
    }

    fn dim(&self) -> usize {
        1
    }

    fn evaluate(&mut self, ctx: &TaskContext<'_>, out: &mut TaskValue) {
        let data = match self.robot {
            Robot::Virtual => ctx.virtual_data,
            Robot::Physical => ctx.physical_data,
        };
        let link_pose = data.frame_pose(self.frame);
        let c = self.closest(link_pose);
        frame_jacobian(ctx.model, data, self.frame, &mut self.jacobian)
            .expect("buffer sized for the model");
        let lever = c.on_link - link_pose.translation.vector;
        out.sigma[0] = c.distance;
        out.gamma[0] = 0.0;
        for j in 0..self.jacobian.ncols() {
            let v = self.jacobian.fixed_view::<3, 1>(0, j).into_owned();
            let w = self.jacobian.fixed_view::<3, 1>(3, j).into_owned();
            // The point's velocity v + ω × (p − o); moving it along n̂ closes the gap.
            out.jacobian[(0, j)] = -c.normal.dot(&(v + w.cross(&lever)));
        }
    }
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        parry3d_f64::glamx::DQuat::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// A parry shape for a primitive; parry's cylinders run along y, ours along z.
fn placed(g: &Geometry, origin: &Isometry3<f64>) -> Placed {
    let along_z = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
    let (shape, offset): (Box<dyn Shape>, Isometry3<f64>) = match *g {
        Geometry::Box { size } => (
            Box::new(Cuboid::new(Vector::new(size.x, size.y, size.z) * 0.5)),
            *origin,
        ),
        Geometry::Sphere { radius } => (Box::new(Ball::new(radius)), *origin),
        Geometry::Cylinder { radius, length } => (
            Box::new(Cylinder::new(0.5 * length, radius)),
            origin * along_z,
        ),
        Geometry::Capsule { radius, length } => {
            (Box::new(Capsule::new_z(0.5 * length, radius)), *origin)
        }
    };
    Placed {
        shape,
        offset: pose(&offset),
    }
}
