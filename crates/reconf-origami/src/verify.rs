//! An independent check of a three-tendon solution ([`ThreeTendonSolver::verify`]): the
//! first- and second-order optimality conditions of Eq. 4.12 for the problem it solved (the
//! achieved displacements), with every derivative taken by finite differences through the
//! kinematics (none of the solvers' own derivatives).
//!
//! * First order, a module with its plates clear: each diagonal's marginal energy against its
//!   tendon's tension, one-sided at a bound (a straight diagonal must cost at least the tension
//!   to shorten, a folded one must not pay more than it to lengthen).
//! * First order, a module in plate contact: the residual `dE/db + T` must lie in the cone of
//!   the active constraints' normals (the clearances' gradients with non-negative contact
//!   multipliers, the bounds with their signs); its distance from that cone (a non-negative
//!   least-squares fit, by enumerating the at most three normals a fit in three dimensions
//!   needs) is the stationarity violation. The fit gives the contact multipliers.
//! * Second order: the Hessian of the Lagrangian (SVJs analytic, tubes and the contacts'
//!   curvature by second differences) reduced to the directions the active constraints leave
//!   free: the moving diagonals, in contact the null space of the held diagonals and the
//!   contacts that press (positive multiplier), and across the modules the null space of the
//!   taut tendons' rows. Its smallest eigenvalue must not be negative.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::Serialize;

use crate::energy::{acos_squared, module_energy, tube_energy};
use crate::error::{OrigamiError, Result};
use crate::three::{CONTACT_DISTANCE, SLACK_TENSION, ThreeTendonSolution, ThreeTendonSolver};

/// Result of [`ThreeTendonSolver::verify`]: residuals relative to the force scale
/// (`max(4 k / b_ini, tensions)`) and the rest lengths.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct KktCheck {
    /// Largest violation of stationarity (a moving diagonal's marginal energy against its
    /// tendon's tension; a straight or folded one's bound multiplier of the wrong sign; in
    /// contact, the distance from the cone of the active constraints' normals).
    pub stationarity: f64,
    /// Largest violation of a tendon row, a bound or a plate clearance.
    pub feasibility: f64,
    /// A taut tendon off its row, or a negative tension.
    pub complementarity: f64,
    /// Modules in plate contact (their stationarity is tested with contact multipliers).
    pub contact_modules: usize,
    /// Second-order condition: minus the smallest eigenvalue of the reduced Hessian of the
    /// Lagrangian, relative to the force scale per mean rest length, where it is negative;
    /// zero at a strict local minimum.
    pub second_order: f64,
    /// Where the largest stationarity violation is: (module, diagonal), 0-based.
    pub worst: Option<(usize, usize)>,
}

impl KktCheck {
    fn note(&mut self, violation: f64, module: usize, diagonal: usize) {
        if violation > self.stationarity {
            self.stationarity = violation;
            self.worst = Some((module, diagonal));
        }
    }
}

/// How a diagonal sits in the check: within the stencil of a bound (or within the
/// interior-point solver's distance from it, 1e-6 of a rest length) it is held there.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Seat {
    Straight,
    Folded,
    Moving,
}

/// The second-difference step of the curvature, as a fraction of the rest length.
const CURVATURE_STEP: f64 = 1e-4;

