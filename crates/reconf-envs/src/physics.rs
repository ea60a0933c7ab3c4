//! Section 4.3: a two-module arm (four supported) in the rapier simulation reaches a goal;
//! reward of Eqs. 4.14-4.17 with the printed constants.
//!
//! The action changes the three desired tendon lengths by up to 1 mm per 0.1 s control step
//! (10 physics steps of 0.01 s, as the thesis's 10 Hz control). A desired length shorter than the
//! tendon pulls (the simulator's winch servo, tension only); a longer one leaves it slack. The
//! desired lengths stay within `[rest - reach, rest]`.
//!
//! Readings of the thesis:
//! * the nominal goal is not printed; the default (-50, 0, 70) mm is reached by the
//!   two-module arm with some stiffness sets and not with others (see `docs/results-rl.md`);
//! * the end-effector speed in Eq. 4.17 and in the success test is the end effector's
//!   displacement over the control step divided by 0.1 s (what a motion-capture system
//!   measures; the bodies' instantaneous velocities carry a small solver residual);
//! * each episode starts from the arm at rest under gravity (and the payload, if mounted):
//!   the simulator settles for up to `settle_s` before the first observation;
//! * the orientation of a top plate is its X-Y-Z Euler angles (roll, pitch, yaw as the
//!   prototype's IMUs report them), rad.

use reconf_origami::geometry::{DEFAULT_TUBE_STIFFNESS, alternating_stack};
use reconf_sim::config::{PHYSICS_DT_S, STEPS_PER_CONTROL};
use reconf_sim::{Payload, Sim, SimConfig};
use reconf_units::M_PER_MM;
use serde::Deserialize;

use crate::env::TaskStep;
use crate::{MAX_TERMS, Result, invalid};

/// Settings (constructor keywords of `reconf/OrigamiReachPhysics-v0`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsReachConfig {
    /// Modules (2 by default; 4 as section 4.3.2), alternating CW/CCW.
    pub modules: usize,
    /// Tube bending stiffness of every module, N·m/rad.
    pub tube_stiffness_nm_per_rad: f64,
    /// Nominal goal, mm (default: the two-module goal; see the module docs).
    pub goal_mm: Option<[f64; 3]>,
    /// Goals drawn uniformly in a ball of this radius about the nominal goal (0: fixed; the
    /// thesis's goal-conditioned run uses 8 mm), mm.
    pub goal_radius_mm: f64,
    /// Mount the 0.2 kg payload (r 15 mm, h 3 mm) on the top plate.
    pub payload: bool,
    /// Largest change of a desired tendon length per control step (action 1), mm.
    pub max_delta_mm: f64,
    /// Step limit (control steps of 0.1 s).
    pub max_steps: usize,
    /// `lambda_dist` (Eq. 4.15), per m.
    pub lambda_dist: f64,
    /// `lambda_prox` (Eq. 4.16).
    pub lambda_prox: f64,
    /// The 1000 of Eq. 4.16, per m.
    pub prox_scale_per_m: f64,
    /// `lambda_vel` (Eq. 4.17), per m/s.
    pub lambda_vel: f64,
    /// `d_brake`, mm.
    pub brake_mm: f64,
    /// `d_success`, mm (default 2, or 3 for four modules or more, as section 4.3.2).
    pub success_mm: Option<f64>,
    /// Speed bound of the success test, mm/s.
    pub success_speed_mm_s: f64,
    /// `r_success`.
    pub success_bonus: f64,
    /// `c_time` per step.
    pub time_penalty: f64,
    /// Longest settling at reset, s.
    pub settle_s: f64,
    /// Mass of each plate, kg.
    pub plate_mass_kg: f64,
    /// Mass of each link, kg.
    pub link_mass_kg: f64,
    /// Gravity on.
    pub gravity: bool,
    /// The design when none is drawn, N·m/rad (default 1.0 for every SVJ).
    pub stiffness: Option<Vec<f64>>,
}

/// Default nominal goal of the two-module arm, mm: the soft-bottom design (0.5 / 2.5 N·m/rad)
/// reaches it, the uniform one (1.0) ends 11 mm short (see the module docs).
pub const DEFAULT_GOAL_2_MM: [f64; 3] = [-50.0, 0.0, 70.0];
/// Default nominal goal of the four-module arm, mm: in the quasi-static model the soft-bottom
/// design (0.5 / 2.5 N·m/rad) reaches it, the uniform one (1.0) ends 4.0 mm short, the soft-top
/// one 24.4 mm short.
pub const DEFAULT_GOAL_4_MM: [f64; 3] = [-60.0, 0.0, 180.0];

