//! Errors of building a simulation.

use std::path::PathBuf;

/// A simulation that cannot be built as configured.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The URDF could not be read.
    #[error("{}: cannot read URDF: {message}", path.display())]
    Urdf {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The robot model refused the URDF or the chain.
    #[error(transparent)]
    Model(#[from] spg_robot::ModelError),
    /// A configuration value is out of range.
    #[error("{field}: {reason}")]
    Config {
        /// The field, e.g. `stiffness[2]` or `obstacles[1].size`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A joint of the chain has no counterpart in the physics engine.
    #[error("joint '{joint}' of the chain was not created by the URDF loader")]
    MissingJoint {
        /// The joint.
        joint: String,
    },
}

impl SimError {
    pub(crate) fn config(field: impl Into<String>, reason: impl Into<String>) -> SimError {
        SimError::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
