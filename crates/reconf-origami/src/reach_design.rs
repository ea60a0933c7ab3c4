//! Design by optimisation through the equilibrium: the stiffnesses `S` and tendon
//! displacements `D` whose quasi-static shape reaches a goal with every plate and link clear of
//! the obstacles, the base plane and the other modules, the tendon tensions within a limit and
//! an objective made smallest; then a collision-free tendon path from rest to that `D`.
//!
//! * Starts: [`ThreeTendonSolver::closest_reach`] (projected Levenberg-Marquardt on the exact
//!   end-effector Jacobian) from several seeds.
//! * Feasibility phase: an SQP in the scaled variables (S and D mapped to [0, 1]) whose
//!   quadratic subproblems clarabel solves: `min |r + J dz|^2 + rho |dz|^2 + P sum(slack)`
//!   with the clearances and tensions linearised (`c + G dz + slack >= margin`,
//!   `T + H dz - slack <= T_max`), the box and a trust region.
//! * Objective phase: the same subproblem with the reach linearised as an equality and the
//!   objective (peak tension, energy, smallest clearance, or distance to a given S) in the
//!   cost; a step is kept only if the fresh equilibrium still reaches, clears and holds.
//! * `J` (end effector) and `H` (tensions) are the exact sensitivities of the equilibrium
//!   ([`ThreeTendonSolver::sensitivity`]); the clearances' and energy's gradients are forward
//!   differences of warm-started re-solves (`3N + 3` solves per iteration: a clearance is the
//!   distance between two convex shapes, smooth only piecewise, and the differences are as
//!   good as its kinks allow).
//! * Every answer is re-solved cold and checked (reach, clearance, tensions) before it is
//!   returned.
//! * Path: with `S` fixed, a bidirectional rapidly-exploring random tree (RRT-Connect) in the
//!   three-dimensional space of tendon displacements between rest and the design's `D`, each
//!   edge checked every `path_resolution` along the way with warm-started solves, shortcut, and
//!   returned as `K` waypoints (the first at rest, the last the design's `D`); the segments
//!   between waypoints are straight in `D` and verified collision-free at half that spacing.
//!   The designs of all starts are tried in the order of their objective until one has a path.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::collision::{ChainCollider, ClearancePair, Obstacle};
use crate::design::{DESIGN_STIFFNESS_RANGE, ReachOptions};
use crate::error::{OrigamiError, Result};
use crate::three::{Method, ThreeTendonSolution, ThreeTendonSolver};
use reconf_units::M_PER_MM;

/// What the design makes smallest once the goal is reached.
#[derive(Debug, Clone, PartialEq)]
pub enum Objective {
    /// The largest tendon tension.
    Tension,
    /// The elastic energy of the shape.
    Energy,
    /// Minus the smallest clearance (the design keeps as far from everything as it can).
    Clearance,
    /// The distance (least squares, N·m/rad) to this stiffness vector.
    ClosestTo(Vec<f64>),
}

/// Settings of [`ThreeTendonSolver::design_reach`] (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOptions {
    /// Obstacles in the base frame.
    pub obstacles: Vec<Obstacle>,
    /// Link radius for the clearances, m.
    pub link_radius: f64,
    /// Keep every part above the base plane.
    pub base_plane: bool,
    /// Keep modules two or more apart clear of each other.
    pub self_collision: bool,
    /// Smallest clearance, m.
    pub clearance_margin: f64,
    /// Largest tendon tension, N.
    pub max_tension: f64,
    /// What to make smallest.
    pub objective: Objective,
    /// Keep these stiffnesses (N·m/rad) and design `D` only.
    pub fixed_stiffness: Option<Vec<f64>>,
    /// Starts (seeds `seed`, `seed + 1`, ...).
    pub starts: usize,
    /// Seed of the first start.
    pub seed: u64,
    /// Largest end-effector error of an answer, m.
    pub tolerance: f64,
    /// SQP iterations per phase and start.
    pub max_iterations: usize,
    /// Waypoints of the path (0: no path).
    pub path_waypoints: usize,
    /// Spacing of the collision checks of the path search, m of tendon displacement (the
    /// returned path is verified at half this spacing).
    pub path_resolution: f64,
    /// Tree extensions of the path search per design before it gives up (the designs of
    /// the other starts are tried in turn).
    pub path_max_nodes: usize,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            obstacles: Vec::new(),
            link_radius: crate::collision::DEFAULT_LINK_RADIUS,
            base_plane: true,
            self_collision: true,
            clearance_margin: 0.5 * M_PER_MM,
            max_tension: 1000.0,
            objective: Objective::Tension,
            fixed_stiffness: None,
            starts: 8,
            seed: 1,
            tolerance: 0.05 * M_PER_MM,
            max_iterations: 60,
            path_waypoints: 0,
            path_resolution: 3.0 * M_PER_MM,
            path_max_nodes: 400,
        }
    }
}

