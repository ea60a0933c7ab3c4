//! One environment: a task, its seeded random stream, its design distribution and the
//! book-keeping of the episode (step count, return, truncation at the step limit, the design
//! and goal it was drawn with). A task only `start`s and `advance`s.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use reconf_units::m_to_mm;
use serde::Deserialize;

use reconf_origami::collision::Obstacle;
use reconf_origami::{ModuleGeometry, ModuleShape};
use reconf_sim::Payload;

use crate::design::{DesignDistribution, DesignSpace};
use crate::kinematic::{KinematicReach, KinematicReachConfig};
use crate::locomotion::LocomotionTask;
use crate::physics::{PhysicsReach, PhysicsReachConfig};
use crate::{EnvError, MAX_ACTIONS, MAX_TERMS, Result, invalid};

/// Which task, with its settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "task", rename_all = "snake_case")]
pub enum TaskConfig {
    /// Section 4.2.2.
    Kinematic(KinematicReachConfig),
    /// Section 4.3.
    Physics(PhysicsReachConfig),
    /// Section 2.4's quadruped walking under a policy (`reconf/QuadrupedLocomotion-v0`).
    Locomotion(reconf_robot::LocomotionConfig),
}

/// Which task an environment runs (what its steps report beyond the common result).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// [`KinematicReach`].
    Kinematic,
    /// [`PhysicsReach`].
    Physics,
    /// The quadruped's locomotion.
    Locomotion,
}

/// What one step of a task returns to [`Env`].
#[derive(Debug, Clone, Default)]
pub(crate) struct TaskStep {
    pub terms: [f64; MAX_TERMS],
    pub terminated: bool,
    pub success: bool,
    pub collision: bool,
    pub distance_mm: f64,
    pub forward_mm: f64,
    pub contact: Option<String>,
}

#[derive(Debug)]
enum Task {
    Kinematic(Box<KinematicReach>),
    Physics(Box<PhysicsReach>),
    Locomotion(Box<LocomotionTask>),
}

macro_rules! task {
    ($self:expr, $t:ident => $e:expr) => {
        match $self {
            Task::Kinematic($t) => $e,
            Task::Physics($t) => $e,
            Task::Locomotion($t) => $e,
        }
    };
}

/// The outcome of one [`Env::step`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepResult {
    /// The reward: the sum of [`Self::terms`].
    pub reward: f64,
    /// The reward terms, named by [`Env::term_names`] (unused entries zero).
    pub terms: [f64; MAX_TERMS],
    /// The episode ended in the task (success, or a collision where that ends it).
    pub terminated: bool,
    /// The episode was cut: the step limit, or a model failure ([`Self::error`]).
    pub truncated: bool,
    /// The task's success test held at this step.
    pub success: bool,
    /// A collision at this step (kinematic task).
    pub collision: bool,
    /// Distance from the end effector to the goal, mm (reach tasks; 0 for locomotion).
    pub distance_mm: f64,
    /// Forward travel of the walking robot since the episode started, mm (locomotion; 0 for
    /// the reach tasks; NaN after a model failure).
    pub forward_mm: f64,
    /// Why the model failed, when it did (the step is then truncated with zero reward).
    pub error: Option<String>,
    /// What collided, when something did (part and obstacle, base plane or other part).
    pub contact: Option<String>,
}

/// What an environment looks like now, for drawing and recording (SI, base frame).
#[derive(Debug, Clone, Copy)]
pub struct EnvView<'a> {
    /// The stack.
    pub modules: &'a [ModuleGeometry],
    /// The module shapes now (the solver's equilibrium, or the simulator's plates).
    pub shapes: &'a [ModuleShape],
    /// The obstacles.
    pub obstacles: &'a [Obstacle],
    /// Whether the base plane is solid (the kinematic task's collision test).
    pub base_plane: bool,
    /// The payload on the top plate, if any.
    pub payload: Option<Payload>,
    /// The episode's goal, m.
    pub goal_m: [f64; 3],
    /// The end effector, m.
    pub end_effector_m: [f64; 3],
    /// Tendon displacements (pull from the rest length), m: achieved (kinematic) or desired
    /// (physics).
    pub tendon_m: [f64; 3],
    /// Tendon tensions, N.
    pub tensions_n: [f64; 3],
    /// Stored elastic energy, J.
    pub energy_j: f64,
    /// Time in the episode, s (physics: the simulation clock; kinematic: control steps times
    /// [`KINEMATIC_STEP_S`]).
    pub time_s: f64,
    /// Control steps taken in the episode.
    pub step: usize,
}

