//! Module geometry: joint coordinates, link lengths, presets.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{OrigamiError, Result, bounded_length, finite, non_negative, positive};
use crate::pose::{Pose, rot_z};

use reconf_units::M_PER_MM;

/// Tube (joint) bending stiffness of the presets, N·m/rad. The thesis gives no value; this is
/// 5 % of the default soft SVJ stiffness (1 N·m/rad), so that the tubes only break ties (see
/// the crate docs, "Readings of the thesis").
pub const DEFAULT_TUBE_STIFFNESS: f64 = 0.05;

/// `n` modules of the `table21` preset alternating CW, CCW from the bottom (the thesis's
/// manipulators), each with tube stiffness `tube_stiffness` (N·m/rad).
pub fn alternating_stack(n: usize, tube_stiffness: f64) -> Result<Vec<ModuleGeometry>> {
    (0..n)
        .map(|m| {
            let ch = if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw };
            let mut spec = ModuleGeometrySpec::table21(ch, TopFrame::default());
            spec.tube_stiffness = tube_stiffness;
            ModuleGeometry::try_new(&spec)
        })
        .collect()
}

/// Handedness of a module (section 2.1): the direction the top plate turns when collapsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Chirality {
    /// Diagonals from top right to bottom left: the top plate turns clockwise (negative about z).
    #[serde(rename = "CW")]
    Cw,
    /// Diagonals from top left to bottom right (Figs. 2.2, 2.3): turns counter-clockwise.
    #[serde(rename = "CCW")]
    Ccw,
}

impl Chirality {
    /// The other hand.
    pub fn mirrored(self) -> Self {
        match self {
            Chirality::Cw => Chirality::Ccw,
            Chirality::Ccw => Chirality::Cw,
        }
    }

    /// `+1` for CCW, `-1` for CW.
    pub fn sign(self) -> f64 {
        match self {
            Chirality::Cw => -1.0,
            Chirality::Ccw => 1.0,
        }
    }
}

/// Where the top plate's body frame sits relative to its joints in the built-in presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TopFrame {
    /// X_t points at the top joint above bottom joint 3 (X_b's vertex): at rest the top
    /// frame is turned by the twist angle. Reproduces Table 2.1's T_m1 and T_m2 (default).
    #[default]
    AttachedToJoints,
    /// The top frame has the bottom frame's orientation at rest (section 2.3's "initially,
    /// these two frames have the same orientations"). Reproduces T_m4's `phi = 0`.
    AlignedAtRest,
}

/// One origami module: three vertical links, three diagonal links carrying the SVJs, two rigid
/// triangular plates. All lengths in metres; all coordinates are joint centres.
///
/// Frames: bottom joints are given in the module's base frame (origin at the centre of the
/// bottom plate's top surface, z up); top joints in the top plate's frame (origin at the
/// centre of its bottom surface). `rest_pose` is `T_m` at rest. Vertical link `i` joins
/// bottom joint `i` and top joint `i`; the CCW diagonal `i` joins bottom joint `i+1` and top
/// joint `i`, the CW diagonal `i` joins bottom joint `i` and top joint `i+1` (indices mod 3);
/// SVJ `i` sits on diagonal `i`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModuleGeometry {
    chirality: Chirality,
    bottom_joints: [Vector3<f64>; 3],
    top_joints: [Vector3<f64>; 3],
    rest_pose: Pose,
    plate_offset: f64,
    plate_circumradius: f64,
    tube_stiffness: f64,
    // Derived.
    vertical_lengths: [f64; 3],
    diagonal_rest_lengths: [f64; 3],
    top_sides: [f64; 3],
    bottom_plate_vertices: [Vector3<f64>; 3],
    top_plate_vertices: [Vector3<f64>; 3],
}

/// Inputs of [`ModuleGeometry::try_new`], in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModuleGeometrySpec {
    /// Handedness.
    pub chirality: Chirality,
    /// Bottom joint centres in the base frame, m.
    pub bottom_joints: [[f64; 3]; 3],
    /// Top joint centres in the top plate's frame, m.
    pub top_joints: [[f64; 3]; 3],
    /// X-Y-Z Euler angles of `T_m` at rest, rad.
    pub rest_rotation_xyz: [f64; 3],
    /// Translation of `T_m` at rest, m.
    pub rest_translation: [f64; 3],
    /// `T_b = T_t` offset between a plate's outer surface and its joint plane, m (Eq. 2.12).
    pub plate_offset: f64,
    /// Circumradius of the triangular plates, m (contact and collision).
    pub plate_circumradius: f64,
    /// Bending stiffness of each of the 12 joint tubes, N·m/rad (Eq. 2.10, second sum).
    pub tube_stiffness: f64,
}

