//! Calibration: least-squares fits of module parameters to observations (resting angles,
//! barriers, the symmetric threshold), with residuals and parameter uncertainties.
//!
//! The thesis prints `k_b`, `k_t`, `k_s` and `L_t` but not `L_e` or `L_in`. Fitting those two
//! to its six forward numbers (36.1 mm, 77.2, 35.0, 22.5 / 0.7 and 91.5 mJ) gives
//! [`THESIS_FORWARD_L_E_MM`] and [`THESIS_FORWARD_L_IN_MM`]; the tests rerun that fit.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

use crate::error::{BistableError, Result};
use crate::forward::{Class, solve_unboxed};
use crate::landscape::EnergyLandscape;
use crate::params::{BistableModule, Tuning};
use crate::phase::symmetric_threshold_lc;
use crate::units::{N_PER_M_PER_MJ_PER_MM2, deg_to_rad, j_to_mj, m_to_mm, mj_to_j, mm_to_m, rad_to_deg};

pub use crate::params::{THESIS_FORWARD_L_E_MM, THESIS_FORWARD_L_IN_MM};

/// A parameter that can be fitted, named by its module-file key (value in file units).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    KBMj,
    KTMj,
    KSMjPerMm2,
    LTMm,
    LEMm,
    LInMm,
}

impl Param {
    pub const ALL: [Param; 6] = [Param::KBMj, Param::KTMj, Param::KSMjPerMm2, Param::LTMm, Param::LEMm, Param::LInMm];

    /// The module-file key.
    pub fn key(self) -> &'static str {
        match self {
            Param::KBMj => "k_b_mj",
            Param::KTMj => "k_t_mj",
            Param::KSMjPerMm2 => "k_s_mj_per_mm2",
            Param::LTMm => "l_t_mm",
            Param::LEMm => "l_e_mm",
            Param::LInMm => "l_in_mm",
        }
    }

    pub fn from_key(key: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|p| p.key() == key).ok_or_else(|| {
            BistableError::ModuleFile(format!("cannot fit `{key}`; fittable: {}", Self::ALL.map(Param::key).join(", ")))
        })
    }

    /// Value in file units.
    pub fn get(self, m: &BistableModule) -> f64 {
        match self {
            Param::KBMj => j_to_mj(m.k_b),
            Param::KTMj => j_to_mj(m.k_t),
            Param::KSMjPerMm2 => m.k_s / N_PER_M_PER_MJ_PER_MM2,
            Param::LTMm => m_to_mm(m.l_t),
            Param::LEMm => m_to_mm(m.l_e),
            Param::LInMm => m_to_mm(m.l_in),
        }
    }

    pub fn set(self, m: &mut BistableModule, value: f64) {
        match self {
            Param::KBMj => m.k_b = mj_to_j(value),
            Param::KTMj => m.k_t = mj_to_j(value),
            Param::KSMjPerMm2 => m.k_s = value * N_PER_M_PER_MJ_PER_MM2,
            Param::LTMm => m.l_t = mm_to_m(value),
            Param::LEMm => m.l_e = mm_to_m(value),
            Param::LInMm => m.l_in = mm_to_m(value),
        }
    }
}

/// Which well a resting-angle or barrier observation refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
}

/// What was observed, in the thesis's units (deg, mm, mJ) so that files read naturally.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Observation {
    /// A resting angle at a tuning (for a monostable module, `side` says which sign).
    RestingAngle { theta_in_deg: f64, lc_mm: f64, side: Side, value_deg: f64, sigma_deg: f64 },
    /// An energy barrier at a tuning.
    Barrier { theta_in_deg: f64, lc_mm: f64, side: Side, value_mj: f64, sigma_mj: f64 },
    /// The cable length above which θ_in = 0 is monostable.
    SymmetricThreshold { value_mm: f64, sigma_mm: f64 },
}

