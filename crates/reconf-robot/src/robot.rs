//! The robot in the physics world: a front and a rear body on sliding guides, the central
//! body as the guides' elastic, tendon-driven degree of freedom, four legs as
//! [`reconf_sim::Chain`]s on the central tendon, the ground with directional friction for
//! the feet and, for inching, two walls placed beside the robot once it is set up.
//!
//! Frame: x forward (the walking direction), y left, z up, the ground at z = 0.

use ::nalgebra::Vector3;
use rapier3d_f64::glamx::DQuat;
use rapier3d_f64::na::Unit;
use rapier3d_f64::prelude::*;
use reconf_origami::geometry::alternating_stack;
use reconf_origami::{ElasticModel, ModuleGeometry};
use reconf_sim::chain::groups::{LINKS, PLATES, WORLD};
use reconf_sim::chain::npose;
use reconf_sim::config::{ModuleMass, PHYSICS_DT_S, Routing, SolverSettings, TendonDrive};
use reconf_sim::sim::{DRIFT_REFINE_M, new_world, refine_substeps};
use reconf_sim::{Chain, ChainSpec};

use crate::error::{Result, RobotError, invalid};
use crate::file::RobotFile;

/// Modules per leg (section 2.4.1).
pub const MODULES_PER_LEG: usize = 4;
/// SVJs of the central body: two CW + CCW pairs of modules, three each (section 2.4.2).
pub const CENTRAL_SVJS: usize = 2 * 2 * 3;
/// The legs in motor-channel order: front left, front right, rear left, rear right.
pub const LEG_NAMES: [&str; 4] = ["FL", "FR", "RL", "RR"];
/// The turn from heading `from` to `to`, rad, in [-pi, pi).
pub(crate) fn heading_change_rad(from: f64, to: f64) -> f64 {
    let pi = std::f64::consts::PI;
    (to - from + pi).rem_euclid(2.0 * pi) - pi
}

/// Plate speed relative to its leg's body above which the physics refines its substeps. The
/// arm's 0.1 m/s (`reconf_sim::sim::SPEED_REFINE_M_S`) anticipates a buckling snap; a
/// walking leg swings past it every step (its foot at about 0.2 m/s), and refining those
/// swings took half the steps at 4-16x the substeps. Link drift still refines at its own
/// threshold. At 0.3 m/s walking and crawling keep their calibrated speeds (25.0 and 22.2
/// mm/s over 10 cycles, against 23.8 and 22.2) at 1.6-1.9x less wall time.
const LEG_SPEED_REFINE_M_S: f64 = 0.3;
/// Natural frequency of contacts with the ground and walls, Hz (rapier's default is 60).
const STATIC_CONTACT_HZ: f64 = 300.0;
/// Natural frequency of contacts between moving parts, Hz (rapier's default is 30).
const CONTACT_HZ: f64 = 150.0;
/// Stiffness of the lock that holds a rigid central body, N/m.
const CENTRAL_LOCK_N_PER_M: f64 = 1.0e6;
/// Line stiffness of the fifth tendon, N/m (as the legs' default line).
const CENTRAL_LINE_N_PER_M: f64 = 2.0e4;

/// Where a foot-ground contact slides: the hook gives a foot the forward or the backward
/// friction by the direction its contact point slides along the robot's heading.
#[derive(Debug, Clone)]
struct FootFriction {
    feet: [RigidBodyHandle; 4],
    front: RigidBodyHandle,
    forward: f64,
    backward: f64,
}

impl PhysicsHooks for FootFriction {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let foot = [ctx.rigid_body1, ctx.rigid_body2].into_iter().flatten().find(|h| self.feet.contains(h));
        let (Some(foot), Some(front)) = (foot, ctx.bodies.get(self.front)) else { return };
        let Some(body) = ctx.bodies.get(foot) else { return };
        let heading = front.position().rotation * Vector::X;
        let (linvel, angvel, com) = (body.linvel(), body.angvel(), body.center_of_mass());
        let Some(rigid) = ctx.rigid_mut() else { return };
        let Some(contact) = rigid.solver_contacts.first() else { return };
        // Contact points are world-space inside the hook.
        let point = contact.anchor1;
        let slide = linvel + angvel.cross(point - com);
        *rigid.friction = if slide.dot(heading) > 0.0 { self.forward } else { self.backward };
    }
}

