//! `design-reach`: stiffnesses and a tendon path that reach a goal clear of obstacles, by
//! optimisation through the quasi-static equilibrium (`reconf_origami::reach_design`).
//! Millimetres and N·m/rad at this edge.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, ValueEnum};
use plotters::prelude::*;
use reconf_origami::collision::Obstacle;
use reconf_origami::design::DESIGN_STIFFNESS_RANGE;
use reconf_origami::error::MAX_LENGTH;
use reconf_origami::{DesignOptions, Objective, OrigamiError, ReachDesignResult, ThreeTendonSolver};
use reconf_units::{M_PER_MM, m_to_mm};
use serde_json::json;

use crate::errors::{infeasible, invalid, lib_error};
use crate::origami::StackArgs;
use crate::output::print;
use crate::plot::plot_err;
use crate::stack_plot::{draw_links, stack_joints};

/// What the design makes smallest once the goal is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ObjectiveArg {
    /// The largest tendon tension.
    Tension,
    /// The elastic energy of the final shape.
    Energy,
    /// Keep as far from obstacles, the base plane and the other modules as possible.
    Clearance,
}

/// Output format of `design-reach`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Default)]
pub enum DesignFormat {
    /// Human-readable summary.
    #[default]
    Table,
    /// One JSON document.
    Json,
}

/// `design-reach`: find SVJ stiffnesses S (N·m/rad, within 0.4-2.5) and tendon displacements
/// D (mm) whose quasi-static shape puts the end effector on the goal with every plate and link
/// clear of the stack file's `[[obstacles]]`, the base plane and the other modules, and the
/// tensions within `--max-tension-n`; with `--path K`, also a collision-free tendon path from
/// rest as K waypoints. A goal no design reaches exits 3 with the closest point found.
#[derive(Debug, Clone, Args)]
pub struct DesignArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Goal in the base frame (bottom of module 1's bottom plate), mm.
    #[arg(allow_hyphen_values = true, long, value_delimiter = ',', value_name = "X,Y,Z", required = true)]
    pub goal_mm: Vec<f64>,
    /// What to make smallest once the goal is reached.
    #[arg(long, value_enum, default_value = "tension")]
    pub objective: ObjectiveArg,
    /// Instead of `--objective`: the design closest to these stiffnesses (3 per module, or one
    /// for all), N·m/rad.
    #[arg(
        allow_hyphen_values = true,
        long,
        value_delimiter = ',',
        value_name = "S1,...",
        conflicts_with = "fixed_stiffness"
    )]
    pub closest_to: Vec<f64>,
    /// Tendon path from rest to the goal as K waypoints (K >= 2), collision-free along the way.
    #[arg(long, value_name = "K")]
    pub path: Option<usize>,
    /// Keep these stiffnesses (3 per module, or one for all), N·m/rad, and design D only.
    #[arg(allow_hyphen_values = true, long, value_delimiter = ',', value_name = "S1,...")]
    pub fixed_stiffness: Vec<f64>,
    /// Largest tendon tension, N.
    #[arg(allow_hyphen_values = true, long, default_value_t = 1000.0, value_name = "N")]
    pub max_tension_n: f64,
    /// Smallest clearance of every plate and link, mm.
    #[arg(allow_hyphen_values = true, long, default_value_t = 0.5, value_name = "MM")]
    pub clearance_mm: f64,
    /// Largest end-effector error of an answer, mm.
    #[arg(allow_hyphen_values = true, long, default_value_t = 0.05, value_name = "MM")]
    pub tolerance_mm: f64,
    /// Link radius for the clearances, mm.
    #[arg(allow_hyphen_values = true, long, default_value_t = 1.25, value_name = "MM")]
    pub link_radius_mm: f64,
    /// Starts of the search (each from a different stiffness).
    #[arg(long, default_value_t = 8)]
    pub starts: usize,
    /// Seed of the starts and the path search.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: DesignFormat,
    /// Draw the final shape, the end effector's path, the waypoints, the goal and the obstacles
    /// (front x-z and top x-y views) to this SVG or PNG file.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

fn per_module(values: &[f64], n: usize, name: &str) -> Result<Option<Vec<f64>>> {
    match values.len() {
        0 => Ok(None),
        1 => Ok(Some(vec![values[0]; 3 * n])),
        k if k == 3 * n => Ok(Some(values.to_vec())),
        k => Err(invalid(format!("--{name} has {k} values for {n} modules: give 1 or {} (N·m/rad)", 3 * n))),
    }
}

