//! Collision of a module chain with planar, box and cylinder obstacles (the reaching task of section
//! 4.2.2), with `parry3d` shapes.
//!
//! Parts: every plate as a triangular prism (the plate outline at its circumradius, from its
//! joint plane to its outer surface) and every link as a capsule between its joint centres.
//! A soft diagonal is drawn along its chord: the thesis does not say in which direction a
//! bent SVJ bulges. Everything is built in the chain's base frame (bottom surface of module
//! 1's bottom plate).

use nalgebra::Vector3;
use parry3d_f64::math::{Matrix, Pose as ParryPose, Rotation, Vector as PVec};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, ConvexPolyhedron, Cylinder, HalfSpace, Shape};
use serde::{Deserialize, Serialize};

use crate::error::{OrigamiError, Result, finite, positive};
use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;
use crate::pose::{Pose, rotation_from_euler_xyz};
use reconf_units::M_PER_MM;

/// Default link radius, m (the carbon-fibre verticals are about 2.5 mm thick).
pub const DEFAULT_LINK_RADIUS: f64 = 1.25 * M_PER_MM;

/// An obstacle in the chain's base frame (m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Obstacle {
    /// An infinite wall: the free side is where `normal` points, the solid side behind the
    /// plane through `point`.
    Plane {
        /// A point on the plane, m.
        point: [f64; 3],
        /// Normal towards the free side (need not be unit).
        normal: [f64; 3],
    },
    /// A box (a finite planar obstacle is a thin box).
    Cuboid {
        /// Centre, m.
        centre: [f64; 3],
        /// Half extents along the box's axes, m.
        half_extents: [f64; 3],
        /// Orientation, X-Y-Z Euler angles (rad).
        euler_xyz: [f64; 3],
    },
    /// A solid cylinder, its axis along its own z (before the rotation).
    Cylinder {
        /// Centre, m.
        centre: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Half the length along the axis, m.
        half_height: f64,
        /// Orientation, X-Y-Z Euler angles (rad).
        euler_xyz: [f64; 3],
    },
}

impl Obstacle {
    /// Pose of a cylinder obstacle's parry shape (`Cylinder` runs along its y axis): the
    /// centre, and the Euler rotation after turning y onto z.
    pub fn cylinder_pose(centre: &[f64; 3], euler_xyz: &[f64; 3]) -> ParryPose {
        let r = rotation_from_euler_xyz(*euler_xyz) * crate::pose::rot_x(std::f64::consts::FRAC_PI_2);
        let col = |j: usize| PVec::new(r[(0, j)], r[(1, j)], r[(2, j)]);
        let q = Rotation::from_mat3(&Matrix::from_cols(col(0), col(1), col(2))).normalize();
        ParryPose::from_parts(PVec::new(centre[0], centre[1], centre[2]), q)
    }
}

/// Which part of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Part {
    /// A plate of module `module` (`top` or bottom).
    Plate {
        /// Module index, 0-based from the bottom.
        module: usize,
        /// Top plate (else bottom plate).
        top: bool,
    },
    /// Vertical link `index` of module `module`.
    Vertical {
        /// Module index.
        module: usize,
        /// Link index.
        index: usize,
    },
    /// Diagonal link `index` of module `module`.
    Diagonal {
        /// Module index.
        module: usize,
        /// Link index.
        index: usize,
    },
}

/// Distance between one part and one obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PartDistance {
    /// Index into the obstacle list.
    pub obstacle: usize,
    /// The part.
    pub part: Part,
    /// Separation, m (0 when touching or overlapping).
    pub distance: f64,
}