/// The central body's energy along the guides, tabulated: both CW + CCW pairs contracting
/// axially, every diagonal equally (the guides and the cancelling twists keep them so).
#[derive(Debug, Clone)]
struct CentralCurve {
    /// Body gap (pair length), m, decreasing from the rest length.
    gap_m: Vec<f64>,
    /// Elastic energy of both pairs at each gap, J (with stiffness 1 N·m/rad; it scales).
    energy_j: Vec<f64>,
}

impl CentralCurve {
    fn new(cw: &ModuleGeometry, ccw: &ModuleGeometry) -> Result<Self> {
        let mut gap_m = Vec::new();
        let mut energy_j = Vec::new();
        let (mut s_cw, mut s_ccw) = (cw.rest_shape(), ccw.rest_shape());
        let (m_cw, m_ccw) = (ElasticModel::new(cw), ElasticModel::new(ccw));
        let b_ini = cw.diagonal_rest_lengths()[0];
        let fold = cw.fold_limit() * b_ini;
        let n = 200;
        for j in 0..=n {
            let b = b_ini - (b_ini - fold) * j as f64 / n as f64 * 0.98;
            let d = [b; 3];
            let (Some(a), Some(c)) = (m_cw.load(cw, &[1.0; 3], &d, &s_cw), m_ccw.load(ccw, &[1.0; 3], &d, &s_ccw))
            else {
                break;
            };
            s_cw = a.shape;
            s_ccw = c.shape;
            gap_m.push(a.shape.pose.translation.norm() + c.shape.pose.translation.norm() + cw.plate_offset() * 2.0);
            energy_j.push(2.0 * (a.energy_j + c.energy_j));
        }
        if gap_m.len() < 10 {
            return Err(invalid("the central body's modules have no axial collapse"));
        }
        Ok(CentralCurve { gap_m, energy_j })
    }

    fn rest(&self) -> f64 {
        self.gap_m[0]
    }

    fn shortest(&self) -> f64 {
        *self.gap_m.last().unwrap_or(&0.0)
    }

    /// Push apart (N, positive extends) and its slope magnitude (N/m) at `gap`, per unit
    /// stiffness.
    fn force(&self, gap: f64) -> (f64, f64) {
        let g = &self.gap_m;
        let i = match g.iter().position(|x| *x < gap) {
            Some(0) => return (0.0, 0.0),
            Some(i) => i,
            None => g.len() - 1,
        };
        // The push apart is -dE/d(gap): positive while contracted (the energy grows as the
        // gap shrinks).
        let push = |a: usize| -(self.energy_j[a] - self.energy_j[a - 1]) / (g[a] - g[a - 1]);
        let curv = if i >= 2 { ((push(i) - push(i - 1)) / (g[i] - g[i - 1])).abs() } else { 0.0 };
        (push(i), curv)
    }
}

/// The central body's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CentralState {
    /// Gap between front and rear body, m.
    pub gap_m: f64,
    /// Its rate, m/s.
    pub gap_speed_m_s: f64,
    /// Fifth tendon tension, N.
    pub tension_n: f64,
    /// Commanded tendon displacement, m.
    pub command_m: f64,
    /// The gap a rigid central body is locked at, m; `None` while its SVJs are soft.
    pub locked_gap_m: Option<f64>,
}

/// The inching walls: two vertical planes `gap_m` apart, parallel to `heading_rad` and
/// centred on the line through `centre_m` (x, y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walls {
    /// A point half-way between the walls, m.
    pub centre_m: [f64; 2],
    /// Their direction (about z), rad.
    pub heading_rad: f64,
    /// Distance between them, m.
    pub gap_m: f64,
}