/// A named observation with its source.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Labelled {
    pub label: String,
    #[serde(flatten)]
    pub observation: Observation,
}

impl Observation {
    fn sigma(&self) -> f64 {
        match *self {
            Observation::RestingAngle { sigma_deg, .. } => sigma_deg,
            Observation::Barrier { sigma_mj, .. } => sigma_mj,
            Observation::SymmetricThreshold { sigma_mm, .. } => sigma_mm,
        }
    }

    fn observed(&self) -> f64 {
        match *self {
            Observation::RestingAngle { value_deg, .. } => value_deg,
            Observation::Barrier { value_mj, .. } => value_mj,
            Observation::SymmetricThreshold { value_mm, .. } => value_mm,
        }
    }

    /// The unit of the observed and of the model value.
    pub fn unit(&self) -> &'static str {
        match self {
            Observation::RestingAngle { .. } => "deg",
            Observation::Barrier { .. } => "mJ",
            Observation::SymmetricThreshold { .. } => "mm",
        }
    }

    /// The model's value for this observation (file units). Where the model has no such
    /// well at that tuning it falls back to a smooth surrogate so the fit can move back:
    /// for an angle, one Newton step from the observed angle; for a barrier, zero.
    pub fn model(&self, module: &BistableModule) -> Result<f64> {
        match *self {
            Observation::RestingAngle { theta_in_deg, lc_mm, side, value_deg, .. } => {
                let tuning = Tuning::from_deg_mm(theta_in_deg, lc_mm);
                let eq = solve_unboxed(module, tuning)?;
                let target = deg_to_rad(value_deg);
                let wanted = match (eq.class, side) {
                    (c, Side::Left) if c.is_bistable() => eq.bistable_angles().map(|a| a.0),
                    (c, Side::Right) if c.is_bistable() => eq.bistable_angles().map(|a| a.1),
                    (Class::Monostable, _) => eq.single_angle(),
                    _ => None,
                };
                let theta = wanted.unwrap_or_else(|| {
                    let p = EnergyLandscape::new(*module, tuning).at(target);
                    target - p.slope / p.curvature.abs().max(module.linear_stiffness())
                });
                Ok(rad_to_deg(theta))
            }
            Observation::Barrier { theta_in_deg, lc_mm, side, .. } => {
                let eq = solve_unboxed(module, Tuning::from_deg_mm(theta_in_deg, lc_mm))?;
                let (l, r) = eq.barriers();
                let v = match side {
                    Side::Left => l,
                    Side::Right => r,
                };
                Ok(j_to_mj(v.unwrap_or(0.0)))
            }
            Observation::SymmetricThreshold { .. } => Ok(m_to_mm(symmetric_threshold_lc(module))),
        }
    }
}

/// One row of the fit's residual table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ResidualRow {
    pub label: String,
    pub unit: &'static str,
    pub observed: f64,
    pub model: f64,
    pub sigma: f64,
    /// (model - observed) / sigma
    pub normalized: f64,
}

/// A fitted parameter.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fitted {
    pub name: &'static str,
    pub value: f64,
    /// One standard deviation from the weighted Jacobian, scaled by sqrt(reduced chi²) when
    /// that exceeds 1 (so inconsistent data widen the error bars).
    pub std_dev: f64,
}

/// The outcome of [`calibrate`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Calibration {
    #[serde(skip)]
    pub module: BistableModule,
    pub parameters: Vec<Fitted>,
    pub residuals: Vec<ResidualRow>,
    /// Sum of squared normalized residuals.
    pub chi2: f64,
    /// Observations minus fitted parameters.
    pub dof: usize,
    pub evaluations: usize,
}

