//! Errors of model loading and of the kinematics/dynamics calls.

use std::path::PathBuf;

/// Everything that can go wrong while building a [`crate::RobotModel`] or evaluating it.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read or parsed.
    #[error("{}: cannot read URDF: {message}", path.display())]
    Urdf {
        /// The file (or `<string>` for in-memory URDFs).
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A link named as base or tip does not exist in the URDF.
    #[error("URDF robot '{robot}': no link named '{link}' (asked for as the {role} link)")]
    UnknownLink {
        /// The robot's name.
        robot: String,
        /// The missing link.
        link: String,
        /// `base` or `tip`.
        role: &'static str,
    },
    /// The tip link is not a descendant of the base link.
    #[error("URDF robot '{robot}': tip link '{tip}' is not below base link '{base}'")]
    TipNotBelowBase {
        /// The robot's name.
        robot: String,
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A joint on the chain has a type the model does not support.
    #[error(
        "joint '{joint}': type '{kind}' is not supported (revolute, continuous, prismatic and fixed are)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A joint's axis has zero length or is not finite.
    #[error("joint '{joint}': axis {axis:?} is not a finite non-zero vector")]
    InvalidAxis {
        /// The joint.
        joint: String,
        /// The axis as written.
        axis: [f64; 3],
    },
    /// A joint's limits are inconsistent.
    #[error("joint '{joint}': {reason}")]
    InvalidLimits {
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A link or joint has a value that is not a finite number.
    #[error("{element} '{name}': {field} is not finite")]
    NotFinite {
        /// `link` or `joint`.
        element: &'static str,
        /// Its name.
        name: String,
        /// Which field.
        field: &'static str,
    },
    /// A link has more than one parent joint (the URDF is not a tree).
    #[error("link '{link}' is the child of more than one joint")]
    NotATree {
        /// The link.
        link: String,
    },
    /// Dynamics were asked for, but a moving body has no mass.
    #[error(
        "link '{link}' (moved by joint '{joint}') has no <inertial> with positive mass, and no link rigidly attached to it has one: mass matrix and gravity need inertials"
    )]
    MissingInertial {
        /// The chain link whose body has no mass.
        link: String,
        /// The joint that moves it.
        joint: String,
    },
    /// A link's inertia tensor is not physically valid.
    #[error("link '{link}': {reason}")]
    InvalidInertial {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A joint vector or output buffer has the wrong size.
    #[error("{what}: expected {expected} values, got {got}")]
    Dimension {
        /// What was passed.
        what: &'static str,
        /// The size the model needs.
        expected: usize,
        /// The size that was passed.
        got: usize,
    },
    /// A joint vector holds NaN or infinity.
    #[error("{what}: value {index} is not finite ({value})")]
    NonFinite {
        /// What was passed.
        what: &'static str,
        /// Index of the first bad entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The mass matrix at a configuration is not positive definite.
    #[error("the mass matrix is not positive definite")]
    MassNotPositiveDefinite,
}
