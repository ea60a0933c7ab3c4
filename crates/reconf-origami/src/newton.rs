//! Fast path of the three-tendon solve: a dense active-set Newton method on the KKT system
//! of Eq. 4.12 with the plate-contact rows, for problems of 3N variables.
//!
//! Structure used: every module's energy and its six plate clearances depend on its own three
//! diagonals only (block-diagonal Hessian of the Lagrangian), the tendon rows of Eq. 4.11 are
//! linear with one entry per module and side, and the SVJ terms are analytic. The tube term's
//! gradient and the clearances' gradients are analytic too: the top joints' derivatives come
//! from the implicit function theorem on the closure equations
//! (`ModuleGeometry::try_shape_jacobians`), the top plate's angular velocity from its frame, and
//! each tube angle's derivative from the two link directions. The curvature of the tubes and of
//! the active clearances is taken by forward differences of those gradients, only along the
//! diagonals that the constraints leave free, once per active set; the iterations then converge
//! linearly with a tiny rate (the SVJ part is exact at every step).
//!
//! Active set: diagonals at their rest length (`x = 1`, straight) or at their lower bound (the
//! facet folded shut) are held; plate clearances held at zero are active contacts. Per module
//! the held diagonals and the active contacts' gradients span a constraint space (orthonormal
//! rows by Gram-Schmidt); the Newton step moves along its null space `Z` plus the particular
//! step that brings the active clearances to zero. The reduced blocks `Z' H Z` (at most 3x3)
//! are inverted and the tendon rows couple them through one 3x3 Schur complement. Without a
//! contact `Z` selects the moving diagonals, and this is the plain reduced Newton step.
//!
//! Multipliers: tensions by least squares on the reduced stationarity, then per module the
//! bound and contact multipliers from the residual's component in the constraint space (one
//! triangular solve). A held diagonal whose bound multiplier has the wrong sign is freed, a
//! contact whose multiplier is negative is released; a moving diagonal that reaches a bound is
//! held and a clearance that reaches zero becomes a contact (a ratio test on the step); the
//! Newton iterations restart on the new set. A pulled tendon whose tension comes out
//! negative at such a point goes slack: its row leaves the set for the rest of the solve and
//! has to be met as the inequality it is (the caller checks it).
//!
//! The result is only used when it is certified: the scaled KKT residual (stationarity with
//! those multipliers, the sign of every bound and contact multiplier, the complementarity of
//! the tendon rows, as in the SQP) is below the SQP's tolerance, every taut tendon meets its
//! row with equality and has a non-negative tension, every slack one its row as an inequality, every clearance is met (active ones at
//! zero), and the second-order condition holds: every module's reduced Hessian of the
//! Lagrangian is positive definite (at the answer for modules in contact, where the contact
//! curvature weighs in; elsewhere the SVJ part is exact at the answer and the tube part from
//! the last refresh). Anything else (a failed kinematic solve, too many active-set changes or
//! iterations) hands the problem to the clarabel SQP.
//!
//! Starts: the exact tube-free (separable) solution, whose active set of bounds is nearly the
//! answer's when the plates stay clear; or the warm start itself (the previous equilibrium,
//! with its contacts active), which is where a step from a state in contact begins.

use nalgebra::{Matrix3, Vector3};

use crate::energy::acos_squared;
use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;

