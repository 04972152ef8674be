//! The simulated IFC robot ("IFC-robot block" of the paper's Fig. 2): a rapier3d multibody
//! loaded from the URDF, whose joints are ForceBased spring-damper motors
//! `τ = K(q_v − q) − D q̇` (clamped at the effort limit), gravity compensated exactly, touching a
//! static table and obstacles. It takes set-points `q_v` (held between SPG steps) and returns the
//! joint state, the applied torques, the contact wrenches on the tool and the energy the IFC
//! delivered.
//!
//! Depends on rapier3d, rapier3d-urdf, parry3d and the robot model; it must not depend on the
//! set-point generator or the recorder.

mod config;
mod environment;
mod error;
mod readout;
mod sim;

pub use config::SimConfig;
pub use environment::{Obstacle, Shape};
pub use error::SimError;
pub use readout::{ContactReading, Readout};
pub use sim::Simulation;