/// Residual table of `module` against `observations` (no fitting).
pub fn residuals(module: &BistableModule, observations: &[Labelled]) -> Result<Vec<ResidualRow>> {
    observations
        .iter()
        .map(|o| {
            let model = o.observation.model(module)?;
            let (observed, sigma) = (o.observation.observed(), o.observation.sigma());
            Ok(ResidualRow {
                label: o.label.clone(),
                unit: o.observation.unit(),
                observed,
                model,
                sigma,
                normalized: (model - observed) / sigma,
            })
        })
        .collect()
}

struct Problem<'a> {
    base: BistableModule,
    params: &'a [Param],
    observations: &'a [Labelled],
    x: DVector<f64>,
    evaluations: usize,
}

impl Problem<'_> {
    fn module_at(&self, x: &DVector<f64>) -> BistableModule {
        let mut m = self.base;
        for (p, &v) in self.params.iter().zip(x.iter()) {
            p.set(&mut m, v);
        }
        m
    }

    fn residual_vector(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        let m = self.module_at(x);
        let mut out = DVector::zeros(self.observations.len());
        for (i, o) in self.observations.iter().enumerate() {
            let model = o.observation.model(&m).ok()?;
            out[i] = (model - o.observation.observed()) / o.observation.sigma();
        }
        Some(out)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residual_vector(&self.x)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        jacobian(self, &self.x)
    }
}

fn jacobian(problem: &Problem<'_>, x: &DVector<f64>) -> Option<DMatrix<f64>> {
    let mut jac = DMatrix::zeros(problem.observations.len(), x.len());
    for k in 0..x.len() {
        let h = 1e-6 * x[k].abs().max(1e-3);
        let mut plus = x.clone();
        let mut minus = x.clone();
        plus[k] += h;
        minus[k] -= h;
        let rp = problem.residual_vector(&plus)?;
        let rm = problem.residual_vector(&minus)?;
        jac.set_column(k, &((rp - rm) / (2.0 * h)));
    }
    Some(jac)
}

/// Fits `params` of `start` to `observations` by Levenberg-Marquardt.
pub fn calibrate(start: &BistableModule, params: &[Param], observations: &[Labelled]) -> Result<Calibration> {
    start.validate()?;
    if params.is_empty() {
        return Err(BistableError::ModuleFile("choose at least one parameter to fit".into()));
    }
    if observations.len() < params.len() {
        return Err(BistableError::ModuleFile(format!(
            "{} observations cannot determine {} parameters",
            observations.len(),
            params.len()
        )));
    }
    for o in observations {
        let s = o.observation.sigma();
        if !(s.is_finite() && s > 0.0 && o.observation.observed().is_finite()) {
            return Err(BistableError::ModuleFile(format!(
                "observation `{}` needs a finite value and sigma > 0",
                o.label
            )));
        }
    }
    let x0 = DVector::from_iterator(params.len(), params.iter().map(|p| p.get(start)));
    let problem = Problem { base: *start, params, observations, x: x0, evaluations: 0 };
    let (problem, report) = LevenbergMarquardt::new().with_patience(200).minimize(problem);
    let fitted = problem.module_at(&problem.x);
    if !report.termination.was_successful() {
        return Err(BistableError::NoConvergence {
            what: "calibration",
            residual: report.objective_function,
            iterations: report.number_of_evaluations,
        });
    }
    fitted.validate()?;
    let rows = residuals(&fitted, observations)?;
    let chi2: f64 = rows.iter().map(|r| r.normalized * r.normalized).sum();
    let dof = observations.len() - params.len();
    let jac = jacobian(&problem, &problem.x).ok_or(BistableError::NoConvergence {
        what: "calibration Jacobian",
        residual: chi2,
        iterations: report.number_of_evaluations,
    })?;
    let inflate = if dof > 0 { (chi2 / dof as f64).max(1.0) } else { 1.0 };
    let cov = (jac.transpose() * &jac).try_inverse();
    let parameters = params
        .iter()
        .enumerate()
        .map(|(k, p)| Fitted {
            name: p.key(),
            value: p.get(&fitted),
            std_dev: cov.as_ref().map_or(f64::INFINITY, |c| (c[(k, k)] * inflate).sqrt()),
        })
        .collect();
    Ok(Calibration {
        module: fitted,
        parameters,
        residuals: rows,
        chi2,
        dof,
        evaluations: report.number_of_evaluations + problem.evaluations,
    })
}

