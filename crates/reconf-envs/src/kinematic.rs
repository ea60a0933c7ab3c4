//! Section 4.2.2: a five-module arm (any N) on the quasi-static three-tendon model reaches a
//! goal around planar obstacles; reward of Eq. 4.13.
//!
//! Readings of the thesis (it prints neither the obstacles' extent nor the reward constants):
//! * obstacle 1 is a thin wall (1 mm) at x = -25 mm, the arm on its +x side, spanning
//!   y in [-100, 100] mm and z in [80, 300] mm by default: the straight line from the arm's
//!   tip at rest (0, 0, 255) mm to the goal (-50, 0, 50) mm crosses it, and the arm must pass
//!   under its lower edge. A wall from the base plane up cannot be meant: the plates'
//!   circumradius is 26 mm, so a module near the base that twists by 60 degrees (any collapse)
//!   puts a plate corner through x = -25 mm, and every design found by
//!   `ThreeTendonSolver::closest_reach` reaches the goal with module 1's top plate there;
//!   obstacle 2 is the same wall at x = -60 mm for z in [135, 200] mm (as printed);
//! * `r_c = 10`, `r_s = 20`, `r_d = 20` with `d` in mm (the distance term is then 100 at the
//!   goal, 6.2 at the 3 mm success radius and 0.09 at the start, `0.2 + d` keeping it finite).
//!   With `r_d = 1` the term is so small against the collision penalty that PPO learns to keep
//!   the arm still (measured: 0 % success and the arm at rest after 1 M steps); with 20 it
//!   moves towards the goal (see `docs/results-rl.md`);
//! * a collision ends the episode (the model has no contact forces to stop the arm); reaching
//!   the goal does not (the success bonus is paid on every step within 3 mm). With
//!   `block_on_collision` a colliding step is undone instead, as if the wall stopped the arm
//!   where it was: the penalty is paid and the episode goes on, so the policy can explore
//!   along the walls and every state it visits is collision-free;
//! * the action changes the tendon displacements by at most 5 mm per step (the model is
//!   quasi-static: a step is a new equilibrium), clipped to `[0, reach]`;
//! * "the manipulator shape" in the observation is the diagonal lengths `B` (Eq. 4.8) and the
//!   end effector.

use reconf_origami::collision::{ChainCollider, DEFAULT_LINK_RADIUS, Obstacle};
use reconf_origami::geometry::{DEFAULT_TUBE_STIFFNESS, alternating_stack};
use reconf_origami::{Method, ThreeTendonSolution, ThreeTendonSolver};
use reconf_units::M_PER_MM;
use serde::Deserialize;

use crate::env::TaskStep;
use crate::{MAX_TERMS, Result, invalid};

/// Settings (constructor keywords of `reconf/OrigamiReachKinematic-v0`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct KinematicReachConfig {
    /// Modules, alternating CW/CCW from the bottom.
    pub modules: usize,
    /// Tube bending stiffness of every module, N·m/rad.
    pub tube_stiffness_nm_per_rad: f64,
    /// Goal, mm.
    pub goal_mm: [f64; 3],
    /// Goals drawn uniformly in a ball of this radius about `goal_mm` (0: fixed), mm.
    pub goal_radius_mm: f64,
    /// Obstacle 1 (the wall at x = -25 mm).
    pub obstacle_1: bool,
    /// Its plane, mm.
    pub obstacle_1_x_mm: f64,
    /// Its extent along y, mm.
    pub obstacle_1_y_mm: [f64; 2],
    /// Its extent along z, mm.
    pub obstacle_1_z_mm: [f64; 2],
    /// Obstacle 2 (the wall at x = -60 mm, z 135-200 mm).
    pub obstacle_2: bool,
    /// Its plane, mm.
    pub obstacle_2_x_mm: f64,
    /// Its extent along y, mm.
    pub obstacle_2_y_mm: [f64; 2],
    /// Its extent along z, mm.
    pub obstacle_2_z_mm: [f64; 2],
    /// Wall thickness (behind the plane, towards -x), mm.
    pub wall_thickness_mm: f64,
    /// Link radius for collision, mm.
    pub link_radius_mm: f64,
    /// A part below the base plane counts as a collision.
    pub base_plane: bool,
    /// Modules of the chain touching each other count as a collision.
    pub self_collision: bool,
    /// Largest change of a tendon displacement per step (action 1), mm.
    pub max_step_mm: f64,
    /// Step limit.
    pub max_steps: usize,
    /// `r_c` of Eq. 4.13.
    pub collision_penalty: f64,
    /// `r_s` of Eq. 4.13.
    pub success_bonus: f64,
    /// `r_d` of Eq. 4.13 (distance in mm).
    pub distance_scale: f64,
    /// `d_s`, mm.
    pub success_mm: f64,
    /// A collision ends the episode.
    pub terminate_on_collision: bool,
    /// A colliding step is undone (the arm stays where it was) and the episode goes on; the
    /// penalty is paid. Takes precedence over `terminate_on_collision`.
    pub block_on_collision: bool,
    /// Reaching the goal ends the episode.
    pub terminate_on_success: bool,
    /// The design when none is drawn, N·m/rad (default 1.0 for every SVJ).
    pub stiffness: Option<Vec<f64>>,
}

