//! What a simulation is built from: the stack, masses, tendons, payload and surroundings.
//! Every default is stated here and in the crate docs.

use reconf_origami::ModuleGeometry;
use reconf_origami::collision::Obstacle;
use serde::{Deserialize, Serialize};

use crate::error::{Result, in_range, invalid};

/// Physics step, s (section 4.3).
pub const PHYSICS_DT_S: f64 = 0.01;
/// Physics steps per control step (10 Hz control, section 4.3).
pub const STEPS_PER_CONTROL: usize = 10;
/// Default mass of one triangular plate, kg: a 45 mm PETG plate, 6 mm thick (about 7 g),
/// with its tube joints, guide tubes, tape and IMU board (the thesis prints no mass).
pub const DEFAULT_PLATE_MASS_KG: f64 = 0.020;
/// Default mass of one link, kg (a PETG diagonal half-link pair or a carbon rod with its ends).
pub const DEFAULT_LINK_MASS_KG: f64 = 0.002;
/// Largest accepted mass of a plate, link or payload, kg.
pub const MAX_MASS_KG: f64 = 100.0;

/// Masses of one module's parts. Plates are the simulated bodies; each link's mass is split
/// between the two plates it joins (the links are a few grams against the plates and payload).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModuleMass {
    /// Mass of each of the module's two plates, kg.
    pub plate_mass_kg: f64,
    /// Mass of each of its six links, kg.
    pub link_mass_kg: f64,
}

impl Default for ModuleMass {
    fn default() -> Self {
        ModuleMass { plate_mass_kg: DEFAULT_PLATE_MASS_KG, link_mass_kg: DEFAULT_LINK_MASS_KG }
    }
}

/// How the tendons run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Routing {
    /// Three tendons, tendon `i` zigzagging along diagonal `i` of every module (section 4.2.1).
    #[default]
    ThreeTendons,
    /// One tendon through the plate centres (chapter 2); commands use its first entry.
    Central,
}

/// The tendon drive: a position-servoed winch on an elastic line that can only pull.
///
/// The line's tension is `T = k (L - L_w)` while the line is longer than the winch lets out
/// (`L > L_w`) and zero when it is slack: it never pushes (section 4.3's tension-only rule).
/// The winch position `L_w` is the commanded length minus a retraction that the servo's
/// integral action builds up (`dI/dt = k_i (L - L_cmd)`, kept within `[0, T_max / k]`), so a taut
/// tendon settles exactly at its commanded length while the line stays compliant; `T` is
/// capped at the motor's capacity `T_max`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TendonDrive {
    /// Axial stiffness of the line, N/m (0.66 mm nylon monofilament over 0.2 m is about 3.4e3; the default 2e4
    /// includes a stiffer winch drum and keeps a tendon's stored energy small at the SVJs'
    /// buckling load).
    pub line_stiffness_n_per_m: f64,
    /// Viscous damping of the taut line, N·s/m.
    pub line_damping_n_s_per_m: f64,
    /// Integral gain of the winch servo, 1/s.
    pub integral_gain_per_s: f64,
    /// Largest tension the motor can hold, N.
    pub max_tension_n: f64,
}

impl Default for TendonDrive {
    fn default() -> Self {
        TendonDrive {
            line_stiffness_n_per_m: 2.0e4,
            line_damping_n_s_per_m: 20.0,
            integral_gain_per_s: 10.0,
            max_tension_n: 400.0,
        }
    }
}

/// A payload fixed on the top plate: a solid cylinder standing on its centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Payload {
    /// kg.
    pub mass_kg: f64,
    /// m.
    pub radius_m: f64,
    /// m.
    pub height_m: f64,
}

impl Payload {
    /// The thesis's payload (section 4.3.2): 0.2 kg, radius 15 mm, height 3 mm.
    pub const THESIS: Payload = Payload { mass_kg: 0.2, radius_m: 0.015, height_m: 0.003 };

    /// Checks the numbers (errors name the field and its unit).
    pub fn validate(&self) -> Result<()> {
        in_range("payload mass (kg)", self.mass_kg, 0.0, MAX_MASS_KG)?;
        in_range("payload radius (m)", self.radius_m, 1e-4, 1.0)?;
        in_range("payload height (m)", self.height_m, 1e-4, 1.0)?;
        Ok(())
    }
}