impl ThreeTendonSolver {
    /// An independent check of `sol`'s optimality for the problem it solved (see the
    /// [module docs](crate::verify)).
    pub fn verify(&self, stiffness: &[f64], sol: &ThreeTendonSolution) -> Result<KktCheck> {
        let modules = self.modules();
        let n = modules.len();
        if stiffness.len() != 3 * n || sol.shapes.len() != n {
            return Err(OrigamiError::WrongLength { name: "stiffness", got: stiffness.len(), expected: 3 * n });
        }
        let lower = self.lower_bounds();
        let k_of = |m: usize| [stiffness[3 * m], stiffness[3 * m + 1], stiffness[3 * m + 2]];
        let energy_of = |m: usize, b: &[f64; 3]| -> Result<f64> {
            let shape = modules[m].try_shape(b, &sol.shapes[m])?;
            Ok(module_energy(&modules[m], &k_of(m), &shape))
        };
        let mut check = KktCheck::default();
        let scale = (0..n)
            .flat_map(|m| (0..3).map(move |i| (m, i)))
            .map(|(m, i)| 4.0 * stiffness[3 * m + i] / modules[m].diagonal_rest_lengths()[i])
            .fold(0.0_f64, f64::max)
            .max(sol.tensions.iter().fold(0.0_f64, |a, t| a.max(*t)));
        for side in 0..3 {
            let rest: f64 = modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum();
            let used: f64 = sol.shapes.iter().map(|s| s.diagonals[side]).sum();
            let limit = rest - sol.achieved[side];
            let b_ref = rest / n as f64;
            check.feasibility = check.feasibility.max((used - limit).max(0.0) / b_ref);
            if sol.tensions[side] < 0.0 {
                check.complementarity = check.complementarity.max(-sol.tensions[side] / scale);
            }
            if sol.tensions[side] > SLACK_TENSION {
                check.complementarity = check.complementarity.max((limit - used).abs() / b_ref);
            }
        }
        // Per module, for the second-order test: the seats and the contacts' multipliers.
        let mut seats = vec![[Seat::Moving; 3]; n];
        let mut pressing: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        for (m, g) in modules.iter().enumerate() {
            let shape = &sol.shapes[m];
            let clearances = g.plate_clearances(shape);
            let clear = clearances.iter().fold(f64::INFINITY, |a, c| a.min(*c));
            let b_ini = g.diagonal_rest_lengths();
            check.feasibility = check.feasibility.max((-clear).max(0.0) / b_ini[0]);
            let h = 1e-7 * b_ini[0];
            for i in 0..3 {
                let lo = lower[m][i] * b_ini[i];
                let b = shape.diagonals[i];
                check.feasibility = check.feasibility.max(((lo - b).max(0.0) + (b - b_ini[i]).max(0.0)) / b_ini[i]);
                let band = (2.0 * h).max(1e-6 * b_ini[i]);
                seats[m][i] = if b + band >= b_ini[i] {
                    Seat::Straight
                } else if b - band <= lo {
                    Seat::Folded
                } else {
                    Seat::Moving
                };
            }
            let base = energy_of(m, &shape.diagonals)?;
            // The energy's slope along each diagonal: one-sided at a bound (the SVJ energy
            // is flat beyond the rest length), central elsewhere.
            let mut slope = [0.0; 3];
            for i in 0..3 {
                let (mut plus, mut minus) = (shape.diagonals, shape.diagonals);
                plus[i] += h;
                minus[i] -= h;
                slope[i] = match seats[m][i] {
                    Seat::Straight => (base - energy_of(m, &minus)?) / h,
                    Seat::Folded => (energy_of(m, &plus)? - base) / h,
                    Seat::Moving => (energy_of(m, &plus)? - energy_of(m, &minus)?) / (2.0 * h),
                };
            }
            if clear >= CONTACT_DISTANCE {
                for i in 0..3 {
                    let r = slope[i] + sol.tensions[i];
                    let violation = match seats[m][i] {
                        // Straight: shortening must cost at least the tension.
                        Seat::Straight => r.max(0.0),
                        // Folded: lengthening must not pay more than the tension.
                        Seat::Folded => (-r).max(0.0),
                        Seat::Moving => r.abs(),
                    };
                    check.note(violation / scale, m, i);
                }
                continue;
            }
            check.contact_modules += 1;
            // The clearances' gradients by central differences.
            let mut cgrad = [Vector3::zeros(); 6];
            for i in 0..3 {
                let (mut plus, mut minus) = (shape.diagonals, shape.diagonals);
                plus[i] += h;
                minus[i] -= h;
                let cp = g.plate_clearances(&g.try_shape(&plus, shape)?);
                let cm = g.plate_clearances(&g.try_shape(&minus, shape)?);
                for c in 0..6 {
                    cgrad[c][i] = (cp[c] - cm[c]) / (2.0 * h);
                }
            }
            // Normals with non-negative multipliers: the contacts' gradients, minus a
            // straight diagonal's axis, plus a folded one's.
            let mut normals: Vec<(Vector3<f64>, Option<usize>)> = Vec::new();
            for c in 0..6 {
                if clearances[c] < CONTACT_DISTANCE {
                    normals.push((cgrad[c], Some(c)));
                }
            }
            for i in 0..3 {
                match seats[m][i] {
                    Seat::Straight => normals.push((-Vector3::ith(i, 1.0), None)),
                    Seat::Folded => normals.push((Vector3::ith(i, 1.0), None)),
                    Seat::Moving => {}
                }
            }
            let residual = Vector3::from_fn(|i, _| slope[i] + sol.tensions[i]);
            let (distance, coef, used) = cone_fit(&residual, &normals);
            let worst_axis = (0..3).max_by(|a, b| slope[*a].abs().total_cmp(&slope[*b].abs())).unwrap_or(0);
            check.note(distance / scale, m, worst_axis);
            for (j, (_, contact)) in normals.iter().enumerate() {
                if let Some(c) = contact
                    && used[j]
                    && coef[j] > 1e-9 * scale
                {
                    pressing[m].push((*c, coef[j]));
                }
            }
        }
        check.second_order = self.second_order(stiffness, sol, &seats, &pressing, scale)?;
        Ok(check)
    }

