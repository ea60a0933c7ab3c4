//! Subcommands for the origami modules (chapters 2 and 4): `solve-shape` and
//! `enumerate-shapes`. Millimetres and radians here (as in Table 2.1); the library is SI.

use std::fmt::Write as _;
use std::io::BufRead as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use reconf_origami::central::{CentralTendonSolver, DEFAULT_SOFT_STIFFNESS, FinalShapeTable, SvjStates, THESIS_STEP};
use reconf_origami::collision::{DEFAULT_LINK_RADIUS, Obstacle, Part, part_distances};
use reconf_origami::geometry::MM;
use reconf_origami::{
    Blocked, Chirality, Convergence, Method, ModuleGeometry, ModuleGeometrySpec, ModuleResult, ModuleShape,
    OrigamiError, ThreeTendonSolver, TopFrame,
};
use serde::Deserialize;
use serde_json::{Value, json};

use crate::output::{Format, infeasible, invalid, print};

/// Which tendon model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TendonKind {
    /// One tendon through the plate centres (chapter 2), binary SVJs (`--soft`).
    Center,
    /// Three tension-only tendons along the diagonals (section 4.2.1), `--stiffness`.
    Three,
}

/// Geometry preset of modules without explicit joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Point-joint model that reproduces Table 2.1 (22 mm joint circle, 38.5 mm spacing).
    #[default]
    Table21,
    /// The printed dimensions as a literal truss (45 mm plates, 38.5 / 48.5 mm links).
    Literal,
}

/// Solution method for three tendons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Exact separable solution when every tube stiffness is zero, else SQP.
    Auto,
    /// Clarabel-based SQP.
    Sqp,
    /// Exact separable solution (needs `k_tube_nm_per_rad = 0`).
    Separable,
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
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StackFile {
    #[serde(default)]
    preset: Option<Preset>,
    modules: Vec<ModuleEntry>,
    #[serde(default)]
    obstacles: Vec<ObstacleEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModuleEntry {
    chirality: String,
    #[serde(default)]
    preset: Option<Preset>,
    #[serde(default)]
    top_frame: Option<String>,
    #[serde(default)]
    bottom_joints_mm: Option<[[f64; 3]; 3]>,
    #[serde(default)]
    top_joints_mm: Option<[[f64; 3]; 3]>,
    #[serde(default)]
    initial_top_rotation_xyz_rad: Option<[f64; 3]>,
    #[serde(default)]
    initial_top_translation_mm: Option<[f64; 3]>,
    #[serde(default)]
    plate_offset_mm: Option<f64>,
    #[serde(default)]
    plate_circumradius_mm: Option<f64>,
    #[serde(default)]
    k_tube_nm_per_rad: Option<f64>,
    /// Mass of each plate, kg (`simulate` only).
    #[serde(default)]
    plate_mass_kg: Option<f64>,
    /// Mass of each link, kg (`simulate` only).
    #[serde(default)]
    link_mass_kg: Option<f64>,
}

/// `[[obstacles]]` in a stack file: `kind = "plane"` with `point_mm` and `normal` (towards
/// the free side), `kind = "box"` with `centre_mm`, `half_extents_mm` and optional
/// `euler_xyz_rad`, or `kind = "cylinder"` with `centre_mm`, `radius_mm`, `half_height_mm`
/// and optional `euler_xyz_rad` (axis along z before the rotation).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleEntry {
    kind: String,
    #[serde(default)]
    point_mm: Option<[f64; 3]>,
    #[serde(default)]
    normal: Option<[f64; 3]>,
    #[serde(default)]
    centre_mm: Option<[f64; 3]>,
    #[serde(default)]
    half_extents_mm: Option<[f64; 3]>,
    #[serde(default)]
    euler_xyz_rad: Option<[f64; 3]>,
    #[serde(default)]
    radius_mm: Option<f64>,
    #[serde(default)]
    half_height_mm: Option<f64>,
}

impl ObstacleEntry {
    fn to_obstacle(&self) -> Result<Obstacle> {
        let need = |v: Option<[f64; 3]>, name: &str| {
            v.ok_or_else(|| invalid(format!("obstacle `{}` needs `{name}`", self.kind)))
        };
        match self.kind.as_str() {
            "plane" => Ok(Obstacle::Plane {
                point: mm3(need(self.point_mm, "point_mm")?),
                normal: need(self.normal, "normal")?,
            }),
            "box" => Ok(Obstacle::Cuboid {
                centre: mm3(need(self.centre_mm, "centre_mm")?),
                half_extents: mm3(need(self.half_extents_mm, "half_extents_mm")?),
                euler_xyz: self.euler_xyz_rad.unwrap_or([0.0; 3]),
            }),
            "cylinder" => {
                let scalar = |v: Option<f64>, name: &str| {
                    v.ok_or_else(|| invalid(format!("obstacle `cylinder` needs `{name}`")))
                };
                Ok(Obstacle::Cylinder {
                    centre: mm3(need(self.centre_mm, "centre_mm")?),
                    radius: scalar(self.radius_mm, "radius_mm")? * MM,
                    half_height: scalar(self.half_height_mm, "half_height_mm")? * MM,
                    euler_xyz: self.euler_xyz_rad.unwrap_or([0.0; 3]),
                })
            }
            other => Err(invalid(format!("obstacle kind must be `plane`, `box` or `cylinder`, got `{other}`"))),
        }
    }
}

