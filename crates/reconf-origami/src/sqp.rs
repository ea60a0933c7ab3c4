//! Sequential quadratic programming over the diagonal lengths of a module chain, with
//! `clarabel` solving each quadratic subproblem.
//!
//! Variables are the free diagonals scaled by their rest lengths (`x = b / b_ini`). Every
//! module's energy and nonlinear constraints depend on its own three diagonals only (the tube
//! angles are measured against the module's own plates), so the Hessian is block diagonal and
//! each iteration costs one forward-kinematics solve per module plus, where the central tendon's
//! row or the plate rows need them, two per free diagonal (central finite differences of the
//! kinematics; the SVJ terms are analytic).
//!
//! Subproblem at `x`: minimise `p' H p / 2 + g' p` subject to the linearised tendon equality
//! (central tendon) or the tension-only tendon rows (Eq. 4.11, linear), the linearised plate
//! clearances, the bounds `x_min <= x + p <= 1` and a trust region. `H` is the SVJ Hessian, a
//! Gauss-Newton tube term and, for the central tendon, the multiplier times the tendon's
//! curvature, projected onto the positive semidefinite cone per block. Steps are accepted by
//! an l1 merit line search. The clarabel solver is built once per problem shape and updated in
//! place afterwards.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::energy::acos_squared;
use crate::error::{OrigamiError, Result};
use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;
use crate::newton::{TubeRest, evaluate as evaluate_exact};

/// Tuning of the SQP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverSettings {
    /// Most SQP iterations before giving up.
    pub max_iterations: usize,
    /// Convergence threshold on the scaled KKT residual.
    pub kkt_tolerance: f64,
    /// Convergence threshold on the constraint violation (relative to the rest length).
    pub feasibility_tolerance: f64,
    /// Largest change of any scaled diagonal length per iteration.
    pub trust_radius: f64,
    /// A solve whose KKT residual stalls (less than a 10 % decrease over 5 iterations) below
    /// this threshold is accepted (at a plate contact the finite-difference constraint
    /// Jacobians limit the attainable residual); its report carries the residual reached.
    pub acceptable_kkt_tolerance: f64,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            kkt_tolerance: 1e-7,
            feasibility_tolerance: 1e-10,
            trust_radius: 0.25,
            acceptable_kkt_tolerance: 1e-6,
        }
    }
}

/// How a returned solution was reached.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Convergence {
    /// SQP iterations.
    pub iterations: usize,
    /// Scaled KKT residual at the solution: stationarity of the Lagrangian (relative to the
    /// gradient scale) plus complementarity.
    pub kkt_residual: f64,
    /// Largest constraint violation, relative to the mean rest length.
    pub violation: f64,
    /// Which path produced the solution.
    pub path: SolvePath,
}

/// The path that produced a solution (see [`Convergence::path`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum SolvePath {
    /// The clarabel SQP, asked for directly (or the central-tendon solver).
    #[default]
    Sqp,
    /// The exact separable solution (no tube stiffness).
    Separable,
    /// The certified active-set Newton fast path (three tendons).
    Newton,
    /// The clarabel SQP after the fast path could not certify a solution.
    SqpAfterNewton,
}

/// The tendon model of a chain problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum TendonModel {
    /// One tendon through the plate centres (chapter 2): `sum_j Delta_j(B^j) = displacement`.
    Central { displacement: f64 },
    /// Three tension-only tendons along the diagonals (Eq. 4.11).
    Three { displacements: [f64; 3] },
}

const FD_STEP: f64 = 1e-6;
const FD_STEP_HESSIAN: f64 = 1e-4;
/// Step (scaled length) of the central differences of the exact tube gradient.
const FD_STEP_TUBE_HESSIAN: f64 = 1e-5;

/// Per-module evaluation.
#[derive(Debug, Clone, Copy)]
struct BlockEval {
    shape: ModuleShape,
    energy: f64,
    grad: [f64; 3],
    hess: Matrix3<f64>,
    delta: f64,
    delta_grad: [f64; 3],
    delta_hess: Matrix3<f64>,
    /// Curvature of the plate clearances weighted by their multipliers (the constraint part
    /// of the Lagrangian's Hessian at a contact), per scaled length squared, m.
    contact_hess: Matrix3<f64>,
    clearance: [f64; 6],
    clearance_jac: [[f64; 3]; 6],
}

impl BlockEval {
    fn new(shape: ModuleShape) -> Self {
        BlockEval {
            shape,
            energy: 0.0,
            grad: [0.0; 3],
            hess: Matrix3::zeros(),
            delta: 0.0,
            delta_grad: [0.0; 3],
            delta_hess: Matrix3::zeros(),
            contact_hess: Matrix3::zeros(),
            clearance: [0.0; 6],
            clearance_jac: [[0.0; 3]; 6],
        }
    }
}

