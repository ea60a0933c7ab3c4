//! The crate's one error type.

/// Everything that can go wrong in this crate.
///
/// Lengths in the messages are printed in millimetres for readability; the fields are SI.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OrigamiError {
    /// A length, stiffness or other input is not a finite number of the allowed sign.
    #[error("invalid input `{name}` = {}: {reason}", Readable(*value))]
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
    #[error("tendon displacement {} mm is beyond reach (at most {max_mm:.4} mm) on tendon {tendon}", Readable(*requested_mm))]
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
    /// No design within the search reaches the goal under the constraints.
    #[error(
        "no design reaches the goal within {tolerance_mm} mm {why}: the closest found is {distance_mm:.3} mm away at ({:.2}, {:.2}, {:.2}) mm",
        nearest_mm[0], nearest_mm[1], nearest_mm[2]
    )]
    Unreachable {
        /// The closest end effector found, mm.
        nearest_mm: [f64; 3],
        /// Its distance from the goal, mm.
        distance_mm: f64,
        /// The reach tolerance, mm.
        tolerance_mm: f64,
        /// Which constraints (if any) the closest design violates or why it stopped.
        why: String,
    },
    /// A stack file (or an obstacle given as a dict) that does not follow its schema; the
    /// message names the key and its unit.
    #[error("{0}")]
    StackFile(String),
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

/// A number for messages: four decimals in the everyday range, `1e300`-style scientific
/// notation outside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readable(pub f64);

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v:.4}")
        }
    }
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

/// Largest SVJ or tube stiffness accepted, N·m/rad (the thesis's design range is 0.4-2.5).
pub const MAX_STIFFNESS: f64 = 1e3;
/// Largest joint coordinate, plate offset or radius accepted, m (modules are centimetres).
pub const MAX_LENGTH: f64 = 1.0;

/// Checks a stiffness: finite, > 0 and at most [`MAX_STIFFNESS`] N·m/rad.
pub(crate) fn stiffness(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 && value <= MAX_STIFFNESS {
        Ok(value)
    } else {
        Err(OrigamiError::InvalidInput { name, value, reason: "must be in (0, 1000] N·m/rad" })
    }
}

/// Checks a length or coordinate: finite and at most [`MAX_LENGTH`] (1 m) in magnitude.
pub(crate) fn bounded_length(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value.abs() <= MAX_LENGTH {
        Ok(value)
    } else {
        Err(OrigamiError::InvalidInput { name, value, reason: "(in m) must be finite and within 1 m (1000 mm)" })
    }
}
