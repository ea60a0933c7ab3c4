//! The forward problem (section 3.2.2): every stationary point of U in the bending range,
//! the configuration (SB / AB / MS), resting angles, peak and energy barriers.
//!
//! Stationary points solve `h(θ) = n k_b θ_in` where `h` (see
//! [`restoring_moment`]) depends on the cable length only.
//! A [`SpringProfile`] cuts the bending range at the zeros of `h' = U''` into pieces on which
//! `h` is monotone; each piece holds at most one stationary point, found by bracketed Newton.
//! So the count is exact, not the outcome of one local search, and for a fixed `L_c` every
//! `θ_in` is classified by comparisons alone (the phase grid's fast path).

use crate::error::{BistableError, Result};
use crate::landscape::{EnergyLandscape, anchor_distance, restoring_moment};
use crate::params::{BistableModule, Tuning};
use crate::roots::{brent, newton_bisect};

/// Most zeros of U'' the solver resolves on each side of θ = 0.
pub const MAX_FOLDS_PER_SIDE: usize = 4;
/// U'' is sampled at this many intervals over the taut part of each side; two folds closer
/// than (taut width / 96) would be missed (none exist for the thesis module: U'' is monotone there).
const FOLD_SAMPLES: usize = 96;
const MAX_BREAKS: usize = 2 * MAX_FOLDS_PER_SIDE + 2;
/// Most stationary points: one per monotone piece.
pub const MAX_STATIONARY: usize = MAX_BREAKS - 1;
/// |θ_in| below this counts as zero for the symmetric (SB) class, rad.
pub const SYMMETRY_TOL: f64 = 1e-9;
const ANGLE_TOL: f64 = 1e-13;

/// Kind of a stationary point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Minimum,
    Maximum,
    /// U' and U'' vanish together: a minimum and the peak have merged (phase boundary).
    Inflection,
}

/// One stationary point of U.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stationary {
    /// rad
    pub theta: f64,
    /// U at θ, J
    pub energy: f64,
    pub kind: Kind,
}

/// The module's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Class {
    /// Symmetric bistable: two minima mirrored about 0 (θ_in = 0).
    #[serde(rename = "SB")]
    SymmetricBistable,
    /// Asymmetric bistable.
    #[serde(rename = "AB")]
    AsymmetricBistable,
    /// Monostable.
    #[serde(rename = "MS")]
    Monostable,
    /// On the bistable/monostable boundary: U' has a double root (two distinct solutions).
    #[serde(rename = "DEGENERATE")]
    Degenerate,
    /// More than two minima (not reached by the thesis module).
    #[serde(rename = "MULTI")]
    Multistable,
    /// No stationary point in the bending range (only with a cut-down range).
    #[serde(rename = "NONE")]
    NoEquilibrium,
}

impl Class {
    pub fn code(self) -> &'static str {
        match self {
            Class::SymmetricBistable => "SB",
            Class::AsymmetricBistable => "AB",
            Class::Monostable => "MS",
            Class::Degenerate => "DEGENERATE",
            Class::Multistable => "MULTI",
            Class::NoEquilibrium => "NONE",
        }
    }

    pub fn is_bistable(self) -> bool {
        matches!(self, Class::SymmetricBistable | Class::AsymmetricBistable)
    }
}

/// The monotone pieces of `h` for one module and cable length.
#[derive(Debug, Clone, Copy)]
pub struct SpringProfile {
    module: BistableModule,
    l_c: f64,
    taut_half_width: f64,
    breaks: [f64; MAX_BREAKS],
    values: [f64; MAX_BREAKS],
    /// true where the break is a zero of U'' (not a range end)
    is_fold: [bool; MAX_BREAKS],
    n_breaks: usize,
}