/// Constant per-module data of the tube angles: each link's rest direction seen from the
/// bottom plate and from the top plate, and its ends; and the module evaluated at rest.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TubeRest {
    ends: [(usize, usize); 6],
    bottom_unit: [Vector3<f64>; 6],
    top_unit: [Vector3<f64>; 6],
    /// The rest shape without SVJ terms (tube gradient zero there).
    rest: ModuleEval,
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
        let rest_shape = g.rest_shape();
        let placeholder = ModuleEval {
            shape: rest_shape,
            energy: 0.0,
            grad: [0.0; 3],
            dtheta: Matrix3::zeros(),
            svj_d2: [0.0; 3],
            clearance: g.plate_clearances(&rest_shape),
            clearance_grad: [Vector3::zeros(); 6],
        };
        let mut tubes = TubeRest { ends, bottom_unit, top_unit, rest: placeholder, rest_hess: Matrix3::zeros() };
        if let Some(mut e) = evaluate_at::<true>(g, &tubes, &[0.0; 3], &[1.0; 3], &rest_shape) {
            // Exactly the rest shape: no tube angle, no tube force.
            e.shape = rest_shape;
            e.energy = 0.0;
            e.grad = [0.0; 3];
            tubes.rest = e;
        }
        if g.tube_stiffness() > 0.0 {
            // Central differences of the exact gradient (the SVJ terms left out, k = 0).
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
    /// `d theta / d b`: the predictor of the next kinematic solve.
    pub dtheta: Matrix3<f64>,
    /// `d^2 acos(x_i)^2 / dx_i^2` at this point (the SVJ curvature before its stiffness).
    pub svj_d2: [f64; 3],
    /// The plate clearances ([`ModuleGeometry::plate_clearances`]), m.
    pub clearance: [f64; 6],
    /// Their gradients with respect to the scaled diagonals, m.
    pub clearance_grad: [Vector3<f64>; 6],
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
/// branch of `guess` (the clearance fields are left zero). `None` where the kinematics has no
/// solution or is singular.
pub(crate) fn evaluate(
    g: &ModuleGeometry,
    rest: &TubeRest,
    k: &[f64; 3],
    x: &[f64; 3],
    guess: &ModuleShape,
) -> Option<ModuleEval> {
    evaluate_at::<false>(g, rest, k, x, guess)
}

/// [`evaluate`], with the plate clearances and their gradients where `CLEARANCES` (the fast
/// path's constraints).
pub(crate) fn evaluate_at<const CLEARANCES: bool>(
    g: &ModuleGeometry,
    rest: &TubeRest,
    k: &[f64; 3],
    x: &[f64; 3],
    guess: &ModuleShape,
) -> Option<ModuleEval> {
    let b_ini = g.diagonal_rest_lengths();
    let b = [x[0] * b_ini[0], x[1] * b_ini[1], x[2] * b_ini[2]];
    let kt = g.tube_stiffness();
    let (shape, dq, dtheta) = if kt > 0.0 || CLEARANCES {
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
    let mut clearance = [0.0; 6];
    let mut clearance_grad = [Vector3::zeros(); 6];
    if kt == 0.0 && !CLEARANCES {
        return Some(ModuleEval { shape, energy, grad, dtheta, svj_d2, clearance, clearance_grad });
    }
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
    if kt > 0.0 {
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
    if !CLEARANCES {
        return Some(ModuleEval { shape, energy, grad, dtheta, svj_d2, clearance, clearance_grad });
    }
    // Plate clearances: the top joints' heights, and the bottom joints' depths below the top
    // joint plane `-n . (P - t)` with `n = R e_z`, `t = mean(Q) - R mean(Q_local)`.
    let n = r.column(2).into_owned();
    let t = shape.pose.translation;
    let local_centre = (g.top_joints()[0] + g.top_joints()[1] + g.top_joints()[2]) / 3.0;
    let r_centre = r * local_centre;
    let mut dn = [Vector3::zeros(); 3];
    let mut dt = [Vector3::zeros(); 3];
    for i in 0..3 {
        dn[i] = omega[i].cross(&n);
        let mean: Vector3<f64> = (dq[0].column(i) + dq[1].column(i) + dq[2].column(i)) / 3.0;
        dt[i] = mean - omega[i].cross(&r_centre);
    }
    for kj in 0..3 {
        clearance[kj] = q[kj].z;
        let arm = g.bottom_joints()[kj] - t;
        clearance[kj + 3] = -n.dot(&arm);
        for i in 0..3 {
            clearance_grad[kj][i] = dq[kj][(2, i)] * b_ini[i];
            clearance_grad[kj + 3][i] = (n.dot(&dt[i]) - dn[i].dot(&arm)) * b_ini[i];
        }
    }
    Some(ModuleEval { shape, energy, grad, dtheta, svj_d2, clearance, clearance_grad })
}

/// Why the fast path handed over to the SQP (kept for the tests and the report).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reject {
    /// Forward kinematics failed or is singular.
    Kinematics,
    /// A reduced Hessian block or the tendon Schur complement is not positive definite.
    Indefinite,
    /// No certified point within the iteration limits.
    NotConverged,
    /// The start has a plate through the other plate of its module (a start without contacts).
    PlateClearance,
}

/// A constraint of one module's active set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Row {
    /// Diagonal `i` held at a bound.
    Held(usize),
    /// Clearance `k` held at zero.
    Contact(usize),
}

/// One module's constraint space (held diagonals first, then active contacts) with an
/// orthonormal basis of it and of its null space, by modified Gram-Schmidt. Contacts whose
/// gradient lies in the span of the rows before them are left out (their multiplier is zero).
#[derive(Debug, Clone, Copy)]
struct Basis {
    /// Orthonormal rows spanning the constraints, the first `rank`.
    rows: [Vector3<f64>; 3],
    /// Kept constraint `a` is `sum_b l[(a, b)] rows[b]` (lower triangular).
    l: Matrix3<f64>,
    /// What each kept constraint is.
    source: [Row; 3],
    rank: usize,
    /// Orthonormal null space in the first `3 - rank` columns, zero beyond.
    z: Matrix3<f64>,
    /// The active contacts that are among the kept constraints.
    kept: [bool; 6],
}

impl Basis {
    const EMPTY: Basis = Basis {
        rows: [Vector3::new(0.0, 0.0, 0.0); 3],
        l: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        source: [Row::Held(0); 3],
        rank: 0,
        z: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        kept: [false; 6],
    };

    fn new(free: &[bool; 3], contact: &[bool; 6], grads: &[Vector3<f64>; 6]) -> Self {
        let mut b = Self::EMPTY;
        for i in 0..3 {
            if !free[i] {
                b.push(&Vector3::ith(i, 1.0), Row::Held(i));
            }
        }
        for k in 0..6 {
            if contact[k] {
                b.kept[k] = b.push(&grads[k], Row::Contact(k));
            }
        }
        // The null space: at each pick the unit vector with the largest part off the rows
        // and the columns picked before.
        for c in 0..3 - b.rank {
            let mut best = (0.0, Vector3::zeros());
            for j in 0..3 {
                let mut v = Vector3::ith(j, 1.0);
                for a in 0..b.rank {
                    v -= b.rows[a] * b.rows[a].dot(&v);
                }
                for p in 0..c {
                    let zp = b.z.column(p).into_owned();
                    v -= zp * zp.dot(&v);
                }
                let nv = v.norm();
                if nv > best.0 {
                    best = (nv, v / nv);
                }
            }
            b.z.set_column(c, &best.1);
        }
        b
    }

    /// Adds constraint `c` unless it lies in the span of those before; says whether it did.
    fn push(&mut self, c: &Vector3<f64>, source: Row) -> bool {
        if self.rank == 3 {
            return false;
        }
        let mut v = *c;
        let mut coef = [0.0; 3];
        for a in 0..self.rank {
            coef[a] = v.dot(&self.rows[a]);
            v -= self.rows[a] * coef[a];
        }
        let nv = v.norm();
        if nv <= 1e-8 * c.norm() || nv == 0.0 {
            return false;
        }
        let r = self.rank;
        for a in 0..r {
            self.l[(r, a)] = coef[a];
        }
        self.l[(r, r)] = nv;
        self.rows[r] = v / nv;
        self.source[r] = source;
        self.rank += 1;
        true
    }

    /// Columns of the null space.
    fn dim(&self) -> usize {
        3 - self.rank
    }

    /// The least-norm step `p` with `C p = h` (`h` per kept constraint).
    fn particular(&self, h: impl Fn(Row) -> f64) -> Vector3<f64> {
        let mut w = [0.0; 3];
        let mut p = Vector3::zeros();
        for a in 0..self.rank {
            let mut s = h(self.source[a]);
            for b in 0..a {
                s -= self.l[(a, b)] * w[b];
            }
            w[a] = s / self.l[(a, a)];
            p += self.rows[a] * w[a];
        }
        p
    }

    /// `Z' H Z`, padded with the identity beyond the null space's columns.
    fn reduced(&self, h: &Matrix3<f64>) -> Matrix3<f64> {
        let mut r = self.z.transpose() * h * self.z;
        for c in self.dim()..3 {
            for k in 0..3 {
                r[(k, c)] = 0.0;
                r[(c, k)] = 0.0;
            }
            r[(c, c)] = 1.0;
        }
        r
    }

    /// The multipliers of the kept constraints: `v`'s part in the constraint space as a
    /// combination of them (`v = sum_a coef_a C_a + Z Z' v`).
    fn coefficients(&self, v: &Vector3<f64>) -> [f64; 3] {
        let mut coef = [0.0; 3];
        for a in (0..self.rank).rev() {
            let mut s = self.rows[a].dot(v);
            for c in a + 1..self.rank {
                s -= self.l[(c, a)] * coef[c];
            }
            coef[a] = s / self.l[(a, a)];
        }
        coef
    }
}

/// A constraint to let go of: a held diagonal with a wrong-signed multiplier, or a contact
/// that pulls.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Release {
    Held,
    Contact(usize, usize),
}