impl ModuleGeometrySpec {
    /// The scoped interpretation that reproduces Table 2.1 (crate docs, "Geometry"): joint
    /// centres on a 22 mm circle at both plates, joint planes 38.5 mm apart at rest, each top
    /// joint turned by a 3.8 mm chord toward the lower end of its diagonal.
    pub fn table21(chirality: Chirality, top_frame: TopFrame) -> Self {
        let radius = 22.0 * M_PER_MM;
        let twist = 2.0 * (3.8 * M_PER_MM / (2.0 * radius)).asin();
        circle_spec(chirality, top_frame, radius, 38.5 * M_PER_MM, twist)
    }

    /// The dimensions as printed in section 2.1 read as a literal truss with joints at the
    /// vertices of the 45 mm plates: verticals 38.5 mm and diagonals 48.5 mm fix the twist
    /// (38.1 deg) and the joint-plane spacing (34.6 mm).
    pub fn literal(chirality: Chirality, top_frame: TopFrame) -> Self {
        let radius = 45.0 * M_PER_MM / 3f64.sqrt();
        let (a, b) = (38.5 * M_PER_MM, 48.5 * M_PER_MM);
        // chord_d^2 - chord_v^2 = b^2 - a^2 = (2r)^2 sin(60 deg) sin(60 deg - twist).
        let s = (b * b - a * a) / ((2.0 * radius).powi(2) * (std::f64::consts::FRAC_PI_3).sin());
        let twist = std::f64::consts::FRAC_PI_3 - s.clamp(-1.0, 1.0).asin();
        let chord_v = 2.0 * radius * (twist / 2.0).sin();
        let height = (a * a - chord_v * chord_v).max(0.0).sqrt();
        circle_spec(chirality, top_frame, radius, height, twist)
    }
}

fn circle_spec(chirality: Chirality, top_frame: TopFrame, radius: f64, height: f64, twist: f64) -> ModuleGeometrySpec {
    let signed_twist = chirality.sign() * twist;
    // X_b points at bottom joint 3 (index 2); joints 1, 2 at 120 and 240 deg (Fig. 2.4).
    let angle = |i: usize| 2.0 * std::f64::consts::PI * ((i + 1) % 3) as f64 / 3.0;
    let on_circle = |a: f64| [radius * a.cos(), radius * a.sin(), 0.0];
    let bottom_joints = [on_circle(angle(0)), on_circle(angle(1)), on_circle(angle(2))];
    let (top_joints, rest_rotation_xyz) = match top_frame {
        TopFrame::AttachedToJoints => (bottom_joints, [0.0, 0.0, signed_twist]),
        TopFrame::AlignedAtRest => (
            [
                on_circle(angle(0) + signed_twist),
                on_circle(angle(1) + signed_twist),
                on_circle(angle(2) + signed_twist),
            ],
            [0.0, 0.0, 0.0],
        ),
    };
    ModuleGeometrySpec {
        chirality,
        bottom_joints,
        top_joints,
        rest_rotation_xyz,
        rest_translation: [0.0, 0.0, height],
        plate_offset: 6.0 * M_PER_MM,
        plate_circumradius: 45.0 * M_PER_MM / 3f64.sqrt(),
        tube_stiffness: DEFAULT_TUBE_STIFFNESS,
    }
}

/// A point of a module description: finite and within 1 m of the origin per coordinate.
fn vec3(name: &'static str, p: [f64; 3]) -> Result<Vector3<f64>> {
    let c = |v: f64| finite(name, v).and_then(|v| bounded_length(name, v));
    Ok(Vector3::new(c(p[0])?, c(p[1])?, c(p[2])?))
}

impl ModuleGeometry {
    /// The default preset (see [`ModuleGeometrySpec::table21`]).
    pub fn table21(chirality: Chirality) -> Self {
        Self::from_preset(ModuleGeometrySpec::table21(chirality, TopFrame::default()))
    }

    /// The literal-dimension preset (see [`ModuleGeometrySpec::literal`]).
    pub fn literal(chirality: Chirality) -> Self {
        Self::from_preset(ModuleGeometrySpec::literal(chirality, TopFrame::default()))
    }

    fn from_preset(spec: ModuleGeometrySpec) -> Self {
        match Self::try_new(&spec) {
            Ok(g) => g,
            // The presets are validated in the tests; this arm is unreachable in practice.
            Err(e) => panic!("built-in preset is invalid: {e}"),
        }
    }

