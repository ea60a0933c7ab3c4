//! Every command gets an answer: random walks of the tendon displacements (the RL step) and
//! random cold solves, for N in {1, 2, 4, 5, 8}, stiffness in [0.4, 2.5] N·m/rad, with and
//! without tube stiffness. Every result is checked independently (`ThreeTendonSolver::verify`,
//! finite differences through the kinematics) and for continuity along the walk.
//!
//! The CI-sized run is `walks_and_cold_solves_always_answer`; the benchmark-sized one
//! (100,000+ solves, the numbers in BENCHMARKS.md) is
//! `ROBUSTNESS_EPISODES=400 cargo test --release -p reconf-origami --test robustness -- --ignored --nocapture`.

#![allow(clippy::needless_range_loop)] // index loops over the three tendons mirror the thesis's subscripts

use std::collections::BTreeMap;

use reconf_origami::central::{CentralTendonSolver, SvjStates, THESIS_STEP};
use reconf_origami::{Blocked, Chirality, Method, ModuleGeometry, SolvePath, ThreeTendonSolution, ThreeTendonSolver};
use reconf_units::M_PER_MM;

mod common;
use common::Rng;

fn chain(n: usize, tube: f64) -> Vec<ModuleGeometry> {
    // `ROBUSTNESS_PRESET=literal` runs the printed-dimensions preset instead.
    if std::env::var("ROBUSTNESS_PRESET").is_ok_and(|p| p == "literal") {
        return (0..n)
            .map(|m| {
                let ch = if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw };
                let mut spec = reconf_origami::ModuleGeometrySpec::literal(ch, reconf_origami::TopFrame::default());
                spec.tube_stiffness = tube;
                ModuleGeometry::try_new(&spec).expect("geometry")
            })
            .collect();
    }
    reconf_origami::geometry::alternating_stack(n, tube).expect("geometry")
}

#[derive(Debug, Default)]
struct Stats {
    solves: usize,
    blocked: usize,
    reasons: BTreeMap<&'static str, usize>,
    snaps: usize,
    paths: BTreeMap<String, usize>,
    worst_stationarity: f64,
    worst_feasibility: f64,
    /// Time in the solver alone (the checks excluded), walks and cold solves.
    walk_seconds: f64,
    cold_seconds: f64,
    cold_solves: usize,
}

/// Tolerances of the independent check: relative to the force scale, 1e-4 covers the
/// finite-difference error of the check itself near a folded facet (1e-7 of a rest length);
/// feasibility at 1e-9 of a rest length.
const STATIONARITY_TOL: f64 = 1e-4;
const FEASIBILITY_TOL: f64 = 1e-9;

fn accept(solver: &ThreeTendonSolver, s: &[f64], d: &[f64; 3], sol: &ThreeTendonSolution, stats: &mut Stats) {
    stats.solves += 1;
    *stats.paths.entry(format!("{:?}", sol.convergence.path)).or_default() += 1;
    let check = solver.verify(s, sol).expect("verify");
    assert!(check.second_order < 1e-6, "{check:?}: not a local minimum at S {s:?} D {d:?}");
    stats.worst_stationarity = stats.worst_stationarity.max(check.stationarity);
    stats.worst_feasibility = stats.worst_feasibility.max(check.feasibility);
    if check.stationarity >= STATIONARITY_TOL {
        let (m, i) = check.worst.unwrap_or((0, 0));
        let b_ini = solver.modules()[m].diagonal_rest_lengths()[i];
        panic!(
            "{check:?} at S {s:?} D {d:?}: {:?}; diagonal {} / {b_ini}, tensions {:?}, clearances {:?}",
            sol.convergence,
            sol.diagonals[3 * m + i],
            sol.tensions,
            solver.modules()[m].plate_clearances(&sol.shapes()[m])
        );
    }
    assert!(check.feasibility < FEASIBILITY_TOL && check.complementarity < 1e-6, "{check:?} at D {d:?}");
    assert!(sol.convergence.kkt_residual < 1e-5, "{:?}", sol.convergence);
    assert!(sol.energy.is_finite() && sol.end_effector.iter().all(|v| v.is_finite()));
    for i in 0..3 {
        if sol.blocked[i].is_some() {
            assert!(sol.achieved[i] < d[i], "a blocked tendon stops short: {:?} vs {d:?}", sol.achieved);
        } else {
            assert_eq!(sol.achieved[i], d[i]);
        }
    }
    stats.blocked += usize::from(sol.blocked.iter().any(Option::is_some));
    for b in sol.blocked.iter().flatten() {
        *stats.reasons.entry(b.as_str()).or_default() += 1;
    }
    if sol.blocked.iter().any(Option::is_some) && std::env::var("ROBUSTNESS_PRINT_BLOCKED").is_ok() {
        println!("blocked at S {s:?} D {d:?}: achieved {:?} {:?}", sol.achieved, sol.blocked);
    }
    stats.snaps += usize::from(sol.snap);
}