impl SpringProfile {
    /// Analyses `h` for cable length `l_c` (m). The module must be valid.
    /// `l_c = f64::INFINITY` stands for a released cable (the spring never stretches).
    pub fn new(module: &BistableModule, l_c: f64) -> Result<Self> {
        if l_c.is_nan() || l_c == f64::NEG_INFINITY {
            return Err(BistableError::InvalidParameter { name: "l_c", value: l_c, reason: "must be a length".into() });
        }
        let m = *module;
        // The spring is taut for |θ| below the angle where L(θ) = L_c + L_in (L falls with |θ|).
        let l0 = m.l_t + 2.0 * m.l_e;
        let reach = l_c + m.l_in;
        let side_max = m.bend_max.max(-m.bend_min);
        let taut_half_width = if reach >= l0 {
            0.0
        } else {
            let far = anchor_distance(m.l_t, m.l_e, side_max).l;
            if far >= reach {
                side_max
            } else {
                newton_bisect(
                    |t| {
                        let g = anchor_distance(m.l_t, m.l_e, t);
                        (g.l - reach, g.dl)
                    },
                    0.0,
                    side_max,
                    ANGLE_TOL,
                )
            }
        };
        // Zeros of U'' on (0, w): sign changes on a sample grid, refined by Brent.
        let mut folds = [0.0; MAX_FOLDS_PER_SIDE];
        let mut n_folds = 0;
        let w = taut_half_width.min(side_max);
        if w > 0.0 {
            let curv = |t: f64| restoring_moment(&m, l_c, t).1;
            let mut prev_t = 0.0;
            let mut prev = curv(0.0);
            for i in 1..=FOLD_SAMPLES {
                let t = w * (i as f64) / (FOLD_SAMPLES as f64);
                let c = curv(t);
                if (prev < 0.0) != (c < 0.0) {
                    if n_folds == MAX_FOLDS_PER_SIDE {
                        return Err(BistableError::InvalidParameter {
                            name: "module",
                            value: l_c,
                            reason: format!("energy landscape folds more than {MAX_FOLDS_PER_SIDE} times per side"),
                        });
                    }
                    folds[n_folds] = brent(curv, prev_t, t, ANGLE_TOL);
                    n_folds += 1;
                }
                prev_t = t;
                prev = c;
            }
        }
        let mut p = Self {
            module: m,
            l_c,
            taut_half_width,
            breaks: [0.0; MAX_BREAKS],
            values: [0.0; MAX_BREAKS],
            is_fold: [false; MAX_BREAKS],
            n_breaks: 0,
        };
        p.push(m.bend_min, false);
        for &f in folds[..n_folds].iter().rev() {
            if -f > m.bend_min {
                p.push(-f, true);
            }
        }
        for &f in &folds[..n_folds] {
            if f < m.bend_max {
                p.push(f, true);
            }
        }
        p.push(m.bend_max, false);
        Ok(p)
    }

    fn push(&mut self, theta: f64, is_fold: bool) {
        self.breaks[self.n_breaks] = theta;
        self.values[self.n_breaks] = restoring_moment(&self.module, self.l_c, theta).0;
        self.is_fold[self.n_breaks] = is_fold;
        self.n_breaks += 1;
    }

    pub fn module(&self) -> &BistableModule {
        &self.module
    }

    /// Cable length this profile was built for, m.
    pub fn l_c(&self) -> f64 {
        self.l_c
    }

    /// |θ| below which the spring is stretched, rad (0: always slack).
    pub fn taut_half_width(&self) -> f64 {
        self.taut_half_width
    }

    /// The zeros of U'' in the bending range with `h` there: `(θ_fold, h(θ_fold))`.
    /// At `θ_in = h(θ_fold) / (n k_b)` a minimum merges with the peak at `θ_fold`.
    pub fn folds(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        (0..self.n_breaks).filter(|&i| self.is_fold[i]).map(|i| (self.breaks[i], self.values[i]))
    }

    /// Walks the pieces for level `b = n k_b θ_in`, reporting each stationary point's piece.
    /// `event(lo, hi, kind)`: for a simple root, its bracket; for a double root, `lo == hi`.
    #[inline]
    fn scan(&self, b: f64, mut event: impl FnMut(f64, f64, Kind)) {
        let scale = self.module.prebend_stiffness() * std::f64::consts::PI;
        let tol = 1e-12 * scale;
        let rel = |i: usize| {
            let v = self.values[i] - b;
            if v.abs() <= tol { 0.0 } else { v }
        };
        for k in 0..self.n_breaks - 1 {
            let (fa, fb) = (rel(k), rel(k + 1));
            let increasing = self.values[k + 1] > self.values[k];
            let kind = if increasing { Kind::Minimum } else { Kind::Maximum };
            if fa == 0.0 {
                if self.is_fold[k] {
                    event(self.breaks[k], self.breaks[k], Kind::Inflection);
                } else {
                    event(self.breaks[k], self.breaks[k], kind);
                }
            }
            if fa * fb < 0.0 {
                event(self.breaks[k], self.breaks[k + 1], kind);
            }
        }
        let last = self.n_breaks - 1;
        if rel(last) == 0.0 {
            let increasing = self.values[last] > self.values[last - 1];
            event(self.breaks[last], self.breaks[last], if increasing { Kind::Minimum } else { Kind::Maximum });
        }
    }

    /// The class at `θ_in` without locating the roots (comparisons only).
    #[inline]
    pub fn classify(&self, theta_in: f64) -> Class {
        let mut minima = 0usize;
        let mut inflections = 0usize;
        self.scan(self.module.prebend_stiffness() * theta_in, |_, _, kind| match kind {
            Kind::Minimum => minima += 1,
            Kind::Inflection => inflections += 1,
            Kind::Maximum => {}
        });
        class_from_counts(minima, inflections, theta_in)
    }

