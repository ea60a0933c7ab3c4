//! Three tension-only tendons along the diagonals (section 4.2.1).
//!
//! Shape `B` (Eq. 4.8): the 3N diagonal lengths, module by module. Stiffness `S` (Eq. 4.9):
//! one continuous SVJ stiffness per diagonal. Tendon `i` runs in a zigzag along diagonal `i`
//! of every module, so pulling it by `Delta_i` bounds the sum of those diagonals (Eq. 4.11):
//! `sum_j b_i^j <= N b_ini - Delta_i`. The shape minimises the total energy (Eq. 4.12).

use serde::Serialize;

use crate::chain::{ModuleResult, compose_chain, compose_chain_into, end_effector};
use crate::energy::acos_squared;
use crate::error::{OrigamiError, Result, finite, positive};
use crate::geometry::{MM, ModuleGeometry};
use crate::kinematics::ModuleShape;
use crate::newton::{NewtonWork, Problem, TubeRest};
use crate::sqp::{ChainSqp, Convergence, SolvePath, SolverSettings, TendonModel};

/// A solved three-tendon configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThreeTendonSolution {
    /// `B`: 3N diagonal lengths, module by module, m.
    pub diagonals: Vec<f64>,
    /// Per-module results, bottom to top.
    pub modules: Vec<ModuleResult>,
    /// Centre of the top surface of the top plate in the base frame, m.
    pub end_effector: [f64; 3],
    /// Total energy, J.
    pub energy: f64,
    /// Tendon tensions (multipliers of Eq. 4.11), N.
    pub tensions: [f64; 3],
    /// Which tendons carry no tension.
    pub slack: [bool; 3],
    /// Solver report.
    pub convergence: Convergence,
    /// Which method produced it.
    pub method: Method,
    #[serde(skip)]
    pub(crate) shapes: Vec<ModuleShape>,
}

impl ThreeTendonSolution {
    /// An empty solution to pass to [`ThreeTendonSolver::solve_into`].
    pub fn empty() -> Self {
        ThreeTendonSolution {
            diagonals: Vec::new(),
            modules: Vec::new(),
            end_effector: [0.0; 3],
            energy: 0.0,
            tensions: [0.0; 3],
            slack: [true; 3],
            convergence: Convergence::default(),
            method: Method::Auto,
            shapes: Vec::new(),
        }
    }

    /// The module shapes (warm start for the next solve).
    pub fn shapes(&self) -> &[ModuleShape] {
        &self.shapes
    }
}

/// Solution method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum Method {
    /// Pick [`Method::Separable`] when every tube stiffness is zero and the plates stay
    /// clear, else [`Method::Newton`] (which falls back to the SQP).
    #[default]
    Auto,
    /// Clarabel-based SQP (any tube stiffness, plate clearances as constraints).
    Sqp,
    /// The exact separable solution for zero tube stiffness: one convex one-dimensional
    /// problem per tendon, equal marginal energy along each tendon.
    Separable,
    /// Fast path for any tube stiffness: an active-set Newton method on the reduced KKT
    /// system (analytic gradients, block-diagonal Hessian, Schur complement on the tendon
    /// rows) started at the separable solution. A solution is returned only when it passes
    /// the SQP's KKT test; otherwise the clarabel SQP solves the problem
    /// ([`SolvePath::SqpAfterNewton`], and the solution's method is [`Method::Sqp`]).
    Newton,
}

/// Reusable solver for one chain (allocation-free per solve in the separable path).
#[derive(Debug)]
pub struct ThreeTendonSolver {
    modules: Vec<ModuleGeometry>,
    /// SQP without the plate rows (used first: the plates are rarely near contact).
    sqp_free: ChainSqp,
    /// SQP with the plate-clearance rows.
    sqp: ChainSqp,
    settings: SolverSettings,
    lower: Vec<[f64; 3]>,
    /// `-g'(x)` at each lower bound (with `g = acos^2`): the tension scale at which a
    /// diagonal folds shut in the separable problem.
    lower_slope: Vec<[f64; 3]>,
    scratch: Vec<f64>,
    stiff: Vec<[f64; 3]>,
    diag: Vec<[f64; 3]>,
    tubes: Vec<TubeRest>,
    rest_shapes: Vec<ModuleShape>,
    guesses: Vec<ModuleShape>,
    newton: NewtonWork,
}

/// Tension below which a tendon counts as slack (N).
pub const SLACK_TENSION: f64 = 1e-9;

