//! Robustness under the thesis's random actions (each command moved by U[-1, 1] mm per
//! control step): no NaN, no explosion, bounded drift of the rigid links. CI size: a few
//! hundred control steps per case; the benchmark-sized sweep (10,000 control steps per
//! case) runs with `ROBUSTNESS_STEPS=10000 cargo test --release -p reconf-sim --test
//! robustness -- --ignored --nocapture`.
//!
//! Failures are never silent: a run that leaves the model's range stops with an
//! `Unstable` error naming the step.

use reconf_origami::collision::Obstacle;
use reconf_origami::geometry::alternating_stack;
use reconf_sim::{Payload, Sim, SimConfig};

mod common;
use common::Rng;

/// `stiffness`: one value for every SVJ, or `None` for uniform random S in [0.4, 2.5].
fn run_with(n: usize, stiffness: Option<f64>, payload: bool, contact: bool, steps: usize, seed: u64) -> f64 {
    let mut config = SimConfig::new(alternating_stack(n, 0.05).expect("stack"));
    config.payload = payload.then_some(Payload::THESIS);
    if contact {
        config.ground = true;
        config.obstacles.push(Obstacle::Plane { point: [-0.025, 0.0, 0.0], normal: [1.0, 0.0, 0.0] });
    }
    let mut sim = Sim::new(config).expect("sim");
    let mut rng = Rng(seed);
    let s: Vec<f64> = (0..3 * n).map(|_| stiffness.unwrap_or_else(|| 0.4 + 2.1 * rng.uniform())).collect();
    sim.reset(&s).expect("reset");
    let limit = sim.command_limit();
    let mut d = [0.0; 3];
    let mut drift: f64 = 0.0;
    for step in 0..steps {
        for i in 0..3 {
            d[i] = (d[i] + (2.0 * rng.uniform() - 1.0) * 1e-3).clamp(0.0, limit[i]);
        }
        sim.set_command(d).expect("command");
        match sim.control_step() {
            Ok(st) => drift = drift.max(st.link_drift_m),
            Err(e) => panic!("n {n} payload {payload} contact {contact} S {s:?}, control step {step}: {e}"),
        }
    }
    drift
}

fn run(n: usize, payload: bool, contact: bool, steps: usize, seed: u64) -> f64 {
    run_with(n, None, payload, contact, steps, seed)
}

fn steps() -> usize {
    std::env::var("ROBUSTNESS_STEPS").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

#[test]
fn random_commands_stay_stable() {
    let mut seed = 0xC0FF_EE11_u64;
    for &(n, payload, contact) in &[
        (2, false, false),
        (2, true, false),
        (2, false, true),
        (2, true, true),
        (4, false, false),
        (4, true, true),
        (5, false, true),
        (5, true, false),
    ] {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407) | 1;
        let drift = run(n, payload, contact, steps(), seed);
        println!("n {n} payload {payload} contact {contact}: worst link drift {:.3} mm", drift * 1e3);
        assert!(drift < reconf_sim::sim::MAX_LINK_SPIKE_M);
    }
}

/// The full sweep (N in {2, 4, 5} x S = 0.4, 2.5 or random x payload x contact: 36 cases),
/// with failures counted rather than fatal. `ROBUSTNESS_ONLY=n5-None-false-true` runs one
/// case (N, stiffness, payload, contact).
#[test]
#[ignore = "benchmark-sized: run with ROBUSTNESS_STEPS=10000 in release"]
fn full_sweep() {
    let mut failed = 0;
    let mut worst: f64 = 0.0;
    let mut seed = 0x5EED_u64;
    for &n in &[2usize, 4, 5] {
        for stiffness in [Some(0.4), Some(2.5), None] {
            for payload in [false, true] {
                for contact in [false, true] {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407) | 1;
                    let name = format!("n{n}-{stiffness:?}-{payload}-{contact}");
                    if std::env::var("ROBUSTNESS_ONLY").is_ok_and(|only| only != name) {
                        continue;
                    }
                    match std::panic::catch_unwind(|| run_with(n, stiffness, payload, contact, steps(), seed)) {
                        Ok(drift) => {
                            worst = worst.max(drift);
                            println!(
                                "n {n} S {stiffness:?} payload {payload} contact {contact}: drift {:.3} mm",
                                drift * 1e3
                            );
                        }
                        Err(_) => failed += 1,
                    }
                }
            }
        }
    }
    println!("36 cases, {failed} unstable, worst link drift {:.3} mm", worst * 1e3);
    assert_eq!(failed, 0, "{failed} of 36 cases went unstable");
}