/// Solver settings of the rapier integration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    /// Substeps per physics step (`num_solver_iterations`).
    pub substeps: usize,
    /// Gauss-Seidel sweeps per substep (`num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings { substeps: 10, pgs_iterations: 8 }
    }
}

/// Everything a simulation is built from. Stiffnesses are set per run with
/// [`crate::Sim::reset`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// The modules from the bottom (module 1's bottom plate is fixed at the origin).
    pub modules: Vec<ModuleGeometry>,
    /// Masses per module (one entry per module).
    pub masses: Vec<ModuleMass>,
    /// Tendon routing.
    pub routing: Routing,
    /// Tendon drive (all tendons alike).
    pub tendon: TendonDrive,
    /// Viscous damping of each diagonal's SVJ along the diagonal, N·s/m (TPU is lossy; the
    /// thesis gives no value).
    pub joint_damping_n_s_per_m: f64,
    /// Gravity along `-z`, on by default.
    pub gravity: bool,
    /// Optional payload on the top plate.
    pub payload: Option<Payload>,
    /// Obstacles in the base frame (m).
    pub obstacles: Vec<Obstacle>,
    /// A ground plane at `z = 0` (the base's bottom surface).
    pub ground: bool,
    /// Coulomb friction coefficient of every contact.
    pub friction: f64,
    /// Radius of the link capsules for contact, m.
    pub link_radius_m: f64,
    /// Solver settings.
    pub solver: SolverSettings,
}

impl SimConfig {
    /// A stack of `modules` with every default: default masses, three tendons, gravity on,
    /// no payload, no obstacles, no ground, friction 0.5.
    pub fn new(modules: Vec<ModuleGeometry>) -> Self {
        let masses = vec![ModuleMass::default(); modules.len()];
        SimConfig {
            modules,
            masses,
            routing: Routing::ThreeTendons,
            tendon: TendonDrive::default(),
            joint_damping_n_s_per_m: 2.0,
            gravity: true,
            payload: None,
            obstacles: Vec::new(),
            ground: false,
            friction: 0.5,
            link_radius_m: reconf_origami::collision::DEFAULT_LINK_RADIUS,
            solver: SolverSettings::default(),
        }
    }

    /// Checks every number; the errors name the field and its unit.
    pub fn validate(&self) -> Result<()> {
        if self.modules.is_empty() {
            return Err(invalid("the stack needs at least one module"));
        }
        if self.modules.len() > 32 {
            return Err(invalid(format!("{} modules: at most 32 are supported", self.modules.len())));
        }
        if self.masses.len() != self.modules.len() {
            return Err(invalid(format!("{} mass entries for {} modules", self.masses.len(), self.modules.len())));
        }
        for m in &self.masses {
            in_range("plate_mass_kg (kg)", m.plate_mass_kg, 1e-4, MAX_MASS_KG)?;
            in_range("link_mass_kg (kg)", m.link_mass_kg, 0.0, MAX_MASS_KG)?;
        }
        let t = &self.tendon;
        in_range("tendon line stiffness (N/m)", t.line_stiffness_n_per_m, 1.0, 1e8)?;
        in_range("tendon line damping (N·s/m)", t.line_damping_n_s_per_m, 0.0, 1e6)?;
        in_range("tendon integral gain (1/s)", t.integral_gain_per_s, 0.0, 1e3)?;
        in_range("tendon force limit (N)", t.max_tension_n, 1e-3, 1e5)?;
        in_range("joint damping (N·s/m)", self.joint_damping_n_s_per_m, 0.0, 1e6)?;
        if let Some(p) = &self.payload {
            p.validate()?;
        }
        in_range("friction coefficient", self.friction, 0.0, 10.0)?;
        in_range("link radius (m)", self.link_radius_m, 1e-5, 0.05)?;
        if !(1..=64).contains(&self.solver.substeps) || !(1..=64).contains(&self.solver.pgs_iterations) {
            return Err(invalid("solver substeps and Gauss-Seidel sweeps must be within 1..=64"));
        }
        Ok(())
    }
}
