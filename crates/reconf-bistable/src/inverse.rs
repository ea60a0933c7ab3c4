//! The inverse problem (section 3.3.2): desired resting angles, one resting angle, or desired
//! energy barriers -> tuning (θ_in, L_c). Every answer is re-checked with the forward model
//! and the tuning box; an unreachable target is an [`BistableError::Infeasible`] error that
//! carries the nearest reachable target.
//!
//! Resting angles: both targets must satisfy U'(θ̄) = 0 (Eq. 3.7). The printed Eqs. 3.11 and
//! 3.12 have typos (`(k_s + k_b) θ̄ - k_b θ_in`, no tubes, no factor n); derived from Eq. 3.7
//! they read `n(k_t + k_b) θ̄ - n k_b θ_in + k_s Δ(θ̄) L'(θ̄) = 0`. Subtracting the two
//! eliminates θ_in and leaves an equation in `L_c` alone that is piecewise linear (Δ is linear
//! in `L_c` until the spring goes slack), so all its solutions are found exactly.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;

use crate::error::{BistableError, NearestFeasible, Result, Target, finite};
use crate::forward::{Equilibria, SpringProfile, solve_unboxed};
use crate::landscape::anchor_distance;
use crate::params::{BistableModule, Tuning};
use crate::phase::linspace;
use crate::units::{j_to_mj, m_to_mm, rad_to_deg};

/// A tuning that realises the target, with the forward solution that proves it.
#[derive(Debug, Clone, Copy)]
pub struct InverseSolution {
    pub tuning: Tuning,
    pub equilibria: Equilibria,
}

/// Resting angles agree with the target to this, rad.
const ANGLE_MATCH: f64 = 1e-7;
/// Barriers agree with the target to this, J (1e-6 mJ).
const BARRIER_MATCH: f64 = 1e-9;

fn stationarity_terms(module: &BistableModule, theta: f64) -> (f64, f64) {
    let g = anchor_distance(module.l_t, module.l_e, theta);
    (g.l, g.dl)
}

/// The θ_in that makes `theta` stationary at cable length `l_c` (from U'(θ) = 0).
pub fn theta_in_for(module: &BistableModule, theta: f64, l_c: f64) -> f64 {
    let (l, dl) = stationarity_terms(module, theta);
    let d = (l - l_c - module.l_in).max(0.0);
    (module.linear_stiffness() * theta + module.k_s * d * dl) / module.prebend_stiffness()
}

fn check_angle(module: &BistableModule, name: &'static str, theta: f64) -> Result<()> {
    finite(name, theta)?;
    if theta <= module.bend_min || theta >= module.bend_max {
        return Err(BistableError::InvalidParameter {
            name,
            value: rad_to_deg(theta),
            reason: format!(
                "outside the bending range ({:.1}, {:.1}) deg",
                rad_to_deg(module.bend_min),
                rad_to_deg(module.bend_max)
            ),
        });
    }
    Ok(())
}

/// All cable lengths (m, any sign of box membership) at which θ_l and θ_r are both stationary.
fn cable_lengths_for_angles(module: &BistableModule, theta_l: f64, theta_r: f64) -> Vec<f64> {
    let (ll, dll) = stationarity_terms(module, theta_l);
    let (lr, dlr) = stationarity_terms(module, theta_r);
    let a = module.linear_stiffness();
    let ks = module.k_s;
    // F(L_c) = a(θ_l - θ_r) + k_s (Δ_l L'_l - Δ_r L'_r), piecewise linear in L_c.
    let f = |lc: f64| {
        let dl = (ll - lc - module.l_in).max(0.0);
        let dr = (lr - lc - module.l_in).max(0.0);
        a * (theta_l - theta_r) + ks * (dl * dll - dr * dlr)
    };
    let mut knots = vec![0.0, ll - module.l_in, lr - module.l_in, module.tuning_box.l_c_max.max(ll.max(lr))];
    knots.retain(|k| *k >= 0.0);
    knots.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    for w in knots.windows(2) {
        let (p, q) = (w[0], w[1]);
        let (fp, fq) = (f(p), f(q));
        let root = if fp == 0.0 {
            Some(p)
        } else if fp * fq < 0.0 {
            Some(p + (q - p) * fp / (fp - fq))
        } else if fq == 0.0 {
            Some(q)
        } else {
            None
        };
        if let Some(r) = root
            && !out.iter().any(|o| (o - r).abs() < 1e-12)
        {
            out.push(r);
        }
    }
    out
}

