//! Feasible regions of resting angles and energy barriers (section 3.3.1, Fig. 3.7), as the
//! eight numbered boundary curves traced through the tuning box.
//!
//! ① `L_c = L_c,min`; ② `θ_in = θ_in,min`; ③ `θ_in = θ_in,max` (box edges, bistable part);
//! ④ / ⑤ the bistable/monostable boundary with `θ_in < 0` / `θ_in > 0` (there the right /
//! left well merges with the peak, so `E_r` / `E_l` is 0); ⑥ the symmetric line `θ_in = 0`;
//! ⑦ / ⑧ the single resting angle of monostable modules along `θ_in = θ_in,min` / `max`.
//! Points on ④/⑤ are evaluated just inside the bistable side of the boundary (1e-9 relative
//! plus 1e-10 rad). Curves ④-⑥ end at the symmetric threshold, where the wells shrink like a
//! square root, so their samples cluster quadratically toward it.

use crate::error::Result;
use crate::forward::{Equilibria, solve_unboxed};
use crate::params::{BistableModule, Tuning};
use crate::phase::{boundary_at, boundary_lc_for, linspace, symmetric_threshold_lc};

/// One point of a boundary curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RegionPoint {
    pub tuning: Tuning,
    /// rad (None on ⑧)
    pub theta_l: Option<f64>,
    /// rad (None on ⑦)
    pub theta_r: Option<f64>,
    /// J
    pub barrier_left: Option<f64>,
    /// J
    pub barrier_right: Option<f64>,
}

/// One numbered boundary of Fig. 3.7.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Curve {
    /// 1 to 8 as in Fig. 3.7.
    pub id: u8,
    pub description: &'static str,
    pub points: Vec<RegionPoint>,
}

/// All eight curves and the monostable angle intervals.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FeasibleRegions {
    pub curves: Vec<Curve>,
    /// Reachable single resting angles of a monostable module that rests left, rad: `[lo, hi)`.
    pub monostable_left: Option<(f64, f64)>,
    /// ... that rests right, rad: `(lo, hi]`.
    pub monostable_right: Option<(f64, f64)>,
}

fn point(eq: &Equilibria) -> Option<RegionPoint> {
    let (bl, br) = eq.barriers();
    if let Some((l, r)) = eq.bistable_angles() {
        return Some(RegionPoint {
            tuning: eq.tuning,
            theta_l: Some(l),
            theta_r: Some(r),
            barrier_left: bl,
            barrier_right: br,
        });
    }
    let single = eq.single_angle()?;
    let (l, r) = if single < 0.0 { (Some(single), None) } else { (None, Some(single)) };
    Some(RegionPoint { tuning: eq.tuning, theta_l: l, theta_r: r, barrier_left: None, barrier_right: None })
}

fn trace(
    module: &BistableModule,
    tunings: impl Iterator<Item = Tuning>,
    want_bistable: bool,
) -> Result<Vec<RegionPoint>> {
    let mut out = Vec::new();
    for t in tunings {
        let eq = solve_unboxed(module, t)?;
        if eq.class.is_bistable() == want_bistable
            && let Some(p) = point(&eq)
        {
            out.push(p);
        }
    }
    Ok(out)
}

/// `steps` values from `lo` to `hi`, spaced quadratically closer toward `hi`.
fn toward(lo: f64, hi: f64, steps: usize) -> impl Iterator<Item = f64> {
    linspace(0.0, 1.0, steps).map(move |s| hi - (hi - lo) * (1.0 - s) * (1.0 - s))
}

