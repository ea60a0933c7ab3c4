//! The Gaussian design distribution `p_phi(omega)` of Eqs. 4.4-4.7 over the SVJ stiffness
//! vector (N·m/rad), with an optional linear dependence of the mean on the goal.
//!
//! `omega ~ N(mu + W x, diag(sigma^2))` where `x` is the goal's offset from the nominal goal
//! divided by the goal radius (zero for a fixed goal). `W = 0` is the thesis's distribution;
//! a learned `W` is the goal-conditioned design. The sample is clipped to the stiffness
//! bounds before it is built; the raw sample is kept for the score function (Eqs. 4.6-4.7
//! are the log-density of the unclipped Gaussian).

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
    DesignDistribution::fixed(&s)?;
    Ok(s)
}

/// See the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignDistribution {
    /// `mu`, N·m/rad, one per SVJ.
    pub mean: Vec<f64>,
    /// `sigma`, N·m/rad (0: the design is fixed at the mean).
    pub std: Vec<f64>,
    /// `W`, row-major `len x 3`, N·m/rad per unit of normalised goal offset.
    pub goal_gain: Vec<f64>,
}

impl DesignDistribution {
    /// A fixed design (zero spread).
    pub fn fixed(stiffness: &[f64]) -> Result<Self> {
        Self::new(stiffness.to_vec(), vec![0.0; stiffness.len()], vec![0.0; 3 * stiffness.len()])
    }

    /// Checks the sizes and ranges: means within the stiffness bounds, spreads in [0, 10].
    pub fn new(mean: Vec<f64>, std: Vec<f64>, goal_gain: Vec<f64>) -> Result<Self> {
        let n = mean.len();
        if n == 0 || std.len() != n || goal_gain.len() != 3 * n {
            return Err(invalid(format!(
                "design distribution: {} means, {} spreads and {} goal gains; give n, n and 3n",
                n,
                std.len(),
                goal_gain.len()
            )));
        }
        let [lo, hi] = STIFFNESS_BOUNDS;
        for (j, m) in mean.iter().enumerate() {
            if !m.is_finite() || *m < lo || *m > hi {
                return Err(invalid(format!("design mean[{j}] = {m} N·m/rad: must be within [{lo}, {hi}]")));
            }
        }
        for (j, s) in std.iter().enumerate() {
            if !s.is_finite() || *s < 0.0 || *s > 10.0 {
                return Err(invalid(format!("design std[{j}] = {s} N·m/rad: must be within [0, 10]")));
            }
        }
        for (j, w) in goal_gain.iter().enumerate() {
            if !w.is_finite() || w.abs() > 100.0 {
                return Err(invalid(format!("design goal gain[{j}] = {w}: must be finite, |w| <= 100")));
            }
        }
        Ok(Self { mean, std, goal_gain })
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
    /// `clipped` the stiffness that is built. Draws one normal per entry with non-zero
    /// spread (a fixed design consumes no random numbers).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, x: [f64; 3], raw: &mut [f64], clipped: &mut [f64]) {
        let [lo, hi] = STIFFNESS_BOUNDS;
        for j in 0..self.mean.len() {
            let w = &self.goal_gain[3 * j..3 * j + 3];
            let mu = self.mean[j] + w[0] * x[0] + w[1] * x[1] + w[2] * x[2];
            let z: f64 = if self.std[j] > 0.0 { StandardNormal.sample(rng) } else { 0.0 };
            raw[j] = mu + self.std[j] * z;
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
}
