//! Sensitivities of a three-tendon equilibrium to the design and the command:
//! `d(diagonals, end effector, plate poses, tensions) / d(S, D)`.
//!
//! At a solution the moving diagonals `x_F` (between their bounds) and the tensions `T_A` of
//! the taut tendons satisfy the KKT conditions of Eq. 4.12,
//! `g_F(x; S) + D_A' T_A = 0` and `D_A x_F = b_A(D)`, with the straight and folded diagonals held
//! at their bounds and the slack tendons at zero tension. By the implicit function theorem
//! `[H D_A'; D_A 0] [dx_F; dT_A] = -[dg_F/dp; -db_A/dp]` for every parameter `p`. `H` is the
//! exact Hessian of Eq. 2.10 over the moving diagonals (the SVJ part analytic, the tube part
//! by central differences of the exact gradient); `dg/dS` is the SVJ term's own derivative
//! (`2 acos^2(x)'`); the rows move one-for-one with `D`. This is exact for the active set of
//! the solution, that is for changes that keep it (one-sided at a point where a bound or a
//! tendon is about to engage or let go). The pose outputs follow from `dB` through the
//! forward kinematics by central differences (relative error below 1e-8).
//!
//! Plate contacts are not handled here: at a contact the result is an error.

use nalgebra::{DMatrix, Rotation3, Vector3};

use crate::chain::compose_chain;
use crate::energy::acos_squared;
use crate::error::{OrigamiError, Result};
use crate::newton::evaluate;
use crate::three::{CONTACT_DISTANCE, SLACK_TENSION, ThreeTendonSolution, ThreeTendonSolver};

/// Jacobians of an equilibrium with respect to the parameters `p = (S, D)`: the 3N
/// stiffnesses (N·m/rad) first, then the 3 tendon displacements (m). Every matrix is stored
/// row-major with `n_params = 3N + 3` columns; units are SI per SI (m per N·m/rad, m per m,
/// rad per ..., N per ...).
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivity {
    /// Number of columns, `3N + 3`.
    pub n_params: usize,
    /// `dB/dp`, `3N x n_params`.
    pub diagonals: Vec<f64>,
    /// `d(end effector)/dp`, `3 x n_params`.
    pub end_effector: Vec<f64>,
    /// `d(top plate position of module j)/dp`, `N x 3 x n_params` (base frame).
    pub plate_positions: Vec<f64>,
    /// Rotation of each module's top plate per unit parameter, as a rotation vector in the
    /// base frame, `N x 3 x n_params`.
    pub plate_rotations: Vec<f64>,
    /// `dT/dp`, `3 x n_params`; the rows of tendons without a moving diagonal on their side
    /// are zero (their tension is carried by the bounds, not set by the equilibrium).
    pub tensions: Vec<f64>,
    /// Per diagonal: moving (`true`) or held at a bound.
    pub moving: Vec<bool>,
    /// Per tendon: taut with its tension set by the equilibrium.
    pub taut: [bool; 3],
}

/// Relative step of the central differences (tube Hessian, kinematic map).
const FD_STEP: f64 = 1e-6;

