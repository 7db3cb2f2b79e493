//! `SimError`: every way the core can refuse input or stop a run.

/// Errors raised by the simulation core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// Input that is malformed or out of range; `field` says where.
    #[error("{field}: {message}")]
    Invalid {
        /// JSON-pointer-like location of the bad value, e.g. `cost[2][3]`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A graph or assignment problem with no solution (disconnected, infeasible).
    #[error("{0}")]
    Infeasible(String),
    /// The Euler-angle kinematics are singular (|cos theta| too small).
    #[error("Euler-angle singularity: |cos(theta)| = {cos_theta:e} (theta = {theta} rad)")]
    Singular {
        /// Pitch angle, rad.
        theta: f64,
        /// |cos(theta)|.
        cos_theta: f64,
    },
    /// The numerical state became non-finite or left its admissible set.
    #[error("divergence: {0}")]
    Diverged(String),
}

impl SimError {
    /// Shorthand for [`SimError::Invalid`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        SimError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}