impl Walls {
    /// The unit normal of the left wall's face (+y when the heading is 0), pointing into the
    /// corridor from the right wall.
    pub fn left(&self) -> [f64; 2] {
        [-self.heading_rad.sin(), self.heading_rad.cos()]
    }

    /// Signed distance of `p` (x, y) from the corridor's centre line, to the left, m.
    pub fn offset_m(&self, p: [f64; 2]) -> f64 {
        let n = self.left();
        (p[0] - self.centre_m[0]) * n[0] + (p[1] - self.centre_m[1]) * n[1]
    }
}

/// The robot in its world.
pub struct Robot {
    file: RobotFile,
    world: PhysicsWorld,
    front: RigidBodyHandle,
    rear: RigidBodyHandle,
    guide: ImpulseJointHandle,
    curve: CentralCurve,
    central: CentralState,
    central_work_j: f64,
    legs: Vec<Chain>,
    hooks: FootFriction,
    substeps: usize,
    steps: u64,
    walls: Option<Walls>,
}

impl Clone for Robot {
    /// A copy that runs on from the same state ([`reconf_sim::sim::clone_world`]).
    fn clone(&self) -> Self {
        Self {
            file: self.file.clone(),
            world: reconf_sim::sim::clone_world(&self.world),
            front: self.front,
            rear: self.rear,
            guide: self.guide,
            curve: self.curve.clone(),
            central: self.central,
            central_work_j: self.central_work_j,
            legs: self.legs.clone(),
            hooks: self.hooks.clone(),
            substeps: self.substeps,
            steps: self.steps,
            walls: self.walls,
        }
    }
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robot").field("steps", &self.steps).field("walls", &self.walls).finish_non_exhaustive()
    }
}

/// The modules of leg `leg` from the body: CW, CCW, CW, CCW on the left legs and the mirror
/// image (CCW first) on the right ones, so that the four legs' collapse twists cancel
/// instead of turning the robot (the thesis does not say how its legs were assembled).
pub fn leg_modules(leg: usize, tube_stiffness: f64) -> Result<Vec<ModuleGeometry>> {
    use reconf_origami::{Chirality, ModuleGeometrySpec, TopFrame};
    let left = leg.is_multiple_of(2);
    (0..MODULES_PER_LEG)
        .map(|m| {
            let ch = if (m % 2 == 0) == left { Chirality::Cw } else { Chirality::Ccw };
            let mut spec = ModuleGeometrySpec::table21(ch, TopFrame::default());
            spec.tube_stiffness = tube_stiffness;
            Ok(ModuleGeometry::try_new(&spec)?)
        })
        .collect()
}

/// Collision groups of the ground and the walls: plates and links touch them.
fn static_groups() -> InteractionGroups {
    InteractionGroups::new(WORLD, PLATES | LINKS, InteractionTestMode::And)
}

/// A leg's mount: where module 1's base frame sits in its body's frame (z pointing down
/// the leg).
fn leg_mount(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_parts(Vector::new(x, y, z), DQuat::from_rotation_z(yaw) * DQuat::from_rotation_x(std::f64::consts::PI))
}