    /// Validates a module description and derives its link lengths.
    pub fn try_new(spec: &ModuleGeometrySpec) -> Result<Self> {
        let mut bottom = [Vector3::zeros(); 3];
        let mut top = [Vector3::zeros(); 3];
        for i in 0..3 {
            bottom[i] = vec3("bottom_joints", spec.bottom_joints[i])?;
            top[i] = vec3("top_joints", spec.top_joints[i])?;
        }
        for r in spec.rest_rotation_xyz {
            finite("rest_rotation_xyz", r)?;
        }
        let rest_translation = vec3("rest_translation", spec.rest_translation)?;
        let plate_offset = bounded_length("plate_offset", non_negative("plate_offset", spec.plate_offset)?)?;
        let plate_circumradius =
            bounded_length("plate_circumradius", positive("plate_circumradius", spec.plate_circumradius)?)?;
        let tube_stiffness = non_negative("tube_stiffness", spec.tube_stiffness)?;
        if tube_stiffness > crate::error::MAX_STIFFNESS {
            return Err(OrigamiError::InvalidInput {
                name: "tube_stiffness",
                value: tube_stiffness,
                reason: "must be at most 1000 N·m/rad",
            });
        }
        let rest_pose = Pose::from_euler_xyz(spec.rest_rotation_xyz, rest_translation);
        let area = |p: &[Vector3<f64>; 3]| (p[1] - p[0]).cross(&(p[2] - p[0])).norm() / 2.0;
        let scale = (bottom[1] - bottom[0]).norm().max(1e-9);
        if area(&bottom) < 1e-6 * scale * scale {
            return Err(OrigamiError::ImpossibleGeometry("bottom joints are collinear".into()));
        }
        if area(&top) < 1e-6 * scale * scale {
            return Err(OrigamiError::ImpossibleGeometry("top joints are collinear".into()));
        }
        let top_world = top.map(|q| rest_pose.transform_point(&q));
        let mut g = ModuleGeometry {
            chirality: spec.chirality,
            bottom_joints: bottom,
            top_joints: top,
            rest_pose,
            plate_offset,
            plate_circumradius,
            tube_stiffness,
            vertical_lengths: [0.0; 3],
            diagonal_rest_lengths: [0.0; 3],
            top_sides: [0.0; 3],
            bottom_plate_vertices: radial(&bottom, plate_circumradius),
            top_plate_vertices: radial(&top, plate_circumradius),
        };
        for i in 0..3 {
            g.vertical_lengths[i] = (top_world[i] - bottom[i]).norm();
            let (pb, qt) = g.diagonal_ends(i);
            g.diagonal_rest_lengths[i] = (top_world[qt] - bottom[pb]).norm();
            g.top_sides[i] = (top[(i + 1) % 3] - top[i]).norm();
        }
        for i in 0..3 {
            if g.vertical_lengths[i] < 1e-6 || g.diagonal_rest_lengths[i] < 1e-6 {
                return Err(OrigamiError::ImpossibleGeometry(format!(
                    "link {i} has zero length at rest (a joint of the top plate sits on the bottom plate's joint)"
                )));
            }
            // The top joint must sit off the line through its two bottom joints, or its facet
            // has no rotation axis (Eq. 2.6).
            let j = i;
            let (pa, pk) = (bottom[j], bottom[g.diagonal_bottom_of_top(j)]);
            let u = (pk - pa).normalize();
            let w = top_world[j] - pa;
            if (w - u * w.dot(&u)).norm() < 1e-6 * scale {
                return Err(OrigamiError::ImpossibleGeometry(format!(
                    "top joint {j} lies on the line through its bottom joints"
                )));
            }
        }
        let rest_normal = rest_pose.normal();
        if rest_normal.z <= 0.0 || rest_translation.z <= 0.0 {
            return Err(OrigamiError::ImpossibleGeometry(
                "the top plate must sit above the bottom plate at rest".into(),
            ));
        }
        Ok(g)
    }

