//! The four-leg origami robot of section 2.4 in the physics simulation, driven by the
//! controller's own gait sequencers.
//!
//! * [`mod@file`]: the robot file (TOML): masses, dimensions, stiffnesses, friction, the SVJs'
//!   thermal model; every default stated, the thesis's where it gives one.
//! * [`robot`]: the world: front and rear body on sliding guides, the central body as the
//!   guides' elastic degree of freedom on the fifth tendon, four legs of four modules as
//!   [`reconf_sim::Chain`]s on their central tendons, ground contact with directional
//!   friction for the feet (a contact-modification hook), two walls for inching.
//! * [`gait`]: the adapter from the `reconf-control` controller (its walking, crawling and
//!   inching sequencers) to the robot, the set-up sequences and the per-cycle report.
//! * [`locomotion`]: the walking robot under a policy's tendon commands at 10 Hz, with a
//!   design (leg stiffness, gait displacement and timing) per episode: the core of the
//!   `reconf/QuadrupedLocomotion-v0` environment.
//!
//! Units: SI inside (m, s, N, J, rad); the report gives mm, mm/s, deg and J as its keys say.

pub mod error;
pub mod file;
pub mod gait;
pub mod locomotion;
pub mod robot;

pub use error::{Result, RobotError};
pub use file::RobotFile;
pub use gait::{CycleReport, GaitReport, GaitRun, Layout, Observation, run_gait, run_gait_observed};
pub use locomotion::{BaseGait, Locomotion, LocomotionConfig, LocomotionStep};
/// The simulator's error, which [`RobotError::Sim`] carries.
pub use reconf_sim::SimError;
pub use robot::Robot;
