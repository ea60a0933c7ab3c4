//! `simulate-robot`: the quadruped of section 2.4 in the physics simulation, driven by the
//! controller's own gait sequencers. Millimetres, mm/s, degrees and joules at this edge.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use plotters::prelude::*;
use reconf_record::RobotRecorder;
use reconf_record::foxglove::Level;
use reconf_robot::gait::{Sample, default_body_displacement_m, default_displacement_m, default_speed_m_s};
use reconf_robot::{CycleReport, GaitReport, GaitRun, Observation, Robot, RobotError, RobotFile, run_gait_observed};
use reconf_units::{m_to_mm, mm_to_m};
use serde_json::json;

use crate::errors::{interrupted_error, lib_error, read_input};
use crate::hw::GaitArg;
use crate::output::{Format, print, round};
use crate::recording::report_recording;

/// `simulate-robot`: run a gait on the simulated quadruped and report each cycle.
///
/// The controller's code (arming, zeroing, heater leases, the gait sequencer) drives
/// simulated gearmotors and heated joints; the set-up the thesis does by hand (contract the
/// body, collapse or bend module 1, soften the gait's joints) runs first and is reported as
/// `setup_s` (joints take 20 s to soften and minutes to cool; the physics waits meanwhile).
#[derive(Debug, Clone, Args)]
pub struct RobotArgs {
    /// The gait.
    #[arg(long, value_enum)]
    pub gait: GaitArg,
    /// Robot file (TOML: `[body]`, `[legs]`, `[central]`, `[contact]`, `[svj]`); defaults from
    /// the thesis where it gives them, the rest stated in the docs.
    #[arg(long, value_name = "FILE.toml")]
    pub robot: Option<PathBuf>,
    /// Gait cycles to run (1.8 s walking and crawling, 7.0 s inching).
    #[arg(long, default_value_t = 3)]
    pub cycles: u16,
    /// Motor (tendon) speed, mm/s; default the thesis's (walk 18.6, crawl 42.3; inch 25,
    /// from its phase times).
    #[arg(long, value_name = "MM_S")]
    pub motor_speed_mm_s: Option<f64>,
    /// Tendon displacement of an actuated leg, mm; default walk 5, crawl 3, inch 25 (the
    /// thesis does not print them).
    #[arg(long, value_name = "MM")]
    pub displacement_mm: Option<f64>,
    /// Tendon displacement of the body motor, mm: inching contracts the central body by it
    /// (default 50 of its 58 mm); walking and crawling keep the body still (default 0).
    #[arg(long, value_name = "MM")]
    pub body_displacement_mm: Option<f64>,
    /// Legs the gait actuates (the others hold still, their gait joints rigid). One side only
    /// turns the robot: crawling on the left legs turns it right by about 7 deg per cycle.
    #[arg(long, value_enum, default_value_t = crate::hw::LegSet::All)]
    pub legs: crate::hw::LegSet,
    /// Output format: per cycle and overall (table, csv) or `{"cycles", "overall", ...}` (json).
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Plot of the run (top view of the centre of mass and the feet, forward distance over time).
    #[arg(long, value_name = "FILE.svg|png")]
    pub plot: Option<PathBuf>,
    /// Record the gait (every 0.1 s: body and plate frames, a 3D scene of bodies, plates, links
    /// and tendons, `/robot` with the centre of mass, heading, windings and feet in mm; each
    /// set-up step and cycle on `/log`) to an MCAP file for Foxglove. Log times are the
    /// controller's clock, set-up first. Ctrl-C stops the run and finishes the file.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub record_opts: crate::recording::RecordOpts,
}

/// Runs the command.
pub fn simulate_robot(args: RobotArgs) -> Result<()> {
    if let Some(p) = &args.plot {
        crate::plot::check_path(p)?;
    }
    let file = match &args.robot {
        Some(path) => RobotFile::from_toml(&read_input(path, "robot file")?)
            .map_err(lib_error)
            .with_context(|| path.display().to_string())?,
        None => RobotFile::default(),
    };
    let run = gait_run(&args);
    if args.record.is_some() {
        crate::recording::catch_interrupt();
    }
    let mut recording = Recording { args: &args, run: &run, recorder: None, failure: None, last_t_s: 0.0 };
    let result = run_gait_observed(&file, &run, &mut |seen, robot| recording.observe(seen, robot));
    let (report, runner) = match result {
        Ok(done) => done,
        Err(RobotError::Stopped) => {
            if let Some(e) = recording.failure.take() {
                return Err(e);
            }
            recording.finish("stopped by Ctrl-C")?;
            return Err(interrupted_error());
        }
        Err(e) => {
            recording.finish(&format!("failed: {e}"))?;
            return Err(lib_error(e));
        }
    };
    recording.finish("finished")?;
    if let Some(path) = &args.plot {
        plot(path, &report, &runner.samples)?;
    }
    print(&render(&report, args.format, &run, &format!("{:?}", args.legs).to_lowercase())?)
}