    /// Handedness.
    pub fn chirality(&self) -> Chirality {
        self.chirality
    }
    /// Bottom joint centres in the base frame, m.
    pub fn bottom_joints(&self) -> &[Vector3<f64>; 3] {
        &self.bottom_joints
    }
    /// Top joint centres in the top plate's frame, m.
    pub fn top_joints(&self) -> &[Vector3<f64>; 3] {
        &self.top_joints
    }
    /// `T_m` at rest.
    pub fn rest_pose(&self) -> &Pose {
        &self.rest_pose
    }
    /// Plate offset `T_b = T_t` (Eq. 2.12), m.
    pub fn plate_offset(&self) -> f64 {
        self.plate_offset
    }
    /// Plate circumradius, m.
    pub fn plate_circumradius(&self) -> f64 {
        self.plate_circumradius
    }
    /// Tube bending stiffness, N·m/rad.
    pub fn tube_stiffness(&self) -> f64 {
        self.tube_stiffness
    }
    /// Sets the tube bending stiffness, N·m/rad.
    pub fn try_with_tube_stiffness(mut self, tube_stiffness: f64) -> Result<Self> {
        self.tube_stiffness = non_negative("tube_stiffness", tube_stiffness)?;
        Ok(self)
    }
    /// Vertical link lengths `a_i`, m.
    pub fn vertical_lengths(&self) -> &[f64; 3] {
        &self.vertical_lengths
    }
    /// Rest lengths `b_ini` of the diagonals, m.
    pub fn diagonal_rest_lengths(&self) -> &[f64; 3] {
        &self.diagonal_rest_lengths
    }
    /// Side lengths of the top joint triangle (`|Q_i Q_{i+1}|`, Eq. 2.7), m.
    pub fn top_sides(&self) -> &[f64; 3] {
        &self.top_sides
    }
    /// Plate vertices (radial projections of the joints onto the circumcircle) of the bottom
    /// plate in the base frame, m.
    pub fn bottom_plate_vertices(&self) -> &[Vector3<f64>; 3] {
        &self.bottom_plate_vertices
    }
    /// Plate vertices of the top plate in its own frame, m.
    pub fn top_plate_vertices(&self) -> &[Vector3<f64>; 3] {
        &self.top_plate_vertices
    }
    /// `(bottom joint, top joint)` of diagonal `i`.
    pub fn diagonal_ends(&self, i: usize) -> (usize, usize) {
        match self.chirality {
            Chirality::Ccw => ((i + 1) % 3, i),
            Chirality::Cw => (i, (i + 1) % 3),
        }
    }
    /// The diagonal that ends at top joint `j`.
    pub fn diagonal_of_top(&self, j: usize) -> usize {
        match self.chirality {
            Chirality::Ccw => j,
            Chirality::Cw => (j + 2) % 3,
        }
    }
    /// The bottom joint of the diagonal that ends at top joint `j`.
    pub fn diagonal_bottom_of_top(&self, j: usize) -> usize {
        self.diagonal_ends(self.diagonal_of_top(j)).0
    }
    /// Rest height of the joint planes (`d_z` of `T_m` at rest), m.
    pub fn rest_height(&self) -> f64 {
        self.rest_pose.translation.z
    }
    /// The same module mirrored through the base frame's x-z plane (y -> -y): a CW module
    /// becomes CCW and vice versa. Joints 0 and 1 swap, so diagonal 0 stays 0 and diagonals 1
    /// and 2 swap (see [`mirror_diagonal_index`]).
    pub fn try_mirrored(&self) -> Result<Self> {
        let m = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
        let flip = |p: &Vector3<f64>| [p.x, -p.y, p.z];
        let perm = [1, 0, 2];
        let rest_rotation = m * self.rest_pose.rotation * m;
        let spec = ModuleGeometrySpec {
            chirality: self.chirality.mirrored(),
            bottom_joints: perm.map(|i| flip(&self.bottom_joints[i])),
            top_joints: perm.map(|i| flip(&self.top_joints[i])),
            rest_rotation_xyz: crate::pose::euler_xyz(&rest_rotation),
            rest_translation: flip(&self.rest_pose.translation),
            plate_offset: self.plate_offset,
            plate_circumradius: self.plate_circumradius,
            tube_stiffness: self.tube_stiffness,
        };
        Self::try_new(&spec)
    }
}

/// Index of the diagonal that diagonal `i` becomes under [`ModuleGeometry::try_mirrored`].
pub fn mirror_diagonal_index(i: usize) -> usize {
    [0, 2, 1][i % 3]
}

fn radial(points: &[Vector3<f64>; 3], radius: f64) -> [Vector3<f64>; 3] {
    let centre = (points[0] + points[1] + points[2]) / 3.0;
    points.map(|p| {
        let mut v = p - centre;
        v.z = 0.0;
        let n = v.norm();
        if n > 0.0 { centre + v * (radius / n) } else { p }
    })
}

/// `Rz(angle)` applied to a point, used by the presets and tests.
pub fn turn_z(angle: f64, p: &Vector3<f64>) -> Vector3<f64> {
    rot_z(angle) * p
}
