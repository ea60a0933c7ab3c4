//! The simulator's one error type.

use thiserror::Error;

/// Everything that can go wrong building or stepping a simulation.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter is out of range; the message names it and its unit.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The geometry or the shape kinematics failed.
    #[error(transparent)]
    Origami(#[from] reconf_origami::OrigamiError),
    /// The run left the model's valid range; the state is not a result.
    #[error("simulation unstable at physics step {step} (t = {time_s:.2} s): {reason}")]
    Unstable {
        /// Physics step counted from the last reset.
        step: u64,
        /// Simulated time, s.
        time_s: f64,
        /// What went wrong (NaN, speed, drift of a rigid link).
        reason: String,
    },
}

/// Result alias.
pub type Result<T> = std::result::Result<T, SimError>;

pub(crate) fn invalid(msg: impl Into<String>) -> SimError {
    SimError::InvalidParameter(msg.into())
}

/// `value` if finite and within `[lo, hi]`, else an error naming `name` (with its unit).
pub(crate) fn in_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(invalid(format!("{name} = {value} is outside [{lo}, {hi}]")))
    }
}