/// Workspace of the SQP for one chain shape (numbers of modules, which diagonals are free,
/// tendon model kind, plate constraints on/off). Reusable across solves.
pub(crate) struct ChainSqp {
    free: Vec<[bool; 3]>,
    var_of: Vec<[Option<usize>; 3]>,
    n_vars: usize,
    central: bool,
    plates: bool,
    n_eq: usize,
    n_tendon_rows: usize,
    n_rows: usize,
    x: Vec<f64>,
    x_trial: Vec<f64>,
    lower: Vec<f64>,
    p: Vec<f64>,
    z: Vec<f64>,
    grad: Vec<f64>,
    blocks: Vec<BlockEval>,
    trial: Vec<BlockEval>,
    p_mat: CscMatrix<f64>,
    a_mat: CscMatrix<f64>,
    q_vec: Vec<f64>,
    b_vec: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
    eq_multiplier: f64,
    /// Multipliers of each module's plate rows from the last subproblem.
    contact_multipliers: Vec<[f64; 6]>,
    tubes: Vec<TubeRest>,
}

impl std::fmt::Debug for ChainSqp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChainSqp").field("n_vars", &self.n_vars).field("central", &self.central).finish()
    }
}

/// What a successful solve returns.
#[derive(Debug, Clone)]
pub(crate) struct ChainSolution {
    pub shapes: Vec<ModuleShape>,
    pub energy: f64,
    pub convergence: Convergence,
    /// Tendon tensions (N): the multipliers of the tendon rows (three tendons) or of the
    /// displacement equality (central tendon, one entry).
    pub tensions: Vec<f64>,
}

fn qp_settings() -> DefaultSettings<f64> {
    let mut s: DefaultSettings<f64> = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .build()
        .unwrap_or_default();
    s.tol_gap_abs = 1e-9;
    s.tol_gap_rel = 1e-9;
    s.tol_feas = 1e-9;
    s.max_iter = 100;
    // The subproblems are small and well scaled: skipping iterative refinement saves a fifth
    // of the time at no loss in the SQP's KKT residuals (the tests check them).
    s.iterative_refinement_enable = false;
    s
}

impl ChainSqp {
    pub(crate) fn new(modules: &[ModuleGeometry], free: &[[bool; 3]], central: bool, plates: bool) -> Self {
        let n_modules = modules.len();
        let mut var_of = vec![[None; 3]; n_modules];
        let mut n_vars = 0;
        for (m, f) in free.iter().enumerate() {
            for i in 0..3 {
                if f[i] {
                    var_of[m][i] = Some(n_vars);
                    n_vars += 1;
                }
            }
        }
        let n_eq = usize::from(central);
        let n_tendon_rows = if central { 0 } else { 3 };
        let n_plate_rows = if plates { 6 * n_modules } else { 0 };
        let n_rows = n_eq + n_tendon_rows + n_plate_rows + 2 * n_vars;
        // P: upper triangle of the block-diagonal Hessian.
        let mut p_colptr = vec![0usize];
        let mut p_rows = Vec::new();
        // A: see the module docs for the row order.
        let mut a_colptr = vec![0usize];
        let mut a_rows = Vec::new();
        for m in 0..n_modules {
            for i in 0..3 {
                let Some(v) = var_of[m][i] else { continue };
                for k in 0..=i {
                    if let Some(u) = var_of[m][k] {
                        p_rows.push(u);
                    }
                }
                p_colptr.push(p_rows.len());
                if central {
                    a_rows.push(0);
                } else {
                    a_rows.push(n_eq + i);
                }
                if plates {
                    for c in 0..6 {
                        a_rows.push(n_eq + n_tendon_rows + 6 * m + c);
                    }
                }
                let bound_row = n_eq + n_tendon_rows + n_plate_rows + 2 * v;
                a_rows.push(bound_row);
                a_rows.push(bound_row + 1);
                a_colptr.push(a_rows.len());
            }
        }
        let p_nnz = p_rows.len();
        let a_nnz = a_rows.len();
        let p_mat = CscMatrix::new(n_vars, n_vars, p_colptr, p_rows, vec![0.0; p_nnz]);
        let a_mat = CscMatrix::new(n_rows, n_vars, a_colptr, a_rows, vec![0.0; a_nnz]);
        let mut cones = Vec::new();
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        if n_rows > n_eq {
            cones.push(SupportedConeT::NonnegativeConeT(n_rows - n_eq));
        }
        let rest: Vec<BlockEval> = modules.iter().map(|g| BlockEval::new(g.rest_shape())).collect();
        let mut lower = vec![0.0; n_vars];
        for (m, g) in modules.iter().enumerate() {
            for i in 0..3 {
                if let Some(v) = var_of[m][i] {
                    let b_ini = g.diagonal_rest_lengths()[i];
                    let (b_min, _) = g.diagonal_length_range(i);
                    lower[v] = (b_min * 1.0001 / b_ini).max(1e-3);
                }
            }
        }
        ChainSqp {
            free: free.to_vec(),
            var_of,
            n_vars,
            central,
            plates,
            n_eq,
            n_tendon_rows,
            n_rows,
            x: vec![1.0; n_vars],
            x_trial: vec![1.0; n_vars],
            lower,
            p: vec![0.0; n_vars],
            z: vec![0.0; n_rows],
            grad: vec![0.0; n_vars],
            blocks: rest.clone(),
            trial: rest,
            p_mat,
            a_mat,
            q_vec: vec![0.0; n_vars],
            b_vec: vec![0.0; n_rows],
            cones,
            solver: None,
            eq_multiplier: 0.0,
            contact_multipliers: vec![[0.0; 6]; n_modules],
            tubes: modules.iter().map(TubeRest::new).collect(),
        }
    }

