//! Deep multi-tendon folds of a five-module arm, as the RL environment steps them: two or three
//! tendons pulled past 50 mm in steps of at most 5 mm, every solve warm-started from the last.
//! Such folds bring a module's plates into contact; the fast path carries those contacts as
//! rows of its active set. The measurement behind BENCHMARKS.md (fast-path share, why the rest
//! fell back, time per solve, agreement of every answer with the SQP followed from the same
//! warm start, the independent check of every answer) is
//! `CONTACT_EPISODES=40 cargo test --release -p reconf-origami --test contact_folds -- --ignored --nocapture`.

#![allow(clippy::needless_range_loop)] // index loops over the three tendons mirror the thesis's subscripts

use std::collections::BTreeMap;
use std::time::Instant;

use reconf_origami::geometry::{DEFAULT_TUBE_STIFFNESS, alternating_stack};
use reconf_origami::three::CONTACT_DISTANCE;
use reconf_origami::{Method, ModuleShape, SolvePath, ThreeTendonSolution, ThreeTendonSolver};
use reconf_units::M_PER_MM;

mod common;
use common::{Rng, followed_sqp};

const N: usize = 5;
/// Largest change of a tendon displacement per step (the environment's action scale), m.
const MAX_STEP: f64 = 5.0 * M_PER_MM;
const STEPS: usize = 150;
/// Agreement of an answer's end effector with the reference, m (0.01 mm).
const AGREEMENT: f64 = 1e-5;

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
    /// Time of the solves the fast path certified.
    fast_seconds: f64,
    /// The slowest solve, s.
    slowest: f64,
    snaps: usize,
    compared: usize,
    /// References that needed more than 8 steps to follow the path without a jump, or
    /// crossed a snap.
    refined: usize,
    worst_ee: f64,
    worst_stationarity: f64,
    worst_second_order: f64,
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
                target[i] = if pulled {
                    rng.uniform(50.0 * M_PER_MM, 0.9 * reach[i])
                } else {
                    rng.uniform(0.0, 10.0 * M_PER_MM)
                };
            }
        }
        for i in 0..3 {
            let step = (target[i] - d[i]).clamp(-MAX_STEP, MAX_STEP) * rng.uniform(0.5, 1.0)
                + rng.uniform(-1.0, 1.0) * M_PER_MM;
            d[i] = (d[i] + step.clamp(-MAX_STEP, MAX_STEP)).clamp(0.0, reach[i]);
        }
        commands.push(d);
    }
    (s, commands)
}

fn in_contact(solver: &ThreeTendonSolver, shapes: &[ModuleShape]) -> bool {
    solver.modules().iter().zip(shapes).any(|(g, s)| g.plate_clearances(s).iter().any(|c| *c < CONTACT_DISTANCE))
}

