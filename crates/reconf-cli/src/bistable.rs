//! Subcommands for the tunable bistable module (chapter 3). Degrees, millimetres and
//! millijoules here; the library is SI.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use reconf_bistable::calibration::{self, Labelled, Param};
use reconf_bistable::error::{BistableError, NearestFeasible, Target};
use reconf_bistable::forward::{Equilibria, Kind};
use reconf_bistable::inverse::{self, InverseSolution};
use reconf_bistable::units::{deg_to_rad, j_to_mj, m_to_mm, mj_to_j, mm_to_m, rad_to_deg};
use reconf_bistable::{BistableModule, ModuleSpec, Tuning, feasible, phase, series};
use serde_json::{Value, json};

use crate::output::{Format, infeasible, invalid, print};
use crate::plot;

/// Where the module's parameters come from.
#[derive(Debug, Clone, Args)]
pub struct ModuleArgs {
    /// Module file (TOML, unit-named keys such as `k_b_mj`, `l_e_mm`, `lc_max_mm`). Accepted
    /// ranges: lengths (`l_t_mm`, `l_e_mm`, `l_in_mm`, `lc_max_mm`) up to 1000 mm, `k_b_mj`
    /// and `k_t_mj` up to 1e5 mJ/rad², `k_s_mj_per_mm2` up to 1e3 mJ/mm², `n_beams` 1-16.
    #[arg(long, value_name = "FILE.toml")]
    pub module: Option<PathBuf>,
    /// Override one parameter, e.g. `--set l_e_mm=21 --set n_beams=2` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

impl ModuleArgs {
    pub fn build(&self) -> Result<BistableModule> {
        let mut spec = match &self.module {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading module file {}", path.display()))
                    .map_err(|e| invalid(format!("{e:#}")))?;
                ModuleSpec::from_toml(&text).map_err(|e| invalid(format!("{}: {e}", path.display())))?
            }
            None => ModuleSpec::default(),
        };
        for assignment in &self.set {
            spec.set(assignment).map_err(lib_error)?;
        }
        spec.build().map_err(lib_error)
    }
}

/// Library errors to exit codes: bad input 2, infeasible 3, the rest 1.
pub fn lib_error(err: BistableError) -> anyhow::Error {
    match &err {
        BistableError::InvalidParameter { .. } | BistableError::ModuleFile(_) | BistableError::OutsideTuningBox(_) => {
            invalid(err.to_string())
        }
        BistableError::Infeasible { .. } => infeasible(err.to_string()),
        _ => anyhow::Error::new(err),
    }
}

fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

fn opt_mj(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |e| json!(round(j_to_mj(e), 9)))
}

/// The JSON description of one forward solution (shared by forward-el and inverse-el).
fn equilibria_json(eq: &Equilibria) -> Value {
    let (bl, br) = eq.barriers();
    json!({
        "theta_in_deg": round(rad_to_deg(eq.tuning.theta_in), 9),
        "lc_mm": if eq.tuning.l_c.is_finite() { json!(round(m_to_mm(eq.tuning.l_c), 9)) } else { Value::Null },
        "class": eq.class.code(),
        "resting_angles_deg": eq.resting_angles().map(|t| round(rad_to_deg(t), 9)).collect::<Vec<_>>(),
        "peak_deg": eq.peak().map(|p| round(rad_to_deg(p.theta), 9)),
        "barrier_left_mj": opt_mj(bl),
        "barrier_right_mj": opt_mj(br),
        "stationary_points": eq.stationary().iter().map(|p| json!({
            "theta_deg": round(rad_to_deg(p.theta), 9),
            "energy_mj": round(j_to_mj(p.energy), 9),
            "kind": match p.kind { Kind::Minimum => "minimum", Kind::Maximum => "maximum", Kind::Inflection => "inflection" },
        })).collect::<Vec<_>>(),
    })
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

fn equilibria_table(eq: &Equilibria) -> String {
    let (bl, br) = eq.barriers();
    let mut s = String::new();
    let lc = if eq.tuning.l_c.is_finite() { format!("{:.3} mm", m_to_mm(eq.tuning.l_c)) } else { "released".into() };
    let _ = writeln!(s, "tuning           theta_in = {:.3} deg, L_c = {lc}", rad_to_deg(eq.tuning.theta_in));
    let _ = writeln!(s, "class            {}", eq.class.code());
    let rest: Vec<String> = eq.resting_angles().map(|t| format!("{:.3}", rad_to_deg(t))).collect();
    let _ = writeln!(s, "resting angles   {} deg", rest.join(", "));
    let _ = writeln!(s, "peak             {} deg", fmt_opt(eq.peak().map(|p| rad_to_deg(p.theta)), 3));
    let _ = writeln!(s, "barrier left     {} mJ", fmt_opt(bl.map(j_to_mj), 3));
    let _ = writeln!(s, "barrier right    {} mJ", fmt_opt(br.map(j_to_mj), 3));
    let _ = writeln!(s, "stationary points (theta deg, U mJ, kind):");
    for p in eq.stationary() {
        let _ = writeln!(s, "  {:>10.3} {:>10.3}  {:?}", rad_to_deg(p.theta), j_to_mj(p.energy), p.kind);
    }
    s
}

fn csv_row_header() -> &'static str {
    "theta_in_deg,lc_mm,class,theta_l_deg,theta_r_deg,peak_deg,barrier_left_mj,barrier_right_mj\n"
}