    /// Replaces the smallest scaled length of every free diagonal (per module).
    pub(crate) fn set_lower_bounds(&mut self, lower: &[[f64; 3]]) {
        for (m, l) in lower.iter().enumerate() {
            for i in 0..3 {
                if let Some(v) = self.var_of[m][i] {
                    self.lower[v] = l[i];
                }
            }
        }
    }

    /// Smallest scaled length of each free diagonal.
    pub(crate) fn lower_bound(&self, module: usize, diagonal: usize) -> Option<f64> {
        self.var_of[module][diagonal].map(|v| self.lower[v])
    }

    /// Solves from the start shapes `start` (warm start), writing nothing on failure.
    pub(crate) fn solve(
        &mut self,
        modules: &[ModuleGeometry],
        stiffness: &[[f64; 3]],
        tendons: TendonModel,
        start: &[ModuleShape],
        settings: &SolverSettings,
    ) -> Result<ChainSolution> {
        let n_modules = modules.len();
        let b_ref = modules.iter().map(|g| g.diagonal_rest_lengths().iter().sum::<f64>()).sum::<f64>()
            / (3.0 * n_modules as f64);
        let mut f_scale = 0.0_f64;
        for (m, g) in modules.iter().enumerate() {
            for i in 0..3 {
                if self.free[m][i] {
                    f_scale = f_scale.max(stiffness[m][i]);
                }
            }
            f_scale = f_scale.max(g.tube_stiffness());
        }
        let f_scale = if f_scale > 0.0 { f_scale } else { 1.0 };
        // Start point: the given shapes, free diagonals clipped into their bounds.
        for m in 0..n_modules {
            self.blocks[m].shape = start[m];
            for i in 0..3 {
                if let Some(v) = self.var_of[m][i] {
                    let x = start[m].diagonals[i] / modules[m].diagonal_rest_lengths()[i];
                    self.x[v] = x.clamp(self.lower[v], 1.0);
                }
            }
        }
        self.eq_multiplier = 0.0;
        // A fresh clarabel solver per solve (reused across its iterations): one updated in
        // place keeps the scaling of the problem it was built for, which made a solve depend
        // on the one before it and, rarely, fail near a contact (about 10 us per solve).
        self.solver = None;
        for w in &mut self.contact_multipliers {
            *w = [0.0; 6];
        }
        evaluate_all(self, modules, stiffness, false)?;
        let mut merit_weight = 1.0;
        let mut last_kkt = f64::INFINITY;
        let mut last_violation = f64::INFINITY;
        let mut history = [f64::INFINITY; 5];
        for iteration in 0..settings.max_iterations {
            self.assemble(modules, tendons, b_ref, f_scale, settings.trust_radius);
            let status = self.solve_qp()?;
            let qp_ok = matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved);
            let violation = self.violation(modules, tendons, b_ref);
            if !qp_ok {
                return Err(OrigamiError::NotConverged {
                    iterations: iteration,
                    kkt_residual: last_kkt,
                    violation,
                    reason: format!(
                        "quadratic subproblem {status:?} (constraints cannot be met near this shape); {}",
                        self.describe_active(modules, tendons)
                    ),
                });
            }
            let kkt = self.kkt_residual(modules, b_ref, f_scale);
            last_kkt = kkt;
            last_violation = violation;
            if kkt < settings.kkt_tolerance && violation < settings.feasibility_tolerance {
                return Ok(self.solution(modules, stiffness, b_ref, f_scale, iteration + 1, kkt, violation));
            }
            history[iteration % 5] = kkt;
            if iteration >= 5
                && kkt < settings.acceptable_kkt_tolerance
                && violation < settings.feasibility_tolerance
                && kkt > 0.9 * history[(iteration + 1) % 5]
            {
                return Ok(self.solution(modules, stiffness, b_ref, f_scale, iteration + 1, kkt, violation));
            }
            // Merit function and line search.
            // Exact penalty for the max-norm violation needs a weight above the multipliers' sum.
            let z_sum: f64 = self.z.iter().take(self.n_rows - 2 * self.n_vars).map(|v| v.abs()).sum();
            merit_weight = f64::max(merit_weight, 1.5 * z_sum + 1e-3);
            let energy = self.blocks.iter().map(|b| b.energy).sum::<f64>() / f_scale;
            let phi0 = energy + merit_weight * violation;
            let slope: f64 =
                self.grad.iter().zip(&self.p).map(|(g, p)| g * p).sum::<f64>() / f_scale - merit_weight * violation;
            let mut alpha = 1.0;
            let mut accepted = false;
            for _ in 0..40 {
                for v in 0..self.n_vars {
                    self.x_trial[v] = (self.x[v] + alpha * self.p[v]).clamp(self.lower[v], 1.0);
                }
                if self.evaluate_trial(modules, stiffness).is_ok() {
                    let e_trial = self.trial.iter().map(|b| b.energy).sum::<f64>() / f_scale;
                    let v_trial = self.trial_violation(modules, tendons, b_ref);
                    let phi = e_trial + merit_weight * v_trial;
                    if phi <= phi0 + 1e-4 * alpha * slope.min(0.0) + 1e-14 * (1.0 + phi0.abs()) {
                        accepted = true;
                        break;
                    }
                }
                alpha *= 0.5;
            }
            if !accepted {
                return Err(OrigamiError::NotConverged {
                    iterations: iteration + 1,
                    kkt_residual: kkt,
                    violation,
                    reason: format!(
                        "line search found no decrease (no equilibrium on this branch?); {}",
                        self.describe_active(modules, tendons)
                    ),
                });
            }
            std::mem::swap(&mut self.x, &mut self.x_trial);
            if self.central {
                self.eq_multiplier = self.z[0];
            }
            if self.plates {
                let row0 = self.n_eq + self.n_tendon_rows;
                for m in 0..n_modules {
                    for c in 0..6 {
                        self.contact_multipliers[m][c] = self.z[row0 + 6 * m + c].max(0.0);
                    }
                }
            }
            // Full evaluation (derivatives) at the accepted point.
            for m in 0..n_modules {
                self.blocks[m].shape = self.trial[m].shape;
            }
            evaluate_all(self, modules, stiffness, self.central)?;
            // After a full step the last subproblem's multipliers usually satisfy the KKT
            // conditions at the new point already: check before paying for another QP.
            if alpha == 1.0 {
                self.assemble(modules, tendons, b_ref, f_scale, settings.trust_radius);
                let kkt = self.kkt_residual(modules, b_ref, f_scale);
                let violation = self.violation(modules, tendons, b_ref);
                if kkt < settings.kkt_tolerance && violation < settings.feasibility_tolerance {
                    return Ok(self.solution(modules, stiffness, b_ref, f_scale, iteration + 1, kkt, violation));
                }
            }
        }
        Err(OrigamiError::NotConverged {
            iterations: settings.max_iterations,
            kkt_residual: last_kkt,
            violation: last_violation,
            reason: format!("iteration limit; {}", self.describe_active(modules, tendons)),
        })
    }

    /// The constraints active at the current iterate, for a non-convergence report: which
    /// one is at fault is among them.
    fn describe_active(&self, modules: &[ModuleGeometry], tendons: TendonModel) -> String {
        let mut parts = Vec::new();
        for (m, blk) in self.blocks.iter().enumerate() {
            let c = blk.clearance.iter().fold(f64::INFINITY, |a, v| a.min(*v));
            if c < 1e-6 {
                parts.push(format!("plates of module {} in contact (clearance {:.2e} mm)", m + 1, c * 1e3));
            }
            for i in 0..3 {
                if let Some(v) = self.var_of[m][i]
                    && self.x[v] <= self.lower[v] * (1.0 + 1e-6)
                {
                    parts.push(format!("diagonal {} of module {} folded to its limit", i + 1, m + 1));
                }
            }
        }
        match tendons {
            TendonModel::Three { displacements } => {
                for (side, d) in displacements.iter().enumerate() {
                    let limit: f64 = modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum::<f64>() - d;
                    let used: f64 = (0..modules.len()).map(|m| self.diagonals_of(&self.x, modules, m)[side]).sum();
                    if *d > 0.0 && (limit - used).abs() < 1e-9 {
                        parts.push(format!("tendon {} taut", side + 1));
                    }
                }
            }
            TendonModel::Central { displacement } => {
                parts.push(format!("central tendon at {:.4} mm", displacement * 1e3));
            }
        }
        if parts.is_empty() {
            "no constraint active at the last iterate".into()
        } else {
            format!("active at the last iterate: {}", parts.join(", "))
        }
    }

    fn diagonals_of(&self, x: &[f64], modules: &[ModuleGeometry], m: usize) -> [f64; 3] {
        let rest = modules[m].diagonal_rest_lengths();
        [0, 1, 2].map(|i| match self.var_of[m][i] {
            Some(v) => x[v] * rest[i],
            None => rest[i],
        })
    }

    fn evaluate_trial(&mut self, modules: &[ModuleGeometry], stiffness: &[[f64; 3]]) -> Result<()> {
        for m in 0..modules.len() {
            let b = self.diagonals_of(&self.x_trial, modules, m);
            let shape = modules[m].try_shape(&b, &self.blocks[m].shape)?;
            let e = crate::energy::module_energy(&modules[m], &stiffness[m], &shape);
            self.trial[m].shape = shape;
            self.trial[m].energy = e;
            self.trial[m].delta = modules[m].central_tendon_displacement(&shape);
            self.trial[m].clearance = modules[m].plate_clearances(&shape);
        }
        Ok(())
    }

    fn violation_of(
        &self,
        x: &[f64],
        blocks: &[BlockEval],
        modules: &[ModuleGeometry],
        tendons: TendonModel,
        b_ref: f64,
    ) -> f64 {
        let mut v: f64 = 0.0;
        match tendons {
            TendonModel::Central { displacement } => {
                let total: f64 = blocks.iter().map(|b| b.delta).sum();
                v = v.max((total - displacement).abs() / b_ref);
            }
            TendonModel::Three { displacements } => {
                for (side, d) in displacements.iter().enumerate() {
                    let limit: f64 = modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum::<f64>() - d;
                    let used: f64 = (0..modules.len()).map(|m| self.diagonals_of(x, modules, m)[side]).sum();
                    v = v.max((used - limit).max(0.0) / b_ref);
                }
            }
        }
        if self.plates {
            for b in blocks {
                for c in b.clearance {
                    v = v.max((-c).max(0.0) / b_ref);
                }
            }
        }
        v
    }

    fn violation(&self, modules: &[ModuleGeometry], tendons: TendonModel, b_ref: f64) -> f64 {
        self.violation_of(&self.x, &self.blocks, modules, tendons, b_ref)
    }

    fn trial_violation(&self, modules: &[ModuleGeometry], tendons: TendonModel, b_ref: f64) -> f64 {
        self.violation_of(&self.x_trial, &self.trial, modules, tendons, b_ref)
    }

    fn assemble(&mut self, modules: &[ModuleGeometry], tendons: TendonModel, b_ref: f64, f_scale: f64, radius: f64) {
        let n_plate_rows = if self.plates { 6 * modules.len() } else { 0 };
        let bound0 = self.n_eq + self.n_tendon_rows + n_plate_rows;
        let mut p_k = 0;
        let mut a_k = 0;
        for m in 0..modules.len() {
            let blk = &self.blocks[m];
            let rest = modules[m].diagonal_rest_lengths();
            let mut h = blk.hess / f_scale;
            if self.central {
                h += blk.delta_hess * (self.eq_multiplier / b_ref);
            }
            if self.plates {
                // The plate rows read `-clearance / b_ref <= 0`.
                h -= blk.contact_hess / b_ref;
            }
            let h = project_psd(&h, 1e-9);
            for i in 0..3 {
                let Some(v) = self.var_of[m][i] else { continue };
                for k in 0..=i {
                    if self.var_of[m][k].is_some() {
                        self.p_mat.nzval[p_k] = h[(k, i)] + if k == i { 1e-12 } else { 0.0 };
                        p_k += 1;
                    }
                }
                self.q_vec[v] = blk.grad[i] / f_scale;
                if self.central {
                    self.a_mat.nzval[a_k] = blk.delta_grad[i] / b_ref;
                } else {
                    self.a_mat.nzval[a_k] = rest[i] / b_ref;
                }
                a_k += 1;
                if self.plates {
                    for c in 0..6 {
                        self.a_mat.nzval[a_k] = -blk.clearance_jac[c][i] / b_ref;
                        a_k += 1;
                    }
                }
                self.a_mat.nzval[a_k] = 1.0;
                self.a_mat.nzval[a_k + 1] = -1.0;
                a_k += 2;
                self.b_vec[bound0 + 2 * v] = (1.0 - self.x[v]).min(radius);
                self.b_vec[bound0 + 2 * v + 1] = (self.x[v] - self.lower[v]).min(radius);
            }
        }
        match tendons {
            TendonModel::Central { displacement } => {
                let total: f64 = self.blocks.iter().map(|b| b.delta).sum();
                self.b_vec[0] = (displacement - total) / b_ref;
            }
            TendonModel::Three { displacements } => {
                for (side, d) in displacements.iter().enumerate() {
                    let limit: f64 = modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum::<f64>() - d;
                    let used: f64 = (0..modules.len()).map(|m| self.diagonals_of(&self.x, modules, m)[side]).sum();
                    self.b_vec[self.n_eq + side] = (limit - used) / b_ref;
                }
            }
        }
        if self.plates {
            for m in 0..modules.len() {
                for c in 0..6 {
                    self.b_vec[self.n_eq + self.n_tendon_rows + 6 * m + c] = self.blocks[m].clearance[c] / b_ref;
                }
            }
        }
    }

    fn solve_qp(&mut self) -> Result<SolverStatus> {
        let mut reuse = false;
        if let Some(solver) = self.solver.as_mut() {
            reuse = solver.update_P(&self.p_mat.nzval).is_ok()
                && solver.update_q(&self.q_vec).is_ok()
                && solver.update_A(&self.a_mat.nzval).is_ok()
                && solver.update_b(&self.b_vec).is_ok();
        }
        let mut status = if reuse { self.run_qp() } else { SolverStatus::Unsolved };
        // A solver updated in place keeps the scaling of the problem it was built for; when
        // that fails on a very different subproblem (near a contact), a fresh one usually
        // does not.
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            let solver =
                DefaultSolver::new(&self.p_mat, &self.q_vec, &self.a_mat, &self.b_vec, &self.cones, qp_settings())
                    .map_err(|e| OrigamiError::NotConverged {
                        iterations: 0,
                        kkt_residual: f64::NAN,
                        violation: f64::NAN,
                        reason: format!("clarabel setup failed: {e}"),
                    })?;
            self.solver = Some(solver);
            status = self.run_qp();
        }
        Ok(status)
    }

    /// Solves the subproblem with the current solver and copies its primal and dual.
    fn run_qp(&mut self) -> SolverStatus {
        let Some(solver) = self.solver.as_mut() else {
            return SolverStatus::NumericalError;
        };
        solver.solve();
        self.p.copy_from_slice(&solver.solution.x);
        self.z.copy_from_slice(&solver.solution.z);
        solver.solution.status
    }

    /// `|| g + A' z ||_inf` relative to the gradient scale, plus complementarity
    /// `max |z_i s_i|` over the inequality rows at the current point (trust region excluded).
    fn kkt_residual(&self, modules: &[ModuleGeometry], _b_ref: f64, f_scale: f64) -> f64 {
        let mut stationarity = self.q_vec.clone();
        let a = &self.a_mat;
        for col in 0..self.n_vars {
            for k in a.colptr[col]..a.colptr[col + 1] {
                stationarity[col] += a.nzval[k] * self.z[a.rowval[k]];
            }
        }
        let g_scale = self.q_vec.iter().fold(1.0_f64, |acc, g| acc.max(g.abs()));
        let stat = stationarity.iter().fold(0.0_f64, |acc, s| acc.max(s.abs())) / g_scale;
        // Complementarity against the true (not trust-region) slacks.
        let n_plate_rows = if self.plates { 6 * modules.len() } else { 0 };
        let bound0 = self.n_eq + self.n_tendon_rows + n_plate_rows;
        let mut comp = 0.0_f64;
        for r in self.n_eq..bound0 {
            comp = comp.max((self.z[r] * self.b_vec[r]).abs());
        }
        for v in 0..self.n_vars {
            comp = comp.max((self.z[bound0 + 2 * v] * (1.0 - self.x[v])).abs());
            comp = comp.max((self.z[bound0 + 2 * v + 1] * (self.x[v] - self.lower[v])).abs());
        }
        let _ = f_scale;
        stat + comp / g_scale
    }

    #[allow(clippy::too_many_arguments)]
    fn solution(
        &self,
        modules: &[ModuleGeometry],
        stiffness: &[[f64; 3]],
        b_ref: f64,
        f_scale: f64,
        iterations: usize,
        kkt_residual: f64,
        violation: f64,
    ) -> ChainSolution {
        let shapes: Vec<ModuleShape> = self.blocks.iter().map(|b| b.shape).collect();
        let energy =
            shapes.iter().enumerate().map(|(m, s)| crate::energy::module_energy(&modules[m], &stiffness[m], s)).sum();
        // Multipliers are in units of scaled energy per scaled length: z * f_scale / b_ref
        // is a force (N).
        // A tendon whose diagonals all sit at their rest length carries no tension: the upper
        // bounds hold them (the interior-point split between a bound and the tendon row is
        // arbitrary there).
        let tensions = if self.central {
            // The row reads `delta(x) = D`; a pull (positive tension) lowers the energy's
            // share `-T dDelta`, so the tension is minus the row's multiplier.
            vec![-self.z[0] * f_scale / b_ref]
        } else {
            (0..3)
                .map(|side| {
                    let all_rest = (0..modules.len()).all(|m| match self.var_of[m][side] {
                        Some(v) => self.x[v] >= 1.0 - 1e-9,
                        None => true,
                    });
                    let slack_row = self.b_vec[self.n_eq + side] > 1e-9;
                    if all_rest || slack_row { 0.0 } else { (self.z[self.n_eq + side] * f_scale / b_ref).max(0.0) }
                })
                .collect()
        };
        ChainSolution {
            shapes,
            energy,
            convergence: Convergence { iterations, kkt_residual, violation, path: SolvePath::Sqp },
            tensions,
        }
    }
}