/// Runs `episodes` episodes. With `check`, every answer passes the independent check and
/// agrees with the SQP followed from the same warm start (timing is then not the point).
fn run(episodes: usize, steps: usize, seed: u64, check: bool) -> Stats {
    let modules = alternating_stack(N, DEFAULT_TUBE_STIFFNESS).expect("geometry");
    let mut solver = ThreeTendonSolver::try_new(modules.clone()).expect("solver");
    let mut reference = ThreeTendonSolver::try_new(modules).expect("solver");
    let reach = solver.reach();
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
            let from = out.achieved;
            let t0 = Instant::now();
            solver.solve_into(&s, d, true, Method::Auto, &mut out).expect("step");
            let seconds = t0.elapsed().as_secs_f64();
            stats.seconds += seconds;
            stats.slowest = stats.slowest.max(seconds);
            stats.solves += 1;
            let fast = out.convergence.path == SolvePath::Newton;
            stats.fast += usize::from(fast);
            if fast {
                stats.fast_seconds += seconds;
            } else {
                stats.sqp_iterations += out.convergence.iterations;
            }
            stats.snaps += usize::from(out.snap);
            if let Some(miss) = solver.fast_path_miss() {
                *stats.misses.entry(miss.as_str()).or_default() += 1;
            }
            let contact = in_contact(&solver, out.shapes());
            if contact {
                stats.contact += 1;
                stats.contact_fast += usize::from(fast);
            }
            if !check {
                continue;
            }
            let c = solver.verify(&s, &out).expect("verify");
            assert!(
                c.feasibility < 1e-9 && c.stationarity < 1e-4 && c.second_order < 1e-6,
                "{c:?} at D {d:?}: {:?}",
                out.convergence
            );
            stats.worst_stationarity = stats.worst_stationarity.max(c.stationarity);
            stats.worst_second_order = stats.worst_second_order.max(c.second_order);
            // A snap leaves the branch on purpose; every other answer is the reference's.
            if out.snap {
                continue;
            }
            let distance = |a: &ThreeTendonSolution| {
                (0..3).map(|i| (out.end_effector[i] - a.end_effector[i]).abs()).fold(0.0, f64::max)
            };
            let (sqp, steps) =
                followed_sqp(&mut reference, &s, &before, from, out.achieved, |a| distance(a) < AGREEMENT);
            stats.refined += usize::from(steps != 8);
            let ee = distance(&sqp);
            assert!(
                ee < AGREEMENT,
                "{:?} answer vs the SQP followed from the same warm start at D {d:?}: end effector {ee:e} m\n{:?}\n{:?}",
                out.convergence.path,
                out.diagonals,
                sqp.diagonals
            );
            stats.compared += 1;
            stats.worst_ee = stats.worst_ee.max(ee);
        }
    }
    stats
}

fn report(stats: &Stats) {
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let fallbacks = stats.solves - stats.fast;
    println!(
        "{} solves: fast path {:.1} %, fell back {:.1} % {:?} ({:.1} SQP iterations each); in contact {} ({:.1} % of them fast); \
         {:.1} us per solve ({:.1} us on the fast path, {:.0} us otherwise, slowest {:.1} ms); {} snaps",
        stats.solves,
        pct(stats.fast, stats.solves),
        pct(fallbacks, stats.solves),
        stats.misses,
        stats.sqp_iterations as f64 / fallbacks.max(1) as f64,
        stats.contact,
        pct(stats.contact_fast, stats.contact),
        1e6 * stats.seconds / stats.solves.max(1) as f64,
        1e6 * stats.fast_seconds / stats.fast.max(1) as f64,
        1e6 * (stats.seconds - stats.fast_seconds) / fallbacks.max(1) as f64,
        1e3 * stats.slowest,
        stats.snaps,
    );
    if stats.compared > 0 {
        println!(
            "checked: {} answers against the SQP followed in 8 steps ({} of them 64, 512 or 4,096: a coarser path jumped, stopped short or disagreed), worst end effector {:.1e} m; \
             worst stationarity {:.1e}, worst second order {:.1e}",
            stats.compared, stats.refined, stats.worst_ee, stats.worst_stationarity, stats.worst_second_order
        );
    }
}

/// The measurement of BENCHMARKS.md (`CONTACT_EPISODES` episodes of 150 steps, default 20).
#[test]
#[ignore = "measurement: run with --release --ignored --nocapture"]
fn deep_fold_rollouts() {
    let episodes = std::env::var("CONTACT_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(20);
    report(&run(episodes, STEPS, 0x5EED, false));
    report(&run(episodes, STEPS, 0x5EED, true));
}

/// Warm starts in contact are answered by the fast path with its contact rows; every answer
/// keeps every plate clear of its partner, passes the independent check (first and second
/// order) and agrees with the SQP followed from the same warm start.
#[test]
fn warm_starts_in_contact_are_answered_by_the_fast_path() {
    let stats = run(1, 100, 0x5EED, true);
    assert!(stats.contact >= 10, "the rollouts reached contact in only {} steps", stats.contact);
    assert!(stats.contact_fast * 10 >= stats.contact * 9, "{stats:?}");
    assert_eq!(stats.compared + stats.snaps, stats.solves);
}
