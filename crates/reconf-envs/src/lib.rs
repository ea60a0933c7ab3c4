//! The reinforcement-learning tasks (the reaching tasks of chapter 4 and the quadruped's
//! locomotion) as environments, in Rust so that a batch of them steps on every core without
//! Python in the loop.
//!
//! * [`kinematic`]: section 4.2.2, the quasi-static three-tendon model of `reconf-origami`
//!   (a five-module arm reaching around obstacles, reward of Eq. 4.13);
//! * [`physics`]: section 4.3, the rapier simulation of `reconf-sim` (a two- or four-module
//!   arm, tension-only tendons, optional payload, reward of Eqs. 4.14-4.17);
//! * [`mod@locomotion`]: section 2.4's quadruped walking under a policy, its robot and reward
//!   terms from `reconf-robot` (`reconf/QuadrupedLocomotion-v0`);
//! * [`design`]: the Gaussian design distribution of Eqs. 4.4-4.7 over a task's design vector
//!   (per-entry bounds: the reach tasks' SVJ stiffnesses, N·m/rad; the quadruped's leg
//!   stiffness, pull and timing), optionally conditioned on the goal, sampled per episode;
//! * [`Env`]: one environment (task, seeded random stream, design, episode book-keeping);
//! * [`Batch`]: `n` environments stepped in parallel (rayon) with auto-reset and final
//!   observations, the core of the Python vector environments.
//!
//! Units: observations in millimetres, radians and N·m/rad (each entry named in
//! [`Env::observation_names`]); rewards as the thesis prints them (Eq. 4.13 with distances in
//! mm, Eqs. 4.14-4.17 in metres and m/s; locomotion per mm walked and per J spent).

pub mod batch;
pub mod design;
pub mod env;
pub mod kinematic;
pub mod locomotion;
pub mod physics;

pub use batch::Batch;
pub use design::{DesignDistribution, DesignSpace};
pub use env::{Env, EnvView, Episode, KINEMATIC_STEP_S, StepResult, TaskConfig, TaskKind};
pub use kinematic::{KinematicReach, KinematicReachConfig};
pub use physics::{PhysicsReach, PhysicsReachConfig};

/// Errors of the environments: bad settings or calls out of order. Failures of the models
/// during a step (a solver or simulation error) end the episode instead (truncated, with
/// the reason in [`StepResult::error`]), so that one bad episode does not stop a training run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// A setting or argument out of range; the message names it and its unit.
    #[error("{0}")]
    Invalid(String),
    /// `step` before the first `reset`.
    #[error("call reset() before step()")]
    NotReset,
    /// The model refused the episode's start (e.g. a stiffness outside its range).
    #[error("model: {0}")]
    Model(String),
    /// The quadruped refused its settings or the episode's start.
    #[error(transparent)]
    Robot(#[from] reconf_robot::RobotError),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, EnvError>;

pub(crate) fn invalid(msg: impl Into<String>) -> EnvError {
    EnvError::Invalid(msg.into())
}

/// The number of reward terms any task reports (unused ones are zero and unnamed).
pub const MAX_TERMS: usize = 5;

/// The longest action of any task (the quadruped's four legs).
pub const MAX_ACTIONS: usize = 4;

/// Stiffness bounds of the design space, N·m/rad: the thesis's design range (section 4.2.2),
/// [`reconf_origami::design::DESIGN_STIFFNESS_RANGE`].
pub const STIFFNESS_BOUNDS: [f64; 2] =
    [reconf_origami::design::DESIGN_STIFFNESS_RANGE.0, reconf_origami::design::DESIGN_STIFFNESS_RANGE.1];