/// Desired resting angles (rad, θ_l < θ_r) -> every tuning in the box that realises them.
pub fn for_resting_angles(module: &BistableModule, theta_l: f64, theta_r: f64) -> Result<Vec<InverseSolution>> {
    module.validate()?;
    check_angle(module, "theta_l", theta_l)?;
    check_angle(module, "theta_r", theta_r)?;
    if theta_l >= theta_r {
        return Err(BistableError::InvalidParameter {
            name: "theta_l",
            value: rad_to_deg(theta_l),
            reason: format!("the left resting angle must be below the right one ({:.3} deg)", rad_to_deg(theta_r)),
        });
    }
    let mut solutions = Vec::new();
    let mut why = Vec::new();
    for l_c in cable_lengths_for_angles(module, theta_l, theta_r) {
        let tuning = Tuning { theta_in: theta_in_for(module, theta_l, l_c), l_c };
        if !module.tuning_box.contains(tuning) {
            why.push(format!(
                "both angles are stationary at theta_in = {:.2} deg, L_c = {:.2} mm, outside the tuning box",
                rad_to_deg(tuning.theta_in),
                m_to_mm(l_c)
            ));
            continue;
        }
        let eq = solve_unboxed(module, tuning)?;
        match eq.bistable_angles() {
            Some((l, r)) if (l - theta_l).abs() < ANGLE_MATCH && (r - theta_r).abs() < ANGLE_MATCH => {
                solutions.push(InverseSolution { tuning, equilibria: eq });
            }
            _ => why.push(format!(
                "at theta_in = {:.2} deg, L_c = {:.2} mm both angles are stationary but the module is {} with resting angles {:?} deg",
                rad_to_deg(tuning.theta_in),
                m_to_mm(l_c),
                eq.class.code(),
                eq.resting_angles().map(|t| (rad_to_deg(t) * 100.0).round() / 100.0).collect::<Vec<_>>()
            )),
        }
    }
    if !solutions.is_empty() {
        return Ok(solutions);
    }
    if why.is_empty() {
        why.push("no cable length makes both angles stationary".into());
    }
    let nearest = nearest(module, Objective::Angles { theta_l, theta_r })?;
    Err(BistableError::Infeasible {
        reason: format!(
            "resting angles ({:.2}, {:.2}) deg lie outside the feasible region: {}",
            rad_to_deg(theta_l),
            rad_to_deg(theta_r),
            why.join("; ")
        ),
        nearest,
    })
}

