//! Fast path of the three-tendon solve: a dense active-set Newton method on the reduced KKT
//! system, started at the exact tube-free (separable) solution.
//!
//! Structure used: every module's energy depends on its own three diagonals only (block
//! diagonal Hessian), the tendon rows of Eq. 4.11 are linear with one entry per module and
//! side, and the SVJ terms are analytic. The tube term's gradient is analytic too: the top
//! joints' derivatives come from the implicit function theorem on the closure equations
//! ([`ModuleGeometry::joint_jacobians`]), the top plate's angular velocity from its frame,
//! and each tube angle's derivative from the two link directions. Its Hessian is taken by
//! forward differences of that gradient, only along the diagonals that the active tendon rows
//! leave free (a side with a single moving diagonal fixes it), once per active set; the
//! iterations then converge linearly with a tiny rate (the SVJ part is exact at every step).
//!
//! The Newton step solves the equality-constrained quadratic model over the moving
//! diagonals by a Schur complement on the (at most three) active tendon rows: each module's
//! 3x3 block is inverted, the tendon rows couple them through one 3x3 system.
//!
//! Active set: diagonals at their rest length (`x = 1`, straight) or at their lower bound
//! (the facet folded shut) are fixed; the others move. A fixed diagonal whose bound
//! multiplier comes out negative is freed, a moving one that reaches a bound is fixed, and the
//! Newton iterations restart on the new set.
//!
//! The result is only used when it is certified: the scaled KKT residual (stationarity with
//! least-squares tensions, the sign of every bound multiplier and the complementarity of
//! the tendon rows, as in the SQP) is below the SQP's tolerance, every taut tendon meets its
//! row with equality and has a non-negative tension, the Hessian blocks are positive
//! definite and the plates stay clear. Anything else (a failed kinematic solve, too many
//! active-set changes or iterations) hands the problem to the clarabel SQP.

use nalgebra::{Matrix3, Vector3};

use crate::energy::acos_squared;
use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;

/// Constant per-module data of the tube angles: each link's rest direction seen from the
/// bottom plate and from the top plate, and its ends.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TubeRest {
    ends: [(usize, usize); 6],
    bottom_unit: [Vector3<f64>; 6],
    top_unit: [Vector3<f64>; 6],
    /// `d theta / d b` at rest.
    rest_dtheta: Matrix3<f64>,
    /// Tube part of the Hessian at rest (scaled units).
    rest_hess: Matrix3<f64>,
}

impl TubeRest {
    /// Diagonal of the tube Hessian at rest, J (scaled lengths).
    pub(crate) fn rest_hessian_diagonal(&self) -> [f64; 3] {
        [self.rest_hess[(0, 0)], self.rest_hess[(1, 1)], self.rest_hess[(2, 2)]]
    }

    pub(crate) fn new(g: &ModuleGeometry) -> Self {
        let rest = g.rest_pose();
        let rt = rest.rotation.transpose();
        let mut ends = [(0, 0); 6];
        let mut bottom_unit = [Vector3::zeros(); 6];
        let mut top_unit = [Vector3::zeros(); 6];
        for link in 0..6 {
            let (pb, qt) = if link < 3 { (link, link) } else { g.diagonal_ends(link - 3) };
            let was = rest.transform_point(&g.top_joints()[qt]) - g.bottom_joints()[pb];
            ends[link] = (pb, qt);
            bottom_unit[link] = was.normalize();
            top_unit[link] = (rt * was).normalize();
        }
        let rest_dtheta = g.joint_jacobians(&g.rest_shape()).map_or_else(Matrix3::zeros, |(_, dt)| dt);
        let mut tubes = TubeRest { ends, bottom_unit, top_unit, rest_dtheta, rest_hess: Matrix3::zeros() };
        if g.tube_stiffness() > 0.0 {
            // Central differences of the exact gradient (the SVJ terms left out, k = 0).
            let rest_shape = g.rest_shape();
            let h = 1e-6;
            for i in 0..3 {
                let (mut xp, mut xm) = ([1.0; 3], [1.0; 3]);
                xp[i] += h;
                xm[i] -= h;
                if let (Some(ep), Some(em)) =
                    (evaluate(g, &tubes, &[0.0; 3], &xp, &rest_shape), evaluate(g, &tubes, &[0.0; 3], &xm, &rest_shape))
                {
                    for r in 0..3 {
                        tubes.rest_hess[(r, i)] = (ep.grad[r] - em.grad[r]) / (2.0 * h);
                    }
                }
            }
        }
        tubes
    }
}

