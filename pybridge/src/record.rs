//! `McapRecorder`: an environment's episodes to an MCAP file (the Rust recorder of
//! `reconf_record`), used by `reconf.envs.RecordMcap` and `reconf-eval --record`.

use std::collections::BTreeMap;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use reconf_envs::TaskKind;
use reconf_record::foxglove::Level;
use reconf_record::{Compression, EnvStepRecord, RecorderOptions, RunInfo, RunRecorder};

use crate::envs::EnvCore;
use crate::errors;

fn closed() -> PyErr {
    errors::StateError::new_err("the recording is closed")
}

/// Records an environment (one `EnvCore`) to `path`: every reset and step, with the scene,
/// frames, tendons, diagonals, SVJ angles, actions, rewards and their terms.
#[pyclass(module = "reconf._native", unsendable)]
#[derive(Debug)]
pub struct McapRecorder {
    rec: Option<RunRecorder>,
    term_names: Vec<&'static str>,
}

impl McapRecorder {
    fn rec(&mut self) -> PyResult<&mut RunRecorder> {
        self.rec.as_mut().ok_or_else(closed)
    }
}

#[pymethods]
impl McapRecorder {
    #[new]
    #[pyo3(signature = (path, core, compression="zstd", source="reconf.envs.RecordMcap", metadata=None))]
    fn new(
        path: &str,
        core: PyRef<'_, EnvCore>,
        compression: &str,
        source: &str,
        metadata: Option<BTreeMap<String, String>>,
    ) -> PyResult<Self> {
        if core.env.kind() == TaskKind::Locomotion {
            return Err(errors::InvalidParameterError::new_err(
                "RecordMcap records the reach environments: the quadruped records itself (env.start_recording)",
            ));
        }
        let options = RecorderOptions {
            compression: Compression::parse(compression).map_err(errors::record)?,
            ..RecorderOptions::default()
        };
        let view = core.env.view();
        let info = RunInfo { source: source.to_string(), metadata: metadata.unwrap_or_default(), stack_file: None };
        let rec = RunRecorder::create(path, options, view.modules, false, true, &info).map_err(errors::record)?;
        Ok(Self { rec: Some(rec), term_names: core.env.term_names().to_vec() })
    }

    /// Records the start of an episode (call after `reset`).
    fn reset(&mut self, core: PyRef<'_, EnvCore>) -> PyResult<()> {
        let env = &core.env;
        let radius = env.success_radius_m();
        let stiffness = env.stiffness().to_vec();
        let view = env.view();
        self.rec()?.record_env_reset(&view, &stiffness, radius).map_err(errors::record)
    }

    /// Records the last step (call after `step`).
    fn step(&mut self, core: PyRef<'_, EnvCore>) -> PyResult<()> {
        let Some((r, action)) = &core.last else {
            return Err(errors::StateError::new_err("no step to record: call it after env.step"));
        };
        let Self { rec, term_names } = self;
        let rec = rec.as_mut().ok_or_else(closed)?;
        let terms = &r.terms[..term_names.len()];
        let record = EnvStepRecord {
            action: &action[..core.env.action_len()],
            reward: r.reward,
            terms: (term_names, terms),
            terminated: r.terminated,
            truncated: r.truncated,
            success: r.success,
            distance_mm: r.distance_mm,
            contact: r.contact.as_deref(),
            error: r.error.as_deref(),
        };
        let view = core.env.view();
        rec.record_env_step(&view, &record).map_err(errors::record)
    }

    /// A note (`level`: debug, info, warning, error) at the current episode time.
    fn log(&mut self, core: PyRef<'_, EnvCore>, level: &str, message: &str) -> PyResult<()> {
        let level = match level {
            "debug" => Level::Debug,
            "info" => Level::Info,
            "warning" => Level::Warning,
            "error" => Level::Error,
            other => {
                return Err(errors::InvalidParameterError::new_err(format!(
                    "level `{other}`: give debug, info, warning or error"
                )));
            }
        };
        let t = core.env.view().time_s;
        self.rec()?.log_episode(t, level, "env", message).map_err(errors::record)
    }

    /// Writes the summary and the index; returns `{"path", "messages", "bytes"}`.
    fn close<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        if let Some(rec) = self.rec.take() {
            let s = rec.finish().map_err(errors::record)?;
            d.set_item("path", s.path.display().to_string())?;
            d.set_item("messages", s.messages)?;
            d.set_item("bytes", s.bytes)?;
        }
        Ok(d)
    }

    /// Whether the file is finished.
    #[getter]
    fn closed(&self) -> bool {
        self.rec.is_none()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<McapRecorder>()?;
    Ok(())
}