/// One module's reduced Newton data: inverse reduced Hessian, tendon rows times the null
/// space, reduced gradient, particular step.
type Block = (Matrix3<f64>, Matrix3<f64>, Vector3<f64>, Vector3<f64>);

/// Relative forward-difference step of the tube and contact curvature.
const FD_HESSIAN: f64 = 1e-7;
const MAX_NEWTON: usize = 12;
const MAX_ACTIVE_SET_CHANGES: usize = 6;
/// Clearance below which a warm start's plates count as touching (an active contact), m.
const CONTACT_START: f64 = 1e-6;
/// Active contacts and tendon rows are met to this fraction of the mean rest length.
const ROW_TOLERANCE: f64 = 1e-11;

/// Workspace of the fast path (allocation-free once sized).
#[derive(Debug)]
pub(crate) struct NewtonWork {
    pub x: Vec<[f64; 3]>,
    pub free: Vec<[bool; 3]>,
    /// Active contacts: clearances held at zero.
    pub contact: Vec<[bool; 6]>,
    /// Their multipliers (N; the clearance gradients are in m per scaled length).
    mu: Vec<[f64; 6]>,
    pub evals: Vec<ModuleEval>,
    /// Tube part of each module's Hessian in scaled units (along the diagonals that move).
    tube_hess: Vec<Matrix3<f64>>,
    /// Curvature of each active clearance, m per scaled length squared.
    contact_hess: Vec<[Matrix3<f64>; 6]>,
    bases: Vec<Basis>,
    blocks: Vec<Option<Block>>,
    fresh: Vec<bool>,
    pub tensions: [f64; 3],
    /// The tendon rows held with equality: the pulled tendons less those let go of (a
    /// negative tension at a converged point); a row let go of only has to be met as the
    /// inequality it is (the tendon slack).
    pub active: [bool; 3],
    /// The last Newton step per module (scaled lengths).
    step: Vec<[f64; 3]>,
    /// Held diagonals with a wrong-signed bound multiplier (set by `multipliers`).
    wrong: Vec<[bool; 3]>,
    pub kkt: f64,
    /// Largest residual of the active tendon rows, relative to the mean rest length.
    pub row_residual: f64,
    /// Largest active clearance off zero, relative to the mean rest length.
    pub contact_residual: f64,
    /// Scaled stationarity residual of the moving directions (with complementarity).
    moving_residual: f64,
    /// A module with an active contact off zero that its other constraints leave no step
    /// to meet (its gradient in their span): the working set is degenerate there.
    stuck: Option<usize>,
    /// Modules whose bounds let go once for a degenerate contact in this solve.
    unstuck: Vec<bool>,
    pub iterations: usize,
}

/// Fixed inputs of one fast solve.
pub(crate) struct Problem<'a> {
    pub modules: &'a [ModuleGeometry],
    pub tubes: &'a [TubeRest],
    pub stiff: &'a [[f64; 3]],
    pub lower: &'a [[f64; 3]],
    /// Branch guesses (warm shapes or rest shapes).
    pub guesses: &'a [ModuleShape],
    /// Whether `guesses` are warm shapes (else the rest shapes).
    pub warm: bool,
    /// Clearances under [`CONTACT_START`] at the start are active contacts (a warm start);
    /// otherwise a start with a clearance below zero is refused.
    pub contacts_at_start: bool,
    pub displacements: [f64; 3],
    pub kkt_tolerance: f64,
}

