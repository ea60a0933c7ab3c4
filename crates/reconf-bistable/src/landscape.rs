//! The energy landscape U(theta) of Eq. 3.4 with the anchor geometry of Eq. 3.5, and its
//! first two derivatives (Eq. 3.7), exact everywhere including theta = 0 and the slack kink.
//!
//! Eq. 3.5 simplifies: with `l = sqrt(L_e² + L_t²/θ²)` and `α = atan(|θ| L_e / L_t)`,
//! `2 l sin(|θ|/2 + α) = 2 L_t sin(θ/2)/θ + 2 L_e cos(θ/2)`, an even, analytic function of θ
//! whose value at 0 is the printed `2 L_e + L_t`. We evaluate that form (a Taylor series for
//! |θ| < 0.05 where `sin(θ/2)/θ` would cancel) and test it against the printed form.

use crate::params::{BistableModule, Tuning};

/// Below this |θ| the sinc-like terms use their Taylor series (error < 1e-19).
const SERIES_BELOW: f64 = 0.05;

/// Anchor distance L(θ) between P and Q and its first two derivatives, m, m/rad, m/rad².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnchorDistance {
    pub l: f64,
    pub dl: f64,
    pub ddl: f64,
}

/// `g(θ) = sin(θ/2)/θ` and its first two derivatives.
#[inline]
fn half_sinc(theta: f64) -> (f64, f64, f64) {
    if theta.abs() < SERIES_BELOW {
        let x2 = theta * theta;
        // sin(x/2)/x = sum (-1)^k x^(2k) / (2^(2k+1) (2k+1)!)
        const C1: f64 = 1.0 / 48.0;
        const C2: f64 = 1.0 / 3840.0;
        const C3: f64 = 1.0 / 645_120.0;
        const C4: f64 = 1.0 / 185_794_560.0;
        let g = 0.5 - x2 * (C1 - x2 * (C2 - x2 * (C3 - x2 * C4)));
        let dg = theta * (-2.0 * C1 + x2 * (4.0 * C2 - x2 * (6.0 * C3 - x2 * 8.0 * C4)));
        let ddg = -2.0 * C1 + x2 * (12.0 * C2 - x2 * (30.0 * C3 - x2 * 56.0 * C4));
        (g, dg, ddg)
    } else {
        let (s, c) = (0.5 * theta).sin_cos();
        let inv = 1.0 / theta;
        let g = s * inv;
        let dg = (0.5 * c - g) * inv;
        let ddg = -0.25 * s * inv - c * inv * inv + 2.0 * s * inv * inv * inv;
        (g, dg, ddg)
    }
}

/// L(θ) of Eq. 3.5 for beam length `l_t` and anchor offset `l_e` (both m).
#[inline]
pub fn anchor_distance(l_t: f64, l_e: f64, theta: f64) -> AnchorDistance {
    let (g, dg, ddg) = half_sinc(theta);
    let (s, c) = (0.5 * theta).sin_cos();
    AnchorDistance {
        l: 2.0 * l_t * g + 2.0 * l_e * c,
        dl: 2.0 * l_t * dg - l_e * s,
        ddl: 2.0 * l_t * ddg - 0.5 * l_e * c,
    }
}

/// Eq. 3.5 and the printed L'(θ) exactly as typeset, for checking the simplified form.
pub fn anchor_distance_as_printed(l_t: f64, l_e: f64, theta: f64) -> (f64, f64) {
    if theta == 0.0 {
        return (2.0 * l_e + l_t, 0.0);
    }
    let a = theta.abs();
    let l = (l_e * l_e + l_t * l_t / (theta * theta)).sqrt();
    let alpha = (a * l_e / l_t).atan();
    let big_l = 2.0 * l * (a / 2.0 + alpha).sin();
    let dl = (-2.0 * l_t * l_t / (l * a.powi(3)) * (a / 2.0 + alpha).sin()
        + l * (a / 2.0 + alpha).cos() * (1.0 + 2.0 * l_e * l_t / (theta * theta * l * l)))
        * theta.signum();
    (big_l, dl)
}

/// U, U', U'' and the spring extension at one bending angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandscapePoint {
    /// Total strain energy U, J.
    pub energy: f64,
    /// U' = dU/dθ, J/rad (the moment the module resists with).
    pub slope: f64,
    /// U'', J/rad². At the slack kink (Δ = 0 exactly) this is the taut-side limit.
    pub curvature: f64,
    /// Spring extension Δ = max(0, L - L_c - L_in), m.
    pub extension: f64,
    /// Beam part `n/2 k_b (θ - θ_in)²`, J.
    pub beam_energy: f64,
    /// Tube part `n/2 k_t θ²`, J.
    pub tube_energy: f64,
    /// Spring part `k_s Δ² / 2`, J.
    pub spring_energy: f64,
}

/// The energy landscape of one module at one tuning (Eq. 3.4, read literally: `n_beams`
/// beams and as many tubes, each with its own stiffness).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyLandscape {
    pub module: BistableModule,
    pub tuning: Tuning,
}