impl ThreeTendonSolver {
    /// A solver for the chain `modules` (bottom to top, at least one).
    pub fn try_new(modules: Vec<ModuleGeometry>) -> Result<Self> {
        if modules.is_empty() {
            return Err(OrigamiError::WrongLength { name: "modules", got: 0, expected: 1 });
        }
        let free = vec![[true; 3]; modules.len()];
        let sqp = ChainSqp::new(&modules, &free, false, true);
        let sqp_free = ChainSqp::new(&modules, &free, false, false);
        let lower: Vec<[f64; 3]> =
            (0..modules.len()).map(|m| [0, 1, 2].map(|i| sqp.lower_bound(m, i).unwrap_or(0.0))).collect();
        let lower_slope = lower.iter().map(|l| l.map(|x| -acos_squared(x).1)).collect();
        let n = modules.len();
        // The tendon rows are linear and the bounds keep the kinematics closed, so no trust
        // region beyond the bounds is needed (a large cold-start pull stays feasible).
        let settings = SolverSettings { trust_radius: 1.0, ..SolverSettings::default() };
        let rest_shapes: Vec<ModuleShape> = modules.iter().map(|g| g.rest_shape()).collect();
        Ok(Self {
            tubes: modules.iter().map(TubeRest::new).collect(),
            guesses: rest_shapes.clone(),
            newton: NewtonWork::new(n, &rest_shapes),
            rest_shapes,
            modules,
            sqp_free,
            sqp,
            settings,
            lower,
            lower_slope,
            scratch: vec![0.0; n],
            stiff: vec![[0.0; 3]; n],
            diag: vec![[0.0; 3]; n],
        })
    }

    /// Replaces the SQP settings.
    pub fn with_settings(mut self, settings: SolverSettings) -> Self {
        self.settings = settings;
        self
    }

    /// The modules.
    pub fn modules(&self) -> &[ModuleGeometry] {
        &self.modules
    }

    /// Number of modules.
    pub fn n_modules(&self) -> usize {
        self.modules.len()
    }

    /// The rest shapes.
    pub fn rest_shapes(&self) -> Vec<ModuleShape> {
        self.modules.iter().map(|g| g.rest_shape()).collect()
    }

    /// Largest displacement of each tendon the link bounds allow, m.
    pub fn reach(&self) -> [f64; 3] {
        [0, 1, 2].map(|side| {
            self.modules
                .iter()
                .enumerate()
                .map(|(m, g)| g.diagonal_rest_lengths()[side] * (1.0 - self.lower[m][side]))
                .sum()
        })
    }

    fn check(&mut self, stiffness: &[f64], displacements: &[f64; 3]) -> Result<()> {
        let n = self.modules.len();
        if stiffness.len() != 3 * n {
            return Err(OrigamiError::WrongLength { name: "stiffness", got: stiffness.len(), expected: 3 * n });
        }
        for s in stiffness {
            positive("stiffness", *s)?;
        }
        let reach = self.reach();
        for (i, d) in displacements.iter().enumerate() {
            finite("tendon displacement", *d)?;
            if *d > reach[i] {
                return Err(OrigamiError::BeyondReach { tendon: i, requested_mm: d / MM, max_mm: reach[i] / MM });
            }
        }
        for (m, c) in stiffness.chunks(3).enumerate() {
            self.stiff[m] = [c[0], c[1], c[2]];
        }
        Ok(())
    }

