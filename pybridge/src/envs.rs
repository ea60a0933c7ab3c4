//! The environments' cores (`reconf_envs`: the reach tasks and the quadruped's locomotion):
//! one environment (`EnvCore`, wrapped by the `gymnasium.Env` classes of `reconf.envs`) and a
//! batch stepped over all cores (`BatchCore`, wrapped by the vector environments), the GIL
//! released while they step. Settings arrive as the JSON of the constructor keywords with
//! `"task"`, so that an unknown keyword is refused by name.

use std::collections::BTreeMap;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use reconf_envs::env::Episode;
use reconf_envs::{Batch, DesignDistribution, Env, MAX_ACTIONS, MAX_TERMS, StepResult, TaskConfig, TaskKind};
use reconf_record::RobotRecorder;

use crate::errors;
use crate::locomotion;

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

fn design_from(env: &Env, mean: Vec<f64>, std: Vec<f64>, goal_gain: Option<Vec<f64>>) -> PyResult<DesignDistribution> {
    let n = mean.len();
    env.design_distribution(mean, std, goal_gain.unwrap_or_else(|| vec![0.0; 3 * n])).map_err(errors::env)
}

fn design_dict<'py>(py: Python<'py>, d: &DesignDistribution) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("mean", PyArray1::from_slice(py, &d.mean))?;
    out.set_item("std", PyArray1::from_slice(py, &d.std))?;
    out.set_item("goal_gain", PyArray1::from_slice(py, &d.goal_gain).reshape([d.len(), 3])?)?;
    Ok(out)
}

/// The name Python's vector environments know a task by.
fn task_name(kind: TaskKind) -> &'static str {
    match kind {
        TaskKind::Kinematic => "kinematic",
        TaskKind::Physics => "physics",
        TaskKind::Locomotion => "locomotion",
    }
}

/// The `info` of a step (`reward_<term>` for every term, then the task's own entries).
fn step_info<'py>(py: Python<'py>, env: &Env, r: &StepResult) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    for (name, v) in env.term_names().iter().zip(r.terms) {
        info.set_item(format!("reward_{name}"), v)?;
    }
    if env.kind() == TaskKind::Locomotion {
        info.set_item("forward_mm", r.forward_mm)?;
        info.set_item("fallen", r.terminated)?;
    } else {
        info.set_item("distance_mm", r.distance_mm)?;
        info.set_item("collision", r.collision)?;
    }
    info.set_item("is_success", r.success)?;
    if let Some(e) = &r.error {
        info.set_item("error", e)?;
    }
    if let Some(c) = &r.contact {
        info.set_item("contact", c)?;
    }
    Ok(info)
}

/// The record of an episode: return and length, then the reach tasks' outcome and draw, or
/// the quadruped's distance walked and design.
fn episode_dict<'py>(py: Python<'py>, kind: TaskKind, e: &Episode) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("r", e.ret)?;
    d.set_item("l", e.length)?;
    if kind == TaskKind::Locomotion {
        d.set_item("forward_mm", e.final_forward_mm)?;
        d.set_item("design", e.stiffness.clone())?;
    } else {
        d.set_item("is_success", e.success)?;
        d.set_item("final_distance_mm", e.final_distance_mm)?;
        add_draw(&d, e)?;
    }
    Ok(d)
}

/// The episode's design draw and goal (what the co-optimisation reads).
fn add_draw(d: &Bound<'_, PyDict>, e: &Episode) -> PyResult<()> {
    let py = d.py();
    d.set_item("design_raw", PyArray1::from_slice(py, &e.design_raw))?;
    d.set_item("stiffness", PyArray1::from_slice(py, &e.stiffness))?;
    d.set_item("goal_mm", PyArray1::from_slice(py, &e.goal_mm))
}

/// Adds the record of the episode that ended at this step (`episode_record`; the quadruped's
/// draw beside it, where its environment has always reported it).
fn add_episode(info: &Bound<'_, PyDict>, kind: TaskKind, e: &Episode) -> PyResult<()> {
    if kind == TaskKind::Locomotion {
        add_draw(info, e)?;
    }
    info.set_item("episode_record", episode_dict(info.py(), kind, e)?)
}

/// `(observation, reward, terminated, truncated, info)`.
type StepTuple<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, bool, Bound<'py, PyDict>);

/// One environment (settings: the JSON of the keywords with `"task"`).
#[pyclass(module = "reconf._native")]
#[derive(Debug)]
pub struct EnvCore {
    pub(crate) env: Env,
    obs: Vec<f64>,
    /// The last step and its clipped action (what a recorder writes).
    pub(crate) last: Option<(StepResult, [f64; MAX_ACTIONS])>,
    /// The quadruped's recording, while one is open.
    robot_recorder: Option<RobotRecorder>,
}