fn chirality(text: &str) -> Result<Chirality> {
    match text.trim().to_ascii_uppercase().as_str() {
        "CW" => Ok(Chirality::Cw),
        "CCW" => Ok(Chirality::Ccw),
        other => Err(invalid(format!("chirality must be CW or CCW, got `{other}`"))),
    }
}

fn preset_spec(preset: Preset, ch: Chirality, frame: TopFrame) -> ModuleGeometrySpec {
    match preset {
        Preset::Table21 => ModuleGeometrySpec::table21(ch, frame),
        Preset::Literal => ModuleGeometrySpec::literal(ch, frame),
    }
}

fn mm3(p: [f64; 3]) -> [f64; 3] {
    p.map(|v| v * MM)
}

/// Library errors to exit codes: bad input 2, beyond reach 3, the rest 1.
pub(crate) fn lib_error(err: OrigamiError) -> anyhow::Error {
    match &err {
        OrigamiError::InvalidInput { .. } | OrigamiError::ImpossibleGeometry(_) | OrigamiError::WrongLength { .. } => {
            invalid(err.to_string())
        }
        OrigamiError::BeyondReach { .. } => infeasible(err.to_string()),
        _ => anyhow::Error::new(err),
    }
}

impl StackArgs {
    /// Per-module `(plate_mass_kg, link_mass_kg)` overrides of the stack file (none given:
    /// `None`s; without a stack file: an empty list).
    pub(crate) fn masses(&self) -> Result<Vec<(Option<f64>, Option<f64>)>> {
        let Some(path) = &self.stack else { return Ok(Vec::new()) };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading stack file {}", path.display()))
            .map_err(|e| invalid(format!("{e:#}")))?;
        let file: StackFile = toml::from_str(&text).map_err(|e| invalid(format!("{}: {e}", path.display())))?;
        Ok(file.modules.iter().map(|m| (m.plate_mass_kg, m.link_mass_kg)).collect())
    }

    /// The stack file's `[[obstacles]]` (none without a stack file).
    pub(crate) fn obstacles(&self) -> Result<Vec<Obstacle>> {
        let Some(path) = &self.stack else { return Ok(Vec::new()) };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading stack file {}", path.display()))
            .map_err(|e| invalid(format!("{e:#}")))?;
        let file: StackFile = toml::from_str(&text).map_err(|e| invalid(format!("{}: {e}", path.display())))?;
        file.obstacles.iter().map(ObstacleEntry::to_obstacle).collect()
    }

    pub(crate) fn build(&self) -> Result<Vec<ModuleGeometry>> {
        let specs: Vec<ModuleGeometrySpec> = match &self.stack {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading stack file {}", path.display()))
                    .map_err(|e| invalid(format!("{e:#}")))?;
                let file: StackFile = toml::from_str(&text).map_err(|e| invalid(format!("{}: {e}", path.display())))?;
                if file.modules.is_empty() {
                    return Err(invalid(format!("{}: no [[modules]]", path.display())));
                }
                file.modules
                    .iter()
                    .map(|m| {
                        let ch = chirality(&m.chirality)?;
                        let frame = match m.top_frame.as_deref() {
                            None | Some("attached") => TopFrame::AttachedToJoints,
                            Some("aligned") => TopFrame::AlignedAtRest,
                            Some(other) => {
                                return Err(invalid(format!("top_frame must be attached or aligned, got `{other}`")));
                            }
                        };
                        let mut spec = preset_spec(m.preset.or(file.preset).unwrap_or(self.preset), ch, frame);
                        if let Some(p) = m.bottom_joints_mm {
                            spec.bottom_joints = p.map(mm3);
                        }
                        if let Some(p) = m.top_joints_mm {
                            spec.top_joints = p.map(mm3);
                        }
                        if let Some(r) = m.initial_top_rotation_xyz_rad {
                            spec.rest_rotation_xyz = r;
                        }
                        if let Some(t) = m.initial_top_translation_mm {
                            spec.rest_translation = mm3(t);
                        }
                        if let Some(v) = m.plate_offset_mm {
                            spec.plate_offset = v * MM;
                        }
                        if let Some(v) = m.plate_circumradius_mm {
                            spec.plate_circumradius = v * MM;
                        }
                        if let Some(v) = m.k_tube_nm_per_rad.or(self.k_tube_nm_per_rad) {
                            spec.tube_stiffness = v;
                        }
                        Ok(spec)
                    })
                    .collect::<Result<_>>()?
            }
            None => {
                let n = self.modules.unwrap_or(if self.chirality.is_empty() { 1 } else { self.chirality.len() });
                if n == 0 {
                    return Err(invalid("--modules must be at least 1"));
                }
                if !self.chirality.is_empty() && self.chirality.len() != n {
                    return Err(invalid(format!("--chirality has {} entries for {n} modules", self.chirality.len())));
                }
                (0..n)
                    .map(|m| {
                        let ch = match self.chirality.get(m) {
                            Some(c) => chirality(c)?,
                            None if m % 2 == 0 => Chirality::Cw,
                            None => Chirality::Ccw,
                        };
                        let mut spec = preset_spec(self.preset, ch, TopFrame::default());
                        if let Some(v) = self.k_tube_nm_per_rad {
                            spec.tube_stiffness = v;
                        }
                        Ok(spec)
                    })
                    .collect::<Result<_>>()?
            }
        };
        specs.iter().map(|s| ModuleGeometry::try_new(s).map_err(lib_error)).collect()
    }
}