/// One resting angle (rad) at a chosen cable length (m; `f64::INFINITY` for a released cable)
/// -> the θ_in that makes it the resting angle. The module may come out monostable (the
/// intended case) or bistable with `theta` as one of its wells; the class says which.
pub fn for_single_angle(module: &BistableModule, theta: f64, l_c: f64) -> Result<InverseSolution> {
    module.validate()?;
    check_angle(module, "theta", theta)?;
    if l_c.is_nan() || l_c == f64::NEG_INFINITY {
        return Err(BistableError::InvalidParameter { name: "l_c", value: l_c, reason: "must be a number".into() });
    }
    let tuning = Tuning { theta_in: theta_in_for(module, theta, l_c), l_c };
    let boxed = module.tuning_box;
    if l_c.is_finite() && !(boxed.l_c_min..=boxed.l_c_max).contains(&l_c) {
        return Err(BistableError::OutsideTuningBox(format!(
            "L_c = {} mm; the box is [{:.1}, {:.1}] mm (or a released cable)",
            crate::units::Readable(m_to_mm(l_c)),
            m_to_mm(boxed.l_c_min),
            m_to_mm(boxed.l_c_max)
        )));
    }
    let in_box = (boxed.theta_in_min - 1e-12..=boxed.theta_in_max + 1e-12).contains(&tuning.theta_in);
    if !in_box {
        return Err(BistableError::Infeasible {
            reason: format!(
                "resting angle {:.2} deg at L_c = {:.2} mm needs theta_in = {:.2} deg, outside the tuning box",
                rad_to_deg(theta),
                m_to_mm(l_c),
                rad_to_deg(tuning.theta_in)
            ),
            nearest: None,
        });
    }
    let eq = solve_unboxed(module, tuning)?;
    let is_well = eq.resting_angles().any(|t| (t - theta).abs() < ANGLE_MATCH);
    if !is_well {
        return Err(BistableError::Infeasible {
            reason: format!(
                "at L_c = {:.2} mm the angle {:.2} deg is stationary (theta_in = {:.2} deg) but not a minimum; the module is {} with resting angles {:?} deg",
                m_to_mm(l_c),
                rad_to_deg(theta),
                rad_to_deg(tuning.theta_in),
                eq.class.code(),
                eq.resting_angles().map(|t| (rad_to_deg(t) * 100.0).round() / 100.0).collect::<Vec<_>>()
            ),
            nearest: None,
        });
    }
    Ok(InverseSolution { tuning, equilibria: eq })
}

/// Desired barriers (J) -> every tuning in the box that realises them (the thesis uses a
/// simplex search; we seed Nelder-Mead from a grid, polish with Newton, and keep every
/// distinct exact solution).
pub fn for_barriers(module: &BistableModule, left: f64, right: f64) -> Result<Vec<InverseSolution>> {
    module.validate()?;
    finite("barrier_left", left)?;
    finite("barrier_right", right)?;
    if left < 0.0 || right < 0.0 {
        return Err(BistableError::InvalidParameter {
            name: "barrier",
            value: j_to_mj(left.min(right)),
            reason: "energy barriers are >= 0 mJ".into(),
        });
    }
    let objective = Objective::Barriers { left, right };
    let candidates = minimise(module, objective, 6)?;
    let mut solutions: Vec<InverseSolution> = Vec::new();
    for (tuning, _) in candidates {
        let Some(polished) = newton_polish(module, tuning, left, right) else { continue };
        let eq = solve_unboxed(module, polished)?;
        let (Some(l), Some(r)) = eq.barriers() else { continue };
        let ok = eq.class.is_bistable()
            && module.tuning_box.contains(polished)
            && (l - left).abs() < BARRIER_MATCH
            && (r - right).abs() < BARRIER_MATCH;
        let box_span_t = module.tuning_box.theta_in_max - module.tuning_box.theta_in_min;
        let box_span_l = module.tuning_box.l_c_max - module.tuning_box.l_c_min;
        let fresh = solutions.iter().all(|s| {
            ((s.tuning.theta_in - polished.theta_in) / box_span_t).abs() > 1e-6
                || ((s.tuning.l_c - polished.l_c) / box_span_l).abs() > 1e-6
        });
        if ok && fresh {
            solutions.push(InverseSolution { tuning: polished, equilibria: eq });
        }
    }
    if !solutions.is_empty() {
        solutions.sort_by(|a, b| a.tuning.theta_in.total_cmp(&b.tuning.theta_in));
        return Ok(solutions);
    }
    let nearest = nearest(module, objective)?;
    Err(BistableError::Infeasible {
        reason: format!(
            "no tuning in the box gives barriers ({:.3}, {:.3}) mJ: they lie outside the feasible region of Fig. 3.7B",
            j_to_mj(left),
            j_to_mj(right)
        ),
        nearest,
    })
}

#[derive(Debug, Clone, Copy)]
enum Objective {
    Angles { theta_l: f64, theta_r: f64 },
    Barriers { left: f64, right: f64 },
}

