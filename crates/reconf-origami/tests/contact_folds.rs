//! Deep multi-tendon folds of a five-module arm, as the RL environment steps them: two or three
//! tendons pulled past 50 mm in steps of at most 5 mm, every solve warm-started from the last.
//! Such folds bring a module's plates into contact, which the fast path does not model, so
//! those steps go to the clarabel SQP. The measurement behind BENCHMARKS.md (fast-path share,
//! why the rest fell back, time per solve, agreement of the fast path with the SQP) is
//! `CONTACT_EPISODES=40 cargo test --release -p reconf-origami --test contact_folds -- --ignored --nocapture`.

#![allow(clippy::needless_range_loop)] // index loops over the three tendons mirror the thesis's subscripts

use std::collections::BTreeMap;
use std::time::Instant;

use reconf_origami::geometry::{DEFAULT_TUBE_STIFFNESS, MM, alternating_stack};
use reconf_origami::three::CONTACT_DISTANCE;
use reconf_origami::{Method, ModuleShape, SolvePath, ThreeTendonSolution, ThreeTendonSolver};

mod common;
use common::Rng;

const N: usize = 5;
/// Largest change of a tendon displacement per step (the environment's action scale), m.
const MAX_STEP: f64 = 5.0 * MM;
const STEPS: usize = 150;

#[derive(Debug, Default)]
struct Stats {
    solves: usize,
    fast: usize,
    misses: BTreeMap<&'static str, usize>,
    /// Solves with a module's plates in contact, and those of them on the fast path.
    contact: usize,
    contact_fast: usize,
    /// SQP iterations summed over the solves that left the fast path.
    sqp_iterations: usize,
    seconds: f64,
    compared: usize,
    worst_ee: f64,
    worst_diagonal: f64,
}

/// A deep-fold episode: per stretch of 50 steps two or three tendons head for targets in
/// [50 mm, 90 % of reach] (the others for [0, 10] mm), moved by at most `MAX_STEP` per step
/// with a little noise, as a policy folding the arm drives the environment.
fn episode(rng: &mut Rng, reach: &[f64; 3], steps: usize) -> (Vec<f64>, Vec<[f64; 3]>) {
    let s: Vec<f64> = (0..3 * N).map(|_| rng.uniform(0.4, 2.5)).collect();
    let mut d = [0.0; 3];
    let mut target = [0.0; 3];
    let mut commands = Vec::with_capacity(steps);
    for k in 0..steps {
        if k % 50 == 0 {
            let deep = if rng.uniform(0.0, 1.0) < 0.5 { 2 } else { 3 };
            let skip = (rng.uniform(0.0, 3.0) as usize).min(2);
            for i in 0..3 {
                let pulled = deep == 3 || i != skip;
                target[i] = if pulled { rng.uniform(50.0 * MM, 0.9 * reach[i]) } else { rng.uniform(0.0, 10.0 * MM) };
            }
        }
        for i in 0..3 {
            let step =
                (target[i] - d[i]).clamp(-MAX_STEP, MAX_STEP) * rng.uniform(0.5, 1.0) + rng.uniform(-1.0, 1.0) * MM;
            d[i] = (d[i] + step.clamp(-MAX_STEP, MAX_STEP)).clamp(0.0, reach[i]);
        }
        commands.push(d);
    }
    (s, commands)
}

fn in_contact(solver: &ThreeTendonSolver, shapes: &[ModuleShape]) -> bool {
    solver.modules().iter().zip(shapes).any(|(g, s)| g.plate_clearances(s).iter().any(|c| *c < CONTACT_DISTANCE))
}

