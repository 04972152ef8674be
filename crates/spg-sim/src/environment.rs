//! The static environment: a table and obstacles, as parameters.

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::SimError;
use crate::surface::Surface;

/// The shape of an obstacle, centred on its pose: the robot model's primitive geometry (cylinders
/// and capsules along the pose's z axis), one type for the robot's links, the SPG's obstacles and
/// the simulator's.
pub use spg_robot::Geometry as Shape;

/// A static body of the environment.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// A name for readouts (`table`, `obstacle`, …).
    pub name: String,
    /// Its shape.
    pub shape: Shape,
    /// Centre in the world (= robot base) frame (m).
    pub position: Vector3<f64>,
    /// Orientation in the world frame.
    pub rotation: UnitQuaternion<f64>,
    /// Coulomb friction coefficient of contacts with the robot.
    pub friction: f64,
    /// Restitution of contacts with the robot (0: no bounce).
    pub restitution: f64,
    /// The surface's contact law along the obstacle's normal (its local z axis: a table's top
    /// face), or `None` for the engine's own rigid contact (rapier's contact softness against a
    /// fixed body, the obstacles before surfaces; the crate documentation, "Surfaces").
    pub surface: Option<Surface>,
}

impl Obstacle {
    /// An axis-aligned box with friction 0.5 and no restitution.
    pub fn cuboid(name: &str, position: Vector3<f64>, size: Vector3<f64>) -> Obstacle {
        Obstacle {
            name: name.to_string(),
            shape: Shape::Box { size },
            position,
            rotation: UnitQuaternion::identity(),
            friction: 0.5,
            restitution: 0.0,
            surface: None,
        }
    }

    /// A table: a box whose top face is at height `top`, centred at (x, y) in the plane.
    pub fn table(x: f64, y: f64, top: f64, size: Vector3<f64>) -> Obstacle {
        Obstacle::cuboid("table", Vector3::new(x, y, top - size.z / 2.0), size)
    }

    /// Checks the parameters; `field` prefixes the names in errors.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SimError::config(
                    format!("{field}.{name}"),
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        match self.shape {
            Shape::Box { size } => {
                for (axis, v) in ["x", "y", "z"].iter().zip(size.iter()) {
                    positive(&format!("size.{axis}"), *v)?;
                }
            }
            Shape::Cylinder { radius, length } => {
                positive("radius", radius)?;
                positive("length", length)?;
            }
            Shape::Sphere { radius } => positive("radius", radius)?,
            Shape::Capsule { radius, length } => {
                positive("radius", radius)?;
                positive("length", length)?;
            }
        }
        if !self.position.iter().all(|v| v.is_finite())
            || !self.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(SimError::config(
                format!("{field}.position"),
                "pose must be finite",
            ));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(SimError::config(
                format!("{field}.friction"),
                format!("must be non-negative, got {}", self.friction),
            ));
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(SimError::config(
                format!("{field}.restitution"),
                format!("must be in [0, 1], got {}", self.restitution),
            ));
        }
        if let Some(surface) = &self.surface {
            surface.validate(field)?;
        }
        Ok(())
    }
}
