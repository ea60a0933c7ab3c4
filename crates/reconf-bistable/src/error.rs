//! The crate's one error type.

/// What a desired target was: used in infeasibility reports.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Target {
    /// Two resting angles, rad.
    RestingAngles { theta_l: f64, theta_r: f64 },
    /// One resting angle of a monostable module with a chosen cable length (rad, m).
    SingleAngle { theta: f64, l_c: f64 },
    /// Two energy barriers, J.
    Barriers { left: f64, right: f64 },
}

/// The closest target the module can reach, with the tuning that reaches it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NearestFeasible {
    pub target: Target,
    pub tuning: crate::Tuning,
}

/// Everything that can go wrong in this crate.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BistableError {
    /// A parameter is NaN, infinite or outside its physical range.
    #[error("invalid parameter `{name}` = {}: {reason}", crate::units::Readable(*value))]
    InvalidParameter { name: &'static str, value: f64, reason: String },
    /// A module file or override could not be read.
    #[error("invalid module description: {0}")]
    ModuleFile(String),
    /// The tuning lies outside the module's tuning box.
    #[error("tuning outside the tuning box: {0}")]
    OutsideTuningBox(String),
    /// No tuning in the box realises the target; `nearest` is the closest one that does.
    #[error("infeasible target: {reason}")]
    Infeasible { reason: String, nearest: Option<NearestFeasible> },
    /// An iterative solve stopped before reaching its tolerance.
    #[error("{what} did not converge: residual {residual:.3e} after {iterations} iterations")]
    NoConvergence { what: &'static str, residual: f64, iterations: usize },
}

pub type Result<T> = std::result::Result<T, BistableError>;

/// Rejects NaN and infinities with a named error.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(BistableError::InvalidParameter { name, value, reason: "must be a finite number".into() })
    }
}