fn pv(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

fn vec3(name: &'static str, p: [f64; 3]) -> Result<Vector3<f64>> {
    Ok(Vector3::new(finite(name, p[0])?, finite(name, p[1])?, finite(name, p[2])?))
}

fn prism(points: &[Vector3<f64>]) -> Result<ConvexPolyhedron> {
    let pts: Vec<PVec> = points.iter().map(pv).collect();
    ConvexPolyhedron::from_convex_hull(&pts)
        .ok_or_else(|| OrigamiError::ImpossibleGeometry("degenerate plate or box for collision".into()))
}

/// The chain's parts as parry shapes in the base frame.
pub fn chain_parts(
    modules: &[ModuleGeometry],
    shapes: &[ModuleShape],
    link_radius: f64,
) -> Result<Vec<(Part, Box<dyn Shape>)>> {
    positive("link_radius", link_radius)?;
    if modules.len() != shapes.len() {
        return Err(OrigamiError::WrongLength { name: "shapes", got: shapes.len(), expected: modules.len() });
    }
    let mut out: Vec<(Part, Box<dyn Shape>)> = Vec::new();
    let mut acc = Pose::IDENTITY;
    for (m, (g, s)) in modules.iter().zip(shapes).enumerate() {
        let t = g.plate_offset();
        let joint_frame = acc.compose(&Pose::translation_z(t));
        let top_frame = joint_frame.compose(&s.pose);
        // Bottom plate: from its outer surface (the frame `acc`) up to its joint plane; a
        // zero offset gets a sliver of thickness so that the hull is a solid.
        let thickness = Vector3::new(0.0, 0.0, t.max(1e-6));
        let mut pts = Vec::with_capacity(6);
        for v in g.bottom_plate_vertices() {
            pts.push(joint_frame.transform_point(v));
            pts.push(joint_frame.transform_point(&(v - thickness)));
        }
        out.push((Part::Plate { module: m, top: false }, Box::new(prism(&pts)?)));
        let mut pts = Vec::with_capacity(6);
        for v in g.top_plate_vertices() {
            pts.push(top_frame.transform_point(v));
            pts.push(top_frame.transform_point(&(v + thickness)));
        }
        out.push((Part::Plate { module: m, top: true }, Box::new(prism(&pts)?)));
        for i in 0..3 {
            let p = joint_frame.transform_point(&g.bottom_joints()[i]);
            let q = joint_frame.transform_point(&s.top_joints[i]);
            out.push((Part::Vertical { module: m, index: i }, Box::new(Capsule::new(pv(&p), pv(&q), link_radius))));
            let (pb, qt) = g.diagonal_ends(i);
            let p = joint_frame.transform_point(&g.bottom_joints()[pb]);
            let q = joint_frame.transform_point(&s.top_joints[qt]);
            out.push((Part::Diagonal { module: m, index: i }, Box::new(Capsule::new(pv(&p), pv(&q), link_radius))));
        }
        acc = acc.compose(&g.outer_pose(s));
    }
    Ok(out)
}

enum ObstacleShape {
    Plane(ParryPose, HalfSpace),
    Convex(ConvexPolyhedron),
    Cylinder(ParryPose, Cylinder),
}

fn obstacle_shape(o: &Obstacle) -> Result<ObstacleShape> {
    match *o {
        Obstacle::Plane { point, normal } => {
            let p = vec3("obstacle point", point)?;
            let n = vec3("obstacle normal", normal)?;
            let Some(n) = n.try_normalize(1e-300) else {
                return Err(OrigamiError::InvalidInput {
                    name: "obstacle normal",
                    value: 0.0,
                    reason: "must be non-zero",
                });
            };
            Ok(ObstacleShape::Plane(ParryPose::from_translation(pv(&p)), HalfSpace::new(pv(&n))))
        }
        Obstacle::Cuboid { centre, half_extents, euler_xyz } => {
            let c = vec3("obstacle centre", centre)?;
            for h in half_extents {
                positive("obstacle half extent", h)?;
            }
            for a in euler_xyz {
                finite("obstacle rotation", a)?;
            }
            let r = rotation_from_euler_xyz(euler_xyz);
            let mut pts = Vec::with_capacity(8);
            for k in 0..8 {
                let sx = if k & 1 == 0 { -1.0 } else { 1.0 };
                let sy = if k & 2 == 0 { -1.0 } else { 1.0 };
                let sz = if k & 4 == 0 { -1.0 } else { 1.0 };
                let local = Vector3::new(sx * half_extents[0], sy * half_extents[1], sz * half_extents[2]);
                pts.push(c + r * local);
            }
            Ok(ObstacleShape::Convex(prism(&pts)?))
        }
        Obstacle::Cylinder { centre, radius, half_height, euler_xyz } => {
            let c = vec3("obstacle centre", centre)?;
            positive("obstacle radius", radius)?;
            positive("obstacle half height", half_height)?;
            for a in euler_xyz {
                finite("obstacle rotation", a)?;
            }
            let pose = Obstacle::cylinder_pose(&[c.x, c.y, c.z], &euler_xyz);
            Ok(ObstacleShape::Cylinder(pose, Cylinder::new(half_height, radius)))
        }
    }
}

/// Distance of every part to every obstacle.
pub fn part_distances(
    modules: &[ModuleGeometry],
    shapes: &[ModuleShape],
    obstacles: &[Obstacle],
    link_radius: f64,
) -> Result<Vec<PartDistance>> {
    let parts = chain_parts(modules, shapes, link_radius)?;
    let mut out = Vec::with_capacity(parts.len() * obstacles.len());
    for (k, o) in obstacles.iter().enumerate() {
        let shape = obstacle_shape(o)?;
        for (part, s) in &parts {
            let d = match &shape {
                ObstacleShape::Plane(pose, half) => query::distance(pose, half, &ParryPose::IDENTITY, s.as_ref()),
                ObstacleShape::Convex(c) => query::distance(&ParryPose::IDENTITY, c, &ParryPose::IDENTITY, s.as_ref()),
                ObstacleShape::Cylinder(pose, c) => query::distance(pose, c, &ParryPose::IDENTITY, s.as_ref()),
            }
            .map_err(|_| OrigamiError::ImpossibleGeometry("unsupported shape pair in collision query".into()))?;
            out.push(PartDistance { obstacle: k, part: *part, distance: d.distance });
        }
    }
    Ok(out)
}

/// The parts that touch or overlap an obstacle.
pub fn collisions(
    modules: &[ModuleGeometry],
    shapes: &[ModuleShape],
    obstacles: &[Obstacle],
    link_radius: f64,
) -> Result<Vec<PartDistance>> {
    Ok(part_distances(modules, shapes, obstacles, link_radius)?.into_iter().filter(|d| d.distance <= 0.0).collect())
}

/// What a part of the chain ran into.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Contact {
    /// Obstacle `k` of the collider's list.
    Obstacle(usize),
    /// The base plane `z = 0` (the fixture under module 1).
    BasePlane,
    /// A part of a module at least two places away in the same chain.
    SelfPart(Part),
}

