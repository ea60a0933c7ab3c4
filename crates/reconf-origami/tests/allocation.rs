//! The RL step (`solve_into` on the separable and the Newton path) allocates nothing once
//! warmed up.
#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

use reconf_origami::three::ThreeTendonSolution;
use reconf_origami::{Chirality, Method, ModuleGeometry, ModuleGeometrySpec, SolvePath, ThreeTendonSolver, TopFrame};
use reconf_units::M_PER_MM;

#[test]
fn separable_steps_do_not_allocate() {
    let modules: Vec<ModuleGeometry> = (0..5)
        .map(|m| {
            let ch = if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw };
            let mut spec = ModuleGeometrySpec::table21(ch, TopFrame::default());
            spec.tube_stiffness = 0.0;
            ModuleGeometry::try_new(&spec).expect("geometry")
        })
        .collect();
    let mut solver = ThreeTendonSolver::try_new(modules).expect("solver");
    let s: Vec<f64> = (0..15).map(|i| 0.4 + 0.13 * i as f64).collect();
    let mut out = ThreeTendonSolution::empty();
    solver.solve_into(&s, [1.0 * M_PER_MM, 0.0, 0.0], false, Method::Auto, &mut out).expect("first");
    let reference =
        solver.solve(&s, [6.0 * M_PER_MM, 2.0 * M_PER_MM, 0.5 * M_PER_MM], None, Method::Separable).expect("reference");
    let before = allocations();
    for k in 0..100 {
        let f = k as f64 / 100.0;
        solver
            .solve_into(&s, [6.0 * M_PER_MM * f, 2.0 * M_PER_MM * f, 0.5 * M_PER_MM], true, Method::Auto, &mut out)
            .expect("step");
    }
    let after = allocations();
    assert_eq!(after, before, "allocations in the RL step");
    solver
        .solve_into(&s, [6.0 * M_PER_MM, 2.0 * M_PER_MM, 0.5 * M_PER_MM], true, Method::Auto, &mut out)
        .expect("last");
    for (a, b) in out.diagonals.iter().zip(&reference.diagonals) {
        assert!((a - b).abs() < 1e-12);
    }
    assert_eq!(out.slack, reference.slack);
}

#[test]
fn newton_steps_do_not_allocate() {
    let modules: Vec<ModuleGeometry> = (0..5)
        .map(|m| {
            let ch = if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw };
            ModuleGeometry::table21(ch)
        })
        .collect();
    let mut solver = ThreeTendonSolver::try_new(modules).expect("solver");
    let s: Vec<f64> = (0..15).map(|i| 0.4 + 0.13 * i as f64).collect();
    let mut out = ThreeTendonSolution::empty();
    solver.solve_into(&s, [1.0 * M_PER_MM, 0.0, 0.0], false, Method::Auto, &mut out).expect("first");
    let before = allocations();
    for k in 0..100 {
        let f = k as f64 / 100.0;
        solver
            .solve_into(&s, [9.0 * M_PER_MM * f, 4.0 * M_PER_MM * f, 0.5 * M_PER_MM], true, Method::Auto, &mut out)
            .expect("step");
        assert_eq!(out.convergence.path, SolvePath::Newton, "step {k}");
    }
    let after = allocations();
    assert_eq!(after, before, "allocations in the RL step");
}
