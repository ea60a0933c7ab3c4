//! Counts the heap allocations of physics steps once the simulation is warmed up. The
//! simulator's own code allocates nothing per step; rapier 0.36's pipeline does (measured:
//! 2 per step for a single free body, 4 when a joint's motor is changed each step, 8 for a
//! two-module stack), so the test bounds the count instead of asserting zero.
#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

use reconf_origami::geometry::alternating_stack;
use reconf_sim::{Sim, SimConfig};

#[test]
fn warmed_up_steps_allocate_only_what_rapier_does() {
    let mut sim = Sim::new(SimConfig::new(alternating_stack(2, 0.05).expect("stack"))).expect("sim");
    sim.reset(&[1.0; 6]).expect("reset");
    let drive = |sim: &mut Sim, k: usize| {
        let d = 3e-3 * (1.0 - (k as f64 * 0.01).cos());
        sim.set_command([d, 0.5 * d, 0.0]).expect("command");
        sim.step().expect("stable");
    };
    for k in 0..500 {
        drive(&mut sim, k);
    }
    let before = allocations();
    for k in 500..1500 {
        drive(&mut sim, k);
    }
    let per_step = (allocations() - before) as f64 / 1000.0;
    println!("allocations per physics step: {per_step}");
    assert!(per_step <= 12.0, "{per_step} allocations per physics step (rapier's own: about 8)");
}
