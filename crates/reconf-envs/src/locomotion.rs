//! Section 2.4's quadruped walking under a policy (the thesis's future work, chapter 5) as a
//! task of [`Env`](crate::Env): the core of `reconf/QuadrupedLocomotion-v0`. The robot, its
//! controller, the reward terms and the design's effect are `reconf_robot::locomotion`'s;
//! this adapter gives them the task interface (the design space, the observation of the last
//! step, model failures as the episode's end) so that [`Env`](crate::Env) draws the design,
//! counts the steps and sums the return as for the reach tasks.
//!
//! The task has no goal: the nominal goal is the origin and the goal radius zero. A step's
//! `success` holds when the episode reaches its step limit without a fall.

use reconf_robot::locomotion::{DESIGN_BOUNDS, DESIGN_NAMES, HAND_WALK_DESIGN, OBSERVATION_LEN, TERM_NAMES};
use reconf_robot::{Locomotion, LocomotionConfig};

use crate::design::DesignSpace;
use crate::env::{EnvView, TaskStep};
use crate::{MAX_TERMS, Result};

/// See the module docs.
#[derive(Debug)]
pub(crate) struct LocomotionTask {
    task: Locomotion,
    /// The observation after the last start or step (zeros after a failed step: the robot's
    /// state is then no result).
    obs: [f64; OBSERVATION_LEN],
    steps: usize,
}

impl LocomotionTask {
    /// Builds the robot and runs the walking set-up once (about a second).
    pub(crate) fn new(config: LocomotionConfig) -> Result<Self> {
        let task = Locomotion::new(config)?;
        let mut obs = [0.0; OBSERVATION_LEN];
        task.observe(&mut obs)?;
        Ok(Self { task, obs, steps: 0 })
    }

    pub(crate) fn task(&self) -> &Locomotion {
        &self.task
    }

    pub(crate) fn default_stiffness(&self) -> &[f64] {
        &HAND_WALK_DESIGN
    }

    pub(crate) fn design_space(&self) -> DesignSpace {
        DesignSpace::named(&DESIGN_NAMES, &DESIGN_BOUNDS)
    }

    pub(crate) fn has_goal(&self) -> bool {
        false
    }

    pub(crate) fn action_len(&self) -> usize {
        4
    }

    pub(crate) fn nominal_goal_m(&self) -> [f64; 3] {
        [0.0; 3]
    }

    pub(crate) fn goal_radius_m(&self) -> f64 {
        0.0
    }

    pub(crate) fn success_radius_m(&self) -> f64 {
        0.0
    }

    pub(crate) fn max_steps(&self) -> usize {
        self.task.max_steps()
    }

    pub(crate) fn term_names(&self) -> &'static [&'static str] {
        &TERM_NAMES
    }

    pub(crate) fn observation_len(&self) -> usize {
        OBSERVATION_LEN
    }

    pub(crate) fn observation_names(&self) -> Vec<String> {
        Locomotion::observation_names()
    }

    /// No goal: no distance to it.
    pub(crate) fn distance_m(&self, _goal: [f64; 3]) -> f64 {
        0.0
    }

    pub(crate) fn start(&mut self, design: &[f64], _goal: [f64; 3]) -> Result<()> {
        self.steps = 0;
        self.task.start(design)?;
        self.task.observe(&mut self.obs)?;
        Ok(())
    }

    pub(crate) fn advance(
        &mut self,
        action: &[f64],
        _design: &[f64],
        _goal: [f64; 3],
    ) -> std::result::Result<TaskStep, String> {
        self.steps += 1;
        let a = [action[0], action[1], action[2], action[3]];
        let (task, obs) = (&mut self.task, &mut self.obs);
        let step = task.advance(a).and_then(|s| task.observe(obs).map(|()| s));
        let s = step.map_err(|e| {
            *obs = [0.0; OBSERVATION_LEN];
            e.to_string()
        })?;
        let mut terms = [0.0; MAX_TERMS];
        terms[..TERM_NAMES.len()].copy_from_slice(&s.terms);
        Ok(TaskStep {
            terms,
            terminated: s.fallen,
            success: !s.fallen && self.steps >= self.task.max_steps(),
            collision: false,
            distance_mm: 0.0,
            forward_mm: s.forward_mm,
            contact: None,
        })
    }

    /// No stack to draw (the robot records itself); the episode's clock.
    pub(crate) fn view(&self) -> EnvView<'_> {
        EnvView {
            modules: &[],
            shapes: &[],
            obstacles: &[],
            base_plane: true,
            payload: None,
            goal_m: [0.0; 3],
            end_effector_m: [0.0; 3],
            tendon_m: [0.0; 3],
            tensions_n: [0.0; 3],
            energy_j: 0.0,
            time_s: self.task.time_s(),
            step: 0,
        }
    }

    pub(crate) fn observe(&self, _design: &[f64], _goal: [f64; 3], obs: &mut [f64]) {
        obs.copy_from_slice(&self.obs);
    }
}