/// A module evaluated at scaled diagonals `x = b / b_ini`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ModuleEval {
    pub shape: ModuleShape,
    pub energy: f64,
    /// `dE / dx`, J.
    pub grad: [f64; 3],
    /// `d theta / d b` (zero without tube stiffness): the predictor of the next kinematic
    /// solve.
    pub dtheta: Matrix3<f64>,
    /// `d^2 acos(x_i)^2 / dx_i^2` at this point (the SVJ curvature before its stiffness).
    pub svj_d2: [f64; 3],
}

impl ModuleEval {
    /// A branch guess for diagonals `b` near this shape: the facet angles moved along their
    /// tangent (a first-order predictor), kept only for short moves.
    fn predict(&self, b: &[f64; 3], longest: f64) -> ModuleShape {
        let mut guess = self.shape;
        let db = Vector3::new(b[0] - guess.diagonals[0], b[1] - guess.diagonals[1], b[2] - guess.diagonals[2]);
        let dt = self.dtheta * db;
        if dt.amax() < longest {
            for j in 0..3 {
                guess.theta[j] += dt[j];
            }
        }
        guess
    }
}

/// Energy (Eq. 2.10) and its exact gradient with respect to the scaled diagonals, on the
/// branch of `guess`. `None` where the kinematics has no solution or is singular.
pub(crate) fn evaluate(
    g: &ModuleGeometry,
    rest: &TubeRest,
    k: &[f64; 3],
    x: &[f64; 3],
    guess: &ModuleShape,
) -> Option<ModuleEval> {
    let b_ini = g.diagonal_rest_lengths();
    let b = [x[0] * b_ini[0], x[1] * b_ini[1], x[2] * b_ini[2]];
    let kt = g.tube_stiffness();
    let (shape, dq, dtheta) = if kt > 0.0 {
        g.try_shape_jacobians(&b, guess)?
    } else {
        (g.try_shape(&b, guess).ok()?, [Matrix3::zeros(); 3], Matrix3::zeros())
    };
    let mut energy = 0.0;
    let mut grad = [0.0; 3];
    let mut svj_d2 = [0.0; 3];
    for i in 0..3 {
        let (v, d1, d2) = acos_squared(x[i]);
        energy += 2.0 * k[i] * v;
        grad[i] = 2.0 * k[i] * d1;
        svj_d2[i] = d2;
    }
    if kt > 0.0 {
        let q = &shape.top_joints;
        // Angular velocity of the top plate's frame (built as in `fit_pose`) per diagonal.
        let e1 = q[1] - q[0];
        let n1 = e1.norm();
        let xh = e1 / n1;
        let e2 = q[2] - q[0];
        let w = xh.cross(&e2);
        let nw = w.norm();
        let z = w / nw;
        let y = z.cross(&xh);
        let mut omega = [Vector3::zeros(); 3];
        for i in 0..3 {
            let de1: Vector3<f64> = dq[1].column(i) - dq[0].column(i);
            let de2: Vector3<f64> = dq[2].column(i) - dq[0].column(i);
            let dx = (de1 - xh * xh.dot(&de1)) / n1;
            let dw = dx.cross(&e2) + xh.cross(&de2);
            let dz = (dw - z * z.dot(&dw)) / nw;
            let dy = dz.cross(&xh) + z.cross(&dx);
            omega[i] = (xh.cross(&dx) + y.cross(&dy) + z.cross(&dz)) * 0.5;
        }
        let r = &shape.pose.rotation;
        let mut half_sq = 0.0;
        let mut tg = [0.0; 3];
        for link in 0..6 {
            let (pb, qt) = rest.ends[link];
            let now = q[qt] - g.bottom_joints()[pb];
            let len = now.norm();
            let n2 = now / len;
            for top in [false, true] {
                let n1 = if top { r * rest.top_unit[link] } else { rest.bottom_unit[link] };
                let c = n1.dot(&n2);
                let cr = n1.cross(&n2);
                let s = cr.norm();
                let theta = s.atan2(c);
                // d(theta^2 / 2) = -(theta / sin theta) d(cos theta).
                let ratio = if s > 1e-300 { theta / s } else { 1.0 };
                half_sq += 0.5 * theta * theta;
                let radial = (n1 - n2 * c) / len;
                for i in 0..3 {
                    let mut dcos = radial.dot(&dq[qt].column(i));
                    if top {
                        dcos += omega[i].dot(&cr);
                    }
                    tg[i] -= ratio * dcos;
                }
            }
        }
        energy += kt * half_sq;
        for i in 0..3 {
            grad[i] += kt * b_ini[i] * tg[i];
        }
    }
    Some(ModuleEval { shape, energy, grad, dtheta, svj_d2 })
}