impl Problem<'_> {
    fn b_ref(&self) -> f64 {
        let total: f64 = self.modules.iter().map(|g| g.diagonal_rest_lengths().iter().sum::<f64>()).sum();
        total / (3.0 * self.modules.len() as f64)
    }

    /// The tendon rows' coefficients of module `m` (zero on slack sides).
    fn rows_of(&self, m: usize, active: &[bool; 3]) -> Vector3<f64> {
        let b_ini = self.modules[m].diagonal_rest_lengths();
        Vector3::from_fn(|i, _| if active[i] { b_ini[i] } else { 0.0 })
    }
}

impl NewtonWork {
    pub(crate) fn new(n: usize, tubes: &[TubeRest]) -> Self {
        NewtonWork {
            x: vec![[1.0; 3]; n],
            free: vec![[false; 3]; n],
            contact: vec![[false; 6]; n],
            mu: vec![[0.0; 6]; n],
            evals: tubes.iter().map(|t| t.rest).collect(),
            tube_hess: vec![Matrix3::zeros(); n],
            contact_hess: vec![[Matrix3::zeros(); 6]; n],
            bases: vec![Basis::EMPTY; n],
            blocks: vec![None; n],
            fresh: vec![false; n],
            tensions: [0.0; 3],
            active: [false; 3],
            step: vec![[0.0; 3]; n],
            wrong: vec![[false; 3]; n],
            kkt: f64::INFINITY,
            row_residual: f64::INFINITY,
            contact_residual: f64::INFINITY,
            moving_residual: f64::INFINITY,
            stuck: None,
            unstuck: vec![false; n],
            iterations: 0,
        }
    }

    fn eval_module(&mut self, p: &Problem<'_>, m: usize) -> Result<(), Reject> {
        let all_rest = self.x[m].iter().all(|x| *x == 1.0);
        if all_rest {
            // The rest shape: no tube angles, so only the SVJ slopes -4k.
            let k = &p.stiff[m];
            self.evals[m] = ModuleEval {
                grad: [-4.0 * k[0], -4.0 * k[1], -4.0 * k[2]],
                svj_d2: [acos_squared(1.0).2; 3],
                ..p.tubes[m].rest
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
                p.tubes[m].rest.predict(&b, 0.5)
            };
            self.evals[m] = evaluate_at::<true>(&p.modules[m], &p.tubes[m], &p.stiff[m], &self.x[m], &guess)
                .ok_or(Reject::Kinematics)?;
        }
        self.fresh[m] = true;
        Ok(())
    }

    /// Module `m`'s Hessian of the Lagrangian (scaled units) over its moving diagonals: the
    /// exact SVJ curvature, the tube part and the active contacts' curvature weighted by their
    /// multipliers.
    fn lagrangian_hessian(&self, p: &Problem<'_>, m: usize) -> Matrix3<f64> {
        let mut h = self.tube_hess[m];
        for i in 0..3 {
            if self.free[m][i] {
                h[(i, i)] += 2.0 * p.stiff[m][i] * self.evals[m].svj_d2[i];
            }
        }
        for k in 0..6 {
            if self.contact[m][k] && self.mu[m][k] > 0.0 {
                h -= self.contact_hess[m][k] * self.mu[m][k];
            }
        }
        h
    }

    /// Tube and contact curvature of module `m` by forward differences of the exact
    /// gradients along the diagonals in `along`.
    fn refresh_module(&mut self, p: &Problem<'_>, m: usize, along: [bool; 3]) -> Result<(), Reject> {
        self.tube_hess[m] = Matrix3::zeros();
        self.contact_hess[m] = [Matrix3::zeros(); 6];
        let has_contact = self.contact[m].iter().any(|c| *c);
        if p.modules[m].tube_stiffness() == 0.0 && !has_contact {
            return Ok(());
        }
        if self.x[m].iter().all(|x| *x == 1.0) {
            // At rest (no contact is possible there).
            for i in 0..3 {
                if along[i] {
                    self.tube_hess[m].set_column(i, &p.tubes[m].rest_hess.column(i));
                }
            }
            return Ok(());
        }
        let b_ini = p.modules[m].diagonal_rest_lengths();
        let k = &p.stiff[m];
        // The tube gradient here: the exact one without the (analytic) SVJ slopes.
        let tube_grad = [0, 1, 2].map(|r| self.evals[m].grad[r] - 2.0 * k[r] * acos_squared(self.x[m][r]).1);
        for i in 0..3 {
            if !along[i] {
                continue;
            }
            let mut xm = self.x[m];
            let h = FD_HESSIAN;
            xm[i] -= h;
            let guess = self.evals[m].predict(&[0, 1, 2].map(|r| xm[r] * b_ini[r]), 0.1);
            let e =
                evaluate_at::<true>(&p.modules[m], &p.tubes[m], &[0.0; 3], &xm, &guess).ok_or(Reject::Kinematics)?;
            for r in 0..3 {
                self.tube_hess[m][(r, i)] = (tube_grad[r] - e.grad[r]) / h;
            }
            for c in 0..6 {
                if self.contact[m][c] {
                    let col = (self.evals[m].clearance_grad[c] - e.clearance_grad[c]) / h;
                    self.contact_hess[m][c].set_column(i, &col);
                }
            }
        }
        let sym = |a: &Matrix3<f64>| {
            Matrix3::from_fn(|r, c| if along[r] && along[c] { 0.5 * (a[(r, c)] + a[(c, r)]) } else { 0.0 })
        };
        self.tube_hess[m] = sym(&self.tube_hess[m]);
        for c in 0..6 {
            if self.contact[m][c] {
                self.contact_hess[m][c] = sym(&self.contact_hess[m][c]);
            }
        }
        Ok(())
    }