    /// The full forward solve at `θ_in` (rad).
    pub fn solve(&self, theta_in: f64) -> Equilibria {
        let module = self.module;
        let b = module.prebend_stiffness() * theta_in;
        let land = EnergyLandscape::new(module, Tuning { theta_in, l_c: self.l_c });
        let mut eq = Equilibria {
            tuning: land.tuning,
            points: [Stationary { theta: 0.0, energy: 0.0, kind: Kind::Minimum }; MAX_STATIONARY],
            len: 0,
            class: Class::NoEquilibrium,
        };
        let l_c = self.l_c;
        self.scan(b, |lo, hi, kind| {
            let theta = if lo == hi {
                lo
            } else {
                newton_bisect(
                    |t| {
                        let (h, dh) = restoring_moment(&module, l_c, t);
                        (h - b, dh)
                    },
                    lo,
                    hi,
                    ANGLE_TOL,
                )
            };
            if eq.len < MAX_STATIONARY {
                eq.points[eq.len] = Stationary { theta, energy: land.energy(theta), kind };
                eq.len += 1;
            }
        });
        let minima = eq.stationary().iter().filter(|p| p.kind == Kind::Minimum).count();
        let inflections = eq.stationary().iter().filter(|p| p.kind == Kind::Inflection).count();
        eq.class = class_from_counts(minima, inflections, theta_in);
        eq
    }
}

fn class_from_counts(minima: usize, inflections: usize, theta_in: f64) -> Class {
    match (minima, inflections) {
        (0, 0) => Class::NoEquilibrium,
        (_, i) if i > 0 => Class::Degenerate,
        (1, _) => Class::Monostable,
        (2, _) if theta_in.abs() <= SYMMETRY_TOL => Class::SymmetricBistable,
        (2, _) => Class::AsymmetricBistable,
        _ => Class::Multistable,
    }
}

/// The stationary points of U at one tuning and what they mean.
#[derive(Debug, Clone, Copy)]
pub struct Equilibria {
    pub tuning: Tuning,
    points: [Stationary; MAX_STATIONARY],
    len: usize,
    pub class: Class,
}

impl Equilibria {
    /// All stationary points in the bending range, ascending in θ.
    pub fn stationary(&self) -> &[Stationary] {
        &self.points[..self.len]
    }

    fn minima(&self) -> impl Iterator<Item = &Stationary> {
        self.stationary().iter().filter(|p| p.kind == Kind::Minimum)
    }

    /// The resting angles (minima), ascending, rad.
    pub fn resting_angles(&self) -> impl Iterator<Item = f64> + '_ {
        self.minima().map(|p| p.theta)
    }

    /// `(θ_l, θ_r)` when bistable.
    pub fn bistable_angles(&self) -> Option<(f64, f64)> {
        if !self.class.is_bistable() {
            return None;
        }
        let mut it = self.minima();
        Some((it.next()?.theta, it.next()?.theta))
    }

    /// The single resting angle when monostable or degenerate.
    pub fn single_angle(&self) -> Option<f64> {
        match self.class {
            Class::Monostable | Class::Degenerate => self.minima().next().map(|p| p.theta),
            _ => None,
        }
    }

    /// The energy peak between the two wells (bistable), or the merged point (degenerate).
    pub fn peak(&self) -> Option<Stationary> {
        match self.class {
            Class::SymmetricBistable | Class::AsymmetricBistable => {
                let (l, r) = self.bistable_angles()?;
                self.stationary().iter().copied().find(|p| p.kind == Kind::Maximum && p.theta > l && p.theta < r)
            }
            Class::Degenerate => self.stationary().iter().copied().find(|p| p.kind == Kind::Inflection),
            _ => None,
        }
    }

    /// `(E_bar^l, E_bar^r)`, J. On the boundary (degenerate) the vanished well's barrier is 0.
    pub fn barriers(&self) -> (Option<f64>, Option<f64>) {
        let Some(peak) = self.peak() else { return (None, None) };
        match self.class {
            Class::Degenerate => {
                let Some(min) = self.minima().next() else { return (None, None) };
                let rise = peak.energy - min.energy;
                if peak.theta < min.theta { (Some(0.0), Some(rise)) } else { (Some(rise), Some(0.0)) }
            }
            _ => {
                let mut it = self.minima();
                match (it.next(), it.next()) {
                    (Some(l), Some(r)) => (Some(peak.energy - l.energy), Some(peak.energy - r.energy)),
                    _ => (None, None),
                }
            }
        }
    }
}

/// Validates module and tuning, then solves the forward problem.
pub fn solve(module: &BistableModule, tuning: Tuning) -> Result<Equilibria> {
    module.validate()?;
    module.tuning_box.check(tuning)?;
    Ok(SpringProfile::new(module, tuning.l_c)?.solve(tuning.theta_in))
}

/// Like [`solve`] but without the tuning-box check (for calibration and plotting outside the box).
pub fn solve_unboxed(module: &BistableModule, tuning: Tuning) -> Result<Equilibria> {
    module.validate()?;
    crate::error::finite("theta_in", tuning.theta_in)?;
    Ok(SpringProfile::new(module, tuning.l_c)?.solve(tuning.theta_in))
}