impl Default for PhysicsReachConfig {
    fn default() -> Self {
        Self {
            modules: 2,
            tube_stiffness_nm_per_rad: DEFAULT_TUBE_STIFFNESS,
            goal_mm: None,
            goal_radius_mm: 0.0,
            payload: false,
            max_delta_mm: 1.0,
            max_steps: 250,
            lambda_dist: 15.0,
            lambda_prox: 2.0,
            prox_scale_per_m: 1000.0,
            lambda_vel: 3.0,
            brake_mm: 10.0,
            success_mm: None,
            success_speed_mm_s: 1.0,
            success_bonus: 400.0,
            time_penalty: 0.1,
            settle_s: 2.0,
            plate_mass_kg: reconf_sim::config::DEFAULT_PLATE_MASS_KG,
            link_mass_kg: reconf_sim::config::DEFAULT_LINK_MASS_KG,
            gravity: true,
            stiffness: None,
        }
    }
}

/// The task (see the module docs).
#[derive(Debug)]
pub struct PhysicsReach {
    config: PhysicsReachConfig,
    sim: Sim,
    goal_m: [f64; 3],
    success_m: f64,
    /// Desired tendon lengths, m.
    desired: [f64; 3],
    rest: [f64; 3],
    limit: [f64; 3],
    prev_distance: f64,
    prev_ee: [f64; 3],
    speed: f64,
    default_stiffness: Vec<f64>,
}

