//! Bistable module: forward solve, the 201 x 161 phase grid, both inverse solves.
//! Compare with `benches/bistable_scipy.py` (see BENCHMARKS.md).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use reconf_bistable::units::{deg_to_rad, mj_to_j};
use reconf_bistable::{BistableModule, SpringProfile, Tuning, inverse, phase, solve};

fn benches(c: &mut Criterion) {
    let m = BistableModule::default();
    c.bench_function("bistable/forward_solve", |b| {
        b.iter(|| solve(black_box(&m), black_box(Tuning::from_deg_mm(-30.0, 25.0))))
    });
    let profile = SpringProfile::new(&m, 0.025).unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("bistable/classify_one_cell", |b| b.iter(|| profile.classify(black_box(-0.5))));
    c.bench_function("bistable/phase_grid_201x161", |b| b.iter(|| phase::phase_grid(black_box(&m), 201, 161, |_| {})));
    c.bench_function("bistable/inverse_angles", |b| {
        b.iter(|| inverse::for_resting_angles(black_box(&m), deg_to_rad(-90.0), deg_to_rad(60.0)))
    });
    c.bench_function("bistable/inverse_barriers", |b| {
        b.iter(|| inverse::for_barriers(black_box(&m), mj_to_j(50.0), mj_to_j(30.0)))
    });
}

criterion_group!(bistable, benches);
criterion_main!(bistable);