fn equilibria_csv_row(eq: &Equilibria) -> String {
    let (bl, br) = eq.barriers();
    let angles: Vec<f64> = eq.resting_angles().collect();
    let (l, r) = match (eq.class.is_bistable(), angles.as_slice()) {
        (true, [l, r]) => (Some(*l), Some(*r)),
        (_, [one, ..]) if *one < 0.0 => (Some(*one), None),
        (_, [one, ..]) => (None, Some(*one)),
        _ => (None, None),
    };
    let f = |v: Option<f64>| v.map_or_else(String::new, |x| format!("{x:.6}"));
    format!(
        "{:.6},{},{},{},{},{},{},{}\n",
        rad_to_deg(eq.tuning.theta_in),
        if eq.tuning.l_c.is_finite() { format!("{:.6}", m_to_mm(eq.tuning.l_c)) } else { String::new() },
        eq.class.code(),
        f(l.map(rad_to_deg)),
        f(r.map(rad_to_deg)),
        f(eq.peak().map(|p| rad_to_deg(p.theta))),
        f(bl.map(j_to_mj)),
        f(br.map(j_to_mj)),
    )
}

// ---------------------------------------------------------------- forward-el

/// Predict the energy landscape at one tuning: class, resting angles, peak, barriers.
#[derive(Debug, Args)]
pub struct ForwardArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Initial bending angle of the beams, degrees.
    #[arg(long, allow_hyphen_values = true)]
    pub theta_in_deg: f64,
    /// Adjustable cable length, millimetres.
    #[arg(allow_hyphen_values = true, long)]
    pub lc_mm: f64,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
    /// Also write the energy landscape plot (SVG, or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
}

pub fn forward(args: ForwardArgs) -> Result<()> {
    let module = args.module.build()?;
    let eq = reconf_bistable::solve(&module, Tuning::from_deg_mm(args.theta_in_deg, args.lc_mm)).map_err(lib_error)?;
    if let Some(path) = &args.plot {
        plot::landscape(path, &module, &[eq])?;
    }
    match args.format {
        Format::Json => print(&format!("{}\n", equilibria_json(&eq))),
        Format::Csv => print(&format!("{}{}", csv_row_header(), equilibria_csv_row(&eq))),
        Format::Table => print(&equilibria_table(&eq)),
    }
}

// ---------------------------------------------------------------- inverse-el

/// Solve for the tuning (theta_in, L_c) that gives desired resting angles or energy barriers.
///
/// Give both `--theta-l-deg` and `--theta-r-deg` (bistable), or one of them with `--lc-mm`
/// or `--released-cable` (monostable), or `--barrier-left-mj` and `--barrier-right-mj`.
#[derive(Debug, Args)]
pub struct InverseArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Desired left resting angle, degrees (negative).
    #[arg(long, allow_hyphen_values = true)]
    pub theta_l_deg: Option<f64>,
    /// Desired right resting angle, degrees (positive).
    #[arg(long, allow_hyphen_values = true)]
    pub theta_r_deg: Option<f64>,
    /// Chosen cable length for a single (monostable) resting angle, millimetres.
    #[arg(allow_hyphen_values = true, long, conflicts_with = "released_cable")]
    pub lc_mm: Option<f64>,
    /// For a single resting angle: the cable is fully released (the spring never stretches).
    #[arg(long)]
    pub released_cable: bool,
    /// Desired left energy barrier, millijoules.
    #[arg(allow_hyphen_values = true, long, conflicts_with_all = ["theta_l_deg", "theta_r_deg"])]
    pub barrier_left_mj: Option<f64>,
    /// Desired right energy barrier, millijoules.
    #[arg(allow_hyphen_values = true, long, conflicts_with_all = ["theta_l_deg", "theta_r_deg"])]
    pub barrier_right_mj: Option<f64>,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