impl Default for KinematicReachConfig {
    fn default() -> Self {
        Self {
            modules: 5,
            tube_stiffness_nm_per_rad: DEFAULT_TUBE_STIFFNESS,
            goal_mm: [-50.0, 0.0, 50.0],
            goal_radius_mm: 0.0,
            obstacle_1: true,
            obstacle_1_x_mm: -25.0,
            obstacle_1_y_mm: [-100.0, 100.0],
            obstacle_1_z_mm: [80.0, 300.0],
            obstacle_2: false,
            obstacle_2_x_mm: -60.0,
            obstacle_2_y_mm: [-100.0, 100.0],
            obstacle_2_z_mm: [135.0, 200.0],
            wall_thickness_mm: 1.0,
            link_radius_mm: DEFAULT_LINK_RADIUS / M_PER_MM,
            base_plane: true,
            self_collision: true,
            max_step_mm: 5.0,
            max_steps: 150,
            collision_penalty: 10.0,
            success_bonus: 20.0,
            distance_scale: 20.0,
            success_mm: 3.0,
            terminate_on_collision: true,
            block_on_collision: false,
            terminate_on_success: false,
            stiffness: None,
        }
    }
}

fn wall(x_mm: f64, y: [f64; 2], z: [f64; 2], t_mm: f64) -> Result<Obstacle> {
    if !(y[1] > y[0] && z[1] > z[0] && t_mm > 0.0)
        || [x_mm, y[0], y[1], z[0], z[1], t_mm].iter().any(|v| !v.is_finite())
    {
        return Err(invalid(format!(
            "wall at x = {x_mm} mm, y {y:?} mm, z {z:?} mm, thickness {t_mm} mm: give increasing finite extents and a positive thickness"
        )));
    }
    Ok(Obstacle::Cuboid {
        centre: [(x_mm - 0.5 * t_mm) * M_PER_MM, 0.5 * (y[0] + y[1]) * M_PER_MM, 0.5 * (z[0] + z[1]) * M_PER_MM],
        half_extents: [0.5 * t_mm * M_PER_MM, 0.5 * (y[1] - y[0]) * M_PER_MM, 0.5 * (z[1] - z[0]) * M_PER_MM],
        euler_xyz: [0.0; 3],
    })
}

/// The task (see the module docs).
#[derive(Debug)]
pub struct KinematicReach {
    config: KinematicReachConfig,
    solver: ThreeTendonSolver,
    collider: ChainCollider,
    solution: ThreeTendonSolution,
    /// The state before the step, to undo a colliding one (`block_on_collision`).
    previous: ThreeTendonSolution,
    reach: [f64; 3],
    displacement: [f64; 3],
    default_stiffness: Vec<f64>,
}

