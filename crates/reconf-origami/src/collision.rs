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
use crate::geometry::{MM, ModuleGeometry};
use crate::kinematics::ModuleShape;
use crate::pose::{Pose, rotation_from_euler_xyz};

/// Default link radius, m (the carbon-fibre verticals are about 2.5 mm thick).
pub const DEFAULT_LINK_RADIUS: f64 = 1.25 * MM;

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
        let wall = |x: f64| Obstacle::Plane { point: [x * MM, 0.0, 0.0], normal: [1.0, 0.0, 0.0] };
        // The plates reach x = -13 mm (vertex at 120 deg of a 26 mm circumradius).
        assert!(collisions(&modules, &rest, &[wall(-25.0)], DEFAULT_LINK_RADIUS).expect("query").is_empty());
        let hits = collisions(&modules, &rest, &[wall(-10.0)], DEFAULT_LINK_RADIUS).expect("query");
        assert!(hits.iter().any(|h| matches!(h.part, Part::Plate { .. })));
        let far =
            Obstacle::Cuboid { centre: [-50.0 * MM, 0.0, 50.0 * MM], half_extents: [5.0 * MM; 3], euler_xyz: [0.0; 3] };
        let d = part_distances(&modules, &rest, &[far], DEFAULT_LINK_RADIUS).expect("query");
        let min = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
        assert!(min > 20.0 * MM && min < 40.0 * MM, "{min}");
        // A box through the middle of the stack hits links, not the end plates.
        let inside = Obstacle::Cuboid {
            centre: [0.0, 0.0, 50.0 * MM],
            half_extents: [30.0 * MM, 30.0 * MM, 1.0 * MM],
            euler_xyz: [0.0, 0.0, 0.3],
        };
        let hits = collisions(&modules, &rest, &[inside], DEFAULT_LINK_RADIUS).expect("query");
        assert!(!hits.is_empty());
        assert!(!hits.iter().any(|h| matches!(h.part, Part::Plate { module: 1, top: true })));
        // A vertical post 10 mm in radius whose surface is 20 mm from the stack's axis ...
        let post = |x: f64, euler: [f64; 3]| Obstacle::Cylinder {
            centre: [x * MM, 0.0, 50.0 * MM],
            radius: 10.0 * MM,
            half_height: 60.0 * MM,
            euler_xyz: euler,
        };
        let d = part_distances(&modules, &rest, &[post(-50.0, [0.0; 3])], DEFAULT_LINK_RADIUS).expect("query");
        let min = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
        // ... clears the plates, whose vertices reach x = -13 mm: 40 - 13 = 27 mm.
        assert!((min - 27.0 * MM).abs() < 1.5 * MM, "{min}");
        // Laid along y (turned about x), the same cylinder lies across the stack's axis.
        let across = post(0.0, [std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
        assert!(!collisions(&modules, &rest, &[across], DEFAULT_LINK_RADIUS).expect("query").is_empty());
        assert!(collisions(&modules, &rest, &[post(-50.0, [0.0; 3])], DEFAULT_LINK_RADIUS).expect("query").is_empty());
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
