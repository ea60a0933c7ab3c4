//! `solve-shape` (chapters 2 and 4.2.1): the minimum-energy shape of a stack under the
//! central tendon or three tendons, once, as a sweep from rest, or line by line from a
//! batch file, with collisions against the stack file's obstacles.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Args, ValueEnum};
use reconf_origami::central::{CentralTendonSolver, DEFAULT_SOFT_STIFFNESS, SvjStates, THESIS_STEP};
use reconf_origami::collision::{DEFAULT_LINK_RADIUS, Obstacle, Part, part_distances};
use reconf_origami::{Method, ModuleGeometry, ModuleShape, ThreeTendonSolver};
use reconf_units::M_PER_MM;
use serde::Deserialize;
use serde_json::{Value, json};

use crate::errors::{invalid, lib_error, read_input};
use crate::origami::{StackArgs, TendonKind};
use crate::output::{Format, print, r6};
use crate::shape_report::{Row, render};
use crate::stack_plot::plot_stack;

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
    #[arg(allow_hyphen_values = true, long, default_value_t = DEFAULT_LINK_RADIUS / M_PER_MM)]
    pub link_radius_mm: f64,
}

/// The solvers of one invocation (the three-tendon solver is built once and kept warm).
struct Solvers {
    modules: Vec<ModuleGeometry>,
    three: Option<ThreeTendonSolver>,
    method: Method,
}

impl Solvers {
    fn center(&self, soft: &[u8], stiffness: &[f64], tendon_mm: f64) -> Result<Row> {
        let mut solver = self.center_solver(soft, stiffness)?;
        let sol = solver.solve(tendon_mm * M_PER_MM, None).map_err(lib_error)?;
        let achieved = if sol.blocked.is_some() { sol.displacement / M_PER_MM } else { tendon_mm };
        Ok(Row {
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
        })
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

    /// The center tendon's sweep from rest (`--sweep`: every point; `--final`: the last),
    /// and how it ended.
    fn center_sweep(&self, args: &SolveShapeArgs) -> Result<(Vec<Row>, String)> {
        if !(args.step_mm.is_finite() && args.step_mm > 0.0) {
            return Err(invalid("--step-mm must be > 0"));
        }
        let mut solver = self.center_solver(&args.soft, &args.stiffness)?;
        let max = match args.tendon_mm.as_slice() {
            [] => None,
            [d] => Some(d * M_PER_MM),
            _ => return Err(invalid("the center tendon takes one --tendon-mm")),
        };
        let step = if args.r#final && !args.sweep { THESIS_STEP } else { args.step_mm * M_PER_MM };
        let traj = solver.sweep(step, max).map_err(lib_error)?;
        let mut all = traj.points.iter().map(|p| Row {
            tendon_mm: vec![p.displacement / M_PER_MM],
            modules: p.modules.clone(),
            shapes: p.shapes().to_vec(),
            energy_j: p.energy,
            slack: None,
            tensions_n: vec![p.tension],
            achieved_mm: vec![p.displacement / M_PER_MM],
            blocked: vec![None],
            snap: false,
            convergence: p.convergence,
            extra: json!({}),
        });
        let rows = if args.sweep { all.collect() } else { all.next_back().into_iter().collect() };
        Ok((rows, format!("{:?}", traj.end)))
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
        let d = [tendon_mm[0] * M_PER_MM, tendon_mm[1] * M_PER_MM, tendon_mm[2] * M_PER_MM];
        let sol = solver.solve(stiffness, d, warm, method).map_err(lib_error)?;
        Ok(Row {
            tendon_mm: tendon_mm.to_vec(),
            modules: sol.modules.clone(),
            shapes: sol.shapes().to_vec(),
            energy_j: sol.energy,
            slack: Some(sol.slack),
            tensions_n: sol.tensions.to_vec(),
            achieved_mm: sol.achieved.iter().map(|d| d / M_PER_MM).collect(),
            blocked: sol.blocked.to_vec(),
            snap: sol.snap,
            convergence: sol.convergence,
            extra: json!({ "method": format!("{:?}", sol.method).to_lowercase() }),
        })
    }

    /// Three tendons: one solve, or with `--sweep` `--steps` equal steps of D from rest, each
    /// warm-started from the last.
    fn three_rows(&mut self, args: &SolveShapeArgs) -> Result<Vec<Row>> {
        if args.r#final {
            return Err(invalid("--final is for the center tendon"));
        }
        if !args.sweep {
            return Ok(vec![self.three(&args.stiffness, &args.tendon_mm, None)?]);
        }
        if args.steps == 0 {
            return Err(invalid("--steps must be at least 1"));
        }
        let mut rows: Vec<Row> = Vec::new();
        for k in 0..=args.steps {
            let f = k as f64 / args.steps as f64;
            let d: Vec<f64> = args.tendon_mm.iter().map(|v| v * f).collect();
            let row = self.three(&args.stiffness, &d, rows.last().map(|r| r.shapes.as_slice()))?;
            rows.push(row);
        }
        Ok(rows)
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
    let (mut rows, end) = match args.tendons {
        TendonKind::Center if args.r#final || args.sweep => {
            let (rows, end) = solvers.center_sweep(&args)?;
            (rows, Some(end))
        }
        TendonKind::Center => {
            let [d] = args.tendon_mm.as_slice() else {
                return Err(invalid("the center tendon needs one --tendon-mm (or --final)"));
            };
            (vec![solvers.center(&args.soft, &args.stiffness, *d)?], None)
        }
        TendonKind::Three => (solvers.three_rows(&args)?, None),
    };
    let obstacles = args.stack.obstacles()?;
    if !obstacles.is_empty() {
        for row in &mut rows {
            annotate_collisions(row, &modules, &obstacles, args.link_radius_mm * M_PER_MM)?;
        }
    }
    if let (Some(path), Some(last)) = (&args.plot, rows.last()) {
        plot_stack(path, &modules, &last.shapes, last.end_effector_mm())?;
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
        obj.insert("min_obstacle_distance_mm".into(), json!(r6(min / M_PER_MM)));
        obj.insert("colliding_parts".into(), json!(parts));
    }
    Ok(())
}