/// The answer of [`ThreeTendonSolver::design_reach`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReachDesignResult {
    /// `S`, N·m/rad.
    pub stiffness: Vec<f64>,
    /// `D`, m.
    pub displacements: [f64; 3],
    /// The tendon path from rest to `D` (waypoints, m; empty without a path).
    pub path: Vec<[f64; 3]>,
    /// The equilibrium at `D`, re-solved cold.
    pub solution: ThreeTendonSolution,
    /// End-effector error, m.
    pub error: f64,
    /// Smallest clearance of the final shape (among pairs within 20 mm), m.
    pub min_clearance: f64,
    /// Smallest clearance along the path (checked every `path_resolution`), m.
    pub path_min_clearance: f64,
    /// The end effector along the path at every check (base frame, m).
    pub path_track: Vec<[f64; 3]>,
    /// Largest tension, N.
    pub max_tension: f64,
    /// The objective's value (N, J, -m or (N·m/rad)^2).
    pub objective: f64,
    /// Every requirement met (reach, clearance, tension, path when asked).
    pub converged: bool,
    /// SQP iterations over all starts.
    pub iterations: usize,
    /// Equilibrium solves spent.
    pub solves: usize,
}

/// Clearance pairs further than this are left out of the subproblems, m.
const CUTOFF: f64 = 20.0 * M_PER_MM;
/// Weight of the constraint violations (mm of clearance, fractions of the tension limit)
/// against the squared reach error (mm^2), in the subproblems and the merit alike.
const PENALTY: f64 = 1e3;
/// Forward-difference step in the scaled variables.
const FD: f64 = 1e-4;

/// A planned path: waypoints (m), smallest clearance along it (m), end-effector track (m).
type Planned = (Vec<[f64; 3]>, f64, Vec<[f64; 3]>);

struct Evaluation {
    sol: ThreeTendonSolution,
    r_mm: [f64; 3],
    pairs: Vec<(ClearancePair, f64)>,
    tensions: [f64; 3],
    energy: f64,
}

impl Evaluation {
    fn max_tension(&self) -> f64 {
        self.tensions.iter().fold(0.0, |a: f64, t| a.max(*t))
    }
}

/// `z + step`, kept in the box.
fn stepped(z: &[f64], step: &[f64]) -> Vec<f64> {
    z.iter().zip(step).map(|(a, b)| (a + b).clamp(0.0, 1.0)).collect()
}

struct Problem<'a> {
    goal: [f64; 3],
    options: &'a DesignOptions,
    collider: ChainCollider,
    n_s: usize,
    free_s: bool,
    reach: [f64; 3],
    solves: usize,
}

