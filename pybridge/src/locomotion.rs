//! The quadruped locomotion task's core (`reconf_robot::locomotion`), wrapped by
//! `reconf.envs.locomotion.QuadrupedLocomotionEnv`. Settings arrive as the JSON of the
//! constructor keywords, so that an unknown keyword is refused by name; the physics of a
//! step runs with the GIL released.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use reconf_record::RobotRecorder;
use reconf_robot::locomotion::{
    DESIGN_BOUNDS, DESIGN_NAMES, HAND_WALK_DESIGN, OBSERVATION_LEN, TERM_NAMES, hand_walk_action,
};
use reconf_robot::{Locomotion, LocomotionConfig, RobotError};

use crate::errors;

fn robot_err(e: RobotError) -> PyErr {
    match e {
        RobotError::Invalid(_) => errors::InvalidParameterError::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// One quadruped locomotion task: `reset(design)`, `step(action)`.
#[pyclass(module = "reconf._native")]
#[derive(Debug)]
pub struct LocomotionCore {
    task: Locomotion,
    obs: Vec<f64>,
    recorder: Option<RobotRecorder>,
}

fn record_err(e: reconf_record::RecordError) -> PyErr {
    pyo3::exceptions::PyOSError::new_err(e.to_string())
}

type StepTuple<'py> = (Bound<'py, PyArray1<f64>>, [f64; 4], bool, f64);

#[pymethods]
impl LocomotionCore {
    #[new]
    fn new(py: Python<'_>, settings_json: &str) -> PyResult<Self> {
        let config: LocomotionConfig = serde_json::from_str(settings_json)
            .map_err(|e| errors::InvalidParameterError::new_err(format!("environment settings: {e}")))?;
        let task = py.detach(|| Locomotion::new(config)).map_err(robot_err)?;
        Ok(Self { task, obs: vec![0.0; OBSERVATION_LEN], recorder: None })
    }

    #[getter]
    fn observation_names(&self) -> Vec<String> {
        Locomotion::observation_names()
    }

    #[getter]
    fn term_names(&self) -> Vec<&'static str> {
        TERM_NAMES.to_vec()
    }

    #[getter]
    fn design_names(&self) -> Vec<&'static str> {
        DESIGN_NAMES.to_vec()
    }

    #[getter]
    fn design_bounds(&self) -> Vec<[f64; 2]> {
        DESIGN_BOUNDS.to_vec()
    }

    #[getter]
    fn hand_walk_design(&self) -> Vec<f64> {
        HAND_WALK_DESIGN.to_vec()
    }

    #[getter]
    fn max_steps(&self) -> usize {
        self.task.max_steps()
    }

    #[getter]
    fn time_s(&self) -> f64 {
        self.task.time_s()
    }

    /// The walking sequencer's pattern at time `t_s` of a `cycle_s` cycle, as four actions.
    #[staticmethod]
    fn hand_walk_action(t_s: f64, cycle_s: f64) -> [f64; 4] {
        hand_walk_action(t_s, cycle_s)
    }

    /// Starts an episode with `design` (seven numbers, `design_names` order).
    fn reset<'py>(&mut self, py: Python<'py>, design: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (task, obs) = (&mut self.task, &mut self.obs);
        py.detach(|| {
            task.start(&design)?;
            task.observe(obs)
        })
        .map_err(robot_err)?;
        Ok(PyArray1::from_slice(py, &self.obs))
    }

    /// One 0.1 s control step; returns (observation, reward terms, fallen, forward_mm).
    fn step<'py>(&mut self, py: Python<'py>, action: PyReadonlyArray1<'py, f64>) -> PyResult<StepTuple<'py>> {
        let a = action.as_slice()?;
        if a.len() != 4 {
            return Err(errors::InvalidParameterError::new_err(format!(
                "action has {} entries: give the four legs' (FL, FR, RL, RR) in [-1, 1]",
                a.len()
            )));
        }
        let a = [a[0], a[1], a[2], a[3]];
        let (task, obs) = (&mut self.task, &mut self.obs);
        let s = py
            .detach(|| {
                let s = task.advance(a)?;
                task.observe(obs)?;
                Ok::<_, RobotError>(s)
            })
            .map_err(robot_err)?;
        if let (Some(rec), Some(sample)) = (self.recorder.as_mut(), self.task.last_sample()) {
            rec.record(self.task.robot(), sample).map_err(record_err)?;
        }
        Ok((PyArray1::from_slice(py, &self.obs), s.terms, s.fallen, s.forward_mm))
    }

    /// Records every later step (bodies, legs, the `/robot` state; Foxglove) to an MCAP
    /// file until `stop_recording`; `metadata` goes into `reconf.run`.
    #[pyo3(signature = (path, metadata=None))]
    fn start_recording(
        &mut self,
        path: std::path::PathBuf,
        metadata: Option<std::collections::BTreeMap<String, String>>,
    ) -> PyResult<()> {
        if self.recorder.is_some() {
            return Err(PyRuntimeError::new_err("a recording is already open: stop_recording() first"));
        }
        let mut meta = metadata.unwrap_or_default();
        meta.entry("source".into()).or_insert_with(|| "reconf/QuadrupedLocomotion-v0".into());
        let rec = RobotRecorder::create(&path, Default::default(), self.task.robot(), meta).map_err(record_err)?;
        self.recorder = Some(rec);
        Ok(())
    }

    /// Finishes the recording; returns the number of messages written (0 when none was open).
    fn stop_recording(&mut self) -> PyResult<u64> {
        match self.recorder.take() {
            Some(rec) => Ok(rec.finish().map_err(record_err)?.messages),
            None => Ok(0),
        }
    }

    /// Centre of mass (mm), heading (rad) and the four feet (mm) now, for drawing.
    fn pose(&self) -> ([f64; 3], f64, [[f64; 3]; 4]) {
        let r = self.task.robot();
        let c = r.centre_of_mass();
        let (_, heading) = r.heading();
        (c.map(|v| v * 1e3).into(), heading, r.feet_m().map(|f| f.map(|v| v * 1e3)))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LocomotionCore>()?;
    Ok(())
}
