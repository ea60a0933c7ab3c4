//! The stack file: a stack of modules (bottom to top), the masses of their parts and the
//! obstacles around them, as TOML in the file's units (mm, rad, kg, N·m/rad). It is parsed
//! and checked here once ([`StackFile::from_toml`]) and converted to SI through
//! `reconf_units`; every error is an [`OrigamiError::StackFile`] that names the key and its
//! unit. The CLI reads it from `--stack`; the Python bridge reads its obstacles from dicts
//! with the same keys ([`ObstacleEntry`] is `serde`).
//!
//! ```toml
//! preset = "table21"            # or "literal"; per module or for the whole file
//!
//! [[modules]]
//! chirality = "CW"              # CW or CCW, any case
//! top_frame = "attached"        # or "aligned"
//! bottom_joints_mm = [[11, 0, 0], [-5.5, 9.5, 0], [-5.5, -9.5, 0]]
//! k_tube_nm_per_rad = 0.05
//! plate_mass_kg = 0.01          # simulate only
//!
//! [[obstacles]]
//! kind = "plane"                # plane: point_mm, normal (towards the free side)
//! point_mm = [-25, 0, 0]        # box: centre_mm, half_extents_mm, euler_xyz_rad
//! normal = [1, 0, 0]            # cylinder: centre_mm, radius_mm, half_height_mm, euler_xyz_rad
//! ```
//!
//! Module keys: `chirality`, `preset`, `top_frame`, `bottom_joints_mm`, `top_joints_mm`,
//! `initial_top_rotation_xyz_rad`, `initial_top_translation_mm`, `plate_offset_mm`,
//! `plate_circumradius_mm`, `k_tube_nm_per_rad`, `plate_mass_kg`, `link_mass_kg`; unknown
//! keys are refused by name. The geometry's bounds (joints within 1000 mm, stiffness up to
//! 1000 N·m/rad) are [`ModuleGeometry::try_new`]'s, the obstacles' (positive extents, a
//! non-zero normal) the collision test's.

use reconf_units::{mm_to_m, mm3_to_m};
use serde::{Deserialize, Serialize};

use crate::collision::Obstacle;
use crate::error::{OrigamiError, Result};
use crate::geometry::{Chirality, ModuleGeometry, ModuleGeometrySpec, TopFrame};

/// Geometry preset of a module without explicit joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// [`ModuleGeometrySpec::table21`]: the point-joint model that reproduces Table 2.1.
    #[default]
    Table21,
    /// [`ModuleGeometrySpec::literal`]: the printed dimensions as a literal truss.
    Literal,
}

impl Preset {
    /// The preset by its file name: `table21` or `literal`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "table21" => Ok(Preset::Table21),
            "literal" => Ok(Preset::Literal),
            other => Err(stack_error(format!("preset must be `table21` or `literal`, got `{other}`"))),
        }
    }

    /// The module of this preset.
    pub fn spec(self, chirality: Chirality, top_frame: TopFrame) -> ModuleGeometrySpec {
        match self {
            Preset::Table21 => ModuleGeometrySpec::table21(chirality, top_frame),
            Preset::Literal => ModuleGeometrySpec::literal(chirality, top_frame),
        }
    }
}

/// `CW` or `CCW` (any case, surrounding blanks ignored).
pub fn parse_chirality(text: &str) -> Result<Chirality> {
    match text.trim().to_ascii_uppercase().as_str() {
        "CW" => Ok(Chirality::Cw),
        "CCW" => Ok(Chirality::Ccw),
        other => Err(stack_error(format!("chirality must be CW or CCW, got `{other}`"))),
    }
}

/// Preset modules of the given chiralities, bottom to top, with `k_tube_nm_per_rad` (N·m/rad)
/// where given and the preset's tube stiffness otherwise.
pub fn preset_specs(
    chiralities: &[Chirality],
    preset: Preset,
    k_tube_nm_per_rad: Option<f64>,
) -> Vec<ModuleGeometrySpec> {
    chiralities
        .iter()
        .map(|&ch| {
            let mut spec = preset.spec(ch, TopFrame::default());
            if let Some(k) = k_tube_nm_per_rad {
                spec.tube_stiffness = k;
            }
            spec
        })
        .collect()
}

/// `n` chiralities alternating from the bottom: CW, CCW, CW, ...
pub fn alternating(n: usize) -> Vec<Chirality> {
    (0..n).map(|m| if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw }).collect()
}

/// What applies where the stack file says nothing (the CLI's `--preset` and
/// `--k-tube-nm-per-rad`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StackDefaults {
    /// Preset of modules that name none (when the file names none either).
    pub preset: Preset,
    /// Tube stiffness of modules that give none, N·m/rad (`None`: the preset's).
    pub k_tube_nm_per_rad: Option<f64>,
}

