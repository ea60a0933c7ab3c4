//! Physics steps of the rapier simulation (`reconf-sim`): one 0.01 s step of a stack under
//! random tendon commands, N = 2 and 5, without and with contacts; and a batch of
//! independent sims on two threads (the vector environment's scaling).

use criterion::{Criterion, criterion_group, criterion_main};
use reconf_origami::collision::Obstacle;
use reconf_origami::geometry::alternating_stack;
use reconf_sim::{Sim, SimConfig};

fn sim(n: usize, contact: bool) -> Sim {
    let mut config = SimConfig::new(alternating_stack(n, 0.05).expect("stack"));
    if contact {
        config.ground = true;
        config.obstacles.push(Obstacle::Plane { point: [-0.025, 0.0, 0.0], normal: [1.0, 0.0, 0.0] });
    }
    let mut s = Sim::new(config).expect("sim");
    s.reset(&vec![1.0; 3 * n]).expect("reset");
    s
}

/// Steps `sim` with a slow command cycle (stays within reach, tendons taut half the time).
fn step(s: &mut Sim, k: &mut u64) {
    *k += 1;
    let phase = (*k % 600) as f64 / 600.0 * std::f64::consts::TAU;
    let d = [4e-3 * (1.0 - phase.cos()), 3e-3 * (1.0 - (phase + 2.0).cos()), 2e-3 * (1.0 - (phase + 4.0).cos())];
    s.set_command(d).expect("command");
    s.step().expect("stable");
}

fn physics_steps(c: &mut Criterion) {
    for (n, contact) in [(2, false), (5, false), (2, true)] {
        let mut s = sim(n, contact);
        let mut k = 0;
        let name = format!("physics step, N = {n}{}", if contact { ", ground + wall" } else { "" });
        c.bench_function(&name, |b| b.iter(|| step(&mut s, &mut k)));
    }
    let mut g = c.benchmark_group("batch of 8 sims x 100 physics steps, N = 2");
    g.sample_size(10);
    for threads in [1usize, 2] {
        let mut sims: Vec<Sim> = (0..8).map(|_| sim(2, false)).collect();
        g.bench_function(format!("{threads} thread(s)"), |b| {
            b.iter(|| {
                std::thread::scope(|scope| {
                    for chunk in sims.chunks_mut(8 / threads) {
                        scope.spawn(move || {
                            let mut k = 0;
                            for s in chunk.iter_mut() {
                                for _ in 0..100 {
                                    step(s, &mut k);
                                }
                            }
                        });
                    }
                });
            })
        });
    }
    g.finish();
}

criterion_group!(benches, physics_steps);
criterion_main!(benches);