/// The published observation sets the presets are fitted to.
pub mod published {
    use super::{Labelled, Observation, Side};

    fn barrier(label: &str, theta_in_deg: f64, lc_mm: f64, side: Side, value_mj: f64) -> Labelled {
        // printed to 0.1 mJ: rounding error is uniform on +-0.05, sd 0.05/sqrt(3)
        Labelled {
            label: label.into(),
            observation: Observation::Barrier { theta_in_deg, lc_mm, side, value_mj, sigma_mj: 0.05 / 3f64.sqrt() },
        }
    }

    fn angle(label: &str, theta_in_deg: f64, lc_mm: f64, side: Side, value_deg: f64) -> Labelled {
        // the tuning is printed to 0.01 deg / 0.01 mm (0.1 in 3.4.2): its rounding moves the
        // resting angle by up to about 0.1 deg
        Labelled {
            label: label.into(),
            observation: Observation::RestingAngle { theta_in_deg, lc_mm, side, value_deg, sigma_deg: 0.1 },
        }
    }

    /// The six forward-model numbers of sections 3.2.2, 3.4.1 and 3.4.3 that one parameter
    /// set reproduces (161.2 mJ is left out: see the crate docs).
    pub fn forward() -> Vec<Labelled> {
        vec![
            Labelled {
                label: "3.2.2 SB only below L_c = 36.1 mm".into(),
                observation: Observation::SymmetricThreshold { value_mm: 36.1, sigma_mm: 0.05 / 3f64.sqrt() },
            },
            barrier("3.4.1 kicker (-45 deg, 10 mm) E_l", -45.0, 10.0, Side::Left, 77.2),
            barrier("3.4.1 kicker (-22.5 deg, 18 mm) E_l", -22.5, 18.0, Side::Left, 35.0),
            barrier("3.4.3 crawler (-30 deg, 25 mm) E_l", -30.0, 25.0, Side::Left, 22.5),
            barrier("3.4.3 crawler (-30 deg, 25 mm) E_r", -30.0, 25.0, Side::Right, 0.7),
            barrier("3.4.3 crawler (-90 deg, 15 mm) E_l", -90.0, 15.0, Side::Left, 91.5),
        ]
    }

    /// The crawler's 161.2 mJ at (90 deg, 8 mm), which the forward calibration misses.
    pub fn crawler_right_barrier() -> Labelled {
        barrier("3.4.3 crawler (90 deg, 8 mm) E_r", 90.0, 8.0, Side::Right, 161.2)
    }

    /// The printed inverse solutions of sections 3.3.2 and 3.4.2 as resting-angle observations.
    pub fn inverse() -> Vec<Labelled> {
        vec![
            angle("3.3.2 Fig 3.8 (-57.39 deg, 27.11 mm) theta_l", -57.39, 27.11, Side::Left, -90.0),
            angle("3.3.2 Fig 3.8 (-57.39 deg, 27.11 mm) theta_r", -57.39, 27.11, Side::Right, 60.0),
            angle("3.4.2 arm module 1 (-88.4 deg, 13.4 mm) theta_l", -88.4, 13.4, Side::Left, -120.0),
            angle("3.4.2 arm module 1 (-88.4 deg, 13.4 mm) theta_r", -88.4, 13.4, Side::Right, 60.0),
            angle("3.4.2 arm module 2 (0 deg, 21.2 mm) theta_l", 0.0, 21.2, Side::Left, -90.0),
            angle("3.4.2 arm module 2 (0 deg, 21.2 mm) theta_r", 0.0, 21.2, Side::Right, 90.0),
        ]
    }
}