/// `solve-shape`. Stack files: one `[[modules]]` table per module, bottom to top; joint
/// coordinates and translations within 1000 mm, `plate_offset_mm` 0-1000 mm,
/// `plate_circumradius_mm` up to 1000 mm, `k_tube_nm_per_rad` 0-1000 N·m/rad.
#[derive(Debug, Clone, Args)]
pub struct SolveShapeArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Tendon model.
    #[arg(long, value_enum, default_value = "center")]
    pub tendons: TendonKind,
    /// Center tendon: soft SVJs, 3 per module (1 = soft, 0 = rigid), module by module.
    #[arg(long, value_delimiter = ',', value_name = "0|1,...")]
    pub soft: Vec<u8>,
    /// Three tendons: SVJ stiffness S, 3 per module, N·m/rad (the thesis's design range is
    /// 0.4-2.5); center tendon: stiffness of the soft SVJs, N·m/rad (default 1).
    #[arg(allow_hyphen_values = true, long, value_delimiter = ',', value_name = "S1,...")]
    pub stiffness: Vec<f64>,
    /// Tendon displacement(s) in mm: one (center) or three (three); negative releases. Any
    /// value within reach gets a shape: a tendon the structure stops short of its command is
    /// reported in `tendon_mm_achieved` and `blocked` (facet_closed, plate_contact,
    /// branch_end); beyond the static reach exits 3.
    #[arg(allow_hyphen_values = true, long, value_delimiter = ',', value_name = "D")]
    pub tendon_mm: Vec<f64>,
    /// Center tendon: pull in 0.1 mm steps to the final shape (contact or end of branch).
    #[arg(long)]
    pub r#final: bool,
    /// Print the whole trajectory from rest (center: `--step-mm` steps; three: `--steps`
    /// equal steps of D).
    #[arg(long)]
    pub sweep: bool,
    /// Step of `--sweep`/`--final` for the center tendon, mm.
    #[arg(allow_hyphen_values = true, long, default_value_t = 0.1)]
    pub step_mm: f64,
    /// Steps of `--sweep` for three tendons.
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Read JSON lines `{"stiffness": [...], "tendon_mm": [...]}` (three) or
    /// `{"soft": [...], "tendon_mm": D}` (center) and print one JSON result per line.
    #[arg(long, value_name = "FILE.jsonl")]
    pub batch: Option<PathBuf>,
    /// Three tendons: solution method.
    #[arg(long, value_enum, default_value = "auto")]
    pub method: MethodArg,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Draw the stack (front x-z and top x-y views) to this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Link radius for the collision test against the stack file's `[[obstacles]]`, mm.
    #[arg(allow_hyphen_values = true, long, default_value_t = DEFAULT_LINK_RADIUS / MM)]
    pub link_radius_mm: f64,
}

fn r6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

pub(crate) fn module_json(m: &ModuleResult) -> Value {
    let top_position: [f64; 3] = [0, 1, 2].map(|k| r6(m.top_in_base.translation[k] / MM));
    let top_normal: [f64; 3] = [0, 1, 2].map(|k| r6(m.top_in_base.rotation[(k, 2)]));
    json!({
        "euler_xyz_rad": m.euler_xyz.map(r6),
        "d_mm": m.d.map(|v| r6(v / MM)),
        "diagonals_mm": m.diagonals.map(|v| r6(v / MM)),
        "top_position_mm": top_position,
        "top_normal": top_normal,
    })
}

fn convergence_json(c: &Convergence) -> Value {
    json!({ "iterations": c.iterations, "kkt_residual": c.kkt_residual, "violation": c.violation })
}

/// One solved configuration in interface units.
struct Row {
    tendon_mm: Vec<f64>,
    modules: Vec<ModuleResult>,
    shapes: Vec<ModuleShape>,
    energy_j: f64,
    slack: Option<[bool; 3]>,
    tensions_n: Vec<f64>,
    /// The displacement each tendon reached (the command unless blocked), mm.
    achieved_mm: Vec<f64>,
    /// Per tendon: why it stopped short of the command, or `None`.
    blocked: Vec<Option<Blocked>>,
    /// The shape jumped on a warm solve (a discontinuous change of the active set).
    snap: bool,
    convergence: Convergence,
    extra: Value,
}

