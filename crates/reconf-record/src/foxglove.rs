//! The Foxglove messages a recording writes, serialised to the field layout of the published
//! JSON schemas (`schemas/foxglove/`, from `@foxglove/schemas` 2.1.0; see its `SOURCE.md`).
//! The schema text written into each file is that published text, byte for byte; the tests
//! validate every message against it.

use serde::Serialize;

use crate::writer::Schema;

/// `foxglove.FrameTransform`.
pub const FRAME_TRANSFORM: Schema =
    Schema { name: "foxglove.FrameTransform", json_schema: include_str!("../schemas/foxglove/FrameTransform.json") };
/// `foxglove.SceneUpdate`.
pub const SCENE_UPDATE: Schema =
    Schema { name: "foxglove.SceneUpdate", json_schema: include_str!("../schemas/foxglove/SceneUpdate.json") };
/// `foxglove.Log`.
pub const LOG: Schema = Schema { name: "foxglove.Log", json_schema: include_str!("../schemas/foxglove/Log.json") };

/// `time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, 0..1e9.
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds.
    pub fn from_ns(ns: u64) -> Self {
        Self { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
    }
}

/// `duration`: seconds and nanoseconds (0 = forever, for a scene entity's lifetime).
pub type Duration = Time;

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Vector3 {
    /// From a nalgebra vector.
    pub fn of(v: &nalgebra::Vector3<f64>) -> Self {
        Self { x: v.x, y: v.y, z: v.z }
    }
    /// From an array.
    pub fn from_array(v: [f64; 3]) -> Self {
        Self { x: v[0], y: v[1], z: v[2] }
    }
}

/// `foxglove.Point3`.
pub type Point3 = Vector3;

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Quaternion = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };

    /// From a proper rotation matrix (closed form; the models' rotations are orthonormal to
    /// rounding).
    pub fn of(r: &nalgebra::Matrix3<f64>) -> Self {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
        Self { x: q.i, y: q.j, z: q.k, w: q.w }
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// From a reconf pose.
    pub fn of(p: &reconf_origami::Pose) -> Self {
        Self { position: Vector3::of(&p.translation), orientation: Quaternion::of(&p.rotation) }
    }
}

/// `foxglove.Color` (components 0..1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

impl Color {
    /// From components.
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform<'a> {
    /// Time of the transform.
    pub timestamp: Time,
    /// Parent frame.
    pub parent_frame_id: &'a str,
    /// Child frame.
    pub child_frame_id: &'a str,
    /// Child origin in the parent, m.
    pub translation: Vector3,
    /// Child orientation in the parent.
    pub rotation: Quaternion,
}

/// `foxglove.LinePrimitive` (`type`: 0 strip, 1 loop, 2 list).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    /// Line type.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Thickness, m (or pixels when scale invariant).
    pub thickness: f64,
    /// Thickness in screen pixels.
    pub scale_invariant: bool,
    /// Points.
    pub points: Vec<Point3>,
    /// Colour.
    pub color: Color,
    /// Per-point colours (empty: `color`).
    pub colors: Vec<Color>,
    /// Point indices (empty: all in order).
    pub indices: Vec<u32>,
}

/// `foxglove.TriangleListPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriangleListPrimitive {
    /// Origin of the points.
    pub pose: Pose,
    /// Vertices, three per triangle.
    pub points: Vec<Point3>,
    /// Colour.
    pub color: Color,
    /// Per-vertex colours.
    pub colors: Vec<Color>,
    /// Indices.
    pub indices: Vec<u32>,
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Edge lengths, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.SpherePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpherePrimitive {
    /// Centre.
    pub pose: Pose,
    /// Diameters along the axes, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.CylinderPrimitive` (axis along its z).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Bounding box, m.
    pub size: Vector3,
    /// Bottom radius scale.
    pub bottom_scale: f64,
    /// Top radius scale.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    /// Position.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size.
    pub font_size: f64,
    /// Size in screen pixels.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// Text.
    pub text: String,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.SceneEntity` (the primitive kinds reconf draws; arrows and models stay empty).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    /// Time.
    pub timestamp: Time,
    /// Frame the primitives are in.
    pub frame_id: String,
    /// Identifier (an entity with the same id replaces the previous one).
    pub id: String,
    /// How long the entity stays (0: until replaced or deleted).
    pub lifetime: Duration,
    /// Follow the frame as it moves (rather than staying where it was drawn).
    pub frame_locked: bool,
    /// Key-value metadata.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows (unused).
    pub arrows: [(); 0],
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres.
    pub spheres: Vec<SpherePrimitive>,
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models (unused).
    pub models: [(); 0],
}

impl SceneEntity {
    /// An empty entity in `frame_id`.
    pub fn new(timestamp: Time, frame_id: &str, id: &str, frame_locked: bool) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.to_string(),
            id: id.to_string(),
            lifetime: Duration::default(),
            frame_locked,
            metadata: Vec::new(),
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: [],
        }
    }
}

/// `foxglove.SceneEntityDeletion` (`type`: 0 matching id, 1 all).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    /// Time.
    pub timestamp: Time,
    /// Kind.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Id for kind 0.
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SceneUpdate {
    /// Entities to delete first.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.LogLevel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Debug.
    Debug = 1,
    /// Info.
    Info = 2,
    /// Warning.
    Warning = 3,
    /// Error.
    Error = 4,
    /// Fatal.
    Fatal = 5,
}

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Log<'a> {
    /// Time.
    pub timestamp: Time,
    /// Level (a `foxglove.LogLevel` value).
    pub level: u8,
    /// Text.
    pub message: &'a str,
    /// Who logged it.
    pub name: &'a str,
    /// Source file (empty).
    pub file: &'a str,
    /// Source line (0).
    pub line: u32,
}

impl<'a> Log<'a> {
    /// A log line from `name`.
    pub fn new(t_ns: u64, level: Level, name: &'a str, message: &'a str) -> Self {
        Self { timestamp: Time::from_ns(t_ns), level: level as u8, message, name, file: "", line: 0 }
    }
}