fn target_json(target: &Target) -> Value {
    match *target {
        Target::RestingAngles { theta_l, theta_r } => {
            json!({"theta_l_deg": round(rad_to_deg(theta_l), 6), "theta_r_deg": round(rad_to_deg(theta_r), 6)})
        }
        Target::SingleAngle { theta, l_c } => json!({
            "theta_deg": round(rad_to_deg(theta), 6),
            "lc_mm": if l_c.is_finite() { json!(round(m_to_mm(l_c), 6)) } else { Value::Null },
        }),
        Target::Barriers { left, right } => {
            json!({"barrier_left_mj": round(j_to_mj(left), 6), "barrier_right_mj": round(j_to_mj(right), 6)})
        }
    }
}

fn nearest_json(n: &NearestFeasible) -> Value {
    json!({
        "target": target_json(&n.target),
        "theta_in_deg": round(rad_to_deg(n.tuning.theta_in), 6),
        "lc_mm": round(m_to_mm(n.tuning.l_c), 6),
    })
}

fn nearest_text(n: &NearestFeasible) -> String {
    let what = match n.target {
        Target::RestingAngles { theta_l, theta_r } => {
            format!("resting angles ({:.2}, {:.2}) deg", rad_to_deg(theta_l), rad_to_deg(theta_r))
        }
        Target::SingleAngle { theta, .. } => format!("resting angle {:.2} deg", rad_to_deg(theta)),
        Target::Barriers { left, right } => format!("barriers ({:.3}, {:.3}) mJ", j_to_mj(left), j_to_mj(right)),
    };
    format!(
        "nearest feasible target: {what} at theta_in = {:.3} deg, L_c = {:.3} mm",
        rad_to_deg(n.tuning.theta_in),
        m_to_mm(n.tuning.l_c)
    )
}

pub fn inverse(args: InverseArgs) -> Result<()> {
    let module = args.module.build()?;
    let (target, result): (Target, reconf_bistable::Result<Vec<InverseSolution>>) = match (
        args.theta_l_deg,
        args.theta_r_deg,
        args.barrier_left_mj,
        args.barrier_right_mj,
    ) {
        (Some(l), Some(r), None, None) => {
            if args.lc_mm.is_some() || args.released_cable {
                return Err(invalid("two resting angles fix L_c: drop --lc-mm / --released-cable"));
            }
            let (l, r) = (deg_to_rad(l), deg_to_rad(r));
            (Target::RestingAngles { theta_l: l, theta_r: r }, inverse::for_resting_angles(&module, l, r))
        }
        (Some(a), None, None, None) | (None, Some(a), None, None) => {
            let l_c = match (args.lc_mm, args.released_cable) {
                (Some(lc), false) => mm_to_m(lc),
                (None, true) => f64::INFINITY,
                _ => return Err(invalid("one resting angle needs --lc-mm L or --released-cable")),
            };
            let theta = deg_to_rad(a);
            (Target::SingleAngle { theta, l_c }, inverse::for_single_angle(&module, theta, l_c).map(|s| vec![s]))
        }
        (None, None, Some(el), Some(er)) => {
            let (el, er) = (mj_to_j(el), mj_to_j(er));
            (Target::Barriers { left: el, right: er }, inverse::for_barriers(&module, el, er))
        }
        _ => {
            return Err(invalid(
                "give --theta-l-deg and --theta-r-deg, or one of them with --lc-mm, or --barrier-left-mj and --barrier-right-mj",
            ));
        }
    };
    match result {
        Ok(solutions) => {
            let items: Vec<Value> = solutions.iter().map(|s| equilibria_json(&s.equilibria)).collect();
            match args.format {
                Format::Json => print(&format!(
                    "{}\n",
                    json!({"feasible": true, "target": target_json(&target), "solutions": items})
                )),
                Format::Csv => {
                    let mut s = String::from(csv_row_header());
                    for sol in &solutions {
                        s.push_str(&equilibria_csv_row(&sol.equilibria));
                    }
                    print(&s)
                }
                Format::Table => {
                    let mut s = format!("{} solution(s)\n", solutions.len());
                    for (i, sol) in solutions.iter().enumerate() {
                        let _ = write!(s, "\nsolution {}\n{}", i + 1, equilibria_table(&sol.equilibria));
                    }
                    print(&s)
                }
            }
        }
        Err(BistableError::Infeasible { reason, nearest }) => {
            let hint = nearest.as_ref().map(nearest_text).unwrap_or_else(|| "no feasible target nearby".into());
            if args.format == Format::Json {
                print(&format!(
                    "{}\n",
                    json!({
                        "feasible": false,
                        "target": target_json(&target),
                        "solutions": [],
                        "reason": reason,
                        "nearest_feasible": nearest.as_ref().map(nearest_json),
                    })
                ))?;
            }
            Err(infeasible(format!("infeasible target: {reason}\n{hint}")))
        }
        Err(e) => Err(lib_error(e)),
    }
}