impl Row {
    fn end_effector_mm(&self) -> [f64; 3] {
        self.modules.last().map(|m| [0, 1, 2].map(|k| m.top_in_base.translation[k] / MM)).unwrap_or([0.0; 3])
    }
    fn to_json(&self) -> Value {
        let mut v = json!({
            "tendon_mm": self.tendon_mm.iter().map(|d| r6(*d)).collect::<Vec<_>>(),
            "diagonals_mm": self.modules.iter().flat_map(|m| m.diagonals).map(|b| r6(b / MM)).collect::<Vec<_>>(),
            "end_effector_mm": self.end_effector_mm().map(r6),
            "energy_j": self.energy_j,
            "tensions_n": self.tensions_n,
            "tendon_mm_achieved": self.achieved_mm.iter().map(|d| r6(*d)).collect::<Vec<_>>(),
            "blocked": self.blocked.iter().map(|b| b.map(Blocked::as_str)).collect::<Vec<_>>(),
            "snap": self.snap,
            "modules": self.modules.iter().map(module_json).collect::<Vec<_>>(),
            "convergence": convergence_json(&self.convergence),
        });
        if let Some(slack) = self.slack {
            v["slack"] = json!(slack);
        }
        if let (Some(obj), Some(extra)) = (v.as_object_mut(), self.extra.as_object()) {
            for (k, e) in extra {
                obj.insert(k.clone(), e.clone());
            }
        }
        v
    }
}

struct Solvers {
    modules: Vec<ModuleGeometry>,
    three: Option<ThreeTendonSolver>,
    method: Method,
}

impl Solvers {
    fn center(
        &self,
        soft: &[u8],
        stiffness: &[f64],
        tendon_mm: f64,
        warm: Option<&[ModuleShape]>,
    ) -> Result<(CentralTendonSolver, Row)> {
        let mut solver = self.center_solver(soft, stiffness)?;
        let sol = solver.solve(tendon_mm * MM, warm).map_err(lib_error)?;
        let achieved = if sol.blocked.is_some() { sol.displacement / MM } else { tendon_mm };
        let row = Row {
            tendon_mm: vec![tendon_mm],
            modules: sol.modules.clone(),
            shapes: sol.shapes().to_vec(),
            energy_j: sol.energy,
            slack: None,
            tensions_n: vec![sol.tension],
            achieved_mm: vec![achieved],
            blocked: vec![sol.blocked],
            snap: false,
            convergence: sol.convergence,
            extra: json!({ "slack": [tendon_mm <= 0.0] }),
        };
        Ok((solver, row))
    }

    fn center_solver(&self, soft: &[u8], stiffness: &[f64]) -> Result<CentralTendonSolver> {
        let n = self.modules.len();
        if soft.len() != 3 * n {
            return Err(invalid(format!("--soft needs {} entries (3 per module), got {}", 3 * n, soft.len())));
        }
        if soft.iter().any(|s| *s > 1) {
            return Err(invalid("--soft entries are 0 (rigid) or 1 (soft)"));
        }
        let states: Vec<SvjStates> = soft.chunks(3).map(|c| SvjStates([c[0] == 1, c[1] == 1, c[2] == 1])).collect();
        let k: Vec<[f64; 3]> = match stiffness.len() {
            0 => vec![[DEFAULT_SOFT_STIFFNESS; 3]; n],
            1 => vec![[stiffness[0]; 3]; n],
            l if l == 3 * n => stiffness.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
            l => {
                return Err(invalid(format!(
                    "--stiffness needs 1 or {} entries for the center tendon, got {l}",
                    3 * n
                )));
            }
        };
        CentralTendonSolver::try_with_stiffness(self.modules.clone(), states, k).map_err(lib_error)
    }

    fn three(&mut self, stiffness: &[f64], tendon_mm: &[f64], warm: Option<&[ModuleShape]>) -> Result<Row> {
        if tendon_mm.len() != 3 {
            return Err(invalid(format!("three tendons need 3 displacements, got {}", tendon_mm.len())));
        }
        let method = self.method;
        let solver = match self.three.as_mut() {
            Some(s) => s,
            None => {
                let s = ThreeTendonSolver::try_new(self.modules.clone()).map_err(lib_error)?;
                self.three.insert(s)
            }
        };
        let s: Vec<f64> = stiffness.to_vec();
        let d = [tendon_mm[0] * MM, tendon_mm[1] * MM, tendon_mm[2] * MM];
        let sol = solver.solve(&s, d, warm, method).map_err(lib_error)?;
        Ok(Row {
            tendon_mm: tendon_mm.to_vec(),
            modules: sol.modules.clone(),
            shapes: sol.shapes().to_vec(),
            energy_j: sol.energy,
            slack: Some(sol.slack),
            tensions_n: sol.tensions.to_vec(),
            achieved_mm: sol.achieved.iter().map(|d| d / MM).collect(),
            blocked: sol.blocked.to_vec(),
            snap: sol.snap,
            convergence: sol.convergence,
            extra: json!({ "method": format!("{:?}", sol.method).to_lowercase() }),
        })
    }
}