/// One collision found by [`ChainCollider::first_collision`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Collision {
    /// The chain's part.
    pub part: Part,
    /// What it touches.
    pub with: Contact,
}

#[derive(Debug, Clone)]
enum PartGeom {
    /// A plate prism in its plate frame, and the plate frame.
    Plate(ConvexPolyhedron, ParryPose),
    /// A link capsule in the base frame, and the same capsule shortened at both ends for
    /// checks against other modules (its ends belong to the joints on the plates).
    Link(Capsule, Capsule),
}

/// Collision checks of one chain against obstacles, the base plane and itself, built once and
/// updated in place for every shape (no allocation per check: the RL environment's step).
///
/// Parts as in [`chain_parts`]. The base plane is hit when any part other than module 1's
/// bottom plate dips below `z = 0` by more than [`BASE_PLANE_TOLERANCE`]. Self-collision is
/// checked between modules at least two apart (neighbours share a plate, and their links meet at
/// it by construction); the two plates of the module in between are left out of that check, as
/// the solver keeps them apart itself.
#[derive(Debug, Clone)]
pub struct ChainCollider {
    modules: Vec<ModuleGeometry>,
    obstacles: Vec<Obstacle>,
    obstacle_shapes: Vec<ObstacleGeom>,
    link_radius: f64,
    /// Per module: bottom plate, top plate, 3 verticals, 3 diagonals.
    parts: Vec<[(Part, PartGeom); 8]>,
    /// Bounding sphere (centre, radius) of every part, same layout.
    spheres: Vec<[(Vector3<f64>, f64); 8]>,
}

