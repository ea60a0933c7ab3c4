//! Two modules in series on shared actuation cables (section 3.4.2): which one transitions
//! first, and the cable lengths that make a chosen one go first.
//!
//! The thesis's rule: the module with the smaller barrier on the side it must leave snaps
//! first. We also report the quasi-static rule: the shared cable loads both modules with the
//! same moment, and a module snaps when that moment passes the fold of its well (the largest
//! |U'| between the resting angle and the peak, where U'' = 0). The two usually agree.
//!
//! Shapes as in Fig. 3.10: C = both left, D = module 1 left / module 2 right,
//! E = both right, F = module 1 right / module 2 left (module 1 is at the base).

use crate::error::{BistableError, Result};
use crate::forward::SpringProfile;
use crate::params::{BistableModule, Tuning};

/// A resting side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Well {
    Left,
    Right,
}

/// What one module must overcome to leave its well.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Escape {
    /// Barrier on the side it leaves, J.
    pub barrier: f64,
    /// |U'| at the fold between its resting angle and the peak, J/rad (N m).
    pub critical_moment: f64,
    /// Resting angle it leaves, rad.
    pub from_angle: f64,
}

/// The predicted sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Sequence {
    /// 1 or 2: the module that snaps first by the barrier rule.
    pub first_by_barrier: u8,
    /// 1 or 2: by the critical-moment rule.
    pub first_by_moment: u8,
    pub escapes: [Escape; 2],
    /// e.g. "C -> D -> E".
    pub shapes: String,
}

fn shape(w1: Well, w2: Well) -> char {
    match (w1, w2) {
        (Well::Left, Well::Left) => 'C',
        (Well::Left, Well::Right) => 'D',
        (Well::Right, Well::Right) => 'E',
        (Well::Right, Well::Left) => 'F',
    }
}

/// How module `module` at `tuning` escapes `well`.
pub fn escape(module: &BistableModule, tuning: Tuning, well: Well) -> Result<Escape> {
    module.validate()?;
    let profile = SpringProfile::new(module, tuning.l_c)?;
    let eq = profile.solve(tuning.theta_in);
    let (Some((l, r)), Some(peak), (Some(bl), Some(br))) = (eq.bistable_angles(), eq.peak(), eq.barriers()) else {
        return Err(BistableError::Infeasible {
            reason: format!("the module is {} at this tuning: it has no {well:?} well to leave", eq.class.code()),
            nearest: None,
        });
    };
    let (from, barrier, lo, hi) = match well {
        Well::Left => (l, bl, l, peak.theta),
        Well::Right => (r, br, peak.theta, r),
    };
    let b = module.prebend_stiffness() * tuning.theta_in;
    let critical_moment =
        profile.folds().filter(|&(t, _)| t > lo && t < hi).map(|(_, h)| (h - b).abs()).fold(0.0, f64::max);
    Ok(Escape { barrier, critical_moment, from_angle: from })
}

/// Which module transitions first when both rest in `start` and the cable on the other
/// side pulls (both left: the right cable pulls them right).
pub fn predict(modules: [(&BistableModule, Tuning); 2], start: Well) -> Result<Sequence> {
    let e1 = escape(modules[0].0, modules[0].1, start)?;
    let e2 = escape(modules[1].0, modules[1].1, start)?;
    let first_by_barrier = if e1.barrier <= e2.barrier { 1 } else { 2 };
    let first_by_moment = if e1.critical_moment <= e2.critical_moment { 1 } else { 2 };
    let end = match start {
        Well::Left => Well::Right,
        Well::Right => Well::Left,
    };
    let middle = if first_by_barrier == 1 { shape(end, start) } else { shape(start, end) };
    Ok(Sequence {
        first_by_barrier,
        first_by_moment,
        escapes: [e1, e2],
        shapes: format!("{} -> {} -> {}", shape(start, start), middle, shape(end, end)),
    })
}

/// New cable lengths (θ_in kept: re-bending the beams takes minutes of heating) that make
/// module `first` (1 or 2) transition first with its barrier at most `(1 - margin)` times
/// the other's. The first module's cable lengthens and the other's shortens by the same
/// amount, the smallest that works, found by bisection.
pub fn retune_to_go_first(
    modules: [(&BistableModule, Tuning); 2],
    start: Well,
    first: u8,
    margin: f64,
) -> Result<[Tuning; 2]> {
    if first != 1 && first != 2 {
        return Err(BistableError::InvalidParameter {
            name: "first",
            value: f64::from(first),
            reason: "module 1 or 2".into(),
        });
    }
    if !(0.0..1.0).contains(&margin) {
        return Err(BistableError::InvalidParameter {
            name: "margin",
            value: margin,
            reason: "must be in [0, 1)".into(),
        });
    }
    let (i, j) = if first == 1 { (0, 1) } else { (1, 0) };
    let ok = |delta: f64| -> Option<[Tuning; 2]> {
        let mut t = [modules[0].1, modules[1].1];
        t[i].l_c += delta;
        t[j].l_c -= delta;
        if !modules[i].0.tuning_box.contains(t[i]) || !modules[j].0.tuning_box.contains(t[j]) {
            return None;
        }
        let ei = escape(modules[i].0, t[i], start).ok()?;
        let ej = escape(modules[j].0, t[j], start).ok()?;
        (ei.barrier <= (1.0 - margin) * ej.barrier).then_some(t)
    };
    if let Some(t) = ok(0.0) {
        return Ok(t);
    }
    let span = modules[i].0.tuning_box.l_c_max - modules[i].0.tuning_box.l_c_min;
    // scan for the first delta that works, then bisect between it and the previous one
    let steps = 400;
    let mut prev = 0.0;
    for k in 1..=steps {
        let delta = span * f64::from(k) / f64::from(steps);
        if ok(delta).is_some() {
            let (mut lo, mut hi) = (prev, delta);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if ok(mid).is_some() {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return ok(hi).ok_or(BistableError::NoConvergence {
                what: "retune bisection",
                residual: hi - lo,
                iterations: 60,
            });
        }
        prev = delta;
    }
    Err(BistableError::Infeasible {
        reason: format!(
            "no cable lengths in the box (theta_in kept) make module {first} transition first with a {:.0}% margin while both stay bistable",
            margin * 100.0
        ),
        nearest: None,
    })
}
