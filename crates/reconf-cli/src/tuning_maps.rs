//! `phase-diagram` and `feasible-region` (chapter 3, Figs. 3.4 and 3.7): maps of the bistable
//! module over its tuning box.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use reconf_bistable::{feasible, phase};
use reconf_units::{j_to_mj, m_to_mm, rad_to_deg};
use serde_json::{Value, json};

use crate::bistable::{ModuleArgs, opt_mj};
use crate::errors::lib_error;
use crate::output::{Format, print, round};
use crate::plot;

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
    print(&match args.format {
        Format::Json => format!("{}\n", feasible_json(&regions)),
        Format::Csv => feasible_csv(&regions),
        Format::Table => feasible_table(&regions),
    })
}

fn feasible_json(regions: &feasible::FeasibleRegions) -> Value {
    let deg = |v: Option<f64>| v.map(|x| round(rad_to_deg(x), 6));
    let interval = |v: Option<(f64, f64)>| v.map(|(a, b)| [round(rad_to_deg(a), 6), round(rad_to_deg(b), 6)]);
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
    json!({
        "curves": curves,
        "monostable_theta_l_deg": interval(regions.monostable_left),
        "monostable_theta_r_deg": interval(regions.monostable_right),
    })
}

fn feasible_csv(regions: &feasible::FeasibleRegions) -> String {
    let mut s = String::from("curve,theta_in_deg,lc_mm,theta_l_deg,theta_r_deg,barrier_left_mj,barrier_right_mj\n");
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
    s
}

fn feasible_table(regions: &feasible::FeasibleRegions) -> String {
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
    s
}