impl Robot {
    /// Builds the robot standing on straight legs (every SVJ rigid-straight) just above
    /// the ground, with the legs turned by `leg_yaw_rad` (per leg, about the vertical; chosen
    /// by the gait layout). There are no walls until [`Robot::place_walls`].
    pub fn new(file: RobotFile, leg_yaw_rad: [f64; 4]) -> Result<Self> {
        file.validate()?;
        let solver = SolverSettings::default();
        let mut world = new_world(true, &solver);
        // Light plates carry the robot's weight: at rapier's default softness (60 Hz against
        // the ground) a foot sinks by millimetres under it.
        world.integration_parameters.static_contact_softness.natural_frequency = STATIC_CONTACT_HZ;
        world.integration_parameters.contact_softness.natural_frequency = CONTACT_HZ;
        let b = &file.body;
        let (hx, hy, hz) = (0.5e-3 * b.length_mm, 0.5e-3 * b.width_mm, 0.5e-3 * b.height_mm);
        let first_leg = leg_modules(0, file.legs.tube_stiffness_nm_per_rad)?;
        let pair = alternating_stack(2, file.legs.tube_stiffness_nm_per_rad)?;
        let curve = CentralCurve::new(&pair[0], &pair[1])?;
        let gap = curve.rest();
        let leg_length: f64 = first_leg.iter().map(|g| g.rest_pose().translation.norm() + 2.0 * g.plate_offset()).sum();
        let z = leg_length + hz + 0.002;
        let body_groups = InteractionGroups::new(PLATES, PLATES | WORLD, InteractionTestMode::And);
        let friction = file.contact.friction;
        let make_body = |world: &mut PhysicsWorld, x: f64, mass: f64| {
            let h = world.insert_body(RigidBodyBuilder::dynamic().translation(Vector::new(x, 0.0, z)).can_sleep(false));
            let c =
                ColliderBuilder::cuboid(hx, hy, hz).mass(mass).collision_groups(body_groups).friction(friction).build();
            world.insert_collider(c, Some(h));
            h
        };
        let front = make_body(&mut world, 0.0, b.front_mass_kg);
        let rear_x = -(2.0 * hx + gap);
        let rear = make_body(&mut world, rear_x, b.rear_mass_kg);
        // The guides: the rear body slides along the front body's x axis, the gap its
        // coordinate (measured along -x from the front body's back face).
        let guide = PrismaticJointBuilder::new(-Vector::X)
            .local_anchor1(Vector::new(-hx, 0.0, 0.0))
            .local_anchor2(Vector::new(hx, 0.0, 0.0))
            .limits([curve.shortest(), gap])
            .motor_model(MotorModel::ForceBased)
            .motor_position(gap, 0.0, 0.0)
            .contacts_enabled(false);
        let guide = world.insert_impulse_joint(front, rear, guide.build());

        let ground = ColliderBuilder::halfspace(Unit::new_unchecked(Vector::Z))
            .collision_groups(static_groups())
            .friction(friction)
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            .build();
        let fixed = world.insert_body(RigidBodyBuilder::fixed());
        world.insert_collider(ground, Some(fixed));
        let l = &file.legs;
        let mass = ModuleMass { plate_mass_kg: l.plate_mass_kg, link_mass_kg: l.link_mass_kg };
        let mut spec = ChainSpec {
            modules: first_leg,
            masses: vec![mass; MODULES_PER_LEG],
            routing: Routing::Central,
            tendon: TendonDrive { max_tension_n: file.legs.max_tension_n, ..TendonDrive::default() },
            joint_damping_n_s_per_m: 2.0,
            friction,
            link_radius_m: reconf_origami::collision::DEFAULT_LINK_RADIUS,
            link_contacts: true,
        };
        let mut legs = Vec::with_capacity(4);
        for (i, yaw) in leg_yaw_rad.iter().enumerate() {
            let (parent, side) = match i {
                0 => (front, 1.0),
                1 => (front, -1.0),
                2 => (rear, 1.0),
                _ => (rear, -1.0),
            };
            let mount = leg_mount(0.0, side * hy, -hz, *yaw);
            spec.modules = leg_modules(i, file.legs.tube_stiffness_nm_per_rad)?;
            let mut chain = Chain::new(&mut world, parent, mount, spec.clone())?;
            chain.set_stiffness(&[l.soft_stiffness_nm_per_rad; 3 * MODULES_PER_LEG])?;
            for m in 0..MODULES_PER_LEG {
                for j in 0..3 {
                    let b_ini = spec.modules[m].diagonal_rest_lengths()[j];
                    chain.lock_at(m, j, b_ini)?;
                }
            }
            legs.push(chain);
        }
        let feet = [0, 1, 2, 3].map(|i| *legs[i].plates().last().unwrap_or(&RigidBodyHandle::invalid()));
        let hooks = FootFriction {
            feet,
            front,
            forward: file.contact.foot_friction_forward,
            backward: file.contact.foot_friction_backward,
        };
        let mut robot = Robot {
            central: CentralState { gap_m: gap, locked_gap_m: Some(gap), ..CentralState::default() },
            central_work_j: 0.0,
            file,
            world,
            front,
            rear,
            guide,
            curve,
            legs,
            hooks,
            substeps: solver.substeps,
            steps: 0,
            walls: None,
        };
        robot.refresh(0.0);
        Ok(robot)
    }