/// The run the flags ask for (SI), the gait's defaults where a flag is not given.
fn gait_run(args: &RobotArgs) -> GaitRun {
    let gait = args.gait.gait();
    GaitRun {
        gait,
        cycles: args.cycles,
        speed_m_s: args.motor_speed_mm_s.map_or(default_speed_m_s(gait), mm_to_m),
        displacement_m: args.displacement_mm.map_or(default_displacement_m(gait), mm_to_m),
        body_displacement_m: args.body_displacement_mm.map_or(default_body_displacement_m(gait), mm_to_m),
        legs: args.legs.mask(),
    }
}

/// The `--record` file of a run, opened at the first observation (the robot exists then).
struct Recording<'a> {
    args: &'a RobotArgs,
    run: &'a GaitRun,
    recorder: Option<RobotRecorder>,
    /// Why recording failed (the run was stopped for it).
    failure: Option<anyhow::Error>,
    /// The clock of the last observation, s.
    last_t_s: f64,
}

impl Recording<'_> {
    /// The run's observer: records what it shows; a failure to record, or Ctrl-C, stops it.
    fn observe(&mut self, seen: Observation<'_>, robot: &Robot) -> reconf_robot::Result<()> {
        let Some(path) = &self.args.record else { return Ok(()) };
        self.last_t_s = match seen {
            Observation::Stage(_, t_s) => t_s,
            Observation::Step(sample) => sample.t_s,
        };
        match self.record(path, seen, robot) {
            Err(e) => {
                self.failure = Some(e);
                Err(RobotError::Stopped)
            }
            Ok(()) if crate::recording::interrupted() => Err(RobotError::Stopped),
            Ok(()) => Ok(()),
        }
    }

    fn record(&mut self, path: &Path, seen: Observation<'_>, robot: &Robot) -> Result<()> {
        let r = match &mut self.recorder {
            Some(r) => r,
            None => {
                let run = self.run;
                let meta = BTreeMap::from([
                    ("gait".to_string(), format!("{:?}", self.args.gait).to_lowercase()),
                    ("cycles".to_string(), run.cycles.to_string()),
                    ("motor_speed_mm_s".to_string(), format!("{}", m_to_mm(run.speed_m_s))),
                    ("displacement_mm".to_string(), format!("{}", m_to_mm(run.displacement_m))),
                    ("body_displacement_mm".to_string(), format!("{}", m_to_mm(run.body_displacement_m))),
                ]);
                let r = RobotRecorder::create(path, self.args.record_opts.options(), robot, meta)
                    .map_err(|e| anyhow::Error::new(e).context(format!("recording to {}", path.display())))?;
                self.recorder.insert(r)
            }
        };
        match seen {
            Observation::Stage(stage, t_s) => r.log(t_s, Level::Info, "simulate-robot", stage).map_err(lib_error),
            Observation::Step(sample) => r.record(robot, sample).map_err(lib_error),
        }
    }

    /// Closes the recording (if one was opened) with a last note.
    fn finish(&mut self, note: &str) -> Result<()> {
        if let Some(mut r) = self.recorder.take() {
            r.log(self.last_t_s, Level::Info, "simulate-robot", note).map_err(lib_error)?;
            report_recording(&r.finish().map_err(lib_error)?);
        }
        Ok(())
    }
}

/// The report's rows: each cycle by number, then `overall`.
fn rows(report: &GaitReport) -> impl Iterator<Item = (String, &CycleReport)> {
    let cycles = report.cycles.iter().enumerate().map(|(k, c)| ((k + 1).to_string(), c));
    cycles.chain(std::iter::once(("overall".to_string(), &report.overall)))
}

/// A row's figures in the order of the CSV header.
fn values(c: &CycleReport) -> [f64; 7] {
    [
        c.distance_mm,
        c.speed_mm_s,
        c.cycle_s,
        c.lateral_drift_mm,
        c.heading_change_deg,
        c.motor_energy_j,
        c.heater_energy_j,
    ]
}