impl Problem<'_> {
    fn n_z(&self) -> usize {
        if self.free_s { self.n_s + 3 } else { 3 }
    }

    fn width(&self, k: usize) -> f64 {
        let (lo, hi) = DESIGN_STIFFNESS_RANGE;
        if self.free_s && k < self.n_s {
            hi - lo
        } else {
            self.reach[k - if self.free_s { self.n_s } else { 0 }] * 0.999
        }
    }

    fn unpack(&self, z: &[f64]) -> (Vec<f64>, [f64; 3]) {
        let (lo, hi) = DESIGN_STIFFNESS_RANGE;
        let s = match &self.options.fixed_stiffness {
            Some(s) => s.clone(),
            None => z[..self.n_s].iter().map(|u| lo + u * (hi - lo)).collect(),
        };
        let off = if self.free_s { self.n_s } else { 0 };
        (s, [0, 1, 2].map(|i| z[off + i] * self.reach[i] * 0.999))
    }

    fn pack(&self, s: &[f64], d: &[f64; 3]) -> Vec<f64> {
        let (lo, hi) = DESIGN_STIFFNESS_RANGE;
        let mut z: Vec<f64> =
            if self.free_s { s.iter().map(|v| ((v - lo) / (hi - lo)).clamp(0.0, 1.0)).collect() } else { vec![] };
        z.extend((0..3).map(|i| (d[i] / (self.reach[i] * 0.999)).clamp(0.0, 1.0)));
        z
    }

    fn solve(
        &mut self,
        solver: &mut ThreeTendonSolver,
        z: &[f64],
        warm: Option<&ThreeTendonSolution>,
    ) -> Option<ThreeTendonSolution> {
        let (s, d) = self.unpack(z);
        let mut out = warm.cloned().unwrap_or_else(ThreeTendonSolution::empty);
        self.solves += 1;
        solver.solve_into(&s, d, warm.is_some(), Method::Auto, &mut out).ok()?;
        Some(out)
    }

    fn evaluate(
        &mut self,
        solver: &mut ThreeTendonSolver,
        z: &[f64],
        warm: Option<&ThreeTendonSolution>,
    ) -> Option<Evaluation> {
        let sol = self.solve(solver, z, warm)?;
        self.collider.update(sol.shapes()).ok()?;
        let mut pairs = Vec::new();
        self.collider.clearances(self.options.base_plane, self.options.self_collision, CUTOFF, &mut pairs);
        let r_mm = [0, 1, 2].map(|i| (sol.end_effector[i] - self.goal[i]) / M_PER_MM);
        Some(Evaluation { tensions: sol.tensions, energy: sol.energy, r_mm, pairs, sol })
    }

    fn min_clearance(e: &Evaluation) -> f64 {
        e.pairs.iter().map(|p| p.1).fold(CUTOFF, f64::min)
    }

    fn violation(&self, e: &Evaluation) -> f64 {
        let o = self.options;
        let c = e.pairs.iter().map(|p| (o.clearance_margin - p.1).max(0.0) / M_PER_MM).sum::<f64>();
        let t = e.tensions.iter().map(|t| (t - o.max_tension).max(0.0) / o.max_tension).sum::<f64>();
        c + t
    }

    /// The feasibility phase's merit: squared reach error (mm^2) plus the weighted violations,
    /// the subproblem's own cost.
    fn merit(&self, e: &Evaluation) -> f64 {
        Self::reach_error_mm(e).powi(2) + PENALTY * self.violation(e)
    }

    fn reach_error_mm(e: &Evaluation) -> f64 {
        e.r_mm.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    fn objective(&self, e: &Evaluation, z: &[f64]) -> f64 {
        match &self.options.objective {
            Objective::Tension => e.max_tension(),
            Objective::Energy => e.energy,
            Objective::Clearance => -Self::min_clearance(e),
            Objective::ClosestTo(s_ref) => {
                let (s, _) = self.unpack(z);
                s.iter().zip(s_ref).map(|(a, b)| (a - b).powi(2)).sum()
            }
        }
    }

    fn feasible(&self, e: &Evaluation) -> bool {
        Self::reach_error_mm(e) * M_PER_MM <= self.options.tolerance && self.violation(e) <= 1e-9
    }
}

/// The trust region after an accepted step (scaled variables).
fn grow(radius: f64) -> f64 {
    (radius * 1.5).min(0.3)
}

/// The trust region after a rejected step, or `None` once it is too small to matter.
fn shrink(radius: f64) -> Option<f64> {
    let r = radius * 0.4;
    (r >= 1e-5).then_some(r)
}

