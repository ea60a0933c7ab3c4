//! The Gaussian design distribution `p_phi(omega)` of Eqs. 4.4-4.7 over a task's design
//! vector (the reach tasks' SVJ stiffnesses, N·m/rad; the quadruped's leg stiffness, pull and
//! timing), with an optional linear dependence of the mean on the goal.
//!
//! `omega ~ N(mu + W x, diag(sigma^2))` where `x` is the goal's offset from the nominal goal
//! divided by the goal radius (zero for a fixed goal). `W = 0` is the thesis's distribution;
//! a learned `W` is the goal-conditioned design. The sample is clipped to each entry's bounds
//! ([`DesignSpace`]) before it is built; the raw sample is kept for the score function
//! (Eqs. 4.6-4.7 are the log-density of the unclipped Gaussian).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::{Result, STIFFNESS_BOUNDS, invalid};

/// The design a task builds when none is drawn: the configured stiffness (3 per module,
/// N·m/rad, within the bounds) or 1.0 N·m/rad everywhere.
pub(crate) fn default_stiffness(configured: &Option<Vec<f64>>, modules: usize) -> Result<Vec<f64>> {
    let s = match configured {
        Some(s) if s.len() == 3 * modules => s.clone(),
        Some(s) => {
            return Err(invalid(format!(
                "stiffness has {} entries for {modules} modules (3 per module, N·m/rad)",
                s.len()
            )));
        }
        None => vec![1.0; 3 * modules],
    };
    DesignSpace::stiffness(s.len()).check(&s)?;
    Ok(s)
}

/// What a task's design vector may hold: each entry's bounds, and the names that messages
/// refuse a value by (so that one check serves a stiffness vector and a mixed-unit design).
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSpace {
    /// What the vector is called in messages (`stiffness`, `design`).
    label: &'static str,
    /// Each entry's name (`stiffness[4]`, `displacement_mm`).
    names: Vec<String>,
    /// The unit messages append to values ("" where the names carry theirs).
    unit: &'static str,
    /// `[lo, hi]` of each entry.
    bounds: Vec<[f64; 2]>,
    /// What a vector of the wrong length is told to give.
    shape: String,
}

impl DesignSpace {
    /// The reach tasks' design: `n` SVJ stiffnesses (3 per module) within [`STIFFNESS_BOUNDS`].
    pub fn stiffness(n: usize) -> Self {
        Self {
            label: "stiffness",
            names: (0..n).map(|j| format!("stiffness[{j}]")).collect(),
            unit: " N·m/rad",
            bounds: vec![STIFFNESS_BOUNDS; n],
            shape: format!("this arm has {n} SVJs (3 per module, N·m/rad)"),
        }
    }

    /// A design of named entries (each name with its unit) and their bounds.
    pub fn named(names: &[&str], bounds: &[[f64; 2]]) -> Self {
        debug_assert_eq!(names.len(), bounds.len());
        Self {
            label: "design",
            names: names.iter().map(|n| n.to_string()).collect(),
            unit: "",
            bounds: bounds.to_vec(),
            shape: format!("give {} ({})", names.len(), names.join(", ")),
        }
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.bounds.len()
    }

    /// Always false for a task's design (at least one entry).
    pub fn is_empty(&self) -> bool {
        self.bounds.is_empty()
    }

    /// Each entry's name.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Each entry's `[lo, hi]`.
    pub fn bounds(&self) -> &[[f64; 2]] {
        &self.bounds
    }

    /// Refuses a design vector of the wrong length, or an entry outside its bounds, by name.
    pub fn check(&self, values: &[f64]) -> Result<()> {
        if values.len() != self.len() {
            return Err(invalid(format!("{} has {} entries: {}", self.label, values.len(), self.shape)));
        }
        for ((v, [lo, hi]), name) in values.iter().zip(&self.bounds).zip(&self.names) {
            if !v.is_finite() || v < lo || v > hi {
                return Err(invalid(format!("{name} = {v}{}: the design range is [{lo}, {hi}]", self.unit)));
            }
        }
        Ok(())
    }
}

/// See the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignDistribution {
    /// `mu`, one per design entry (its unit).
    pub mean: Vec<f64>,
    /// `sigma` (0: the entry is fixed at the mean).
    pub std: Vec<f64>,
    /// `W`, row-major `len x 3`, per unit of normalised goal offset.
    pub goal_gain: Vec<f64>,
    /// `[lo, hi]` of each entry: the clip of every sample.
    pub bounds: Vec<[f64; 2]>,
}

impl DesignDistribution {
    /// A fixed SVJ-stiffness design (zero spread).
    pub fn fixed(stiffness: &[f64]) -> Result<Self> {
        Self::fixed_within(&DesignSpace::stiffness(stiffness.len()), stiffness)
    }

    /// A fixed design of `space` (zero spread).
    pub fn fixed_within(space: &DesignSpace, values: &[f64]) -> Result<Self> {
        let n = values.len();
        Self::within(space, values.to_vec(), vec![0.0; n], vec![0.0; 3 * n])
    }

    /// A distribution over SVJ stiffnesses (N·m/rad, within [`STIFFNESS_BOUNDS`]).
    pub fn new(mean: Vec<f64>, std: Vec<f64>, goal_gain: Vec<f64>) -> Result<Self> {
        Self::within(&DesignSpace::stiffness(mean.len()), mean, std, goal_gain)
    }

