//! The crate's one error type.

/// Everything that can go wrong in this crate.
///
/// Lengths in the messages are printed in millimetres for readability; the fields are SI.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OrigamiError {
    /// A length, stiffness or other input is not a finite number of the allowed sign.
    #[error("invalid input `{name}` = {value}: {reason}")]
    InvalidInput {
        /// Which input.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected.
        reason: &'static str,
    },
    /// The joint coordinates do not describe a buildable module.
    #[error("impossible geometry: {0}")]
    ImpossibleGeometry(String),
    /// The forward kinematics (Eqs. 2.3-2.8) has no solution for these diagonal lengths
    /// near the current branch.
    #[error(
        "no top-plate pose for diagonals {diagonals_mm:?} mm (residual {residual:.3e} m after {iterations} Newton steps)"
    )]
    NoPose {
        /// The requested diagonal lengths in mm.
        diagonals_mm: [f64; 3],
        /// The remaining residual of the triangle constraints (Eq. 2.7), in m.
        residual: f64,
        /// Newton iterations spent.
        iterations: usize,
    },
    /// A tendon displacement cannot be reached by this module stack.
    #[error("tendon displacement {requested_mm:.4} mm is beyond reach (at most {max_mm:.4} mm) on tendon {tendon}")]
    BeyondReach {
        /// Tendon index (0-based); 0 for the single central tendon.
        tendon: usize,
        /// Requested displacement, in mm.
        requested_mm: f64,
        /// Largest displacement allowed by the link bounds, in mm.
        max_mm: f64,
    },
    /// The constrained energy minimisation did not converge.
    #[error(
        "solver did not converge after {iterations} iterations (KKT residual {kkt_residual:.3e}, constraint violation {violation:.3e}): {reason}"
    )]
    NotConverged {
        /// SQP iterations performed.
        iterations: usize,
        /// Last KKT (stationarity + complementarity) residual, scaled.
        kkt_residual: f64,
        /// Last constraint violation, scaled.
        violation: f64,
        /// Why it stopped.
        reason: String,
    },
    /// A parameter vector has the wrong length.
    #[error("`{name}` has {got} entries, expected {expected}")]
    WrongLength {
        /// Which input.
        name: &'static str,
        /// Entries given.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
}

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, OrigamiError>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(OrigamiError::InvalidInput { name, value, reason: "must be finite and > 0" })
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(OrigamiError::InvalidInput { name, value, reason: "must be finite and >= 0" })
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(OrigamiError::InvalidInput { name, value, reason: "must be finite" })
    }
}
