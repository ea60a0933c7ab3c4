//! The tunable bistable module at the command line (chapter 3): where the module comes from
//! (`--module`, `--set`), one tuning's equilibria as JSON, CSV and table, and the commands
//! `forward-el` and `inverse-el`. Degrees, millimetres and millijoules here; the library is SI.
//! The other bistable commands: `tuning_maps` (phase diagram, feasible regions), `arm`
//! (two modules in series), `calibrate`, `demo`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use reconf_bistable::error::{BistableError, NearestFeasible, Target};
use reconf_bistable::forward::{Equilibria, Kind};
use reconf_bistable::inverse::{self, InverseSolution};
use reconf_bistable::{BistableModule, ModuleSpec, Tuning};
use reconf_units::{deg_to_rad, j_to_mj, m_to_mm, mj_to_j, mm_to_m, rad_to_deg};
use serde_json::{Value, json};

use crate::errors::{file_error, infeasible, invalid, lib_error, read_input};
use crate::output::{Format, print, round};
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
            Some(path) => ModuleSpec::from_toml(&read_input(path, "module file")?).map_err(|e| file_error(path, e))?,
            None => ModuleSpec::default(),
        };
        for assignment in &self.set {
            spec.set(assignment).map_err(lib_error)?;
        }
        spec.build().map_err(lib_error)
    }
}

pub(crate) fn opt_mj(v: Option<f64>) -> Value {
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

pub(crate) fn fmt_opt(v: Option<f64>, digits: usize) -> String {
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