#[pymethods]
impl EnvCore {
    #[new]
    fn new(py: Python<'_>, settings_json: &str) -> PyResult<Self> {
        let config = config(settings_json)?;
        let env = py.detach(|| Env::new(config)).map_err(errors::env)?;
        let obs = vec![0.0; env.observation_len()];
        Ok(Self { env, obs, last: None, robot_recorder: None })
    }

    #[getter]
    fn task(&self) -> &'static str {
        task_name(self.env.kind())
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
    fn action_len(&self) -> usize {
        self.env.action_len()
    }

    #[getter]
    fn design_len(&self) -> usize {
        self.env.design_len()
    }

    #[getter]
    fn design_names(&self) -> Vec<String> {
        self.env.design_space().names().to_vec()
    }

    #[getter]
    fn design_bounds(&self) -> Vec<[f64; 2]> {
        self.env.design_space().bounds().to_vec()
    }

    #[getter]
    fn default_design(&self) -> Vec<f64> {
        self.env.default_design().to_vec()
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

    #[getter]
    fn time_s(&self) -> f64 {
        self.env.view().time_s
    }

    fn design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        design_dict(py, self.env.design())
    }

    #[pyo3(signature = (mean, std, goal_gain=None))]
    fn set_design(&mut self, mean: Vec<f64>, std: Vec<f64>, goal_gain: Option<Vec<f64>>) -> PyResult<()> {
        let design = design_from(&self.env, mean, std, goal_gain)?;
        self.env.set_design(design).map_err(errors::env)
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
        let (env, obs) = (&mut self.env, &mut self.obs);
        py.detach(|| env.reset(seed, stiffness.as_deref(), goal, obs)).map_err(errors::env)?;
        self.last = None;
        Ok(PyArray1::from_slice(py, &self.obs))
    }

    /// One step: `(observation, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: PyReadonlyArray1<'py, f64>) -> PyResult<StepTuple<'py>> {
        let a = action.as_slice()?;
        let (env, obs) = (&mut self.env, &mut self.obs);
        let r = py.detach(|| env.step(a, obs)).map_err(errors::env)?;
        if let (Some(rec), None) = (self.robot_recorder.as_mut(), &r.error) {
            locomotion::record_step(rec, &self.env)?;
        }
        let info = step_info(py, &self.env, &r)?;
        if r.terminated || r.truncated {
            add_episode(&info, self.env.kind(), &self.env.episode())?;
        }
        let mut clipped = [0.0; MAX_ACTIONS];
        for (c, v) in clipped.iter_mut().zip(a) {
            *c = v.clamp(-1.0, 1.0);
        }
        let reward = r.reward;
        let (terminated, truncated) = (r.terminated, r.truncated);
        self.last = Some((r, clipped));
        Ok((PyArray1::from_slice(py, &self.obs), reward, terminated, truncated, info))
    }

    fn episode<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        episode_dict(py, self.env.kind(), &self.env.episode())
    }

    /// Records every later step of the quadruped (bodies, legs, the `/robot` state;
    /// Foxglove) to an MCAP file until `stop_recording`; `metadata` goes into `reconf.run`.
    #[pyo3(signature = (path, metadata=None))]
    fn start_recording(
        &mut self,
        path: std::path::PathBuf,
        metadata: Option<BTreeMap<String, String>>,
    ) -> PyResult<()> {
        if self.robot_recorder.is_some() {
            return Err(errors::StateError::new_err("a recording is already open: stop_recording() first"));
        }
        self.robot_recorder = Some(locomotion::start_recording(&self.env, &path, metadata.unwrap_or_default())?);
        Ok(())
    }

    /// Finishes the recording; returns the number of messages written (0 when none was open).
    fn stop_recording(&mut self) -> PyResult<u64> {
        match self.robot_recorder.take() {
            Some(rec) => Ok(rec.finish().map_err(errors::record)?.messages),
            None => Ok(0),
        }
    }

    /// The quadruped's centre of mass (mm), heading (rad) and four feet (mm) now.
    fn pose(&self) -> PyResult<locomotion::Pose> {
        locomotion::pose(&self.env)
    }
}

/// A batch of environments stepped in parallel (rayon), the GIL released.
#[pyclass(module = "reconf._native")]
#[derive(Debug)]
pub struct BatchCore {
    batch: Batch,
    obs_len: usize,
    action_len: usize,
    design_len: usize,
    term_names: Vec<&'static str>,
}

impl BatchCore {
    fn first(&self) -> &Env {
        &self.batch.slots()[0].env
    }
}

#[pymethods]
impl BatchCore {
    #[new]
    fn new(py: Python<'_>, settings_json: &str, num_envs: usize) -> PyResult<Self> {
        let config = config(settings_json)?;
        let batch = py.detach(|| Batch::new(&config, num_envs)).map_err(errors::env)?;
        let env = &batch.slots()[0].env;
        let (obs_len, action_len, design_len) = (env.observation_len(), env.action_len(), env.design_len());
        let term_names = env.term_names().to_vec();
        Ok(Self { batch, obs_len, action_len, design_len, term_names })
    }