    /// The curvature of every module for the present active set: along every moving diagonal
    /// of a module in contact; elsewhere along the diagonals the tendon rows do not pin (on a
    /// slack side, or sharing a taut side with another moving diagonal).
    fn refresh_hessians(&mut self, p: &Problem<'_>, active: &[bool; 3]) -> Result<(), Reject> {
        let n = p.modules.len();
        let mut count = [0usize; 3];
        for m in 0..n {
            for i in 0..3 {
                count[i] += usize::from(self.free[m][i]);
            }
        }
        for m in 0..n {
            let has_contact = self.contact[m].iter().any(|c| *c);
            let along = [0, 1, 2].map(|i| self.free[m][i] && (has_contact || !active[i] || count[i] >= 2));
            self.refresh_module(p, m, along)?;
        }
        Ok(())
    }

    /// Tensions by least squares on the reduced stationarity, then every module's bound and
    /// contact multipliers, and the scaled KKT residual in the SQP's scaling (stationarity of
    /// the moving directions, the sign of every multiplier of a held diagonal or a contact,
    /// complementarity of the tendon rows). Returns the constraint to let go of, if any.
    fn multipliers(&mut self, p: &Problem<'_>, active: &[bool; 3]) -> (f64, Option<Release>) {
        let n = p.modules.len();
        let mut f_scale: f64 = 0.0;
        for m in 0..n {
            for i in 0..3 {
                f_scale = f_scale.max(p.stiff[m][i]);
            }
            f_scale = f_scale.max(p.modules[m].tube_stiffness());
        }
        let b_ref = p.b_ref();
        let mut a = Matrix3::zeros();
        let mut rhs = Vector3::zeros();
        for m in 0..n {
            self.bases[m] = Basis::new(&self.free[m], &self.contact[m], &self.evals[m].clearance_grad);
            let z = &self.bases[m].z;
            let dz = Matrix3::from_diagonal(&p.rows_of(m, active)) * z;
            let zg = z.transpose() * Vector3::from(self.evals[m].grad);
            a += dz * dz.transpose();
            rhs -= dz * zg;
        }
        for i in 0..3 {
            if !active[i] || a[(i, i)] <= 1e-9 * b_ref * b_ref {
                for c in 0..3 {
                    a[(i, c)] = 0.0;
                    a[(c, i)] = 0.0;
                }
                a[(i, i)] = 1.0;
                rhs[i] = 0.0;
            }
        }
        let t = match a.cholesky() {
            Some(ch) => ch.solve(&rhs),
            // Tendon rows and contacts not independent: the least-norm tensions.
            None => a.pseudo_inverse(1e-12).map_or_else(|_| Vector3::zeros(), |pinv| pinv * rhs),
        };
        self.tensions = [t[0], t[1], t[2]];
        let mut g_scale: f64 = 1.0;
        let mut stat: f64 = 0.0;
        let mut moving: f64 = 0.0;
        let mut worst: Option<(Release, f64)> = None;
        let mut contact_residual: f64 = 0.0;
        let mut stuck = None;
        for m in 0..n {
            let d = p.rows_of(m, active);
            let g = Vector3::from(self.evals[m].grad);
            for i in 0..3 {
                g_scale = g_scale.max(g[i].abs() / f_scale);
            }
            let rho = g + d.component_mul(&t);
            let basis = &self.bases[m];
            let zr = basis.z.transpose() * rho;
            for c in 0..basis.dim() {
                moving = moving.max(zr[c].abs() / f_scale);
            }
            let coef = basis.coefficients(&rho);
            self.mu[m] = [0.0; 6];
            self.wrong[m] = [false; 3];
            for r in 0..basis.rank {
                let (release, wrong) = match basis.source[r] {
                    Row::Held(i) => {
                        // A straight diagonal that would shorten, or a folded one (at its
                        // lower bound) that would lengthen: a wrong-signed bound multiplier.
                        let w = coef[r] / f_scale;
                        let wrong = if self.x[m][i] >= 1.0 { w } else { -w };
                        // Held diagonals of a taut side with a wrong sign (all of them are
                        // freed together).
                        self.wrong[m][i] = active[i] && wrong > 0.1 * p.kkt_tolerance;
                        (Release::Held, wrong)
                    }
                    Row::Contact(k) => {
                        self.mu[m][k] = coef[r];
                        let force = coef[r] * self.evals[m].clearance_grad[k].norm() / f_scale;
                        (Release::Contact(m, k), -force)
                    }
                };
                if wrong > 0.0 {
                    stat = stat.max(wrong);
                    if worst.is_none_or(|(_, w)| wrong > w) {
                        worst = Some((release, wrong));
                    }
                }
            }
            for k in 0..6 {
                if self.contact[m][k] {
                    let off = self.evals[m].clearance[k].abs() / b_ref;
                    contact_residual = contact_residual.max(off);
                    if !basis.kept[k] && off >= 0.1 * ROW_TOLERANCE {
                        stuck = Some(m);
                    }
                }
            }
        }
        stat = stat.max(moving);
        // Active rows: primal residual and complementarity (as in the SQP's report).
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
        self.contact_residual = contact_residual;
        self.stuck = stuck;
        let kkt = (stat + comp) / g_scale;
        self.moving_residual = (moving + comp) / g_scale;
        let worst = worst.filter(|(_, w)| w / g_scale > 0.1 * p.kkt_tolerance).map(|(r, _)| r);
        (kkt, worst)
    }