impl EnergyLandscape {
    pub fn new(module: BistableModule, tuning: Tuning) -> Self {
        Self { module, tuning }
    }

    /// Everything at θ (rad).
    #[inline]
    pub fn at(&self, theta: f64) -> LandscapePoint {
        let m = &self.module;
        let n = f64::from(m.n_beams);
        let geo = anchor_distance(m.l_t, m.l_e, theta);
        let stretch = geo.l - self.tuning.l_c - m.l_in;
        let d = stretch.max(0.0);
        let taut = stretch >= 0.0;
        let bend = theta - self.tuning.theta_in;
        let beam_energy = 0.5 * n * m.k_b * bend * bend;
        let tube_energy = 0.5 * n * m.k_t * theta * theta;
        let spring_energy = 0.5 * m.k_s * d * d;
        let slope = n * m.k_t * theta + n * m.k_b * bend + m.k_s * d * geo.dl;
        let curvature = m.linear_stiffness() + if taut { m.k_s * (geo.dl * geo.dl + d * geo.ddl) } else { 0.0 };
        LandscapePoint {
            energy: beam_energy + tube_energy + spring_energy,
            slope,
            curvature,
            extension: d,
            beam_energy,
            tube_energy,
            spring_energy,
        }
    }

    pub fn energy(&self, theta: f64) -> f64 {
        self.at(theta).energy
    }

    pub fn slope(&self, theta: f64) -> f64 {
        self.at(theta).slope
    }

    pub fn curvature(&self, theta: f64) -> f64 {
        self.at(theta).curvature
    }
}

/// The part of U'(θ) that does not depend on θ_in: `h(θ) = n(k_t + k_b)θ + k_s Δ(θ) L'(θ)`.
/// Stationary points are where `h(θ) = n k_b θ_in`, so for one cable length the whole
/// (θ_in) family shares one curve h, and h' = U''. Returns (h, h').
#[inline]
pub fn restoring_moment(module: &BistableModule, l_c: f64, theta: f64) -> (f64, f64) {
    let geo = anchor_distance(module.l_t, module.l_e, theta);
    let stretch = geo.l - l_c - module.l_in;
    let a = module.linear_stiffness();
    if stretch >= 0.0 {
        (a * theta + module.k_s * stretch * geo.dl, a + module.k_s * (geo.dl * geo.dl + stretch * geo.ddl))
    } else {
        (a * theta, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplified_l_matches_printed_eq_3_5_and_its_derivative() {
        let (lt, le) = (0.038, 0.02);
        for i in -320..=320 {
            let theta = f64::from(i) * 0.01;
            let ours = anchor_distance(lt, le, theta);
            let (l, dl) = anchor_distance_as_printed(lt, le, theta);
            assert!((ours.l - l).abs() < 1e-14, "L at {theta}: {} vs {}", ours.l, l);
            assert!((ours.dl - dl).abs() < 1e-12, "L' at {theta}: {} vs {}", ours.dl, dl);
        }
    }

    #[test]
    fn derivatives_match_finite_differences_across_the_series_switch() {
        let (lt, le) = (0.038, 0.02);
        for &theta in &[0.0, 1e-6, 0.01, 0.049_999, 0.050_001, 0.3, 1.5, -2.7] {
            let h = 1e-5;
            let p = anchor_distance(lt, le, theta + h);
            let m = anchor_distance(lt, le, theta - h);
            let c = anchor_distance(lt, le, theta);
            assert!(((p.l - m.l) / (2.0 * h) - c.dl).abs() < 1e-9, "dL at {theta}");
            assert!(((p.dl - m.dl) / (2.0 * h) - c.ddl).abs() < 1e-8, "ddL at {theta}");
        }
        let at0 = anchor_distance(lt, le, 0.0);
        assert!((at0.l - (2.0 * le + lt)).abs() < 1e-16);
        assert_eq!(at0.dl, 0.0);
        assert!((at0.ddl + (lt / 12.0 + le / 2.0)).abs() < 1e-16);
    }

    #[test]
    fn slope_and_curvature_are_derivatives_of_energy() {
        let module = BistableModule::default();
        let land = EnergyLandscape::new(module, Tuning::from_deg_mm(-30.0, 20.0));
        for i in -27..=27 {
            let theta = f64::from(i) * 0.1 + 0.013;
            let h = 1e-6;
            let fd = (land.energy(theta + h) - land.energy(theta - h)) / (2.0 * h);
            assert!((fd - land.slope(theta)).abs() < 1e-8, "U' at {theta}");
            let fd2 = (land.slope(theta + h) - land.slope(theta - h)) / (2.0 * h);
            // away from the kink the curvature is smooth
            if (land.at(theta + 1e-4).extension > 0.0) == (land.at(theta - 1e-4).extension > 0.0) {
                assert!((fd2 - land.curvature(theta)).abs() < 1e-6, "U'' at {theta}");
            }
        }
    }
}
