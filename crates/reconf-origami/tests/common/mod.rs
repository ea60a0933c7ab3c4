//! Helpers shared by the integration tests.

/// splitmix64: a seeded, dependency-free uniform generator.
pub struct Rng(pub u64);

impl Rng {
    /// A uniform number in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

use reconf_origami::{Method, ModuleShape, ThreeTendonSolution, ThreeTendonSolver};

/// The reference answer for a warm-started step: the clarabel SQP followed along the
/// command from `from` (the warm start's displacements, m) to `to` in equal steps, each
/// warm-started from the last, first 8 of them, then 64, 512 and 4,096 where the coarser
/// path jumped (a step moved the shape by more than the solver's own jump test allows, or
/// it reported a snap), stopped short of its command (a tendon reported blocked) or ended
/// elsewhere than the candidate (`agrees` is false): the finest path run is the reference.
/// A single SQP solve over a whole step of a deep fold can converge to another local
/// minimum than the quasi-static path reaches (measured: 3 of about 6,000 steps, end
/// effectors 10-11 mm apart), and paths of 8 to 1,000 SQP steps can stall at a stop that
/// paths of 2,000 SQP steps and of 1 to 256 Newton steps pass (once: the third tendon held
/// 1.2 mm short at 128 N, the end effector 17-19 mm from where the passing paths agree to
/// 1e-11 m). Where even the finest path jumps, the step holds a snap, and the answer after
/// it is the reference. Returns the answer and the number of steps it took (0 for a snap).
#[allow(dead_code)] // not every test binary uses it
pub fn followed_sqp(
    solver: &mut ThreeTendonSolver,
    stiffness: &[f64],
    warm: &[ModuleShape],
    from: [f64; 3],
    to: [f64; 3],
    agrees: impl Fn(&ThreeTendonSolution) -> bool,
) -> (ThreeTendonSolution, usize) {
    use reconf_origami::three::{JUMP_FACTOR, JUMP_FLOOR};
    const FINEST: usize = 4096;
    let mut finest = None;
    for steps in [8, 64, 512, 4096] {
        let mut shapes = warm.to_vec();
        let mut last = None;
        let mut jumped = false;
        for k in 1..=steps {
            let t = k as f64 / steps as f64;
            let d = [0, 1, 2].map(|i| from[i] + t * (to[i] - from[i]));
            let sol = solver.solve(stiffness, d, Some(&shapes), Method::Sqp).expect("reference SQP");
            let command = (0..3).map(|i| (to[i] - from[i]).abs()).fold(0.0, f64::max) / steps as f64;
            let moved = sol
                .shapes()
                .iter()
                .zip(&shapes)
                .flat_map(|(a, b)| (0..3).map(move |i| (a.diagonals[i] - b.diagonals[i]).abs()))
                .fold(0.0, f64::max);
            jumped |= sol.snap || moved > JUMP_FACTOR * command + JUMP_FLOOR || sol.blocked.iter().any(Option::is_some);
            if jumped && steps < FINEST {
                break;
            }
            shapes = sol.shapes().to_vec();
            last = Some(sol);
        }
        if steps == FINEST {
            finest = last.map(|l| (l, if jumped { 0 } else { steps }));
            break;
        }
        if !jumped {
            let last = last.expect("at least one step");
            if agrees(&last) {
                return (last, steps);
            }
        }
    }
    finest.expect("the finest path ran to its end")
}