/// Why the fast path handed over to the SQP (kept for the tests and the report).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reject {
    /// Forward kinematics failed or is singular.
    Kinematics,
    /// A Hessian block is not positive definite.
    Indefinite,
    /// A taut tendon came out with a negative tension.
    NegativeTension,
    /// No certified point within the iteration limits.
    NotConverged,
}

/// One module's inverse Hessian block, tendon-row coefficients and gradient.
type Block = (Matrix3<f64>, Vector3<f64>, Vector3<f64>);

/// Relative forward-difference step of the tube Hessian.
const FD_HESSIAN: f64 = 1e-7;
const MAX_NEWTON: usize = 12;
const MAX_ACTIVE_SET_CHANGES: usize = 6;

/// Workspace of the fast path (allocation-free once sized).
#[derive(Debug)]
pub(crate) struct NewtonWork {
    pub x: Vec<[f64; 3]>,
    pub free: Vec<[bool; 3]>,
    pub evals: Vec<ModuleEval>,
    /// Tube (and off-diagonal) part of each module's Hessian in scaled units.
    tube_hess: Vec<Matrix3<f64>>,
    /// Per module: inverse Hessian block, tendon coefficients, gradient (one Newton step).
    blocks: Vec<Option<Block>>,
    fresh: Vec<bool>,
    pub tensions: [f64; 3],
    /// The last Newton step per module (scaled lengths).
    step: Vec<[f64; 3]>,
    /// Held diagonals with a wrong-signed bound multiplier (set by `multipliers`).
    wrong: Vec<[bool; 3]>,
    pub kkt: f64,
    /// Largest residual of the active tendon rows, relative to the mean rest length.
    pub row_residual: f64,
    /// Scaled stationarity residual of the moving diagonals (with complementarity).
    moving_residual: f64,
    pub iterations: usize,
}

/// Fixed inputs of one fast solve.
pub(crate) struct Problem<'a> {
    pub modules: &'a [ModuleGeometry],
    pub tubes: &'a [TubeRest],
    pub stiff: &'a [[f64; 3]],
    pub lower: &'a [[f64; 3]],
    pub rest_shapes: &'a [ModuleShape],
    /// Branch guesses (warm shapes or rest shapes).
    pub guesses: &'a [ModuleShape],
    /// Whether `guesses` are warm shapes (else the rest shapes).
    pub warm: bool,
    pub displacements: [f64; 3],
    pub kkt_tolerance: f64,
}

impl NewtonWork {
    pub(crate) fn new(n: usize, rest_shapes: &[ModuleShape]) -> Self {
        NewtonWork {
            x: vec![[1.0; 3]; n],
            free: vec![[false; 3]; n],
            evals: rest_shapes
                .iter()
                .map(|s| ModuleEval {
                    shape: *s,
                    energy: 0.0,
                    grad: [0.0; 3],
                    dtheta: Matrix3::zeros(),
                    svj_d2: [0.0; 3],
                })
                .collect(),
            tube_hess: vec![Matrix3::zeros(); n],
            blocks: vec![None; n],
            fresh: vec![false; n],
            tensions: [0.0; 3],
            step: vec![[0.0; 3]; n],
            wrong: vec![[false; 3]; n],
            kkt: f64::INFINITY,
            row_residual: f64::INFINITY,
            moving_residual: f64::INFINITY,
            iterations: 0,
        }
    }

