//! The core of `reconf/QuadrupedLocomotion-v0`: the walking robot driven by a policy instead
//! of the walking sequencer, for co-optimising its gait (the thesis's future work, chapter 5).
//!
//! Each episode starts from the robot after the walking set-up (central body contracted,
//! module 1 of every leg collapsed and rigid, module 2's walking SVJ held soft), prepared once
//! and copied per episode. Every 0.1 s (10 Hz) the policy sets the four leg tendons'
//! targets. They go to the controller as `MotorMove` commands and run on the simulated
//! gearmotors at the design's motor speed, as a host would send them to the board.
//!
//! The design (per episode, [`DESIGN_NAMES`], bounds [`DESIGN_BOUNDS`]):
//! * the soft SVJ stiffness of each leg's moving module (module 2), N·m/rad;
//! * the gait's displacement: the largest pull an action asks for, mm;
//! * its timing: the cycle period of the phase clock the policy observes, s, and the motor
//!   speed, mm/s.
//!
//! With `base_gait = "hand_walk"` the actions are added to the hand walking pattern, so that a
//! short training starts from a gait that walks (a residual policy); the default is the task
//! as posed, actions straight to the tendons.
//!
//! The hand-tuned walking gait is one point of this space, [`HAND_WALK_DESIGN`]. Played as
//! a policy ([`hand_walk_action`]), it compares with learned gaits in the same simulation.
//!
//! Reward per step (each term reported): `forward` = forward travel of the centre of mass
//! along the start heading, per mm; `energy` = -(the motors' mechanical work + the heaters'
//! electrical energy), per J; `fall` = -`fall_penalty` when a body tilts past `fall_tilt_deg`
//! (a fall ends the episode); `heading` = -`heading_per_rad` per radian the heading has
//! turned from the start, every step (0 by default, the task as posed: a gait may then curve).

use reconf_units::deg_to_rad;
use serde::Deserialize;

use crate::error::{Result, RobotError, invalid};
use crate::file::RobotFile;
use crate::gait::{GaitRun, Runner, default_displacement_m, default_speed_m_s, prepare};
use reconf_protocol::{Gait, legs};

/// The design vector's entries, with units.
pub const DESIGN_NAMES: [&str; 7] = [
    "stiffness_fl_nm_per_rad",
    "stiffness_fr_nm_per_rad",
    "stiffness_rl_nm_per_rad",
    "stiffness_rr_nm_per_rad",
    "displacement_mm",
    "cycle_s",
    "motor_speed_mm_s",
];

/// Bounds of each design entry. Stiffness 0.05-0.5 N·m/rad brackets the robot file's soft
/// SVJ (0.1, an assumption: the thesis gives none for the legs). Pulls of 2-8 mm span
/// module 2's one-joint slant (a facet closes near 6 mm). Periods of 0.6-3.6 s run from a
/// third to twice the thesis's 1.8 s cycle. Motor speeds of 10-42.3 mm/s reach up to the
/// fastest the thesis drove its motors (crawling).
pub const DESIGN_BOUNDS: [[f64; 2]; 7] =
    [[0.05, 0.5], [0.05, 0.5], [0.05, 0.5], [0.05, 0.5], [2.0, 8.0], [0.6, 3.6], [10.0, 42.3]];

/// The hand-tuned walking gait's design: the robot file's soft SVJ, the 5 mm pull, the
/// thesis's 1.8 s cycle and 18.6 mm/s motor speed.
pub const HAND_WALK_DESIGN: [f64; 7] = [0.1, 0.1, 0.1, 0.1, 5.0, 1.8, 18.6];

/// The reward terms.
pub const TERM_NAMES: [&str; 4] = ["forward", "energy", "fall", "heading"];

/// Control period, s (10 Hz).
pub const CONTROL_PERIOD_S: f64 = 0.1;

/// Length of the observation vector (see [`Locomotion::observation_names`]).
pub const OBSERVATION_LEN: usize = 4 + 4 + 2 + 1 + 1 + 4 + 2 + 4 + 7;

/// What the policy's actions are added to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseGait {
    /// Nothing: the actions are the tendon targets (the task as posed).
    #[default]
    None,
    /// The hand walking pattern at the design's cycle ([`hand_walk_action`]): the policy
    /// learns a residual on it (a walking start for short trainings).
    HandWalk,
}