    /// Runs the fast path from the diagonals already in `self.x` (the separable solution, or
    /// the warm start's). On success the evaluations, tensions and KKT residual are in `self`.
    pub(crate) fn solve(&mut self, p: &Problem<'_>) -> Result<(), Reject> {
        let n = p.modules.len();
        let mut active = [0, 1, 2].map(|i| p.displacements[i] > 0.0);
        self.active = active;
        for m in 0..n {
            for i in 0..3 {
                if p.contacts_at_start && self.x[m][i] >= 1.0 - 1e-9 {
                    // A warm start straight to the previous solver's tolerance.
                    self.x[m][i] = 1.0;
                }
                self.free[m][i] = self.x[m][i] < 1.0;
                if self.free[m][i] && self.x[m][i] <= p.lower[m][i] * (1.0 + 1e-12) {
                    // Folded as far as the facet allows: fixed at the lower bound.
                    self.x[m][i] = p.lower[m][i];
                    self.free[m][i] = false;
                }
            }
            self.contact[m] = [false; 6];
            self.mu[m] = [0.0; 6];
            self.fresh[m] = false;
        }
        for m in 0..n {
            self.eval_module(p, m)?;
            for k in 0..6 {
                let c = self.evals[m].clearance[k];
                if p.contacts_at_start && c < CONTACT_START {
                    self.contact[m][k] = true;
                } else if c < 0.0 {
                    return Err(Reject::PlateClearance);
                }
            }
        }
        self.iterations = 0;
        self.unstuck.fill(false);
        // A primal active-set method: a step adds the bounds and contacts it reaches; a
        // constraint is let go of only at a stationary point of the present set (letting go
        // of one whose multiplier is an estimate away from such a point cycled: the next step
        // ran straight back into it).
        for _ in 0..=MAX_ACTIVE_SET_CHANGES + 3 * n {
            self.free_for_rows(p, &active);
            self.refresh_hessians(p, &active)?;
            let mut converged = false;
            let mut last = f64::INFINITY;
            for inner in 0..MAX_NEWTON {
                // Stationarity of the moving directions only: the multipliers of the held
                // diagonals and the contacts are the outer loop's business.
                let (kkt, _) = self.multipliers(p, &active);
                self.kkt = kkt;
                if self.moving_residual < 1e-2 * p.kkt_tolerance
                    && self.row_residual < 0.1 * ROW_TOLERANCE
                    && self.contact_residual < 0.1 * ROW_TOLERANCE
                {
                    converged = true;
                    break;
                }
                if self.stuck.is_some() && self.moving_residual < 1e-2 * p.kkt_tolerance {
                    // No step meets the degenerate contact: change the set.
                    break;
                }
                // The curvature taken at the start of the set has gone stale where an
                // iteration gains less than a factor 10: take it again here.
                if inner > 0 && self.moving_residual > 0.1 * last {
                    self.refresh_hessians(p, &active)?;
                }
                last = self.moving_residual;
                self.iterations += 1;
                for st in &mut self.step {
                    *st = [0.0; 3];
                }
                self.newton_step(p, &active)?;
                if self.take_step(p)? {
                    break;
                }
            }
            if !converged {
                if let Some(m) = self.stuck {
                    // The bounds that pin the degenerate contact's module let go once (a
                    // bound and a contact reached in one step); if it stays degenerate,
                    // the fast path gives up at once instead of at its iteration limit.
                    if self.unstuck[m] {
                        return Err(Reject::NotConverged);
                    }
                    self.unstuck[m] = true;
                    self.free[m] = [true; 3];
                }
                // A bound or contact joined the set, or the iterations ran out: go on with
                // fresh curvature, or give up.
                if self.iterations >= MAX_NEWTON * 5 + 3 * n {
                    return Err(Reject::NotConverged);
                }
                continue;
            }
            let (kkt, worst) = self.multipliers(p, &active);
            self.kkt = kkt;
            match worst {
                Some(Release::Held) => {
                    // A straight diagonal pays less than the tension (or a folded one would
                    // gain by opening): let every such one move (one at a time needs a
                    // restart per diagonal near full reach).
                    for (free, wrong) in self.free.iter_mut().zip(&self.wrong) {
                        for k in 0..3 {
                            free[k] |= wrong[k];
                        }
                    }
                    continue;
                }
                Some(Release::Contact(m, k)) => {
                    // The plates pull each other: they part.
                    self.contact[m][k] = false;
                    continue;
                }
                None => {}
            }
            // A taut tendon that pushes goes slack: its row is let go of (for good in this
            // solve; the answer must still meet it as an inequality, which the caller checks).
            let pushing = (0..3)
                .filter(|&i| active[i] && self.tensions[i] < 0.0)
                .min_by(|&a, &b| self.tensions[a].total_cmp(&self.tensions[b]));
            if let Some(i) = pushing {
                active[i] = false;
                self.active = active;
                self.tensions[i] = 0.0;
                continue;
            }
            if kkt < p.kkt_tolerance && self.row_residual < ROW_TOLERANCE && self.contact_residual < ROW_TOLERANCE {
                return self.second_order(p, &active);
            }
        }
        Err(Reject::NotConverged)
    }

    /// A taut tendon whose row is not met needs a moving diagonal on its side (a warm start
    /// with every diagonal of that side held, pulled further): the straight one that yields
    /// first (the smallest marginal cost `-dE/db` of shortening), or, where the row is slack,
    /// the folded ones (the multipliers hold again those that must stay).
    fn free_for_rows(&mut self, p: &Problem<'_>, active: &[bool; 3]) {
        let n = p.modules.len();
        let b_ref = p.b_ref();
        for i in 0..3 {
            if !active[i] || (0..n).any(|m| self.free[m][i]) {
                continue;
            }
            let mut slack = -p.displacements[i];
            for m in 0..n {
                let b_ini = p.modules[m].diagonal_rest_lengths()[i];
                slack += b_ini * (1.0 - self.x[m][i]);
            }
            if slack.abs() <= 0.1 * ROW_TOLERANCE * b_ref {
                continue;
            }
            if slack < 0.0 {
                let cheapest = (0..n).filter(|m| self.x[*m][i] >= 1.0).min_by(|a, b| {
                    let cost = |m: usize| -self.evals[m].grad[i] / p.modules[m].diagonal_rest_lengths()[i];
                    cost(*a).total_cmp(&cost(*b))
                });
                if let Some(m) = cheapest {
                    self.free[m][i] = true;
                }
            } else {
                for m in 0..n {
                    self.free[m][i] |= self.x[m][i] < 1.0;
                }
            }
        }
    }