// ---------------------------------------------------------------- phase-diagram

/// Classify the (theta_in, L_c) tuning box into SB / AB / MS (Fig. 3.4) and trace the
/// bistable/monostable boundary exactly.
#[derive(Debug, Args)]
pub struct PhaseArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Grid points along theta_in (box edges included).
    #[arg(long, default_value_t = 201)]
    pub theta_in_steps: usize,
    /// Grid points along L_c (box edges included).
    #[arg(long, default_value_t = 161)]
    pub lc_steps: usize,
    /// Points on the traced boundary.
    #[arg(long, default_value_t = 200)]
    pub boundary_steps: usize,
    /// Print the traced boundary instead of the grid (csv: lc_mm,theta_in_deg,theta_fold_deg).
    #[arg(long)]
    pub boundary: bool,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
    /// Also write the phase diagram (SVG, or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
}

pub fn phase_diagram(args: PhaseArgs) -> Result<()> {
    let module = args.module.build()?;
    let bar = crate::progress::bar(args.lc_steps as u64, "phase grid");
    let grid = phase::phase_grid(&module, args.theta_in_steps, args.lc_steps, |_| bar.inc(1)).map_err(lib_error)?;
    bar.finish_and_clear();
    let boundary = phase::boundary_curve(&module, args.boundary_steps).map_err(lib_error)?;
    let threshold = m_to_mm(phase::symmetric_threshold_lc(&module));
    if let Some(path) = &args.plot {
        plot::phase(path, &module, &grid, &boundary)?;
    }
    let nt = grid.theta_in.len();
    if args.boundary {
        return match args.format {
            Format::Json => print(&format!("{}\n", boundary_json(&boundary, threshold))),
            _ => {
                let mut s = String::from("lc_mm,theta_in_deg,theta_fold_deg\n");
                for p in &boundary {
                    let _ = writeln!(
                        s,
                        "{:.6},{:.6},{:.6}",
                        m_to_mm(p.l_c),
                        rad_to_deg(p.theta_in_abs),
                        rad_to_deg(p.theta_fold)
                    );
                }
                print(&s)
            }
        };
    }
    match args.format {
        Format::Csv => {
            let mut s = String::with_capacity(32 * grid.classes.len());
            s.push_str("theta_in_deg,lc_mm,class\n");
            for (j, &lc) in grid.l_c.iter().enumerate() {
                for (i, &t) in grid.theta_in.iter().enumerate() {
                    let _ = writeln!(s, "{:.6},{:.6},{}", rad_to_deg(t), m_to_mm(lc), grid.class_at(i, j).code());
                }
            }
            print(&s)
        }
        Format::Json => {
            let classes: Vec<Vec<&str>> =
                (0..grid.l_c.len()).map(|j| (0..nt).map(|i| grid.class_at(i, j).code()).collect()).collect();
            print(&format!(
                "{}\n",
                json!({
                    "theta_in_deg": grid.theta_in.iter().map(|t| round(rad_to_deg(*t), 9)).collect::<Vec<_>>(),
                    "lc_mm": grid.l_c.iter().map(|l| round(m_to_mm(*l), 9)).collect::<Vec<_>>(),
                    "classes_by_lc": classes,
                    "boundary": boundary_json(&boundary, threshold),
                })
            ))
        }
        Format::Table => {
            let count = |code: &str| grid.classes.iter().filter(|c| c.code() == code).count();
            let mut s = format!(
                "phase grid {} x {} (theta_in x L_c): SB {} cells, AB {}, MS {}, boundary/other {}\n",
                nt,
                grid.l_c.len(),
                count("SB"),
                count("AB"),
                count("MS"),
                grid.classes.len() - count("SB") - count("AB") - count("MS")
            );
            let _ = writeln!(s, "bistable at theta_in = 0 only below L_c = {threshold:.3} mm");
            let _ = writeln!(s, "boundary (bistable for |theta_in| below):\n   L_c mm   |theta_in| deg");
            let stride = (boundary.len() / 12).max(1);
            for p in boundary.iter().step_by(stride) {
                let _ = writeln!(s, "  {:>7.3}   {:>8.3}", m_to_mm(p.l_c), rad_to_deg(p.theta_in_abs));
            }
            print(&s)
        }
    }
}

