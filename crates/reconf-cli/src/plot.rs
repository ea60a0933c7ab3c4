//! Plots of the bistable module's energy landscape, phase diagram and feasible regions, and
//! the one way every plot is written: drawn as SVG by plotters; a `.png` path is rasterised
//! from that SVG by resvg with the system's fonts; any other extension is refused.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;
use reconf_bistable::feasible::FeasibleRegions;
use reconf_bistable::forward::{Class, Equilibria, Kind};
use reconf_bistable::phase::{BoundaryPoint, PhaseGrid, linspace};
use reconf_bistable::{BistableModule, EnergyLandscape};
use reconf_units::{j_to_mj, m_to_mm, rad_to_deg};

/// A plotters or resvg failure as the CLI reports it.
pub(crate) fn plot_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e}")
}

/// Refuses a plot path that is neither `.svg` nor `.png` (before any work is done).
pub fn check_path(path: &Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg" | "png") => Ok(()),
        _ => Err(crate::errors::invalid(format!("plot path {} must end in .svg or .png", path.display()))),
    }
}

/// Writes the drawn SVG to `path`: as is for `.svg`, rasterised for `.png`.
pub fn save(path: &Path, svg: &str) -> Result<()> {
    check_path(path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => std::fs::write(path, svg).with_context(|| format!("writing {}", path.display())),
        Some("png") => {
            let mut options = resvg::usvg::Options::default();
            options.fontdb_mut().load_system_fonts();
            // plotters asks for "sans-serif"; map it to a sans face this system has
            let families: Vec<String> =
                options.fontdb.faces().flat_map(|f| f.families.iter().map(|(name, _)| name.clone())).collect();
            let preferred = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Arial"];
            match preferred
                .iter()
                .find(|p| families.iter().any(|f| f == *p))
                .map(|p| p.to_string())
                .or(families.first().cloned())
            {
                Some(family) => options.fontdb_mut().set_sans_serif_family(family),
                None => eprintln!("warning: no system fonts found; the PNG's text is left out (SVG keeps it)"),
            }
            let tree = resvg::usvg::Tree::from_str(svg, &options).map_err(plot_err)?;
            let size = tree.size().to_int_size();
            let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
                .ok_or_else(|| anyhow::anyhow!("plot has an empty size"))?;
            pixmap.fill(resvg::tiny_skia::Color::WHITE);
            resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
            pixmap.save_png(path).map_err(plot_err).with_context(|| format!("writing {}", path.display()))
        }
        _ => Err(crate::errors::invalid(format!("plot path {} must end in .svg or .png", path.display()))),
    }
}

/// Points of one plotted line, (x, y) in plot units.
type Polyline = Vec<(f64, f64)>;

const PALETTE: [RGBColor; 6] = [BLACK, RED, BLUE, GREEN, MAGENTA, CYAN];

