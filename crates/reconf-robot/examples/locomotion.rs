//! The hand-tuned walking pattern played through the locomotion task's policy interface, for
//! designs given on the command line (seven numbers each, `DESIGN_NAMES` order) or the hand
//! design: forward speed, energy per metre, falls and the wall time per control step.
//! `cargo run --release -p reconf-robot --example locomotion -- [STEPS] [d1,...,d7 ...]`.

use reconf_robot::locomotion::{HAND_WALK_DESIGN, hand_walk_action};
use reconf_robot::{Locomotion, LocomotionConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(100);
    let mut designs: Vec<Vec<f64>> = args
        .iter()
        .skip(1)
        .map(|s| s.split(',').map(str::parse).collect::<Result<Vec<f64>, _>>())
        .collect::<Result<_, _>>()?;
    if designs.is_empty() {
        designs.push(HAND_WALK_DESIGN.to_vec());
    }
    let t = std::time::Instant::now();
    let mut task = Locomotion::new(LocomotionConfig { max_steps: steps, ..Default::default() })?;
    eprintln!("set-up {:.2} s", t.elapsed().as_secs_f64());
    for d in designs {
        let t = std::time::Instant::now();
        task.start(&d)?;
        let (mut ret, mut energy, mut forward, mut fell) = (0.0, 0.0, 0.0, false);
        let mut n = 0;
        for _ in 0..steps {
            let s = task.advance(hand_walk_action(task.time_s(), d[5]))?;
            ret += s.terms.iter().sum::<f64>();
            energy -= s.terms[1];
            forward = s.forward_mm;
            n += 1;
            if s.fallen {
                fell = true;
                break;
            }
        }
        let wall = t.elapsed().as_secs_f64();
        let sim = n as f64 * 0.1;
        println!(
            "{{\"design\": {d:?}, \"speed_mm_s\": {:.2}, \"energy_j_per_m\": {:.1}, \"return\": {ret:.1}, \"fell\": {fell}, \"wall_ms_per_step\": {:.1}}}",
            forward / sim,
            energy / (forward.max(1e-3) * 1e-3),
            wall * 1e3 / n as f64
        );
    }
    Ok(())
}