    fn eval_module(&mut self, p: &Problem<'_>, m: usize) -> Result<(), Reject> {
        let all_rest = self.x[m].iter().all(|x| *x == 1.0);
        if all_rest {
            // The rest shape: no tube angles, so only the SVJ slopes -4k.
            let k = &p.stiff[m];
            self.evals[m] = ModuleEval {
                shape: p.rest_shapes[m],
                energy: 0.0,
                grad: [-4.0 * k[0], -4.0 * k[1], -4.0 * k[2]],
                dtheta: p.tubes[m].rest_dtheta,
                svj_d2: [acos_squared(1.0).2; 3],
            };
        } else {
            let b_ini = p.modules[m].diagonal_rest_lengths();
            let b = [0, 1, 2].map(|i| self.x[m][i] * b_ini[i]);
            let guess = if self.fresh[m] {
                self.evals[m].predict(&b, 0.1)
            } else if p.warm {
                p.guesses[m]
            } else {
                // From rest along the branch's tangent (the kinematic solve damps its steps
                // to the same 0.5 rad).
                let rest = ModuleEval {
                    shape: p.rest_shapes[m],
                    energy: 0.0,
                    grad: [0.0; 3],
                    dtheta: p.tubes[m].rest_dtheta,
                    svj_d2: [0.0; 3],
                };
                rest.predict(&b, 0.5)
            };
            self.evals[m] =
                evaluate(&p.modules[m], &p.tubes[m], &p.stiff[m], &self.x[m], &guess).ok_or(Reject::Kinematics)?;
        }
        self.fresh[m] = true;
        Ok(())
    }

    /// Least-squares tensions from the moving diagonals, and the scaled KKT residual
    /// (stationarity of the moving diagonals, sign of the bound multipliers of the straight
    /// ones), in the SQP's scaling. Also returns the most negative bound multiplier.
    fn multipliers(&mut self, p: &Problem<'_>, active: &[bool; 3]) -> (f64, Option<(usize, usize)>) {
        let n = p.modules.len();
        let mut num = [0.0; 3];
        let mut den = [0.0; 3];
        let mut f_scale: f64 = 0.0;
        for m in 0..n {
            let b_ini = p.modules[m].diagonal_rest_lengths();
            for i in 0..3 {
                f_scale = f_scale.max(p.stiff[m][i]);
                if self.free[m][i] && active[i] {
                    num[i] -= b_ini[i] * self.evals[m].grad[i];
                    den[i] += b_ini[i] * b_ini[i];
                }
            }
            f_scale = f_scale.max(p.modules[m].tube_stiffness());
        }
        for i in 0..3 {
            self.tensions[i] = if active[i] && den[i] > 0.0 { num[i] / den[i] } else { 0.0 };
        }
        let mut g_scale: f64 = 1.0;
        let mut stat: f64 = 0.0;
        let mut moving: f64 = 0.0;
        let mut worst: Option<(usize, usize, f64)> = None;
        for m in 0..n {
            let b_ini = p.modules[m].diagonal_rest_lengths();
            for i in 0..3 {
                let g = self.evals[m].grad[i];
                g_scale = g_scale.max(g.abs() / f_scale);
                let r = (g + self.tensions[i] * b_ini[i]) / f_scale;
                // A straight diagonal that would shorten, or a folded one (at its lower
                // bound) that would lengthen: a negative bound multiplier.
                let wrong = if self.x[m][i] >= 1.0 { r } else { -r };
                if self.free[m][i] {
                    stat = stat.max(r.abs());
                    moving = moving.max(r.abs());
                }
                // Held diagonals of a taut side whose bound multiplier has the wrong sign
                // (all of them are freed together).
                self.wrong[m][i] = !self.free[m][i] && active[i] && wrong > 0.1 * p.kkt_tolerance;
                if !self.free[m][i] && wrong > 0.0 {
                    stat = stat.max(wrong);
                    if worst.is_none_or(|(_, _, w)| wrong > w) {
                        worst = Some((m, i, wrong));
                    }
                }
            }
        }
        // Active rows: primal residual and complementarity (as in the SQP's report).
        let mut b_ref = 0.0;
        for g in p.modules {
            b_ref += g.diagonal_rest_lengths().iter().sum::<f64>();
        }
        b_ref /= 3.0 * n as f64;
        let mut row: f64 = 0.0;
        let mut comp: f64 = 0.0;
        for i in 0..3 {
            if !active[i] {
                continue;
            }
            let mut slack = -p.displacements[i];
            for m in 0..n {
                let b_ini = p.modules[m].diagonal_rest_lengths()[i];
                slack += b_ini - self.x[m][i] * b_ini;
            }
            row = row.max(slack.abs() / b_ref);
            comp = comp.max((self.tensions[i] * slack / f_scale).abs());
        }
        self.row_residual = row;
        let kkt = (stat + comp) / g_scale;
        self.moving_residual = (moving + comp) / g_scale;
        let worst = worst.filter(|(_, _, r)| r / g_scale > 0.1 * p.kkt_tolerance).map(|(m, i, _)| (m, i));
        (kkt, worst)
    }

