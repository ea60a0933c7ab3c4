//! The RL step (`solve_into` on the separable and the Newton path) allocates nothing once
//! warmed up.
// A counting allocator needs `unsafe impl GlobalAlloc`; it only forwards to `System`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use reconf_origami::geometry::MM;
use reconf_origami::three::ThreeTendonSolution;
use reconf_origami::{Chirality, Method, ModuleGeometry, ModuleGeometrySpec, SolvePath, ThreeTendonSolver, TopFrame};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwards the caller's contract to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One test (the counter is global, so the two paths must not run in parallel).
#[test]
fn rl_steps_do_not_allocate() {
    separable_steps_do_not_allocate();
    newton_steps_do_not_allocate();
}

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
    let s: Vec<f64> = (0..15).map(|i| 1e-3 * (0.4 + 0.13 * i as f64)).collect();
    let mut out = ThreeTendonSolution::empty();
    solver.solve_into(&s, [1.0 * MM, 0.0, 0.0], false, Method::Auto, &mut out).expect("first");
    let reference = solver.solve(&s, [6.0 * MM, 2.0 * MM, 0.5 * MM], None, Method::Separable).expect("reference");
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..100 {
        let f = k as f64 / 100.0;
        solver.solve_into(&s, [6.0 * MM * f, 2.0 * MM * f, 0.5 * MM], true, Method::Auto, &mut out).expect("step");
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after, before, "allocations in the RL step");
    solver.solve_into(&s, [6.0 * MM, 2.0 * MM, 0.5 * MM], true, Method::Auto, &mut out).expect("last");
    for (a, b) in out.diagonals.iter().zip(&reference.diagonals) {
        assert!((a - b).abs() < 1e-12);
    }
    assert_eq!(out.slack, reference.slack);
}

fn newton_steps_do_not_allocate() {
    let modules: Vec<ModuleGeometry> = (0..5)
        .map(|m| {
            let ch = if m % 2 == 0 { Chirality::Cw } else { Chirality::Ccw };
            ModuleGeometry::table21(ch)
        })
        .collect();
    let mut solver = ThreeTendonSolver::try_new(modules).expect("solver");
    let s: Vec<f64> = (0..15).map(|i| 1e-3 * (0.4 + 0.13 * i as f64)).collect();
    let mut out = ThreeTendonSolution::empty();
    solver.solve_into(&s, [1.0 * MM, 0.0, 0.0], false, Method::Auto, &mut out).expect("first");
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..100 {
        let f = k as f64 / 100.0;
        solver.solve_into(&s, [9.0 * MM * f, 4.0 * MM * f, 0.5 * MM], true, Method::Auto, &mut out).expect("step");
        assert_eq!(out.convergence.path, SolvePath::Newton, "step {k}");
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after, before, "allocations in the RL step");
}
