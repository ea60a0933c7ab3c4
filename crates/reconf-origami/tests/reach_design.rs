//! Design by optimisation (`ThreeTendonSolver::design_reach`): every answer re-checked here
//! independently (a fresh cold solve, the collider, the tensions, the path walked densely),
//! the thesis's two kinematic tasks, objectives, and goals no design reaches.

use reconf_origami::collision::{ChainCollider, Obstacle};
use reconf_origami::geometry::alternating_stack;
use reconf_origami::{DesignOptions, Method, Objective, OrigamiError, ReachDesignResult, ThreeTendonSolver};
use reconf_units::M_PER_MM;

fn wall(x: f64, z0: f64, z1: f64) -> Obstacle {
    Obstacle::Cuboid {
        centre: [(x - 0.5) * M_PER_MM, 0.0, 0.5 * (z0 + z1) * M_PER_MM],
        half_extents: [0.5 * M_PER_MM, 100.0 * M_PER_MM, 0.5 * (z1 - z0) * M_PER_MM],
        euler_xyz: [0.0; 3],
    }
}

/// Re-checks a design: cold solve at (S, D), reach, clearance, tensions, and the path walked
/// every 0.5 mm of tendon displacement.
fn check(n: usize, goal: [f64; 3], o: &DesignOptions, r: &ReachDesignResult) {
    let modules = alternating_stack(n, 0.05).expect("stack");
    let mut solver = ThreeTendonSolver::try_new(modules.clone()).expect("solver");
    let sol = solver.solve(&r.stiffness, r.displacements, None, Method::Auto).expect("cold solve");
    let err = (0..3).map(|i| (sol.end_effector[i] - goal[i]).powi(2)).sum::<f64>().sqrt();
    assert!(err <= o.tolerance * 1.01, "re-solved error {} mm", err / M_PER_MM);
    assert!(sol.tensions.iter().all(|t| *t <= o.max_tension * 1.001), "{:?}", sol.tensions);
    assert!(r.stiffness.iter().all(|s| (0.4..=2.5).contains(s)));
    let mut c = ChainCollider::new(&modules, &o.obstacles, o.link_radius).expect("collider");
    c.update(sol.shapes()).expect("update");
    assert_eq!(c.first_collision(o.base_plane, o.self_collision), None);
    if o.path_waypoints >= 2 {
        assert_eq!(r.path.len(), o.path_waypoints);
        assert_eq!(r.path[0], [0.0; 3]);
        assert_eq!(*r.path.last().expect("path"), r.displacements);
        let mut warm = None;
        for w in r.path.windows(2) {
            let len = (0..3).map(|k| (w[1][k] - w[0][k]).powi(2)).sum::<f64>().sqrt();
            let steps = (len / (0.5 * M_PER_MM)).ceil().max(1.0) as usize;
            for j in 0..=steps {
                let d = [0, 1, 2].map(|k| w[0][k] + (w[1][k] - w[0][k]) * j as f64 / steps as f64);
                let s = solver
                    .solve(
                        &r.stiffness,
                        d,
                        warm.as_ref().map(|s: &reconf_origami::ThreeTendonSolution| s.shapes()),
                        Method::Auto,
                    )
                    .expect("path solve");
                c.update(s.shapes()).expect("update");
                assert_eq!(
                    c.first_collision(o.base_plane, o.self_collision),
                    None,
                    "path at D = {:?} mm",
                    d.map(|v| v / M_PER_MM)
                );
                warm = Some(s);
            }
        }
    }
}

