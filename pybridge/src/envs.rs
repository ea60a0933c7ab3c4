//! The reach environments' cores (`reconf_envs`): one environment (`EnvCore`, wrapped by the
//! `gymnasium.Env` classes of `reconf.envs`) and a batch stepped over all cores with the GIL
//! released (`BatchCore`, wrapped by the vector environments). Settings arrive as the JSON of
//! the constructor keywords, so that an unknown keyword is refused by name.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use reconf_envs::env::Episode;
use reconf_envs::{Batch, DesignDistribution, Env, EnvError, MAX_TERMS, StepResult, TaskConfig};

use crate::errors;

fn env_err(e: EnvError) -> PyErr {
    match e {
        EnvError::NotReset => PyRuntimeError::new_err(e.to_string()),
        other => errors::InvalidParameterError::new_err(other.to_string()),
    }
}

fn config(json: &str) -> PyResult<TaskConfig> {
    serde_json::from_str(json).map_err(|e| errors::InvalidParameterError::new_err(format!("environment settings: {e}")))
}

fn goal3(goal_mm: Option<Vec<f64>>) -> PyResult<Option<[f64; 3]>> {
    match goal_mm {
        None => Ok(None),
        Some(g) if g.len() == 3 => Ok(Some([g[0], g[1], g[2]])),
        Some(g) => {
            Err(errors::InvalidParameterError::new_err(format!("goal_mm has {} entries: give x, y, z", g.len())))
        }
    }
}

fn design_from(mean: Vec<f64>, std: Vec<f64>, goal_gain: Option<Vec<f64>>) -> PyResult<DesignDistribution> {
    let n = mean.len();
    DesignDistribution::new(mean, std, goal_gain.unwrap_or_else(|| vec![0.0; 3 * n])).map_err(env_err)
}

fn design_dict<'py>(py: Python<'py>, d: &DesignDistribution) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("mean", PyArray1::from_slice(py, &d.mean))?;
    out.set_item("std", PyArray1::from_slice(py, &d.std))?;
    out.set_item("goal_gain", PyArray1::from_slice(py, &d.goal_gain).reshape([d.len(), 3])?)?;
    Ok(out)
}

fn step_info<'py>(py: Python<'py>, env: &Env, r: &StepResult) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    for (name, v) in env.term_names().iter().zip(r.terms) {
        info.set_item(format!("reward_{name}"), v)?;
    }
    info.set_item("distance_mm", r.distance_mm)?;
    info.set_item("is_success", r.success)?;
    info.set_item("collision", r.collision)?;
    if let Some(e) = &r.error {
        info.set_item("error", e)?;
    }
    if let Some(c) = &r.contact {
        info.set_item("contact", c)?;
    }
    Ok(info)
}

fn episode_dict<'py>(py: Python<'py>, e: &Episode) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("r", e.ret)?;
    d.set_item("l", e.length)?;
    d.set_item("is_success", e.success)?;
    d.set_item("final_distance_mm", e.final_distance_mm)?;
    d.set_item("design_raw", PyArray1::from_slice(py, &e.design_raw))?;
    d.set_item("stiffness", PyArray1::from_slice(py, &e.stiffness))?;
    d.set_item("goal_mm", PyArray1::from_slice(py, &e.goal_mm))?;
    Ok(d)
}

/// `(observation, reward, terminated, truncated, info)`.
type StepTuple<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, bool, Bound<'py, PyDict>);

/// One reach environment (settings: the JSON of the keywords with `"task"`).
#[pyclass(module = "reconf._native")]
#[derive(Debug)]
pub struct EnvCore {
    pub(crate) env: Env,
    obs: Vec<f64>,
    /// The last step and its action (what a recorder writes).
    pub(crate) last: Option<(StepResult, [f64; 3])>,
}