    /// Runs the fast path from the separable diagonals already in `self.x`. On success the
    /// evaluations, tensions and KKT residual are in `self`.
    pub(crate) fn solve(&mut self, p: &Problem<'_>) -> Result<(), Reject> {
        let n = p.modules.len();
        let active = [0, 1, 2].map(|i| p.displacements[i] > 0.0);
        for m in 0..n {
            for i in 0..3 {
                self.free[m][i] = self.x[m][i] < 1.0;
                if self.free[m][i] && self.x[m][i] <= p.lower[m][i] * (1.0 + 1e-12) {
                    // Folded as far as the facet allows: fixed at the lower bound.
                    self.x[m][i] = p.lower[m][i];
                    self.free[m][i] = false;
                }
            }
            self.fresh[m] = false;
        }
        for m in 0..n {
            self.eval_module(p, m)?;
        }
        self.iterations = 0;
        for _ in 0..=MAX_ACTIVE_SET_CHANGES + 3 * n {
            // Diagonals that the tendon rows do not pin: on an inactive side, or sharing an
            // active side with another moving diagonal.
            let mut count = [0usize; 3];
            for m in 0..n {
                for i in 0..3 {
                    count[i] += usize::from(self.free[m][i]);
                }
            }
            let loose = |free: bool, i: usize| free && (!active[i] || count[i] >= 2);
            // Tube Hessian by forward differences of the exact gradient along loose diagonals.
            for m in 0..n {
                self.tube_hess[m] = Matrix3::zeros();
                if p.modules[m].tube_stiffness() == 0.0 {
                    continue;
                }
                let at_rest = self.x[m].iter().all(|x| *x == 1.0);
                for i in 0..3 {
                    if !loose(self.free[m][i], i) {
                        continue;
                    }
                    if at_rest {
                        self.tube_hess[m].set_column(i, &p.tubes[m].rest_hess.column(i));
                        continue;
                    }
                    let mut xp = self.x[m];
                    let h = FD_HESSIAN;
                    xp[i] -= h;
                    let b_ini = p.modules[m].diagonal_rest_lengths();
                    let guess = self.evals[m].predict(&[0, 1, 2].map(|r| xp[r] * b_ini[r]), 0.1);
                    let e = evaluate(&p.modules[m], &p.tubes[m], &p.stiff[m], &xp, &guess).ok_or(Reject::Kinematics)?;
                    for r in 0..3 {
                        let svj_r = if r == i { 2.0 * p.stiff[m][i] * self.evals[m].svj_d2[i] } else { 0.0 };
                        let col = (self.evals[m].grad[r] - e.grad[r]) / h - svj_r;
                        self.tube_hess[m][(r, i)] = col;
                    }
                }
                let h = self.tube_hess[m];
                for r in 0..3 {
                    for c in 0..3 {
                        let (lr, lc) = (loose(self.free[m][r], r), loose(self.free[m][c], c));
                        self.tube_hess[m][(r, c)] = match (lr, lc) {
                            (true, true) => 0.5 * (h[(r, c)] + h[(c, r)]),
                            _ => 0.0,
                        };
                    }
                }
            }
            let mut converged = false;
            for _ in 0..MAX_NEWTON {
                // Stationarity of the moving diagonals only: the bound multipliers of the
                // straight ones are the outer loop's business.
                let (kkt, _) = self.multipliers(p, &active);
                self.kkt = kkt;
                if self.moving_residual < 1e-3 * p.kkt_tolerance && self.row_residual < 1e-12 {
                    converged = true;
                    break;
                }
                self.iterations += 1;
                for st in &mut self.step {
                    *st = [0.0; 3];
                }
                self.newton_step(p, &active)?;
                // Ratio test: the longest step along the Newton direction that keeps every
                // moving diagonal inside its bounds. The tendon rows are linear and the
                // direction meets them, so a shortened step keeps them met (clipping each
                // diagonal to its bound instead broke the rows and could cycle with many
                // facets folded).
                let mut alpha: f64 = 1.0;
                for m in 0..n {
                    for i in 0..3 {
                        if !self.free[m][i] {
                            continue;
                        }
                        let (x, dx) = (self.x[m][i], self.step[m][i]);
                        if x + dx > 1.0 && dx > 0.0 {
                            alpha = alpha.min((1.0 - x) / dx);
                        } else if x + dx < p.lower[m][i] && dx < 0.0 {
                            alpha = alpha.min((p.lower[m][i] - x) / dx);
                        }
                    }
                }
                let alpha = alpha.max(0.0);
                let mut bound_hit = false;
                for m in 0..n {
                    let mut changed = false;
                    for i in 0..3 {
                        if !self.free[m][i] {
                            continue;
                        }
                        let dx = self.step[m][i];
                        self.x[m][i] += alpha * dx;
                        if alpha < 1.0 {
                            let to_upper = dx > 0.0 && self.x[m][i] >= 1.0 - 1e-14;
                            let to_lower = dx < 0.0 && self.x[m][i] <= p.lower[m][i] + 1e-14;
                            if to_upper || to_lower {
                                self.x[m][i] = if to_upper { 1.0 } else { p.lower[m][i] };
                                self.free[m][i] = false;
                                bound_hit = true;
                            }
                        }
                        changed = true;
                    }
                    if changed {
                        self.eval_module(p, m)?;
                    }
                }
                if bound_hit {
                    break;
                }
            }
            let (kkt, worst) = self.multipliers(p, &active);
            self.kkt = kkt;
            if let Some((m, i)) = worst {
                // A straight diagonal pays less than the tension (or a folded one would gain
                // by opening): let it move, and every other one in the same position with it
                // (one at a time needs a restart per diagonal near full reach).
                self.free[m][i] = true;
                for (free, wrong) in self.free.iter_mut().zip(&self.wrong) {
                    for k in 0..3 {
                        free[k] |= wrong[k];
                    }
                }
                continue;
            }
            if !converged {
                // Restart the Newton iterations on the new active set (a diagonal reached
                // its rest length) or give up.
                if self.iterations >= MAX_NEWTON * 5 + 3 * n {
                    return Err(Reject::NotConverged);
                }
                continue;
            }
            if self.tensions.iter().zip(&active).any(|(t, a)| *a && *t < 0.0) {
                return Err(Reject::NegativeTension);
            }
            if kkt < p.kkt_tolerance && self.row_residual < 1e-11 {
                return Ok(());
            }
        }
        Err(Reject::NotConverged)
    }