/// Settings (constructor keywords of `reconf/QuadrupedLocomotion-v0`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct LocomotionConfig {
    /// A robot file as TOML text (the default robot when absent).
    pub robot_toml: Option<String>,
    /// Step limit (control steps of 0.1 s).
    pub max_steps: usize,
    /// Reward per mm of forward travel.
    pub forward_per_mm: f64,
    /// Penalty per J of motor work and heater energy.
    pub energy_per_j: f64,
    /// Penalty of a fall (and the episode ends).
    pub fall_penalty: f64,
    /// A body tilted further than this has fallen, deg.
    pub fall_tilt_deg: f64,
    /// Penalty per radian of heading change from the start, every step (0: none).
    pub heading_per_rad: f64,
    /// Settling after a reset, with the episode's stiffness, before the first observation, s.
    pub settle_s: f64,
    /// What the actions are added to (`"none"` or `"hand_walk"`).
    pub base_gait: BaseGait,
}

impl Default for LocomotionConfig {
    fn default() -> Self {
        Self {
            robot_toml: None,
            max_steps: 100,
            forward_per_mm: 1.0,
            energy_per_j: 1.0,
            fall_penalty: 100.0,
            fall_tilt_deg: 45.0,
            heading_per_rad: 0.0,
            settle_s: 0.2,
            base_gait: BaseGait::None,
        }
    }
}

/// What one control step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LocomotionStep {
    /// The reward terms, named by [`TERM_NAMES`].
    pub terms: [f64; 4],
    /// A body fell over (the episode ends).
    pub fallen: bool,
    /// Forward travel of the centre of mass since the episode started, mm.
    pub forward_mm: f64,
}

/// Checks a design vector against [`DESIGN_BOUNDS`].
pub fn check_design(design: &[f64]) -> Result<[f64; 7]> {
    if design.len() != DESIGN_NAMES.len() {
        return Err(invalid(format!(
            "design has {} entries: give {} ({})",
            design.len(),
            DESIGN_NAMES.len(),
            DESIGN_NAMES.join(", ")
        )));
    }
    let mut out = [0.0; 7];
    for (j, (v, [lo, hi])) in design.iter().zip(DESIGN_BOUNDS).enumerate() {
        if !v.is_finite() || *v < lo || *v > hi {
            return Err(invalid(format!("design {} = {v}: the range is [{lo}, {hi}]", DESIGN_NAMES[j])));
        }
        out[j] = *v;
    }
    Ok(out)
}

/// The walking sequencer's pattern as a policy: FR + RL pull for a quarter cycle and release
/// for a quarter, then FL + RR. `t_s` is the time in the episode; returns the four actions.
pub fn hand_walk_action(t_s: f64, cycle_s: f64) -> [f64; 4] {
    let quarter = ((t_s / cycle_s).rem_euclid(1.0) * 4.0).floor() as usize;
    let (pull_a, pull_b) = (quarter == 0, quarter == 2);
    // Channels FL, FR, RL, RR: pair A = FR + RL, pair B = FL + RR.
    [pull_b, pull_a, pull_a, pull_b].map(|p| if p { 1.0 } else { -1.0 })
}

/// The task (see the module docs).
pub struct Locomotion {
    config: LocomotionConfig,
    /// The robot after the set-up, copied at every reset.
    start: Runner,
    runner: Runner,
    zero_m: [f64; 4],
    design: [f64; 7],
    targets_m: [f64; 4],
    t0_s: f64,
    heading0: f64,
    com0: nalgebra::Vector3<f64>,
    prev_com: nalgebra::Vector3<f64>,
    prev_energy_j: f64,
    velocity_mm_s: [f64; 2],
    fall_cos: f64,
}

impl std::fmt::Debug for Locomotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Locomotion").field("design", &self.design).finish_non_exhaustive()
    }
}

