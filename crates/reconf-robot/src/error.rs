//! Errors of the robot simulation.

use thiserror::Error;

/// What can go wrong.
#[derive(Debug, Error)]
pub enum RobotError {
    /// A parameter or file value is out of range.
    #[error("invalid robot input: {0}")]
    Invalid(String),
    /// The origami model refused a module.
    #[error(transparent)]
    Origami(#[from] reconf_origami::OrigamiError),
    /// The physics refused or blew up.
    #[error(transparent)]
    Sim(#[from] reconf_sim::SimError),
    /// A leg went unstable.
    #[error("leg {leg}: {source}")]
    Unstable {
        /// Which leg.
        leg: &'static str,
        /// What happened.
        source: reconf_sim::SimError,
    },
    /// The run's observer asked to stop (Ctrl-C while recording).
    #[error("stopped")]
    Stopped,
    /// The controller refused a command or stopped the gait.
    #[error("controller: {0}")]
    Controller(String),
}

/// Result of the crate.
pub type Result<T> = std::result::Result<T, RobotError>;

pub(crate) fn invalid(msg: impl Into<String>) -> RobotError {
    RobotError::Invalid(msg.into())
}