    /// Minus the smallest eigenvalue of the reduced Hessian of the Lagrangian (zero when it
    /// is positive semidefinite), relative to `scale` per mean rest length.
    fn second_order(
        &self,
        stiffness: &[f64],
        sol: &ThreeTendonSolution,
        seats: &[[Seat; 3]],
        pressing: &[Vec<(usize, f64)>],
        scale: f64,
    ) -> Result<f64> {
        let modules = self.modules();
        let n = modules.len();
        // Per module: a basis of the free directions and the Hessian on it.
        let mut bases: Vec<DMatrix<f64>> = Vec::with_capacity(n);
        let mut hessians: Vec<DMatrix<f64>> = Vec::with_capacity(n);
        for (m, g) in modules.iter().enumerate() {
            let shape = &sol.shapes[m];
            let b_ini = g.diagonal_rest_lengths();
            // The moving diagonals (a held one is not among the free coordinates at all).
            let free: Vec<usize> = (0..3).filter(|i| seats[m][*i] == Seat::Moving).collect();
            let h = CURVATURE_STEP * b_ini[0];
            let at = |di: Option<(usize, f64)>, dj: Option<(usize, f64)>| -> Result<(f64, [f64; 6])> {
                let mut b = shape.diagonals;
                for (i, s) in [di, dj].into_iter().flatten() {
                    b[i] += s * h;
                }
                let s = g.try_shape(&b, shape)?;
                Ok((tube_energy(g, &s), g.plate_clearances(&s)))
            };
            // Second differences of the tube energy and of the clearances pressing.
            let lagrangian = |v: &(f64, [f64; 6])| v.0 - pressing[m].iter().map(|(c, mu)| mu * v.1[*c]).sum::<f64>();
            let mut hess = Matrix3::zeros();
            let centre = lagrangian(&at(None, None)?);
            for &i in &free {
                let plus = lagrangian(&at(Some((i, 1.0)), None)?);
                let minus = lagrangian(&at(Some((i, -1.0)), None)?);
                let (_, _, d2) = acos_squared(shape.diagonals[i] / b_ini[i]);
                hess[(i, i)] =
                    (plus - 2.0 * centre + minus) / (h * h) + 2.0 * stiffness[3 * m + i] * d2 / (b_ini[i] * b_ini[i]);
                for &j in free.iter().filter(|j| **j > i) {
                    let pp = lagrangian(&at(Some((i, 1.0)), Some((j, 1.0)))?);
                    let pm = lagrangian(&at(Some((i, 1.0)), Some((j, -1.0)))?);
                    let mp = lagrangian(&at(Some((i, -1.0)), Some((j, 1.0)))?);
                    let mm = lagrangian(&at(Some((i, -1.0)), Some((j, -1.0)))?);
                    let v = (pp - pm - mp + mm) / (4.0 * h * h);
                    hess[(i, j)] = v;
                    hess[(j, i)] = v;
                }
            }
            // The free coordinates, then the null space of the pressing contacts on them.
            let mut basis = DMatrix::<f64>::zeros(3, free.len());
            for (c, &i) in free.iter().enumerate() {
                basis[(i, c)] = 1.0;
            }
            if !pressing[m].is_empty() && !free.is_empty() {
                let hc = 1e-7 * b_ini[0];
                let mut rows = DMatrix::<f64>::zeros(pressing[m].len(), free.len());
                for (c, &i) in free.iter().enumerate() {
                    let (mut plus, mut minus) = (shape.diagonals, shape.diagonals);
                    plus[i] += hc;
                    minus[i] -= hc;
                    let cp = g.plate_clearances(&g.try_shape(&plus, shape)?);
                    let cm = g.plate_clearances(&g.try_shape(&minus, shape)?);
                    for (r, (k, _)) in pressing[m].iter().enumerate() {
                        rows[(r, c)] = (cp[*k] - cm[*k]) / (2.0 * hc);
                    }
                }
                basis = &basis * null_space(&rows);
            }
            hessians.push(basis.transpose() * DMatrix::from_fn(3, 3, |r, c| hess[(r, c)]) * &basis);
            bases.push(basis);
        }
        let q: usize = bases.iter().map(|b| b.ncols()).sum();
        if q == 0 {
            return Ok(0.0);
        }
        // The chain: block-diagonal Hessian, and the taut tendons' rows on the free directions.
        let mut h = DMatrix::<f64>::zeros(q, q);
        let taut: Vec<usize> = (0..3).filter(|i| sol.achieved[*i] > 0.0 && sol.tensions[*i] > SLACK_TENSION).collect();
        let mut rows = DMatrix::<f64>::zeros(taut.len(), q);
        let mut offset = 0;
        for (b, hm) in bases.iter().zip(&hessians) {
            let k = b.ncols();
            h.view_mut((offset, offset), (k, k)).copy_from(hm);
            for (r, side) in taut.iter().enumerate() {
                for c in 0..k {
                    rows[(r, offset + c)] = b[(*side, c)];
                }
            }
            offset += k;
        }
        let z = if taut.is_empty() { DMatrix::identity(q, q) } else { null_space(&rows) };
        if z.ncols() == 0 {
            return Ok(0.0);
        }
        let reduced = z.transpose() * h * &z;
        let reduced = (&reduced + reduced.transpose()) * 0.5;
        let smallest = reduced.symmetric_eigen().eigenvalues.iter().fold(f64::INFINITY, |a, v| a.min(*v));
        let b_ref =
            modules.iter().map(|g| g.diagonal_rest_lengths().iter().sum::<f64>()).sum::<f64>() / (3.0 * n as f64);
        Ok((-smallest).max(0.0) * b_ref / scale)
    }
}