impl Objective {
    /// Squared distance to the target in the thesis's units (deg² or mJ²), `None` where the
    /// module is not bistable.
    fn distance(self, eq: &Equilibria) -> Option<f64> {
        if !eq.class.is_bistable() {
            return None;
        }
        match self {
            Objective::Angles { theta_l, theta_r } => {
                let (l, r) = eq.bistable_angles()?;
                Some(rad_to_deg(l - theta_l).powi(2) + rad_to_deg(r - theta_r).powi(2))
            }
            Objective::Barriers { left, right } => {
                let (Some(l), Some(r)) = eq.barriers() else { return None };
                Some(j_to_mj(l - left).powi(2) + j_to_mj(r - right).powi(2))
            }
        }
    }

    fn achieved(self, eq: &Equilibria) -> Option<Target> {
        match self {
            Objective::Angles { .. } => {
                eq.bistable_angles().map(|(l, r)| Target::RestingAngles { theta_l: l, theta_r: r })
            }
            Objective::Barriers { .. } => match eq.barriers() {
                (Some(l), Some(r)) => Some(Target::Barriers { left: l, right: r }),
                _ => None,
            },
        }
    }
}

/// Cost over the unit square (u, v) -> (θ_in, L_c); non-bistable cells cost a large constant
/// plus their distance to the square so Nelder-Mead walks back.
struct BoxCost {
    module: BistableModule,
    objective: Objective,
}

impl BoxCost {
    fn tuning(&self, u: f64, v: f64) -> Tuning {
        let b = self.module.tuning_box;
        Tuning {
            theta_in: b.theta_in_min + u * (b.theta_in_max - b.theta_in_min),
            l_c: b.l_c_min + v * (b.l_c_max - b.l_c_min),
        }
    }

    fn eval(&self, u: f64, v: f64) -> f64 {
        const PENALTY: f64 = 1e9;
        let outside = (-u).max(0.0) + (u - 1.0).max(0.0) + (-v).max(0.0) + (v - 1.0).max(0.0);
        if outside > 0.0 {
            return PENALTY * (1.0 + outside);
        }
        match solve_unboxed(&self.module, self.tuning(u, v)) {
            Ok(eq) => self.objective.distance(&eq).unwrap_or(PENALTY),
            Err(_) => PENALTY,
        }
    }
}

impl CostFunction for BoxCost {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.eval(p[0], p[1]))
    }
}

/// Grid-seeded Nelder-Mead: the `keep` best distinct local optima as (tuning, squared distance).
fn minimise(module: &BistableModule, objective: Objective, keep: usize) -> Result<Vec<(Tuning, f64)>> {
    const NU: usize = 41;
    const NV: usize = 33;
    let cost = BoxCost { module: *module, objective };
    // grid: one spring profile per row
    let mut cells: Vec<(f64, usize, usize)> = Vec::with_capacity(NU * NV);
    let us: Vec<f64> = linspace(0.0, 1.0, NU).collect();
    for (j, v) in linspace(0.0, 1.0, NV).enumerate() {
        let profile = SpringProfile::new(module, cost.tuning(0.0, v).l_c)?;
        for (i, &u) in us.iter().enumerate() {
            let eq = profile.solve(cost.tuning(u, v).theta_in);
            if let Some(d) = objective.distance(&eq) {
                cells.push((d, i, j));
            }
        }
    }
    if cells.is_empty() {
        return Ok(Vec::new());
    }
    // local minima of the grid as seeds, best first
    let value = |i: usize, j: usize| cells.iter().find(|c| c.1 == i && c.2 == j).map(|c| c.0);
    let mut seeds: Vec<(f64, usize, usize)> = cells
        .iter()
        .copied()
        .filter(|&(d, i, j)| {
            let mut local = true;
            for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni >= 0
                    && nj >= 0
                    && (ni as usize) < NU
                    && (nj as usize) < NV
                    && let Some(n) = value(ni as usize, nj as usize)
                {
                    local &= d <= n;
                }
            }
            local
        })
        .collect();
    seeds.sort_by(|a, b| a.0.total_cmp(&b.0));
    seeds.truncate(keep);
    let (du, dv) = (1.0 / (NU - 1) as f64, 1.0 / (NV - 1) as f64);
    let mut out = Vec::new();
    for (_, i, j) in seeds {
        let (u, v) = (us[i], j as f64 * dv);
        let simplex = vec![vec![u, v], vec![(u + 0.5 * du).min(1.0), v], vec![u, (v + 0.5 * dv).min(1.0)]];
        let failed = |_| BistableError::NoConvergence { what: "Nelder-Mead", residual: f64::INFINITY, iterations: 0 };
        let solver = NelderMead::new(simplex).with_sd_tolerance(1e-14).map_err(failed)?;
        let run = Executor::new(BoxCost { module: *module, objective }, solver)
            .configure(|s| s.max_iters(400))
            .run()
            .map_err(failed)?;
        let state = run.state();
        if let Some(best) = state.get_best_param() {
            out.push((cost.tuning(best[0], best[1]), state.get_best_cost()));
        }
    }
    Ok(out)
}

