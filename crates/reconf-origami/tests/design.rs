//! Reaching a goal by design (`ThreeTendonSolver::closest_reach`): the thesis's kinematic
//! goal, the thesis's own learned design, and a goal out of reach.

use reconf_origami::geometry::alternating_stack;
use reconf_origami::{ReachOptions, ThreeTendonSolver};
use reconf_units::M_PER_MM;

#[test]
fn the_thesis_goal_is_reachable_by_design() {
    // Section 4.2.2: five modules, goal (-50, 0, 50) mm (obstacles not part of this search).
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(5, 0.05).expect("stack")).expect("solver");
    let goal = [-50.0 * M_PER_MM, 0.0, 50.0 * M_PER_MM];
    let design = solver.closest_reach(goal, &ReachOptions::default()).expect("design");
    println!(
        "free design: {:.2e} mm after {} iterations, S {:?}, D {:?} mm",
        design.error / M_PER_MM,
        design.iterations,
        design.stiffness,
        design.displacements.map(|d| d / M_PER_MM)
    );
    assert!(design.error < 1e-4, "{} mm", design.error / M_PER_MM);
    assert!(design.stiffness.iter().all(|s| (0.4..=2.5).contains(s)));
    let reach = solver.reach();
    assert!((0..3).all(|i| design.displacements[i] >= 0.0 && design.displacements[i] <= reach[i]));
    // The returned equilibrium passes the independent check.
    let check = solver.verify(&design.stiffness, &design.solution).expect("verify");
    assert!(check.stationarity < 1e-4, "{check:?}");
}

#[test]
fn the_thesis_learned_design_comes_within_its_success_radius() {
    // The stiffnesses the thesis's co-optimisation learned for one obstacle (section 4.2.2),
    // displacements searched: within the 3 mm success threshold of Eq. 4.13.
    let s = vec![2.50, 2.41, 1.87, 0.58, 2.12, 1.52, 2.50, 0.40, 0.40, 1.26, 0.40, 1.09, 0.82, 1.55, 1.25];
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(5, 0.05).expect("stack")).expect("solver");
    let options = ReachOptions { fixed_stiffness: Some(s), starts: 24, ..ReachOptions::default() };
    let design = solver.closest_reach([-50.0 * M_PER_MM, 0.0, 50.0 * M_PER_MM], &options).expect("design");
    println!("thesis S: {:.3} mm at D {:?} mm", design.error / M_PER_MM, design.displacements.map(|d| d / M_PER_MM));
    assert!(design.error < 3.0 * M_PER_MM, "{} mm", design.error / M_PER_MM);
}

#[test]
fn a_goal_out_of_reach_returns_the_closest_point() {
    // Above the straight stack (rest height 5 x 50.5 mm): the closest point is the rest tip.
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(5, 0.05).expect("stack")).expect("solver");
    let options = ReachOptions { starts: 4, ..ReachOptions::default() };
    let design = solver.closest_reach([0.0, 0.0, 400.0 * M_PER_MM], &options).expect("design");
    assert!((design.error - (400.0 - 252.5) * M_PER_MM).abs() < 0.5 * M_PER_MM, "{} mm", design.error / M_PER_MM);
    assert!(solver.closest_reach([f64::NAN, 0.0, 0.0], &options).is_err());
}
