//! Runs one gait with the default robot and prints the report as JSON:
//! `cargo run --release -p reconf-robot --example gait -- walk 3 [ROBOT.toml|-] [MM] [BODY_MM]`;
//! `LEGS=left` or `LEGS=right` actuates one side only.

use reconf_protocol::Gait;
use reconf_robot::gait::{default_body_displacement_m, default_displacement_m, default_speed_m_s};
use reconf_robot::{GaitRun, Observation, Robot, RobotFile, run_gait_observed};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let gait = match args.get(1).map(String::as_str) {
        Some("crawl") => Gait::Crawl,
        Some("inch") => Gait::Inch,
        _ => Gait::Walk,
    };
    let cycles = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut file = RobotFile::default();
    if let Some(path) = args.get(3).filter(|p| *p != "-") {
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
        body_displacement_m: args
            .get(5)
            .and_then(|s| s.parse::<f64>().ok())
            .map_or(default_body_displacement_m(gait), |d| d * 1e-3),
        legs: match std::env::var("LEGS").as_deref() {
            Ok("left") => reconf_protocol::legs::LEFT,
            Ok("right") => reconf_protocol::legs::RIGHT,
            _ => reconf_protocol::legs::ALL,
        },
    };
    let t = std::time::Instant::now();
    let mut frames = Vec::new();
    let (report, runner) = run_gait_observed(&file, &run, &mut |seen, robot| {
        if let Observation::Stage(stage, _) = seen {
            frames.push(skeleton(stage, robot));
        }
        Ok(())
    })?;
    if let Ok(path) = std::env::var("SKELETON") {
        std::fs::write(path, serde_json::Value::Array(frames).to_string())?;
    }
    eprintln!("wall {:.2} s, simulated {:.1} s", t.elapsed().as_secs_f64(), runner.robot().time_s());
    if std::env::var_os("TRACE").is_some() {
        for s in &runner.samples {
            eprintln!(
                "t {:7.2}  com ({:7.1} {:7.1} {:6.1}) mm  heading {:6.1} deg  gap {:5.1} mm  tendons {:?} mm  feet {:?} mm",
                s.t_s,
                s.com_m[0] * 1e3,
                s.com_m[1] * 1e3,
                s.com_m[2] * 1e3,
                s.heading_rad.to_degrees(),
                s.central_gap_m * 1e3,
                s.tendons_m.map(|d| (d * 1e4).round() / 10.0),
                s.feet_m.map(|f| f.map(|x| (x * 1e3).round()))
            );
        }
    }
    if let Some(w) = runner.robot().walls() {
        let feet = runner.robot().feet_m().map(|f| (w.offset_m([f[0], f[1]]) * 1e4).round() / 10.0);
        eprintln!("walls {w:?}; feet {feet:?} mm from the corridor's centre line");
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

/// The robot's pose: per leg the mount and each plate's origin, and the two bodies (m).
fn skeleton(stage: &str, robot: &Robot) -> serde_json::Value {
    let world = robot.world();
    let at = |h| {
        world.bodies.get(h).map(|b: &rapier3d_f64::prelude::RigidBody| {
            let t = b.position().translation;
            [t.x, t.y, t.z]
        })
    };
    let legs: Vec<Vec<[f64; 3]>> = robot
        .legs()
        .iter()
        .map(|c| {
            let (parent, mount) = c.mount();
            let base = world.bodies.get(parent).map(|b| (*b.position() * mount).translation);
            base.map(|t| [t.x, t.y, t.z]).into_iter().chain(c.plates().iter().filter_map(|h| at(*h))).collect()
        })
        .collect();
    let (f, r) = robot.bodies();
    serde_json::json!({"stage": stage, "t": robot.time_s(), "legs": legs, "front": at(f), "rear": at(r)})
}