    /// Like [`Self::solve`] but writes into `out`, warm-starting from `out`'s shapes when
    /// `warm` is set and they fit. The separable path ([`Method::Separable`], or
    /// [`Method::Auto`] without tube stiffness) allocates nothing once `out` has been filled
    /// for this chain: the RL environment's step.
    pub fn solve_into(
        &mut self,
        stiffness: &[f64],
        displacements: [f64; 3],
        warm: bool,
        method: Method,
        out: &mut ThreeTendonSolution,
    ) -> Result<()> {
        self.check(stiffness, &displacements)?;
        let n = self.modules.len();
        let no_tubes = self.modules.iter().all(|g| g.tube_stiffness() == 0.0);
        let separable = match method {
            Method::Separable => true,
            Method::Sqp | Method::Newton => false,
            Method::Auto => no_tubes,
        };
        if separable && !no_tubes && method == Method::Separable {
            return Err(OrigamiError::InvalidInput {
                name: "method",
                value: 0.0,
                reason: "the separable solution needs zero tube stiffness",
            });
        }
        if separable {
            let warm_ok = warm && out.shapes.len() == n;
            let (tensions, conv) = self.separable_lengths(&displacements);
            if !warm_ok {
                out.shapes.clear();
                out.shapes.extend(self.modules.iter().map(|g| g.rest_shape()));
            }
            let mut energy = 0.0;
            let mut clear = true;
            for m in 0..n {
                let shape = self.modules[m].try_shape(&self.diag[m], &out.shapes[m])?;
                energy += crate::energy::module_energy(&self.modules[m], &self.stiff[m], &shape);
                clear &= self.modules[m].plate_clearances(&shape).iter().all(|c| *c >= -1e-12);
                out.shapes[m] = shape;
            }
            if clear || method == Method::Separable {
                out.diagonals.clear();
                out.diagonals.extend(out.shapes.iter().flat_map(|s| s.diagonals));
                compose_chain_into(&self.modules, &out.shapes, &mut out.modules);
                let ee = end_effector(&out.modules);
                out.end_effector = [ee.x, ee.y, ee.z];
                out.energy = energy;
                out.tensions = tensions;
                out.slack = tensions.map(|t| t <= SLACK_TENSION);
                out.convergence = Convergence { path: SolvePath::Separable, ..conv };
                out.method = Method::Separable;
                return Ok(());
            }
        }
        let fast = matches!(method, Method::Newton) || (method == Method::Auto && !separable);
        if fast && self.solve_newton(&displacements, warm, out) {
            return Ok(());
        }
        let warm_shapes = if warm && out.shapes.len() == n { Some(out.shapes.clone()) } else { None };
        *out = self.solve_sqp(&displacements, warm_shapes.as_deref())?;
        if fast {
            out.convergence.path = SolvePath::SqpAfterNewton;
        }
        Ok(())
    }

    /// The fast path ([`Method::Newton`]): writes a certified solution into `out` and returns
    /// `true`, or leaves `out` alone and returns `false`. Allocation-free once `out` has been
    /// filled for this chain.
    fn solve_newton(&mut self, displacements: &[f64; 3], warm: bool, out: &mut ThreeTendonSolution) -> bool {
        let n = self.modules.len();
        self.separable_lengths(displacements);
        let warm_ok = warm && out.shapes.len() == n;
        for m in 0..n {
            let b_ini = self.modules[m].diagonal_rest_lengths();
            self.newton.x[m] = [0, 1, 2].map(|i| self.diag[m][i] / b_ini[i]);
            self.guesses[m] = if warm_ok { out.shapes[m] } else { self.rest_shapes[m] };
        }
        let problem = Problem {
            modules: &self.modules,
            tubes: &self.tubes,
            stiff: &self.stiff,
            lower: &self.lower,
            rest_shapes: &self.rest_shapes,
            guesses: &self.guesses,
            warm: warm_ok,
            displacements: *displacements,
            kkt_tolerance: self.settings.kkt_tolerance,
        };
        if self.newton.solve(&problem).is_err() {
            return false;
        }
        let work = &self.newton;
        // Plates not passing through each other (the SQP handles contact).
        for m in 0..n {
            if work.x[m].iter().any(|x| *x < 1.0)
                && self.modules[m].plate_clearances(&work.evals[m].shape).iter().any(|c| *c < 0.0)
            {
                return false;
            }
        }
        let b_ref =
            self.modules.iter().map(|g| g.diagonal_rest_lengths().iter().sum::<f64>()).sum::<f64>() / (3.0 * n as f64);
        let mut violation: f64 = 0.0;
        for side in 0..3 {
            let limit: f64 =
                self.modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum::<f64>() - displacements[side];
            let used: f64 = work.evals.iter().map(|e| e.shape.diagonals[side]).sum();
            // A taut tendon meets its row with equality.
            let gap = if displacements[side] > 0.0 { (used - limit).abs() } else { (used - limit).max(0.0) };
            violation = violation.max(gap / b_ref);
        }
        if violation >= self.settings.feasibility_tolerance {
            return false;
        }
        out.shapes.clear();
        out.shapes.extend(work.evals.iter().map(|e| e.shape));
        out.diagonals.clear();
        out.diagonals.extend(out.shapes.iter().flat_map(|s| s.diagonals));
        compose_chain_into(&self.modules, &out.shapes, &mut out.modules);
        let ee = end_effector(&out.modules);
        out.end_effector = [ee.x, ee.y, ee.z];
        out.energy = work.evals.iter().map(|e| e.energy).sum();
        out.tensions = [0, 1, 2].map(|i| if displacements[i] <= 0.0 { 0.0 } else { work.tensions[i] });
        out.slack = out.tensions.map(|t| t <= SLACK_TENSION);
        out.convergence =
            Convergence { iterations: work.iterations, kkt_residual: work.kkt, violation, path: SolvePath::Newton };
        out.method = Method::Newton;
        true
    }

