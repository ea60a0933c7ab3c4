//! The tunable bistable module of chapter 3: a beam + spring whose energy landscape is tuned
//! on the fly by the beams' initial bend `θ_in` and a cable length `L_c`.
//!
//! - [`landscape`]: U(θ), U'(θ), U''(θ) (Eqs. 3.4, 3.5, 3.7).
//! - [`forward`]: all stationary points, SB / AB / MS, resting angles, peak, barriers.
//! - [`phase`]: the (θ_in, L_c) phase diagram with its exact boundary (Fig. 3.4).
//! - [`feasible`]: feasible regions of resting angles and barriers (Fig. 3.7, boundaries 1-8).
//! - [`inverse`]: desired resting angles / one angle / barriers -> (θ_in, L_c) (section 3.3.2).
//! - [`series`]: two modules on shared actuation cables: which transitions first (3.4.2).
//! - [`calibration`]: least-squares fits of unprinted parameters to published numbers.
//!
//! Units: SI and radians everywhere in this crate (see [`units`] for the named conversions).
//! No I/O: callers read files and pass text ([`params::ModuleSpec::from_toml`]).

pub mod calibration;
pub use calibration::{Calibration, Labelled, Observation, Param, calibrate};
pub mod error;
pub mod feasible;
pub mod forward;
pub mod inverse;
pub mod landscape;
pub mod params;
pub mod phase;
mod roots;
pub mod series;
pub mod units;

pub use error::{BistableError, NearestFeasible, Result, Target};
pub use forward::{Class, Equilibria, Kind, SpringProfile, Stationary, solve};
pub use landscape::EnergyLandscape;
pub use params::{BistableModule, ModuleSpec, Preset, Tuning, TuningBox};