    /// The robot file it was built from.
    pub fn file(&self) -> &RobotFile {
        &self.file
    }

    /// The legs (FL, FR, RL, RR).
    pub fn legs(&self) -> &[Chain] {
        &self.legs
    }

    /// Whether the world has the inching walls.
    pub fn has_walls(&self) -> bool {
        self.walls.is_some()
    }

    /// The inching walls, once placed.
    pub fn walls(&self) -> Option<Walls> {
        self.walls
    }

    /// Places the inching walls the file's `contact.wall_gap_mm` apart, parallel to the
    /// front body's heading and centred on the robot's centre of mass, as the thesis's
    /// experimenter sets the prepared robot down between them (its legs collapsed, so that
    /// released they press the walls). Refused, with the robot's span, if a plate would be
    /// inside a wall, and if the walls are already there.
    pub fn place_walls(&mut self) -> Result<Walls> {
        if self.walls.is_some() {
            return Err(invalid("the walls are already placed"));
        }
        let (_, heading) = self.heading();
        let com = self.centre_of_mass();
        let walls =
            Walls { centre_m: [com.x, com.y], heading_rad: heading, gap_m: 1e-3 * self.file.contact.wall_gap_mm };
        // How far the robot reaches to either side: each collider's extent across the
        // corridor (an axis-aligned box in the walls' frame is exact along that axis).
        let frame = Pose::from_parts(Vector::new(com.x, com.y, 0.0), DQuat::from_rotation_z(heading)).inverse();
        let reach = self
            .world
            .colliders
            .iter()
            .filter(|(_, c)| c.parent().and_then(|h| self.world.bodies.get(h)).is_some_and(|b| b.is_dynamic()))
            .map(|(_, c)| {
                let aabb = c.shape().compute_aabb(&(frame * *c.position()));
                aabb.maxs.y.max(-aabb.mins.y)
            })
            .fold(0.0, f64::max);
        if reach >= 0.5 * walls.gap_m {
            return Err(invalid(format!(
                "the robot spans {:.0} mm across, the walls are {:.0} mm apart: collapse its legs before placing them",
                2e3 * reach,
                1e3 * walls.gap_m
            )));
        }
        let fixed = self.world.insert_body(RigidBodyBuilder::fixed());
        let n = walls.left();
        for side in [1.0, -1.0] {
            let half = 0.5 * walls.gap_m * side;
            let c = ColliderBuilder::halfspace(Unit::new_unchecked(Vector::new(-side * n[0], -side * n[1], 0.0)))
                .translation(Vector::new(walls.centre_m[0] + half * n[0], walls.centre_m[1] + half * n[1], 0.0))
                .collision_groups(static_groups())
                .friction(self.file.contact.friction)
                .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
                .build();
            self.world.insert_collider(c, Some(fixed));
        }
        self.walls = Some(walls);
        Ok(walls)
    }

    /// The rapier world (for drawing and recording).
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// Front and rear body handles.
    pub fn bodies(&self) -> (RigidBodyHandle, RigidBodyHandle) {
        (self.front, self.rear)
    }