    #[getter]
    fn task(&self) -> &'static str {
        task_name(self.first().kind())
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.first().observation_names()
    }

    #[getter]
    fn term_names(&self) -> Vec<&'static str> {
        self.term_names.clone()
    }

    #[getter]
    fn action_len(&self) -> usize {
        self.action_len
    }

    #[getter]
    fn design_len(&self) -> usize {
        self.design_len
    }

    #[getter]
    fn design_names(&self) -> Vec<String> {
        self.first().design_space().names().to_vec()
    }

    #[getter]
    fn design_bounds(&self) -> Vec<[f64; 2]> {
        self.first().design_space().bounds().to_vec()
    }

    #[getter]
    fn default_design(&self) -> Vec<f64> {
        self.first().default_design().to_vec()
    }

    #[getter]
    fn max_steps(&self) -> usize {
        self.first().max_steps()
    }

    #[getter]
    fn nominal_goal_mm(&self) -> Vec<f64> {
        self.first().nominal_goal_mm().to_vec()
    }

    #[pyo3(signature = (mean, std, goal_gain=None))]
    fn set_design(&mut self, mean: Vec<f64>, std: Vec<f64>, goal_gain: Option<Vec<f64>>) -> PyResult<()> {
        let design = design_from(self.first(), mean, std, goal_gain)?;
        self.batch.set_design(&design).map_err(errors::env)
    }

    fn design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        design_dict(py, self.first().design())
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
        py.detach(|| batch.reset(seed)).map_err(errors::env)?;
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
        let goal = goal3(goal_mm)?;
        let batch = &mut self.batch;
        py.detach(|| batch.reset_one(i, seed, stiffness.as_deref(), goal)).map_err(errors::env)?;
        Ok(PyArray1::from_slice(py, &self.batch.slots()[i].obs))
    }

    /// Steps every environment with `actions` (`num_envs x action_len`). Returns a dict of
    /// arrays: `obs`, `reward`, `terminated`, `truncated`, `success`, `collision`,
    /// `distance_mm`, `forward_mm`, `terms` (`num_envs x len(term_names)`), `done`, and for the
    /// environments that are `done` (reset in this step): `final_obs`, `ep_return`,
    /// `ep_length`, `ep_success`, `ep_final_distance_mm`, `ep_final_forward_mm`,
    /// `ep_design_raw`, `ep_stiffness`, `ep_goal_mm`; `errors`: a list of `None` or the reason
    /// a model failed.
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
        let a = actions.as_array();
        let n = self.batch.len();
        if a.shape() != [n, self.action_len] {
            return Err(errors::InvalidParameterError::new_err(format!(
                "actions of shape {:?}: need ({n}, {})",
                a.shape(),
                self.action_len
            )));
        }
        let flat: Vec<f64> = a.iter().copied().collect();
        let batch = &mut self.batch;
        py.detach(|| batch.step(&flat)).map_err(errors::env)?;
        self.results(py)
    }
}

impl BatchCore {
    /// The last step's results as arrays (see [`BatchCore::step`]).
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.batch.len();
        let (k, d, t) = (self.obs_len, self.design_len, self.term_names.len());
        let slots = self.batch.slots();
        let mut obs = Vec::with_capacity(n * k);
        let mut final_obs = vec![0.0; n * k];
        let mut terms = Vec::with_capacity(n * t);
        let mut ep_raw = vec![0.0; n * d];
        let mut ep_stiff = vec![0.0; n * d];
        let mut ep_goal = vec![0.0; n * 3];
        let (mut ep_ret, mut ep_len, mut ep_succ, mut ep_dist, mut ep_forward) =
            (vec![0.0; n], vec![0u64; n], vec![false; n], vec![0.0; n], vec![0.0; n]);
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
                ep_forward[i] = s.end.final_forward_mm;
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
        out.set_item("forward_mm", PyArray1::from_vec(py, col(|s| s.result.forward_mm)))?;
        out.set_item("terms", PyArray1::from_vec(py, terms).reshape([n, t])?)?;
        out.set_item("done", PyArray1::from_vec(py, flag(|s| s.done)))?;
        out.set_item("final_obs", PyArray1::from_vec(py, final_obs).reshape([n, k])?)?;
        out.set_item("ep_return", PyArray1::from_vec(py, ep_ret))?;
        out.set_item("ep_length", PyArray1::from_vec(py, ep_len))?;
        out.set_item("ep_success", PyArray1::from_vec(py, ep_succ))?;
        out.set_item("ep_final_distance_mm", PyArray1::from_vec(py, ep_dist))?;
        out.set_item("ep_final_forward_mm", PyArray1::from_vec(py, ep_forward))?;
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