/// The whole stack file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StackFile {
    /// Preset of the modules that name none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// One `[[modules]]` table per module, bottom to top (at least one).
    pub modules: Vec<ModuleEntry>,
    /// `[[obstacles]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<ObstacleEntry>,
}

/// One `[[modules]]` table: a preset module, with any of its values replaced (mm, rad).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModuleEntry {
    /// `CW` or `CCW`.
    pub chirality: String,
    /// Preset of this module (over the file's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// `attached` (default) or `aligned`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_frame: Option<String>,
    /// Bottom joint centres, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bottom_joints_mm: Option<[[f64; 3]; 3]>,
    /// Top joint centres in the top plate's frame, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_joints_mm: Option<[[f64; 3]; 3]>,
    /// Rest orientation of the top plate, X-Y-Z Euler angles, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_top_rotation_xyz_rad: Option<[f64; 3]>,
    /// Rest position of the top plate, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_top_translation_mm: Option<[f64; 3]>,
    /// Plate thickness from outer surface to joint plane, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plate_offset_mm: Option<f64>,
    /// Circumradius of the triangular plates, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plate_circumradius_mm: Option<f64>,
    /// Tube stiffness, N·m/rad (over the defaults').
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_tube_nm_per_rad: Option<f64>,
    /// Mass of each plate, kg (the simulation only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plate_mass_kg: Option<f64>,
    /// Mass of each link, kg (the simulation only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_mass_kg: Option<f64>,
}

/// One obstacle, as a stack file's `[[obstacles]]` table or a Python dict (mm, rad):
/// `kind = "plane"` with `point_mm` and `normal` (towards the free side), `kind = "box"`
/// with `centre_mm`, `half_extents_mm` and optional `euler_xyz_rad`, or `kind = "cylinder"`
/// with `centre_mm`, `radius_mm`, `half_height_mm` and optional `euler_xyz_rad` (axis along z
/// before the rotation). Keys of another kind are ignored.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleEntry {
    /// `plane`, `box` or `cylinder`.
    pub kind: String,
    /// A point on the plane, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point_mm: Option<[f64; 3]>,
    /// The plane's normal, towards the free side (need not be unit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<[f64; 3]>,
    /// Centre of a box or cylinder, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_mm: Option<[f64; 3]>,
    /// Half extents of a box, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_extents_mm: Option<[f64; 3]>,
    /// Orientation of a box or cylinder, X-Y-Z Euler angles, rad (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub euler_xyz_rad: Option<[f64; 3]>,
    /// Radius of a cylinder, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_mm: Option<f64>,
    /// Half the length of a cylinder along its axis, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_height_mm: Option<f64>,
}

fn stack_error(message: String) -> OrigamiError {
    OrigamiError::StackFile(message)
}

impl StackFile {
    /// Reads and checks a stack file (TOML); unknown keys are refused by name.
    pub fn from_toml(text: &str) -> Result<Self> {
        let file: StackFile = toml::from_str(text).map_err(|e| stack_error(e.to_string()))?;
        file.validate()?;
        Ok(file)
    }

    /// Checks what the file alone decides: at least one module, each module's chirality, top
    /// frame and masses, each obstacle's kind and keys.
    pub fn validate(&self) -> Result<()> {
        if self.modules.is_empty() {
            return Err(stack_error("no [[modules]]".into()));
        }
        for (i, m) in self.modules.iter().enumerate() {
            m.validate().map_err(|e| stack_error(format!("[[modules]] {}: {e}", i + 1)))?;
        }
        for o in &self.obstacles {
            o.to_obstacle()?;
        }
        Ok(())
    }

    /// The modules' geometry specifications, bottom to top, in SI.
    pub fn specs(&self, defaults: StackDefaults) -> Result<Vec<ModuleGeometrySpec>> {
        let defaults = StackDefaults { preset: self.preset.unwrap_or(defaults.preset), ..defaults };
        self.modules.iter().map(|m| m.spec(defaults)).collect()
    }

    /// The modules, bottom to top (their geometry checked by [`ModuleGeometry::try_new`]).
    pub fn geometries(&self, defaults: StackDefaults) -> Result<Vec<ModuleGeometry>> {
        self.specs(defaults)?.iter().map(ModuleGeometry::try_new).collect()
    }

    /// The obstacles in SI.
    pub fn obstacles(&self) -> Result<Vec<Obstacle>> {
        self.obstacles.iter().map(ObstacleEntry::to_obstacle).collect()
    }

    /// Per module, bottom to top: `(plate_mass_kg, link_mass_kg)` where the file gives them.
    pub fn masses(&self) -> Vec<(Option<f64>, Option<f64>)> {
        self.modules.iter().map(|m| (m.plate_mass_kg, m.link_mass_kg)).collect()
    }
}