    /// The longest step along the Newton direction (up to the full one) that keeps every
    /// moving diagonal inside its bounds and every free clearance, linearised, non-negative.
    /// The tendon rows are linear and the direction meets them, so a shortened step keeps
    /// them met (clipping each diagonal to its bound instead broke the rows and could cycle
    /// with many facets folded). A bound reached holds its diagonal, a clearance reached (or
    /// passed through the curvature) becomes a contact: returns whether the set changed.
    fn take_step(&mut self, p: &Problem<'_>) -> Result<bool, Reject> {
        let n = p.modules.len();
        let mut alpha: f64 = 1.0;
        for m in 0..n {
            let st = Vector3::from(self.step[m]);
            for i in 0..3 {
                if !self.free[m][i] {
                    continue;
                }
                let (x, dx) = (self.x[m][i], st[i]);
                if x + dx > 1.0 && dx > 0.0 {
                    alpha = alpha.min((1.0 - x) / dx);
                } else if x + dx < p.lower[m][i] && dx < 0.0 {
                    alpha = alpha.min((p.lower[m][i] - x) / dx);
                }
            }
            for k in 0..6 {
                if self.contact[m][k] {
                    continue;
                }
                let c = self.evals[m].clearance[k];
                let slope = self.evals[m].clearance_grad[k].dot(&st);
                if slope < 0.0 && c + slope < 0.0 {
                    alpha = alpha.min(c.max(0.0) / -slope);
                }
            }
        }
        let alpha = alpha.max(0.0);
        let mut changed_set = false;
        for m in 0..n {
            let st = Vector3::from(self.step[m]);
            if st == Vector3::zeros() {
                continue;
            }
            for i in 0..3 {
                if !self.free[m][i] {
                    continue;
                }
                let dx = st[i];
                self.x[m][i] += alpha * dx;
                if alpha < 1.0 {
                    let to_upper = dx > 0.0 && self.x[m][i] >= 1.0 - 1e-14;
                    let to_lower = dx < 0.0 && self.x[m][i] <= p.lower[m][i] + 1e-14;
                    if to_upper || to_lower {
                        self.x[m][i] = if to_upper { 1.0 } else { p.lower[m][i] };
                        self.free[m][i] = false;
                        changed_set = true;
                    }
                }
            }
            // The clearances the ratio test stopped at (linearised), before re-evaluating.
            let mut reached = [false; 6];
            if alpha < 1.0 {
                for k in 0..6 {
                    let slope = self.evals[m].clearance_grad[k].dot(&st);
                    reached[k] =
                        !self.contact[m][k] && slope < 0.0 && self.evals[m].clearance[k] + alpha * slope <= 1e-15;
                }
            }
            self.eval_module(p, m)?;
            for k in 0..6 {
                if !self.contact[m][k] && (reached[k] || self.evals[m].clearance[k] < 0.0) {
                    self.contact[m][k] = true;
                    changed_set = true;
                }
            }
        }
        Ok(changed_set)
    }

    /// One Newton step on the equality-constrained quadratic model (active tendon rows and
    /// contacts as equalities, held diagonals fixed): per module along the null space of its
    /// constraints plus the step that zeroes its active clearances, the tendon rows by a
    /// Schur complement.
    ///
    /// Where the model does not have the inertia of a minimum (away from the answer, the
    /// working set can have negative curvature the answer does not), the reduced blocks are
    /// shifted by `delta I`, `delta` growing tenfold from 1e-6 of the stiffness scale, until
    /// it does (an inertia correction, as interior-point codes make it): a damped step
    /// towards the same point. The certificate at the answer takes no shift.
    fn newton_step(&mut self, p: &Problem<'_>, active: &[bool; 3]) -> Result<(), Reject> {
        let n = p.modules.len();
        let scale = p.stiff.iter().flatten().fold(p.modules[0].tube_stiffness(), |a, k| a.max(*k));
        let mut shift = 0.0;
        let (schur, rhs) = loop {
            match self.schur(p, active, shift) {
                Ok(s) => break s,
                Err(Reject::Indefinite) if shift < 1e2 * scale => {
                    shift = if shift == 0.0 { 1e-6 * scale } else { 10.0 * shift };
                }
                Err(e) => return Err(e),
            }
        };
        let lambda = schur.try_inverse().ok_or(Reject::Indefinite)? * rhs;
        for m in 0..n {
            let Some((rinv, dz, gr, pp)) = self.blocks[m] else { continue };
            let y = -(rinv * (gr + dz.transpose() * lambda));
            let dx = pp + self.bases[m].z * y;
            for i in 0..3 {
                if self.free[m][i] {
                    self.step[m][i] = dx[i];
                }
            }
        }
        Ok(())
    }