/// An orthonormal basis (columns) of the null space of `rows` (`r x k`).
fn null_space(rows: &DMatrix<f64>) -> DMatrix<f64> {
    let k = rows.ncols();
    if rows.nrows() == 0 {
        return DMatrix::identity(k, k);
    }
    // The right singular vectors of the zero singular values: pad to a square matrix so the
    // SVD returns all of them.
    let mut square = DMatrix::<f64>::zeros(k.max(rows.nrows()), k);
    square.view_mut((0, 0), (rows.nrows(), k)).copy_from(rows);
    let svd = square.svd(false, true);
    let (Some(vt), values) = (svd.v_t, svd.singular_values) else {
        return DMatrix::identity(k, k);
    };
    let top = values.iter().fold(0.0_f64, |a, v| a.max(*v));
    let keep: Vec<usize> = (0..values.len()).filter(|j| values[*j] <= 1e-9 * top.max(1e-300)).collect();
    DMatrix::from_fn(k, keep.len(), |r, c| vt[(keep[c], r)])
}

/// The distance of `v` from the cone of `normals` (non-negative combinations), the
/// coefficients of the nearest point and which normals it uses: the best least-squares fit
/// with non-negative coefficients over every set of at most three normals.
fn cone_fit(v: &Vector3<f64>, normals: &[(Vector3<f64>, Option<usize>)]) -> (f64, Vec<f64>, Vec<bool>) {
    let k = normals.len();
    let mut best = (v.norm(), vec![0.0; k], vec![false; k]);
    let mut subset = Vec::with_capacity(3);
    for mask in 1u32..(1u32 << k) {
        if mask.count_ones() > 3 {
            continue;
        }
        subset.clear();
        subset.extend((0..k).filter(|j| mask & (1 << j) != 0));
        let a = DMatrix::from_fn(3, subset.len(), |r, c| normals[subset[c]].0[r]);
        let Ok(coef) = a.clone().svd(true, true).solve(&DVector::from_column_slice(v.as_slice()), 1e-12) else {
            continue;
        };
        if coef.iter().any(|c| *c < 0.0) {
            continue;
        }
        let distance = (DVector::from_column_slice(v.as_slice()) - a * &coef).norm();
        if distance < best.0 {
            let mut full = vec![0.0; k];
            let mut used = vec![false; k];
            for (c, j) in subset.iter().enumerate() {
                full[*j] = coef[c];
                used[*j] = true;
            }
            best = (distance, full, used);
        }
    }
    best
}