impl KinematicReach {
    /// Builds the arm, its solver and its collider.
    pub fn new(config: KinematicReachConfig) -> Result<Self> {
        let c = &config;
        if !(1..=16).contains(&c.modules) {
            return Err(invalid(format!("modules = {}: give 1 to 16", c.modules)));
        }
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(invalid(format!("{name} = {v}: must be positive"))) }
        };
        positive("max_step_mm", c.max_step_mm)?;
        positive("success_mm", c.success_mm)?;
        positive("link_radius_mm", c.link_radius_mm)?;
        if c.max_steps == 0 {
            return Err(invalid("max_steps must be at least 1"));
        }
        for (name, v) in [
            ("collision_penalty", c.collision_penalty),
            ("success_bonus", c.success_bonus),
            ("distance_scale", c.distance_scale),
            ("goal_radius_mm", c.goal_radius_mm),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(invalid(format!("{name} = {v}: must be finite and >= 0")));
            }
        }
        let modules = alternating_stack(c.modules, c.tube_stiffness_nm_per_rad).map_err(|e| invalid(e.to_string()))?;
        let mut obstacles = Vec::new();
        if c.obstacle_1 {
            obstacles.push(wall(c.obstacle_1_x_mm, c.obstacle_1_y_mm, c.obstacle_1_z_mm, c.wall_thickness_mm)?);
        }
        if c.obstacle_2 {
            obstacles.push(wall(c.obstacle_2_x_mm, c.obstacle_2_y_mm, c.obstacle_2_z_mm, c.wall_thickness_mm)?);
        }
        let collider = ChainCollider::new(&modules, &obstacles, c.link_radius_mm * M_PER_MM)
            .map_err(|e| invalid(e.to_string()))?;
        let solver = ThreeTendonSolver::try_new(modules).map_err(|e| invalid(e.to_string()))?;
        let default_stiffness = crate::design::default_stiffness(&c.stiffness, c.modules)?;
        Ok(Self {
            reach: solver.reach(),
            solver,
            collider,
            solution: ThreeTendonSolution::empty(),
            previous: ThreeTendonSolution::empty(),
            displacement: [0.0; 3],
            default_stiffness,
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
        self.config.goal_mm.map(|v| v * M_PER_MM)
    }

    pub(crate) fn goal_radius_m(&self) -> f64 {
        self.config.goal_radius_mm * M_PER_MM
    }

    pub(crate) fn max_steps(&self) -> usize {
        self.config.max_steps
    }

    pub(crate) fn term_names(&self) -> &'static [&'static str] {
        &["collision", "success", "distance"]
    }

    pub(crate) fn observation_len(&self) -> usize {
        9 + 6 * self.config.modules
    }

    pub(crate) fn observation_names(&self) -> Vec<String> {
        let n = self.config.modules;
        let mut v: Vec<String> = (1..=3).map(|i| format!("tendon_{i}_displacement_mm")).collect();
        for m in 1..=n {
            v.extend((1..=3).map(|i| format!("stiffness_m{m}_{i}_nm_per_rad")));
        }
        for m in 1..=n {
            v.extend((1..=3).map(|i| format!("diagonal_m{m}_{i}_mm")));
        }
        v.extend(["x", "y", "z"].map(|a| format!("end_effector_{a}_mm")));
        v.extend(["x", "y", "z"].map(|a| format!("goal_{a}_mm")));
        v
    }

    pub(crate) fn distance_m(&self, goal: [f64; 3]) -> f64 {
        let p = self.solution.end_effector;
        ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2) + (p[2] - goal[2]).powi(2)).sqrt()
    }

    pub(crate) fn start(&mut self, stiffness: &[f64], _goal: [f64; 3]) -> Result<()> {
        self.displacement = [0.0; 3];
        self.solver
            .solve_into(stiffness, self.displacement, false, Method::Auto, &mut self.solution)
            .map_err(|e| crate::EnvError::Model(e.to_string()))?;
        self.collider.update(self.solution.shapes()).map_err(|e| crate::EnvError::Model(e.to_string()))?;
        Ok(())
    }

    pub(crate) fn advance(
        &mut self,
        action: &[f64],
        stiffness: &[f64],
        goal: [f64; 3],
    ) -> std::result::Result<TaskStep, String> {
        let c = &self.config;
        let d =
            [0, 1, 2].map(|i| (self.displacement[i] + action[i] * c.max_step_mm * M_PER_MM).clamp(0.0, self.reach[i]));
        if c.block_on_collision {
            self.previous.clone_from(&self.solution);
        }
        self.solver.solve_into(stiffness, d, true, Method::Auto, &mut self.solution).map_err(|e| e.to_string())?;
        self.collider.update(self.solution.shapes()).map_err(|e| e.to_string())?;
        let hit = self.collider.first_collision(c.base_plane, c.self_collision);
        let collision = hit.is_some();
        if collision && c.block_on_collision {
            std::mem::swap(&mut self.solution, &mut self.previous);
            self.collider.update(self.solution.shapes()).map_err(|e| e.to_string())?;
        }
        self.displacement = self.solution.achieved;
        let dist_mm = self.distance_m(goal) / M_PER_MM;
        let success = !collision && dist_mm < c.success_mm;
        let mut terms = [0.0; MAX_TERMS];
        terms[0] = if collision { -c.collision_penalty } else { 0.0 };
        terms[1] = if dist_mm < c.success_mm { c.success_bonus } else { 0.0 };
        terms[2] = c.distance_scale / (0.2 + dist_mm);
        Ok(TaskStep {
            terms,
            terminated: (collision && c.terminate_on_collision && !c.block_on_collision)
                || (success && c.terminate_on_success),
            success,
            collision,
            distance_mm: dist_mm,
            forward_mm: 0.0,
            contact: hit.map(|h| format!("{:?} against {:?}", h.part, h.with)),
        })
    }

    pub(crate) fn success_radius_m(&self) -> f64 {
        self.config.success_mm * M_PER_MM
    }

    pub(crate) fn view(&self) -> crate::EnvView<'_> {
        crate::EnvView {
            modules: self.solver.modules(),
            shapes: self.solution.shapes(),
            obstacles: self.collider.obstacles(),
            base_plane: self.config.base_plane,
            payload: None,
            goal_m: [0.0; 3],
            end_effector_m: self.solution.end_effector,
            tendon_m: self.displacement,
            tensions_n: self.solution.tensions,
            energy_j: self.solution.energy,
            time_s: 0.0,
            step: 0,
        }
    }

    pub(crate) fn observe(&self, stiffness: &[f64], goal: [f64; 3], obs: &mut [f64]) {
        let n = self.config.modules;
        obs[..3].copy_from_slice(&self.displacement.map(|v| v / M_PER_MM));
        obs[3..3 + 3 * n].copy_from_slice(stiffness);
        for (o, b) in obs[3 + 3 * n..3 + 6 * n].iter_mut().zip(&self.solution.diagonals) {
            *o = b / M_PER_MM;
        }
        let k = 3 + 6 * n;
        for i in 0..3 {
            obs[k + i] = self.solution.end_effector[i] / M_PER_MM;
            obs[k + 3 + i] = goal[i] / M_PER_MM;
        }
    }
}
