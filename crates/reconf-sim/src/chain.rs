//! One stack of modules inside a rapier world, on a parent body: the plates as bodies, the
//! links as joints, elasticity and the tendons as implicit joint motors re-linearised every
//! physics step. [`crate::Sim`] is one chain on a fixed base; a robot mounts several chains
//! on its moving bodies (the legs of the quadruped).

use ::nalgebra::{Matrix3, Vector3};
use rapier3d_f64::glamx::{DMat3, DQuat};
use rapier3d_f64::prelude::*;
use reconf_origami::chain::compose_chain;
use reconf_origami::{ElasticModel, ModuleGeometry, ModuleShape, Pose as OPose};

use crate::config::{ModuleMass, Payload, Routing, TendonDrive};
use crate::error::{Result, SimError, in_range, invalid};
use crate::sim::{DRIFT_PATIENCE_STEPS, MAX_LINK_DRIFT_M, MAX_LINK_SPIKE_M, MAX_SPEED_M_S, MAX_STIFFNESS};
use crate::state::SimState;

/// Collision groups shared by every world the crate builds: plates (and bodies that behave
/// like plates) collide with plates and the world, links only with the world.
pub mod groups {
    use rapier3d_f64::prelude::Group;
    /// Plates, payloads, robot bodies.
    pub const PLATES: Group = Group::GROUP_1;
    /// Half-link capsules.
    pub const LINKS: Group = Group::GROUP_2;
    /// Ground, walls, obstacles.
    pub const WORLD: Group = Group::GROUP_3;
}
use groups::{LINKS, PLATES, WORLD};

/// Stiffness of the stop at a diagonal's fold limit, N/m.
const FOLD_STOP_N_PER_M: f64 = 1.0e7;
/// Stiffness holding a rigid (locked) SVJ at its locked length, N/m.
const LOCK_N_PER_M: f64 = 1.0e7;
/// A slack tendon this close to taut keeps its line stiffness in the implicit model, m.
const TAUT_MARGIN_M: f64 = 0.5e-3;
/// Stiffness and damping of the position motors that keep the verticals at their length:
/// nearly rigid (compliance 1/(dt^2 K + dt C) far below the plates' inverse mass), with
/// a position correction of about half the error per substep.
const VERTICAL_STIFFNESS: f64 = 1.0e7;
const VERTICAL_DAMPING: f64 = 1.0e4;