    /// One Newton step on the equality-constrained quadratic model (active tendon rows as
    /// equalities, straight diagonals fixed), by a Schur complement on the tendon rows.
    fn newton_step(&mut self, p: &Problem<'_>, active: &[bool; 3]) -> Result<(), Reject> {
        let n = p.modules.len();
        // Residual of the active rows: limit - used (in metres).
        let mut resid = [0.0; 3];
        for i in 0..3 {
            if !active[i] {
                continue;
            }
            let mut rest = 0.0;
            let mut used = 0.0;
            for m in 0..n {
                let b_ini = p.modules[m].diagonal_rest_lengths()[i];
                rest += b_ini;
                used += self.x[m][i] * b_ini;
            }
            resid[i] = rest - p.displacements[i] - used;
        }
        let mut schur = Matrix3::zeros();
        let mut rhs = Vector3::new(-resid[0], -resid[1], -resid[2]);
        // First pass: S = sum D H^-1 D, rhs = -r - sum D H^-1 g.
        for m in 0..n {
            self.blocks[m] = self.block(p, m, active)?;
            let Some((hinv, d, g)) = self.blocks[m] else { continue };
            let hg = hinv * g;
            let dhd = Matrix3::from_diagonal(&d) * hinv * Matrix3::from_diagonal(&d);
            schur += dhd;
            rhs -= d.component_mul(&hg);
        }
        for i in 0..3 {
            if !active[i] || schur[(i, i)] == 0.0 {
                for c in 0..3 {
                    schur[(i, c)] = 0.0;
                    schur[(c, i)] = 0.0;
                }
                schur[(i, i)] = 1.0;
                rhs[i] = 0.0;
            }
        }
        let lambda = schur.try_inverse().ok_or(Reject::Indefinite)? * rhs;
        for m in 0..n {
            let Some((hinv, d, g)) = self.blocks[m] else { continue };
            let step = -(hinv * (g + d.component_mul(&lambda)));
            for i in 0..3 {
                if self.free[m][i] {
                    self.step[m][i] = step[i];
                }
            }
        }
        Ok(())
    }

