//! `enumerate-shapes` (chapter 2, Fig. 2.6): all 8^N final shapes of a stack under the
//! central tendon, as the top plate's position (mm) and normal, printed and plotted.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use plotters::prelude::*;
use reconf_origami::FinalShapeTable;
use reconf_origami::central::DEFAULT_SOFT_STIFFNESS;
use reconf_units::M_PER_MM;
use serde_json::{Value, json};

use crate::errors::{invalid, lib_error};
use crate::origami::StackArgs;
use crate::output::{Format, print, r6};
use crate::plot::{plot_err, save};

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

/// One final shape: the SVJ states of each module, the top plate's centre (mm) and normal.
struct Shape {
    states: Vec<u8>,
    position_mm: [f64; 3],
    normal: [f64; 3],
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
    let shapes: Vec<Shape> = table
        .iter()
        .map(|s| {
            let p = s.pose.translation / M_PER_MM;
            let nrm = s.pose.normal();
            Shape { states: s.states[..n].to_vec(), position_mm: [p.x, p.y, p.z], normal: [nrm.x, nrm.y, nrm.z] }
        })
        .collect();
    if let Some(path) = &args.plot {
        plot_scatter(path, &shapes, n)?;
    }
    let text = match args.format {
        Format::Json => {
            let items: Vec<Value> = shapes
                .iter()
                .map(
                    |s| json!({ "states": s.states, "position_mm": s.position_mm.map(r6), "normal": s.normal.map(r6) }),
                )
                .collect();
            format!("{}\n", json!({ "modules": n, "count": items.len(), "shapes": items }))
        }
        Format::Csv | Format::Table => {
            let mut out = String::from("states,x_mm,y_mm,z_mm,nx,ny,nz\n");
            for s in &shapes {
                let code = s.states.iter().map(|v| v.to_string()).collect::<Vec<_>>().join("-");
                let ([x, y, z], [nx, ny, nz]) = (s.position_mm, s.normal);
                let _ = writeln!(out, "{code},{x:.4},{y:.4},{z:.4},{nx:.5},{ny:.5},{nz:.5}");
            }
            out
        }
    };
    print(&text)
}

/// The top-plate centres and normals in a front view (x-z) and a 3D view like Fig. 2.6.
fn plot_scatter(path: &Path, shapes: &[Shape], n_modules: usize) -> Result<()> {
    let points: Vec<([f64; 3], [f64; 3])> = shapes.iter().map(|s| (s.position_mm, s.normal)).collect();
    let mut svg = String::new();
    {
        let span = points.iter().flat_map(|(p, _)| p.iter().map(|v| v.abs())).fold(10.0, f64::max) * 1.1;
        let root = SVGBackend::with_string(&mut svg, (1100, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (left, right) = root.split_horizontally(500);
        draw_front(&left, &points, n_modules, span)?;
        draw_3d(&right, &points, span)?;
        root.present().map_err(plot_err)?;
    }
    save(path, &svg)
}

fn draw_front<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[([f64; 3], [f64; 3])],
    n_modules: usize,
    span: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let normal_len = span * 0.08;
    let mut chart = ChartBuilder::on(area)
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
    Ok(())
}

/// plotters' vertical axis is its y, so the points go in as (x, z, y).
fn draw_3d<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[([f64; 3], [f64; 3])],
    span: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let normal_len = span * 0.08;
    let mut chart3 = ChartBuilder::on(area)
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
    Ok(())
}