#[derive(Debug, Clone)]
enum ObstacleGeom {
    Plane(ParryPose, HalfSpace),
    Convex(ConvexPolyhedron),
    Cylinder(ParryPose, Cylinder),
}

impl ObstacleGeom {
    fn shape(&self) -> (ParryPose, &dyn Shape) {
        match self {
            ObstacleGeom::Plane(p, h) => (*p, h),
            ObstacleGeom::Convex(c) => (ParryPose::IDENTITY, c),
            ObstacleGeom::Cylinder(p, c) => (*p, c),
        }
    }
}

impl PartGeom {
    /// The part as checked against obstacles and the base plane.
    fn full(&self) -> (ParryPose, &dyn Shape) {
        match self {
            PartGeom::Plate(c, pose) => (*pose, c),
            PartGeom::Link(c, _) => (ParryPose::IDENTITY, c),
        }
    }

    /// The part as checked against other modules (links trimmed at their joints).
    fn trimmed(&self) -> (ParryPose, &dyn Shape) {
        match self {
            PartGeom::Plate(c, pose) => (*pose, c),
            PartGeom::Link(_, short) => (ParryPose::IDENTITY, short),
        }
    }
}

/// A pair whose clearance a design keeps positive ([`ChainCollider::clearances`]); `part`
/// indexes a module's parts: bottom plate, top plate, verticals 0-2, diagonals 0-2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ClearancePair {
    /// A part against obstacle `obstacle`.
    Obstacle {
        /// Obstacle index.
        obstacle: usize,
        /// Module.
        module: usize,
        /// Part within the module.
        part: usize,
    },
    /// A part against the base plane.
    BasePlane {
        /// Module.
        module: usize,
        /// Part within the module.
        part: usize,
    },
    /// Parts of two modules at least two apart.
    SelfPair {
        /// Lower module.
        a: usize,
        /// Its part.
        part_a: usize,
        /// Upper module.
        b: usize,
        /// Its part.
        part_b: usize,
    },
}

/// How far a part may dip below the base plane before it counts as a collision, m (the
/// joint regions of module 1 sit on the fixture).
pub const BASE_PLANE_TOLERANCE: f64 = 0.1 * M_PER_MM;

fn parry_pose(p: &Pose) -> ParryPose {
    let r = &p.rotation;
    let col = |j: usize| PVec::new(r[(0, j)], r[(1, j)], r[(2, j)]);
    let q = Rotation::from_mat3(&Matrix::from_cols(col(0), col(1), col(2))).normalize();
    ParryPose::from_parts(pv(&p.translation), q)
}

fn shortened(a: &Vector3<f64>, b: &Vector3<f64>, by: f64, radius: f64) -> Capsule {
    let d = b - a;
    let len = d.norm();
    if len <= 2.0 * by + 1e-9 {
        let m = 0.5 * (a + b);
        return Capsule::new(pv(&m), pv(&m), radius);
    }
    let u = d / len;
    Capsule::new(pv(&(a + u * by)), pv(&(b - u * by)), radius)
}

