//! Reaching a goal by design: the stiffnesses `S` and tendon displacements `D` whose
//! equilibrium puts the end effector on (or closest to) a goal point.
//!
//! A projected Levenberg-Marquardt method on `r(S, D) = end effector - goal` inside the box
//! `S in [0.4, 2.5]^(3N)` N·m/rad (the thesis's design range) and `D in [0, reach]`, with the
//! exact Jacobian of the equilibrium ([`ThreeTendonSolver::sensitivity`]); every iterate is a
//! fresh equilibrium warm-started from the last, and the answer is re-solved cold and
//! checked. Several starts (seeded) because the map is not convex. Obstacles, self-collision
//! and paths are not part of this search.

use crate::error::{OrigamiError, Result};
use crate::three::{Method, ThreeTendonSolution, ThreeTendonSolver};

/// The thesis's design range of the SVJ stiffness, N·m/rad (section 4.2.2).
pub const DESIGN_STIFFNESS_RANGE: (f64, f64) = (0.4, 2.5);

/// Options of [`ThreeTendonSolver::closest_reach`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReachOptions {
    /// Keep these stiffnesses (3N, N·m/rad) and search the displacements only.
    pub fixed_stiffness: Option<Vec<f64>>,
    /// Number of starts (the first is the middle of the box).
    pub starts: usize,
    /// Seed of the other starts.
    pub seed: u64,
    /// Stop a start once the end effector is this close to the goal, m.
    pub tolerance: f64,
    /// Iterations per start.
    pub max_iterations: usize,
    /// The first start's stiffness (N·m/rad; default the middle of the range), when the
    /// stiffness is free.
    pub first_stiffness: Option<Vec<f64>>,
}

impl Default for ReachOptions {
    fn default() -> Self {
        Self { fixed_stiffness: None, starts: 16, seed: 1, tolerance: 1e-6, max_iterations: 200, first_stiffness: None }
    }
}

/// The best design found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachDesign {
    /// `S`, N·m/rad.
    pub stiffness: Vec<f64>,
    /// `D`, m.
    pub displacements: [f64; 3],
    /// The equilibrium (re-solved cold for this design).
    pub solution: ThreeTendonSolution,
    /// Distance of its end effector from the goal, m.
    pub error: f64,
    /// Levenberg-Marquardt iterations over all starts.
    pub iterations: usize,
}

/// splitmix64 in [0, 1).
pub(crate) fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

