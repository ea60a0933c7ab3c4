//! What the simulator reports after every physics step (SI units, world frame: for
//! [`crate::Sim`] the base frame, the bottom surface of module 1's bottom plate, z up).

use nalgebra::Vector3;
use reconf_origami::{ModuleShape, Pose};

/// One module's part of the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModuleState {
    /// Pose of the top surface of this module's top plate in the base frame.
    pub pose: Pose,
    /// Diagonal lengths, m.
    pub diagonals_m: [f64; 3],
    /// SVJ bending angles `gamma = 2 acos(b / b_ini)` (Eq. 2.3), rad.
    pub svj_angles_rad: [f64; 3],
    /// Elastic energy of the module (Eq. 2.10), J.
    pub energy_j: f64,
    /// `dE/db`, N.
    pub elastic_gradient_n: [f64; 3],
    /// Curvature estimate of the energy along each diagonal, N/m.
    pub elastic_curvature_n_per_m: [f64; 3],
    /// Distance between the centres of the module's joint planes, m (the central tendon's
    /// segment, Eq. 2.9).
    pub centre_distance_m: f64,
    /// `d(centre distance)/d(diagonal)` (central routing only; zero otherwise).
    pub centre_gradient: [f64; 3],
}

/// The simulator's state.
#[derive(Debug, Clone, PartialEq)]
pub struct SimState {
    /// Simulated time since the last reset, s.
    pub time_s: f64,
    /// Per module, from the bottom.
    pub modules: Vec<ModuleState>,
    /// The kinematic shapes matching the plates (branch tracking and tube terms).
    pub shapes: Vec<ModuleShape>,
    /// Centre of the top surface of the top plate, m.
    pub end_effector_m: Vector3<f64>,
    /// Its velocity, m/s.
    pub end_effector_velocity_m_s: Vector3<f64>,
    /// Commanded tendon displacements, m.
    pub command_m: [f64; 3],
    /// Lengths of the three zigzag tendons along the diagonals, m.
    pub tendon_lengths_m: [f64; 3],
    /// Their lengths at rest, m.
    pub tendon_rest_m: [f64; 3],
    /// Rate of change of the tendon lengths, m/s.
    pub tendon_speed_m_s: [f64; 3],
    /// Length of the central tendon (sum of the centre distances), m.
    pub central_length_m: f64,
    /// Its length at rest, m.
    pub central_rest_m: f64,
    /// Rate of change of the central tendon's length, m/s.
    pub central_speed_m_s: f64,
    /// Tendon tensions during the last step, N (the central tendon's in entry 0).
    pub tensions_n: [f64; 3],
    /// Stored elastic energy of the stack, J.
    pub energy_j: f64,
    /// Kinetic energy of the plates, J.
    pub kinetic_j: f64,
    /// Fastest plate by its reported velocity relative to the body the chain hangs from (a
    /// fixed base: the plate's own velocity), m/s.
    pub max_speed_m_s: f64,
    /// Fastest plate by how far its origin moved in the last step, m/s.
    pub max_motion_m_s: f64,
    /// Largest deviation of a rigid link (vertical or locked diagonal) from its length, m.
    pub link_drift_m: f64,
    /// Collider pairs in contact.
    pub contacts: usize,
    /// The first module whose plates fit no shape of the kinematic model after the last step.
    pub kinematics_lost: Option<usize>,
}

impl SimState {
    pub(crate) fn new(n: usize) -> Self {
        let zero = ModuleState {
            pose: Pose::IDENTITY,
            diagonals_m: [0.0; 3],
            svj_angles_rad: [0.0; 3],
            energy_j: 0.0,
            elastic_gradient_n: [0.0; 3],
            elastic_curvature_n_per_m: [0.0; 3],
            centre_distance_m: 0.0,
            centre_gradient: [0.0; 3],
        };
        SimState {
            time_s: 0.0,
            modules: vec![zero; n],
            shapes: Vec::with_capacity(n),
            end_effector_m: Vector3::zeros(),
            end_effector_velocity_m_s: Vector3::zeros(),
            command_m: [0.0; 3],
            tendon_lengths_m: [0.0; 3],
            tendon_rest_m: [0.0; 3],
            tendon_speed_m_s: [0.0; 3],
            central_length_m: 0.0,
            central_rest_m: 0.0,
            central_speed_m_s: 0.0,
            tensions_n: [0.0; 3],
            energy_j: 0.0,
            kinetic_j: 0.0,
            max_speed_m_s: 0.0,
            max_motion_m_s: 0.0,
            link_drift_m: 0.0,
            contacts: 0,
            kinematics_lost: None,
        }
    }

    /// Every pose and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.end_effector_m.iter().chain(self.end_effector_velocity_m_s.iter()).all(|x| x.is_finite())
            && self.max_speed_m_s.is_finite()
            && self.energy_j.is_finite()
            && self.modules.iter().all(|m| m.diagonals_m.iter().all(|x| x.is_finite()))
    }

    /// Shortening of each tendon from its rest length, m (the achieved displacement).
    pub fn tendon_displacement_m(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.tendon_rest_m[i] - self.tendon_lengths_m[i])
    }
}