/// Dense matrix (row-major `rows x cols`) to CSC; `upper` keeps the upper triangle only.
fn csc(rows: usize, cols: usize, a: &[f64], upper: bool) -> CscMatrix<f64> {
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..cols {
        for r in 0..rows {
            if upper && r > c {
                continue;
            }
            let v = a[r * cols + c];
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// `min 1/2 x'Px + q'x` s.t. `A_eq x = b_eq`, `A x <= b` (dense, row-major); `None` unless
/// clarabel solves it.
fn qp(n: usize, p: &[f64], q: &[f64], eq: &[(Vec<f64>, f64)], ineq: &[(Vec<f64>, f64)]) -> Option<Vec<f64>> {
    let m = eq.len() + ineq.len();
    let mut a = vec![0.0; m * n];
    let mut b = vec![0.0; m];
    for (k, (row, rhs)) in eq.iter().chain(ineq).enumerate() {
        a[k * n..(k + 1) * n].copy_from_slice(row);
        b[k] = *rhs;
    }
    let mut cones = Vec::new();
    if !eq.is_empty() {
        cones.push(SupportedConeT::ZeroConeT(eq.len()));
    }
    if !ineq.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(ineq.len()));
    }
    let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(200).build().ok()?;
    let mut solver = DefaultSolver::new(&csc(n, n, p, true), q, &csc(m, n, &a, false), &b, &cones, settings).ok()?;
    solver.solve();
    matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
        .then(|| solver.solution.x.clone())
}

impl ThreeTendonSolver {
    /// The design reaching `goal` (base frame, m) under `options` (see the
    /// [module docs](crate::reach_design)). A goal no start can reach under the constraints is
    /// [`OrigamiError::Unreachable`] with the closest end effector found.
    pub fn design_reach(&mut self, goal: [f64; 3], options: &DesignOptions) -> Result<ReachDesignResult> {
        let n = self.n_modules();
        if goal.iter().any(|g| !g.is_finite()) {
            return Err(OrigamiError::InvalidInput { name: "goal", value: f64::NAN, reason: "must be finite" });
        }
        for (name, v) in [
            ("clearance_margin", options.clearance_margin),
            ("max_tension", options.max_tension),
            ("tolerance", options.tolerance),
            ("path_resolution", options.path_resolution),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(OrigamiError::InvalidInput { name, value: v, reason: "must be positive" });
            }
        }
        if let Objective::ClosestTo(s) = &options.objective
            && s.len() != 3 * n
        {
            return Err(OrigamiError::WrongLength { name: "objective stiffness", got: s.len(), expected: 3 * n });
        }
        if options.path_waypoints == 1 {
            return Err(OrigamiError::InvalidInput {
                name: "path waypoints",
                value: 1.0,
                reason: "a path needs at least 2 waypoints (rest and the goal's displacements)",
            });
        }
        let collider = ChainCollider::new(self.modules(), &options.obstacles, options.link_radius)?;
        let mut pb = Problem {
            goal,
            options,
            collider,
            n_s: 3 * n,
            free_s: options.fixed_stiffness.is_none(),
            reach: self.reach(),
            solves: 0,
        };
        let mut iterations = 0;
        // Every start's feasible design with its objective value.
        let mut feasible: Vec<(f64, Vec<f64>)> = Vec::new();
        let mut nearest: Option<(f64, [f64; 3], String)> = None;
        let mut rng_starts = options.seed ^ 0xD1CE;
        for start in 0..options.starts.max(1) {
            // Start k from a different stiffness: the middle of the range, then the soft-bottom
            // and soft-top gradients (the orders in which the modules fold), then random.
            let (lo, hi) = DESIGN_STIFFNESS_RANGE;
            let first: Vec<f64> = (0..3 * n)
                .map(|j| {
                    let h = (j / 3) as f64 / (n.max(2) - 1) as f64;
                    match start {
                        0 => 0.5 * (lo + hi),
                        1 => lo + (hi - lo) * (0.15 + 0.7 * h),
                        2 => hi - (hi - lo) * (0.15 + 0.7 * h),
                        _ => lo + (hi - lo) * crate::design::splitmix(&mut rng_starts),
                    }
                })
                .collect();
            let ro = ReachOptions {
                fixed_stiffness: options.fixed_stiffness.clone(),
                starts: 2,
                seed: options.seed.wrapping_add(start as u64 * 7919),
                first_stiffness: Some(first),
                ..ReachOptions::default()
            };
            let Ok(seed_design) = self.closest_reach(goal, &ro) else { continue };
            let mut z = pb.pack(&seed_design.stiffness, &seed_design.displacements);
            let Some(mut e) = pb.evaluate(self, &z, None) else { continue };
            // Feasibility phase.
            let mut radius = 0.05;
            for _ in 0..options.max_iterations {
                if pb.feasible(&e) {
                    break;
                }
                iterations += 1;
                let Some((step, _)) = self.subproblem(&mut pb, &z, &e, radius, false) else { break };
                let trial = stepped(&z, &step);
                match pb.evaluate(self, &trial, Some(&e.sol)) {
                    Some(te) if pb.merit(&te) < pb.merit(&e) => {
                        z = trial;
                        e = te;
                        radius = grow(radius);
                    }
                    _ => match shrink(radius) {
                        Some(r) => radius = r,
                        None => break,
                    },
                }
            }
            if !pb.feasible(&e) {
                let err = Problem::reach_error_mm(&e);
                let why = if pb.violation(&e) > 1e-9 {
                    format!(
                        "clear of obstacles and within {:.0} N (closest design: smallest clearance {:.2} mm, largest tension {:.1} N)",
                        options.max_tension,
                        Problem::min_clearance(&e) / M_PER_MM,
                        e.max_tension()
                    )
                } else {
                    String::from(
                        "(the constraints hold there, but no design gets closer: the goal is outside the workspace)",
                    )
                };
                let rank = err + 100.0 * pb.violation(&e);
                if nearest.as_ref().is_none_or(|(m, _, _)| rank < *m) {
                    nearest = Some((rank, e.sol.end_effector, why));
                }
                continue;
            }
            // Objective phase.
            let mut radius = 0.05;
            let mut f = pb.objective(&e, &z);
            for _ in 0..options.max_iterations {
                iterations += 1;
                let Some((step, predicted)) = self.subproblem(&mut pb, &z, &e, radius, true) else { break };
                if predicted > -1e-9 * (1.0 + f.abs()) {
                    break;
                }
                let trial = stepped(&z, &step);
                let accepted = pb
                    .evaluate(self, &trial, Some(&e.sol))
                    .filter(|te| pb.feasible(te))
                    .map(|te| (pb.objective(&te, &trial), te))
                    .filter(|(ft, _)| *ft < f);
                match accepted {
                    Some((ft, te)) => {
                        f = ft;
                        z = trial;
                        e = te;
                        radius = grow(radius);
                    }
                    _ => match shrink(radius) {
                        Some(r) => radius = r,
                        None => break,
                    },
                }
            }
            feasible.push((f, z));
        }
        feasible.sort_by(|a, b| a.0.total_cmp(&b.0));
        let Some((_, best)) = feasible.first() else {
            let (_, near, why) =
                nearest.unwrap_or((f64::NAN, [f64::NAN; 3], String::from("(no start could be solved)")));
            let d = (0..3).map(|i| (near[i] - goal[i]).powi(2)).sum::<f64>().sqrt();
            return Err(OrigamiError::Unreachable {
                nearest_mm: near.map(|v| v / M_PER_MM),
                distance_mm: d / M_PER_MM,
                tolerance_mm: options.tolerance / M_PER_MM,
                why,
            });
        };
        // With a path: the best design (by objective) that has one.
        let mut planned: Option<(Vec<f64>, Planned)> = None;
        if options.path_waypoints >= 2 {
            for (_, zf) in &feasible {
                let (s_f, d_f) = pb.unpack(zf);
                if let Some(found) = self.plan_path(&mut pb, &s_f, d_f) {
                    planned = Some((zf.clone(), found));
                    break;
                }
            }
        }
        let z = planned.as_ref().map_or_else(|| best.clone(), |(zf, _)| zf.clone());
        // The answer, re-solved cold and checked.
        let (stiffness, displacements) = pb.unpack(&z);
        let e = pb.evaluate(self, &z, None).ok_or_else(|| OrigamiError::NotConverged {
            iterations,
            kkt_residual: f64::NAN,
            violation: f64::NAN,
            reason: "the design's cold re-solve failed".into(),
        })?;
        let objective = pb.objective(&e, &z);
        let mut converged =
            pb.feasible(&e) && pb.collider.first_collision(options.base_plane, options.self_collision).is_none();
        let mut path = Vec::new();
        let mut path_track = Vec::new();
        let mut path_min_clearance = f64::INFINITY;
        if options.path_waypoints >= 2 {
            match planned {
                Some((_, (p, c, t))) => {
                    path = p;
                    path_min_clearance = c;
                    path_track = t;
                }
                None => converged = false,
            }
        }
        Ok(ReachDesignResult {
            error: Problem::reach_error_mm(&e) * M_PER_MM,
            min_clearance: Problem::min_clearance(&e),
            max_tension: e.max_tension(),
            objective,
            converged,
            iterations,
            solves: pb.solves,
            path,
            path_min_clearance,
            path_track,
            solution: e.sol,
            stiffness,
            displacements,
        })
    }

    /// One quadratic subproblem at `z`; returns the step and the model's predicted change of
    /// the objective (objective phase) or of the reach error squared (feasibility phase).
    fn subproblem(
        &mut self,
        pb: &mut Problem<'_>,
        z: &[f64],
        e: &Evaluation,
        radius: f64,
        objective_phase: bool,
    ) -> Option<(Vec<f64>, f64)> {
        let n_z = pb.n_z();
        let (s, _) = pb.unpack(z);
        let sens = self.sensitivity(&s, &e.sol).ok()?;
        let np = sens.n_params;
        let col = |k: usize| if pb.free_s { k } else { pb.n_s + k };
        // Jacobians in scaled variables: end effector (mm), tensions (N).
        let jac: Vec<[f64; 3]> = (0..n_z)
            .map(|k| [0, 1, 2].map(|row| sens.end_effector[row * np + col(k)] * pb.width(k) / M_PER_MM))
            .collect();
        let hjac: Vec<[f64; 3]> =
            (0..n_z).map(|k| [0, 1, 2].map(|row| sens.tensions[row * np + col(k)] * pb.width(k))).collect();
        // Clearances and energy by forward differences through warm re-solves.
        let n_c = e.pairs.len();
        let mut g = vec![0.0; n_c * n_z];
        let mut de = vec![0.0; n_z];
        for k in 0..n_z {
            let mut zp = z.to_vec();
            let h = if z[k] + FD <= 1.0 { FD } else { -FD };
            zp[k] += h;
            let sol = pb.solve(self, &zp, Some(&e.sol))?;
            pb.collider.update(sol.shapes()).ok()?;
            for (c, (pair, d0)) in e.pairs.iter().enumerate() {
                g[c * n_z + k] = (pb.collider.pair_clearance(pair) - d0) / h / M_PER_MM;
            }
            de[k] = (sol.energy - e.energy) / h;
        }
        pb.collider.update(e.sol.shapes()).ok()?;
        // Variables: dz (n_z), tau (1), clearance slacks (n_c), tension slacks (3).
        let nv = n_z + 1 + n_c + 3;
        let mut p = vec![0.0; nv * nv];
        let mut q = vec![0.0; nv];
        let rho = 1e-4;
        let o = pb.options;
        let t_scale = o.max_tension;
        let penalty = PENALTY;
        for a in 0..n_z {
            p[a * nv + a] += rho;
        }
        if !objective_phase {
            for a in 0..n_z {
                for b in 0..n_z {
                    p[a * nv + b] += 2.0 * (0..3).map(|r| jac[a][r] * jac[b][r]).sum::<f64>();
                }
                q[a] += 2.0 * (0..3).map(|r| jac[a][r] * e.r_mm[r]).sum::<f64>();
            }
        }
        for c in 0..n_c + 3 {
            q[n_z + 1 + c] = penalty;
        }
        let mut eq: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut ineq: Vec<(Vec<f64>, f64)> = Vec::new();
        let row = || vec![0.0; nv];
        // Clearance: c + G dz + slack >= margin  ->  -G dz - slack <= c - margin (mm).
        for c in 0..n_c {
            let mut r = row();
            for k in 0..n_z {
                r[k] = -g[c * n_z + k];
            }
            r[n_z + 1 + c] = -1.0;
            ineq.push((r, (e.pairs[c].1 - o.clearance_margin) / M_PER_MM));
        }
        // Tension: T + H dz - slack <= T_max (scaled by T_max).
        for i in 0..3 {
            let mut r = row();
            for k in 0..n_z {
                r[k] = hjac[k][i] / t_scale;
            }
            r[n_z + 1 + n_c + i] = -1.0;
            ineq.push((r, (o.max_tension - e.tensions[i]) / t_scale));
        }
        // Box and trust region.
        for k in 0..n_z {
            let mut up = row();
            up[k] = 1.0;
            ineq.push((up, (1.0 - z[k]).min(radius)));
            let mut lo = row();
            lo[k] = -1.0;
            ineq.push((lo, z[k].min(radius)));
        }
        // Slacks >= 0.
        for c in 0..n_c + 3 {
            let mut r = row();
            r[n_z + 1 + c] = -1.0;
            ineq.push((r, 0.0));
        }
        let tau = n_z;
        if objective_phase {
            // Keep reaching: r + J dz = 0 (mm).
            for rr in 0..3 {
                let mut r = row();
                for k in 0..n_z {
                    r[k] = jac[k][rr];
                }
                eq.push((r, -e.r_mm[rr]));
            }
            match &o.objective {
                Objective::Tension => {
                    q[tau] = 1.0;
                    for i in 0..3 {
                        let mut r = row();
                        for k in 0..n_z {
                            r[k] = hjac[k][i] / t_scale;
                        }
                        r[tau] = -1.0;
                        ineq.push((r, -e.tensions[i] / t_scale));
                    }
                }
                Objective::Energy => {
                    let scale = e.energy.abs().max(1e-9);
                    for k in 0..n_z {
                        q[k] += de[k] / scale;
                    }
                }
                Objective::Clearance => {
                    // Maximise tau <= c + G dz (mm) over the pairs near contact.
                    q[tau] = -1.0;
                    let mut r = row();
                    r[tau] = 1.0;
                    ineq.push((r, CUTOFF / M_PER_MM));
                    for c in 0..n_c {
                        let mut r = row();
                        for k in 0..n_z {
                            r[k] = -g[c * n_z + k];
                        }
                        r[tau] = 1.0;
                        ineq.push((r, e.pairs[c].1 / M_PER_MM));
                    }
                }
                Objective::ClosestTo(s_ref) => {
                    if pb.free_s {
                        let (lo, hi) = DESIGN_STIFFNESS_RANGE;
                        for k in 0..pb.n_s {
                            let w = (hi - lo).powi(2);
                            p[k * nv + k] += 2.0 * w;
                            q[k] += 2.0 * w * (s[k] - s_ref[k]) / (hi - lo);
                        }
                    }
                }
            }
        }
        if !matches!(o.objective, Objective::Tension | Objective::Clearance) || !objective_phase {
            // tau unused: pin it.
            let mut r = row();
            r[tau] = 1.0;
            eq.push((r, 0.0));
        }
        let x = qp(nv, &p, &q, &eq, &ineq)?;
        let step: Vec<f64> = x[..n_z].to_vec();
        // Predicted change of the model's cost.
        let mut pred = 0.0;
        for a in 0..nv {
            pred += q[a] * x[a];
            for b in 0..nv {
                pred += 0.5 * p[a * nv + b] * x[a] * x[b];
            }
        }
        Some((step, pred))
    }

    /// Collision-free path from rest to `target` with `stiffness` fixed (see the module docs):
    /// the waypoints and the smallest clearance along them.
    fn plan_path(&mut self, pb: &mut Problem<'_>, stiffness: &[f64], target: [f64; 3]) -> Option<Planned> {
        let o = pb.options;
        let reach = pb.reach;
        let mut rng = o.seed ^ 0x5EED;
        // Nodes of the two trees: displacement, parent, and the solution there (warm starts).
        struct Node {
            d: [f64; 3],
            parent: Option<usize>,
            sol: ThreeTendonSolution,
        }
        let solve_at =
            |this: &mut ThreeTendonSolver, pb: &mut Problem<'_>, d: [f64; 3], warm: Option<&ThreeTendonSolution>| {
                let mut out = warm.cloned().unwrap_or_else(ThreeTendonSolution::empty);
                pb.solves += 1;
                this.solve_into(stiffness, d, warm.is_some(), Method::Auto, &mut out).ok()?;
                pb.collider.update(out.shapes()).ok()?;
                let clear = pb.collider.first_collision(o.base_plane, o.self_collision).is_none();
                clear.then_some(out)
            };
        // Walks from `from` towards `to` in steps of the resolution; returns the last free
        // point reached (and its solution) and whether it got there.
        let walk = |this: &mut ThreeTendonSolver,
                    pb: &mut Problem<'_>,
                    from: &Node,
                    to: [f64; 3],
                    max_len: f64|
         -> (Option<([f64; 3], ThreeTendonSolution)>, bool) {
            let delta = [0, 1, 2].map(|i| to[i] - from.d[i]);
            let len = delta.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len < 1e-12 {
                return (None, true);
            }
            let go = len.min(max_len);
            let steps = (go / o.path_resolution).ceil().max(1.0) as usize;
            let mut last: Option<([f64; 3], ThreeTendonSolution)> = None;
            for k in 1..=steps {
                let t = go / len * k as f64 / steps as f64;
                let d = [0, 1, 2].map(|i| (from.d[i] + delta[i] * t).clamp(0.0, reach[i]));
                let warm = last.as_ref().map(|(_, s)| s).unwrap_or(&from.sol);
                match solve_at(this, pb, d, Some(warm)) {
                    Some(sol) => last = Some((d, sol)),
                    None => return (last, false),
                }
            }
            (last, go >= len)
        };
        let start_sol = solve_at(self, pb, [0.0; 3], None)?;
        let goal_sol = solve_at(self, pb, target, None)?;
        let mut trees: [Vec<Node>; 2] = [
            vec![Node { d: [0.0; 3], parent: None, sol: start_sol }],
            vec![Node { d: target, parent: None, sol: goal_sol }],
        ];
        let step_len = 15.0 * M_PER_MM;
        let nearest = |t: &[Node], d: [f64; 3]| {
            (0..t.len())
                .min_by(|&a, &b| {
                    let da: f64 = (0..3).map(|i| (t[a].d[i] - d[i]).powi(2)).sum();
                    let db: f64 = (0..3).map(|i| (t[b].d[i] - d[i]).powi(2)).sum();
                    da.total_cmp(&db)
                })
                .unwrap_or(0)
        };
        let mut joined: Option<(usize, usize)> = None;
        // Try the straight line first.
        let (_, straight) = walk(self, pb, &trees[0][0], target, f64::INFINITY);
        if straight {
            joined = Some((0, 0));
        }
        let mut a = 0;
        let mut count = 0;
        while joined.is_none() && count < o.path_max_nodes {
            count += 1;
            let sample = if count % 5 == 0 {
                trees[1 - a][0].d
            } else {
                [0, 1, 2].map(|i| crate::design::splitmix(&mut rng) * reach[i])
            };
            let k = nearest(&trees[a], sample);
            let (reached, _) = walk(self, pb, &trees[a][k], sample, step_len);
            let Some((d, sol)) = reached else {
                a = 1 - a;
                continue;
            };
            trees[a].push(Node { d, parent: Some(k), sol });
            let new = trees[a].len() - 1;
            // Connect the other tree towards the new node.
            let b = 1 - a;
            let kb = nearest(&trees[b], d);
            let mut cur = kb;
            loop {
                let (reached, arrived) = walk(self, pb, &trees[b][cur], d, step_len);
                match reached {
                    Some((dd, sol)) => {
                        trees[b].push(Node { d: dd, parent: Some(cur), sol });
                        cur = trees[b].len() - 1;
                        if arrived {
                            joined = Some(if a == 0 { (new, cur) } else { (cur, new) });
                            break;
                        }
                    }
                    None => {
                        if arrived {
                            joined = Some(if a == 0 { (new, cur) } else { (cur, new) });
                        }
                        break;
                    }
                }
            }
            a = 1 - a;
        }
        let (i0, i1) = joined?;
        let mut path: Vec<[f64; 3]> = Vec::new();
        let mut k = Some(i0);
        while let Some(i) = k {
            path.push(trees[0][i].d);
            k = trees[0][i].parent;
        }
        path.reverse();
        // Then tree 1 from the meeting node to its root, the target (the meeting point may
        // be in both trees).
        let mut k = Some(i1);
        while let Some(i) = k {
            if path.last() != Some(&trees[1][i].d) {
                path.push(trees[1][i].d);
            }
            k = trees[1][i].parent;
        }
        // Shortcut: drop a waypoint when the straight segment around it is free.
        let free_segment = |this: &mut ThreeTendonSolver, pb: &mut Problem<'_>, a: [f64; 3], b: [f64; 3]| {
            let Some(sol) = solve_at(this, pb, a, None) else { return false };
            let node = Node { d: a, parent: None, sol };
            walk(this, pb, &node, b, f64::INFINITY).1
        };
        let mut i = 0;
        while i + 2 < path.len() {
            if free_segment(self, pb, path[i], path[i + 2]) {
                path.remove(i + 1);
            } else {
                i += 1;
            }
        }
        // K waypoints: subdivide the longest segments (keeping the shape of the path).
        let k_want = o.path_waypoints;
        if path.len() > k_want {
            return None;
        }
        while path.len() < k_want {
            let (j, _) = (0..path.len() - 1)
                .map(|j| (j, (0..3).map(|c| (path[j + 1][c] - path[j][c]).powi(2)).sum::<f64>()))
                .max_by(|a, b| a.1.total_cmp(&b.1))?;
            let mid = [0, 1, 2].map(|c| 0.5 * (path[j][c] + path[j + 1][c]));
            path.insert(j + 1, mid);
        }
        // The smallest clearance along the final path, densely.
        let mut min_c = f64::INFINITY;
        let mut warm: Option<ThreeTendonSolution> = None;
        let mut pairs = Vec::new();
        let mut track = Vec::new();
        for w in path.windows(2) {
            let len = (0..3).map(|c| (w[1][c] - w[0][c]).powi(2)).sum::<f64>().sqrt();
            // The returned path is verified at twice the search's resolution.
            let steps = (2.0 * len / o.path_resolution).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let d = [0, 1, 2].map(|c| w[0][c] + (w[1][c] - w[0][c]) * k as f64 / steps as f64);
                let mut out = warm.clone().unwrap_or_else(ThreeTendonSolution::empty);
                pb.solves += 1;
                self.solve_into(stiffness, d, warm.is_some(), Method::Auto, &mut out).ok()?;
                pb.collider.update(out.shapes()).ok()?;
                if pb.collider.first_collision(o.base_plane, o.self_collision).is_some() {
                    return None;
                }
                pb.collider.clearances(o.base_plane, o.self_collision, CUTOFF, &mut pairs);
                min_c = pairs.iter().map(|p| p.1).fold(min_c, f64::min);
                track.push(out.end_effector);
                warm = Some(out);
            }
        }
        Some((path, min_c.min(CUTOFF), track))
    }
}