impl Locomotion {
    /// Builds the robot and runs the walking set-up once (about a second).
    pub fn new(config: LocomotionConfig) -> Result<Self> {
        let c = &config;
        if c.max_steps == 0 {
            return Err(invalid("max_steps must be at least 1"));
        }
        for (name, v) in [
            ("forward_per_mm", c.forward_per_mm),
            ("energy_per_j", c.energy_per_j),
            ("fall_penalty", c.fall_penalty),
            ("heading_per_rad", c.heading_per_rad),
            ("settle_s", c.settle_s),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(invalid(format!("{name} = {v}: must be finite and >= 0")));
            }
        }
        if !(c.fall_tilt_deg.is_finite() && c.fall_tilt_deg > 0.0 && c.fall_tilt_deg < 90.0) {
            return Err(invalid(format!("fall_tilt_deg = {}: give (0, 90)", c.fall_tilt_deg)));
        }
        let file = match &c.robot_toml {
            Some(text) => RobotFile::from_toml(text)?,
            None => RobotFile::default(),
        };
        let run = GaitRun {
            gait: Gait::Walk,
            cycles: 1,
            speed_m_s: default_speed_m_s(Gait::Walk),
            displacement_m: default_displacement_m(Gait::Walk),
            body_displacement_m: 0.0,
            legs: legs::ALL,
        };
        let (start, _) = prepare(&file, &run, &mut |_, _| Ok(()))?;
        let zero_m = [0, 1, 2, 3].map(|i| start.winding_m(i));
        let fall_cos = deg_to_rad(c.fall_tilt_deg).cos();
        let mut task = Self {
            runner: start.clone(),
            start,
            zero_m,
            design: HAND_WALK_DESIGN,
            targets_m: [0.0; 4],
            t0_s: 0.0,
            heading0: 0.0,
            com0: nalgebra::Vector3::zeros(),
            prev_com: nalgebra::Vector3::zeros(),
            prev_energy_j: 0.0,
            velocity_mm_s: [0.0; 2],
            fall_cos,
            config,
        };
        task.start(&HAND_WALK_DESIGN)?;
        Ok(task)
    }

    /// Step limit of an episode.
    pub fn max_steps(&self) -> usize {
        self.config.max_steps
    }

    /// The design of the running episode.
    pub fn design(&self) -> [f64; 7] {
        self.design
    }

    /// The robot now.
    pub fn robot(&self) -> &crate::Robot {
        &self.runner.robot
    }

    /// The latest 0.1 s sample of the robot (for recordings), if a step ran.
    pub fn last_sample(&self) -> Option<&crate::gait::Sample> {
        self.runner.samples.last()
    }

    /// Time in the episode, s.
    pub fn time_s(&self) -> f64 {
        self.runner.time_s() - self.t0_s
    }

    /// Name (with unit) of every observation entry.
    pub fn observation_names() -> Vec<String> {
        let legs = crate::robot::LEG_NAMES.map(str::to_lowercase);
        let mut v: Vec<String> = legs.iter().map(|l| format!("tendon_{l}_mm")).collect();
        v.extend(legs.iter().map(|l| format!("target_{l}_mm")));
        v.extend(["velocity_forward_mm_s".into(), "velocity_lateral_mm_s".into()]);
        v.push("com_height_mm".into());
        v.push("heading_change_rad".into());
        v.extend(["front_roll_rad", "front_pitch_rad", "rear_roll_rad", "rear_pitch_rad"].map(String::from));
        v.extend(["phase_sin", "phase_cos"].map(String::from));
        v.extend(legs.iter().map(|l| format!("foot_{l}_height_mm")));
        v.extend(DESIGN_NAMES.map(String::from));
        v
    }

    /// Starts an episode with `design` from the prepared robot.
    pub fn start(&mut self, design: &[f64]) -> Result<()> {
        self.design = check_design(design)?;
        self.runner = self.start.clone();
        for leg in 0..4 {
            self.runner.robot.set_module_stiffness(leg, 1, self.design[leg])?;
        }
        let settle = (self.config.settle_s / 0.01).round() as usize;
        for _ in 0..settle {
            self.runner.tick(true)?;
        }
        self.runner.samples.clear();
        self.targets_m = [0.0; 4];
        self.t0_s = self.runner.time_s();
        let (_, heading) = self.runner.robot.heading();
        self.heading0 = heading;
        self.com0 = self.runner.robot.centre_of_mass();
        self.prev_com = self.com0;
        self.prev_energy_j = self.energy_j();
        self.velocity_mm_s = [0.0; 2];
        Ok(())
    }

    fn energy_j(&self) -> f64 {
        self.runner.robot.motor_work_j() + self.runner.heater_energy_j
    }

    fn along_heading(&self, d: nalgebra::Vector3<f64>) -> [f64; 2] {
        let (s, c) = self.heading0.sin_cos();
        [d.x * c + d.y * s, -d.x * s + d.y * c]
    }

    /// One control step: the four actions in [-1, 1] (clipped) set the leg tendons' targets
    /// from 0 (-1) to the design's displacement (+1); the physics runs 0.1 s.
    pub fn advance(&mut self, action: [f64; 4]) -> Result<LocomotionStep> {
        if action.iter().any(|a| !a.is_finite()) {
            return Err(invalid(format!("action {action:?}: give four finite numbers in [-1, 1]")));
        }
        let d_m = self.design[4] * 1e-3;
        let v_m_s = self.design[6] * 1e-3;
        let base = match self.config.base_gait {
            BaseGait::None => [0.0; 4],
            BaseGait::HandWalk => hand_walk_action(self.time_s(), self.design[5]),
        };
        for (leg, (a, b)) in action.iter().zip(base).enumerate() {
            let target = d_m * 0.5 * ((a.clamp(-1.0, 1.0) + b).clamp(-1.0, 1.0) + 1.0);
            if (target - self.targets_m[leg]).abs() > 1e-6 {
                self.runner.motor_move(leg, target, v_m_s)?;
                self.targets_m[leg] = target;
            }
        }
        for _ in 0..(CONTROL_PERIOD_S / 0.01).round() as usize {
            self.runner.tick(true)?;
        }
        let com = self.runner.robot.centre_of_mass();
        let step = self.along_heading(com - self.prev_com);
        self.velocity_mm_s = step.map(|x| x * 1e3 / CONTROL_PERIOD_S);
        self.prev_com = com;
        let energy = self.energy_j();
        let spent = energy - self.prev_energy_j;
        self.prev_energy_j = energy;
        let fallen = self.runner.robot.uprightness() < self.fall_cos;
        let c = &self.config;
        let terms = [
            c.forward_per_mm * step[0] * 1e3,
            -c.energy_per_j * spent,
            if fallen { -c.fall_penalty } else { 0.0 },
            -c.heading_per_rad * self.heading_change_rad().abs(),
        ];
        let forward_mm = self.along_heading(com - self.com0)[0] * 1e3;
        Ok(LocomotionStep { terms, fallen, forward_mm })
    }

    /// The heading's change since the episode started, rad (in [-pi, pi)).
    pub fn heading_change_rad(&self) -> f64 {
        let (_, heading) = self.runner.robot.heading();
        crate::robot::heading_change_rad(self.heading0, heading)
    }

    /// Writes the observation ([`OBSERVATION_LEN`] entries, named by
    /// [`Self::observation_names`]) into `obs`.
    pub fn observe(&self, obs: &mut [f64]) -> Result<()> {
        if obs.len() != OBSERVATION_LEN {
            return Err(invalid(format!("observation buffer of {} entries, need {OBSERVATION_LEN}", obs.len())));
        }
        let robot = &self.runner.robot;
        for leg in 0..4 {
            obs[leg] = (self.runner.winding_m(leg) - self.zero_m[leg]) * 1e3;
            obs[4 + leg] = self.targets_m[leg] * 1e3;
        }
        obs[8..10].copy_from_slice(&self.velocity_mm_s);
        obs[10] = robot.centre_of_mass().z * 1e3;
        obs[11] = self.heading_change_rad();
        let pi = std::f64::consts::PI;
        let tilt = robot.body_tilt_rad();
        obs[12..14].copy_from_slice(&tilt[0]);
        obs[14..16].copy_from_slice(&tilt[1]);
        let phase = 2.0 * pi * self.time_s() / self.design[5];
        obs[16] = phase.sin();
        obs[17] = phase.cos();
        for (i, f) in robot.feet_m().iter().enumerate() {
            obs[18 + i] = f[2] * 1e3;
        }
        obs[22..29].copy_from_slice(&self.design);
        if obs.iter().any(|v| !v.is_finite()) {
            return Err(RobotError::Invalid("the observation is not finite (the simulation failed)".into()));
        }
        Ok(())
    }
}