pub(crate) fn gv(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

pub(crate) fn nv(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

pub(crate) fn grot(m: &Matrix3<f64>) -> DQuat {
    let c = |j: usize| Vector::new(m[(0, j)], m[(1, j)], m[(2, j)]);
    DQuat::from_mat3(&DMat3::from_cols(c(0), c(1), c(2))).normalize()
}

/// A `reconf-origami` pose as a rapier pose.
pub fn gpose(p: &OPose) -> Pose {
    Pose::from_parts(gv(&p.translation), grot(&p.rotation))
}

/// A rapier pose as a `reconf-origami` pose.
pub fn npose(p: &Pose) -> OPose {
    let m = DMat3::from_quat(p.rotation);
    let a = m.to_cols_array();
    OPose { rotation: Matrix3::from_column_slice(&a), translation: nv(p.translation) }
}

/// What a chain is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSpec {
    /// The modules from the bottom.
    pub modules: Vec<ModuleGeometry>,
    /// Masses per module.
    pub masses: Vec<ModuleMass>,
    /// Tendon routing.
    pub routing: Routing,
    /// Tendon drive.
    pub tendon: TendonDrive,
    /// Viscous damping of each SVJ along its diagonal, N·s/m.
    pub joint_damping_n_s_per_m: f64,
    /// Friction of the plates' and links' colliders.
    pub friction: f64,
    /// Radius of the link capsules, m.
    pub link_radius_m: f64,
    /// Give the links colliders (needed only when something can touch them).
    pub link_contacts: bool,
}

/// Per-module constant data: anchors in the plates' body frames and rest lengths.
#[derive(Debug, Clone)]
struct ModuleFrame {
    /// Bottom joint centres in the frame of the body below (its top surface; for module 1
    /// the chain's base frame), m.
    bottom: [Vector3<f64>; 3],
    /// Top joint centres in this module's body frame (top surface of its top plate), m.
    top: [Vector3<f64>; 3],
    vertical: [f64; 3],
    b_ini: [f64; 3],
    /// Each diagonal's fold limit (its facet closes), m.
    fold: [f64; 3],
    /// Centres of the two joint planes, in the body frames below and above.
    centre_bottom: Vector3<f64>,
    centre_top: Vector3<f64>,
}

impl ModuleFrame {
    fn new(g: &ModuleGeometry) -> Self {
        let off = Vector3::new(0.0, 0.0, g.plate_offset());
        ModuleFrame {
            bottom: g.bottom_joints().map(|p| p + off),
            top: g.top_joints().map(|q| q - off),
            vertical: *g.vertical_lengths(),
            b_ini: *g.diagonal_rest_lengths(),
            // `fold_limit` is a fraction of the rest length.
            fold: g.diagonal_rest_lengths().map(|b| g.fold_limit() * b),
            centre_bottom: off,
            centre_top: -off,
        }
    }
}

/// Link colliders of one module: for each of its six links a lower half on the body below
/// and an upper half on the body above.
#[derive(Debug, Clone, Copy)]
struct LinkColliders {
    halves: [[ColliderHandle; 2]; 6],
}

/// One stack in a world. Its state is in world coordinates (for [`crate::Sim`] the world is
/// the base frame).
#[derive(Debug, Clone)]
pub struct Chain {
    spec: ChainSpec,
    parent: RigidBodyHandle,
    /// The chain's base frame (module 1's bottom surface) in the parent body's frame.
    mount: Pose,
    plates: Vec<RigidBodyHandle>,
    frames: Vec<ModuleFrame>,
    diagonals: Vec<[ImpulseJointHandle; 3]>,
    links: Vec<LinkColliders>,
    elastic: Vec<ElasticModel>,
    /// The body frames at rest, in the chain's base frame.
    rest_poses: Vec<OPose>,
    rest_shapes: Vec<ModuleShape>,
    stiffness: Vec<[f64; 3]>,
    /// Locked length of each diagonal whose SVJ is rigid.
    locked: Vec<[Option<f64>; 3]>,
    /// Commanded tendon displacements (pull), m.
    command: [f64; 3],
    /// Winch retraction built up by each servo's integral action, m.
    retraction: [f64; 3],
    /// Mechanical work the winches have done on the tendons, J.
    winch_work_j: f64,
    state: SimState,
    /// Mass properties of the top body without a payload.
    top_props: MassProperties,
    payload_collider: Option<ColliderHandle>,
    /// Physics steps in a row with a rigid link past [`MAX_LINK_DRIFT_M`].
    drifting: u32,
}

impl Chain {
    /// Builds the chain at rest on `parent`, its base frame at `mount` in the parent's frame,
    /// with every SVJ stiffness 1 N·m/rad. Module 1's bottom plate becomes a collider of the
    /// parent.
    pub fn new(world: &mut PhysicsWorld, parent: RigidBodyHandle, mount: Pose, spec: ChainSpec) -> Result<Self> {
        let n = spec.modules.len();
        if n == 0 {
            return Err(invalid("the stack needs at least one module"));
        }
        if spec.masses.len() != n {
            return Err(invalid(format!("{} mass entries for {n} modules", spec.masses.len())));
        }
        let frames: Vec<ModuleFrame> = spec.modules.iter().map(ModuleFrame::new).collect();
        let rest_shapes: Vec<ModuleShape> = spec.modules.iter().map(|g| g.rest_shape()).collect();
        let rest_poses: Vec<OPose> = compose_chain(&spec.modules, &rest_shapes).iter().map(|r| r.top_in_base).collect();
        let mut state = SimState::new(n);
        state.shapes = rest_shapes.clone();
        state.tendon_rest_m = [0, 1, 2].map(|i| frames.iter().map(|f| f.b_ini[i]).sum());
        state.central_rest_m = spec.modules.iter().map(|g| g.rest_pose().translation.norm()).sum();
        let mut chain = Chain {
            parent,
            mount,
            plates: Vec::with_capacity(n),
            diagonals: Vec::with_capacity(n),
            links: Vec::with_capacity(n),
            elastic: spec.modules.iter().map(ElasticModel::new).collect(),
            stiffness: vec![[1.0; 3]; n],
            locked: vec![[None; 3]; n],
            command: [0.0; 3],
            retraction: [0.0; 3],
            winch_work_j: 0.0,
            state,
            top_props: MassProperties::default(),
            payload_collider: None,
            drifting: 0,
            frames,
            rest_poses,
            rest_shapes,
            spec,
        };
        chain.build(world)?;
        chain.refresh(world, 0.0, 0.0);
        Ok(chain)
    }

    /// What the chain was built from.
    pub fn spec(&self) -> &ChainSpec {
        &self.spec
    }

    /// The plate bodies from the bottom (each a module's top plate).
    pub fn plates(&self) -> &[RigidBodyHandle] {
        &self.plates
    }

    /// The parent body and the chain's base frame in it.
    pub fn mount(&self) -> (RigidBodyHandle, Pose) {
        (self.parent, self.mount)
    }

    fn base_pose(&self, world: &PhysicsWorld) -> Pose {
        world.bodies.get(self.parent).map_or(Pose::IDENTITY, |b| *b.position()) * self.mount
    }

    fn build(&mut self, world: &mut PhysicsWorld) -> Result<()> {
        let spec = &self.spec;
        let n = spec.modules.len();
        let plate_groups = InteractionGroups::new(PLATES, PLATES | WORLD, InteractionTestMode::And);
        let link_groups = InteractionGroups::new(LINKS, WORLD, InteractionTestMode::And);
        let friction = spec.friction;
        let prism = |g: &ModuleGeometry, top: bool| -> Result<ColliderBuilder> {
            let t = g.plate_offset().max(1e-4);
            let mut pts = Vec::with_capacity(6);
            let verts = if top { g.top_plate_vertices() } else { g.bottom_plate_vertices() };
            for v in verts {
                let v = if top {
                    v - Vector3::new(0.0, 0.0, g.plate_offset())
                } else {
                    v + Vector3::new(0.0, 0.0, g.plate_offset())
                };
                pts.push(gv(&v));
                pts.push(gv(&(v + Vector3::new(0.0, 0.0, if top { t } else { -t }))));
            }
            ColliderBuilder::convex_hull(&pts)
                .map(|c| c.collision_groups(plate_groups).friction(friction).density(0.0))
                .ok_or_else(|| invalid("degenerate plate outline"))
        };
        world.insert_collider(prism(&spec.modules[0], false)?.position(self.mount).build(), Some(self.parent));
        let base = self.base_pose(world);

        let mut below = self.parent;
        for k in 0..n {
            let g = &spec.modules[k];
            let mass = &spec.masses[k];
            let r = g.plate_circumradius();
            let t = g.plate_offset();
            // This body: module k's top plate (below the frame) and, unless it is the top,
            // module k+1's bottom plate (above it), each with half of its links.
            let mut props = plate_props(mass.plate_mass_kg + 3.0 * mass.link_mass_kg, r, -0.5 * t);
            if k + 1 < n {
                let m2 = &spec.masses[k + 1];
                props += plate_props(
                    m2.plate_mass_kg + 3.0 * m2.link_mass_kg,
                    spec.modules[k + 1].plate_circumradius(),
                    0.5 * t,
                );
            } else {
                self.top_props = props;
            }
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(base * gpose(&self.rest_poses[k]))
                    .additional_mass_properties(props)
                    .can_sleep(false),
            );
            world.insert_collider(prism(g, true)?.build(), Some(body));
            if k + 1 < n {
                world.insert_collider(prism(&spec.modules[k + 1], false)?.build(), Some(body));
            }
            let f = &self.frames[k];
            // Module 1's bottom anchors are in the chain's base frame, which sits at `mount`
            // in the parent's frame.
            let lower = |p: &Vector3<f64>| if k == 0 { nv(self.mount.transform_point(gv(p))) } else { *p };
            for v in 0..3 {
                let joint = distance_joint(
                    &lower(&f.bottom[v]),
                    &f.top[v],
                    f.vertical[v],
                    VERTICAL_STIFFNESS,
                    VERTICAL_DAMPING,
                );
                world.insert_impulse_joint(below, body, joint.build());
            }
            let diagonal = [0, 1, 2].map(|i| {
                let (pb, qt) = g.diagonal_ends(i);
                let joint = distance_joint(&lower(&f.bottom[pb]), &f.top[qt], f.b_ini[i], 0.0, 0.0)
                    .limits(JointAxis::LinX, [f.fold[i], f.b_ini[i]]);
                world.insert_impulse_joint(below, body, joint.build())
            });
            self.diagonals.push(diagonal);
            if spec.link_contacts {
                let radius = spec.link_radius_m;
                let mut halves = [[ColliderHandle::invalid(); 2]; 6];
                for (l, half) in halves.iter_mut().enumerate() {
                    let len = if l < 3 { f.vertical[l] } else { f.b_ini[l - 3] };
                    let seg = ColliderBuilder::capsule_z(0.25 * len, radius)
                        .collision_groups(link_groups)
                        .friction(friction)
                        .density(0.0);
                    half[0] = world.insert_collider(seg.clone().build(), Some(below));
                    half[1] = world.insert_collider(seg.build(), Some(body));
                }
                self.links.push(LinkColliders { halves });
            }
            self.plates.push(body);
            below = body;
        }
        Ok(())
    }

    /// Puts `payload` (or none) on the top plate: its mass and inertia join the top body's,
    /// its cylinder collides like a plate.
    pub fn mount_payload(&mut self, world: &mut PhysicsWorld, payload: Option<&Payload>) {
        let Some(&top) = self.plates.last() else { return };
        if let Some(old) = self.payload_collider.take() {
            world.remove_collider(old);
        }
        let mut props = self.top_props;
        if let Some(pl) = payload {
            let (m, r, h) = (pl.mass_kg, pl.radius_m, pl.height_m);
            let ix = m * (3.0 * r * r + h * h) / 12.0;
            props += MassProperties::new(Vector::new(0.0, 0.0, 0.5 * h), m, Vector::new(ix, ix, 0.5 * m * r * r));
            let c = ColliderBuilder::cylinder(0.5 * h, r)
                .position(Pose::from_parts(
                    Vector::new(0.0, 0.0, 0.5 * h),
                    DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
                ))
                .collision_groups(InteractionGroups::new(PLATES, PLATES | WORLD, InteractionTestMode::And))
                .friction(self.spec.friction)
                .density(0.0);
            self.payload_collider = Some(world.insert_collider(c.build(), Some(top)));
        }
        if let Some(b) = world.bodies.get_mut(top) {
            b.set_additional_mass_properties(props, true);
        }
    }

    /// Puts the stack back at rest on its parent's present pose (straight, tendons slack,
    /// commands zero) with SVJ stiffnesses `stiffness` (3N entries, module by module,
    /// N·m/rad) and every SVJ soft.
    pub fn reset(&mut self, world: &mut PhysicsWorld, stiffness: &[f64]) -> Result<()> {
        self.set_stiffness(stiffness)?;
        let base = self.base_pose(world);
        for (k, &h) in self.plates.iter().enumerate() {
            if let Some(b) = world.bodies.get_mut(h) {
                b.set_position(base * gpose(&self.rest_poses[k]), true);
                b.set_linvel(Vector::ZERO, true);
                b.set_angvel(Vector::ZERO, true);
                b.reset_forces(true);
            }
        }
        self.locked.iter_mut().for_each(|l| *l = [None; 3]);
        self.command = [0.0; 3];
        self.retraction = [0.0; 3];
        self.winch_work_j = 0.0;
        self.drifting = 0;
        for (s, r) in self.state.shapes.iter_mut().zip(&self.rest_shapes) {
            *s = *r;
        }
        self.refresh(world, 0.0, 0.0);
        self.state.tensions_n = [0.0; 3];
        Ok(())
    }

    /// Sets the SVJ stiffnesses without moving anything (3N entries, N·m/rad).
    pub fn set_stiffness(&mut self, stiffness: &[f64]) -> Result<()> {
        let n = self.spec.modules.len();
        if stiffness.len() != 3 * n {
            return Err(invalid(format!(
                "{} stiffness entries for {n} modules: give 3 per module (N·m/rad)",
                stiffness.len()
            )));
        }
        for (j, s) in stiffness.iter().enumerate() {
            in_range(&format!("stiffness[{j}] (N·m/rad)"), *s, 1e-6, MAX_STIFFNESS)?;
        }
        for (k, row) in self.stiffness.iter_mut().enumerate() {
            row.copy_from_slice(&stiffness[3 * k..3 * k + 3]);
        }
        Ok(())
    }

    /// Makes SVJ `i` of module `module` rigid at its present length (the heated joint has
    /// cooled: chapter 2's binary SVJs, a "rigid-bent" clip) or soft again.
    pub fn set_rigid(&mut self, module: usize, i: usize, rigid: bool) -> Result<()> {
        if module >= self.locked.len() || i >= 3 {
            return Err(invalid(format!("no SVJ {i} in module {module}")));
        }
        self.locked[module][i] = rigid.then_some(self.state.modules[module].diagonals_m[i]);
        Ok(())
    }

    /// Makes SVJ `i` of module `module` rigid at the length `length_m` (a "rigid-straight"
    /// clip at the rest length).
    pub fn lock_at(&mut self, module: usize, i: usize, length_m: f64) -> Result<()> {
        if module >= self.locked.len() || i >= 3 {
            return Err(invalid(format!("no SVJ {i} in module {module}")));
        }
        let f = &self.frames[module];
        in_range("locked diagonal length (m)", length_m, f.fold[i], f.b_ini[i])?;
        self.locked[module][i] = Some(length_m);
        Ok(())
    }

    /// Commanded tendon displacements (pull, m; 0 = rest length). With the central routing
    /// only the first entry is used. Negative or non-finite values are refused.
    pub fn set_command(&mut self, displacement_m: [f64; 3]) -> Result<()> {
        let reach = self.command_limit();
        for (i, d) in displacement_m.iter().enumerate() {
            in_range(&format!("tendon {} displacement (m)", i + 1), *d, 0.0, reach[i])?;
        }
        self.command = displacement_m;
        Ok(())
    }

    /// The largest displacement each tendon can be commanded, m: every diagonal of its side
    /// folded to its fold limit (three tendons) or every module flat (central).
    pub fn command_limit(&self) -> [f64; 3] {
        match self.spec.routing {
            Routing::ThreeTendons => [0, 1, 2].map(|i| self.frames.iter().map(|f| f.b_ini[i] - f.fold[i]).sum()),
            Routing::Central => [self.state.central_rest_m, 0.0, 0.0],
        }
    }

    /// How much longer tendon `i` is than commanded, m (positive: the line is stretched or
    /// the winch still has to wind in). The central tendon is entry 0.
    pub(crate) fn tendon_error(&self, i: usize) -> f64 {
        let s = &self.state;
        match self.spec.routing {
            Routing::Central => s.central_length_m - (s.central_rest_m - self.command[0]),
            Routing::ThreeTendons => s.tendon_lengths_m[i] - (s.tendon_rest_m[i] - self.command[i]),
        }
    }

    /// The winch retraction of tendon `i` built up by the servo, m.
    pub(crate) fn retraction(&self, i: usize) -> f64 {
        self.retraction[i]
    }

    /// How far each tendon is shortened from its rest length, m (the achieved
    /// displacements; the central tendon's in entry 0).
    pub fn displacement_m(&self) -> [f64; 3] {
        let s = &self.state;
        match self.spec.routing {
            Routing::Central => [s.central_rest_m - s.central_length_m, 0.0, 0.0],
            Routing::ThreeTendons => s.tendon_displacement_m(),
        }
    }

    /// The commanded displacements, m.
    pub fn command(&self) -> [f64; 3] {
        self.command
    }

    /// Mechanical work the winches have done on the tendons since the last reset (tension
    /// times the speed at which the line is wound in, counted while winding in), J.
    pub fn winch_work_j(&self) -> f64 {
        self.winch_work_j
    }

    /// The state after the last step (world frame).
    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// Before a physics step of `dt`: tendon tensions and the servo from the present state,
    /// each diagonal's motor re-linearised, link colliders placed along their links.
    pub fn prepare(&mut self, world: &mut PhysicsWorld, dt: f64) {
        let n = self.spec.modules.len();
        let drive = self.spec.tendon;
        let central = self.spec.routing == Routing::Central;
        // Tendon tensions from the present lengths.
        let mut taut = [false; 3];
        let mut tension = [0.0; 3];
        let tendons = if central { 1 } else { 3 };
        for i in 0..tendons {
            let error = self.tendon_error(i);
            let cap = drive.max_tension_n / drive.line_stiffness_n_per_m;
            let stretch = error + self.retraction[i];
            if stretch > 0.0 {
                tension[i] = (drive.line_stiffness_n_per_m * stretch).min(drive.max_tension_n);
            }
            // The line's stiffness stays in the implicit model while the tendon is taut or
            // could become taut within this step: switching it on only once taut makes a
            // stiff line on light plates chatter between slack and taut.
            let speed = if central { 0.0 } else { self.state.tendon_speed_m_s[i].abs() };
            taut[i] = stretch + TAUT_MARGIN_M + 2.0 * speed * dt > 0.0;
            let grow = drive.integral_gain_per_s * error * dt;
            // The servo winds in while the tendon is long and pays out while it is short,
            // never past a slack line or the motor's capacity.
            self.retraction[i] = (self.retraction[i] + grow).clamp(0.0, cap);
            if self.command[i] <= 0.0 {
                // Commanded to rest length: the winch pays the line out, at most at
                // `RELEASE_SPEED_M_S`. (At the straight stop the length error is zero
                // whatever the tension, so the integral alone would hold a released
                // tendon's last tension forever.)
                self.retraction[i] = (self.retraction[i] - RELEASE_SPEED_M_S * dt).max(0.0);
            }
        }
        self.state.tensions_n = tension;
        // Positive work of the winch: tension times the rate at which the line shortens.
        for (i, t) in tension.iter().enumerate().take(tendons) {
            let shortening = if central { -self.state.central_speed_m_s } else { -self.state.tendon_speed_m_s[i] };
            self.winch_work_j += (t * shortening).max(0.0) * dt;
        }
        // Re-linearise every diagonal's motor: exactly the elastic-minus-tendon force at the
        // present length, with a stiffness that bounds the true one (the tendon's rank-one
        // coupling of N diagonals is bounded by N times its stiffness on each).
        // A tendon's length is a sum over diagonals of `L(b)`: `b` itself for the zigzag
        // tendons, the module's centre distance for the central one (`g = dL/db` from the
        // kinematics). Its force on diagonal `i` is `T g_i`; its stiffness `k g g^T` over all
        // diagonals is bounded by `k |g_i| sum |g|` on each (diagonal dominance).
        let gsum: f64 = if central {
            self.state.modules.iter().map(|m| m.centre_gradient.iter().map(|g| g.abs()).sum::<f64>()).sum()
        } else {
            n as f64
        };
        for k in 0..n {
            let f = &self.frames[k];
            let m = &self.state.modules[k];
            for i in 0..3 {
                let b = m.diagonals_m[i];
                let (side, g) = if central { (0, m.centre_gradient[i]) } else { (i, 1.0) };
                let tendon_here = taut[side] && g != 0.0;
                let kline = drive.line_stiffness_n_per_m * g.abs() * gsum;
                let dline = drive.line_damping_n_s_per_m * g.abs() * gsum;
                let net = -m.elastic_gradient_n[i] - tension[side] * g;
                let (target, stiff, damp, max_force) = if let Some(lock) = self.locked[k][i] {
                    (lock, LOCK_N_PER_M, self.spec.joint_damping_n_s_per_m, f64::MAX)
                } else if net > 0.0 && f.b_ini[i] - b <= net / LOCK_N_PER_M {
                    // A straight diagonal is a rigid link until the load on it exceeds the
                    // SVJ's push (Eq. 2.10's finite slope at rest, less the tendon): a stiff
                    // lock at the rest length that yields at that force. (A motor pushing
                    // against the rope limit instead makes the two rows fight.) It holds while
                    // its own force there, LOCK x gap, is below that push, so that the force
                    // is continuous where the bent diagonal's motor takes over.
                    (f.b_ini[i], LOCK_N_PER_M, self.spec.joint_damping_n_s_per_m, net)
                } else {
                    let mut force = net;
                    let mut stiff = m.elastic_curvature_n_per_m[i] + if tendon_here { kline } else { 0.0 };
                    if b < f.fold[i] {
                        force += FOLD_STOP_N_PER_M * (f.fold[i] - b);
                        stiff += FOLD_STOP_N_PER_M;
                    }
                    // The target stays within the rope limit (a motor aiming past it fights
                    // the limit row): a push that would aim past it stiffens the motor instead,
                    // so its force at this length stays exact. Near straight that stiffness
                    // meets the lock's, so the force is continuous where the lock lets go.
                    let gap = f.b_ini[i] - b;
                    if force > 0.0 && gap > 0.0 {
                        stiff = stiff.max((force / gap).min(LOCK_N_PER_M));
                    }
                    let stiff = stiff.max(1.0);
                    let damp = self.spec.joint_damping_n_s_per_m + if tendon_here { dline } else { 0.0 };
                    ((b + force / stiff).min(f.b_ini[i]), stiff, damp, f64::MAX)
                };
                if let Some(j) = world.impulse_joints.get_mut(self.diagonals[k][i], false) {
                    j.data.set_motor(JointAxis::LinX, target, 0.0, stiff, damp);
                    j.data.set_motor_max_force(JointAxis::LinX, max_force);
                }
            }
        }
        self.place_link_colliders(world);
    }

    /// How hard the last step was on the solver: link drift and plate speed in units of the
    /// thresholds above which the next step takes more substeps.
    pub fn load(&self, drift_refine_m: f64, speed_refine_m_s: f64) -> f64 {
        (self.state.link_drift_m / drift_refine_m).max(self.state.max_speed_m_s / speed_refine_m_s)
    }

    /// Puts each half-link capsule along its link (the chord of a bent diagonal).
    fn place_link_colliders(&mut self, world: &mut PhysicsWorld) {
        if self.links.is_empty() {
            return;
        }
        for k in 0..self.links.len() {
            let (below, frame_below) = if k == 0 {
                (self.parent, self.base_pose(world))
            } else {
                let h = self.plates[k - 1];
                (h, world.bodies.get(h).map_or(Pose::IDENTITY, |b| *b.position()))
            };
            let Some(pb) = world.bodies.get(below) else { continue };
            let body_below = *pb.position();
            let Some(pt) = world.bodies.get(self.plates[k]) else { continue };
            let xt = *pt.position();
            let f = &self.frames[k];
            let g = &self.spec.modules[k];
            for l in 0..6 {
                let (a, b, len) = if l < 3 {
                    (f.bottom[l], f.top[l], f.vertical[l])
                } else {
                    let (p, q) = g.diagonal_ends(l - 3);
                    (f.bottom[p], f.top[q], f.b_ini[l - 3])
                };
                let wa = frame_below.transform_point(gv(&a));
                let wb = xt.transform_point(gv(&b));
                let axis = (wb - wa).normalize_or(Vector::Z);
                let rot = DQuat::from_rotation_arc(Vector::Z, axis);
                // Each half is half a rest length long, from its end toward the other.
                let centre_low = wa + axis * (0.25 * len);
                let centre_high = wb - axis * (0.25 * len);
                let lower = body_below.inverse() * Pose::from_parts(centre_low, rot);
                let upper = xt.inverse() * Pose::from_parts(centre_high, rot);
                let [h0, h1] = self.links[k].halves[l];
                if let Some(c) = world.colliders.get_mut(h0) {
                    c.set_position_wrt_parent(lower);
                }
                if let Some(c) = world.colliders.get_mut(h1) {
                    c.set_position_wrt_parent(upper);
                }
            }
        }
    }

    /// After a physics step: reads the bodies into the state (`dt` = 0 at a reset), `time_s`
    /// the clock after it.
    pub fn refresh(&mut self, world: &PhysicsWorld, dt: f64, time_s: f64) {
        let n = self.spec.modules.len();
        let below0 = self.base_pose(world);
        let s = &mut self.state;
        s.time_s = time_s;
        s.command_m = self.command;
        let prev_lengths = s.tendon_lengths_m;
        let prev_central = s.central_length_m;
        let mut max_speed: f64 = 0.0;
        let mut motion: f64 = 0.0;
        let mut drift: f64 = 0.0;
        let mut lengths = [0.0; 3];
        let mut energy = 0.0;
        let mut central_length = 0.0;
        let mut kinetic = 0.0;
        s.kinematics_lost = None;
        let mut below = below0;
        let parent = world.bodies.get(self.parent);
        for k in 0..n {
            let Some(body) = world.bodies.get(self.plates[k]) else { continue };
            let x = *body.position();
            let v = body.linvel();
            // Relative to the body the chain hangs from: a leg carried along by a walking
            // robot is not a snapping stack (on a fixed base this is the plate's speed).
            let carried = parent.map_or(Vector::ZERO, |p| p.velocity_at_point(x.translation));
            max_speed = max_speed.max((v - carried).length());
            kinetic += body.kinetic_energy();
            let f = &self.frames[k];
            let g = &self.spec.modules[k];
            let m = &mut s.modules[k];
            let pose = npose(&x);
            if dt > 0.0 {
                motion = motion.max((pose.translation - m.pose.translation).norm() / dt);
            }
            m.pose = pose;
            for v in 0..3 {
                let len = (x.transform_point(gv(&f.top[v])) - below.transform_point(gv(&f.bottom[v]))).length();
                drift = drift.max((len - f.vertical[v]).abs());
            }
            for (i, length) in lengths.iter_mut().enumerate() {
                let (p, q) = g.diagonal_ends(i);
                let b = (x.transform_point(gv(&f.top[q])) - below.transform_point(gv(&f.bottom[p]))).length();
                m.diagonals_m[i] = b;
                m.svj_angles_rad[i] = g.svj_bend_angle(i, b);
                *length += b;
                if let Some(lock) = self.locked[k][i] {
                    drift = drift.max((b - lock).abs());
                }
            }
            m.centre_distance_m =
                (x.transform_point(gv(&f.centre_top)) - below.transform_point(gv(&f.centre_bottom))).length();
            central_length += m.centre_distance_m;
            // A module whose three SVJs are all rigid keeps its shape, energy and lever arms
            // (its locks ignore the elastic and tendon forces): nothing to re-evaluate.
            if self.locked[k].iter().all(Option::is_some) && dt > 0.0 {
                energy += m.energy_j;
                below = x;
                continue;
            }
            // A diagonal a hair past its rope limit counts as straight, one pressed past its
            // fold stop as folded (the stop's force does the rest; below it some shapes
            // have no pose).
            let b = [0, 1, 2].map(|i| m.diagonals_m[i].clamp(f.fold[i], f.b_ini[i]));
            // The last shape is the branch guess; a fast fold can leave it behind, so the
            // kinematics then follows the branch from it in substeps, and last from rest.
            let (model, stiff) = (&self.elastic[k], &self.stiffness[k]);
            let load = model.load(g, stiff, &b, &s.shapes[k]).or_else(|| {
                [s.shapes[k], self.rest_shapes[k]]
                    .iter()
                    .find_map(|from| g.track_shape(&b, from).ok().and_then(|guess| model.load(g, stiff, &b, &guess)))
            });
            match load {
                Some(load) => {
                    if self.spec.routing == Routing::Central {
                        m.centre_gradient = centre_gradient(g, &load.shape);
                    }
                    s.shapes[k] = load.shape;
                    m.elastic_gradient_n = load.gradient_n;
                    m.elastic_curvature_n_per_m = load.curvature_n_per_m;
                    m.energy_j = load.energy_j;
                    energy += load.energy_j;
                }
                None => s.kinematics_lost = s.kinematics_lost.or(Some(k)),
            }
            below = x;
        }
        if let Some(top) = self.plates.last().and_then(|h| world.bodies.get(*h)) {
            s.end_effector_m = nv(top.position().translation);
            s.end_effector_velocity_m_s = nv(top.linvel());
        }
        s.max_speed_m_s = max_speed;
        s.max_motion_m_s = motion;
        s.link_drift_m = drift;
        s.tendon_lengths_m = lengths;
        s.central_length_m = central_length;
        s.tendon_speed_m_s = if dt > 0.0 { [0, 1, 2].map(|i| (lengths[i] - prev_lengths[i]) / dt) } else { [0.0; 3] };
        s.central_speed_m_s = if dt > 0.0 { (central_length - prev_central) / dt } else { 0.0 };
        s.energy_j = energy;
        s.kinetic_j = kinetic;
        self.drifting = if dt > 0.0 && drift > MAX_LINK_DRIFT_M { self.drifting + 1 } else { 0 };
    }

    /// Records how many collider pairs of the world are in contact.
    pub fn set_contacts(&mut self, contacts: usize) {
        self.state.contacts = contacts;
    }

    /// The failure checks after a step (`step` the physics step count, for the report).
    pub fn check(&self, step: u64) -> Result<()> {
        let s = &self.state;
        let fail = |reason: String| Err(SimError::Unstable { step, time_s: s.time_s, reason });
        if !s.is_finite() {
            return fail("a plate pose or velocity is not finite".into());
        }
        if s.max_speed_m_s > MAX_SPEED_M_S {
            return fail(format!("a plate moves at {:.1} m/s (limit {MAX_SPEED_M_S} m/s)", s.max_speed_m_s));
        }
        if s.link_drift_m > MAX_LINK_SPIKE_M || self.drifting > DRIFT_PATIENCE_STEPS {
            return fail(format!(
                "a rigid link is {:.3} mm off its length (limits: {:.1} mm for {DRIFT_PATIENCE_STEPS} steps, {:.1} mm at once)",
                s.link_drift_m * 1e3,
                MAX_LINK_DRIFT_M * 1e3,
                MAX_LINK_SPIKE_M * 1e3
            ));
        }
        if let Some(k) = s.kinematics_lost {
            let b = s.modules[k].diagonals_m.map(|b| (b * 1e5).round() / 100.0);
            return fail(format!("module {}'s plates (diagonals {b:?} mm) fit no shape of the kinematic model", k + 1));
        }
        Ok(())
    }
}