/// Newton on (E_l, E_r)(θ_in, L_c) = target with a central-difference Jacobian.
fn newton_polish(module: &BistableModule, start: Tuning, left: f64, right: f64) -> Option<Tuning> {
    let f = |t: Tuning| -> Option<(f64, f64)> {
        let eq = solve_unboxed(module, t).ok()?;
        if !eq.class.is_bistable() {
            return None;
        }
        match eq.barriers() {
            (Some(l), Some(r)) => Some((l - left, r - right)),
            _ => None,
        }
    };
    let mut t = start;
    for _ in 0..30 {
        let (r0, r1) = f(t)?;
        if r0.abs() < 1e-12 && r1.abs() < 1e-12 {
            return Some(t);
        }
        let (ht, hl) = (1e-7, 1e-9);
        let (a0, a1) = f(Tuning { theta_in: t.theta_in + ht, ..t })?;
        let (b0, b1) = f(Tuning { theta_in: t.theta_in - ht, ..t })?;
        let (c0, c1) = f(Tuning { l_c: t.l_c + hl, ..t })?;
        let (d0, d1) = f(Tuning { l_c: t.l_c - hl, ..t })?;
        let (j00, j10) = ((a0 - b0) / (2.0 * ht), (a1 - b1) / (2.0 * ht));
        let (j01, j11) = ((c0 - d0) / (2.0 * hl), (c1 - d1) / (2.0 * hl));
        let det = j00 * j11 - j01 * j10;
        if det.abs() < 1e-300 {
            return None;
        }
        let dt = (j11 * r0 - j01 * r1) / det;
        let dl = (-j10 * r0 + j00 * r1) / det;
        t = Tuning { theta_in: t.theta_in - dt, l_c: t.l_c - dl };
    }
    let (r0, r1) = f(t)?;
    (r0.abs() < BARRIER_MATCH && r1.abs() < BARRIER_MATCH).then_some(t)
}

/// The reachable target closest to `objective` (deg or mJ distance) and its tuning.
/// An unreachable target's nearest point lies on the region's boundary (curves 1-5 of
/// Fig. 3.7), so those are searched densely beside the grid-seeded Nelder-Mead optimum.
fn nearest(module: &BistableModule, objective: Objective) -> Result<Option<NearestFeasible>> {
    let mut best = minimise(module, objective, 4)?.into_iter().min_by(|a, b| a.1.total_cmp(&b.1));
    let regions = crate::feasible::feasible_regions(module, 400)?;
    for curve in regions.curves.iter().filter(|c| c.id <= 5) {
        for p in &curve.points {
            let eq = solve_unboxed(module, p.tuning)?;
            if let Some(d) = objective.distance(&eq)
                && best.is_none_or(|(_, bd)| d < bd)
            {
                best = Some((p.tuning, d));
            }
        }
    }
    let Some((tuning, _)) = best else { return Ok(None) };
    let eq = solve_unboxed(module, tuning)?;
    Ok(objective.achieved(&eq).map(|target| NearestFeasible { target, tuning }))
}