    /// Physics steps so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * PHYSICS_DT_S
    }

    /// The central body's state.
    pub fn central(&self) -> CentralState {
        self.central
    }

    /// The shortest gap the central body reaches, and its rest gap, m.
    pub fn central_range_m(&self) -> (f64, f64) {
        (self.curve.shortest(), self.curve.rest())
    }

    /// Makes SVJ `joint` of module `module` of leg `leg` soft or rigid at its present length.
    pub fn set_leg_svj(&mut self, leg: usize, module: usize, joint: usize, soft: bool) -> Result<()> {
        let chain = self.legs.get_mut(leg).ok_or_else(|| invalid(format!("no leg {leg}")))?;
        chain.set_rigid(module, joint, !soft)?;
        Ok(())
    }

    /// Makes the central body's SVJs soft or rigid at the present gap.
    pub fn set_central_soft(&mut self, soft: bool) {
        self.central.locked_gap_m = (!soft).then_some(self.central.gap_m);
    }

    /// Tendon displacement commands (m): the four legs' central tendons and the fifth
    /// (central body) tendon.
    pub fn set_commands(&mut self, legs_m: [f64; 4], central_m: f64) -> Result<()> {
        for (chain, d) in self.legs.iter_mut().zip(legs_m) {
            let limit = chain.command_limit()[0];
            chain.set_command([d.clamp(0.0, limit), 0.0, 0.0])?;
        }
        let (lo, hi) = self.central_range_m();
        if !central_m.is_finite() || central_m < 0.0 {
            return Err(invalid(format!("central tendon displacement {central_m} m must be >= 0")));
        }
        self.central.command_m = central_m.min(hi - lo);
        Ok(())
    }

    /// Mechanical work of all five winches since the start, J.
    pub fn motor_work_j(&self) -> f64 {
        self.legs.iter().map(Chain::winch_work_j).sum::<f64>() + self.central_work_j
    }

    /// Pose of the front body: position (m) and heading (rad about z).
    pub fn heading(&self) -> (Vector3<f64>, f64) {
        let Some(b) = self.world.bodies.get(self.front) else { return (Vector3::zeros(), 0.0) };
        let p = npose(b.position());
        let x = p.rotation.column(0);
        (p.translation, x[1].atan2(x[0]))
    }

    /// Centre of mass of the whole robot, m.
    pub fn centre_of_mass(&self) -> Vector3<f64> {
        let mut m = 0.0;
        let mut c = Vector3::zeros();
        for (_, b) in self.world.bodies.iter() {
            if b.is_dynamic() {
                let com = b.center_of_mass();
                m += b.mass();
                c += b.mass() * Vector3::new(com.x, com.y, com.z);
            }
        }
        if m > 0.0 { c / m } else { c }
    }

    /// The feet (each leg's last plate, its outer surface), m.
    pub fn feet_m(&self) -> [[f64; 3]; 4] {
        core::array::from_fn(|i| {
            let end = self.legs[i].state().end_effector_m;
            [end.x, end.y, end.z]
        })
    }

    /// Sets the three SVJ stiffnesses of module `module` of leg `leg` (N·m/rad); they act
    /// while the joints are soft.
    pub fn set_module_stiffness(&mut self, leg: usize, module: usize, stiffness_nm_per_rad: f64) -> Result<()> {
        let soft = self.file.legs.soft_stiffness_nm_per_rad;
        let chain = self.legs.get_mut(leg).ok_or_else(|| invalid(format!("no leg {leg}")))?;
        let n = chain.spec().modules.len();
        if module >= n {
            return Err(invalid(format!("no module {module} on a leg of {n}")));
        }
        let mut k = vec![soft; 3 * n];
        k[3 * module..3 * module + 3].fill(stiffness_nm_per_rad);
        chain.set_stiffness(&k)?;
        Ok(())
    }

    /// Roll and pitch of the front and rear bodies, rad (x-y-z Euler angles).
    pub fn body_tilt_rad(&self) -> [[f64; 2]; 2] {
        [self.front, self.rear].map(|h| {
            self.world.bodies.get(h).map_or([0.0; 2], |b| {
                let e = npose(b.position()).euler_xyz();
                [e[0], e[1]]
            })
        })
    }

    /// The smaller of the two bodies' up axes' vertical components: 1 upright, 0 on its side.
    pub fn uprightness(&self) -> f64 {
        [self.front, self.rear]
            .iter()
            .filter_map(|h| self.world.bodies.get(*h))
            .map(|b| npose(b.position()).rotation.column(2)[2])
            .fold(1.0, f64::min)
    }

    /// Lowest point of any plate body's origin (a foot or plate through the ground shows
    /// here), m.
    pub fn lowest_plate_z_m(&self) -> f64 {
        self.legs
            .iter()
            .flat_map(|c| c.plates().iter())
            .filter_map(|h| self.world.bodies.get(*h))
            .map(|b| b.position().translation.z)
            .fold(f64::INFINITY, f64::min)
    }

    /// True while every body moves slower than `speed_m_s`.
    pub fn is_still(&self, speed_m_s: f64) -> bool {
        self.world.bodies.iter().all(|(_, b)| !b.is_dynamic() || b.linvel().length() < speed_m_s)
    }

    fn refresh(&mut self, dt: f64) {
        let (front, rear) = (self.world.bodies.get(self.front), self.world.bodies.get(self.rear));
        if let (Some(f), Some(r)) = (front, rear) {
            let hx = 0.5e-3 * self.file.body.length_mm;
            let back_face = f.position().transform_point(Vector::new(-hx, 0.0, 0.0));
            let front_face = r.position().transform_point(Vector::new(hx, 0.0, 0.0));
            let axis = f.position().rotation * -Vector::X;
            let gap = (front_face - back_face).dot(axis);
            if dt > 0.0 {
                self.central.gap_speed_m_s = (gap - self.central.gap_m) / dt;
            }
            self.central.gap_m = gap;
        }
        let t = self.time_s();
        for chain in &mut self.legs {
            chain.refresh(&self.world, dt, t);
        }
    }

    /// One physics step of 0.01 s.
    pub fn step(&mut self) -> Result<()> {
        let dt = PHYSICS_DT_S;
        for chain in &mut self.legs {
            chain.prepare(&mut self.world, dt);
        }
        // The fifth tendon and the central body's elasticity, as the guide's motor
        // re-linearised every step (the same implicit treatment as the diagonals).
        let c = &mut self.central;
        let (lo, hi) = (self.curve.shortest(), self.curve.rest());
        let target_len = hi - c.command_m;
        let stretch = c.gap_m - target_len;
        let tension =
            if stretch > 0.0 { (CENTRAL_LINE_N_PER_M * stretch).min(self.file.legs.max_tension_n) } else { 0.0 };
        c.tension_n = tension;
        self.central_work_j += (tension * -c.gap_speed_m_s).max(0.0) * dt;
        let k_soft = self.file.central.soft_stiffness_nm_per_rad;
        let (push, curv) = self.curve.force(c.gap_m);
        let (target, stiff, damp) = if let Some(lock) = c.locked_gap_m {
            (lock, CENTRAL_LOCK_N_PER_M, 50.0)
        } else {
            let net = k_soft * push - tension;
            let stiff = (k_soft * curv + if stretch > -1e-3 { CENTRAL_LINE_N_PER_M } else { 0.0 }).max(10.0);
            ((c.gap_m + net / stiff).clamp(lo, hi), stiff, 5.0)
        };
        if let Some(j) = self.world.impulse_joints.get_mut(self.guide, false) {
            j.data.set_motor(JointAxis::LinX, target, 0.0, stiff, damp);
        }
        let load = self.legs.iter().map(|c| c.load(DRIFT_REFINE_M, LEG_SPEED_REFINE_M_S)).fold(0.0, f64::max);
        refine_substeps(&mut self.world, self.substeps, load);
        self.world.step_with_events(&self.hooks, &());
        self.steps += 1;
        self.refresh(dt);
        for (i, chain) in self.legs.iter().enumerate() {
            chain.check(self.steps).map_err(|e| RobotError::Unstable { leg: LEG_NAMES[i], source: e })?;
        }
        let (p, _) = self.heading();
        if !p.iter().all(|x| x.is_finite()) || p.norm() > 1e3 {
            return Err(invalid("the robot's body left the world (non-finite or > 1 km)"));
        }
        Ok(())
    }
}
