//! One place that maps every Rust error to a Python exception under `reconf.ReconfError`.

use pyo3::exceptions::{PyException, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple};
use reconf_bistable::BistableError;
use reconf_bistable::error::{NearestFeasible, Target};
use reconf_bistable::units::{j_to_mj, m_to_mm, rad_to_deg};

// The classes are made at import with Python's `type()`, because bad arguments must be both
// `ReconfError`s and `ValueError`s, and pyo3's `create_exception!` takes a single base.
static RECONF: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static INVALID: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static INFEASIBLE: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static CONVERGENCE: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static SIMULATION: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static STATE: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static RECORDING: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// Builds an instance of `class` with `(message,)` or `(message, detail)` as its args.
fn raise(class: &PyOnceLock<Py<PyAny>>, message: String, detail: Option<Option<Py<PyAny>>>) -> PyErr {
    Python::attach(|py| {
        let Some(cls) = class.get(py) else {
            return PyRuntimeError::new_err("reconf's exception classes are not registered");
        };
        let instance = match detail {
            Some(detail) => cls.bind(py).call1((message, detail)),
            None => cls.bind(py).call1((message,)),
        };
        match instance {
            Ok(instance) => PyErr::from_value(instance),
            Err(e) => e,
        }
    })
}

fn make_class<'py>(
    type_: &Bound<'py, PyAny>,
    name: &str,
    bases: Vec<Bound<'py, PyAny>>,
    doc: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let py = type_.py();
    let namespace = PyDict::new(py);
    namespace.set_item("__doc__", doc)?;
    namespace.set_item("__module__", "reconf")?;
    type_.call1((name, PyTuple::new(py, bases)?, namespace))
}

/// A parameter is NaN, out of range or malformed (`ReconfError`, `ValueError`).
#[derive(Debug)]
pub struct InvalidParameterError;

impl InvalidParameterError {
    pub fn new_err(message: impl Into<String>) -> PyErr {
        raise(&INVALID, message.into(), None)
    }
}

/// No input realises the target; `args[1]` is the nearest feasible one or None
/// (`ReconfError`, `ValueError`).
#[derive(Debug)]
pub struct InfeasibleError;

impl InfeasibleError {
    pub fn new_err(message: String, nearest: Option<Py<PyAny>>) -> PyErr {
        raise(&INFEASIBLE, message, Some(nearest))
    }
}

/// An iterative solver stopped before its tolerance (`ReconfError`, `RuntimeError`).
#[derive(Debug)]
pub struct ConvergenceError;

impl ConvergenceError {
    pub fn new_err(message: impl Into<String>) -> PyErr {
        raise(&CONVERGENCE, message.into(), None)
    }
}

/// A simulation went unstable, or the robot's controller stopped (`ReconfError`,
/// `RuntimeError`).
#[derive(Debug)]
pub struct SimulationError;

impl SimulationError {
    pub fn new_err(message: impl Into<String>) -> PyErr {
        raise(&SIMULATION, message.into(), None)
    }
}

/// A call out of order: a step before the first reset, a recording closed or already open
/// (`ReconfError`, `RuntimeError`).
#[derive(Debug)]
pub struct StateError;

impl StateError {
    pub fn new_err(message: impl Into<String>) -> PyErr {
        raise(&STATE, message.into(), None)
    }
}

/// A recording could not be written (`ReconfError`, `OSError`).
#[derive(Debug)]
pub struct RecordingError;