fn boundary_json(boundary: &[phase::BoundaryPoint], threshold_mm: f64) -> Value {
    json!({
        "symmetric_threshold_lc_mm": round(threshold_mm, 9),
        "points": boundary.iter().map(|p| json!({
            "lc_mm": round(m_to_mm(p.l_c), 9),
            "theta_in_abs_deg": round(rad_to_deg(p.theta_in_abs), 9),
            "theta_fold_deg": round(rad_to_deg(p.theta_fold), 9),
        })).collect::<Vec<_>>(),
    })
}

// ---------------------------------------------------------------- feasible-region

/// Trace the feasible regions of resting angles and energy barriers (Fig. 3.7, curves 1-8).
#[derive(Debug, Args)]
pub struct FeasibleArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Points per curve.
    #[arg(long, default_value_t = 60)]
    pub samples: usize,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
    /// Also write both regions (SVG, or PNG by extension).
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
}

pub fn feasible_region(args: FeasibleArgs) -> Result<()> {
    let module = args.module.build()?;
    let regions = feasible::feasible_regions(&module, args.samples).map_err(lib_error)?;
    if let Some(path) = &args.plot {
        plot::feasible(path, &regions)?;
    }
    let deg = |v: Option<f64>| v.map(|x| round(rad_to_deg(x), 6));
    let interval = |v: Option<(f64, f64)>| v.map(|(a, b)| [round(rad_to_deg(a), 6), round(rad_to_deg(b), 6)]);
    match args.format {
        Format::Json => {
            let curves: Vec<Value> = regions
                .curves
                .iter()
                .map(|c| {
                    json!({
                        "id": c.id,
                        "description": c.description,
                        "points": c.points.iter().map(|p| json!({
                            "theta_in_deg": round(rad_to_deg(p.tuning.theta_in), 6),
                            "lc_mm": round(m_to_mm(p.tuning.l_c), 6),
                            "theta_l_deg": deg(p.theta_l),
                            "theta_r_deg": deg(p.theta_r),
                            "barrier_left_mj": opt_mj(p.barrier_left),
                            "barrier_right_mj": opt_mj(p.barrier_right),
                        })).collect::<Vec<_>>(),
                    })
                })
                .collect();
            print(&format!(
                "{}\n",
                json!({
                    "curves": curves,
                    "monostable_theta_l_deg": interval(regions.monostable_left),
                    "monostable_theta_r_deg": interval(regions.monostable_right),
                })
            ))
        }
        Format::Csv => {
            let mut s =
                String::from("curve,theta_in_deg,lc_mm,theta_l_deg,theta_r_deg,barrier_left_mj,barrier_right_mj\n");
            let f = |v: Option<f64>| v.map_or_else(String::new, |x| format!("{x:.6}"));
            for c in &regions.curves {
                for p in &c.points {
                    let _ = writeln!(
                        s,
                        "{},{:.6},{:.6},{},{},{},{}",
                        c.id,
                        rad_to_deg(p.tuning.theta_in),
                        m_to_mm(p.tuning.l_c),
                        f(p.theta_l.map(rad_to_deg)),
                        f(p.theta_r.map(rad_to_deg)),
                        f(p.barrier_left.map(j_to_mj)),
                        f(p.barrier_right.map(j_to_mj)),
                    );
                }
            }
            print(&s)
        }
        Format::Table => {
            let mut s = String::from(
                "curve  points  theta_l range (deg)    theta_r range (deg)    E_l range (mJ)       E_r range (mJ)\n",
            );
            let range = |vals: Vec<f64>| {
                let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if lo.is_finite() { format!("[{lo:>8.2}, {hi:>8.2}]") } else { format!("{:^20}", "-") }
            };
            for c in &regions.curves {
                let _ = writeln!(
                    s,
                    "  ({})  {:>6}  {}   {}   {}   {}   {}",
                    c.id,
                    c.points.len(),
                    range(c.points.iter().filter_map(|p| p.theta_l.map(rad_to_deg)).collect()),
                    range(c.points.iter().filter_map(|p| p.theta_r.map(rad_to_deg)).collect()),
                    range(c.points.iter().filter_map(|p| p.barrier_left.map(j_to_mj)).collect()),
                    range(c.points.iter().filter_map(|p| p.barrier_right.map(j_to_mj)).collect()),
                    c.description
                );
            }
            if let Some((lo, _)) = regions.monostable_left {
                let _ = writeln!(s, "monostable theta_l reachable in [{:.2}, 0) deg", rad_to_deg(lo));
            }
            if let Some((_, hi)) = regions.monostable_right {
                let _ = writeln!(s, "monostable theta_r reachable in (0, {:.2}] deg", rad_to_deg(hi));
            }
            print(&s)
        }
    }
}