impl ChainCollider {
    /// A collider for `modules` (bottom to top) and `obstacles`, links of `link_radius` (m).
    pub fn new(modules: &[ModuleGeometry], obstacles: &[Obstacle], link_radius: f64) -> Result<Self> {
        positive("link_radius", link_radius)?;
        if modules.is_empty() {
            return Err(OrigamiError::WrongLength { name: "modules", got: 0, expected: 1 });
        }
        let obstacle_shapes = obstacles
            .iter()
            .map(|o| {
                Ok(match obstacle_shape(o)? {
                    ObstacleShape::Plane(p, h) => ObstacleGeom::Plane(p, h),
                    ObstacleShape::Convex(c) => ObstacleGeom::Convex(c),
                    ObstacleShape::Cylinder(p, c) => ObstacleGeom::Cylinder(p, c),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let mut parts = Vec::with_capacity(modules.len());
        for (m, g) in modules.iter().enumerate() {
            let thickness = Vector3::new(0.0, 0.0, g.plate_offset().max(1e-6));
            let mut pts = Vec::with_capacity(6);
            for v in g.bottom_plate_vertices() {
                pts.push(*v);
                pts.push(v - thickness);
            }
            let bottom = prism(&pts)?;
            let mut pts = Vec::with_capacity(6);
            for v in g.top_plate_vertices() {
                pts.push(*v);
                pts.push(v + thickness);
            }
            let top = prism(&pts)?;
            let cap = Capsule::new(PVec::ZERO, PVec::ZERO, link_radius);
            let link = |part| (part, PartGeom::Link(cap, cap));
            parts.push([
                (Part::Plate { module: m, top: false }, PartGeom::Plate(bottom, ParryPose::IDENTITY)),
                (Part::Plate { module: m, top: true }, PartGeom::Plate(top, ParryPose::IDENTITY)),
                link(Part::Vertical { module: m, index: 0 }),
                link(Part::Vertical { module: m, index: 1 }),
                link(Part::Vertical { module: m, index: 2 }),
                link(Part::Diagonal { module: m, index: 0 }),
                link(Part::Diagonal { module: m, index: 1 }),
                link(Part::Diagonal { module: m, index: 2 }),
            ]);
        }
        let mut me = Self {
            spheres: vec![[(Vector3::zeros(), 0.0); 8]; modules.len()],
            modules: modules.to_vec(),
            obstacles: obstacles.to_vec(),
            obstacle_shapes,
            link_radius,
            parts,
        };
        let rest: Vec<ModuleShape> = modules.iter().map(|g| g.rest_shape()).collect();
        me.update(&rest)?;
        Ok(me)
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Moves every part to the chain's shape `shapes` (one per module).
    pub fn update(&mut self, shapes: &[ModuleShape]) -> Result<()> {
        if shapes.len() != self.modules.len() {
            return Err(OrigamiError::WrongLength { name: "shapes", got: shapes.len(), expected: self.modules.len() });
        }
        let r = self.link_radius;
        let mut acc = Pose::IDENTITY;
        for (m, (g, s)) in self.modules.iter().zip(shapes).enumerate() {
            let joint_frame = acc.compose(&Pose::translation_z(g.plate_offset()));
            let top_frame = joint_frame.compose(&s.pose);
            let plate_r = g.plate_circumradius() + g.plate_offset();
            let parts = &mut self.parts[m];
            let spheres = &mut self.spheres[m];
            if let PartGeom::Plate(_, pose) = &mut parts[0].1 {
                *pose = parry_pose(&joint_frame);
            }
            spheres[0] = (joint_frame.translation, plate_r);
            if let PartGeom::Plate(_, pose) = &mut parts[1].1 {
                *pose = parry_pose(&top_frame);
            }
            spheres[1] = (top_frame.translation, plate_r);
            for i in 0..3 {
                let p = joint_frame.transform_point(&g.bottom_joints()[i]);
                let q = joint_frame.transform_point(&s.top_joints[i]);
                parts[2 + i].1 = PartGeom::Link(Capsule::new(pv(&p), pv(&q), r), shortened(&p, &q, 2.0 * r, r));
                spheres[2 + i] = (0.5 * (p + q), 0.5 * (q - p).norm() + r);
                let (pb, qt) = g.diagonal_ends(i);
                let p = joint_frame.transform_point(&g.bottom_joints()[pb]);
                let q = joint_frame.transform_point(&s.top_joints[qt]);
                parts[5 + i].1 = PartGeom::Link(Capsule::new(pv(&p), pv(&q), r), shortened(&p, &q, 2.0 * r, r));
                spheres[5 + i] = (0.5 * (p + q), 0.5 * (q - p).norm() + r);
            }
            acc = acc.compose(&g.outer_pose(s));
        }
        Ok(())
    }

    fn lowest_z(geom: &PartGeom) -> f64 {
        match geom {
            PartGeom::Plate(c, pose) => {
                c.points().iter().map(|p| pose.transform_point(*p).z).fold(f64::INFINITY, f64::min)
            }
            PartGeom::Link(c, _) => c.segment.a.z.min(c.segment.b.z) - c.radius,
        }
    }

    fn touches_obstacle(geom: &PartGeom, o: &ObstacleGeom) -> bool {
        let ((pose, shape), (po, so)) = (geom.full(), o.shape());
        // Every pair here is supported (convex shapes and a half-space); an unsupported pair
        // would be a programming error, and counts as a collision rather than a silent miss.
        query::intersection_test(&po, so, &pose, shape).map_or(true, |h| h.intersecting)
    }

    fn touches_part(a: &PartGeom, b: &PartGeom) -> bool {
        let ((pa, sa), (pb, sb)) = (a.trimmed(), b.trimmed());
        query::intersection_test(&pa, sa, &pb, sb).map_or(true, |h| h.intersecting)
    }

    fn obstacle_distance(geom: &PartGeom, o: &ObstacleGeom) -> f64 {
        let ((pose, shape), (po, so)) = (geom.full(), o.shape());
        query::distance(&po, so, &pose, shape).map_or(0.0, |d| d.distance)
    }

    fn part_distance(a: &PartGeom, b: &PartGeom) -> f64 {
        let ((pa, sa), (pb, sb)) = (a.trimmed(), b.trimmed());
        query::distance(&pa, sa, &pb, sb).map_or(0.0, |d| d.distance)
    }

    /// The clearance of one pair in the present shape, m (0 when touching or overlapping; for
    /// the base plane, the part's height above it plus [`BASE_PLANE_TOLERANCE`], which may be
    /// negative).
    pub fn pair_clearance(&self, pair: &ClearancePair) -> f64 {
        match *pair {
            ClearancePair::Obstacle { obstacle, module, part } => {
                Self::obstacle_distance(&self.parts[module][part].1, &self.obstacle_shapes[obstacle])
            }
            ClearancePair::BasePlane { module, part } => {
                Self::lowest_z(&self.parts[module][part].1) + BASE_PLANE_TOLERANCE
            }
            ClearancePair::SelfPair { a, part_a, b, part_b } => {
                Self::part_distance(&self.parts[a][part_a].1, &self.parts[b][part_b].1)
            }
        }
    }

    /// Every pair whose clearance is below `cutoff` (m) in the present shape, with it: the
    /// constraints a design must keep positive. Pairs are those [`Self::first_collision`]
    /// checks.
    pub fn clearances(&self, base_plane: bool, self_collision: bool, cutoff: f64, out: &mut Vec<(ClearancePair, f64)>) {
        out.clear();
        for (k, o) in self.obstacle_shapes.iter().enumerate() {
            for (m, module) in self.parts.iter().enumerate() {
                for (j, (_, geom)) in module.iter().enumerate() {
                    let d = Self::obstacle_distance(geom, o);
                    if d < cutoff {
                        out.push((ClearancePair::Obstacle { obstacle: k, module: m, part: j }, d));
                    }
                }
            }
        }
        if base_plane {
            for (m, module) in self.parts.iter().enumerate() {
                for (j, (_, geom)) in module.iter().enumerate() {
                    if m == 0 && j == 0 {
                        continue;
                    }
                    let (c, r) = self.spheres[m][j];
                    if c.z - r < cutoff {
                        let d = Self::lowest_z(geom) + BASE_PLANE_TOLERANCE;
                        if d < cutoff {
                            out.push((ClearancePair::BasePlane { module: m, part: j }, d));
                        }
                    }
                }
            }
        }
        if self_collision {
            let n = self.parts.len();
            for a in 0..n {
                for b in a + 2..n {
                    for ja in 0..8 {
                        for jb in 0..8 {
                            if b == a + 2 && ja == 1 && jb == 0 {
                                continue;
                            }
                            let (ca, ra) = self.spheres[a][ja];
                            let (cb, rb) = self.spheres[b][jb];
                            if (ca - cb).norm() - ra - rb > cutoff {
                                continue;
                            }
                            let d = Self::part_distance(&self.parts[a][ja].1, &self.parts[b][jb].1);
                            if d < cutoff {
                                out.push((ClearancePair::SelfPair { a, part_a: ja, b, part_b: jb }, d));
                            }
                        }
                    }
                }
            }
        }
    }

    /// The part of a pair, for reports.
    pub fn part(&self, module: usize, part: usize) -> Part {
        self.parts[module][part].0
    }

    /// The first collision of the present shape (obstacles first, then the base plane if
    /// `base_plane`, then other modules if `self_collision`), or `None`.
    pub fn first_collision(&self, base_plane: bool, self_collision: bool) -> Option<Collision> {
        for (k, o) in self.obstacle_shapes.iter().enumerate() {
            for module in &self.parts {
                for (part, geom) in module {
                    if Self::touches_obstacle(geom, o) {
                        return Some(Collision { part: *part, with: Contact::Obstacle(k) });
                    }
                }
            }
        }
        if base_plane {
            for (m, module) in self.parts.iter().enumerate() {
                for (j, (part, geom)) in module.iter().enumerate() {
                    if m == 0 && j == 0 {
                        continue;
                    }
                    let (c, r) = self.spheres[m][j];
                    if c.z - r < 0.0 && Self::lowest_z(geom) < -BASE_PLANE_TOLERANCE {
                        return Some(Collision { part: *part, with: Contact::BasePlane });
                    }
                }
            }
        }
        if self_collision {
            let n = self.parts.len();
            for a in 0..n {
                for b in a + 2..n {
                    for (ja, (pa, ga)) in self.parts[a].iter().enumerate() {
                        for (jb, (pb, gb)) in self.parts[b].iter().enumerate() {
                            // Module a's top plate and module a+2's bottom plate are the two
                            // plates of module a+1.
                            if b == a + 2 && ja == 1 && jb == 0 {
                                continue;
                            }
                            let (ca, ra) = self.spheres[a][ja];
                            let (cb, rb) = self.spheres[b][jb];
                            if (ca - cb).norm_squared() > (ra + rb) * (ra + rb) {
                                continue;
                            }
                            if Self::touches_part(ga, gb) {
                                return Some(Collision { part: *pa, with: Contact::SelfPart(*pb) });
                            }
                        }
                    }
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Chirality;

    fn pair() -> Vec<ModuleGeometry> {
        vec![ModuleGeometry::table21(Chirality::Cw), ModuleGeometry::table21(Chirality::Ccw)]
    }

    #[test]
    fn straight_chain_against_walls_and_boxes() {
        let modules = pair();
        let rest: Vec<ModuleShape> = modules.iter().map(|g| g.rest_shape()).collect();
        let wall = |x: f64| Obstacle::Plane { point: [x * M_PER_MM, 0.0, 0.0], normal: [1.0, 0.0, 0.0] };
        // The plates reach x = -13 mm (vertex at 120 deg of a 26 mm circumradius).
        assert!(collisions(&modules, &rest, &[wall(-25.0)], DEFAULT_LINK_RADIUS).expect("query").is_empty());
        let hits = collisions(&modules, &rest, &[wall(-10.0)], DEFAULT_LINK_RADIUS).expect("query");
        assert!(hits.iter().any(|h| matches!(h.part, Part::Plate { .. })));
        let far = Obstacle::Cuboid {
            centre: [-50.0 * M_PER_MM, 0.0, 50.0 * M_PER_MM],
            half_extents: [5.0 * M_PER_MM; 3],
            euler_xyz: [0.0; 3],
        };
        let d = part_distances(&modules, &rest, &[far], DEFAULT_LINK_RADIUS).expect("query");
        let min = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
        assert!(min > 20.0 * M_PER_MM && min < 40.0 * M_PER_MM, "{min}");
        // A box through the middle of the stack hits links, not the end plates.
        let inside = Obstacle::Cuboid {
            centre: [0.0, 0.0, 50.0 * M_PER_MM],
            half_extents: [30.0 * M_PER_MM, 30.0 * M_PER_MM, 1.0 * M_PER_MM],
            euler_xyz: [0.0, 0.0, 0.3],
        };
        let hits = collisions(&modules, &rest, &[inside], DEFAULT_LINK_RADIUS).expect("query");
        assert!(!hits.is_empty());
        assert!(!hits.iter().any(|h| matches!(h.part, Part::Plate { module: 1, top: true })));
        // A vertical post 10 mm in radius whose surface is 20 mm from the stack's axis ...
        let post = |x: f64, euler: [f64; 3]| Obstacle::Cylinder {
            centre: [x * M_PER_MM, 0.0, 50.0 * M_PER_MM],
            radius: 10.0 * M_PER_MM,
            half_height: 60.0 * M_PER_MM,
            euler_xyz: euler,
        };
        let d = part_distances(&modules, &rest, &[post(-50.0, [0.0; 3])], DEFAULT_LINK_RADIUS).expect("query");
        let min = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
        // ... clears the plates, whose vertices reach x = -13 mm: 40 - 13 = 27 mm.
        assert!((min - 27.0 * M_PER_MM).abs() < 1.5 * M_PER_MM, "{min}");
        // Laid along y (turned about x), the same cylinder lies across the stack's axis.
        let across = post(0.0, [std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
        assert!(!collisions(&modules, &rest, &[across], DEFAULT_LINK_RADIUS).expect("query").is_empty());
        assert!(collisions(&modules, &rest, &[post(-50.0, [0.0; 3])], DEFAULT_LINK_RADIUS).expect("query").is_empty());
    }

    #[test]
    fn collider_agrees_with_the_distance_queries() {
        let modules = crate::geometry::alternating_stack(5, 0.05).expect("stack");
        let rest: Vec<ModuleShape> = modules.iter().map(|g| g.rest_shape()).collect();
        let wall = |x: f64, z: f64| Obstacle::Cuboid {
            centre: [(x - 0.5) * M_PER_MM, 0.0, 0.5 * z * M_PER_MM],
            half_extents: [0.5 * M_PER_MM, 100.0 * M_PER_MM, 0.5 * z * M_PER_MM],
            euler_xyz: [0.0; 3],
        };
        for (x, z, hit) in [(-25.0, 60.0, false), (-10.0, 60.0, true), (-25.0, 400.0, false), (30.0, 5.0, false)] {
            let c = ChainCollider::new(&modules, &[wall(x, z)], DEFAULT_LINK_RADIUS).expect("collider");
            let d = part_distances(&modules, &rest, &[wall(x, z)], DEFAULT_LINK_RADIUS).expect("query");
            let touching = d.iter().any(|p| p.distance <= 0.0);
            assert_eq!(touching, hit, "distance query at x = {x}, z = {z}");
            assert_eq!(
                c.first_collision(true, true).is_some(),
                hit,
                "collider at x = {x}, z = {z}: {:?}",
                c.first_collision(true, true)
            );
        }
    }

    #[test]
    fn bad_obstacles_are_errors() {
        let modules = pair();
        let rest: Vec<ModuleShape> = modules.iter().map(|g| g.rest_shape()).collect();
        let zero = Obstacle::Plane { point: [0.0; 3], normal: [0.0; 3] };
        assert!(collisions(&modules, &rest, &[zero], DEFAULT_LINK_RADIUS).is_err());
        let flat = Obstacle::Cuboid { centre: [0.0; 3], half_extents: [0.0, 1.0, 1.0], euler_xyz: [0.0; 3] };
        assert!(collisions(&modules, &rest, &[flat], DEFAULT_LINK_RADIUS).is_err());
        let thin = Obstacle::Cylinder { centre: [0.0; 3], radius: -1.0, half_height: 1.0, euler_xyz: [0.0; 3] };
        assert!(collisions(&modules, &rest, &[thin], DEFAULT_LINK_RADIUS).is_err());
        assert!(collisions(&modules, &rest, &[], -1.0).is_err());
        assert!(collisions(&modules, &rest[..1], &[], DEFAULT_LINK_RADIUS).is_err());
    }
}
