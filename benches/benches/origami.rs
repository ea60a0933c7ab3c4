//! Origami modules: the single-module sweep to a final shape, the three-tendon solve for
//! N = 2, 4, 5 (cold and warm started: the clarabel SQP and the certified Newton fast path
//! with tube stiffness, and the exact separable path without),
//! and the 8^4 final-shape enumeration. Compare with `benches/slsqp_origami.py`
//! (see BENCHMARKS.md).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use reconf_origami::central::{CentralTendonSolver, FinalShapeTable, SvjStates, THESIS_STEP};
use reconf_origami::{Chirality, Method, ModuleGeometry, ThreeTendonSolver};
use reconf_units::M_PER_MM;

fn chain(n: usize, tube: f64) -> Vec<ModuleGeometry> {
    reconf_origami::geometry::alternating_stack(n, tube).unwrap_or_else(|e| panic!("{e}"))
}

/// Seeded stiffness vector in the thesis's range 0.4..2.5 N·m/rad.
fn stiffness(n: usize) -> Vec<f64> {
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    (0..3 * n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            0.4 + 2.1 * (state % 10_000) as f64 / 10_000.0
        })
        .collect()
}

const D: [f64; 3] = [8.0 * M_PER_MM, 3.0 * M_PER_MM, 0.5 * M_PER_MM];
const D_NEXT: [f64; 3] = [8.2 * M_PER_MM, 2.9 * M_PER_MM, 0.6 * M_PER_MM];

fn benches(c: &mut Criterion) {
    let module = ModuleGeometry::table21(Chirality::Ccw);
    let mut group = c.benchmark_group("origami");
    group.sample_size(20);
    group.bench_function("single_module_bend_sweep_to_final", |b| {
        b.iter(|| {
            let mut s = CentralTendonSolver::try_new(vec![module.clone()], vec![SvjStates([true, false, true])], 1.0)
                .unwrap_or_else(|e| panic!("{e}"));
            black_box(s.sweep(THESIS_STEP, None).unwrap_or_else(|e| panic!("{e}")))
        })
    });
    for n in [2usize, 4, 5] {
        let s = stiffness(n);
        for (label, tube, method) in
            [("sqp", 5e-5, Method::Sqp), ("newton", 5e-5, Method::Newton), ("separable", 0.0, Method::Separable)]
        {
            let mut solver = ThreeTendonSolver::try_new(chain(n, tube)).unwrap_or_else(|e| panic!("{e}"));
            let base = solver.solve(&s, D, None, method).unwrap_or_else(|e| panic!("{e}"));
            let warm = base.shapes().to_vec();
            group.bench_function(format!("three_tendon_{label}_n{n}_cold"), |b| {
                b.iter(|| black_box(solver.solve(black_box(&s), black_box(D_NEXT), None, method)))
            });
            group.bench_function(format!("three_tendon_{label}_n{n}_warm"), |b| {
                b.iter(|| black_box(solver.solve(black_box(&s), black_box(D_NEXT), Some(&warm), method)))
            });
        }
    }
    let four = chain(4, 5e-5);
    group.bench_function("final_shapes_8x4_table_and_enumeration", |b| {
        b.iter(|| {
            let table = FinalShapeTable::try_new(black_box(&four), 1.0).unwrap_or_else(|e| panic!("{e}"));
            black_box(table.iter().map(|s| s.pose.translation.z).sum::<f64>())
        })
    });
    let table = FinalShapeTable::try_new(&four, 1e-3).unwrap_or_else(|e| panic!("{e}"));
    group.bench_function("enumerate_8x4_compose_only", |b| {
        b.iter(|| black_box(table.iter().map(|s| s.pose.translation.z).sum::<f64>()))
    });
    group.finish();
}

criterion_group!(origami, benches);
criterion_main!(origami);
