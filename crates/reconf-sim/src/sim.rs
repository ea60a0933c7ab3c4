//! The simulator: plates as rapier bodies, links as joints, elasticity and tendons as
//! implicit joint motors re-linearised every physics step.

use ::nalgebra::Vector3;
use rapier3d_f64::prelude::*;
use reconf_origami::collision::Obstacle;
use reconf_origami::pose::rotation_from_euler_xyz;

use crate::chain::groups::{LINKS, PLATES, WORLD};
use crate::chain::{Chain, ChainSpec, grot, gv};
use crate::config::{PHYSICS_DT_S, Payload, STEPS_PER_CONTROL, SimConfig};
use crate::error::{Result, in_range, invalid};
use crate::state::SimState;

/// Design range of the SVJ stiffness accepted by [`Sim::reset`], N·m/rad (the crate accepts
/// the origami crate's plausible range; the thesis's design range is 0.4-2.5).
pub const MAX_STIFFNESS: f64 = reconf_origami::error::MAX_STIFFNESS;
/// A rigid link (vertical, or a locked diagonal) off its length by more than this for
/// [`DRIFT_PATIENCE_STEPS`] physics steps in a row makes a run unstable, m. (Contact impacts
/// in a deeply folded stack can spike it for a step; the refined substeps bring it back.)
pub const MAX_LINK_DRIFT_M: f64 = 1.0e-3;
/// Physics steps a drift past [`MAX_LINK_DRIFT_M`] may last.
pub const DRIFT_PATIENCE_STEPS: u32 = 10;
/// A rigid link off by more than this, even for one step, makes a run unstable, m.
pub const MAX_LINK_SPIKE_M: f64 = 3.0e-3;
/// A plate faster than this counts as an explosion, m/s.
pub const MAX_SPEED_M_S: f64 = 10.0;
/// Settling: plate speed below this, m/s.
pub const SETTLE_SPEED_M_S: f64 = 1e-5;
/// Settling: tension change per physics step below this, N.
pub const SETTLE_TENSION_N: f64 = 1e-4;
/// Settling: a taut tendon within this of its command, m.
pub const SETTLE_LENGTH_M: f64 = 1e-7;
/// Settling: physics steps in a row that meet the thresholds.
pub const SETTLE_STEPS: usize = 20;
/// Link drift, m, or plate speed, m/s, above which the next steps take more substeps (4
/// times, up to 16 times as they grow).
pub const DRIFT_REFINE_M: f64 = 0.1e-3;
/// Plate speed above which the next steps take more substeps, m/s.
pub const SPEED_REFINE_M_S: f64 = 0.1;
/// A simulation of one stack of modules.
///
/// Create it once, [`Sim::reset`] it with a stiffness vector for each run, then command the
/// tendons and step. The simulator's own part of a step allocates nothing (rapier 0.36's
/// pipeline makes about 8 small allocations per step for a two-module stack).
pub struct Sim {
    config: SimConfig,
    world: PhysicsWorld,
    chain: Chain,
    step_count: u64,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim")
            .field("modules", &self.config.modules.len())
            .field("step", &self.step_count)
            .field("command_m", &self.chain.command())
            .finish_non_exhaustive()
    }
}

/// An empty world with the crate's integration settings: physics step [`PHYSICS_DT_S`],
/// `substeps` x `pgs_iterations`, gravity along `-z` if asked, and contact tolerances
/// scaled to module-sized (5 cm) bodies.
pub fn new_world(gravity: bool, solver: &crate::config::SolverSettings) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = if gravity { Vector::new(0.0, 0.0, -9.81) } else { Vector::ZERO };
    let p = &mut world.integration_parameters;
    p.dt = PHYSICS_DT_S;
    p.num_solver_iterations = solver.substeps;
    p.num_internal_pgs_iterations = solver.pgs_iterations;
    // Module-sized bodies (5 cm): contact slop and corrective speeds scale with this.
    p.length_unit = 0.05;
    world
}

/// A copy of `world` to run on from the same state (bodies, colliders, joints, contacts and
/// their warm-start impulses, islands). The pipelines are scratch space and start empty, so
/// every copy of one snapshot steps alike: the way an environment restarts episodes from a
/// prepared state without repeating the preparation.
pub fn clone_world(world: &PhysicsWorld) -> PhysicsWorld {
    PhysicsWorld {
        gravity: world.gravity,
        integration_parameters: world.integration_parameters,
        physics_pipeline: PhysicsPipeline::new(),
        collision_pipeline: CollisionPipeline::new(),
        islands: world.islands.clone(),
        broad_phase: world.broad_phase.clone(),
        narrow_phase: world.narrow_phase.clone(),
        bodies: world.bodies.clone(),
        colliders: world.colliders.clone(),
        impulse_joints: world.impulse_joints.clone(),
        multibody_joints: world.multibody_joints.clone(),
        soft_bodies: world.soft_bodies.clone(),
        ccd_solver: world.ccd_solver.clone(),
    }
}