fn mass(key: &str, value: Option<f64>, smallest_allowed_zero: bool) -> Result<()> {
    match value {
        Some(v) if !(v.is_finite() && (v > 0.0 || smallest_allowed_zero && v == 0.0)) => {
            let bound = if smallest_allowed_zero { ">= 0" } else { "> 0" };
            Err(stack_error(format!("`{key}` (kg) = {v}: must be finite and {bound} kg")))
        }
        _ => Ok(()),
    }
}

impl ModuleEntry {
    /// The module's chirality.
    pub fn chirality(&self) -> Result<Chirality> {
        parse_chirality(&self.chirality)
    }

    /// The module's top frame: `attached` (default) or `aligned`.
    pub fn top_frame(&self) -> Result<TopFrame> {
        match self.top_frame.as_deref() {
            None | Some("attached") => Ok(TopFrame::AttachedToJoints),
            Some("aligned") => Ok(TopFrame::AlignedAtRest),
            Some(other) => Err(stack_error(format!("top_frame must be attached or aligned, got `{other}`"))),
        }
    }

    fn validate(&self) -> Result<()> {
        self.chirality()?;
        self.top_frame()?;
        mass("plate_mass_kg", self.plate_mass_kg, false)?;
        mass("link_mass_kg", self.link_mass_kg, true)
    }

    /// The module's geometry specification in SI: its preset (or `defaults.preset`) with the
    /// values the entry gives.
    pub fn spec(&self, defaults: StackDefaults) -> Result<ModuleGeometrySpec> {
        let mut spec = self.preset.unwrap_or(defaults.preset).spec(self.chirality()?, self.top_frame()?);
        if let Some(p) = self.bottom_joints_mm {
            spec.bottom_joints = p.map(mm3_to_m);
        }
        if let Some(p) = self.top_joints_mm {
            spec.top_joints = p.map(mm3_to_m);
        }
        if let Some(r) = self.initial_top_rotation_xyz_rad {
            spec.rest_rotation_xyz = r;
        }
        if let Some(t) = self.initial_top_translation_mm {
            spec.rest_translation = mm3_to_m(t);
        }
        if let Some(v) = self.plate_offset_mm {
            spec.plate_offset = mm_to_m(v);
        }
        if let Some(v) = self.plate_circumradius_mm {
            spec.plate_circumradius = mm_to_m(v);
        }
        if let Some(v) = self.k_tube_nm_per_rad.or(defaults.k_tube_nm_per_rad) {
            spec.tube_stiffness = v;
        }
        Ok(spec)
    }
}