// ---------------------------------------------------------------- arm-sequence

/// Two modules in series on shared actuation cables (section 3.4.2): which transitions first.
#[derive(Debug, Args)]
pub struct ArmArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Module 1 (at the base): theta_in, degrees.
    #[arg(long, allow_hyphen_values = true)]
    pub m1_theta_in_deg: f64,
    /// Module 1: cable length, millimetres.
    #[arg(allow_hyphen_values = true, long)]
    pub m1_lc_mm: f64,
    /// Module 2 (outer): theta_in, degrees.
    #[arg(long, allow_hyphen_values = true)]
    pub m2_theta_in_deg: f64,
    /// Module 2: cable length, millimetres.
    #[arg(allow_hyphen_values = true, long)]
    pub m2_lc_mm: f64,
    /// Where both modules rest before the pull (left: the right cable pulls, shape C).
    #[arg(long, value_enum, default_value = "left")]
    pub start: StartWell,
    /// Also solve new cable lengths (theta_in kept) that make this module (1 or 2) go first.
    #[arg(long)]
    pub make_first: Option<u8>,
    /// Required barrier margin for --make-first (0.2: at most 80% of the other's barrier).
    #[arg(allow_hyphen_values = true, long, default_value_t = 0.2)]
    pub margin: f64,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum StartWell {
    Left,
    Right,
}

pub fn arm_sequence(args: ArmArgs) -> Result<()> {
    let module = args.module.build()?;
    let t1 = Tuning::from_deg_mm(args.m1_theta_in_deg, args.m1_lc_mm);
    let t2 = Tuning::from_deg_mm(args.m2_theta_in_deg, args.m2_lc_mm);
    for t in [t1, t2] {
        module.tuning_box.check(t).map_err(lib_error)?;
    }
    let start = match args.start {
        StartWell::Left => series::Well::Left,
        StartWell::Right => series::Well::Right,
    };
    let seq = series::predict([(&module, t1), (&module, t2)], start).map_err(lib_error)?;
    // a failed retune still prints the prediction, then exits 3
    let (retuned, retune_error) = match args.make_first {
        Some(first) => match series::retune_to_go_first([(&module, t1), (&module, t2)], start, first, args.margin) {
            Ok(t) => (Some(t), None),
            Err(e) => (None, Some(lib_error(e))),
        },
        None => (None, None),
    };
    let retuned_seq = match &retuned {
        Some(t) => Some(series::predict([(&module, t[0]), (&module, t[1])], start).map_err(lib_error)?),
        None => None,
    };
    let esc = |e: &series::Escape| {
        json!({
            "barrier_mj": round(j_to_mj(e.barrier), 6),
            "critical_moment_nmm": round(e.critical_moment * 1e3, 6),
            "from_angle_deg": round(rad_to_deg(e.from_angle), 6),
        })
    };
    let seq_json = |s: &series::Sequence| {
        json!({
            "first_by_barrier": s.first_by_barrier,
            "first_by_moment": s.first_by_moment,
            "shapes": s.shapes,
            "module_1": esc(&s.escapes[0]),
            "module_2": esc(&s.escapes[1]),
        })
    };
    let printed = match args.format {
        Format::Json | Format::Csv => {
            let mut v = seq_json(&seq);
            if let (Some(t), Some(s)) = (&retuned, &retuned_seq) {
                v["retuned"] = json!({
                    "m1_lc_mm": round(m_to_mm(t[0].l_c), 6),
                    "m2_lc_mm": round(m_to_mm(t[1].l_c), 6),
                    "sequence": seq_json(s),
                });
            }
            print(&format!("{v}\n"))
        }
        Format::Table => {
            let mut s = String::new();
            let _ = writeln!(
                s,
                "sequence         {} (module {} first by barrier, {} by moment)",
                seq.shapes, seq.first_by_barrier, seq.first_by_moment
            );
            for (k, e) in seq.escapes.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "module {}         leaves {:.2} deg over a {:.3} mJ barrier; snaps at {:.3} N mm",
                    k + 1,
                    rad_to_deg(e.from_angle),
                    j_to_mj(e.barrier),
                    e.critical_moment * 1e3
                );
            }
            if let (Some(t), Some(r)) = (&retuned, &retuned_seq) {
                let _ = writeln!(
                    s,
                    "retuned          L_c1 = {:.3} mm, L_c2 = {:.3} mm -> {}",
                    m_to_mm(t[0].l_c),
                    m_to_mm(t[1].l_c),
                    r.shapes
                );
            }
            print(&s)
        }
    };
    printed?;
    retune_error.map_or(Ok(()), Err)
}

