//! A stack of modules as a Foxglove 3D scene.
//!
//! Frames: `base` (the bottom surface of module 1's bottom plate, z up; the root) and
//! `module<k>` (the top surface of module k's top plate, k from 1), `end_effector` (the same
//! point as the top module's frame; kept apart so that panels can follow it by name). Plates,
//! the payload, obstacles, the ground and the goal are drawn once, the plates locked to their
//! frames; links and tendons are redrawn at every step in `base`. Lengths in metres, as the
//! viewer expects.

use nalgebra::{Point3 as NPoint, Vector3 as NVector};
use reconf_origami::collision::Obstacle;
use reconf_origami::pose::rotation_from_euler_xyz;
use reconf_origami::{ModuleGeometry, ModuleShape, Pose};
use reconf_sim::Payload;

use crate::foxglove::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, LinePrimitive, Point3, Pose as FPose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Time, TriangleListPrimitive, Vector3,
};

const PLATE: Color = Color::rgba(0.85, 0.72, 0.45, 1.0);
const VERTICAL: Color = Color::rgba(0.35, 0.35, 0.4, 1.0);
const DIAGONAL: Color = Color::rgba(0.2, 0.45, 0.85, 1.0);
const TENDON: [Color; 3] =
    [Color::rgba(0.9, 0.15, 0.15, 1.0), Color::rgba(0.1, 0.65, 0.2, 1.0), Color::rgba(0.75, 0.2, 0.8, 1.0)];
const OBSTACLE: Color = Color::rgba(0.55, 0.55, 0.6, 0.6);
const GROUND: Color = Color::rgba(0.8, 0.8, 0.8, 0.35);
const PAYLOAD: Color = Color::rgba(0.3, 0.3, 0.3, 1.0);
const GOAL: Color = Color::rgba(0.1, 0.8, 0.2, 0.7);

/// Half the side of the square drawn for an infinite plane, m.
const PLANE_HALF_SIDE_M: f64 = 0.3;
/// Thickness drawn for a plane, m.
const PLANE_THICKNESS_M: f64 = 0.001;

/// The root frame.
pub const BASE_FRAME: &str = "base";
/// The end-effector frame.
pub const END_EFFECTOR_FRAME: &str = "end_effector";

/// What is drawn once.
#[derive(Debug, Clone, Copy)]
pub struct StaticScene<'a> {
    /// Obstacles.
    pub obstacles: &'a [Obstacle],
    /// A ground plane at z = 0.
    pub ground: bool,
    /// The payload on the top plate.
    pub payload: Option<Payload>,
    /// A goal and its radius, m.
    pub goal_m: Option<([f64; 3], f64)>,
}

/// Draws a stack: frame transforms, the static entities and the moving links and tendons.
#[derive(Debug)]
pub struct StackScene {
    modules: Vec<ModuleGeometry>,
    /// The stack's root frame.
    base: String,
    /// Prefix of its frames and entity ids (several stacks in one scene).
    prefix: String,
    end_effector: String,
    frames: Vec<String>,
    central: bool,
    transforms: Vec<(usize, Pose)>,
    dynamic: SceneUpdate,
}

fn p3(v: &NVector<f64>) -> Point3 {
    Vector3 { x: v.x, y: v.y, z: v.z }
}

/// A drawn point, to 0.1 um: far below what a viewer shows, and a third of the digits (the
/// measured values keep full precision on their own topics and in `/tf`).
fn drawn(v: &NVector<f64>) -> Point3 {
    let r = |x: f64| (x * 1e7).round() * 1e-7;
    Vector3 { x: r(v.x), y: r(v.y), z: r(v.z) }
}