/// Traces the curves with `samples` points each.
pub fn feasible_regions(module: &BistableModule, samples: usize) -> Result<FeasibleRegions> {
    module.validate()?;
    let samples = samples.clamp(3, 100_000);
    let b = module.tuning_box;
    let inside = 1.0 - 1e-9;
    let lc_star = symmetric_threshold_lc(module).min(b.l_c_max);

    // ① bottom edge: bistable for |θ_in| below the boundary at L_c,min
    let crit_bottom = boundary_at(module, b.l_c_min)?.map(|p| p.theta_in_abs);
    let c1 = match crit_bottom {
        Some(c) => {
            let lo = (-c * inside).max(b.theta_in_min);
            let hi = (c * inside).min(b.theta_in_max);
            trace(module, linspace(lo, hi, samples).map(|t| Tuning { theta_in: t, l_c: b.l_c_min }), true)?
        }
        None => Vec::new(),
    };
    // ②, ③ side edges up to where the boundary crosses them
    let side = |theta_in: f64| -> Result<(Vec<RegionPoint>, Option<f64>)> {
        let lc_b = boundary_lc_for(module, theta_in.abs())?;
        let Some(lc_b) = lc_b else { return Ok((Vec::new(), None)) };
        let pts = trace(
            module,
            linspace(b.l_c_min, b.l_c_min + (lc_b - b.l_c_min) * inside, samples).map(|l| Tuning { theta_in, l_c: l }),
            true,
        )?;
        Ok((pts, Some(lc_b)))
    };
    let (c2, lc_b_min) = side(b.theta_in_min)?;
    let (c3, lc_b_max) = side(b.theta_in_max)?;
    // ④, ⑤ the boundary itself, between the side edges' crossings and the symmetric threshold
    let boundary = |sign: f64, lc_from: Option<f64>| -> Result<Vec<RegionPoint>> {
        let from = lc_from.unwrap_or(b.l_c_min).max(b.l_c_min);
        let mut pts = Vec::new();
        for l_c in toward(from, lc_star * (1.0 - 1e-7), samples) {
            if let Some(p) = boundary_at(module, l_c)? {
                let t = Tuning { theta_in: sign * (p.theta_in_abs * inside - 1e-10).max(0.0), l_c };
                if b.contains(t) {
                    pts.extend(trace(module, std::iter::once(t), true)?);
                }
            }
        }
        Ok(pts)
    };
    let c4 = boundary(-1.0, lc_b_min)?;
    let c5 = boundary(1.0, lc_b_max)?;
    // ⑥ symmetric bistable
    let c6 = trace(
        module,
        toward(b.l_c_min, lc_star * (1.0 - 1e-7), samples).map(|l| Tuning { theta_in: 0.0, l_c: l }),
        true,
    )?;
    // ⑦, ⑧ monostable along the side edges, from the boundary crossing up
    let mono = |theta_in: f64, lc_b: Option<f64>| -> Result<Vec<RegionPoint>> {
        let from = lc_b.map_or(b.l_c_min, |l| l + (b.l_c_max - l) * 1e-9);
        trace(module, linspace(from, b.l_c_max, samples).map(|l| Tuning { theta_in, l_c: l }), false)
    };
    let c7 = mono(b.theta_in_min, lc_b_min)?;
    let c8 = mono(b.theta_in_max, lc_b_max)?;
    let monostable_left = c7.iter().filter_map(|p| p.theta_l).min_by(f64::total_cmp).map(|lo| (lo, 0.0));
    let monostable_right = c8.iter().filter_map(|p| p.theta_r).max_by(f64::total_cmp).map(|hi| (0.0, hi));
    let curves = vec![
        Curve { id: 1, description: "L_c = L_c,min (bistable part)", points: c1 },
        Curve { id: 2, description: "theta_in = theta_in,min (bistable part)", points: c2 },
        Curve { id: 3, description: "theta_in = theta_in,max (bistable part)", points: c3 },
        Curve { id: 4, description: "bistable/monostable boundary, theta_in < 0 (E_r = 0)", points: c4 },
        Curve { id: 5, description: "bistable/monostable boundary, theta_in > 0 (E_l = 0)", points: c5 },
        Curve { id: 6, description: "symmetric bistable, theta_in = 0", points: c6 },
        Curve { id: 7, description: "monostable theta_l along theta_in = theta_in,min", points: c7 },
        Curve { id: 8, description: "monostable theta_r along theta_in = theta_in,max", points: c8 },
    ];
    Ok(FeasibleRegions { curves, monostable_left, monostable_right })
}