// ---------------------------------------------------------------- calibrate

/// Fit module parameters (e.g. the unprinted l_e_mm, l_in_mm) to observations by least squares.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Parameters to fit, comma-separated module-file keys.
    #[arg(long, value_delimiter = ',', default_value = "l_e_mm,l_in_mm")]
    pub fit: Vec<String>,
    /// Observations: `thesis-forward`, `thesis-inverse`, or a TOML file with `[[observations]]`
    /// tables (`label`, `kind` = resting_angle | barrier | symmetric_threshold, and the
    /// unit-named fields theta_in_deg, lc_mm, side, value_deg / value_mj / value_mm, sigma_*).
    #[arg(long, default_value = "thesis-forward")]
    pub observations: String,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

#[derive(Debug, serde::Deserialize)]
struct ObservationFile {
    observations: Vec<Labelled>,
}

pub fn calibrate(args: CalibrateArgs) -> Result<()> {
    let module = args.module.build()?;
    let params: Vec<Param> =
        args.fit.iter().map(|k| Param::from_key(k.trim())).collect::<Result<_, _>>().map_err(lib_error)?;
    let observations = match args.observations.as_str() {
        "thesis-forward" => calibration::published::forward(),
        "thesis-inverse" => calibration::published::inverse(),
        path => {
            let text =
                std::fs::read_to_string(path).map_err(|e| invalid(format!("reading observations {path}: {e}")))?;
            toml::from_str::<ObservationFile>(&text).map_err(|e| invalid(format!("{path}: {e}")))?.observations
        }
    };
    let fit = calibration::calibrate(&module, &params, &observations).map_err(lib_error)?;
    match args.format {
        Format::Json | Format::Csv => print(&format!("{}\n", serde_json::to_value(&fit)?)),
        Format::Table => {
            let mut s = String::from("parameter            value        std dev\n");
            for p in &fit.parameters {
                let _ = writeln!(s, "{:<16} {:>12.5} {:>12.5}", p.name, p.value, p.std_dev);
            }
            let _ = writeln!(
                s,
                "chi2 = {:.3} with {} degrees of freedom ({} evaluations)\n",
                fit.chi2, fit.dof, fit.evaluations
            );
            let _ = writeln!(s, "{:<52} {:>10} {:>10} {:>8} {:>7}", "observation", "observed", "model", "sigma", "z");
            for r in &fit.residuals {
                let _ = writeln!(
                    s,
                    "{:<52} {:>10.3} {:>10.3} {:>8.3} {:>7.2}  {}",
                    r.label, r.observed, r.model, r.sigma, r.normalized, r.unit
                );
            }
            print(&s)
        }
    }
}

// ---------------------------------------------------------------- demo

/// The main job on the built-in default: the thesis prototype's forward model, inverse
/// solves, phase diagram and feasible regions, with plots written to --out.
#[derive(Debug, Args)]
pub struct DemoArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Folder for the plots.
    #[arg(long, default_value = "demo-output")]
    pub out: PathBuf,
}

