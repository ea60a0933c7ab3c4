//! `demo`: the main job on the thesis prototype (forward model, inverse solves, phase
//! diagram, feasible regions) with its plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use reconf_bistable::forward::Equilibria;
use reconf_bistable::inverse::{self, InverseSolution};
use reconf_bistable::{BistableModule, ModuleSpec, Tuning, feasible, phase};
use reconf_units::{deg_to_rad, j_to_mj, m_to_mm, mj_to_j, rad_to_deg};

use crate::bistable::{ModuleArgs, fmt_opt};
use crate::errors::lib_error;
use crate::output::print;
use crate::plot;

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
    let plotted = demo_forward(&module, &mut s)?;
    demo_inverse(&module, &mut s);
    let paths = demo_plots(&module, &args.out, &plotted)?;
    let _ = writeln!(s, "\nplots: {}", paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "));
    print(&s)
}

/// The forward model at the thesis's tunings beside the published values; the solved
/// equilibria.
fn demo_forward(module: &BistableModule, s: &mut String) -> Result<Vec<Equilibria>> {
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
        let eq = reconf_bistable::solve(module, Tuning::from_deg_mm(t, l)).map_err(lib_error)?;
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
        m_to_mm(phase::symmetric_threshold_lc(module))
    );
    Ok(plotted)
}

/// Inverse solves for the thesis's resting angles and barriers.
fn demo_inverse(module: &BistableModule, s: &mut String) {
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
            inverse::for_resting_angles(module, deg_to_rad(a), deg_to_rad(b)),
        );
        *s += &format!("{}   (thesis prints {printed}; see docs/bistable-model.md)\n", line.trim_end());
    }
    s.push_str("inverse solve, desired barriers -> tuning:\n");
    for (el, er) in [(50.0, 50.0), (25.0, 80.0)] {
        *s += &report(format!("({el:>5.1}, {er:>5.1}) mJ"), inverse::for_barriers(module, mj_to_j(el), mj_to_j(er)));
    }
}

/// The landscape, phase diagram and feasible regions in `out`; their paths.
fn demo_plots(module: &BistableModule, out: &Path, plotted: &[Equilibria]) -> Result<[PathBuf; 3]> {
    let landscape_path = out.join("energy-landscape.svg");
    plot::landscape(&landscape_path, module, &plotted[..3])?;
    let grid = phase::phase_grid(module, 201, 161, |_| {}).map_err(lib_error)?;
    let boundary = phase::boundary_curve(module, 200).map_err(lib_error)?;
    let phase_path = out.join("phase-diagram.svg");
    plot::phase(&phase_path, module, &grid, &boundary)?;
    let regions = feasible::feasible_regions(module, 60).map_err(lib_error)?;
    let feasible_path = out.join("feasible-regions.svg");
    plot::feasible(&feasible_path, &regions)?;
    Ok([landscape_path, phase_path, feasible_path])
}
