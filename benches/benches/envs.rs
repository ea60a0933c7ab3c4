//! Environment steps of the reach tasks (`reconf-envs`), without Python: one kinematic step
//! (quasi-static solve + collision checks, 5 modules), one physics step (10 physics steps,
//! 2 modules), one kinematic step of an arm folded deep (two or three tendons pulled past
//! 50 mm, plates in contact), and a batch of 16 kinematic / 8 physics environments on the
//! rayon pool.

use criterion::{Criterion, criterion_group, criterion_main};
use reconf_envs::env::TaskConfig;
use reconf_envs::{Batch, Env, KinematicReachConfig, PhysicsReachConfig};

/// A bounded random-walk action: deterministic, within [-1, 1].
fn action(k: u64, i: u64) -> [f64; 3] {
    let f = |j: u64| ((k.wrapping_mul(7919) + i * 104_729 + j * 15_485_863) % 2001) as f64 / 1000.0 - 1.0;
    [f(0), f(1), f(2)]
}

fn single(c: &mut Criterion, name: &str, config: TaskConfig) {
    let mut env = Env::new(config).expect("env");
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(1), None, None, &mut obs).expect("reset");
    let mut k = 0u64;
    c.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            let r = env.step(&action(k, 0), &mut obs).expect("step");
            if r.terminated || r.truncated {
                env.reset(None, None, None, &mut obs).expect("reset");
            }
        })
    });
}

/// Kinematic steps that fold the arm deep: per stretch of 50 steps two or three tendons head
/// for 60-200 mm (the others for 0-10 mm) at up to the full action, read back from the
/// observation (its first three entries are the tendon displacements, mm). Each episode gets
/// its own design (stiffness in 0.4-2.5 N·m/rad: unequal stiffness is what brings plates into
/// contact). No collision ends an episode, so the arm stays folded; episodes end at the step
/// limit.
fn deep_folds(c: &mut Criterion, name: &str) {
    let config = TaskConfig::Kinematic(KinematicReachConfig {
        obstacle_1: false,
        terminate_on_collision: false,
        ..Default::default()
    });
    let mut env = Env::new(config).expect("env");
    let mut obs = vec![0.0; env.observation_len()];
    let mut episode = 0u64;
    let design =
        |episode: u64| -> Vec<f64> { (0..5).flat_map(|m| action(episode, 11 + m)).map(|r| 1.45 + 1.04 * r).collect() };
    env.reset(Some(1), Some(&design(episode)), None, &mut obs).expect("reset");
    let mut k = 0u64;
    let mut target = [0.0; 3];
    c.bench_function(name, |b| {
        b.iter(|| {
            if k.is_multiple_of(50) {
                let stretch = k / 50;
                let r = action(stretch, 7);
                for i in 0..3 {
                    let pulled = stretch.is_multiple_of(2) || i as u64 != stretch % 3;
                    target[i] = if pulled { 130.0 + 70.0 * r[i] } else { 5.0 + 5.0 * r[i] };
                }
            }
            let noise = action(k, 3);
            let a = [0, 1, 2].map(|i| ((target[i] - obs[i]) / 5.0 + 0.2 * noise[i]).clamp(-1.0, 1.0));
            k += 1;
            let r = env.step(&a, &mut obs).expect("step");
            if r.terminated || r.truncated {
                episode += 1;
                env.reset(None, Some(&design(episode)), None, &mut obs).expect("reset");
            }
        })
    });
}

fn batch(c: &mut Criterion, name: &str, config: TaskConfig, n: usize) {
    let mut b = Batch::new(&config, n).expect("batch");
    b.reset(Some(1)).expect("reset");
    let mut k = 0u64;
    let mut actions = vec![0.0; 3 * n];
    let mut g = c.benchmark_group(name);
    g.sample_size(20);
    g.bench_function(format!("{n} envs, one step each"), |bench| {
        bench.iter(|| {
            k += 1;
            for i in 0..n {
                actions[3 * i..3 * i + 3].copy_from_slice(&action(k, i as u64));
            }
            b.step(&actions).expect("step");
        })
    });
    g.finish();
}

fn envs(c: &mut Criterion) {
    let kin = || TaskConfig::Kinematic(KinematicReachConfig { obstacle_1: false, ..Default::default() });
    let phys = || TaskConfig::Physics(PhysicsReachConfig::default());
    single(c, "kinematic env step, N = 5", kin());
    deep_folds(c, "kinematic env step, N = 5, deep folds");
    single(c, "physics env step, N = 2", phys());
    batch(c, "kinematic batch", kin(), 16);
    batch(c, "physics batch", phys(), 8);
}

criterion_group!(benches, envs);
criterion_main!(benches);