/// U(theta) (total, beam + tube, spring) for each solution, stationary points marked.
pub fn landscape(path: &Path, module: &BistableModule, solutions: &[Equilibria]) -> Result<()> {
    let mut svg = String::new();
    {
        let thetas: Vec<f64> = linspace(module.bend_min, module.bend_max, 641).collect();
        let curves: Vec<(Polyline, Polyline)> = solutions
            .iter()
            .map(|eq| {
                let land = EnergyLandscape::new(*module, eq.tuning);
                let total = thetas.iter().map(|&t| (rad_to_deg(t), j_to_mj(land.energy(t)))).collect();
                let spring = thetas.iter().map(|&t| (rad_to_deg(t), j_to_mj(land.at(t).spring_energy))).collect();
                (total, spring)
            })
            .collect();
        let y_max = curves.iter().flat_map(|(t, _)| t.iter().map(|p| p.1)).fold(1.0, f64::max) * 1.05;
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Energy landscape U(theta); faint: spring part U_s; squares: wells, dots: peaks",
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(rad_to_deg(module.bend_min)..rad_to_deg(module.bend_max), 0.0..y_max)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("bending angle theta (deg)")
            .y_desc("strain energy (mJ)")
            .draw()
            .map_err(plot_err)?;
        for (k, (eq, (total, spring))) in solutions.iter().zip(&curves).enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let label = format!(
                "theta_in = {:.1} deg, L_c = {:.1} mm ({})",
                rad_to_deg(eq.tuning.theta_in),
                m_to_mm(eq.tuning.l_c),
                eq.class.code()
            );
            chart
                .draw_series(LineSeries::new(total.iter().copied(), color.stroke_width(2)))
                .map_err(plot_err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            chart.draw_series(LineSeries::new(spring.iter().copied(), color.mix(0.4))).map_err(plot_err)?;
            chart
                .draw_series(eq.stationary().iter().map(|p| {
                    let at = (rad_to_deg(p.theta), j_to_mj(p.energy));
                    match p.kind {
                        Kind::Minimum => {
                            Rectangle::new([(at.0 - 2.0, at.1 - 1.0), (at.0 + 2.0, at.1 + 1.0)], color.filled())
                                .into_dyn()
                        }
                        _ => Circle::new(at, 4, color.filled()).into_dyn(),
                    }
                }))
                .map_err(plot_err)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    save(path, &svg)
}

/// The classified grid as coloured cells with the exact boundary on top (Fig. 3.4).
pub fn phase(path: &Path, module: &BistableModule, grid: &PhaseGrid, boundary: &[BoundaryPoint]) -> Result<()> {
    let mut svg = String::new();
    {
        let b = module.tuning_box;
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (t0, t1) = (rad_to_deg(b.theta_in_min), rad_to_deg(b.theta_in_max));
        let (l0, l1) = (m_to_mm(b.l_c_min), m_to_mm(b.l_c_max));
        let mut chart = ChartBuilder::on(&root)
            .caption("Phase diagram: SB (black line), AB (blue), MS (grey)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(t0..t1, l0..l1)
            .map_err(plot_err)?;
        chart.configure_mesh().x_desc("theta_in (deg)").y_desc("L_c (mm)").draw().map_err(plot_err)?;
        let nt = grid.theta_in.len();
        let dt = (t1 - t0) / (nt.max(2) - 1) as f64;
        let dl = (l1 - l0) / (grid.l_c.len().max(2) - 1) as f64;
        let color = |c: Class| match c {
            Class::SymmetricBistable => BLACK.mix(0.9),
            Class::AsymmetricBistable => RGBColor(120, 160, 230).mix(1.0),
            Class::Monostable => RGBColor(220, 220, 220).mix(1.0),
            _ => RED.mix(1.0),
        };
        chart
            .draw_series(grid.l_c.iter().enumerate().flat_map(|(j, &lc)| {
                grid.theta_in.iter().enumerate().map(move |(i, &t)| {
                    let (x, y) = (rad_to_deg(t), m_to_mm(lc));
                    Rectangle::new(
                        [(x - dt / 2.0, y - dl / 2.0), (x + dt / 2.0, y + dl / 2.0)],
                        color(grid.class_at(i, j)).filled(),
                    )
                })
            }))
            .map_err(plot_err)?;
        for sign in [-1.0, 1.0] {
            chart
                .draw_series(LineSeries::new(
                    boundary.iter().map(|p| (sign * rad_to_deg(p.theta_in_abs), m_to_mm(p.l_c))),
                    BLACK.stroke_width(2),
                ))
                .map_err(plot_err)?;
        }
        let threshold = boundary.last().map_or(l0, |p| m_to_mm(p.l_c));
        chart.draw_series(LineSeries::new([(0.0, l0), (0.0, threshold)], BLACK.stroke_width(3))).map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    save(path, &svg)
}

/// Fig. 3.7: resting-angle region (left) and barrier region (right), curves 1-6.
pub fn feasible(path: &Path, regions: &FeasibleRegions) -> Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (left, right) = root.split_horizontally(600);
        let bistable: Vec<_> = regions.curves.iter().filter(|c| c.id <= 6).collect();
        let angles: Vec<Vec<(f64, f64)>> = bistable
            .iter()
            .map(|c| c.points.iter().filter_map(|p| Some((rad_to_deg(p.theta_l?), rad_to_deg(p.theta_r?)))).collect())
            .collect();
        let energies: Vec<Vec<(f64, f64)>> = bistable
            .iter()
            .map(|c| {
                c.points.iter().filter_map(|p| Some((j_to_mj(p.barrier_left?), j_to_mj(p.barrier_right?)))).collect()
            })
            .collect();
        let bounds = |sets: &[Vec<(f64, f64)>]| {
            sets.iter().flatten().fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |acc, &(x, y)| {
                (acc.0.min(x), acc.1.max(x), acc.2.min(y), acc.3.max(y))
            })
        };
        for (area, sets, title, xd, yd, legend_at) in [
            (
                &left,
                &angles,
                "Feasible resting angles",
                "theta_l (deg)",
                "theta_r (deg)",
                SeriesLabelPosition::LowerLeft,
            ),
            (&right, &energies, "Feasible energy barriers", "E_l (mJ)", "E_r (mJ)", SeriesLabelPosition::UpperRight),
        ] {
            let (x0, x1, y0, y1) = bounds(sets);
            if x0 > x1 {
                continue;
            }
            let pad = |a: f64, b: f64| ((b - a) * 0.05).max(1.0);
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(x0 - pad(x0, x1)..x1 + pad(x0, x1), y0 - pad(y0, y1)..y1 + pad(y0, y1))
                .map_err(plot_err)?;
            chart.configure_mesh().x_desc(xd).y_desc(yd).draw().map_err(plot_err)?;
            for (k, (curve, pts)) in bistable.iter().zip(sets.iter()).enumerate() {
                if pts.is_empty() {
                    continue; // e.g. curves 2 and 3 when theta_in = +-180 deg is never bistable
                }
                let color = PALETTE[k % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                    .map_err(plot_err)?
                    .label(format!("({}) {}", curve.id, curve.description))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .position(legend_at)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    save(path, &svg)
}
