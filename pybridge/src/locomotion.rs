//! The quadruped's own parts of `reconf/QuadrupedLocomotion-v0`, beside its environment core
//! (`EnvCore` over the locomotion task of `reconf_envs`): the robot's recording (bodies, legs,
//! the `/robot` state; Foxglove, as `reconf-cli simulate-robot --record`), its pose for
//! drawing, and the hand walking pattern as a policy.

use std::collections::BTreeMap;
use std::path::Path;

use pyo3::prelude::*;
use reconf_envs::Env;
use reconf_record::RobotRecorder;
use reconf_robot::Locomotion;

use crate::errors;

/// Centre of mass (mm), heading (rad) and the four feet (mm).
pub(crate) type Pose = ([f64; 3], f64, [[f64; 3]; 4]);

/// The walking robot of a locomotion environment; other environments have none.
fn robot(env: &Env) -> PyResult<&Locomotion> {
    env.locomotion().ok_or_else(|| {
        errors::InvalidParameterError::new_err(
            "only reconf/QuadrupedLocomotion-v0 has a robot (record the reach environments with RecordMcap)",
        )
    })
}

/// Opens a recording of `env`'s robot at `path`; `metadata` goes into `reconf.run`.
pub(crate) fn start_recording(env: &Env, path: &Path, metadata: BTreeMap<String, String>) -> PyResult<RobotRecorder> {
    let mut meta = metadata;
    meta.entry("source".into()).or_insert_with(|| "reconf/QuadrupedLocomotion-v0".into());
    RobotRecorder::create(path, Default::default(), robot(env)?.robot(), meta).map_err(errors::record)
}

/// Records the robot after a step (its latest 0.1 s sample).
pub(crate) fn record_step(recorder: &mut RobotRecorder, env: &Env) -> PyResult<()> {
    let task = robot(env)?;
    match task.last_sample() {
        Some(sample) => recorder.record(task.robot(), sample).map_err(errors::record),
        None => Ok(()),
    }
}

/// The robot's pose now, for drawing.
pub(crate) fn pose(env: &Env) -> PyResult<Pose> {
    let r = robot(env)?.robot();
    let c = r.centre_of_mass();
    let (_, heading) = r.heading();
    Ok((c.map(|v| v * 1e3).into(), heading, r.feet_m().map(|f| f.map(|v| v * 1e3))))
}

/// The walking sequencer's pattern at time `t_s` of a `cycle_s` cycle, as four actions.
#[pyfunction]
fn hand_walk_action(t_s: f64, cycle_s: f64) -> [f64; 4] {
    reconf_robot::locomotion::hand_walk_action(t_s, cycle_s)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(hand_walk_action, m)?)?;
    Ok(())
}