/// Runs `episodes` episodes; every `compare_every`-th fast-path answer (of those in contact
/// with `contact_only`) is re-solved by the SQP from the same warm start and compared (0: none).
fn run(episodes: usize, steps: usize, seed: u64, compare_every: usize, contact_only: bool) -> Stats {
    let modules = alternating_stack(N, DEFAULT_TUBE_STIFFNESS).expect("geometry");
    let mut solver = ThreeTendonSolver::try_new(modules.clone()).expect("solver");
    let mut reference = ThreeTendonSolver::try_new(modules).expect("solver");
    let reach = solver.reach();
    let rest = solver.modules()[0].diagonal_rest_lengths()[0];
    let mut rng = Rng(seed);
    let mut stats = Stats::default();
    let mut out = ThreeTendonSolution::empty();
    let mut before: Vec<ModuleShape> = Vec::new();
    for _ in 0..episodes {
        let (s, commands) = episode(&mut rng, &reach, steps);
        solver.solve_into(&s, [0.0; 3], false, Method::Auto, &mut out).expect("rest");
        for d in commands {
            before.clear();
            before.extend_from_slice(out.shapes());
            let t0 = Instant::now();
            solver.solve_into(&s, d, true, Method::Auto, &mut out).expect("step");
            stats.seconds += t0.elapsed().as_secs_f64();
            stats.solves += 1;
            let fast = out.convergence.path == SolvePath::Newton;
            stats.fast += usize::from(fast);
            if !fast {
                stats.sqp_iterations += out.convergence.iterations;
            }
            if let Some(miss) = solver.fast_path_miss() {
                *stats.misses.entry(miss.as_str()).or_default() += 1;
            }
            let contact = in_contact(&solver, out.shapes());
            if contact {
                stats.contact += 1;
                stats.contact_fast += usize::from(fast);
            }
            let counted = if contact_only { stats.contact_fast } else { stats.fast };
            if fast && (contact || !contact_only) && compare_every > 0 && counted % compare_every == 0 {
                let check = solver.verify(&s, &out).expect("verify");
                assert!(check.feasibility < 1e-9 && check.stationarity < 1e-4, "{check:?} at D {d:?}");
                let sqp = reference.solve(&s, out.achieved, Some(&before), Method::Sqp).expect("sqp");
                let ee = (0..3).map(|i| (out.end_effector[i] - sqp.end_effector[i]).abs()).fold(0.0, f64::max);
                let db = out.diagonals.iter().zip(&sqp.diagonals).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(
                    ee < 1e-6 && db < 1e-5 * rest,
                    "fast path vs SQP at D {d:?}: end effector {ee:e} m, diagonal {db:e} m\n{:?}\n{:?}",
                    out.diagonals,
                    sqp.diagonals
                );
                assert!((out.energy - sqp.energy).abs() <= 1e-7 * sqp.energy, "{} vs {}", out.energy, sqp.energy);
                stats.compared += 1;
                stats.worst_ee = stats.worst_ee.max(ee);
                stats.worst_diagonal = stats.worst_diagonal.max(db / rest);
            }
        }
    }
    stats
}

fn report(stats: &Stats) {
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    println!(
        "{} solves: fast path {:.1} %, fell back {:.1} % {:?} ({:.1} SQP iterations each); in contact {} ({:.1} % of them fast); {:.1} us per solve; \
         {} compared with the SQP, worst end effector {:.1e} m, worst diagonal {:.1e} of a rest length",
        stats.solves,
        pct(stats.fast, stats.solves),
        pct(stats.solves - stats.fast, stats.solves),
        stats.misses,
        stats.sqp_iterations as f64 / (stats.solves - stats.fast).max(1) as f64,
        stats.contact,
        pct(stats.contact_fast, stats.contact),
        1e6 * stats.seconds / stats.solves.max(1) as f64,
        stats.compared,
        stats.worst_ee,
        stats.worst_diagonal,
    );
}

/// The measurement of BENCHMARKS.md (`CONTACT_EPISODES` episodes of 150 steps, default 20).
#[test]
#[ignore = "measurement: run with --release --ignored --nocapture"]
fn deep_fold_rollouts() {
    let episodes = std::env::var("CONTACT_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(20);
    let timed = run(episodes, STEPS, 0x5EED, 0, false);
    report(&timed);
    let compared = run(episodes, STEPS, 0x5EED, 1, false);
    report(&compared);
}

/// From a warm start with a module's plates in contact the fast path is not tried (it has no
/// contact rows), the SQP with the plate rows answers directly, and its answer keeps every
/// plate clear of its partner and passes the independent KKT check.
#[test]
fn warm_starts_in_contact_go_to_the_sqp_with_the_plate_rows() {
    let modules = alternating_stack(N, DEFAULT_TUBE_STIFFNESS).expect("geometry");
    let mut solver = ThreeTendonSolver::try_new(modules).expect("solver");
    let reach = solver.reach();
    let mut rng = Rng(0x5EED);
    let mut out = ThreeTendonSolution::empty();
    let (mut from_contact, mut fast_from_contact) = (0, 0);
    for _ in 0..2 {
        let (s, commands) = episode(&mut rng, &reach, 100);
        solver.solve_into(&s, [0.0; 3], false, Method::Auto, &mut out).expect("rest");
        for d in commands {
            let warm_contact = in_contact(&solver, out.shapes());
            solver.solve_into(&s, d, true, Method::Auto, &mut out).expect("step");
            if !warm_contact {
                continue;
            }
            from_contact += 1;
            fast_from_contact += usize::from(out.convergence.path == SolvePath::Newton);
            assert_eq!(solver.fast_path_miss().map(|m| m.as_str()), Some("warm_contact"), "at D {d:?}");
            let check = solver.verify(&s, &out).expect("verify");
            assert!(check.feasibility < 1e-6 && check.stationarity < 1e-3, "{check:?} at D {d:?}");
            for (g, shape) in solver.modules().iter().zip(out.shapes()) {
                assert!(
                    g.plate_clearances(shape).iter().all(|c| *c >= -1e-9),
                    "a plate through its partner at D {d:?}"
                );
            }
        }
    }
    assert!(from_contact >= 10, "the rollouts reached contact in only {from_contact} steps");
    assert_eq!(fast_from_contact, 0);
}