pub fn demo(args: DemoArgs) -> Result<()> {
    let module = args.module.build()?;
    let spec = ModuleSpec::describe(&module);
    let mut s = String::from("reconf: tunable bistable module (thesis prototype, preset thesis-forward)\n");
    let _ = writeln!(
        s,
        "  k_b = {:.3} mJ/rad^2 x{n}, k_t = {:.3} mJ/rad^2 x{n}, k_s = {:.4} mJ/mm^2, L_t = {:.1} mm, L_e = {:.3} mm, L_in = {:.3} mm\n",
        spec.k_b_mj.unwrap_or_default(),
        spec.k_t_mj.unwrap_or_default(),
        spec.k_s_mj_per_mm2.unwrap_or_default(),
        spec.l_t_mm.unwrap_or_default(),
        spec.l_e_mm.unwrap_or_default(),
        spec.l_in_mm.unwrap_or_default(),
        n = module.n_beams
    );
    let _ = writeln!(s, "forward model at the tunings of sections 3.4.1 and 3.4.3:");
    let _ = writeln!(s, "  theta_in deg  L_c mm  class  theta_l deg  theta_r deg   E_l mJ   E_r mJ   (published)");
    let cases = [
        (-45.0, 10.0, "E_l 77.2"),
        (-22.5, 18.0, "E_l 35.0"),
        (-30.0, 25.0, "E_l 22.5, E_r 0.7"),
        (-90.0, 15.0, "E_l 91.5"),
        (90.0, 8.0, "E_r 161.2 (not reproduced)"),
    ];
    let mut plotted = Vec::new();
    for (t, l, published) in cases {
        let eq = reconf_bistable::solve(&module, Tuning::from_deg_mm(t, l)).map_err(lib_error)?;
        let (bl, br) = eq.barriers();
        let (al, ar) = eq.bistable_angles().map_or((None, None), |(a, b)| (Some(a), Some(b)));
        let _ = writeln!(
            s,
            "  {:>12.1} {:>7.1}  {:>5}  {:>11} {:>11}  {:>7} {:>8}   ({published})",
            t,
            l,
            eq.class.code(),
            fmt_opt(al.map(rad_to_deg), 2),
            fmt_opt(ar.map(rad_to_deg), 2),
            fmt_opt(bl.map(j_to_mj), 2),
            fmt_opt(br.map(j_to_mj), 2)
        );
        plotted.push(eq);
    }
    let _ = writeln!(
        s,
        "  symmetric threshold: bistable at theta_in = 0 below L_c = {:.2} mm (published 36.1)\n",
        m_to_mm(phase::symmetric_threshold_lc(&module))
    );
    let report = |target: String, result: reconf_bistable::Result<Vec<InverseSolution>>| -> String {
        match result {
            Ok(sols) => sols
                .iter()
                .map(|sol| {
                    format!(
                        "  {target} -> theta_in = {:>7.2} deg, L_c = {:>6.2} mm\n",
                        rad_to_deg(sol.tuning.theta_in),
                        m_to_mm(sol.tuning.l_c)
                    )
                })
                .collect(),
            Err(e) => format!("  {target}: {e}\n"),
        }
    };
    s.push_str("inverse solve, desired resting angles -> tuning:\n");
    for (a, b, printed) in
        [(-90.0, 60.0, "(-57.39, 27.11)"), (-120.0, 60.0, "(-88.4, 13.4)"), (-90.0, 90.0, "(0, 21.2)")]
    {
        let line = report(
            format!("({a:>6.1}, {b:>5.1}) deg"),
            inverse::for_resting_angles(&module, deg_to_rad(a), deg_to_rad(b)),
        );
        s += &format!("{}   (thesis prints {printed}; see docs/bistable-model.md)\n", line.trim_end());
    }
    s.push_str("inverse solve, desired barriers -> tuning:\n");
    for (el, er) in [(50.0, 50.0), (25.0, 80.0)] {
        s += &report(format!("({el:>5.1}, {er:>5.1}) mJ"), inverse::for_barriers(&module, mj_to_j(el), mj_to_j(er)));
    }
    let landscape_path = args.out.join("energy-landscape.svg");
    plot::landscape(&landscape_path, &module, &plotted[..3])?;
    let grid = phase::phase_grid(&module, 201, 161, |_| {}).map_err(lib_error)?;
    let boundary = phase::boundary_curve(&module, 200).map_err(lib_error)?;
    let phase_path = args.out.join("phase-diagram.svg");
    plot::phase(&phase_path, &module, &grid, &boundary)?;
    let regions = feasible::feasible_regions(&module, 60).map_err(lib_error)?;
    let feasible_path = args.out.join("feasible-regions.svg");
    plot::feasible(&feasible_path, &regions)?;
    let _ = writeln!(s, "\nplots: {}, {}, {}", landscape_path.display(), phase_path.display(), feasible_path.display());
    print(&s)
}