    /// Every module's reduced Newton data (into `self.blocks`), the tendon rows' Schur
    /// complement `S = sum D Z R^-1 Z' D'` (identity on the rows that are slack or have no
    /// moving diagonal) and its right-hand side. Checks the second-order condition of the
    /// equality-constrained model: its KKT matrix has the inertia of a minimum, that is
    /// `S` has exactly as many negative eigenvalues as the reduced blocks together
    /// (Haynsworth's inertia additivity); a module's block alone may be indefinite where the
    /// tendon rows keep it from moving along the bad direction.
    /// `shift` is added to the reduced blocks' diagonal (see [`Self::newton_step`]).
    fn schur(
        &mut self,
        p: &Problem<'_>,
        active: &[bool; 3],
        shift: f64,
    ) -> Result<(Matrix3<f64>, Vector3<f64>), Reject> {
        let n = p.modules.len();
        // Residual of the active rows: limit - used (in metres).
        let mut resid = Vector3::zeros();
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
        let mut rhs = -resid;
        let mut negative = 0;
        for m in 0..n {
            let block = self.block(p, m, active, shift)?;
            self.blocks[m] = block.map(|(b, _)| b);
            let Some(((rinv, dz, gr, pp), neg)) = block else { continue };
            negative += neg;
            schur += dz * rinv * dz.transpose();
            rhs += p.rows_of(m, active).component_mul(&pp) - dz * (rinv * gr);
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
        if negative > 0 {
            let (_, neg) = inverse_with_inertia(&schur).ok_or(Reject::Indefinite)?;
            if neg != negative {
                return Err(Reject::Indefinite);
            }
        }
        Ok((schur, rhs))
    }

    /// Module `m`'s reduced Newton data; `None` when nothing moves in the module.
    /// Also returns how many negative eigenvalues the reduced block has.
    fn block(
        &self,
        p: &Problem<'_>,
        m: usize,
        active: &[bool; 3],
        shift: f64,
    ) -> Result<Option<(Block, usize)>, Reject> {
        if !self.free[m].iter().any(|f| *f) {
            return Ok(None);
        }
        let basis = &self.bases[m];
        let clearance = &self.evals[m].clearance;
        let pp = basis.particular(|row| match row {
            Row::Held(_) => 0.0,
            Row::Contact(k) => -clearance[k],
        });
        let h = self.lagrangian_hessian(p, m);
        let z = &basis.z;
        let mut reduced = basis.reduced(&h);
        for c in 0..basis.dim() {
            reduced[(c, c)] += shift;
        }
        let (rinv, negative) = inverse_with_inertia(&reduced).ok_or(Reject::Indefinite)?;
        let gr = z.transpose() * (Vector3::from(self.evals[m].grad) + h * pp);
        let dz = Matrix3::from_diagonal(&p.rows_of(m, active)) * z;
        Ok(Some(((rinv, dz, gr, pp), negative)))
    }

    /// The second-order condition at the answer (see [`Self::schur`]), with the curvature of
    /// a module in contact taken again there (its contacts' multipliers weigh in).
    fn second_order(&mut self, p: &Problem<'_>, active: &[bool; 3]) -> Result<(), Reject> {
        for m in 0..p.modules.len() {
            if self.contact[m].iter().any(|c| *c) {
                let along = self.free[m];
                self.refresh_module(p, m, along)?;
            }
        }
        self.schur(p, active, 0.0).map(|_| ())
    }
}

/// The inverse of a symmetric 3x3 matrix and its number of negative eigenvalues (Cholesky
/// where it is positive definite, else an eigendecomposition); `None` when it is nearly
/// singular.
fn inverse_with_inertia(a: &Matrix3<f64>) -> Option<(Matrix3<f64>, usize)> {
    if let Some(ch) = a.cholesky() {
        return Some((ch.inverse(), 0));
    }
    let eig = a.symmetric_eigen();
    let top = eig.eigenvalues.amax();
    if eig.eigenvalues.iter().any(|l| l.abs() <= 1e-12 * top) {
        return None;
    }
    let inv =
        eig.eigenvectors * Matrix3::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l)) * eig.eigenvectors.transpose();
    Some((inv, eig.eigenvalues.iter().filter(|l| **l < 0.0).count()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Chirality, ModuleGeometrySpec, TopFrame};
    use reconf_units::M_PER_MM;

    #[test]
    fn clearance_gradients_match_finite_differences() {
        for ch in [Chirality::Cw, Chirality::Ccw] {
            let g = ModuleGeometry::table21(ch);
            let rest = TubeRest::new(&g);
            let b_ini = g.diagonal_rest_lengths()[0];
            for b in [[45.0, 50.0, 40.0], [52.0, 3.0, 48.0], [20.0, 21.0, 22.0], [2.0, 30.0, 6.0]] {
                let x = b.map(|v| v * M_PER_MM / b_ini);
                let shape = g.track_shape(&b.map(|v| v * M_PER_MM), &g.rest_shape()).expect("shape");
                let e = evaluate_at::<true>(&g, &rest, &[1.0; 3], &x, &shape).expect("eval");
                let direct = g.plate_clearances(&e.shape);
                for k in 0..6 {
                    assert!((direct[k] - e.clearance[k]).abs() < 1e-14, "{ch:?} {b:?} {k}");
                }
                for i in 0..3 {
                    let h = 1e-6;
                    let (mut bp, mut bm) = (e.shape.diagonals, e.shape.diagonals);
                    bp[i] += h * b_ini;
                    bm[i] -= h * b_ini;
                    let cp = g.plate_clearances(&g.try_shape(&bp, &e.shape).expect("p"));
                    let cm = g.plate_clearances(&g.try_shape(&bm, &e.shape).expect("m"));
                    for k in 0..6 {
                        let fd = (cp[k] - cm[k]) / (2.0 * h);
                        let an = e.clearance_grad[k][i];
                        assert!((fd - an).abs() < 1e-7 * b_ini, "{ch:?} {b:?} clearance {k} along {i}: {fd} vs {an}");
                    }
                }
            }
        }
    }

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
                let x = b.map(|v| v * M_PER_MM / b_ini);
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
