//! Runs one gait with the default robot and prints the report as JSON:
//! `cargo run --release -p reconf-robot --example gait -- walk 3`.

use reconf_protocol::Gait;
use reconf_robot::gait::{default_displacement_m, default_speed_m_s};
use reconf_robot::{GaitRun, RobotFile, run_gait};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let gait = match args.get(1).map(String::as_str) {
        Some("crawl") => Gait::Crawl,
        Some("inch") => Gait::Inch,
        _ => Gait::Walk,
    };
    let cycles = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut file = RobotFile::default();
    if let Some(path) = args.get(3) {
        file = RobotFile::from_toml(&std::fs::read_to_string(path)?)?;
    }
    let run = GaitRun {
        gait,
        cycles,
        speed_m_s: default_speed_m_s(gait),
        displacement_m: args
            .get(4)
            .and_then(|s| s.parse::<f64>().ok())
            .map_or(default_displacement_m(gait), |d| d * 1e-3),
    };
    let t = std::time::Instant::now();
    let (report, runner) = run_gait(&file, &run)?;
    eprintln!("wall {:.2} s, simulated {:.1} s", t.elapsed().as_secs_f64(), runner.robot().time_s());
    if std::env::var_os("TRACE").is_some() {
        for s in runner.samples.iter().step_by(3) {
            eprintln!(
                "t {:7.2}  com ({:7.1} {:7.1} {:6.1}) mm  heading {:6.1} deg  tendons {:?} mm",
                s.t_s,
                s.com_m[0] * 1e3,
                s.com_m[1] * 1e3,
                s.com_m[2] * 1e3,
                s.heading_rad.to_degrees(),
                s.tendons_m.map(|d| (d * 1e4).round() / 10.0)
            );
        }
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
