//! One place that maps every Rust error to a Python exception under `reconf.ReconfError`.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use reconf_bistable::BistableError;

pyo3::create_exception!(_native, ReconfError, pyo3::exceptions::PyException, "Base class of every reconf error.");
pyo3::create_exception!(_native, InvalidParameterError, PyValueError, "A parameter is NaN, out of range or malformed.");
pyo3::create_exception!(
    _native,
    InfeasibleError,
    PyValueError,
    "No tuning realises the target; `args[1]` is the nearest feasible one (dict) or None."
);
pyo3::create_exception!(_native, ConvergenceError, PyRuntimeError, "An iterative solver stopped before its tolerance.");

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ReconfError", py.get_type::<ReconfError>())?;
    m.add("InvalidParameterError", py.get_type::<InvalidParameterError>())?;
    m.add("InfeasibleError", py.get_type::<InfeasibleError>())?;
    m.add("ConvergenceError", py.get_type::<ConvergenceError>())?;
    Ok(())
}

/// Maps a bistable-crate error; infeasible targets carry the nearest feasible target.
pub fn bistable(py: Python<'_>, err: BistableError) -> PyErr {
    match &err {
        BistableError::Infeasible { nearest, .. } => {
            let nearest = nearest.as_ref().map(|n| crate::bistable::nearest_dict(py, n)).transpose();
            match nearest {
                Ok(n) => InfeasibleError::new_err((err.to_string(), n.map(pyo3::Bound::unbind))),
                Err(e) => e,
            }
        }
        BistableError::NoConvergence { .. } => ConvergenceError::new_err(err.to_string()),
        _ => InvalidParameterError::new_err(err.to_string()),
    }
}
// -- errors: origami --
/// Maps an origami-crate error: bad input `InvalidParameterError`, beyond reach
/// `InfeasibleError`, no convergence `ConvergenceError` (the message has the residual).
pub fn origami(err: reconf_origami::OrigamiError) -> PyErr {
    use reconf_origami::OrigamiError as E;
    match &err {
        E::BeyondReach { .. } => InfeasibleError::new_err((err.to_string(), Option::<()>::None)),
        E::NotConverged { .. } | E::NoPose { .. } => ConvergenceError::new_err(err.to_string()),
        _ => InvalidParameterError::new_err(err.to_string()),
    }
}