fn fd_failure(diagonals: &[f64; 3]) -> OrigamiError {
    OrigamiError::NoPose { diagonals_mm: diagonals.map(|b| b * 1e3), residual: f64::NAN, iterations: 0 }
}

fn project_psd(h: &Matrix3<f64>, floor: f64) -> Matrix3<f64> {
    let sym = (h + h.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let vals = eig.eigenvalues.map(|l| l.max(floor));
    eig.eigenvectors * Matrix3::from_diagonal(&vals) * eig.eigenvectors.transpose()
}

/// Evaluates every module at `sqp.x` with derivatives; `blocks[m].shape` is the branch guess.
fn evaluate_all(
    sqp: &mut ChainSqp,
    modules: &[ModuleGeometry],
    stiffness: &[[f64; 3]],
    delta_hessian: bool,
) -> Result<()> {
    for m in 0..modules.len() {
        let b = sqp.diagonals_of(&sqp.x, modules, m);
        let guess = sqp.blocks[m].shape;
        let free = sqp.free[m];
        let tubes = &sqp.tubes[m];
        let weights = &sqp.contact_multipliers[m];
        let out = &mut sqp.blocks[m];
        let gn = sqp.central;
        // The kinematics' finite differences feed only the central tendon's row and the plate
        // rows: the three-tendon SQP without plate rows skips them.
        let fd = sqp.central || sqp.plates;
        evaluate_block(&modules[m], tubes, &stiffness[m], &free, &b, &guess, delta_hessian, gn, fd, weights, out)?;
    }
    let mut grad = std::mem::take(&mut sqp.grad);
    for m in 0..modules.len() {
        for i in 0..3 {
            if let Some(v) = sqp.var_of[m][i] {
                grad[v] = sqp.blocks[m].grad[i];
            }
        }
    }
    sqp.grad = grad;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn evaluate_block(
    geometry: &ModuleGeometry,
    tubes: &TubeRest,
    stiffness: &[f64; 3],
    free: &[bool; 3],
    diagonals: &[f64; 3],
    guess: &ModuleShape,
    delta_hessian: bool,
    gauss_newton: bool,
    finite_differences: bool,
    contact_weights: &[f64; 6],
    out: &mut BlockEval,
) -> Result<()> {
    let rest = geometry.diagonal_rest_lengths();
    let shape = geometry.try_shape(diagonals, guess)?;
    let k_t = geometry.tube_stiffness();
    let rot = geometry.tube_rotations(&shape);
    let mut energy = 0.5 * k_t * rot.iter().map(|r| r.norm_squared()).sum::<f64>();
    // Central tendon: the tube term by finite differences of the 12 rotations and a
    // Gauss-Newton Hessian (kept: its sweep ends where this SQP stops converging, which
    // matches where the symmetric collapse stops being a minimum, section 2.3's table).
    // Three tendons: exact gradient and Hessian (below).
    let mut jr = [[Vector3::zeros(); 12]; 3];
    let mut grad = [0.0; 3];
    let mut hess = Matrix3::zeros();
    for i in 0..3 {
        let (v, d1, d2) = acos_squared(diagonals[i] / rest[i]);
        energy += 2.0 * stiffness[i] * v;
        if free[i] {
            grad[i] = 2.0 * stiffness[i] * d1;
            hess[(i, i)] = 2.0 * stiffness[i] * d2;
        }
    }
    let delta = geometry.central_tendon_displacement(&shape);
    let clearance = geometry.plate_clearances(&shape);
    let mut delta_grad = [0.0; 3];
    let mut clearance_jac = [[0.0; 3]; 6];
    let mut delta_plus = [0.0; 3];
    let mut delta_minus = [0.0; 3];
    for i in 0..3 {
        if !free[i] || !finite_differences {
            continue;
        }
        let mut bp = *diagonals;
        let mut bm = *diagonals;
        bp[i] += FD_STEP * rest[i];
        bm[i] -= FD_STEP * rest[i];
        let sp = geometry.try_shape(&bp, &shape)?;
        let sm = geometry.try_shape(&bm, &shape)?;
        if gauss_newton && k_t > 0.0 {
            let (rp, rm) = (geometry.tube_rotations(&sp), geometry.tube_rotations(&sm));
            for t in 0..12 {
                jr[i][t] = (rp[t] - rm[t]) / (2.0 * FD_STEP);
            }
        }
        let (dp, dm) = (geometry.central_tendon_displacement(&sp), geometry.central_tendon_displacement(&sm));
        delta_grad[i] = (dp - dm) / (2.0 * FD_STEP);
        let (cp, cm) = (geometry.plate_clearances(&sp), geometry.plate_clearances(&sm));
        for c in 0..6 {
            clearance_jac[c][i] = (cp[c] - cm[c]) / (2.0 * FD_STEP);
        }
        if delta_hessian {
            let mut bp = *diagonals;
            let mut bm = *diagonals;
            bp[i] += FD_STEP_HESSIAN * rest[i];
            bm[i] -= FD_STEP_HESSIAN * rest[i];
            delta_plus[i] = geometry.central_tendon_displacement(&geometry.try_shape(&bp, &shape)?);
            delta_minus[i] = geometry.central_tendon_displacement(&geometry.try_shape(&bm, &shape)?);
        }
    }
    if gauss_newton && k_t > 0.0 {
        for i in 0..3 {
            for k in 0..3 {
                if free[i] && free[k] {
                    let jj: f64 = (0..12).map(|t| jr[i][t].dot(&jr[k][t])).sum();
                    hess[(i, k)] += k_t * jj;
                }
            }
            if free[i] {
                grad[i] += k_t * (0..12).map(|t| jr[i][t].dot(&rot[t])).sum::<f64>();
            }
        }
    } else if k_t > 0.0 {
        // The tube term's exact gradient (implicit function theorem through the kinematics)
        // and its Hessian by central differences of that gradient: a Gauss-Newton model
        // misses the curvature of the rotations and converges only linearly with stiff tubes.
        let x = [0, 1, 2].map(|i| diagonals[i] / rest[i]);
        let no_svj = [0.0; 3];
        let centre = evaluate_exact(geometry, tubes, &no_svj, &x, &shape).ok_or_else(|| fd_failure(diagonals))?;
        let mut tube_hess = Matrix3::zeros();
        for i in 0..3 {
            if !free[i] {
                continue;
            }
            grad[i] += centre.grad[i];
            let h = FD_STEP_TUBE_HESSIAN;
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let ep = evaluate_exact(geometry, tubes, &no_svj, &xp, &shape).ok_or_else(|| fd_failure(diagonals))?;
            let em = evaluate_exact(geometry, tubes, &no_svj, &xm, &shape).ok_or_else(|| fd_failure(diagonals))?;
            for r in 0..3 {
                tube_hess[(r, i)] = (ep.grad[r] - em.grad[r]) / (2.0 * h);
            }
        }
        for i in 0..3 {
            for k in 0..3 {
                if free[i] && free[k] {
                    hess[(i, k)] += 0.5 * (tube_hess[(i, k)] + tube_hess[(k, i)]);
                }
            }
        }
    }
    let mut delta_hess = Matrix3::zeros();
    if delta_hessian {
        let h2 = FD_STEP_HESSIAN;
        for i in 0..3 {
            if !free[i] {
                continue;
            }
            delta_hess[(i, i)] = (delta_plus[i] - 2.0 * delta + delta_minus[i]) / (h2 * h2);
            for k in (i + 1)..3 {
                if !free[k] {
                    continue;
                }
                let eval = |si: f64, sk: f64| -> Result<f64> {
                    let mut b = *diagonals;
                    b[i] += si * h2 * rest[i];
                    b[k] += sk * h2 * rest[k];
                    Ok(geometry.central_tendon_displacement(&geometry.try_shape(&b, &shape)?))
                };
                let v = (eval(1.0, 1.0)? - eval(1.0, -1.0)? - eval(-1.0, 1.0)? + eval(-1.0, -1.0)?) / (4.0 * h2 * h2);
                delta_hess[(i, k)] = v;
                delta_hess[(k, i)] = v;
            }
        }
    }
    // At a contact the clearances' curvature enters the Lagrangian's Hessian; without it the
    // SQP slides along a curved contact only linearly.
    let mut contact_hess = Matrix3::zeros();
    if contact_weights.iter().any(|w| *w > 0.0) {
        let h2 = FD_STEP_HESSIAN;
        let phi = |di: Option<(usize, f64)>, dk: Option<(usize, f64)>| -> Result<f64> {
            let mut b = *diagonals;
            for (i, sgn) in [di, dk].into_iter().flatten() {
                b[i] += sgn * h2 * rest[i];
            }
            let c = geometry.plate_clearances(&geometry.try_shape(&b, &shape)?);
            Ok((0..6).map(|r| contact_weights[r] * c[r]).sum())
        };
        let centre: f64 = (0..6).map(|r| contact_weights[r] * clearance[r]).sum();
        for i in 0..3 {
            if !free[i] {
                continue;
            }
            let v = (phi(Some((i, 1.0)), None)? - 2.0 * centre + phi(Some((i, -1.0)), None)?) / (h2 * h2);
            contact_hess[(i, i)] = v;
            for k in (i + 1)..3 {
                if !free[k] {
                    continue;
                }
                let v = (phi(Some((i, 1.0)), Some((k, 1.0)))?
                    - phi(Some((i, 1.0)), Some((k, -1.0)))?
                    - phi(Some((i, -1.0)), Some((k, 1.0)))?
                    + phi(Some((i, -1.0)), Some((k, -1.0)))?)
                    / (4.0 * h2 * h2);
                contact_hess[(i, k)] = v;
                contact_hess[(k, i)] = v;
            }
        }
    }
    *out =
        BlockEval { shape, energy, grad, hess, delta, delta_grad, delta_hess, contact_hess, clearance, clearance_jac };
    Ok(())
}
