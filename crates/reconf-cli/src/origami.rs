//! The origami stack at the command line (chapters 2 and 4), shared by `solve-shape`,
//! `enumerate-shapes`, `simulate` and `design-reach`: where the stack comes from (`--stack`
//! or preset modules), which tendons pull it, and a module's JSON. The stack file itself is
//! `reconf_origami::stack`'s. Millimetres and radians here (as in Table 2.1); the library is SI.

use std::cell::OnceCell;
use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use reconf_origami::collision::Obstacle;
use reconf_origami::stack::{self, StackDefaults, StackFile, alternating, preset_specs};
use reconf_origami::{Chirality, ModuleGeometry, ModuleResult};
use reconf_units::M_PER_MM;
use serde_json::{Value, json};

use crate::errors::{file_error, invalid, lib_error, read_input};
use crate::output::r6;

/// Which tendon model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TendonKind {
    /// One tendon through the plate centres (chapter 2), binary SVJs (`--soft`).
    Center,
    /// Three tension-only tendons along the diagonals (section 4.2.1), `--stiffness`.
    Three,
}

/// Geometry preset of modules without explicit joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Default)]
pub enum Preset {
    /// Point-joint model that reproduces Table 2.1 (22 mm joint circle, 38.5 mm spacing).
    #[default]
    Table21,
    /// The printed dimensions as a literal truss (45 mm plates, 38.5 / 48.5 mm links).
    Literal,
}

impl From<Preset> for stack::Preset {
    fn from(p: Preset) -> Self {
        match p {
            Preset::Table21 => stack::Preset::Table21,
            Preset::Literal => stack::Preset::Literal,
        }
    }
}

/// Where the module stack comes from.
#[derive(Debug, Clone, Args)]
pub struct StackArgs {
    /// Stack file: TOML with one `[[modules]]` table per module, bottom to top.
    #[arg(long, value_name = "FILE.toml")]
    pub stack: Option<PathBuf>,
    /// Without `--stack`: number of preset modules (alternating CW, CCW from the bottom).
    #[arg(long, value_name = "N")]
    pub modules: Option<usize>,
    /// Without `--stack`: chirality of each module, e.g. `CW,CCW` (overrides the alternation).
    #[arg(long, value_name = "CW|CCW,...", value_delimiter = ',')]
    pub chirality: Vec<String>,
    /// Geometry preset for modules without explicit joints.
    #[arg(long, value_enum, default_value = "table21")]
    pub preset: Preset,
    /// Tube stiffness for preset modules, N·m/rad (default 0.05; at most 1000).
    #[arg(allow_hyphen_values = true, long, value_name = "NM_PER_RAD")]
    pub k_tube_nm_per_rad: Option<f64>,
    /// The stack file, read and checked on first use.
    #[arg(skip)]
    file: OnceCell<StackFile>,
}

impl StackArgs {
    /// The stack file (`None` without `--stack`), read once.
    fn file(&self) -> Result<Option<&StackFile>> {
        let Some(path) = &self.stack else { return Ok(None) };
        if let Some(file) = self.file.get() {
            return Ok(Some(file));
        }
        let file = StackFile::from_toml(&read_input(path, "stack file")?).map_err(|e| file_error(path, e))?;
        Ok(Some(self.file.get_or_init(|| file)))
    }

    fn defaults(&self) -> StackDefaults {
        StackDefaults { preset: self.preset.into(), k_tube_nm_per_rad: self.k_tube_nm_per_rad }
    }

    /// Per-module `(plate_mass_kg, link_mass_kg)` overrides of the stack file (none given:
    /// `None`s; without a stack file: an empty list).
    pub(crate) fn masses(&self) -> Result<Vec<(Option<f64>, Option<f64>)>> {
        Ok(self.file()?.map(StackFile::masses).unwrap_or_default())
    }

    /// The stack file's `[[obstacles]]` (none without a stack file).
    pub(crate) fn obstacles(&self) -> Result<Vec<Obstacle>> {
        self.file()?.map_or(Ok(Vec::new()), |f| f.obstacles().map_err(lib_error))
    }

    /// The modules, bottom to top.
    pub(crate) fn build(&self) -> Result<Vec<ModuleGeometry>> {
        let specs = match self.file()? {
            Some(file) => file.specs(self.defaults()).map_err(lib_error)?,
            None => preset_specs(&self.chiralities()?, self.defaults().preset, self.k_tube_nm_per_rad),
        };
        specs.iter().map(|s| ModuleGeometry::try_new(s).map_err(lib_error)).collect()
    }

    /// Without a stack file: `--chirality`, or `--modules` alternating from CW.
    fn chiralities(&self) -> Result<Vec<Chirality>> {
        let n = self.modules.unwrap_or(if self.chirality.is_empty() { 1 } else { self.chirality.len() });
        if n == 0 {
            return Err(invalid("--modules must be at least 1"));
        }
        if self.chirality.is_empty() {
            return Ok(alternating(n));
        }
        if self.chirality.len() != n {
            return Err(invalid(format!("--chirality has {} entries for {n} modules", self.chirality.len())));
        }
        self.chirality.iter().map(|c| stack::parse_chirality(c).map_err(lib_error)).collect()
    }
}

/// One module of a solved stack in interface units (mm, rad), as `solve-shape` and
/// `simulate` print it.
pub(crate) fn module_json(m: &ModuleResult) -> Value {
    let top_position: [f64; 3] = [0, 1, 2].map(|k| r6(m.top_in_base.translation[k] / M_PER_MM));
    let top_normal: [f64; 3] = [0, 1, 2].map(|k| r6(m.top_in_base.rotation[(k, 2)]));
    json!({
        "euler_xyz_rad": m.euler_xyz.map(r6),
        "d_mm": m.d.map(|v| r6(v / M_PER_MM)),
        "diagonals_mm": m.diagonals.map(|v| r6(v / M_PER_MM)),
        "top_position_mm": top_position,
        "top_normal": top_normal,
    })
}