impl ThreeTendonSolver {
    /// The design (`S`, `D`) whose equilibrium end effector is closest to `goal` (base frame,
    /// m); see the [module docs](crate::design). Reachable goals come back with an `error`
    /// below `options.tolerance`; for others the closest point found.
    pub fn closest_reach(&mut self, goal: [f64; 3], options: &ReachOptions) -> Result<ReachDesign> {
        let n = self.n_modules();
        if goal.iter().any(|g| !g.is_finite()) {
            return Err(OrigamiError::InvalidInput { name: "goal", value: f64::NAN, reason: "must be finite" });
        }
        if let Some(s) = &options.fixed_stiffness
            && s.len() != 3 * n
        {
            return Err(OrigamiError::WrongLength { name: "fixed_stiffness", got: s.len(), expected: 3 * n });
        }
        let reach = self.reach();
        let (s_lo, s_hi) = DESIGN_STIFFNESS_RANGE;
        let n_s = 3 * n;
        // Variables: S (unless fixed) then D, each scaled to [0, 1] of its range.
        let free_s = options.fixed_stiffness.is_none();
        let n_z = if free_s { n_s + 3 } else { 3 };
        let unpack = |z: &[f64]| -> (Vec<f64>, [f64; 3]) {
            let s = match &options.fixed_stiffness {
                Some(s) => s.clone(),
                None => z[..n_s].iter().map(|u| s_lo + u * (s_hi - s_lo)).collect(),
            };
            let off = if free_s { n_s } else { 0 };
            (s, [0, 1, 2].map(|i| z[off + i] * reach[i] * 0.999))
        };
        let mut rng = options.seed;
        let mut best: Option<(f64, Vec<f64>)> = None;
        let mut iterations = 0;
        let mut out = ThreeTendonSolution::empty();
        for start in 0..options.starts.max(1) {
            let mut z: Vec<f64> = (0..n_z)
                .map(|k| if start == 0 { if k < n_z - 3 { 0.5 } else { 0.3 } } else { splitmix(&mut rng) })
                .collect();
            if start == 0
                && free_s
                && let Some(s0) = options.first_stiffness.as_ref().filter(|s0| s0.len() == n_s)
            {
                for (zk, v) in z.iter_mut().zip(s0) {
                    *zk = ((v - s_lo) / (s_hi - s_lo)).clamp(0.0, 1.0);
                }
            }
            let (s, d) = unpack(&z);
            if self.solve_into(&s, d, false, Method::Auto, &mut out).is_err() {
                continue;
            }
            let mut r: [f64; 3] = [0, 1, 2].map(|i| out.end_effector[i] - goal[i]);
            let mut cost = r.iter().map(|v| v * v).sum::<f64>();
            let mut mu = 1e-3;
            for _ in 0..options.max_iterations {
                if cost.sqrt() < options.tolerance {
                    break;
                }
                iterations += 1;
                let (s, _) = unpack(&z);
                let Ok(sens) = self.sensitivity(&s, &out) else { break };
                // Jacobian in the scaled variables.
                let np = sens.n_params;
                let jac: Vec<[f64; 3]> = (0..n_z)
                    .map(|k| {
                        let (col, width) = if free_s && k < n_s {
                            (k, s_hi - s_lo)
                        } else {
                            let i = if free_s { k - n_s } else { k };
                            (n_s + i, reach[i] * 0.999)
                        };
                        [0, 1, 2].map(|row| sens.end_effector[row * np + col] * width)
                    })
                    .collect();
                // Variables at a bound with the descent direction pointing out stay put.
                let grad: Vec<f64> = jac.iter().map(|c| (0..3).map(|row| c[row] * r[row]).sum()).collect();
                let active: Vec<usize> =
                    (0..n_z).filter(|&k| !((z[k] <= 0.0 && grad[k] > 0.0) || (z[k] >= 1.0 && grad[k] < 0.0))).collect();
                if active.is_empty() {
                    break;
                }
                let mut improved = false;
                for _ in 0..12 {
                    let m = active.len();
                    let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
                    let mut b = nalgebra::DVector::<f64>::zeros(m);
                    for (p, &kp) in active.iter().enumerate() {
                        b[p] = -grad[kp];
                        for (q, &kq) in active.iter().enumerate() {
                            a[(p, q)] = (0..3).map(|row| jac[kp][row] * jac[kq][row]).sum();
                        }
                        a[(p, p)] += mu * (1.0 + a[(p, p)]);
                    }
                    let Some(step) = a.cholesky().map(|c| c.solve(&b)) else {
                        mu *= 10.0;
                        continue;
                    };
                    let mut trial = z.clone();
                    for (p, &k) in active.iter().enumerate() {
                        trial[k] = (z[k] + step[p]).clamp(0.0, 1.0);
                    }
                    let (ts, td) = unpack(&trial);
                    let mut candidate = out.clone();
                    if self.solve_into(&ts, td, true, Method::Auto, &mut candidate).is_ok() {
                        let tr: [f64; 3] = [0, 1, 2].map(|i| candidate.end_effector[i] - goal[i]);
                        let tc = tr.iter().map(|v| v * v).sum::<f64>();
                        if tc < cost {
                            z = trial;
                            out = candidate;
                            r = tr;
                            cost = tc;
                            mu = (mu * 0.3).max(1e-12);
                            improved = true;
                            break;
                        }
                    }
                    mu *= 10.0;
                }
                if !improved {
                    break;
                }
            }
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, z.clone()));
            }
            if cost.sqrt() < options.tolerance {
                break;
            }
        }
        let Some((_, z)) = best else {
            return Err(OrigamiError::NotConverged {
                iterations,
                kkt_residual: f64::NAN,
                violation: f64::NAN,
                reason: "no start of the reach search could be solved".into(),
            });
        };
        let (stiffness, displacements) = unpack(&z);
        // The answer, re-solved cold.
        let solution = self.solve(&stiffness, displacements, None, Method::Auto)?;
        let error = (0..3).map(|i| (solution.end_effector[i] - goal[i]).powi(2)).sum::<f64>().sqrt();
        Ok(ReachDesign { stiffness, displacements, solution, error, iterations })
    }
}
