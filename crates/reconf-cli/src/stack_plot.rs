//! Drawings of an origami stack: its links and plates in front (x-z) and top (x-y) views,
//! for `solve-shape --plot`, `simulate --plot` and `design-reach --plot`.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use reconf_origami::{ModuleGeometry, ModuleShape, Pose};
use reconf_units::M_PER_MM;

use crate::plot::{plot_err, save};

/// Three joint positions, mm.
pub(crate) type Triangle = [[f64; 3]; 3];

/// Joint positions of the whole stack in the base frame (mm): per module, bottom and top
/// joints.
pub(crate) fn stack_joints(modules: &[ModuleGeometry], shapes: &[ModuleShape]) -> Vec<(Triangle, Triangle)> {
    let mut acc = Pose::IDENTITY;
    let mut out = Vec::new();
    for (g, s) in modules.iter().zip(shapes) {
        let base = acc.compose(&Pose::translation_z(g.plate_offset()));
        let bottom = g.bottom_joints().map(|p| {
            let v = base.transform_point(&p) / M_PER_MM;
            [v.x, v.y, v.z]
        });
        let top = s.top_joints.map(|p| {
            let v = base.transform_point(&p) / M_PER_MM;
            [v.x, v.y, v.z]
        });
        out.push((bottom, top));
        acc = acc.compose(&g.outer_pose(s));
    }
    out
}

/// Draws the stack in `shapes` with its end effector `ee_mm` to an SVG or PNG file.
pub(crate) fn plot_stack(
    path: &Path,
    modules: &[ModuleGeometry],
    shapes: &[ModuleShape],
    ee_mm: [f64; 3],
) -> Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        draw_stack_on(&root, modules, shapes, ee_mm)?;
        root.present().map_err(plot_err)?;
    }
    save(path, &svg)
}

/// The stack's links (vertical black, diagonal red) and plates (blue) in front (x-z) and top
/// (x-y) views side by side on `root`, the end effector `ee_mm` in green.
pub(crate) fn draw_stack_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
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
        chart.draw_series(std::iter::once(Circle::new((ee_mm[ia], ee_mm[ib]), 4, GREEN.filled()))).map_err(plot_err)?;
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
