//! Helpers shared by the simulator's tests.
#![allow(dead_code)]

use reconf_sim::Sim;

/// A seeded xorshift generator (reproducible sweeps).
pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Moves the command to `d` (m) at 1 mm per control step, then settles; `true` when at rest.
pub fn settle_at(sim: &mut Sim, d: [f64; 3]) -> bool {
    let mut c = [0.0; 3];
    while c != d {
        for i in 0..3 {
            c[i] += (d[i] - c[i]).clamp(-1e-3, 1e-3);
        }
        sim.set_command(c).expect("command");
        sim.control_step().expect("stable");
    }
    sim.settle(600).expect("stable")
}