/// Substeps for the next physics step given the hardest chain's `load` (link drift and
/// plate speed in units of the refinement thresholds): 4 times `base`, up to 16 times as
/// the load grows, back to `base` once it is under half. Rigid links drift under heavy
/// loads in contact and fast motion (a buckling snap under a payload) precedes drift; more,
/// shorter substeps bring them back while quiet steps stay cheap.
pub fn refine_substeps(world: &mut PhysicsWorld, base: usize, load: f64) {
    let p = &mut world.integration_parameters;
    if load > 1.0 {
        let factor = 2usize.pow((load as u32).clamp(2, 4));
        p.num_solver_iterations = p.num_solver_iterations.max(factor * base);
    } else if load < 0.5 {
        p.num_solver_iterations = base;
    }
}

impl Sim {
    /// Builds the world for `config` at rest, with every SVJ stiffness 1 N·m/rad.
    pub fn new(config: SimConfig) -> Result<Self> {
        config.validate()?;
        let mut world = new_world(config.gravity, &config.solver);
        let base = world.insert_body(RigidBodyBuilder::fixed());
        let world_groups = InteractionGroups::new(WORLD, PLATES | LINKS, InteractionTestMode::And);
        let spec = ChainSpec {
            modules: config.modules.clone(),
            masses: config.masses.clone(),
            routing: config.routing,
            tendon: config.tendon,
            joint_damping_n_s_per_m: config.joint_damping_n_s_per_m,
            friction: config.friction,
            link_radius_m: config.link_radius_m,
            link_contacts: config.ground || !config.obstacles.is_empty(),
        };
        let mut chain = Chain::new(&mut world, base, Pose::IDENTITY, spec)?;
        if config.ground {
            let c = ColliderBuilder::halfspace(rapier3d_f64::na::Unit::new_unchecked(Vector::Z))
                .collision_groups(world_groups)
                .friction(config.friction);
            world.insert_collider(c.build(), Some(base));
        }
        for o in &config.obstacles {
            world.insert_collider(
                obstacle_collider(o)?.collision_groups(world_groups).friction(config.friction).build(),
                Some(base),
            );
        }
        chain.mount_payload(&mut world, config.payload.as_ref());
        Ok(Sim { config, world, chain, step_count: 0 })
    }

    /// The configuration the world was built from.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Mounts `payload` on the top plate, or takes it off (`None`); takes effect from the
    /// next step (call [`Sim::reset`] to start a run from rest with it).
    pub fn set_payload(&mut self, payload: Option<Payload>) -> Result<()> {
        if let Some(p) = &payload {
            p.validate()?;
        }
        self.chain.mount_payload(&mut self.world, payload.as_ref());
        self.config.payload = payload;
        Ok(())
    }

    /// Puts the stack back at rest (straight, tendons slack, commands zero) with SVJ
    /// stiffnesses `stiffness` (3N entries, module by module, N·m/rad) and every SVJ soft.
    pub fn reset(&mut self, stiffness: &[f64]) -> Result<()> {
        self.chain.reset(&mut self.world, stiffness)?;
        self.step_count = 0;
        Ok(())
    }

    /// Makes SVJ `i` of module `module` rigid at its present length (the heated joint has
    /// cooled: chapter 2's binary SVJs, a "rigid-bent" clip) or soft again.
    pub fn set_rigid(&mut self, module: usize, i: usize, rigid: bool) -> Result<()> {
        self.chain.set_rigid(module, i, rigid)
    }

    /// Commanded tendon displacements (pull, m; 0 = rest length). With the central routing
    /// only the first entry is used. Negative or non-finite values are refused.
    pub fn set_command(&mut self, displacement_m: [f64; 3]) -> Result<()> {
        self.chain.set_command(displacement_m)
    }

    /// The largest displacement each tendon can be commanded, m: every diagonal of its side
    /// folded to its fold limit (three tendons) or every module flat (central).
    pub fn command_limit(&self) -> [f64; 3] {
        self.chain.command_limit()
    }

    /// How far each tendon is shortened from its rest length, m (the achieved
    /// displacements; the central tendon's in entry 0).
    pub fn displacement_m(&self) -> [f64; 3] {
        self.chain.displacement_m()
    }

    /// The commanded displacements, m.
    pub fn command(&self) -> [f64; 3] {
        self.chain.command()
    }