    /// Minimum-energy shape for stiffness `S` (3N entries, N·m/rad) and tendon displacements
    /// `D` (m), warm-started from `warm` (a previous solution's shapes) when given.
    pub fn solve(
        &mut self,
        stiffness: &[f64],
        displacements: [f64; 3],
        warm: Option<&[ModuleShape]>,
        method: Method,
    ) -> Result<ThreeTendonSolution> {
        let mut out = ThreeTendonSolution::empty();
        if let Some(w) = warm {
            out.shapes = w.to_vec();
        }
        self.solve_into(stiffness, displacements, warm.is_some(), method, &mut out)?;
        Ok(out)
    }

    fn solve_sqp(&mut self, displacements: &[f64; 3], warm: Option<&[ModuleShape]>) -> Result<ThreeTendonSolution> {
        let displacements = *displacements;
        let stiff = self.stiff.clone();
        // Start at the exact tube-free solution (cheap, and close when the tubes are soft
        // compared with the SVJs); a warm start supplies the kinematic branch, and is the start
        // itself if the tube-free shape cannot be reached from it.
        self.separable_lengths(&displacements);
        let n = self.modules.len();
        let warm = warm.filter(|w| w.len() == n);
        let mut start: Vec<ModuleShape> = Vec::with_capacity(n);
        for m in 0..n {
            let guess = warm.map_or_else(|| self.modules[m].rest_shape(), |w| w[m]);
            match self.modules[m].try_shape(&self.diag[m], &guess) {
                Ok(shape) => start.push(shape),
                Err(_) => start.push(guess),
            }
        }
        let start = &start;
        // Without the plate rows first (a smaller subproblem); if the result has a plate
        // passing the other, solve again with the clearances as constraints.
        let tendons = TendonModel::Three { displacements };
        let mut sol = self.sqp_free.solve(&self.modules, &stiff, tendons, start, &self.settings);
        let clear = |shapes: &[ModuleShape], modules: &[ModuleGeometry]| {
            modules.iter().zip(shapes).all(|(g, s)| g.plate_clearances(s).iter().all(|c| *c >= 0.0))
        };
        if !matches!(&sol, Ok(s) if clear(&s.shapes, &self.modules)) {
            sol = self.sqp.solve(&self.modules, &stiff, tendons, start, &self.settings);
        }
        let sol = sol?;
        // A tendon with `D_i <= 0` cannot pull: its row is implied by the bounds `b <= b_ini`,
        // and the interior-point split of the multiplier between the two is arbitrary.
        let tensions = [0, 1, 2].map(|i| if displacements[i] <= 0.0 { 0.0 } else { sol.tensions[i] });
        Ok(self.package(sol.shapes, sol.energy, tensions, sol.convergence, Method::Sqp))
    }

    fn package(
        &self,
        shapes: Vec<ModuleShape>,
        energy: f64,
        tensions: [f64; 3],
        convergence: Convergence,
        method: Method,
    ) -> ThreeTendonSolution {
        let modules = compose_chain(&self.modules, &shapes);
        let ee = end_effector(&modules);
        ThreeTendonSolution {
            diagonals: shapes.iter().flat_map(|s| s.diagonals).collect(),
            end_effector: [ee.x, ee.y, ee.z],
            energy,
            tensions,
            slack: tensions.map(|t| t <= SLACK_TENSION),
            convergence,
            method,
            modules,
            shapes,
        }
    }

    /// The separable solution's diagonals (into `self.diag`), tensions and report.
    fn separable_lengths(&mut self, displacements: &[f64; 3]) -> ([f64; 3], Convergence) {
        let n = self.modules.len();
        let mut tensions = [0.0; 3];
        let mut iterations = 0;
        let mut kkt: f64 = 0.0;
        for side in 0..3 {
            let (t, it, res) = self.separable_side(side, displacements[side]);
            tensions[side] = t;
            iterations = iterations.max(it);
            kkt = kkt.max(res);
            for m in 0..n {
                self.diag[m][side] = self.scratch[m];
            }
        }
        (tensions, Convergence { iterations, kkt_residual: kkt, violation: 0.0, path: SolvePath::Separable })
    }