/// `solve-shape`.
pub fn solve_shape(args: SolveShapeArgs) -> Result<()> {
    if let Some(path) = &args.plot {
        crate::plot::check_path(path)?;
    }
    let modules = args.stack.build()?;
    let method = match args.method {
        MethodArg::Auto => Method::Auto,
        MethodArg::Sqp => Method::Sqp,
        MethodArg::Separable => Method::Separable,
    };
    let mut solvers = Solvers { modules: modules.clone(), three: None, method };
    if let Some(path) = &args.batch {
        return batch(&mut solvers, &args, path);
    }
    let rows: Vec<Row>;
    let mut end = None;
    match args.tendons {
        TendonKind::Center => {
            if args.r#final || args.sweep {
                if !(args.step_mm.is_finite() && args.step_mm > 0.0) {
                    return Err(invalid("--step-mm must be > 0"));
                }
                let mut solver = solvers.center_solver(&args.soft, &args.stiffness)?;
                let max = match args.tendon_mm.as_slice() {
                    [] => None,
                    [d] => Some(d * MM),
                    _ => return Err(invalid("the center tendon takes one --tendon-mm")),
                };
                let step = if args.r#final && !args.sweep { THESIS_STEP } else { args.step_mm * MM };
                let traj = solver.sweep(step, max).map_err(lib_error)?;
                end = Some(format!("{:?}", traj.end));
                let all: Vec<Row> = traj
                    .points
                    .iter()
                    .map(|p| Row {
                        tendon_mm: vec![p.displacement / MM],
                        modules: p.modules.clone(),
                        shapes: p.shapes().to_vec(),
                        energy_j: p.energy,
                        slack: None,
                        tensions_n: vec![p.tension],
                        achieved_mm: vec![p.displacement / MM],
                        blocked: vec![None],
                        snap: false,
                        convergence: p.convergence,
                        extra: json!({}),
                    })
                    .collect();
                rows = if args.sweep { all } else { all.into_iter().last().into_iter().collect() };
            } else {
                let [d] = args.tendon_mm.as_slice() else {
                    return Err(invalid("the center tendon needs one --tendon-mm (or --final)"));
                };
                rows = vec![solvers.center(&args.soft, &args.stiffness, *d, None)?.1];
            }
        }
        TendonKind::Three => {
            if args.r#final {
                return Err(invalid("--final is for the center tendon"));
            }
            if args.sweep {
                if args.steps == 0 {
                    return Err(invalid("--steps must be at least 1"));
                }
                let mut out = Vec::new();
                let mut warm: Option<Vec<ModuleShape>> = None;
                for k in 0..=args.steps {
                    let f = k as f64 / args.steps as f64;
                    let d: Vec<f64> = args.tendon_mm.iter().map(|v| v * f).collect();
                    let row = solvers.three(&args.stiffness, &d, warm.as_deref())?;
                    warm = Some(row.shapes.clone());
                    out.push(row);
                }
                rows = out;
            } else {
                rows = vec![solvers.three(&args.stiffness, &args.tendon_mm, None)?];
            }
        }
    }
    let obstacles = args.stack.obstacles()?;
    let mut rows = rows;
    if !obstacles.is_empty() {
        for row in &mut rows {
            annotate_collisions(row, &modules, &obstacles, args.link_radius_mm * MM)?;
        }
    }
    if let (Some(path), Some(last)) = (&args.plot, rows.last()) {
        plot_stack(path, &modules, last)?;
    }
    print(&render(&rows, args.format, args.sweep, end.as_deref(), args.tendons))
}

/// Adds `collision`, `min_obstacle_distance_mm` and `colliding_parts` to a result.
fn annotate_collisions(
    row: &mut Row,
    modules: &[ModuleGeometry],
    obstacles: &[Obstacle],
    link_radius: f64,
) -> Result<()> {
    let d = part_distances(modules, &row.shapes, obstacles, link_radius).map_err(lib_error)?;
    let min = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
    let parts: Vec<String> = d
        .iter()
        .filter(|p| p.distance <= 0.0)
        .map(|p| {
            let what = match p.part {
                Part::Plate { module, top } => {
                    format!("module {} {} plate", module + 1, if top { "top" } else { "bottom" })
                }
                Part::Vertical { module, index } => format!("module {} vertical {}", module + 1, index + 1),
                Part::Diagonal { module, index } => format!("module {} diagonal {}", module + 1, index + 1),
            };
            format!("{what} / obstacle {}", p.obstacle + 1)
        })
        .collect();
    if let Some(obj) = row.extra.as_object_mut() {
        obj.insert("collision".into(), json!(!parts.is_empty()));
        obj.insert("min_obstacle_distance_mm".into(), json!(r6(min / MM)));
        obj.insert("colliding_parts".into(), json!(parts));
    }
    Ok(())
}