/// The nominal duration of a kinematic-task step, s. The kinematic model has no clock; its
/// recordings space the steps by the physics task's control period.
pub const KINEMATIC_STEP_S: f64 = 0.1;

/// The record of a finished episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Episode {
    /// Sum of the rewards.
    pub ret: f64,
    /// Steps taken.
    pub length: usize,
    /// The design's raw Gaussian sample (for the score function).
    pub design_raw: Vec<f64>,
    /// The design the episode ran with (the sample clipped to the bounds; the reach tasks'
    /// SVJ stiffnesses, N·m/rad).
    pub stiffness: Vec<f64>,
    /// The goal, mm.
    pub goal_mm: [f64; 3],
    /// Whether the last step met the success test.
    pub success: bool,
    /// Distance to the goal at the last step, mm.
    pub final_distance_mm: f64,
    /// Forward travel at the last step, mm (locomotion).
    pub final_forward_mm: f64,
}

/// One environment. Seeding: [`Env::reset`] with a seed restarts the random stream (goal and
/// design draws); without one it continues it, so a run is reproducible from its first seed.
#[derive(Debug)]
pub struct Env {
    task: Task,
    rng: ChaCha8Rng,
    space: DesignSpace,
    design: DesignDistribution,
    design_raw: Vec<f64>,
    stiffness: Vec<f64>,
    goal_m: [f64; 3],
    step: usize,
    ret: f64,
    running: bool,
    last_success: bool,
    last_distance_mm: f64,
    last_forward_mm: f64,
}

impl Env {
    /// A new environment (not yet reset) with the task's default design (seed 0 until reset).
    pub fn new(config: TaskConfig) -> Result<Self> {
        let task = match config {
            TaskConfig::Kinematic(c) => Task::Kinematic(Box::new(KinematicReach::new(c)?)),
            TaskConfig::Physics(c) => Task::Physics(Box::new(PhysicsReach::new(c)?)),
            TaskConfig::Locomotion(c) => Task::Locomotion(Box::new(LocomotionTask::new(c)?)),
        };
        let default = task!(&task, t => t.default_stiffness().to_vec());
        let space = task!(&task, t => t.design_space());
        let goal_m = task!(&task, t => t.nominal_goal_m());
        Ok(Self {
            design: DesignDistribution::fixed_within(&space, &default)?,
            design_raw: default.clone(),
            stiffness: default,
            space,
            task,
            rng: ChaCha8Rng::seed_from_u64(0),
            goal_m,
            step: 0,
            ret: 0.0,
            running: false,
            last_success: false,
            last_distance_mm: f64::NAN,
            last_forward_mm: 0.0,
        })
    }

    /// Which task this is.
    pub fn kind(&self) -> TaskKind {
        match self.task {
            Task::Kinematic(_) => TaskKind::Kinematic,
            Task::Physics(_) => TaskKind::Physics,
            Task::Locomotion(_) => TaskKind::Locomotion,
        }
    }

    /// The walking robot, for a locomotion environment (recording, drawing).
    pub fn locomotion(&self) -> Option<&reconf_robot::Locomotion> {
        match &self.task {
            Task::Locomotion(t) => Some(t.task()),
            _ => None,
        }
    }

    /// Length of the action vector (entries in [-1, 1]).
    pub fn action_len(&self) -> usize {
        task!(&self.task, t => t.action_len())
    }

    /// Length of the observation vector.
    pub fn observation_len(&self) -> usize {
        task!(&self.task, t => t.observation_len())
    }

    /// Name (with unit) of every observation entry.
    pub fn observation_names(&self) -> Vec<String> {
        task!(&self.task, t => t.observation_names())
    }