/// One line of `--batch`: a command, and the stiffness or SVJ states where they differ from
/// the flags'.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchLine {
    #[serde(default)]
    stiffness: Vec<f64>,
    #[serde(default)]
    soft: Vec<u8>,
    tendon_mm: Value,
}

impl BatchLine {
    /// A line of the file (`where_`: the file and line number); a line that is not a
    /// request stops the batch.
    fn parse(line: &str, where_: &str) -> Result<(Self, Vec<f64>)> {
        let req: BatchLine = serde_json::from_str(line).map_err(|e| invalid(format!("{where_}: {e}")))?;
        let d = match &req.tendon_mm {
            Value::Number(n) => vec![n.as_f64().unwrap_or(f64::NAN)],
            Value::Array(a) => a.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect(),
            _ => return Err(invalid(format!("{where_}: tendon_mm must be a number or an array"))),
        };
        Ok((req, d))
    }

    /// The request solved (warm-started from the last line's shape) with the flags' stiffness
    /// and SVJ states where the line gives none.
    fn solve(
        &self,
        d: &[f64],
        solvers: &mut Solvers,
        args: &SolveShapeArgs,
        obstacles: &[Obstacle],
        warm: Option<&[ModuleShape]>,
    ) -> Result<Row> {
        let stiffness = if self.stiffness.is_empty() { &args.stiffness } else { &self.stiffness };
        let mut row = match (args.tendons, d) {
            (TendonKind::Three, _) => solvers.three(stiffness, d, warm)?,
            (TendonKind::Center, [x]) => {
                let soft = if self.soft.is_empty() { &args.soft } else { &self.soft };
                solvers.center(soft, stiffness, *x)?
            }
            (TendonKind::Center, _) => return Err(invalid("the center tendon takes one tendon_mm")),
        };
        if !obstacles.is_empty() {
            annotate_collisions(&mut row, &solvers.modules, obstacles, args.link_radius_mm * M_PER_MM)?;
        }
        Ok(row)
    }
}

/// `--batch`: one JSON result (or `{"line", "error"}`) per line, printed as it goes.
fn batch(solvers: &mut Solvers, args: &SolveShapeArgs, path: &Path) -> Result<()> {
    let text = read_input(path, "batch file")?;
    let obstacles = args.stack.obstacles()?;
    let mut warm: Option<Vec<ModuleShape>> = None;
    let mut out = String::new();
    for (lineno, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let (req, d) = BatchLine::parse(line, &format!("{}:{}", path.display(), lineno + 1))?;
        match req.solve(&d, solvers, args, &obstacles, warm.as_deref()) {
            Ok(row) => {
                let _ = writeln!(out, "{}", row.to_json());
                warm = Some(row.shapes);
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