#[pymethods]
impl EnvCore {
    #[new]
    fn new(settings_json: &str) -> PyResult<Self> {
        let env = Env::new(config(settings_json)?).map_err(env_err)?;
        let obs = vec![0.0; env.observation_len()];
        Ok(Self { env, obs, last: None })
    }

    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.env.observation_names()
    }

    #[getter]
    fn term_names(&self) -> Vec<&'static str> {
        self.env.term_names().to_vec()
    }

    #[getter]
    fn design_len(&self) -> usize {
        self.env.design_len()
    }

    #[getter]
    fn max_steps(&self) -> usize {
        self.env.max_steps()
    }

    #[getter]
    fn nominal_goal_mm(&self) -> Vec<f64> {
        self.env.nominal_goal_mm().to_vec()
    }

    #[getter]
    fn goal_mm(&self) -> Vec<f64> {
        self.env.goal_mm().to_vec()
    }

    #[getter]
    fn stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.env.stiffness())
    }

    fn design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        design_dict(py, self.env.design())
    }

    #[pyo3(signature = (mean, std, goal_gain=None))]
    fn set_design(&mut self, mean: Vec<f64>, std: Vec<f64>, goal_gain: Option<Vec<f64>>) -> PyResult<()> {
        self.env.set_design(design_from(mean, std, goal_gain)?).map_err(env_err)
    }

    #[pyo3(signature = (seed=None, stiffness=None, goal_mm=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        stiffness: Option<Vec<f64>>,
        goal_mm: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let goal = goal3(goal_mm)?;
        self.env.reset(seed, stiffness.as_deref(), goal, &mut self.obs).map_err(env_err)?;
        self.last = None;
        Ok(PyArray1::from_slice(py, &self.obs))
    }

    /// One step: `(observation, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: PyReadonlyArray1<'py, f64>) -> PyResult<StepTuple<'py>> {
        let a = action.as_slice()?.to_vec();
        let r = self.env.step(&a, &mut self.obs).map_err(env_err)?;
        let info = step_info(py, &self.env, &r)?;
        let mut clipped = [0.0; 3];
        for (c, v) in clipped.iter_mut().zip(&a) {
            *c = v.clamp(-1.0, 1.0);
        }
        self.last = Some((r.clone(), clipped));
        if r.terminated || r.truncated {
            info.set_item("episode_record", episode_dict(py, &self.env.episode())?)?;
        }
        Ok((PyArray1::from_slice(py, &self.obs), r.reward, r.terminated, r.truncated, info))
    }

    fn episode<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        episode_dict(py, &self.env.episode())
    }
}

/// A batch of reach environments stepped in parallel (rayon), the GIL released.
#[pyclass(module = "reconf._native")]
#[derive(Debug)]
pub struct BatchCore {
    batch: Batch,
    obs_len: usize,
    design_len: usize,
    term_names: Vec<&'static str>,
}

#[pymethods]
impl BatchCore {
    #[new]
    fn new(settings_json: &str, num_envs: usize) -> PyResult<Self> {
        let batch = Batch::new(&config(settings_json)?, num_envs).map_err(env_err)?;
        let env = &batch.slots()[0].env;
        let (obs_len, design_len, term_names) = (env.observation_len(), env.design_len(), env.term_names().to_vec());
        Ok(Self { batch, obs_len, design_len, term_names })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.batch.slots()[0].env.observation_names()
    }

