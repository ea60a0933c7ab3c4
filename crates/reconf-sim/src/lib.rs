//! Physics simulation of stacked tendon-driven origami modules (section 4.3 of the
//! dissertation) on rapier (`rapier3d-f64` 0.36), with the geometry, frames and elastic energy
//! of `reconf-origami`.
//!
//! # Model
//!
//! * **Bodies**: the plates only. Module 1's bottom plate is fixed at the origin (the base
//!   frame of `reconf-origami`: bottom surface of module 1's bottom plate, z up); each other
//!   body is a module's top plate welded to the next module's bottom plate, its frame at the
//!   top plate's top surface. Each link's mass is split between the two plates it joins;
//!   plates are discs of their circumradius for inertia; the payload is a solid cylinder on
//!   the top plate.
//! * **Verticals**: rigid, as stiff force-based position motors on the anchor distance
//!   (compliance far below the plates' inverse mass).
//! * **Diagonals**: with rigid verticals a module has three degrees of freedom, its diagonal
//!   lengths, so the SVJ and tube energy of Eq. 2.10 acts exactly as the generalised forces
//!   `-dE/db_i` along the diagonals ([`reconf_origami::ElasticModel`]). Each diagonal is a
//!   joint on its anchor distance with a rope limit at its rest length and a force-based motor
//!   re-linearised every physics step: it produces exactly the elastic-minus-tendon force at
//!   the present length with a stiffness that bounds the true one, so rapier integrates it
//!   implicitly. A straight diagonal is a stiff lock that yields at the SVJ's push (the finite
//!   slope `4k/b_ini` of Eq. 2.10 at rest, less the tendon's pull); a nearly straight one
//!   pushing out gets a stiffer motor aimed at the rope limit, never past it.
//! * **Tendons** ([`TendonDrive`]): tendon `i` runs along diagonal `i` of every module; its
//!   length is the sum of those diagonals. A position-servoed winch on an elastic line: tension
//!   `k (L - L_w)` while taut, zero when slack (never a push), at most the motor's capacity;
//!   the servo's integral action retracts the winch until a taut tendon sits exactly at its
//!   command, so a settled state is the minimum-energy model's equilibrium with the tendon
//!   rows active (tested to 0.01 mm). The line's rank-one coupling of N diagonals is put into
//!   each diagonal's implicit stiffness as N times the line stiffness (a bound of the true
//!   Jacobian, which keeps the stiff line stable on light plates).
//! * **Central tendon** ([`Routing::Central`]): one tendon through the joint-plane centres
//!   (Eq. 2.9), its force `T dL/db` on each diagonal from the kinematics (`L` the module's
//!   centre distance); binary SVJs through [`Sim::set_rigid`] (a rigid SVJ holds its present
//!   length). Settled states match `reconf_origami::CentralTendonSolver` (tested).
//! * **Contacts**: plates are prisms, links are capsules (each half on the plate it ends at),
//!   against the ground, obstacles (planes, boxes, cylinders) and other plates; friction settable.
//! * **Time**: physics step 0.01 s, control step 10 physics steps (section 4.3), 10 rapier
//!   substeps of 8 Gauss-Seidel sweeps each.
//!
//! # Defaults (the thesis prints none of these)
//!
//! | quantity | default |
//! | --- | --- |
//! | plate mass | 0.020 kg ([`config::DEFAULT_PLATE_MASS_KG`]) |
//! | link mass | 0.002 kg ([`config::DEFAULT_LINK_MASS_KG`]) |
//! | tendon line stiffness / damping | 2e4 N/m / 20 N·s/m |
//! | winch servo integral gain | 10 1/s |
//! | tendon force limit | 400 N (the buckling load `4k/b_ini` of a k = 2.5 N·m/rad diagonal is 190 N) |
//! | SVJ damping along a diagonal | 2 N·s/m |
//! | friction | 0.5 |
//!
//! # Failure is an error
//!
//! A step that produces a non-finite pose, a plate faster than 10 m/s, a rigid link more
//! than 1 mm off its length for 10 steps in a row or 3 mm at once ([`sim::MAX_LINK_DRIFT_M`],
//! [`sim::MAX_LINK_SPIKE_M`]) or plates that no module shape fits
//! returns [`SimError::Unstable`] with the step and the reason.
//!
//! # Substeps
//!
//! Under heavy tendon loads with the stack leaning on an obstacle, 10 substeps leave the
//! rigid links drifting by up to a millimetre (more Gauss-Seidel sweeps, stiffer or softer
//! contacts, heavier plates and friction do not change it; shorter substeps do), and so do
//! buckling snaps under the payload. While any rigid link is more than 0.1 mm off or any
//! plate faster than 0.1 m/s, steps take 4 times the substeps (8 and 16 times at three and
//! four times those), until both are back under half: quiet steps stay cheap.
//!
//! # Schedules
//!
//! [`schedule`] gives the commands of a run (a script of held rows, a seeded random walk, a
//! ramp to held displacements) and [`run_observed`] steps a [`Sim`] under one, showing an
//! observer every control step (it may stop the run).
//!
//! # The MuJoCo peer
//!
//! [`mjcf::mjcf`] writes the same stack as the thesis's kind of MuJoCo model (links as bodies
//! on ball joints, SVJ ball joints with stiffness, `connect` equalities, spatial tendons with
//! tension-only position actuators); `benches/mujoco_peer.py` steps both.

pub mod chain;
pub mod config;
pub mod error;
pub mod mjcf;
pub mod schedule;
pub mod sim;
pub mod state;

pub use chain::{Chain, ChainSpec};
pub use config::{ModuleMass, Payload, Routing, SimConfig, SolverSettings, TendonDrive};
pub use error::{Result, SimError};
pub use schedule::{Observation, RunReport, RunSettings, Schedule, run_observed};
pub use sim::Sim;
pub use state::{ModuleState, SimState};
