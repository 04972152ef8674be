//! Configuration errors of the set-point generator.

/// A set-point generator that cannot be built as specified.
///
/// Runtime trouble (a QP that fails, NaN in the measured state) is not an error: the step holds
/// the set-point and says so in its [`crate::StepReport`].
#[derive(Debug, thiserror::Error)]
pub enum SpgError {
    /// A configuration value is out of range.
    #[error("{field}{}: {reason}", index.map_or(String::new(), |i| format!("[{i}]")))]
    Config {
        /// The offending field of [`crate::SpgConfig`] (`dt`, `stiffness`, `limits.lower`,
        /// `tank.initial`, …), or `q_v0` (the start) or `stack`.
        field: &'static str,
        /// The joint, for per-joint fields.
        index: Option<usize>,
        /// What is wrong.
        reason: String,
    },
    /// A task is inconsistent.
    #[error("task '{task}': {reason}")]
    Task {
        /// The task's name.
        task: String,
        /// The task parameter at fault (`frame`, `lower`, `gain`, …), as named in a task table;
        /// `None` for the task as a whole.
        field: Option<&'static str>,
        /// What is wrong.
        reason: String,
    },
    /// The robot model refused something (wrong length, unknown frame, missing inertials).
    #[error(transparent)]
    Model(#[from] spg_robot::ModelError),
    /// The error of one of several stacks ([`crate::SetPointGenerator::with_stacks`]).
    #[error("stack {stack}: {error}")]
    InStack {
        /// The stack's index.
        stack: usize,
        /// Its error.
        #[source]
        error: Box<SpgError>,
    },
}

impl SpgError {
    pub(crate) fn config(field: &'static str, reason: impl Into<String>) -> SpgError {
        SpgError::Config {
            field,
            index: None,
            reason: reason.into(),
        }
    }

    pub(crate) fn config_at(
        field: &'static str,
        index: usize,
        reason: impl Into<String>,
    ) -> SpgError {
        SpgError::Config {
            field,
            index: Some(index),
            reason: reason.into(),
        }
    }

    /// The same error, said of stack `stack` of several.
    pub(crate) fn in_stack(self, stack: usize) -> SpgError {
        SpgError::InStack {
            stack,
            error: Box::new(self),
        }
    }

    pub(crate) fn task(task: &str, reason: impl Into<String>) -> SpgError {
        SpgError::Task {
            task: task.to_string(),
            field: None,
            reason: reason.into(),
        }
    }

    pub(crate) fn task_field(
        task: &str,
        field: &'static str,
        reason: impl Into<String>,
    ) -> SpgError {
        SpgError::Task {
            task: task.to_string(),
            field: Some(field),
            reason: reason.into(),
        }
    }
}