    /// Names of the reward terms (as many as the task uses).
    pub fn term_names(&self) -> &'static [&'static str] {
        task!(&self.task, t => t.term_names())
    }

    /// Number of design entries (the reach tasks: SVJ stiffnesses, 3 per module).
    pub fn design_len(&self) -> usize {
        self.space.len()
    }

    /// The design's entries: names and bounds.
    pub fn design_space(&self) -> &DesignSpace {
        &self.space
    }

    /// The design an episode runs with when none is drawn or given.
    pub fn default_design(&self) -> &[f64] {
        task!(&self.task, t => t.default_stiffness())
    }

    /// Step limit of an episode.
    pub fn max_steps(&self) -> usize {
        task!(&self.task, t => t.max_steps())
    }

    /// The nominal goal, mm.
    pub fn nominal_goal_mm(&self) -> [f64; 3] {
        task!(&self.task, t => t.nominal_goal_m()).map(m_to_mm)
    }

    /// The present goal, mm.
    pub fn goal_mm(&self) -> [f64; 3] {
        self.goal_m.map(m_to_mm)
    }

    /// The success radius about the goal, m.
    pub fn success_radius_m(&self) -> f64 {
        task!(&self.task, t => t.success_radius_m())
    }

    /// What the environment looks like now (for drawing and recording).
    pub fn view(&self) -> EnvView<'_> {
        let mut v = task!(&self.task, t => t.view());
        v.goal_m = self.goal_m;
        v.step = self.step;
        if matches!(self.task, Task::Kinematic(_)) {
            v.time_s = self.step as f64 * KINEMATIC_STEP_S;
        }
        v
    }

    /// The design the present episode runs with (the reach tasks: SVJ stiffnesses, N·m/rad).
    pub fn stiffness(&self) -> &[f64] {
        &self.stiffness
    }

    /// The design distribution drawn from at each reset without an explicit stiffness.
    pub fn design(&self) -> &DesignDistribution {
        &self.design
    }

    /// A distribution over this task's design (its bounds), checked.
    pub fn design_distribution(
        &self,
        mean: Vec<f64>,
        std: Vec<f64>,
        goal_gain: Vec<f64>,
    ) -> Result<DesignDistribution> {
        DesignDistribution::within(&self.space, mean, std, goal_gain)
    }

    /// Replaces the design distribution (takes effect at the next reset). It must be over
    /// this task's design (its length and bounds); a task without a goal takes no goal gain.
    pub fn set_design(&mut self, design: DesignDistribution) -> Result<()> {
        if design.len() != self.space.len() {
            return Err(invalid(format!(
                "design distribution of {} entries for a design of {}",
                design.len(),
                self.space.len()
            )));
        }
        if design.bounds != self.space.bounds() {
            return Err(invalid(format!(
                "design distribution within {:?}: this task's bounds are {:?}",
                design.bounds,
                self.space.bounds()
            )));
        }
        if !task!(&self.task, t => t.has_goal()) && design.goal_gain.iter().any(|w| *w != 0.0) {
            return Err(invalid("this task has no goal: goal_gain must be zero"));
        }
        self.design = design;
        Ok(())
    }

    /// The record of the episode so far (complete once it has ended).
    pub fn episode(&self) -> Episode {
        Episode {
            ret: self.ret,
            length: self.step,
            design_raw: self.design_raw.clone(),
            stiffness: self.stiffness.clone(),
            goal_mm: self.goal_mm(),
            success: self.last_success,
            final_distance_mm: self.last_distance_mm,
            final_forward_mm: self.last_forward_mm,
        }
    }

    /// The return and length of the episode so far (no allocation).
    pub fn episode_return(&self) -> (f64, usize) {
        (self.ret, self.step)
    }

    /// The raw design sample of this episode.
    pub fn design_raw(&self) -> &[f64] {
        &self.design_raw
    }

    /// Starts an episode and writes its first observation into `obs`. `seed` restarts the
    /// random stream; `stiffness` (the design: for the reach tasks N·m/rad within
    /// [`crate::STIFFNESS_BOUNDS`]) replaces the design draw; `goal_mm` replaces the goal draw.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        stiffness: Option<&[f64]>,
        goal_mm: Option<[f64; 3]>,
        obs: &mut [f64],
    ) -> Result<()> {
        self.check_obs(obs)?;
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let nominal = task!(&self.task, t => t.nominal_goal_m());
        let radius = task!(&self.task, t => t.goal_radius_m());
        // Goal: uniform in the ball about the nominal goal (direction from a normal draw,
        // radius from the cube root of a uniform draw).
        let mut x = [0.0; 3];
        self.goal_m = match goal_mm {
            Some(_) if !task!(&self.task, t => t.has_goal()) => {
                return Err(invalid("this task has no goal: give no goal_mm"));
            }
            Some(g) => {
                if g.iter().any(|v| !v.is_finite() || v.abs() > 1e4) {
                    return Err(invalid(format!("goal {g:?} mm: must be finite and within 10 m")));
                }
                g.map(|v| v * 1e-3)
            }
            None if radius > 0.0 => {
                let mut dir = [0.0f64; 3];
                loop {
                    for d in &mut dir {
                        *d = StandardNormal.sample(&mut self.rng);
                    }
                    let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
                    if n > 1e-12 {
                        dir.iter_mut().for_each(|d| *d /= n);
                        break;
                    }
                }
                let r = radius * self.rng.random::<f64>().cbrt();
                [0, 1, 2].map(|i| nominal[i] + r * dir[i])
            }
            None => nominal,
        };
        if radius > 0.0 {
            x = [0, 1, 2].map(|i| (self.goal_m[i] - nominal[i]) / radius);
        }
        match stiffness {
            Some(s) => {
                self.space.check(s)?;
                self.stiffness.copy_from_slice(s);
                self.design_raw.copy_from_slice(s);
            }
            None => self.design.sample(&mut self.rng, x, &mut self.design_raw, &mut self.stiffness),
        }
        let goal = self.goal_m;
        let stiff = &self.stiffness;
        task!(&mut self.task, t => t.start(stiff, goal))?;
        self.step = 0;
        self.ret = 0.0;
        self.running = true;
        self.last_success = false;
        self.last_forward_mm = 0.0;
        self.last_distance_mm = task!(&self.task, t => t.distance_m(goal)) * 1e3;
        task!(&self.task, t => t.observe(stiff, goal, obs));
        Ok(())
    }

    fn check_obs(&self, obs: &[f64]) -> Result<()> {
        let n = self.observation_len();
        if obs.len() != n {
            return Err(invalid(format!("observation buffer of {} entries, need {n}", obs.len())));
        }
        Ok(())
    }

    /// One step with `action` ([`Self::action_len`] entries in [-1, 1]; values outside are
    /// clipped, non-finite ones refused); writes the next observation into `obs`.
    pub fn step(&mut self, action: &[f64], obs: &mut [f64]) -> Result<StepResult> {
        self.check_obs(obs)?;
        if !self.running {
            return Err(EnvError::NotReset);
        }
        let n = self.action_len();
        if action.len() != n || action.iter().any(|a| !a.is_finite()) {
            return Err(invalid(format!("action {action:?}: give {n} finite numbers in [-1, 1]")));
        }
        let mut clipped = [0.0; MAX_ACTIONS];
        for (c, a) in clipped.iter_mut().zip(action) {
            *c = a.clamp(-1.0, 1.0);
        }
        let a = &clipped[..n];
        let goal = self.goal_m;
        let out = task!(&mut self.task, t => t.advance(a, &self.stiffness, goal));
        self.step += 1;
        let limit = self.step >= self.max_steps();
        let result = match out {
            Ok(s) => StepResult {
                reward: s.terms.iter().sum(),
                terms: s.terms,
                terminated: s.terminated,
                truncated: limit && !s.terminated,
                success: s.success,
                collision: s.collision,
                distance_mm: s.distance_mm,
                forward_mm: s.forward_mm,
                error: None,
                contact: s.contact,
            },
            Err(e) => StepResult {
                truncated: true,
                distance_mm: self.last_distance_mm,
                forward_mm: f64::NAN,
                error: Some(e),
                ..StepResult::default()
            },
        };
        self.ret += result.reward;
        self.last_success = result.success;
        self.last_distance_mm = result.distance_mm;
        self.last_forward_mm = result.forward_mm;
        self.running = !(result.terminated || result.truncated);
        let stiff = &self.stiffness;
        task!(&self.task, t => t.observe(stiff, goal, obs));
        Ok(result)
    }
}