impl PhysicsReach {
    /// Builds the simulator.
    pub fn new(config: PhysicsReachConfig) -> Result<Self> {
        let c = &config;
        if !(1..=8).contains(&c.modules) {
            return Err(invalid(format!("modules = {}: give 1 to 8", c.modules)));
        }
        for (name, v) in [
            ("max_delta_mm", c.max_delta_mm),
            ("success_speed_mm_s", c.success_speed_mm_s),
            ("prox_scale_per_m", c.prox_scale_per_m),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(invalid(format!("{name} = {v}: must be positive")));
            }
        }
        for (name, v) in [
            ("goal_radius_mm", c.goal_radius_mm),
            ("lambda_dist", c.lambda_dist),
            ("lambda_prox", c.lambda_prox),
            ("lambda_vel", c.lambda_vel),
            ("brake_mm", c.brake_mm),
            ("success_bonus", c.success_bonus),
            ("time_penalty", c.time_penalty),
            ("settle_s", c.settle_s),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(invalid(format!("{name} = {v}: must be finite and >= 0")));
            }
        }
        if c.max_steps == 0 {
            return Err(invalid("max_steps must be at least 1"));
        }
        let success_mm = c.success_mm.unwrap_or(if c.modules >= 4 { 3.0 } else { 2.0 });
        if !success_mm.is_finite() || success_mm <= 0.0 {
            return Err(invalid(format!("success_mm = {success_mm}: must be positive")));
        }
        let goal_mm = c.goal_mm.unwrap_or(if c.modules >= 4 { DEFAULT_GOAL_4_MM } else { DEFAULT_GOAL_2_MM });
        if goal_mm.iter().any(|v| !v.is_finite() || v.abs() > 1e4) {
            return Err(invalid(format!("goal_mm = {goal_mm:?}: must be finite and within 10 m")));
        }
        let modules = alternating_stack(c.modules, c.tube_stiffness_nm_per_rad).map_err(|e| invalid(e.to_string()))?;
        let mut sc = SimConfig::new(modules);
        sc.gravity = c.gravity;
        for m in &mut sc.masses {
            m.plate_mass_kg = c.plate_mass_kg;
            m.link_mass_kg = c.link_mass_kg;
        }
        sc.payload = c.payload.then_some(Payload::THESIS);
        let sim = Sim::new(sc).map_err(|e| invalid(e.to_string()))?;
        let default_stiffness = crate::design::default_stiffness(&c.stiffness, c.modules)?;
        let rest = sim.state().tendon_rest_m;
        let limit = sim.command_limit();
        Ok(Self {
            goal_m: goal_mm.map(|v| v * M_PER_MM),
            success_m: success_mm * M_PER_MM,
            desired: rest,
            rest,
            limit,
            prev_distance: 0.0,
            prev_ee: [0.0; 3],
            speed: 0.0,
            default_stiffness,
            sim,
            config,
        })
    }

    pub(crate) fn default_stiffness(&self) -> &[f64] {
        &self.default_stiffness
    }

    pub(crate) fn design_space(&self) -> crate::design::DesignSpace {
        crate::design::DesignSpace::stiffness(self.default_stiffness.len())
    }

    pub(crate) fn has_goal(&self) -> bool {
        true
    }

    pub(crate) fn action_len(&self) -> usize {
        3
    }

    pub(crate) fn nominal_goal_m(&self) -> [f64; 3] {
        self.goal_m
    }

    pub(crate) fn goal_radius_m(&self) -> f64 {
        self.config.goal_radius_mm * M_PER_MM
    }

    pub(crate) fn max_steps(&self) -> usize {
        self.config.max_steps
    }

    pub(crate) fn term_names(&self) -> &'static [&'static str] {
        &["distance", "proximity", "velocity", "success", "time"]
    }

    pub(crate) fn observation_len(&self) -> usize {
        9 + 6 * self.config.modules
    }

    pub(crate) fn observation_names(&self) -> Vec<String> {
        let n = self.config.modules;
        let mut v: Vec<String> = (1..=3).map(|i| format!("tendon_{i}_desired_length_mm")).collect();
        v.extend(["x", "y", "z"].map(|a| format!("end_effector_{a}_mm")));
        v.extend(["x", "y", "z"].map(|a| format!("goal_{a}_mm")));
        for m in 1..=n {
            v.extend(["roll", "pitch", "yaw"].map(|a| format!("top_plate_m{m}_{a}_rad")));
        }
        for m in 1..=n {
            v.extend((1..=3).map(|i| format!("stiffness_m{m}_{i}_nm_per_rad")));
        }
        v
    }

    fn ee(&self) -> [f64; 3] {
        let p = self.sim.state().end_effector_m;
        [p.x, p.y, p.z]
    }

    pub(crate) fn distance_m(&self, goal: [f64; 3]) -> f64 {
        let p = self.ee();
        ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2) + (p[2] - goal[2]).powi(2)).sqrt()
    }

    pub(crate) fn start(&mut self, stiffness: &[f64], goal: [f64; 3]) -> Result<()> {
        let model = |e: reconf_sim::SimError| crate::EnvError::Model(e.to_string());
        self.sim.reset(stiffness).map_err(model)?;
        let settle = (self.config.settle_s / (PHYSICS_DT_S * STEPS_PER_CONTROL as f64)).round() as usize;
        if settle > 0 {
            self.sim.settle(settle).map_err(model)?;
        }
        self.desired = self.rest;
        self.prev_distance = self.distance_m(goal);
        self.prev_ee = self.ee();
        self.speed = 0.0;
        Ok(())
    }

    pub(crate) fn advance(
        &mut self,
        action: &[f64],
        _stiffness: &[f64],
        goal: [f64; 3],
    ) -> std::result::Result<TaskStep, String> {
        let c = &self.config;
        for (i, a) in action.iter().enumerate() {
            self.desired[i] =
                (self.desired[i] + a * c.max_delta_mm * M_PER_MM).clamp(self.rest[i] - self.limit[i], self.rest[i]);
        }
        let command = [0, 1, 2].map(|i| (self.rest[i] - self.desired[i]).clamp(0.0, self.limit[i]));
        self.sim.set_command(command).map_err(|e| e.to_string())?;
        self.sim.control_step().map_err(|e| e.to_string())?;
        let ee = self.ee();
        let dt = PHYSICS_DT_S * STEPS_PER_CONTROL as f64;
        self.speed = (0..3).map(|i| (ee[i] - self.prev_ee[i]).powi(2)).sum::<f64>().sqrt() / dt;
        self.prev_ee = ee;
        let d = self.distance_m(goal);
        let mut terms = [0.0; MAX_TERMS];
        terms[0] = c.lambda_dist * (self.prev_distance - d);
        terms[1] = c.lambda_prox / (1.0 + c.prox_scale_per_m * d);
        terms[2] = if d < c.brake_mm * M_PER_MM { -c.lambda_vel * self.speed } else { 0.0 };
        let success = d < self.success_m && self.speed < c.success_speed_mm_s * M_PER_MM;
        terms[3] = if success { c.success_bonus } else { 0.0 };
        terms[4] = -c.time_penalty;
        self.prev_distance = d;
        Ok(TaskStep {
            terms,
            terminated: success,
            success,
            collision: false,
            distance_mm: d / M_PER_MM,
            forward_mm: 0.0,
            contact: None,
        })
    }

    pub(crate) fn success_radius_m(&self) -> f64 {
        self.success_m
    }

    pub(crate) fn view(&self) -> crate::EnvView<'_> {
        let state = self.sim.state();
        let config = self.sim.config();
        crate::EnvView {
            modules: &config.modules,
            shapes: &state.shapes,
            obstacles: &config.obstacles,
            base_plane: config.ground,
            payload: config.payload,
            goal_m: [0.0; 3],
            end_effector_m: self.ee(),
            tendon_m: [0, 1, 2].map(|i| self.rest[i] - self.desired[i]),
            tensions_n: state.tensions_n,
            energy_j: state.energy_j,
            time_s: state.time_s,
            step: 0,
        }
    }

    pub(crate) fn observe(&self, stiffness: &[f64], goal: [f64; 3], obs: &mut [f64]) {
        let n = self.config.modules;
        let ee = self.ee();
        for i in 0..3 {
            obs[i] = self.desired[i] / M_PER_MM;
            obs[3 + i] = ee[i] / M_PER_MM;
            obs[6 + i] = goal[i] / M_PER_MM;
        }
        for (m, ms) in self.sim.state().modules.iter().enumerate() {
            obs[9 + 3 * m..12 + 3 * m].copy_from_slice(&ms.pose.euler_xyz());
        }
        obs[9 + 3 * n..9 + 6 * n].copy_from_slice(stiffness);
    }
}