/// Speed at which a winch commanded to rest length pays out its extra retraction, m/s.
const RELEASE_SPEED_M_S: f64 = 0.05;

/// `d|d|/db_i`: how the distance between a module's joint-plane centres (the central
/// tendon's segment, Eq. 2.9) changes with each diagonal, by central differences on the
/// kinematics (zero where a neighbouring shape does not exist).
fn centre_gradient(g: &ModuleGeometry, shape: &ModuleShape) -> [f64; 3] {
    let h = 1e-7;
    let mut out = [0.0; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let (mut up, mut down) = (shape.diagonals, shape.diagonals);
        up[i] += h;
        down[i] -= h;
        if let (Ok(a), Ok(b)) = (g.try_shape(&up, shape), g.try_shape(&down, shape)) {
            *o = (a.pose.translation.norm() - b.pose.translation.norm()) / (2.0 * h);
        }
    }
    out
}

/// A joint on the distance between two anchors (each in its body's frame) with a force-based
/// position motor on that distance: the one kind of joint the model uses.
fn distance_joint(
    anchor1: &Vector3<f64>,
    anchor2: &Vector3<f64>,
    target: f64,
    stiffness: f64,
    damping: f64,
) -> GenericJointBuilder {
    GenericJointBuilder::new(JointAxesMask::empty())
        .coupled_axes(JointAxesMask::LIN_AXES)
        .local_anchor1(gv(anchor1))
        .local_anchor2(gv(anchor2))
        .motor_position(JointAxis::LinX, target, stiffness, damping)
        .motor_model(JointAxis::LinX, MotorModel::ForceBased)
}

/// Mass properties of a plate-like lumped part: a disc of radius `r` at height `z`.
fn plate_props(mass: f64, r: f64, z: f64) -> MassProperties {
    let i = 0.25 * mass * r * r;
    MassProperties::new(Vector::new(0.0, 0.0, z), mass, Vector::new(i, i, 2.0 * i))
}