/// Random walks (each displacement changed by up to 3 mm per step from rest, clipped to the
/// reach, warm-started) and random cold solves (displacements up to 120 mm).
fn run(n: usize, tube: f64, episodes: usize, steps: usize, cold: usize, seed: u64) -> Stats {
    let mut rng = Rng(seed);
    let mut solver = ThreeTendonSolver::try_new(chain(n, tube)).expect("solver");
    let reach = solver.reach();
    let mut stats = Stats::default();
    for _ in 0..episodes {
        let s: Vec<f64> = (0..3 * n).map(|_| rng.uniform(0.4, 2.5)).collect();
        let mut d = [0.0_f64; 3];
        let mut out = ThreeTendonSolution::empty();
        let mut warm = false;
        let mut last_b: Vec<f64> = Vec::new();
        let mut last_d = d;
        for _ in 0..steps {
            for i in 0..3 {
                d[i] = (d[i] + rng.uniform(-3.0, 3.0) * M_PER_MM).clamp(0.0, reach[i]);
            }
            let t0 = std::time::Instant::now();
            solver
                .solve_into(&s, d, warm, Method::Auto, &mut out)
                .unwrap_or_else(|e| panic!("N = {n}, tube {tube}: {e} at S {s:?} D {d:?}"));
            stats.walk_seconds += t0.elapsed().as_secs_f64();
            accept(&solver, &s, &d, &out, &mut stats);
            // Continuity: the shape moves with the command unless a snap is reported.
            if warm && !out.snap {
                let command = (0..3).map(|i| (d[i] - last_d[i]).abs()).fold(0.0, f64::max);
                let moved = out.diagonals.iter().zip(&last_b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(moved <= 5.0 * command + 1.0 * M_PER_MM, "jump of {moved} m for a {command} m command change");
            }
            last_b.clone_from(&out.diagonals);
            last_d = d;
            warm = true;
        }
    }
    for _ in 0..cold {
        let s: Vec<f64> = (0..3 * n).map(|_| rng.uniform(0.4, 2.5)).collect();
        let d = [0, 1, 2].map(|i| rng.uniform(0.0, reach[i].min(120.0 * M_PER_MM)));
        let t0 = std::time::Instant::now();
        let sol = solver
            .solve(&s, d, None, Method::Auto)
            .unwrap_or_else(|e| panic!("cold N = {n}, tube {tube}: {e} at S {s:?} D {d:?}"));
        stats.cold_seconds += t0.elapsed().as_secs_f64();
        stats.cold_solves += 1;
        accept(&solver, &s, &d, &sol, &mut stats);
    }
    stats
}

#[test]
fn walks_and_cold_solves_always_answer() {
    for n in [1, 2, 4, 5, 8] {
        for tube in [0.0, 0.05] {
            let stats = run(n, tube, 6, 100, 30, 17 + n as u64);
            assert_eq!(stats.solves, 6 * 100 + 30);
        }
    }
}

/// The benchmark-sized run: `ROBUSTNESS_EPISODES` episodes of 300 steps and as many cold
/// solves per setting (default 40: 3,400 solves per setting, 34,000 in all).
#[test]
#[ignore = "benchmark-sized; run by hand with --release"]
fn benchmark_sized_robustness_run() {
    let episodes: usize = std::env::var("ROBUSTNESS_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(40);
    let mut total = 0;
    println!(
        "| N | tube N·m/rad | solves | blocked | snaps | direct (fast path or separable) | worst stationarity | walk step µs (mean) | cold solve µs (mean) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let only: Option<usize> = std::env::var("ROBUSTNESS_N").ok().and_then(|v| v.parse().ok());
    for n in [1, 2, 4, 5, 8].into_iter().filter(|n| only.is_none_or(|o| o == *n)) {
        for tube in [0.0, 0.05, 0.5] {
            let stats = run(n, tube, episodes, 300, 3 * episodes, 1000 + n as u64);
            let direct =
                stats.paths.get("Newton").copied().unwrap_or(0) + stats.paths.get("Separable").copied().unwrap_or(0);
            total += stats.solves;
            let walks = stats.solves - stats.cold_solves;
            println!(
                "| {n} | {tube} | {} | {} {:?} | {} | {:.2} % | {:.1e} | {:.1} | {:.0} |",
                stats.solves,
                stats.blocked,
                stats.reasons,
                stats.snaps,
                100.0 * direct as f64 / stats.solves as f64,
                stats.worst_stationarity,
                1e6 * stats.walk_seconds / walks as f64,
                1e6 * stats.cold_seconds / stats.cold_solves.max(1) as f64
            );
        }
    }
    println!("{total} solves, no error");
}

/// A tendon that cannot pull further stops there, in the central-tendon model too: a pull
/// beyond the end of the sweep returns the sweep's last shape, blocked, with the reason.
#[test]
fn central_tendon_stops_where_the_sweep_ends() {
    let g = ModuleGeometry::table21(Chirality::Ccw);
    for soft in [[true, false, false], [true, false, true], [true, true, true]] {
        let mut solver = CentralTendonSolver::try_new(vec![g.clone()], vec![SvjStates(soft)], 1.0).expect("solver");
        let traj = solver.sweep(THESIS_STEP, None).expect("sweep");
        let last = traj.last().expect("points").clone();
        let beyond = (last.displacement + 5.0 * M_PER_MM).min(0.5 * (last.displacement + solver.reach()));
        assert!(beyond > last.displacement + 0.1 * M_PER_MM);
        let sol = solver.solve(beyond, None).expect("an answer");
        let reason = sol.blocked.expect("blocked");
        assert_eq!(sol.commanded, beyond);
        assert!(sol.displacement < beyond);
        // The same place as the sweep (both bisect to 1e-8 m; the sweep's steps differ).
        assert!(
            (sol.displacement - last.displacement).abs() < 0.1 * M_PER_MM,
            "{soft:?}: {} vs {}",
            sol.displacement,
            last.displacement
        );
        let expected = match traj.end {
            reconf_origami::SweepEnd::Contact => Blocked::PlateContact,
            _ => reason,
        };
        assert_eq!(reason, expected, "{soft:?}: {:?}", traj.end);
        // Warm from the blocked shape, pulling further still: stays blocked, same shape.
        let again = solver.solve(beyond + 1.0 * M_PER_MM, Some(sol.shapes())).expect("again");
        assert!(again.blocked.is_some());
        assert!((again.displacement - sol.displacement).abs() < 1e-3 * M_PER_MM);
    }
}

/// The path a solve reports: the fast path certifies most steps of a walk.
#[test]
fn warm_walks_stay_on_the_fast_path() {
    let stats = run(2, 0.05, 2, 100, 0, 5);
    let newton = stats.paths.get(&format!("{:?}", SolvePath::Newton)).copied().unwrap_or(0);
    assert!(newton as f64 > 0.8 * stats.solves as f64, "{:?}", stats.paths);
}

/// A solve that cannot converge says which constraints were active where it stopped.
#[test]
fn non_convergence_names_the_active_constraints() {
    let g = ModuleGeometry::table21(Chirality::Ccw);
    let settings = reconf_origami::SolverSettings { max_iterations: 1, ..Default::default() };
    let mut solver = CentralTendonSolver::try_new(vec![g], vec![SvjStates([true, true, false])], 1.0)
        .expect("solver")
        .with_settings(settings);
    match solver.solve_exact(12.0 * M_PER_MM, None) {
        Err(reconf_origami::OrigamiError::NotConverged { reason, .. }) => {
            assert!(reason.contains("central tendon at"), "{reason}");
        }
        other => panic!("expected a non-convergence, got {other:?}"),
    }
}

/// A new design under a warm start moves the shape as far as it needs without a snap; the
/// same design and a small command change keeps it continuous.
#[test]
fn a_new_design_is_not_a_snap() {
    let mut solver = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver");
    let d = [30.0 * M_PER_MM, 10.0 * M_PER_MM, 0.0];
    let soft_bottom = [0.4, 0.4, 0.4, 2.5, 2.5, 2.5];
    let soft_top = [2.5, 2.5, 2.5, 0.4, 0.4, 0.4];
    let a = solver.solve(&soft_bottom, d, None, Method::Auto).expect("a");
    let b = solver.solve(&soft_top, d, Some(a.shapes()), Method::Auto).expect("b");
    assert!(!b.snap);
    let moved = a.diagonals.iter().zip(&b.diagonals).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(moved > 10.0 * M_PER_MM, "the designs differ: {moved}");
    let cold = solver.solve(&soft_top, d, None, Method::Auto).expect("cold");
    for (x, y) in b.diagonals.iter().zip(&cold.diagonals) {
        assert!((x - y).abs() < 1e-6 * M_PER_MM, "warm from another design = cold: {x} vs {y}");
    }
}

/// A solve depends on its inputs and warm start only, not on the solves before it.
#[test]
fn a_solve_does_not_depend_on_the_previous_one() {
    let s1 = [0.5, 2.4, 1.0, 2.2, 0.6, 1.9];
    let s2 = [0.62, 0.82, 2.12, 1.60, 1.10, 0.59];
    let d2 = [84.8 * M_PER_MM, 41.3 * M_PER_MM, 6.1 * M_PER_MM];
    let mut used = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver");
    for d in [[90.0 * M_PER_MM, 10.0 * M_PER_MM, 0.0], [20.0 * M_PER_MM, 95.0 * M_PER_MM, 60.0 * M_PER_MM]] {
        used.solve(&s1, d, None, Method::Sqp).expect("before");
    }
    let a = used.solve(&s2, d2, None, Method::Sqp).expect("after others");
    let mut fresh = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver");
    let b = fresh.solve(&s2, d2, None, Method::Sqp).expect("fresh");
    assert_eq!(a.diagonals, b.diagonals);
    assert_eq!(a.tensions, b.tensions);
}

/// A solver limited to very few SQP iterations still answers by continuation (smaller steps
/// need fewer iterations), and what it returns is an equilibrium of what was reached.
#[test]
fn few_sqp_iterations_still_answer_by_continuation() {
    let settings = reconf_origami::SolverSettings { max_iterations: 2, ..Default::default() };
    let mut solver = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver").with_settings(settings);
    let s = [0.5, 2.4, 1.0, 2.2, 0.6, 1.9];
    let d = [60.0 * M_PER_MM, 30.0 * M_PER_MM, 0.0];
    let sol = solver.solve(&s, d, None, Method::Sqp).expect("an answer");
    let check = solver.verify(&s, &sol).expect("verify");
    assert!(check.stationarity < 1e-3 && check.feasibility < 1e-9, "{check:?}");
    for i in 0..3 {
        match sol.blocked[i] {
            Some(_) => assert!(sol.achieved[i] < d[i], "{:?}", sol.achieved),
            None => assert_eq!(sol.achieved[i], d[i]),
        }
    }
}

/// The stop itself, exercised with a solver that cannot converge at all (no SQP iteration
/// allowed): the answer is the start (the warm shape, here rest) with every pulled tendon
/// stopped there and named, the released one not, and no error.
#[test]
fn a_tendon_that_cannot_move_stops_and_says_why() {
    let settings = reconf_origami::SolverSettings { max_iterations: 0, ..Default::default() };
    let mut solver = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver").with_settings(settings);
    let s = [1.0; 6];
    let d = [20.0 * M_PER_MM, 5.0 * M_PER_MM, -2.0 * M_PER_MM];
    let sol = solver.solve(&s, d, None, Method::Sqp).expect("an answer");
    assert_eq!(sol.blocked, [Some(Blocked::BranchEnd), Some(Blocked::BranchEnd), None]);
    assert_eq!(sol.achieved, [0.0, 0.0, -2.0 * M_PER_MM]);
    let rest = solver.rest_shapes();
    for (a, b) in sol.shapes().iter().zip(&rest) {
        assert_eq!(a.diagonals, b.diagonals);
    }
}

/// A contact on the printed-dimensions preset (`literal`) can stop a tendon short of a command
/// that another order of pulls reaches; the stop never reports more than the command, and a
/// tendon whose side is already shorter than asked (slack at the contact) is not stopped.
#[test]
fn a_contact_stop_never_overshoots_the_command() {
    let modules: Vec<ModuleGeometry> = (0..2)
        .map(|m| {
            let ch = if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw };
            let mut spec = reconf_origami::ModuleGeometrySpec::literal(ch, reconf_origami::TopFrame::default());
            spec.tube_stiffness = 0.05;
            ModuleGeometry::try_new(&spec).expect("geometry")
        })
        .collect();
    let mut solver = ThreeTendonSolver::try_new(modules).expect("solver");
    let s = [1.101, 1.101, 2.153, 1.494, 1.956, 1.891];
    let d = [60.835 * M_PER_MM, 70.386 * M_PER_MM, 9.937 * M_PER_MM];
    for order in [[1usize, 2, 0], [0, 1, 2]] {
        let mut stops = 0;
        let mut command = [0.0; 3];
        let mut out = ThreeTendonSolution::empty();
        let mut warm = false;
        for &i in &order {
            for k in 1..=15 {
                command[i] = d[i] * k as f64 / 15.0;
                solver.solve_into(&s, command, warm, Method::Auto, &mut out).expect("answer");
                stops += usize::from(out.blocked.iter().any(Option::is_some));
                warm = true;
                let check = solver.verify(&s, &out).expect("verify");
                assert!(check.stationarity < STATIONARITY_TOL && check.feasibility < FEASIBILITY_TOL, "{check:?}");
                for j in 0..3 {
                    assert!(out.achieved[j] <= command[j] + 1e-12, "{order:?}: {:?} vs {command:?}", out.achieved);
                    assert_eq!(out.blocked[j].is_none(), out.achieved[j] == command[j]);
                }
            }
        }
        assert!(out.blocked[2].is_none(), "{order:?}: {:?}", out.blocked);
        println!("{order:?}: {stops} stopped steps, final {:?} {:?}", out.achieved, out.blocked);
    }
}

/// A design and a pull (per step, tendon `i` by `PULL[i]` x 5 mm from where it is) that end at a
/// stop of the structure: after 49 steps two plates press on each other and tendons 1 and 2 stop
/// (found by a search over 1,000 random designs; 2 stops in 80,000 steps, every other one an
/// answer at the command). With the SQP answering contacts the old scenario of this test
/// stopped at a contact corner whose linearised rows the SQP could not meet; the fast path's
/// contact rows pass it.
const STOP_DESIGN: [f64; 15] = [
    1.62574388530266,
    1.7486766939869982,
    1.1853225378315653,
    0.6168210369299261,
    1.7737888305018346,
    0.6996399722245703,
    1.7214999978807284,
    1.8149753240215953,
    1.218123302842093,
    0.5186390293810753,
    0.5304169501214482,
    2.0136896141446377,
    2.1184020476752843,
    1.0680178177516617,
    1.5084085096452204,
];
const PULL: [f64; 3] = [0.3139410736296444, 0.4374923870692383, 0.0];

/// The walk to the stop of [`STOP_DESIGN`].
fn walk_to_the_stop(solver: &mut ThreeTendonSolver) -> ThreeTendonSolution {
    let reach = solver.reach();
    let mut out = ThreeTendonSolution::empty();
    let mut warm = false;
    for _ in 0..80 {
        let command = [0, 1, 2].map(|i| (out.achieved[i] + 5.0 * M_PER_MM * PULL[i]).min(reach[i]));
        solver.solve_into(&STOP_DESIGN, command, warm, Method::Auto, &mut out).expect("answer");
        warm = true;
        if out.blocked.iter().any(Option::is_some) {
            break;
        }
    }
    assert!(out.blocked.iter().any(Option::is_some), "the walk ends at a stop: {:?}", out.achieved);
    let check = solver.verify(&STOP_DESIGN, &out).expect("verify");
    assert!(check.stationarity < STATIONARITY_TOL && check.second_order < 1e-6, "{check:?}");
    out
}

/// A policy pressing its tendons against a stop (the RL case: blocked tendons pulled further
/// at every step, the others where they are) gets the kept blocked answer without a search
/// where the stop holds, and it is the answer a search gives from that state; a release moves
/// on from it. The stop here is the SQP's with no iteration allowed (every pull stops at once),
/// so that it holds for certain.
#[test]
fn pulling_a_blocked_tendon_further_keeps_the_blocked_answer() {
    let settings = reconf_origami::SolverSettings { max_iterations: 0, ..Default::default() };
    let new = || ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver").with_settings(settings);
    let s = [0.8, 1.6, 1.1, 2.0, 0.7, 1.3];
    let mut solver = new();
    let mut out = ThreeTendonSolution::empty();
    solver.solve_into(&s, [0.0; 3], false, Method::Sqp, &mut out).expect("rest");
    solver.solve_into(&s, [4.0 * M_PER_MM, 0.0, 0.0], true, Method::Sqp, &mut out).expect("stop");
    assert_eq!(out.blocked, [Some(Blocked::BranchEnd), None, None]);
    let stop = out.clone();
    let pressed = [9.0 * M_PER_MM, 0.0, 0.0];
    solver.solve_into(&s, pressed, true, Method::Sqp, &mut out).expect("answer");
    // The same answer, untouched (a search would have re-solved it: another solver report).
    assert!(out == stop && out.shapes() == stop.shapes(), "kept answer {:?} vs {:?}", out.achieved, stop.achieved);
    let mut fresh = new();
    let mut searched = stop.clone();
    fresh.solve_into(&s, pressed, true, Method::Sqp, &mut searched).expect("answer");
    assert_eq!(searched.blocked, stop.blocked);
    assert_eq!(searched.achieved, stop.achieved);
    // Releasing the blocked tendon moves on from the stop (the start meets a released row).
    solver.solve_into(&s, [-M_PER_MM, 0.0, 0.0], true, Method::Sqp, &mut out).expect("answer");
    assert_eq!(out.blocked, [None; 3]);
}

/// Pressing against a stop the walk met: the fast path from the stop itself goes on (a stop
/// found along one path can let a solve from it through), as a fresh solver from the same state
/// does; the kept answer is only the answer where that attempt fails.
#[test]
fn pressing_against_a_stop_that_lets_through_moves_on() {
    let s = STOP_DESIGN;
    let mut solver = ThreeTendonSolver::try_new(chain(5, 0.05)).expect("solver");
    let reach = solver.reach();
    let stop = walk_to_the_stop(&mut solver);
    let pressed =
        [0, 1, 2].map(|i| if stop.blocked[i].is_some() { stop.achieved[i] + 5.0 * M_PER_MM } else { stop.achieved[i] });
    let pressed = [0, 1, 2].map(|i| pressed[i].min(reach[i]));
    let mut out = stop.clone();
    solver.solve_into(&s, pressed, true, Method::Auto, &mut out).expect("answer");
    let mut fresh = ThreeTendonSolver::try_new(chain(5, 0.05)).expect("solver");
    let mut other = stop.clone();
    fresh.solve_into(&s, stop.achieved, true, Method::Auto, &mut other).expect("answer");
    fresh.solve_into(&s, pressed, true, Method::Auto, &mut other).expect("answer");
    assert_eq!(out.blocked, other.blocked);
    assert_eq!(out.achieved, other.achieved);
    let ee = (0..3).map(|i| (out.end_effector[i] - other.end_effector[i]).abs()).fold(0.0, f64::max);
    assert!(ee < 1e-5, "{ee:e} m from the fresh solver's answer");
    let check = solver.verify(&s, &out).expect("verify");
    assert!(check.stationarity < STATIONARITY_TOL && check.second_order < 1e-6, "{check:?}");
}

/// A free tendon moved while the blocked ones are pulled further: no kept answer applies, so
/// the solver solves again; the answer is the same as a fresh solver's from the same state,
/// passes the independent check, and (at this stop) moving the free tendon lets the blocked
/// ones go on: the stop was one of the pull's direction, not of the structure.
#[test]
fn a_free_tendon_moved_while_a_blocked_one_is_pulled() {
    let s = STOP_DESIGN;
    let mut solver = ThreeTendonSolver::try_new(chain(5, 0.05)).expect("solver");
    let stop = walk_to_the_stop(&mut solver);
    let free = (0..3).find(|&i| stop.blocked[i].is_none()).expect("a free tendon");
    let mut fresh = ThreeTendonSolver::try_new(chain(5, 0.05)).expect("solver");
    let mut at_stop = stop.clone();
    fresh.solve_into(&s, stop.achieved, true, Method::Auto, &mut at_stop).expect("answer");
    for k in 1..=3 {
        let mut command = [0, 1, 2]
            .map(|i| if stop.blocked[i].is_some() { stop.achieved[i] + 5.0 * M_PER_MM } else { stop.achieved[i] });
        command[free] += k as f64 * M_PER_MM;
        let mut out = stop.clone();
        solver.solve_into(&s, command, true, Method::Auto, &mut out).expect("answer");
        let mut other = at_stop.clone();
        fresh.solve_into(&s, command, true, Method::Auto, &mut other).expect("answer");
        let ee = (0..3).map(|i| (out.end_effector[i] - other.end_effector[i]).abs()).fold(0.0, f64::max);
        assert!(ee < 1e-5, "{k} mm: {ee:e} m from the fresh solver's answer");
        let check = solver.verify(&s, &out).expect("verify");
        assert!(check.stationarity < STATIONARITY_TOL && check.second_order < 1e-6, "{check:?}");
        assert_eq!(out.achieved, command, "{k} mm: {:?}", out.blocked);
    }
}

/// The cost of the two tests above's cases, as the RL step meets them (BENCHMARKS.md):
/// `cargo test --release -p reconf-origami --test robustness -- --ignored --nocapture stop_costs`.
#[test]
#[ignore = "measurement: run with --release --ignored --nocapture"]
fn stop_costs() {
    let s = STOP_DESIGN;
    let mut solver = ThreeTendonSolver::try_new(chain(5, 0.05)).expect("solver");
    let t0 = std::time::Instant::now();
    let stop = walk_to_the_stop(&mut solver);
    println!("walk of {} mm to the stop: {:.1} ms", stop.achieved[1] / M_PER_MM, t0.elapsed().as_secs_f64() * 1e3);
    let free = (0..3).find(|&i| stop.blocked[i].is_none()).expect("a free tendon");
    let (mut pressing, mut moving, mut worst) = (0.0, 0.0, 0.0_f64);
    let steps = 100;
    for k in 0..steps {
        let pressed = [0, 1, 2]
            .map(|i| if stop.blocked[i].is_some() { stop.achieved[i] + 5.0 * M_PER_MM } else { stop.achieved[i] });
        let mut out = stop.clone();
        let t0 = std::time::Instant::now();
        solver.solve_into(&s, pressed, true, Method::Auto, &mut out).expect("answer");
        pressing += t0.elapsed().as_secs_f64();
        let mut command = pressed;
        command[free] += 0.3 * 5.0 * M_PER_MM * ((k as f64 + 0.5) / steps as f64 * 2.0 - 1.0);
        let mut out = stop.clone();
        let t0 = std::time::Instant::now();
        solver.solve_into(&s, command.map(|c| c.max(0.0)), true, Method::Auto, &mut out).expect("answer");
        let dt = t0.elapsed().as_secs_f64();
        moving += dt;
        worst = worst.max(dt);
    }
    println!(
        "pressing against the stop: {:.3} ms per step; a free tendon moved by up to +-1.5 mm with it: {:.2} ms per step (worst {:.2} ms)",
        1e3 * pressing / steps as f64,
        1e3 * moving / steps as f64,
        1e3 * worst
    );
}
