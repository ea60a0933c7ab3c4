//! `n` environments stepped in parallel over the rayon pool, resetting each as its episode
//! ends (in the same step, keeping the final observation and the episode's record): the core
//! of the Python vector environments.

use rayon::prelude::*;

use crate::design::DesignDistribution;
use crate::env::{Env, Episode, StepResult, TaskConfig};
use crate::{Result, invalid};

/// One environment of the batch with its buffers.
#[derive(Debug)]
pub struct Slot {
    /// The environment.
    pub env: Env,
    /// Its observation (after auto-reset: the new episode's first).
    pub obs: Vec<f64>,
    /// The observation the finished episode ended with (valid when [`Self::done`]).
    pub final_obs: Vec<f64>,
    /// The last step's outcome.
    pub result: StepResult,
    /// The episode ended at the last step (and the environment was reset).
    pub done: bool,
    /// The finished episode (valid when [`Self::done`]; its buffers are reused).
    pub end: Episode,
}

/// See the module docs. Environment `i` is seeded with `seed + i` at [`Batch::reset`]; later
/// resets continue each one's stream, so the batch matches `n` single environments seeded the
/// same way step for step.
#[derive(Debug)]
pub struct Batch {
    slots: Vec<Slot>,
}

impl Batch {
    /// `n` environments of `config`.
    pub fn new(config: &TaskConfig, n: usize) -> Result<Self> {
        if n == 0 || n > 4096 {
            return Err(invalid(format!("num_envs = {n}: give 1 to 4096")));
        }
        // In parallel: building an environment can take a while (the quadruped's set-up).
        let slots = (0..n)
            .into_par_iter()
            .map(|_| {
                let env = Env::new(config.clone())?;
                let k = env.observation_len();
                Ok(Slot {
                    env,
                    obs: vec![0.0; k],
                    final_obs: vec![0.0; k],
                    result: StepResult::default(),
                    done: false,
                    end: Episode::default(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { slots })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The environments and their buffers.
    pub fn slots(&self) -> &[Slot] {
        &self.slots
    }

    /// Environment `i`.
    pub fn env_mut(&mut self, i: usize) -> Option<&mut Env> {
        self.slots.get_mut(i).map(|s| &mut s.env)
    }

    /// Sets every environment's design distribution (from their next reset).
    pub fn set_design(&mut self, design: &DesignDistribution) -> Result<()> {
        self.slots.iter_mut().try_for_each(|s| s.env.set_design(design.clone()))
    }

    /// Resets every environment (`seed + i` when `seed` is given), in parallel.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        self.slots.par_iter_mut().enumerate().try_for_each(|(i, s)| {
            s.done = false;
            s.env.reset(seed.map(|v| v.wrapping_add(i as u64)), None, None, &mut s.obs)
        })
    }

    /// Resets environment `i` alone with an explicit stiffness and/or goal.
    pub fn reset_one(
        &mut self,
        i: usize,
        seed: Option<u64>,
        stiffness: Option<&[f64]>,
        goal_mm: Option<[f64; 3]>,
    ) -> Result<()> {
        let n = self.slots.len();
        let s = self.slots.get_mut(i).ok_or_else(|| invalid(format!("environment {i} of {n}")))?;
        s.done = false;
        s.env.reset(seed, stiffness, goal_mm, &mut s.obs)
    }

    /// Length of each environment's action.
    pub fn action_len(&self) -> usize {
        self.slots[0].env.action_len()
    }

    /// Steps every environment with its row of `actions` (`n x action_len`, row-major), in
    /// parallel; an environment whose episode ends is reset at once (see [`Slot`]).
    pub fn step(&mut self, actions: &[f64]) -> Result<()> {
        let k = self.action_len();
        if actions.len() != k * self.slots.len() {
            return Err(invalid(format!(
                "actions: {} numbers for {} environments x {k}",
                actions.len(),
                self.slots.len()
            )));
        }
        self.slots.par_iter_mut().zip(actions.par_chunks(k)).try_for_each(|(s, a)| {
            s.result = s.env.step(a, &mut s.obs)?;
            s.done = s.result.terminated || s.result.truncated;
            if s.done {
                s.final_obs.copy_from_slice(&s.obs);
                let (ret, length) = s.env.episode_return();
                s.end.ret = ret;
                s.end.length = length;
                s.end.success = s.result.success;
                s.end.final_distance_mm = s.result.distance_mm;
                s.end.final_forward_mm = s.result.forward_mm;
                s.end.design_raw.clear();
                s.end.design_raw.extend_from_slice(s.env.design_raw());
                s.end.stiffness.clear();
                s.end.stiffness.extend_from_slice(s.env.stiffness());
                s.end.goal_mm = s.env.goal_mm();
                s.env.reset(None, None, None, &mut s.obs)?;
            }
            Ok(())
        })
    }
}