    /// One tendon of the separable problem: minimise `sum_j 2 s_j acos(b_j / b_ini_j)^2`
    /// subject to `sum_j b_j <= L`. Writes the lengths to `scratch`; returns the tension
    /// `lambda` (N), the Newton iterations and the relative KKT residual.
    fn separable_side(&mut self, side: usize, displacement: f64) -> (f64, usize, f64) {
        let stiff = &self.stiff;
        let n = self.modules.len();
        let rest: f64 = self.modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum();
        let limit = rest - displacement;
        if displacement <= 0.0 {
            for m in 0..n {
                self.scratch[m] = self.modules[m].diagonal_rest_lengths()[side];
            }
            return (0.0, 0, 0.0);
        }
        // b_j(lambda): 2 s_j g'(x_j) / b_ini_j = -lambda, with x_j = 1 while
        // lambda <= 4 s_j / b_ini_j (a diagonal stays straight until the tension beats its
        // marginal energy at rest). `scratch` holds each x_j between evaluations, so the
        // inner Newton iterations start from the previous outer iterate.
        let modules = &self.modules;
        let lower = &self.lower;
        let lower_slope = &self.lower_slope;
        let scratch = &mut self.scratch;
        for m in 0..n {
            scratch[m] = 1.0;
        }
        // Returns (b_j, d b_j / d lambda).
        let length_at = |lambda: f64, m: usize, x_prev: &mut f64| -> (f64, f64) {
            let b_ini = modules[m].diagonal_rest_lengths()[side];
            let s = stiff[m][side];
            let target = lambda * b_ini / (2.0 * s); // = -g'(x) >= 2
            let x_min = lower[m][side];
            if target <= 2.0 {
                *x_prev = 1.0;
                return (b_ini, 0.0);
            }
            if lower_slope[m][side] <= target {
                *x_prev = x_min;
                return (x_min * b_ini, 0.0);
            }
            // -g'(x) decreases in x: safeguarded Newton on [x_min, 1].
            let (mut lo, mut hi) = (x_min, 1.0);
            let mut x = if *x_prev > x_min && *x_prev < 1.0 { *x_prev } else { 0.5 * (lo + hi) };
            // (Every exit below passes through the first statement of the loop.)
            let mut d2 = f64::NAN;
            for _ in 0..100 {
                let (_, d1, dd) = acos_squared(x);
                d2 = dd;
                let f = -d1 - target;
                if f.abs() <= 1e-14 * target {
                    break;
                }
                if f > 0.0 {
                    lo = x
                } else {
                    hi = x
                }
                let mut next = x + f / dd;
                if next.is_nan() || next < lo || next > hi {
                    next = 0.5 * (lo + hi);
                }
                let done = (next - x).abs() < 1e-15 || hi - lo < 1e-15;
                x = next;
                if done {
                    break;
                }
            }
            *x_prev = x;
            // dx/dlambda = -(b_ini / 2s) / g''(x)
            (x * b_ini, -(b_ini / (2.0 * s)) / d2 * b_ini)
        };
        // Outer: sum_j b_j(lambda) = limit, decreasing in lambda; start at the smallest
        // threshold, where the first diagonal starts to move.
        let mut lam_lo = 0.0;
        let mut lam_hi = f64::INFINITY;
        let mut lambda = (0..n)
            .map(|m| 4.0 * stiff[m][side] / modules[m].diagonal_rest_lengths()[side])
            .fold(f64::INFINITY, f64::min)
            * (1.0 + 1e-9);
        let mut iterations = 0;
        for _ in 0..200 {
            iterations += 1;
            let mut total = 0.0;
            let mut slope = 0.0;
            for m in 0..n {
                let (b, db) = length_at(lambda, m, &mut scratch[m]);
                total += b;
                slope += db;
            }
            let f = total - limit;
            if f.abs() < 1e-13 * rest {
                break;
            }
            if f > 0.0 {
                lam_lo = lambda
            } else {
                lam_hi = lambda
            }
            let mut next = if slope < 0.0 { lambda - f / slope } else { f64::NAN };
            if next.is_nan() || next <= lam_lo || next >= lam_hi {
                next = if lam_hi.is_finite() { 0.5 * (lam_lo + lam_hi) } else { 2.0 * lambda.max(1e-300) };
            }
            if (next - lambda).abs() <= 1e-15 * lambda {
                lambda = next;
                break;
            }
            lambda = next;
        }
        for m in 0..n {
            let (b, _) = length_at(lambda, m, &mut scratch[m]);
            scratch[m] = b;
        }
        let mut residual: f64 = 0.0;
        for m in 0..n {
            let b = self.scratch[m];
            let b_ini = modules[m].diagonal_rest_lengths()[side];
            let x = b / b_ini;
            if x < 1.0 && x > lower[m][side] {
                // Stationarity: marginal energy equals the tension.
                let marginal = -2.0 * stiff[m][side] * acos_squared(x).1 / b_ini;
                residual = residual.max((marginal - lambda).abs() / lambda.max(1e-300));
            }
        }
        let total: f64 = self.scratch.iter().sum();
        residual = residual.max((total - limit).abs() / rest);
        (lambda, iterations, residual)
    }
}