impl ThreeTendonSolver {
    /// The sensitivities of `sol` (a solution of this solver for `stiffness`, N·m/rad); see
    /// the [module docs](crate::sensitivity).
    pub fn sensitivity(&self, stiffness: &[f64], sol: &ThreeTendonSolution) -> Result<Sensitivity> {
        let modules = self.modules();
        let n = modules.len();
        if stiffness.len() != 3 * n || sol.shapes().len() != n {
            return Err(OrigamiError::WrongLength { name: "stiffness", got: stiffness.len(), expected: 3 * n });
        }
        let shapes = sol.shapes();
        for (m, (g, s)) in modules.iter().zip(shapes).enumerate() {
            let c = g.plate_clearances(s).iter().fold(f64::INFINITY, |a, v| a.min(*v));
            if c < CONTACT_DISTANCE {
                return Err(OrigamiError::InvalidInput {
                    name: "solution",
                    value: (m + 1) as f64,
                    reason: "sensitivities are not defined at a plate contact (this module's plates touch)",
                });
            }
        }
        let lower = self.lower_bounds();
        let n_params = 3 * n + 3;
        // Scaled diagonals and the active set.
        let x: Vec<[f64; 3]> = (0..n)
            .map(|m| {
                let b_ini = modules[m].diagonal_rest_lengths();
                [0, 1, 2].map(|i| shapes[m].diagonals[i] / b_ini[i])
            })
            .collect();
        let mut index = vec![[None; 3]; n];
        let mut moving = vec![false; 3 * n];
        let mut n_free = 0;
        for m in 0..n {
            for i in 0..3 {
                let xi = x[m][i];
                if xi < 1.0 - 1e-6 && xi > lower[m][i] + 1e-6 {
                    index[m][i] = Some(n_free);
                    moving[3 * m + i] = true;
                    n_free += 1;
                }
            }
        }
        let scale = stiffness.iter().fold(0.0_f64, |a, s| a.max(*s)).max(1e-300);
        let mut taut = [false; 3];
        for i in 0..3 {
            let has_free = (0..n).any(|m| index[m][i].is_some());
            taut[i] = sol.achieved[i] > 0.0 && sol.tensions[i] > SLACK_TENSION * scale && has_free;
        }
        let rows: Vec<usize> = (0..3).filter(|i| taut[*i]).collect();
        let dim = n_free + rows.len();
        let mut kkt = DMatrix::<f64>::zeros(dim, dim);
        let mut rhs = DMatrix::<f64>::zeros(dim, n_params);
        for m in 0..n {
            let g = &modules[m];
            let b_ini = g.diagonal_rest_lengths();
            let k = [stiffness[3 * m], stiffness[3 * m + 1], stiffness[3 * m + 2]];
            // SVJ part (analytic) and dg/dS.
            for i in 0..3 {
                let Some(r) = index[m][i] else { continue };
                let (_, d1, d2) = acos_squared(x[m][i]);
                kkt[(r, r)] += 2.0 * k[i] * d2;
                rhs[(r, 3 * m + i)] = -2.0 * d1;
            }
            // Tube part: central differences of the exact tube gradient.
            if g.tube_stiffness() > 0.0 {
                let tubes = self.tube_rest(m);
                for c in 0..3 {
                    let Some(col) = index[m][c] else { continue };
                    let (mut xp, mut xm) = (x[m], x[m]);
                    xp[c] += FD_STEP;
                    xm[c] -= FD_STEP;
                    let fail = || OrigamiError::NoPose {
                        diagonals_mm: shapes[m].diagonals.map(|b| b * 1e3),
                        residual: f64::NAN,
                        iterations: 0,
                    };
                    let ep = evaluate(g, tubes, &[0.0; 3], &xp, &shapes[m]).ok_or_else(fail)?;
                    let em = evaluate(g, tubes, &[0.0; 3], &xm, &shapes[m]).ok_or_else(fail)?;
                    for r in 0..3 {
                        if let Some(row) = index[m][r] {
                            kkt[(row, col)] += 0.5 * (ep.grad[r] - em.grad[r]) / (2.0 * FD_STEP);
                            kkt[(col, row)] += 0.5 * (ep.grad[r] - em.grad[r]) / (2.0 * FD_STEP);
                        }
                    }
                }
            }
            // Tendon rows: d(sum_j b_ini x) = -dD.
            for (a, side) in rows.iter().enumerate() {
                if let Some(r) = index[m][*side] {
                    kkt[(r, n_free + a)] = b_ini[*side];
                    kkt[(n_free + a, r)] = b_ini[*side];
                }
            }
        }
        for (a, side) in rows.iter().enumerate() {
            rhs[(n_free + a, 3 * n + side)] = -1.0;
        }
        // Nothing moves (every diagonal at a bound, e.g. at rest): every derivative is zero.
        let solved = if dim == 0 {
            DMatrix::<f64>::zeros(0, n_params)
        } else {
            kkt.lu().solve(&rhs).ok_or_else(|| OrigamiError::NotConverged {
                iterations: 0,
                kkt_residual: f64::NAN,
                violation: f64::NAN,
                reason: "the KKT matrix of the solution is singular (a degenerate active set)".into(),
            })?
        };
        // dB/dp.
        let mut diagonals = vec![0.0; 3 * n * n_params];
        for m in 0..n {
            let b_ini = modules[m].diagonal_rest_lengths();
            for i in 0..3 {
                if let Some(r) = index[m][i] {
                    for p in 0..n_params {
                        diagonals[(3 * m + i) * n_params + p] = b_ini[i] * solved[(r, p)];
                    }
                }
            }
        }
        let mut tensions = vec![0.0; 3 * n_params];
        for (a, side) in rows.iter().enumerate() {
            for p in 0..n_params {
                tensions[side * n_params + p] = solved[(n_free + a, p)];
            }
        }
        // Poses through the kinematics: central differences along each moving diagonal.
        let mut end_effector = vec![0.0; 3 * n_params];
        let mut plate_positions = vec![0.0; n * 3 * n_params];
        let mut plate_rotations = vec![0.0; n * 3 * n_params];
        for m in 0..n {
            for i in 0..3 {
                if index[m][i].is_none() {
                    continue;
                }
                let h = FD_STEP * modules[m].diagonal_rest_lengths()[i];
                let chain_at = |sign: f64| -> Result<Vec<crate::chain::ModuleResult>> {
                    let mut moved = shapes.to_vec();
                    let mut b = shapes[m].diagonals;
                    b[i] += sign * h;
                    moved[m] = modules[m].try_shape(&b, &shapes[m])?;
                    Ok(compose_chain(modules, &moved))
                };
                let (plus, minus) = (chain_at(1.0)?, chain_at(-1.0)?);
                let db = &diagonals[(3 * m + i) * n_params..(3 * m + i + 1) * n_params];
                for j in 0..n {
                    let dpos: Vector3<f64> =
                        (plus[j].top_in_base.translation - minus[j].top_in_base.translation) / (2.0 * h);
                    let turn = plus[j].top_in_base.rotation * minus[j].top_in_base.rotation.transpose();
                    let drot: Vector3<f64> = Rotation3::from_matrix(&turn).scaled_axis() / (2.0 * h);
                    for p in 0..n_params {
                        for c in 0..3 {
                            plate_positions[(j * 3 + c) * n_params + p] += dpos[c] * db[p];
                            plate_rotations[(j * 3 + c) * n_params + p] += drot[c] * db[p];
                        }
                    }
                }
            }
        }
        let last = n - 1;
        end_effector.copy_from_slice(&plate_positions[last * 3 * n_params..(last + 1) * 3 * n_params]);
        Ok(Sensitivity { n_params, diagonals, end_effector, plate_positions, plate_rotations, tensions, moving, taut })
    }
}