fn render(rows: &[Row], format: Format, sweep: bool, end: Option<&str>, kind: TendonKind) -> String {
    match format {
        Format::Json => {
            let mut v = if sweep {
                json!({ "points": rows.iter().map(Row::to_json).collect::<Vec<_>>() })
            } else {
                rows.first().map(Row::to_json).unwrap_or(Value::Null)
            };
            if let (Some(e), Some(obj)) = (end, v.as_object_mut()) {
                obj.insert("end".into(), json!(e));
            }
            format!("{v}\n")
        }
        Format::Csv => {
            let n = rows.first().map(|r| r.modules.len()).unwrap_or(0);
            let mut out = String::from(if kind == TendonKind::Three { "d1_mm,d2_mm,d3_mm" } else { "tendon_mm" });
            out.push_str(",ee_x_mm,ee_y_mm,ee_z_mm,energy_j");
            for m in 1..=n {
                let _ = write!(
                    out,
                    ",m{m}_alpha_rad,m{m}_beta_rad,m{m}_phi_rad,m{m}_dx_mm,m{m}_dy_mm,m{m}_dz_mm,m{m}_b1_mm,m{m}_b2_mm,m{m}_b3_mm"
                );
            }
            out.push_str(if kind == TendonKind::Three {
                ",d1_achieved_mm,d2_achieved_mm,d3_achieved_mm,blocked1,blocked2,blocked3"
            } else {
                ",tendon_mm_achieved,blocked"
            });
            out.push('\n');
            for r in rows {
                let mut line: Vec<String> = r.tendon_mm.iter().map(|d| format!("{d:.6}")).collect();
                line.extend(r.end_effector_mm().iter().map(|v| format!("{v:.6}")));
                line.push(format!("{:.9e}", r.energy_j));
                for m in &r.modules {
                    line.extend(m.euler_xyz.iter().map(|v| format!("{v:.6}")));
                    line.extend(m.d.iter().map(|v| format!("{:.6}", v / MM)));
                    line.extend(m.diagonals.iter().map(|v| format!("{:.6}", v / MM)));
                }
                line.extend(r.achieved_mm.iter().map(|v| format!("{v:.6}")));
                line.extend(r.blocked.iter().map(|b| b.map(Blocked::as_str).unwrap_or("").to_string()));
                out.push_str(&line.join(","));
                out.push('\n');
            }
            out
        }
        Format::Table => {
            let mut out = String::new();
            for r in rows {
                let ee = r.end_effector_mm();
                let _ = writeln!(
                    out,
                    "tendon {:?} mm   end effector ({:.3}, {:.3}, {:.3}) mm   energy {:.4e} J{}",
                    r.tendon_mm.iter().map(|d| (d * 1e4).round() / 1e4).collect::<Vec<_>>(),
                    ee[0],
                    ee[1],
                    ee[2],
                    r.energy_j,
                    r.slack.map(|s| format!("   slack {s:?}")).unwrap_or_default()
                );
                if r.blocked.iter().any(Option::is_some) || r.snap {
                    let what: Vec<String> = r
                        .blocked
                        .iter()
                        .zip(&r.achieved_mm)
                        .enumerate()
                        .filter_map(|(i, (b, a))| {
                            b.map(|b| format!("tendon {} stopped at {a:.4} mm ({})", i + 1, b.as_str()))
                        })
                        .collect();
                    let snap = if r.snap { "   snap: the shape jumped (active set changed)" } else { "" };
                    let _ = writeln!(
                        out,
                        "blocked: {}{snap}",
                        if what.is_empty() { "none".into() } else { what.join(", ") }
                    );
                }
                if !sweep || rows.len() == 1 {
                    let _ = writeln!(
                        out,
                        "{:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}   diagonals (mm)",
                        "module", "alpha", "beta", "phi", "dx_mm", "dy_mm", "dz_mm"
                    );
                    for (i, m) in r.modules.iter().enumerate() {
                        let _ = writeln!(
                            out,
                            "{:>6} {:>9.4} {:>9.4} {:>9.4} {:>9.3} {:>9.3} {:>9.3}   {:.3} {:.3} {:.3}",
                            i + 1,
                            m.euler_xyz[0],
                            m.euler_xyz[1],
                            m.euler_xyz[2],
                            m.d[0] / MM,
                            m.d[1] / MM,
                            m.d[2] / MM,
                            m.diagonals[0] / MM,
                            m.diagonals[1] / MM,
                            m.diagonals[2] / MM
                        );
                    }
                    let c = &r.convergence;
                    let _ = writeln!(out, "solver: {} iterations, KKT residual {:.2e}", c.iterations, c.kkt_residual);
                }
            }
            if let Some(e) = end {
                let _ = writeln!(out, "end: {e}");
            }
            out
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchLine {
    #[serde(default)]
    stiffness: Vec<f64>,
    #[serde(default)]
    soft: Vec<u8>,
    tendon_mm: Value,
}

fn batch(solvers: &mut Solvers, args: &SolveShapeArgs, path: &Path) -> Result<()> {
    let file = std::fs::File::open(path)
        .with_context(|| format!("opening batch file {}", path.display()))
        .map_err(|e| invalid(format!("{e:#}")))?;
    let mut warm: Option<Vec<ModuleShape>> = None;
    let mut out = String::new();
    let obstacles = args.stack.obstacles()?;
    for (lineno, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("reading {}", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let req: BatchLine =
            serde_json::from_str(&line).map_err(|e| invalid(format!("{}:{}: {e}", path.display(), lineno + 1)))?;
        let d: Vec<f64> = match &req.tendon_mm {
            Value::Number(n) => vec![n.as_f64().unwrap_or(f64::NAN)],
            Value::Array(a) => a.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect(),
            _ => {
                return Err(invalid(format!(
                    "{}:{}: tendon_mm must be a number or an array",
                    path.display(),
                    lineno + 1
                )));
            }
        };
        let result = match args.tendons {
            TendonKind::Three => {
                let s = if req.stiffness.is_empty() { args.stiffness.clone() } else { req.stiffness.clone() };
                solvers.three(&s, &d, warm.as_deref())
            }
            TendonKind::Center => {
                let soft = if req.soft.is_empty() { args.soft.clone() } else { req.soft.clone() };
                let s = if req.stiffness.is_empty() { args.stiffness.clone() } else { req.stiffness.clone() };
                match d.as_slice() {
                    [x] => solvers.center(&soft, &s, *x, None).map(|(_, r)| r),
                    _ => Err(invalid("the center tendon takes one tendon_mm")),
                }
            }
        };
        let result = result.and_then(|mut row| {
            if !obstacles.is_empty() {
                annotate_collisions(&mut row, &solvers.modules, &obstacles, args.link_radius_mm * MM)?;
            }
            Ok(row)
        });
        match result {
            Ok(row) => {
                warm = Some(row.shapes.clone());
                let _ = writeln!(out, "{}", row.to_json());
            }
            Err(e) => {
                warm = None;
                let _ = writeln!(out, "{}", json!({ "line": lineno + 1, "error": format!("{e:#}") }));
            }
        }
        if out.len() > 1 << 16 {
            print(&out)?;
            out.clear();
        }
    }
    print(&out)
}

/// `enumerate-shapes`.
#[derive(Debug, Clone, Args)]
pub struct EnumerateArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Draw the top-plate centres and normals (front and top views) to this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

/// `enumerate-shapes`: all 8^N final shapes.
pub fn enumerate_shapes(args: EnumerateArgs) -> Result<()> {
    if let Some(path) = &args.plot {
        crate::plot::check_path(path)?;
    }
    let modules = args.stack.build()?;
    if modules.len() > 6 {
        return Err(invalid(format!("8^{} shapes is too many to print; use at most 6 modules", modules.len())));
    }
    let table = FinalShapeTable::try_new(&modules, DEFAULT_SOFT_STIFFNESS).map_err(lib_error)?;
    let n = modules.len();
    let shapes: Vec<_> = table.iter().collect();
    let state_code = |s: &[u8; 8]| s[..n].iter().map(|v| v.to_string()).collect::<Vec<_>>().join("-");
    if let Some(path) = &args.plot {
        let points: Vec<([f64; 3], [f64; 3])> = shapes
            .iter()
            .map(|s| {
                let p = s.pose.translation / MM;
                let nrm = s.pose.normal();
                ([p.x, p.y, p.z], [nrm.x, nrm.y, nrm.z])
            })
            .collect();
        plot_scatter(path, &points, n)?;
    }
    let text = match args.format {
        Format::Json => {
            let items: Vec<Value> = shapes
                .iter()
                .map(|s| {
                    let p = s.pose.translation / MM;
                    let nrm = s.pose.normal();
                    json!({
                        "states": s.states[..n].to_vec(),
                        "position_mm": [r6(p.x), r6(p.y), r6(p.z)],
                        "normal": [r6(nrm.x), r6(nrm.y), r6(nrm.z)],
                    })
                })
                .collect();
            format!("{}\n", json!({ "modules": n, "count": items.len(), "shapes": items }))
        }
        Format::Csv | Format::Table => {
            let mut out = String::from("states,x_mm,y_mm,z_mm,nx,ny,nz\n");
            for s in &shapes {
                let p = s.pose.translation / MM;
                let nrm = s.pose.normal();
                let _ = writeln!(
                    out,
                    "{},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5}",
                    state_code(&s.states),
                    p.x,
                    p.y,
                    p.z,
                    nrm.x,
                    nrm.y,
                    nrm.z
                );
            }
            out
        }
    };
    print(&text)
}

pub(crate) fn plot_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e}")
}

/// Joint positions of the whole stack in the base frame (mm): per module, bottom and top
/// joints.
pub(crate) type Triangle = [[f64; 3]; 3];

pub(crate) fn stack_joints(modules: &[ModuleGeometry], shapes: &[ModuleShape]) -> Vec<(Triangle, Triangle)> {
    let mut acc = reconf_origami::Pose::IDENTITY;
    let mut out = Vec::new();
    for (g, s) in modules.iter().zip(shapes) {
        let base = acc.compose(&reconf_origami::Pose::translation_z(g.plate_offset()));
        let bottom = g.bottom_joints().map(|p| {
            let v = base.transform_point(&p) / MM;
            [v.x, v.y, v.z]
        });
        let top = s.top_joints.map(|p| {
            let v = base.transform_point(&p) / MM;
            [v.x, v.y, v.z]
        });
        out.push((bottom, top));
        acc = acc.compose(&g.outer_pose(s));
    }
    out
}

fn plot_stack(path: &Path, modules: &[ModuleGeometry], row: &Row) -> Result<()> {
    let mut svg = String::new();
    draw_stack(&mut svg, modules, row)?;
    crate::plot::save(path, &svg)
}

fn draw_stack(svg: &mut String, modules: &[ModuleGeometry], row: &Row) -> Result<()> {
    let root = SVGBackend::with_string(svg, (1000, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    draw_stack_on(&root, modules, &row.shapes, row.end_effector_mm())?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// The stack's links (vertical black, diagonal red) and plates (blue) in front (x-z) and top
/// (x-y) views side by side on `root`, the end effector `ee_mm` in green.
pub(crate) fn draw_stack_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    modules: &[ModuleGeometry],
    shapes: &[ModuleShape],
    ee_mm: [f64; 3],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let joints = stack_joints(modules, shapes);
    let all: Vec<[f64; 3]> = joints.iter().flat_map(|(b, t)| b.iter().chain(t.iter()).copied()).collect();
    let span = all.iter().flat_map(|p| p.iter().map(|v| v.abs())).fold(10.0, f64::max) * 1.1;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
    for (area, (ia, ib), title) in
        [(left, (0usize, 2usize), "front view (x-z, mm)"), (right, (0, 1), "top view (x-y, mm)")]
    {
        let (lo, hi) = if ib == 2 { (-span * 0.2, span * 1.6) } else { (-span, span) };
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(-span..span, lo..hi)
            .map_err(plot_err)?;
        chart.configure_mesh().draw().map_err(plot_err)?;
        draw_links(&mut chart, modules, &joints, (ia, ib), RED)?;
        let ee = ee_mm;
        chart.draw_series(std::iter::once(Circle::new((ee[ia], ee[ib]), 4, GREEN.filled()))).map_err(plot_err)?;
    }
    Ok(())
}

/// The plates (blue triangles), verticals (black) and diagonals (`diagonal`) of a stack whose
/// joints are `joints` (mm), projected on axes `(ia, ib)`.
pub(crate) fn draw_links<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    modules: &[ModuleGeometry],
    joints: &[(Triangle, Triangle)],
    (ia, ib): (usize, usize),
    diagonal: RGBColor,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (g, (bottom, top)) in modules.iter().zip(joints) {
        let tri =
            |p: &Triangle| vec![(p[0][ia], p[0][ib]), (p[1][ia], p[1][ib]), (p[2][ia], p[2][ib]), (p[0][ia], p[0][ib])];
        chart.draw_series(LineSeries::new(tri(bottom), BLUE.stroke_width(2))).map_err(plot_err)?;
        chart.draw_series(LineSeries::new(tri(top), BLUE.stroke_width(2))).map_err(plot_err)?;
        for i in 0..3 {
            let v = [(bottom[i][ia], bottom[i][ib]), (top[i][ia], top[i][ib])];
            chart.draw_series(LineSeries::new(v, BLACK)).map_err(plot_err)?;
            let (pb, qt) = g.diagonal_ends(i);
            let d = [(bottom[pb][ia], bottom[pb][ib]), (top[qt][ia], top[qt][ib])];
            chart.draw_series(LineSeries::new(d, diagonal)).map_err(plot_err)?;
        }
    }
    Ok(())
}

fn plot_scatter(path: &Path, points: &[([f64; 3], [f64; 3])], n_modules: usize) -> Result<()> {
    let mut svg = String::new();
    draw_scatter(&mut svg, points, n_modules)?;
    crate::plot::save(path, &svg)
}

fn draw_scatter(svg: &mut String, points: &[([f64; 3], [f64; 3])], n_modules: usize) -> Result<()> {
    let span = points.iter().flat_map(|(p, _)| p.iter().map(|v| v.abs())).fold(10.0, f64::max) * 1.1;
    let root = SVGBackend::with_string(svg, (1100, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let (left, right) = root.split_horizontally(500);
    let normal_len = span * 0.08;
    // Front view (x-z).
    let mut chart = ChartBuilder::on(&left)
        .caption(format!("{} final shapes, {n_modules} module(s): x-z (mm)", points.len()), ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(-span..span, -span * 0.2..span)
        .map_err(plot_err)?;
    chart.configure_mesh().draw().map_err(plot_err)?;
    for (p, nrm) in points {
        let a = (p[0], p[2]);
        let b = (p[0] + nrm[0] * normal_len, p[2] + nrm[2] * normal_len);
        chart.draw_series(LineSeries::new([a, b], BLACK.mix(0.5))).map_err(plot_err)?;
    }
    chart.draw_series(points.iter().map(|(p, _)| Circle::new((p[0], p[2]), 3, BLACK.filled()))).map_err(plot_err)?;
    // 3D view like Fig. 2.6: plotters' vertical axis is its y, so plot (x, z, y).
    let mut chart3 = ChartBuilder::on(&right)
        .caption("3D: top-plate centres and normals (mm)", ("sans-serif", 16))
        .margin(10)
        .build_cartesian_3d(-span..span, -span * 0.2..span, -span..span)
        .map_err(plot_err)?;
    chart3.with_projection(|mut pb| {
        pb.yaw = 0.7;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart3.configure_axes().draw().map_err(plot_err)?;
    for (p, nrm) in points {
        let a = (p[0], p[2], p[1]);
        let b = (p[0] + nrm[0] * normal_len, p[2] + nrm[2] * normal_len, p[1] + nrm[1] * normal_len);
        chart3.draw_series(LineSeries::new([a, b], BLACK.mix(0.5))).map_err(plot_err)?;
    }
    chart3
        .draw_series(points.iter().map(|(p, _)| Circle::new((p[0], p[2], p[1]), 3, BLACK.filled())))
        .map_err(plot_err)?;
    chart3.draw_series(std::iter::once(Circle::new((0.0, 0.0, 0.0), 5, RED.filled()))).map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}