impl RecordingError {
    pub fn new_err(message: impl Into<String>) -> PyErr {
        raise(&RECORDING, message.into(), None)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let type_ = py.import("builtins")?.getattr("type")?;
    let base = make_class(
        &type_,
        "ReconfError",
        vec![py.get_type::<PyException>().into_any()],
        "Base class of every reconf error.",
    )?;
    let value_error = py.get_type::<PyValueError>().into_any();
    let runtime_error = py.get_type::<PyRuntimeError>().into_any();
    let os_error = py.get_type::<PyOSError>().into_any();
    let classes = [
        ("ReconfError", &RECONF, base.clone()),
        (
            "InvalidParameterError",
            &INVALID,
            make_class(
                &type_,
                "InvalidParameterError",
                vec![base.clone(), value_error.clone()],
                "A parameter is NaN, out of range or malformed.",
            )?,
        ),
        (
            "InfeasibleError",
            &INFEASIBLE,
            make_class(
                &type_,
                "InfeasibleError",
                vec![base.clone(), value_error],
                "No input realises the target; `args[1]` is the nearest feasible one (dict) or None.",
            )?,
        ),
        (
            "ConvergenceError",
            &CONVERGENCE,
            make_class(
                &type_,
                "ConvergenceError",
                vec![base.clone(), runtime_error.clone()],
                "An iterative solver stopped before its tolerance.",
            )?,
        ),
        (
            "SimulationError",
            &SIMULATION,
            make_class(
                &type_,
                "SimulationError",
                vec![base.clone(), runtime_error.clone()],
                "A simulation went unstable, or the robot's controller stopped.",
            )?,
        ),
        (
            "StateError",
            &STATE,
            make_class(
                &type_,
                "StateError",
                vec![base.clone(), runtime_error],
                "A call out of order: a step before the first reset, a recording closed or already open.",
            )?,
        ),
        (
            "RecordingError",
            &RECORDING,
            make_class(&type_, "RecordingError", vec![base, os_error], "A recording could not be written.")?,
        ),
    ];
    for (name, cell, class) in classes {
        // a second import in the same interpreter keeps the first classes
        let _ = cell.set(py, class.clone().unbind());
        m.add(name, cell.get(py).map_or(class, |c| c.bind(py).clone()))?;
    }
    Ok(())
}

/// Maps a bistable-crate error; infeasible targets carry the nearest feasible target.
pub fn bistable(py: Python<'_>, err: BistableError) -> PyErr {
    match &err {
        BistableError::Infeasible { nearest, .. } => {
            let nearest = nearest.as_ref().map(|n| nearest_dict(py, n)).transpose();
            match nearest {
                Ok(n) => InfeasibleError::new_err(err.to_string(), n.map(|d| d.into_any().unbind())),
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
        E::BeyondReach { .. } => InfeasibleError::new_err(err.to_string(), None),
        E::Unreachable { nearest_mm, distance_mm, .. } => {
            let nearest = Python::attach(|py| -> Option<Py<PyAny>> {
                let d = PyDict::new(py);
                d.set_item("end_effector_mm", nearest_mm.to_vec()).ok()?;
                d.set_item("distance_mm", *distance_mm).ok()?;
                Some(d.into_any().unbind())
            });
            InfeasibleError::new_err(err.to_string(), nearest)
        }
        E::NotConverged { .. } | E::NoPose { .. } => ConvergenceError::new_err(err.to_string()),
        _ => InvalidParameterError::new_err(err.to_string()),
    }
}

fn nearest_dict<'py>(py: Python<'py>, n: &NearestFeasible) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("theta_in_deg", rad_to_deg(n.tuning.theta_in))?;
    d.set_item("lc_mm", m_to_mm(n.tuning.l_c))?;
    match n.target {
        Target::RestingAngles { theta_l, theta_r } => {
            d.set_item("theta_l_deg", rad_to_deg(theta_l))?;
            d.set_item("theta_r_deg", rad_to_deg(theta_r))?;
        }
        Target::SingleAngle { theta, .. } => d.set_item("theta_deg", rad_to_deg(theta))?,
        Target::Barriers { left, right } => {
            d.set_item("barrier_left_mj", j_to_mj(left))?;
            d.set_item("barrier_right_mj", j_to_mj(right))?;
        }
    }
    Ok(d)
}

// -- errors: environments, robot, recordings --
/// Maps an environment error: bad settings and calls `InvalidParameterError`, a step before
/// reset `StateError`, the quadruped's errors as [`robot`].
pub fn env(err: reconf_envs::EnvError) -> PyErr {
    use reconf_envs::EnvError as E;
    match err {
        E::NotReset => StateError::new_err(err.to_string()),
        E::Robot(e) => robot(e),
        other => InvalidParameterError::new_err(other.to_string()),
    }
}

/// Maps a robot-crate error: bad input `InvalidParameterError`, the origami model's errors as
/// [`origami`], an unstable simulation or a stopped controller `SimulationError`.
pub fn robot(err: reconf_robot::RobotError) -> PyErr {
    use reconf_robot::{RobotError as E, SimError};
    match err {
        E::Invalid(_) => InvalidParameterError::new_err(err.to_string()),
        E::Origami(e) | E::Sim(SimError::Origami(e)) => origami(e),
        E::Sim(SimError::InvalidParameter(_)) => InvalidParameterError::new_err(err.to_string()),
        E::Sim(_) | E::Unstable { .. } | E::Stopped | E::Controller(_) => SimulationError::new_err(err.to_string()),
    }
}

/// Maps a recorder error: bad input `InvalidParameterError`, a finished recording
/// `StateError`, a file that cannot be written `RecordingError`.
pub fn record(err: reconf_record::RecordError) -> PyErr {
    use reconf_record::RecordError as E;
    match err {
        E::Invalid(_) | E::Format(_) => InvalidParameterError::new_err(err.to_string()),
        E::Finished => StateError::new_err(err.to_string()),
        other => RecordingError::new_err(other.to_string()),
    }
}