fn render(report: &GaitReport, format: Format, run: &GaitRun, legs: &str) -> Result<String> {
    let (speed_m_s, displacement_m) = (run.speed_m_s, run.displacement_m);
    let mut out = String::new();
    match format {
        Format::Json => {
            // The report as it is (its cycle objects carry exactly the named keys), plus the
            // settings the run used.
            let mut doc = serde_json::to_value(report)?;
            let mm = |v_m: f64| round(m_to_mm(v_m), 3);
            doc["motor_speed_mm_s"] = json!(mm(speed_m_s));
            doc["displacement_mm"] = json!(mm(displacement_m));
            doc["body_displacement_mm"] = json!(mm(run.body_displacement_m));
            doc["legs"] = json!(legs);
            writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
        }
        Format::Csv => {
            writeln!(
                out,
                "cycle,distance_mm,speed_mm_s,cycle_s,lateral_drift_mm,heading_change_deg,motor_energy_j,heater_energy_j"
            )?;
            for (name, c) in rows(report) {
                let v = values(c);
                writeln!(out, "{name},{}", v.map(|x| format!("{x:.4}")).join(","))?;
            }
        }
        Format::Table => {
            writeln!(
                out,
                "{} ({} legs) at {:.1} mm/s, {:.1} mm per pull{}; set-up {:.1} s (simulated)",
                report.gait,
                legs,
                m_to_mm(speed_m_s),
                m_to_mm(displacement_m),
                if run.body_displacement_m > 0.0 {
                    format!(", body {:.1} mm", m_to_mm(run.body_displacement_m))
                } else {
                    String::new()
                },
                report.setup_s
            )?;
            writeln!(
                out,
                "{:>8} {:>12} {:>11} {:>8} {:>14} {:>13} {:>10} {:>11}",
                "cycle", "distance_mm", "speed_mm_s", "cycle_s", "lateral_mm", "heading_deg", "motor_J", "heater_J"
            )?;
            for (name, c) in rows(report) {
                let [d, v, t, lat, head, motor, heater] = values(c);
                writeln!(
                    out,
                    "{name:>8} {d:>12.2} {v:>11.2} {t:>8.2} {lat:>14.2} {head:>13.2} {motor:>10.3} {heater:>11.3}"
                )?;
            }
            writeln!(out, "lowest plate during the gait: {:.2} mm above the ground", report.lowest_plate_mm)?;
        }
    }
    Ok(out)
}

fn plot(path: &Path, report: &GaitReport, samples: &[Sample]) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("plotting failed: {e}");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (left, right) = root.split_horizontally(600);
        let pts = || samples.iter().flat_map(|s| std::iter::once(s.com_m).chain(s.feet_m));
        let span = |k: usize| {
            let lo = pts().map(|p| m_to_mm(p[k])).fold(f64::INFINITY, f64::min);
            let hi = pts().map(|p| m_to_mm(p[k])).fold(f64::NEG_INFINITY, f64::max);
            let pad = ((hi - lo) * 0.05).max(5.0);
            (lo - pad)..(hi + pad)
        };
        let mut chart = ChartBuilder::on(&left)
            .caption(format!("{}: top view (centre of mass, feet)", report.gait), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(span(0), span(1))
            .map_err(|e| err(&e))?;
        chart.configure_mesh().x_desc("x (mm)").y_desc("y (mm)").draw().map_err(|e| err(&e))?;
        const COLOURS: [RGBColor; 4] = [BLUE, RED, GREEN, MAGENTA];
        for (leg, c) in COLOURS.iter().enumerate() {
            chart
                .draw_series(LineSeries::new(
                    samples.iter().map(|s| (m_to_mm(s.feet_m[leg][0]), m_to_mm(s.feet_m[leg][1]))),
                    c,
                ))
                .map_err(|e| err(&e))?
                .label(reconf_robot::robot::LEG_NAMES[leg])
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c));
        }
        chart
            .draw_series(LineSeries::new(
                samples.iter().map(|s| (m_to_mm(s.com_m[0]), m_to_mm(s.com_m[1]))),
                BLACK.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label("centre of mass")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLACK));
        chart.configure_series_labels().border_style(BLACK).draw().map_err(|e| err(&e))?;
        let t0 = samples.first().map_or(0.0, |s| s.t_s);
        let (h0, x0, y0) = samples.first().map_or((0.0, 0.0, 0.0), |s| (s.heading_rad, s.com_m[0], s.com_m[1]));
        let forward = |s: &Sample| m_to_mm((s.com_m[0] - x0) * h0.cos() + (s.com_m[1] - y0) * h0.sin());
        let t_end = samples.last().map_or(1.0, |s| (s.t_s - t0).max(0.1));
        let lo = samples.iter().map(forward).fold(0.0_f64, f64::min) - 5.0;
        let hi = samples.iter().map(forward).fold(0.0_f64, f64::max) + 5.0;
        let mut chart = ChartBuilder::on(&right)
            .caption("forward distance of the centre of mass", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(|e| err(&e))?;
        chart.configure_mesh().x_desc("t (s)").y_desc("distance (mm)").draw().map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(samples.iter().map(|s| (s.t_s - t0, forward(s))), &BLACK))
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    crate::plot::save(path, &svg)
}