fn line(kind: u8, color: Color, thickness: f64) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: FPose::default(),
        thickness,
        scale_invariant: false,
        points: Vec::new(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// A triangular prism between two triangles (8 triangles).
fn prism(bottom: [NVector<f64>; 3], top: [NVector<f64>; 3]) -> Vec<Point3> {
    let mut pts = Vec::with_capacity(24);
    pts.extend([bottom[0], bottom[2], bottom[1]].iter().map(p3));
    pts.extend(top.iter().map(p3));
    for i in 0..3 {
        let j = (i + 1) % 3;
        pts.extend([bottom[i], bottom[j], top[j]].iter().map(p3));
        pts.extend([bottom[i], top[j], top[i]].iter().map(p3));
    }
    pts
}

impl StackScene {
    /// A scene for `modules` with three zigzag tendons or the central tendon.
    pub fn new(modules: &[ModuleGeometry], central: bool) -> Self {
        Self::with_frames(modules, central, BASE_FRAME, "")
    }

    /// A scene for one of several stacks: its root frame is `base`, and its frames and entity
    /// ids start with `prefix` (`FL_module1`, `FL_links`, ...).
    pub fn with_frames(modules: &[ModuleGeometry], central: bool, base: &str, prefix: &str) -> Self {
        let n = modules.len();
        let mut links = SceneEntity::new(Time::default(), base, &format!("{prefix}links"), false);
        let mut verticals = line(2, VERTICAL, 0.0015);
        verticals.points.reserve(6 * n);
        let mut diagonals = line(2, DIAGONAL, 0.0015);
        diagonals.points.reserve(6 * n);
        links.lines = vec![verticals, diagonals];
        let mut tendons = SceneEntity::new(Time::default(), base, &format!("{prefix}tendons"), false);
        let count = if central { 1 } else { 3 };
        tendons.lines = (0..count)
            .map(|i| {
                let mut l = line(0, TENDON[i], 0.0008);
                l.points.reserve(2 * n + 1);
                l
            })
            .collect();
        Self {
            modules: modules.to_vec(),
            base: base.to_string(),
            prefix: prefix.to_string(),
            end_effector: format!("{prefix}{END_EFFECTOR_FRAME}"),
            frames: (1..=n).map(|k| format!("{prefix}module{k}")).collect(),
            central,
            transforms: Vec::with_capacity(n + 1),
            dynamic: SceneUpdate { deletions: Vec::new(), entities: vec![links, tendons] },
        }
    }

    /// The frame of module `k`'s top surface (k from 0).
    pub fn frame(&self, k: usize) -> &str {
        &self.frames[k]
    }

    /// Plates (locked to their frames), obstacles, ground, payload and goal.
    pub fn static_update(&self, t_ns: u64, scene: &StaticScene<'_>) -> SceneUpdate {
        let t = Time::from_ns(t_ns);
        let mut entities = Vec::new();
        for (k, g) in self.modules.iter().enumerate() {
            let off = NVector::new(0.0, 0.0, g.plate_offset().max(1e-4));
            // Bottom plate: in the frame below (module k-1's top surface, or the base), from
            // its outer surface (z = 0) up to the joint plane.
            let below = if k == 0 { self.base.as_str() } else { self.frames[k - 1].as_str() };
            let v = g.bottom_plate_vertices();
            let mut e = SceneEntity::new(t, below, &format!("{}module{}_bottom_plate", self.prefix, k + 1), true);
            let lo = [v[0].xy().push(0.0), v[1].xy().push(0.0), v[2].xy().push(0.0)];
            e.triangles.push(TriangleListPrimitive {
                pose: FPose::default(),
                points: prism(lo, lo.map(|p| p + off)),
                color: PLATE,
                colors: Vec::new(),
                indices: Vec::new(),
            });
            entities.push(e);
            // Top plate: in its own frame, from the joint plane (z = -offset) up to the top
            // surface (z = 0).
            let v = g.top_plate_vertices();
            let hi = [v[0].xy().push(0.0), v[1].xy().push(0.0), v[2].xy().push(0.0)];
            let mut e =
                SceneEntity::new(t, &self.frames[k], &format!("{}module{}_top_plate", self.prefix, k + 1), true);
            e.triangles.push(TriangleListPrimitive {
                pose: FPose::default(),
                points: prism(hi.map(|p| p - off), hi),
                color: PLATE,
                colors: Vec::new(),
                indices: Vec::new(),
            });
            entities.push(e);
        }
        if let (Some(p), Some(top)) = (scene.payload, self.frames.last()) {
            let mut e = SceneEntity::new(t, top, "payload", true);
            e.cylinders.push(CylinderPrimitive {
                pose: FPose {
                    position: Vector3 { x: 0.0, y: 0.0, z: 0.5 * p.height_m },
                    orientation: Quaternion::IDENTITY,
                },
                size: Vector3 { x: 2.0 * p.radius_m, y: 2.0 * p.radius_m, z: p.height_m },
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: PAYLOAD,
            });
            e.metadata.push(crate::foxglove::KeyValuePair { key: "mass_kg".into(), value: format!("{}", p.mass_kg) });
            entities.push(e);
        }
        for (i, o) in scene.obstacles.iter().enumerate() {
            let mut e = SceneEntity::new(t, &self.base, &format!("obstacle{}", i + 1), false);
            match *o {
                Obstacle::Plane { point, normal } => e.cubes.push(plane_cube(point, normal, OBSTACLE)),
                Obstacle::Cuboid { centre, half_extents, euler_xyz } => e.cubes.push(CubePrimitive {
                    pose: FPose {
                        position: Vector3::from_array(centre),
                        orientation: Quaternion::of(&rotation_from_euler_xyz(euler_xyz)),
                    },
                    size: Vector3::from_array(half_extents.map(|h| 2.0 * h)),
                    color: OBSTACLE,
                }),
                Obstacle::Cylinder { centre, radius, half_height, euler_xyz } => e.cylinders.push(CylinderPrimitive {
                    pose: FPose {
                        position: Vector3::from_array(centre),
                        orientation: Quaternion::of(&rotation_from_euler_xyz(euler_xyz)),
                    },
                    size: Vector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * half_height },
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: OBSTACLE,
                }),
            }
            entities.push(e);
        }
        if scene.ground {
            let mut e = SceneEntity::new(t, &self.base, "ground", false);
            e.cubes.push(plane_cube([0.0; 3], [0.0, 0.0, 1.0], GROUND));
            entities.push(e);
        }
        if let Some((goal, radius)) = scene.goal_m {
            let mut e = SceneEntity::new(t, &self.base, "goal", false);
            let d = (2.0 * radius).max(0.002);
            e.spheres.push(SpherePrimitive {
                pose: FPose { position: Vector3::from_array(goal), orientation: Quaternion::IDENTITY },
                size: Vector3 { x: d, y: d, z: d },
                color: GOAL,
            });
            entities.push(e);
        }
        SceneUpdate { deletions: Vec::new(), entities }
    }

    /// The top-surface pose of every module for `shapes`, and the links and tendons.
    /// Reuses its buffers: no allocation after the first call.
    pub fn update(&mut self, t_ns: u64, shapes: &[ModuleShape]) -> &SceneUpdate {
        let t = Time::from_ns(t_ns);
        self.transforms.clear();
        for e in &mut self.dynamic.entities {
            e.timestamp = t;
            for l in &mut e.lines {
                l.points.clear();
            }
        }
        let [links, tendons] = &mut self.dynamic.entities[..] else { unreachable!("two dynamic entities") };
        let mut acc = Pose::IDENTITY;
        for (k, (g, s)) in self.modules.iter().zip(shapes).enumerate() {
            let joint = acc.compose(&Pose::translation_z(g.plate_offset()));
            let bottom = |i: usize| joint.transform_point(&g.bottom_joints()[i]);
            let top = |i: usize| joint.transform_point(&s.top_joints[i]);
            for i in 0..3 {
                links.lines[0].points.extend([drawn(&bottom(i)), drawn(&top(i))]);
                let (p, q) = g.diagonal_ends(i);
                links.lines[1].points.extend([drawn(&bottom(p)), drawn(&top(q))]);
                if !self.central {
                    tendons.lines[i].points.extend([drawn(&bottom(p)), drawn(&top(q))]);
                }
            }
            if self.central {
                let c = |f: &dyn Fn(usize) -> NVector<f64>| (f(0) + f(1) + f(2)) / 3.0;
                tendons.lines[0].points.extend([drawn(&c(&bottom)), drawn(&c(&top))]);
            }
            acc = acc.compose(&g.outer_pose(s));
            self.transforms.push((k, acc));
        }
        &self.dynamic
    }

    /// The end effector of the last update, m (zero before the first).
    pub fn end_effector(&self) -> [f64; 3] {
        self.transforms.last().map_or([0.0; 3], |(_, p)| [p.translation.x, p.translation.y, p.translation.z])
    }

    /// Replaces the top-surface poses of the last [`Self::update`] with measured ones (the
    /// simulator's plates), module by module from the bottom.
    pub fn set_poses(&mut self, poses: impl Iterator<Item = Pose>) {
        for (slot, p) in self.transforms.iter_mut().zip(poses) {
            slot.1 = p;
        }
    }

    /// The frame transforms of the last [`Self::update`]: `base -> module<k>` for every
    /// module and `base -> end_effector` (with the scene's root and prefix).
    pub fn transforms(&self, t_ns: u64) -> impl Iterator<Item = FrameTransform<'_>> {
        let t = Time::from_ns(t_ns);
        let last = self.transforms.last().map(|(_, p)| (self.end_effector.as_str(), *p));
        self.transforms.iter().map(|(k, p)| (self.frames[*k].as_str(), *p)).chain(last).map(move |(child, p)| {
            FrameTransform {
                timestamp: t,
                parent_frame_id: self.base.as_str(),
                child_frame_id: child,
                translation: Vector3::of(&p.translation),
                rotation: Quaternion::of(&p.rotation),
            }
        })
    }
}

fn plane_cube(point: [f64; 3], normal: [f64; 3], color: Color) -> CubePrimitive {
    let n = NVector::from(normal);
    let n = n.try_normalize(1e-300).unwrap_or_else(NVector::z);
    // The square's centre: the point nearest the origin's projection, so it sits under the
    // stack; the thin box lies on the solid side.
    let p = NPoint::from(point);
    let foot = NPoint::origin() - n * (NPoint::origin() - p).dot(&n);
    let centre = foot - n * (0.5 * PLANE_THICKNESS_M);
    let rot = nalgebra::UnitQuaternion::rotation_between(&NVector::z(), &n)
        .unwrap_or_else(|| nalgebra::UnitQuaternion::from_axis_angle(&NVector::x_axis(), std::f64::consts::PI));
    CubePrimitive {
        pose: FPose {
            position: Vector3::of(&centre.coords),
            orientation: Quaternion { x: rot.i, y: rot.j, z: rot.k, w: rot.w },
        },
        size: Vector3 { x: 2.0 * PLANE_HALF_SIDE_M, y: 2.0 * PLANE_HALF_SIDE_M, z: PLANE_THICKNESS_M },
        color,
    }
}