    #[getter]
    fn term_names(&self) -> Vec<&'static str> {
        self.term_names.clone()
    }

    #[getter]
    fn design_len(&self) -> usize {
        self.design_len
    }

    #[getter]
    fn max_steps(&self) -> usize {
        self.batch.slots()[0].env.max_steps()
    }

    #[getter]
    fn nominal_goal_mm(&self) -> Vec<f64> {
        self.batch.slots()[0].env.nominal_goal_mm().to_vec()
    }

    #[pyo3(signature = (mean, std, goal_gain=None))]
    fn set_design(&mut self, mean: Vec<f64>, std: Vec<f64>, goal_gain: Option<Vec<f64>>) -> PyResult<()> {
        self.batch.set_design(&design_from(mean, std, goal_gain)?).map_err(env_err)
    }

    fn design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        design_dict(py, self.batch.slots()[0].env.design())
    }

    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut flat = Vec::with_capacity(self.batch.len() * self.obs_len);
        for s in self.batch.slots() {
            flat.extend_from_slice(&s.obs);
        }
        PyArray1::from_vec(py, flat).reshape([self.batch.len(), self.obs_len])
    }

    /// Resets every environment (`seed + i`); returns the observations.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let batch = &mut self.batch;
        py.detach(|| batch.reset(seed)).map_err(env_err)?;
        self.observations(py)
    }

    /// Resets environment `i` with an explicit design and/or goal; returns its observation.
    #[pyo3(signature = (i, seed=None, stiffness=None, goal_mm=None))]
    fn reset_one<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        seed: Option<u64>,
        stiffness: Option<Vec<f64>>,
        goal_mm: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.batch.reset_one(i, seed, stiffness.as_deref(), goal3(goal_mm)?).map_err(env_err)?;
        Ok(PyArray1::from_slice(py, &self.batch.slots()[i].obs))
    }

    /// Steps every environment with `actions` (`num_envs x 3`). Returns a dict of arrays:
    /// `obs`, `reward`, `terminated`, `truncated`, `success`, `collision`, `distance_mm`,
    /// `terms` (`num_envs x len(term_names)`), `done`, and for the environments that are
    /// `done` (reset in this step): `final_obs`, `ep_return`, `ep_length`, `ep_success`,
    /// `ep_final_distance_mm`, `ep_design_raw`, `ep_stiffness`, `ep_goal_mm`; `errors`: a list of
    /// `None` or the reason a model failed.
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
        let a = actions.as_array();
        let n = self.batch.len();
        if a.shape() != [n, 3] {
            return Err(errors::InvalidParameterError::new_err(format!(
                "actions of shape {:?}: need ({n}, 3)",
                a.shape()
            )));
        }
        let flat: Vec<f64> = a.iter().copied().collect();
        let batch = &mut self.batch;
        py.detach(|| batch.step(&flat)).map_err(env_err)?;
        let (k, d, t) = (self.obs_len, self.design_len, self.term_names.len());
        let slots = self.batch.slots();
        let mut obs = Vec::with_capacity(n * k);
        let mut final_obs = vec![0.0; n * k];
        let mut terms = Vec::with_capacity(n * t);
        let mut ep_raw = vec![0.0; n * d];
        let mut ep_stiff = vec![0.0; n * d];
        let mut ep_goal = vec![0.0; n * 3];
        let (mut ep_ret, mut ep_len, mut ep_succ, mut ep_dist) =
            (vec![0.0; n], vec![0u64; n], vec![false; n], vec![0.0; n]);
        let errors_list = PyList::empty(py);
        for (i, s) in slots.iter().enumerate() {
            obs.extend_from_slice(&s.obs);
            terms.extend_from_slice(&s.result.terms[..t.min(MAX_TERMS)]);
            errors_list.append(s.result.error.as_deref())?;
            if s.done {
                final_obs[i * k..(i + 1) * k].copy_from_slice(&s.final_obs);
                ep_raw[i * d..(i + 1) * d].copy_from_slice(&s.end.design_raw);
                ep_stiff[i * d..(i + 1) * d].copy_from_slice(&s.end.stiffness);
                ep_goal[i * 3..(i + 1) * 3].copy_from_slice(&s.end.goal_mm);
                ep_ret[i] = s.end.ret;
                ep_len[i] = s.end.length as u64;
                ep_succ[i] = s.end.success;
                ep_dist[i] = s.end.final_distance_mm;
            }
        }
        let col = |f: fn(&reconf_envs::batch::Slot) -> f64| slots.iter().map(f).collect::<Vec<f64>>();
        let flag = |f: fn(&reconf_envs::batch::Slot) -> bool| slots.iter().map(f).collect::<Vec<bool>>();
        let out = PyDict::new(py);
        out.set_item("obs", PyArray1::from_vec(py, obs).reshape([n, k])?)?;
        out.set_item("reward", PyArray1::from_vec(py, col(|s| s.result.reward)))?;
        out.set_item("terminated", PyArray1::from_vec(py, flag(|s| s.result.terminated)))?;
        out.set_item("truncated", PyArray1::from_vec(py, flag(|s| s.result.truncated)))?;
        out.set_item("success", PyArray1::from_vec(py, flag(|s| s.result.success)))?;
        out.set_item("collision", PyArray1::from_vec(py, flag(|s| s.result.collision)))?;
        out.set_item("distance_mm", PyArray1::from_vec(py, col(|s| s.result.distance_mm)))?;
        out.set_item("terms", PyArray1::from_vec(py, terms).reshape([n, t])?)?;
        out.set_item("done", PyArray1::from_vec(py, flag(|s| s.done)))?;
        out.set_item("final_obs", PyArray1::from_vec(py, final_obs).reshape([n, k])?)?;
        out.set_item("ep_return", PyArray1::from_vec(py, ep_ret))?;
        out.set_item("ep_length", PyArray1::from_vec(py, ep_len))?;
        out.set_item("ep_success", PyArray1::from_vec(py, ep_succ))?;
        out.set_item("ep_final_distance_mm", PyArray1::from_vec(py, ep_dist))?;
        out.set_item("ep_design_raw", PyArray1::from_vec(py, ep_raw).reshape([n, d])?)?;
        out.set_item("ep_stiffness", PyArray1::from_vec(py, ep_stiff).reshape([n, d])?)?;
        out.set_item("ep_goal_mm", PyArray1::from_vec(py, ep_goal).reshape([n, 3])?)?;
        out.set_item("errors", errors_list)?;
        Ok(out)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<EnvCore>()?;
    m.add_class::<BatchCore>()?;
    Ok(())
}
