//! What the SPG knows of the world around the robot: named obstacles as plain geometry (shape and
//! pose in the base frame). A program fills it from its own world model — the workbench from the
//! scene file, never from the simulator — and the [`crate::task::distance`] task measures against it.

use nalgebra::Isometry3;
use spg_robot::Geometry;

/// A named obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Its name, by which tasks refer to it.
    pub name: String,
    /// Its shape, centred at its pose.
    pub geometry: Geometry,
    /// Its pose in the robot's base frame.
    pub pose: Isometry3<f64>,
}

/// The obstacles the SPG's tasks may refer to.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Environment {
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
}

impl Environment {
    /// The obstacle called `name`.
    pub fn obstacle(&self, name: &str) -> Option<&Obstacle> {
        self.obstacles.iter().find(|o| o.name == name)
    }
}
