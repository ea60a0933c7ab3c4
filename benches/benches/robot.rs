//! The quadruped: one control step (0.1 s: ten physics steps, the controller, the motors and
//! the joints' thermal model) of `reconf/QuadrupedLocomotion-v0` playing the hand walking
//! pattern, and the environment's reset (a copy of the prepared robot plus 0.2 s of
//! settling).

use criterion::{Criterion, criterion_group, criterion_main};
use reconf_robot::locomotion::{HAND_WALK_DESIGN, hand_walk_action};
use reconf_robot::{Locomotion, LocomotionConfig};

fn locomotion(c: &mut Criterion) {
    let mut task = Locomotion::new(LocomotionConfig::default()).expect("task");
    task.start(&HAND_WALK_DESIGN).expect("start");
    let mut steps = 0;
    let mut g = c.benchmark_group("quadruped");
    g.sample_size(20);
    g.bench_function("locomotion step (0.1 s), hand walking pattern", |b| {
        b.iter(|| {
            if steps == 100 {
                task.start(&HAND_WALK_DESIGN).expect("start");
                steps = 0;
            }
            steps += 1;
            task.advance(hand_walk_action(task.time_s(), HAND_WALK_DESIGN[5])).expect("step")
        })
    });
    g.bench_function("locomotion reset (copy of the prepared robot + 0.2 s settling)", |b| {
        b.iter(|| task.start(&HAND_WALK_DESIGN).expect("start"))
    });
    g.finish();
}

criterion_group!(benches, locomotion);
criterion_main!(benches);