    /// Module `m`'s Hessian block inverse over its moving diagonals (identity elsewhere),
    /// tendon-row coefficients `D` and gradient; `None` when nothing moves in the module.
    fn block(&self, p: &Problem<'_>, m: usize, active: &[bool; 3]) -> Result<Option<Block>, Reject> {
        let free = self.free[m];
        if !free.iter().any(|f| *f) {
            return Ok(None);
        }
        let b_ini = p.modules[m].diagonal_rest_lengths();
        let mut h = self.tube_hess[m];
        let mut d = Vector3::zeros();
        let mut g = Vector3::zeros();
        for i in 0..3 {
            if free[i] {
                h[(i, i)] += 2.0 * p.stiff[m][i] * self.evals[m].svj_d2[i];
                g[i] = self.evals[m].grad[i];
                if active[i] {
                    d[i] = b_ini[i];
                }
            } else {
                for c in 0..3 {
                    h[(i, c)] = 0.0;
                    h[(c, i)] = 0.0;
                }
                h[(i, i)] = 1.0;
            }
        }
        let chol = h.cholesky().ok_or(Reject::Indefinite)?;
        Ok(Some((chol.inverse(), d, g)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Chirality, MM, ModuleGeometrySpec, TopFrame};

    #[test]
    fn analytic_gradient_matches_finite_differences() {
        for ch in [Chirality::Cw, Chirality::Ccw] {
            let mut spec = ModuleGeometrySpec::table21(ch, TopFrame::default());
            spec.tube_stiffness = 2e-4;
            let g = ModuleGeometry::try_new(&spec).expect("geometry");
            let rest = TubeRest::new(&g);
            let k = [1e-3, 0.7e-3, 1.9e-3];
            let b_ini = g.diagonal_rest_lengths()[0];
            for b in [[45.0, 50.0, 40.0], [52.0, 30.0, 48.0], [20.0, 21.0, 22.0]] {
                let x = b.map(|v| v * MM / b_ini);
                let e = evaluate(&g, &rest, &k, &x, &g.rest_shape()).expect("eval");
                let energy = crate::energy::module_energy(&g, &k, &e.shape);
                assert!((energy - e.energy).abs() < 1e-14, "{energy} {}", e.energy);
                for i in 0..3 {
                    let h = 1e-6;
                    let (mut xp, mut xm) = (x, x);
                    xp[i] += h;
                    xm[i] -= h;
                    let fd = (evaluate(&g, &rest, &k, &xp, &e.shape).expect("p").energy
                        - evaluate(&g, &rest, &k, &xm, &e.shape).expect("m").energy)
                        / (2.0 * h);
                    assert!(
                        (fd - e.grad[i]).abs() < 1e-7 * e.grad[i].abs().max(1e-4),
                        "{ch:?} {b:?} {i}: {fd} vs {}",
                        e.grad[i]
                    );
                }
            }
        }
    }
}