    /// The state after the last step.
    pub fn state(&self) -> &SimState {
        self.chain.state()
    }

    /// Physics steps since the last reset.
    pub fn steps(&self) -> u64 {
        self.step_count
    }

    /// One control step: [`STEPS_PER_CONTROL`] physics steps of [`PHYSICS_DT_S`].
    pub fn control_step(&mut self) -> Result<&SimState> {
        for _ in 0..STEPS_PER_CONTROL {
            self.step()?;
        }
        Ok(self.chain.state())
    }

    /// Holds the command and steps until the stack is at rest, for at most
    /// `max_control_steps` control steps; `true` when it settled. At rest means, for
    /// [`SETTLE_STEPS`] physics steps in a row: every plate moving slower than
    /// [`SETTLE_SPEED_M_S`] (by how far it moved in the step),
    /// every tendon's tension changing by less than [`SETTLE_TENSION_N`] per step and every
    /// tendon whose servo has wound in within [`SETTLE_LENGTH_M`] of its commanded length
    /// (the servo has finished). The bodies' reported velocities would mislead: under gravity the solver
    /// leaves about 0.2 mm/s in them while the poses no longer change.
    pub fn settle(&mut self, max_control_steps: usize) -> Result<bool> {
        let mut calm = 0;
        for _ in 0..max_control_steps * STEPS_PER_CONTROL {
            let before = self.chain.state().tensions_n;
            self.step()?;
            let s = self.chain.state();
            let mut still = s.max_motion_m_s < SETTLE_SPEED_M_S;
            for (i, was) in before.iter().enumerate() {
                still &= (s.tensions_n[i] - was).abs() < SETTLE_TENSION_N;
                // A servo still winding (or paying out) has not finished; one at its motor's
                // limit or with nothing wound in holds whatever the line gives.
                if self.chain.retraction(i) > 0.0 && s.tensions_n[i] < self.config.tendon.max_tension_n {
                    still &= self.chain.tendon_error(i).abs() < SETTLE_LENGTH_M;
                }
            }
            calm = if still { calm + 1 } else { 0 };
            if calm >= SETTLE_STEPS {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// One physics step of [`PHYSICS_DT_S`].
    pub fn step(&mut self) -> Result<()> {
        self.chain.prepare(&mut self.world, PHYSICS_DT_S);
        refine_substeps(
            &mut self.world,
            self.config.solver.substeps,
            self.chain.load(DRIFT_REFINE_M, SPEED_REFINE_M_S),
        );
        self.world.step();
        self.step_count += 1;
        self.chain.refresh(&self.world, PHYSICS_DT_S, self.step_count as f64 * PHYSICS_DT_S);
        self.chain.set_contacts(self.world.narrow_phase.contact_pairs().filter(|p| p.has_any_active_contact()).count());
        self.chain.check(self.step_count)
    }
}

/// A rapier collider for one of `reconf-origami`'s obstacles (errors name the bad number).
pub fn obstacle_collider(o: &Obstacle) -> Result<ColliderBuilder> {
    let finite = |name: &str, v: [f64; 3]| -> Result<Vector3<f64>> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vector3::new(v[0], v[1], v[2]))
        } else {
            Err(invalid(format!("obstacle {name} {v:?} is not finite")))
        }
    };
    Ok(match *o {
        Obstacle::Plane { point, normal } => {
            let p = finite("point (m)", point)?;
            let n =
                finite("normal", normal)?.try_normalize(1e-300).ok_or_else(|| invalid("obstacle normal is zero"))?;
            ColliderBuilder::halfspace(rapier3d_f64::na::Unit::new_unchecked(gv(&n)))
                .position(Pose::from_translation(gv(&p)))
        }
        Obstacle::Cuboid { centre, half_extents, euler_xyz } => {
            let c = finite("centre (m)", centre)?;
            for h in half_extents {
                in_range("obstacle half extent (m)", h, 1e-6, 100.0)?;
            }
            finite("rotation (rad)", euler_xyz)?;
            let r = grot(&rotation_from_euler_xyz(euler_xyz));
            ColliderBuilder::cuboid(half_extents[0], half_extents[1], half_extents[2])
                .position(Pose::from_parts(gv(&c), r))
        }
        Obstacle::Cylinder { centre, radius, half_height, euler_xyz } => {
            finite("centre (m)", centre)?;
            in_range("obstacle radius (m)", radius, 1e-6, 100.0)?;
            in_range("obstacle half height (m)", half_height, 1e-6, 100.0)?;
            finite("rotation (rad)", euler_xyz)?;
            ColliderBuilder::cylinder(half_height, radius).position(Obstacle::cylinder_pose(&centre, &euler_xyz))
        }
    })
}
