//! The environments' step is allocation-free where the models are: the kinematic step (the
//! solver's fast path and the collider) allocates nothing; the physics step only what rapier
//! allocates per physics step.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::allocations;
use reconf_envs::env::TaskConfig;
use reconf_envs::{Env, KinematicReachConfig, PhysicsReachConfig};

#[test]
fn kinematic_steps_do_not_allocate() {
    let mut env = Env::new(TaskConfig::Kinematic(KinematicReachConfig {
        max_steps: 1000,
        obstacle_1: false,
        ..Default::default()
    }))
    .expect("env");
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(2), None, None, &mut obs).expect("reset");
    // Warm up (the solution buffers fill on the first solves).
    for _ in 0..3 {
        env.step(&[0.1, 0.0, 0.05], &mut obs).expect("step");
    }
    let mut clean = 0;
    let steps = 60;
    for k in 0..steps {
        let a = [0.1, 0.05 * (k % 3) as f64, 0.05];
        let before = allocations();
        let r = env.step(&a, &mut obs).expect("step");
        assert!(!r.terminated && !r.truncated, "{r:?}");
        clean += usize::from(allocations() == before);
    }
    // A step the fast path cannot certify falls back to the SQP, which allocates.
    assert!(clean * 10 >= steps * 9, "{clean} of {steps} steps allocation-free");
}

#[test]
fn physics_steps_allocate_only_what_rapier_does() {
    let mut env = Env::new(TaskConfig::Physics(PhysicsReachConfig::default())).expect("env");
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(2), None, None, &mut obs).expect("reset");
    env.step(&[0.5, 0.0, 0.0], &mut obs).expect("step");
    let before = allocations();
    let steps = 10;
    for _ in 0..steps {
        env.step(&[0.5, 0.2, 0.0], &mut obs).expect("step");
    }
    let per_physics_step = (allocations() - before) as f64 / (steps * 10) as f64;
    assert!(per_physics_step <= 12.0, "{per_physics_step} allocations per physics step");
}