#[test]
fn two_modules_reach_a_goal_with_least_tension() {
    let goal = [-50.0 * M_PER_MM, 0.0, 70.0 * M_PER_MM];
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(2, 0.05).expect("stack")).expect("solver");
    let o = DesignOptions { path_waypoints: 4, ..DesignOptions::default() };
    let r = solver.design_reach(goal, &o).expect("design");
    assert!(r.converged, "{r:?}");
    check(2, goal, &o, &r);
    // The energy objective ends at no more energy than the tension objective, and the
    // clearance objective no closer to anything.
    let e = solver.design_reach(goal, &DesignOptions { objective: Objective::Energy, ..o.clone() }).expect("energy");
    assert!(e.solution.energy <= r.solution.energy * 1.0001 + 1e-9, "{} vs {}", e.solution.energy, r.solution.energy);
    check(2, goal, &o, &e);
    let c = solver.design_reach(goal, &DesignOptions { objective: Objective::Clearance, ..o.clone() }).expect("clear");
    assert!(c.min_clearance >= r.min_clearance - 1e-6, "{} vs {}", c.min_clearance, r.min_clearance);
    check(2, goal, &o, &c);
    let target = vec![1.0; 6];
    let t = solver
        .design_reach(goal, &DesignOptions { objective: Objective::ClosestTo(target.clone()), ..o.clone() })
        .expect("closest");
    let dist = |s: &[f64]| s.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
    assert!(dist(&t.stiffness) <= dist(&r.stiffness) + 1e-9);
}

#[test]
fn the_thesis_one_and_two_obstacle_tasks_are_solved_with_a_path() {
    let goal = [-50.0 * M_PER_MM, 0.0, 50.0 * M_PER_MM];
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(5, 0.05).expect("stack")).expect("solver");
    for obstacles in [vec![wall(-25.0, 80.0, 300.0)], vec![wall(-25.0, 80.0, 300.0), wall(-60.0, 135.0, 200.0)]] {
        let o = DesignOptions { obstacles, path_waypoints: 8, ..DesignOptions::default() };
        let t = std::time::Instant::now();
        let r = solver.design_reach(goal, &o).expect("design");
        println!(
            "{} obstacle(s): {:.2} s, error {:.4} mm, clearance {:.2} mm (path {:.2} mm), tension {:.1} N, S {:?}",
            o.obstacles.len(),
            t.elapsed().as_secs_f64(),
            r.error / M_PER_MM,
            r.min_clearance / M_PER_MM,
            r.path_min_clearance / M_PER_MM,
            r.max_tension,
            r.stiffness
        );
        assert!(r.converged && r.error < 0.1 * M_PER_MM);
        check(5, goal, &o, &r);
    }
}

#[test]
fn goals_no_design_reaches_are_errors_with_the_closest_point() {
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(2, 0.05).expect("stack")).expect("solver");
    // Above the straight stack.
    let o = DesignOptions { starts: 2, ..DesignOptions::default() };
    match solver.design_reach([0.0, 0.0, 200.0 * M_PER_MM], &o) {
        Err(OrigamiError::Unreachable { nearest_mm, distance_mm, why, .. }) => {
            assert!(
                (nearest_mm[2] - 101.0).abs() < 1.0 && (distance_mm - 99.0).abs() < 1.0,
                "{nearest_mm:?} {distance_mm}"
            );
            assert!(why.contains("outside the workspace"), "{why}");
        }
        other => panic!("{other:?}"),
    }
    // Reachable, but not within a 5 N tension limit.
    let o = DesignOptions { starts: 2, max_tension: 5.0, ..DesignOptions::default() };
    match solver.design_reach([-50.0 * M_PER_MM, 0.0, 70.0 * M_PER_MM], &o) {
        Err(OrigamiError::Unreachable { why, .. }) => assert!(why.contains("within 5 N"), "{why}"),
        other => panic!("{other:?}"),
    }
    // Bad settings.
    assert!(solver.design_reach([f64::NAN, 0.0, 0.0], &DesignOptions::default()).is_err());
    assert!(solver.design_reach([0.0; 3], &DesignOptions { path_waypoints: 1, ..DesignOptions::default() }).is_err());
    assert!(
        solver
            .design_reach(
                [0.0; 3],
                &DesignOptions { objective: Objective::ClosestTo(vec![1.0]), ..DesignOptions::default() }
            )
            .is_err()
    );
}