/// Refuses flags outside their ranges before any work is done.
fn check_flags(args: &DesignArgs) -> Result<()> {
    if let Some(p) = &args.plot {
        crate::plot::check_path(p)?;
    }
    if args.goal_mm.len() != 3 || args.goal_mm.iter().any(|v| !v.is_finite() || v.abs() > m_to_mm(MAX_LENGTH)) {
        let limit_mm = m_to_mm(MAX_LENGTH);
        return Err(invalid(format!("--goal-mm {:?}: give X,Y,Z in mm, each within {limit_mm} mm", args.goal_mm)));
    }
    for (name, v, hi) in [
        ("max-tension-n", args.max_tension_n, 1e5),
        ("clearance-mm", args.clearance_mm, 100.0),
        ("tolerance-mm", args.tolerance_mm, 100.0),
        ("link-radius-mm", args.link_radius_mm, 50.0),
    ] {
        if !v.is_finite() || v <= 0.0 || v > hi {
            return Err(invalid(format!("--{name} = {v}: must be positive and at most {hi}")));
        }
    }
    if matches!(args.path, Some(k) if !(2..=1000).contains(&k)) {
        return Err(invalid("--path K: give 2 to 1000 waypoints (rest and the goal's displacements included)"));
    }
    if args.starts == 0 || args.starts > 1000 {
        return Err(invalid("--starts: give 1 to 1000"));
    }
    Ok(())
}

/// The library's options from the flags, for a stack of `n` modules among `obstacles`.
fn options(args: &DesignArgs, n: usize, obstacles: Vec<Obstacle>) -> Result<DesignOptions> {
    let fixed = per_module(&args.fixed_stiffness, n, "fixed-stiffness")?;
    let closest = per_module(&args.closest_to, n, "closest-to")?;
    for s in fixed.iter().chain(&closest).flatten() {
        let (lo, hi) = DESIGN_STIFFNESS_RANGE;
        if !(lo..=hi).contains(s) {
            return Err(invalid(format!("stiffness {s} N·m/rad: the design range is {lo}-{hi} N·m/rad")));
        }
    }
    let objective = match (closest, args.objective) {
        (Some(s), _) => Objective::ClosestTo(s),
        (None, ObjectiveArg::Tension) => Objective::Tension,
        (None, ObjectiveArg::Energy) => Objective::Energy,
        (None, ObjectiveArg::Clearance) => Objective::Clearance,
    };
    Ok(DesignOptions {
        obstacles,
        link_radius: args.link_radius_mm * M_PER_MM,
        clearance_margin: args.clearance_mm * M_PER_MM,
        max_tension: args.max_tension_n,
        objective,
        fixed_stiffness: fixed,
        starts: args.starts,
        seed: args.seed,
        tolerance: args.tolerance_mm * M_PER_MM,
        path_waypoints: args.path.unwrap_or(0),
        ..DesignOptions::default()
    })
}

/// The design; a goal no design reaches is infeasible (with `--format json`, the closest
/// point found is printed first).
fn solve(
    solver: &mut ThreeTendonSolver,
    goal_mm: &[f64],
    options: &DesignOptions,
    format: DesignFormat,
) -> Result<ReachDesignResult> {
    let goal = [goal_mm[0] * M_PER_MM, goal_mm[1] * M_PER_MM, goal_mm[2] * M_PER_MM];
    match solver.design_reach(goal, options) {
        Ok(r) => Ok(r),
        Err(e @ OrigamiError::Unreachable { .. }) => {
            if format == DesignFormat::Json
                && let OrigamiError::Unreachable { nearest_mm, distance_mm, .. } = &e
            {
                let doc = json!({
                    "error": e.to_string(),
                    "nearest_end_effector_mm": nearest_mm,
                    "nearest_distance_mm": distance_mm,
                    "converged": false,
                });
                print(&format!("{doc}\n"))?;
            }
            Err(infeasible(e.to_string()))
        }
        Err(e) => Err(lib_error(e)),
    }
}

pub fn design_reach(args: DesignArgs) -> Result<()> {
    check_flags(&args)?;
    let modules = args.stack.build()?;
    let obstacles: Vec<Obstacle> = args.stack.obstacles()?;
    let options = options(&args, modules.len(), obstacles.clone())?;
    let mut solver = ThreeTendonSolver::try_new(modules.clone()).map_err(lib_error)?;
    let t0 = Instant::now();
    let result = solve(&mut solver, &args.goal_mm, &options, args.format)?;
    let solve_s = t0.elapsed().as_secs_f64();
    if let Some(p) = &args.plot {
        plot(p, &modules, &result, &obstacles, args.goal_mm.as_slice())?;
    }
    print(&match args.format {
        DesignFormat::Json => format!("{}\n", result_json(&result, &options, solve_s)),
        DesignFormat::Table => result_table(&result, solve_s)?,
    })?;
    if !result.converged {
        return Err(infeasible(
            "a design reaches the goal, but no collision-free tendon path to it was found (try more --starts or another --seed)",
        ));
    }
    Ok(())
}

/// The smallest clearance of the final shape and, with a path, along it, mm.
fn min_clearance_mm(r: &ReachDesignResult) -> f64 {
    (if r.path.is_empty() { r.min_clearance } else { r.min_clearance.min(r.path_min_clearance) }) / M_PER_MM
}