    /// A distribution over the entries of `space`. Checks the sizes and ranges: means within
    /// the bounds; spreads in [0, 5 (hi - lo)] and gains within 50 (hi - lo) (past those a
    /// draw is nearly always a bound).
    pub fn within(space: &DesignSpace, mean: Vec<f64>, std: Vec<f64>, goal_gain: Vec<f64>) -> Result<Self> {
        let n = space.len();
        if n == 0 || mean.len() != n || std.len() != n || goal_gain.len() != 3 * n {
            return Err(invalid(format!(
                "design distribution: {} means, {} spreads and {} goal gains for a design of {n}; give n, n and 3n",
                mean.len(),
                std.len(),
                goal_gain.len()
            )));
        }
        for (j, (([lo, hi], name), (m, s))) in
            space.bounds.iter().zip(&space.names).zip(mean.iter().zip(&std)).enumerate()
        {
            let unit = space.unit;
            if !m.is_finite() || m < lo || m > hi {
                return Err(invalid(format!("design mean {name} = {m}{unit}: must be within [{lo}, {hi}]")));
            }
            let spread = 5.0 * (hi - lo);
            if !s.is_finite() || *s < 0.0 || *s > spread {
                return Err(invalid(format!("design std {name} = {s}{unit}: must be within [0, {spread}]")));
            }
            let gain = 50.0 * (hi - lo);
            if let Some(w) = goal_gain[3 * j..3 * j + 3].iter().find(|w| !w.is_finite() || w.abs() > gain) {
                return Err(invalid(format!("design goal gain of {name} = {w}: must be finite, |w| <= {gain}")));
            }
        }
        Ok(Self { mean, std, goal_gain, bounds: space.bounds.clone() })
    }

    /// Number of design parameters.
    pub fn len(&self) -> usize {
        self.mean.len()
    }

    /// Always false (a distribution has at least one entry).
    pub fn is_empty(&self) -> bool {
        self.mean.is_empty()
    }

    /// Draws one design for normalised goal offset `x`: `raw` gets the Gaussian sample,
    /// `clipped` the design that is built. Draws one normal per entry with non-zero
    /// spread (a fixed design consumes no random numbers).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, x: [f64; 3], raw: &mut [f64], clipped: &mut [f64]) {
        for j in 0..self.mean.len() {
            let w = &self.goal_gain[3 * j..3 * j + 3];
            let mu = self.mean[j] + w[0] * x[0] + w[1] * x[1] + w[2] * x[2];
            let z: f64 = if self.std[j] > 0.0 { StandardNormal.sample(rng) } else { 0.0 };
            raw[j] = mu + self.std[j] * z;
            let [lo, hi] = self.bounds[j];
            clipped[j] = raw[j].clamp(lo, hi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn samples_have_the_stated_moments_and_are_clipped() {
        let d = DesignDistribution::new(vec![1.0, 2.4], vec![0.2, 0.5], vec![0.0, 0.0, 0.0, 0.3, 0.0, 0.0]).expect("d");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut raw, mut clip) = ([0.0; 2], [0.0; 2]);
        let n = 20_000;
        let (mut s0, mut s00, mut over) = (0.0, 0.0, 0);
        for _ in 0..n {
            d.sample(&mut rng, [1.0, 0.0, 0.0], &mut raw, &mut clip);
            s0 += raw[0];
            s00 += raw[0] * raw[0];
            assert!(clip[1] <= 2.5 && clip[1] >= 0.4);
            over += usize::from(raw[1] > 2.5);
        }
        let mean = s0 / n as f64;
        let std = (s00 / n as f64 - mean * mean).sqrt();
        assert!((mean - 1.0).abs() < 0.01 && (std - 0.2).abs() < 0.01, "{mean} {std}");
        // Entry 1's mean is 2.4 + 0.3 = 2.7 at x = 1: most raw samples lie above the bound.
        assert!(over > n / 2);
    }

    #[test]
    fn bad_distributions_are_refused() {
        assert!(DesignDistribution::new(vec![3.0], vec![0.1], vec![0.0; 3]).is_err());
        assert!(DesignDistribution::new(vec![1.0], vec![-0.1], vec![0.0; 3]).is_err());
        assert!(DesignDistribution::new(vec![1.0], vec![0.1], vec![0.0; 2]).is_err());
        assert!(DesignDistribution::new(vec![f64::NAN], vec![0.1], vec![0.0; 3]).is_err());
    }

    #[test]
    fn each_entry_has_its_own_bounds_and_is_refused_by_name() {
        let space = DesignSpace::named(&["pull_mm", "cycle_s"], &[[2.0, 8.0], [0.6, 3.6]]);
        let d = DesignDistribution::within(&space, vec![7.9, 0.7], vec![3.0, 1.0], vec![0.0; 6]).expect("d");
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut raw, mut clip) = ([0.0; 2], [0.0; 2]);
        for _ in 0..1000 {
            d.sample(&mut rng, [0.0; 3], &mut raw, &mut clip);
            assert!((2.0..=8.0).contains(&clip[0]) && (0.6..=3.6).contains(&clip[1]), "{clip:?}");
        }
        let e = DesignDistribution::within(&space, vec![5.0, 9.0], vec![0.0; 2], vec![0.0; 6]).unwrap_err();
        assert!(e.to_string().contains("cycle_s"), "{e}");
        let e = space.check(&[9.0, 1.0]).unwrap_err().to_string();
        assert!(e.contains("pull_mm = 9") && e.contains("[2, 8]"), "{e}");
        assert!(space.check(&[5.0]).unwrap_err().to_string().contains("give 2 (pull_mm, cycle_s)"));
    }
}
