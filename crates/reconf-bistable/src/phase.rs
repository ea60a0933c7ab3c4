//! The phase diagram over (θ_in, L_c) (Fig. 3.4) and its exact bistable/monostable boundary.
//!
//! For one cable length the stationary points solve `h(θ) = n k_b θ_in`, so the boundary is
//! where that level touches a fold of h: `θ_in* = h(θ_fold) / (n k_b)` at each zero of U''.
//! Each grid row therefore costs one [`SpringProfile`] and each cell a few comparisons.

use crate::error::{BistableError, Result};
use crate::forward::{Class, SpringProfile};
use crate::landscape::anchor_distance;
use crate::params::BistableModule;
use crate::roots::brent;

/// Evenly spaced values from `lo` to `hi` inclusive.
pub fn linspace(lo: f64, hi: f64, steps: usize) -> impl Iterator<Item = f64> {
    let span = hi - lo;
    (0..steps).map(move |i| if steps == 1 { lo } else { lo + span * (i as f64) / ((steps - 1) as f64) })
}

/// A classified grid: `classes[j * theta_in.len() + i]` is the class at `(theta_in[i], l_c[j])`.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseGrid {
    /// rad
    pub theta_in: Vec<f64>,
    /// m
    pub l_c: Vec<f64>,
    pub classes: Vec<Class>,
}

impl PhaseGrid {
    pub fn class_at(&self, i_theta: usize, j_lc: usize) -> Class {
        self.classes[j_lc * self.theta_in.len() + i_theta]
    }
}

fn check_steps(name: &'static str, steps: usize) -> Result<()> {
    if (2..=100_000).contains(&steps) {
        Ok(())
    } else {
        Err(BistableError::InvalidParameter { name, value: steps as f64, reason: "needs 2 to 100000 steps".into() })
    }
}

/// Classifies every cell of a `theta_steps` x `lc_steps` grid spanning the tuning box.
/// `progress` is called once per finished row (for progress bars).
pub fn phase_grid(
    module: &BistableModule,
    theta_steps: usize,
    lc_steps: usize,
    mut progress: impl FnMut(usize),
) -> Result<PhaseGrid> {
    module.validate()?;
    check_steps("theta_in_steps", theta_steps)?;
    check_steps("lc_steps", lc_steps)?;
    let b = module.tuning_box;
    let theta_in: Vec<f64> = linspace(b.theta_in_min, b.theta_in_max, theta_steps).collect();
    let l_c: Vec<f64> = linspace(b.l_c_min, b.l_c_max, lc_steps).collect();
    let mut classes = Vec::with_capacity(theta_steps * lc_steps);
    for (j, &lc) in l_c.iter().enumerate() {
        let profile = SpringProfile::new(module, lc)?;
        classes.extend(theta_in.iter().map(|&t| profile.classify(t)));
        progress(j + 1);
    }
    Ok(PhaseGrid { theta_in, l_c, classes })
}

/// One point of the bistable/monostable boundary: at `|θ_in| = theta_in_abs` and `L_c` a
/// minimum merges with the peak at `±theta_fold` (the merge is at `-theta_fold` for
/// `θ_in > 0`, i.e. the left well vanishes).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BoundaryPoint {
    /// m
    pub l_c: f64,
    /// rad, >= 0
    pub theta_in_abs: f64,
    /// rad, > 0
    pub theta_fold: f64,
}

/// The boundary's |θ_in| at one cable length, if the module can be bistable there (the
/// innermost fold: between it and 0 the landscape has its peak).
pub fn boundary_at(module: &BistableModule, l_c: f64) -> Result<Option<BoundaryPoint>> {
    let profile = SpringProfile::new(module, l_c)?;
    let prebend = module.prebend_stiffness();
    Ok(profile
        .folds()
        .filter(|&(theta, _)| theta > 0.0)
        .map(|(theta, h)| BoundaryPoint { l_c, theta_in_abs: (-h / prebend).max(0.0), theta_fold: theta })
        .min_by(|a, b| a.theta_fold.total_cmp(&b.theta_fold)))
}

/// The cable length above which the module is monostable even at θ_in = 0 (36.1 mm in the
/// thesis): U''(0) = 0, in closed form `L_c* = L_t + 2L_e - L_in - n(k_t+k_b) / (k_s |L''(0)|)`.
pub fn symmetric_threshold_lc(module: &BistableModule) -> f64 {
    let curvature = -anchor_distance(module.l_t, module.l_e, 0.0).ddl; // L_t/12 + L_e/2
    module.l_t + 2.0 * module.l_e - module.l_in - module.linear_stiffness() / (module.k_s * curvature)
}

/// The boundary traced at `steps` cable lengths from the box's lower edge to the symmetric
/// threshold (where it meets θ_in = 0), each point exact to the root tolerance.
pub fn boundary_curve(module: &BistableModule, steps: usize) -> Result<Vec<BoundaryPoint>> {
    module.validate()?;
    check_steps("boundary_steps", steps)?;
    let hi = symmetric_threshold_lc(module).min(module.tuning_box.l_c_max);
    let lo = module.tuning_box.l_c_min;
    if hi <= lo {
        return Ok(Vec::new());
    }
    let mut out = Vec::with_capacity(steps);
    for lc in linspace(lo, hi, steps) {
        if let Some(p) = boundary_at(module, lc)? {
            out.push(p);
        }
    }
    // the closing point on the θ_in = 0 axis
    if hi < module.tuning_box.l_c_max || out.last().is_some_and(|p| p.theta_in_abs > 0.0) {
        out.push(BoundaryPoint { l_c: hi, theta_in_abs: 0.0, theta_fold: 0.0 });
    }
    Ok(out)
}

/// The cable length on the boundary for a given |θ_in| (bisection on the monotone boundary);
/// `None` if the module is bistable for no L_c in the box at that |θ_in|, or for all of them.
pub fn boundary_lc_for(module: &BistableModule, theta_in_abs: f64) -> Result<Option<f64>> {
    let crit = |lc: f64| -> f64 {
        match boundary_at(module, lc) {
            Ok(Some(p)) => p.theta_in_abs - theta_in_abs,
            _ => -theta_in_abs - 1.0,
        }
    };
    let lo = module.tuning_box.l_c_min;
    let hi = symmetric_threshold_lc(module).min(module.tuning_box.l_c_max);
    if hi <= lo || crit(lo) < 0.0 {
        return Ok(None);
    }
    if crit(hi) >= 0.0 {
        return Ok(None);
    }
    Ok(Some(brent(crit, lo, hi, 1e-13)))
}