impl ObstacleEntry {
    /// The obstacle in SI; a missing key is an error that names it and its unit.
    pub fn to_obstacle(&self) -> Result<Obstacle> {
        let kind = self.kind.as_str();
        let need3 = |v: Option<[f64; 3]>, key: &str, unit: &str| {
            v.ok_or_else(|| stack_error(format!("obstacle `{kind}` needs `{key}` ({unit})")))
        };
        let need = |v: Option<f64>, key: &str| {
            v.map(mm_to_m).ok_or_else(|| stack_error(format!("obstacle `{kind}` needs `{key}` (mm)")))
        };
        let euler_xyz = self.euler_xyz_rad.unwrap_or([0.0; 3]);
        match kind {
            "plane" => Ok(Obstacle::Plane {
                point: mm3_to_m(need3(self.point_mm, "point_mm", "mm")?),
                normal: need3(self.normal, "normal", "a direction")?,
            }),
            "box" => Ok(Obstacle::Cuboid {
                centre: mm3_to_m(need3(self.centre_mm, "centre_mm", "mm")?),
                half_extents: mm3_to_m(need3(self.half_extents_mm, "half_extents_mm", "mm")?),
                euler_xyz,
            }),
            "cylinder" => Ok(Obstacle::Cylinder {
                centre: mm3_to_m(need3(self.centre_mm, "centre_mm", "mm")?),
                radius: need(self.radius_mm, "radius_mm")?,
                half_height: need(self.half_height_mm, "half_height_mm")?,
                euler_xyz,
            }),
            other => Err(stack_error(format!("obstacle kind must be `plane`, `box` or `cylinder`, got `{other}`"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        match StackFile::from_toml(text) {
            Err(OrigamiError::StackFile(message)) => message,
            other => panic!("expected a stack-file error, got {other:?}"),
        }
    }

    #[test]
    fn a_full_file_converts_to_si() {
        let file = StackFile::from_toml(
            "preset = \"literal\"\n\
             [[modules]]\nchirality = \" cw \"\nplate_offset_mm = 5\nk_tube_nm_per_rad = 0.1\nplate_mass_kg = 0.02\n\
             [[modules]]\nchirality = \"CCW\"\npreset = \"table21\"\ntop_frame = \"aligned\"\n\
             initial_top_translation_mm = [0, 0, 40]\nlink_mass_kg = 0\n\
             [[obstacles]]\nkind = \"cylinder\"\ncentre_mm = [-30, 0, 100]\nradius_mm = 10\nhalf_height_mm = 30\n",
        )
        .expect("valid file");
        let specs = file.specs(StackDefaults { preset: Preset::Table21, k_tube_nm_per_rad: Some(0.3) }).expect("specs");
        let literal = ModuleGeometrySpec::literal(Chirality::Cw, TopFrame::AttachedToJoints);
        assert_eq!(specs[0].bottom_joints, literal.bottom_joints, "the file's preset wins over the default");
        assert_eq!((specs[0].plate_offset, specs[0].tube_stiffness), (0.005, 0.1));
        let table21 = ModuleGeometrySpec::table21(Chirality::Ccw, TopFrame::AlignedAtRest);
        assert_eq!(specs[1].top_joints, table21.top_joints);
        assert_eq!((specs[1].rest_translation, specs[1].tube_stiffness), ([0.0, 0.0, 0.04], 0.3));
        assert_eq!(file.masses(), vec![(Some(0.02), None), (None, Some(0.0))]);
        let [Obstacle::Cylinder { centre, radius, half_height, euler_xyz }] = file.obstacles().expect("obstacles")[..]
        else {
            panic!("one cylinder");
        };
        assert_eq!((centre, radius, half_height, euler_xyz), ([-0.03, 0.0, 0.1], 0.01, 0.03, [0.0; 3]));
        assert_eq!(file.geometries(StackDefaults::default()).expect("buildable").len(), 2);
    }

    #[test]
    fn errors_name_the_key_and_its_unit() {
        assert!(err("[[modules]]\nchirality = \"XY\"\n").contains("chirality must be CW or CCW, got `XY`"));
        assert!(err("[[modules]]\nchirality = \"CW\"\ntop_frame = \"up\"\n").contains("top_frame"));
        assert!(err("[[modules]]\nchirality = \"CW\"\nplate_mass_kg = -1\n").contains("`plate_mass_kg` (kg) = -1"));
        assert!(err("[[modules]]\nchirality = \"CW\"\nlink_mass_kg = nan\n").contains("link_mass_kg"));
        assert!(err("[[modules]]\nchirality = \"CW\"\ncolour = 1\n").contains("colour"));
        assert!(err("modules = []\n").contains("no [[modules]]"));
        let obstacle = |o: &str| err(&format!("[[modules]]\nchirality = \"CW\"\n[[obstacles]]\n{o}"));
        assert!(obstacle("kind = \"sphere\"\n").contains("got `sphere`"));
        assert!(obstacle("kind = \"box\"\ncentre_mm = [0, 0, 0]\n").contains("`half_extents_mm` (mm)"));
        assert!(obstacle("kind = \"cylinder\"\ncentre_mm = [0, 0, 0]\n").contains("`radius_mm` (mm)"));
        assert!(obstacle("kind = \"plane\"\npoint_mm = [0, 0]\n").contains("length 3"));
    }

    #[test]
    fn obstacle_dicts_read_as_json_and_keep_keys_of_other_kinds() {
        let wall: ObstacleEntry =
            serde_json::from_str(r#"{"kind": "plane", "point_mm": [-25, 0, 0], "normal": [1, 0, 0], "radius_mm": 3}"#)
                .expect("entry");
        assert_eq!(wall.to_obstacle(), Ok(Obstacle::Plane { point: [-0.025, 0.0, 0.0], normal: [1.0, 0.0, 0.0] }));
        assert!(serde_json::from_str::<ObstacleEntry>(r#"{"point_mm": [0, 0, 0]}"#).is_err(), "kind is required");
        let back: ObstacleEntry = serde_json::from_value(serde_json::to_value(&wall).expect("json")).expect("entry");
        assert_eq!(back, wall);
    }

    #[test]
    fn presets_and_chiralities_by_name() {
        assert_eq!(Preset::from_name("literal"), Ok(Preset::Literal));
        assert!(Preset::from_name("Table21").is_err());
        assert_eq!(parse_chirality("ccw"), Ok(Chirality::Ccw));
        assert_eq!(alternating(3), vec![Chirality::Cw, Chirality::Ccw, Chirality::Cw]);
        let specs = preset_specs(&alternating(2), Preset::Table21, Some(0.2));
        assert_eq!(specs[1].chirality, Chirality::Ccw);
        assert_eq!(specs[1].tube_stiffness, 0.2);
    }
}