fn path_mm(r: &ReachDesignResult) -> Vec<[f64; 3]> {
    r.path.iter().map(|d| d.map(|v| v / M_PER_MM)).collect()
}

fn result_json(result: &ReachDesignResult, options: &DesignOptions, solve_s: f64) -> serde_json::Value {
    json!({
        "stiffness": result.stiffness,
        "tendon_mm": result.displacements.map(|v| v / M_PER_MM),
        "path_mm": path_mm(result),
        "end_effector_mm": result.solution.end_effector.map(|v| v / M_PER_MM),
        "error_mm": result.error / M_PER_MM,
        "min_clearance_mm": min_clearance_mm(result),
        "final_clearance_mm": result.min_clearance / M_PER_MM,
        "max_tension_n": result.max_tension,
        "tensions_n": result.solution.tensions,
        "energy_j": result.solution.energy,
        "objective": format!("{:?}", options.objective).split('(').next().unwrap_or("").to_lowercase(),
        "objective_value": result.objective,
        "solve_s": solve_s,
        "converged": result.converged,
        "iterations": result.iterations,
        "equilibrium_solves": result.solves,
    })
}

fn result_table(result: &ReachDesignResult, solve_s: f64) -> Result<String> {
    let mut t = String::new();
    let f = |v: &[f64]| v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ");
    writeln!(t, "stiffness S (N·m/rad)   {}", f(&result.stiffness))?;
    writeln!(t, "tendon D (mm)           {}", f(&result.displacements.map(|v| v / M_PER_MM)))?;
    let ee_mm = result.solution.end_effector.map(|v| v / M_PER_MM);
    writeln!(t, "end effector (mm)       {}   error {:.4} mm", f(&ee_mm), result.error / M_PER_MM)?;
    writeln!(t, "smallest clearance (mm) {:.3}", min_clearance_mm(result))?;
    writeln!(t, "largest tension (N)     {:.2}", result.max_tension)?;
    for (k, w) in path_mm(result).iter().enumerate() {
        writeln!(t, "path waypoint {k:>3} (mm)  {}", f(w))?;
    }
    writeln!(
        t,
        "converged               {}   ({:.2} s, {} equilibrium solves)",
        result.converged, solve_s, result.solves
    )?;
    Ok(t)
}

fn plot(
    path: &std::path::Path,
    modules: &[reconf_origami::ModuleGeometry],
    r: &ReachDesignResult,
    obstacles: &[Obstacle],
    goal_mm: &[f64],
) -> Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let joints = stack_joints(modules, r.solution.shapes());
        let track: Vec<[f64; 3]> = r.path_track.iter().map(|p| p.map(|v| v / M_PER_MM)).collect();
        let (left, right) = root.split_horizontally(600);
        for (area, (ia, ib), title) in
            [(left, (0usize, 2usize), "front view x-z (mm)"), (right, (0, 1), "top view x-y (mm)")]
        {
            let pts = joints.iter().flat_map(|(b, t)| b.iter().chain(t.iter()).copied()).chain(track.iter().copied());
            let (mut lo_a, mut hi_a, mut lo_b, mut hi_b) =
                (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for p in pts.chain(std::iter::once([goal_mm[0], goal_mm[1], goal_mm[2]])) {
                lo_a = lo_a.min(p[ia]);
                hi_a = hi_a.max(p[ia]);
                lo_b = lo_b.min(p[ib]);
                hi_b = hi_b.max(p[ib]);
            }
            let pad = 0.1 * (hi_a - lo_a).max(hi_b - lo_b).max(20.0);
            let mut chart = ChartBuilder::on(&area)
                .caption(title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(lo_a - pad..hi_a + pad, lo_b - pad..hi_b + pad)
                .map_err(plot_err)?;
            chart.configure_mesh().draw().map_err(plot_err)?;
            for o in obstacles {
                if let Obstacle::Cuboid { centre, half_extents, euler_xyz } = o
                    && euler_xyz.iter().all(|a| *a == 0.0)
                {
                    let c = centre.map(|v| v / M_PER_MM);
                    let h = half_extents.map(|v| v / M_PER_MM);
                    let rect = [(c[ia] - h[ia], c[ib] - h[ib]), (c[ia] + h[ia], c[ib] + h[ib])];
                    chart
                        .draw_series(std::iter::once(Rectangle::new(rect, RGBColor(120, 120, 120).filled())))
                        .map_err(plot_err)?;
                }
            }
            draw_links(&mut chart, modules, &joints, (ia, ib), GREEN)?;
            chart
                .draw_series(LineSeries::new(track.iter().map(|p| (p[ia], p[ib])), RED.stroke_width(2)))
                .map_err(plot_err)?;
            chart
                .draw_series(std::iter::once(Circle::new((goal_mm[ia], goal_mm[ib]), 5, BLACK.filled())))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    crate::plot::save(path, &svg)
}
