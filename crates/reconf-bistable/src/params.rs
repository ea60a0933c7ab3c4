//! Module parameters: the validated [`BistableModule`], its tuning box, presets, and the
//! unit-named TOML / `NAME=VALUE` description used at the edges.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::error::{BistableError, Result, finite};
use crate::units::{N_PER_M_PER_MJ_PER_MM2, deg_to_rad, mj_to_j, mm_to_m, rad_to_deg};

/// `L_e` of [`Preset::ThesisForward`], mm: fitted to the thesis's printed forward numbers
/// (the calibration module documents the fit and its tests rerun it).
pub const THESIS_FORWARD_L_E_MM: f64 = 19.9807;
/// `L_in` of [`Preset::ThesisForward`], mm.
pub const THESIS_FORWARD_L_IN_MM: f64 = 31.9548;

/// Largest length accepted in a module description (l_t, l_e, l_in, l_c_max), m.
pub const MAX_LENGTH: f64 = 1.0;
/// Largest beam or tube bending stiffness accepted, J/rad² (1e5 mJ/rad²).
pub const MAX_BENDING_STIFFNESS: f64 = 100.0;
/// Largest spring stiffness accepted, N/m (1e3 mJ/mm²).
pub const MAX_SPRING_STIFFNESS: f64 = 1e6;

/// The two tuning parameters of section 3.1: the beams' initial bend and the cable length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tuning {
    /// Initial bending angle of the shape-morphing beams, rad.
    pub theta_in: f64,
    /// Length of the adjustable cable, m.
    pub l_c: f64,
}

impl Tuning {
    /// From the thesis's units (degrees, millimetres).
    pub fn from_deg_mm(theta_in_deg: f64, lc_mm: f64) -> Self {
        Self { theta_in: deg_to_rad(theta_in_deg), l_c: mm_to_m(lc_mm) }
    }
}

/// Where the tuning parameters may go (closed box; the thesis states the open box
/// (-pi, pi) x (8, 40) mm but draws its boundaries 1-3 on the edges, so the edges are allowed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TuningBox {
    /// rad
    pub theta_in_min: f64,
    /// rad
    pub theta_in_max: f64,
    /// m
    pub l_c_min: f64,
    /// m
    pub l_c_max: f64,
}

impl TuningBox {
    /// Whether `tuning` lies in the box (edges included, with a relative slack of 1e-9).
    pub fn contains(&self, tuning: Tuning) -> bool {
        let eps_t = 1e-9 * (self.theta_in_max - self.theta_in_min);
        let eps_l = 1e-9 * (self.l_c_max - self.l_c_min);
        tuning.theta_in >= self.theta_in_min - eps_t
            && tuning.theta_in <= self.theta_in_max + eps_t
            && tuning.l_c >= self.l_c_min - eps_l
            && tuning.l_c <= self.l_c_max + eps_l
    }

    /// The error for a tuning outside the box, in the thesis's units.
    pub fn check(&self, tuning: Tuning) -> Result<()> {
        finite("theta_in", tuning.theta_in)?;
        finite("l_c", tuning.l_c)?;
        if self.contains(tuning) {
            return Ok(());
        }
        Err(BistableError::OutsideTuningBox(format!(
            "theta_in = {} deg, L_c = {} mm; the box is theta_in in [{:.1}, {:.1}] deg, L_c in [{:.1}, {:.1}] mm",
            crate::units::Readable(rad_to_deg(tuning.theta_in)),
            crate::units::Readable(tuning.l_c * 1e3),
            rad_to_deg(self.theta_in_min),
            rad_to_deg(self.theta_in_max),
            self.l_c_min * 1e3,
            self.l_c_max * 1e3
        )))
    }
}

/// A tunable bistable module (section 3.2): `n_beams` shape-morphing beams, each in a
/// silicone tube, plus one spring on an adjustable cable. SI units throughout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BistableModule {
    /// Bending stiffness of one beam, J/rad² (thesis: 8.296 mJ).
    pub k_b: f64,
    /// Bending stiffness of one tube, J/rad² (thesis: 1.620 mJ).
    pub k_t: f64,
    /// Spring stiffness, N/m (thesis: 0.1518 mJ/mm² = 151.8 N/m).
    pub k_s: f64,
    /// Beam / tube length `L_t`, m (thesis: 38 mm).
    pub l_t: f64,
    /// Offset `L_e` from a beam end to the spring's anchor (P or Q), m. Not printed: calibrated.
    pub l_e: f64,
    /// Spring nominal length `L_in`, m. Not printed: calibrated.
    pub l_in: f64,
    /// Number of beams, which equals the number of tubes (Eq. 3.4 reads two of each).
    pub n_beams: u32,
    /// Where `theta_in` and `L_c` may be tuned.
    pub tuning_box: TuningBox,
    /// Bending range in which stationary points are sought, rad (thesis uses (-160, 160) deg).
    pub bend_min: f64,
    /// rad
    pub bend_max: f64,
}

/// Named parameter sets. See the crate docs for where each comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Printed constants, Eq. 3.4 read literally (two beams, two tubes), `L_t` = 38 mm, and
    /// `L_e`, `L_in` fitted to the six forward numbers of sections 3.2.2, 3.4.1 and 3.4.3.
    ThesisForward,
    /// Printed constants with the round values `L_e` = 20 mm, `L_in` = 32 mm.
    ThesisRound,
}

impl Preset {
    pub const ALL: [Preset; 2] = [Preset::ThesisForward, Preset::ThesisRound];

    pub fn name(self) -> &'static str {
        match self {
            Preset::ThesisForward => "thesis-forward",
            Preset::ThesisRound => "thesis-round",
        }
    }

    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name).ok_or_else(|| {
            BistableError::ModuleFile(format!(
                "unknown preset `{name}`; known presets: {}",
                Self::ALL.map(Preset::name).join(", ")
            ))
        })
    }

    pub fn module(self) -> BistableModule {
        let base = BistableModule::printed_constants();
        match self {
            Preset::ThesisForward => {
                BistableModule { l_e: mm_to_m(THESIS_FORWARD_L_E_MM), l_in: mm_to_m(THESIS_FORWARD_L_IN_MM), ..base }
            }
            Preset::ThesisRound => base,
        }
    }
}

impl Default for BistableModule {
    /// The thesis prototype, [`Preset::ThesisForward`].
    fn default() -> Self {
        Preset::ThesisForward.module()
    }
}

impl BistableModule {
    /// The printed constants of section 3.2 with `L_e`, `L_in` not yet calibrated (set to
    /// 20 mm and 32 mm, the round values the forward numbers suggest).
    pub fn printed_constants() -> Self {
        Self {
            k_b: mj_to_j(8.296),
            k_t: mj_to_j(1.620),
            k_s: 0.1518 * N_PER_M_PER_MJ_PER_MM2,
            l_t: mm_to_m(38.0),
            l_e: mm_to_m(20.0),
            l_in: mm_to_m(32.0),
            n_beams: 2,
            tuning_box: TuningBox {
                theta_in_min: -PI,
                theta_in_max: PI,
                l_c_min: mm_to_m(8.0),
                l_c_max: mm_to_m(40.0),
            },
            bend_min: deg_to_rad(-160.0),
            bend_max: deg_to_rad(160.0),
        }
    }

    /// Checks every field; the solvers assume a module that passed this.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, v: f64| -> Result<()> {
            finite(name, v)?;
            if v > 0.0 {
                Ok(())
            } else {
                Err(BistableError::InvalidParameter { name, value: v, reason: "must be > 0".into() })
            }
        };
        let non_negative = |name: &'static str, v: f64| -> Result<()> {
            finite(name, v)?;
            if v >= 0.0 {
                Ok(())
            } else {
                Err(BistableError::InvalidParameter { name, value: v, reason: "must be >= 0".into() })
            }
        };
        positive("k_b", self.k_b)?;
        non_negative("k_t", self.k_t)?;
        positive("k_s", self.k_s)?;
        positive("l_t", self.l_t)?;
        non_negative("l_e", self.l_e)?;
        positive("l_in", self.l_in)?;
        // Plausible physical bounds (the prototype: k_b = 8.3 mJ/rad², lengths of 20-38 mm):
        // a module of a metre or a stiffness a million times the prototype's is a typo.
        let at_most = |name: &'static str, v: f64, max: f64, what: &str| -> Result<()> {
            if v <= max {
                Ok(())
            } else {
                Err(BistableError::InvalidParameter { name, value: v, reason: format!("must be at most {what}") })
            }
        };
        // Reported in the description's own units (the keys of a module file).
        for (name, v) in
            [("l_t_mm", self.l_t), ("l_e_mm", self.l_e), ("l_in_mm", self.l_in), ("lc_max_mm", self.tuning_box.l_c_max)]
        {
            at_most(name, v * 1e3, MAX_LENGTH * 1e3, "1000 mm")?;
        }
        at_most("k_b_mj", self.k_b * 1e3, MAX_BENDING_STIFFNESS * 1e3, "1e5 mJ/rad² (100 J/rad²)")?;
        at_most("k_t_mj", self.k_t * 1e3, MAX_BENDING_STIFFNESS * 1e3, "1e5 mJ/rad² (100 J/rad²)")?;
        at_most("k_s_mj_per_mm2", self.k_s * 1e-3, MAX_SPRING_STIFFNESS * 1e-3, "1e3 mJ/mm² (1e6 N/m)")?;
        if self.n_beams == 0 || self.n_beams > 16 {
            return Err(BistableError::InvalidParameter {
                name: "n_beams",
                value: f64::from(self.n_beams),
                reason: "must be between 1 and 16".into(),
            });
        }
        let b = &self.tuning_box;
        for (name, v) in [
            ("theta_in_min", b.theta_in_min),
            ("theta_in_max", b.theta_in_max),
            ("l_c_min", b.l_c_min),
            ("l_c_max", b.l_c_max),
            ("bend_min", self.bend_min),
            ("bend_max", self.bend_max),
        ] {
            finite(name, v)?;
        }
        let ordered = |lo_name: &'static str, lo: f64, hi: f64| -> Result<()> {
            if lo < hi {
                Ok(())
            } else {
                Err(BistableError::InvalidParameter {
                    name: lo_name,
                    value: lo,
                    reason: format!("range is inverted or empty (max is {hi})"),
                })
            }
        };
        ordered("theta_in_min", b.theta_in_min, b.theta_in_max)?;
        ordered("l_c_min", b.l_c_min, b.l_c_max)?;
        ordered("bend_min", self.bend_min, self.bend_max)?;
        if b.theta_in_min < -PI - 1e-12 || b.theta_in_max > PI + 1e-12 {
            return Err(BistableError::InvalidParameter {
                name: "theta_in_min/max",
                value: rad_to_deg(b.theta_in_min.min(-b.theta_in_max)),
                reason: "the tuning range of theta_in must lie within [-180, 180] deg".into(),
            });
        }
        if b.l_c_min < 0.0 {
            return Err(BistableError::InvalidParameter {
                name: "l_c_min",
                value: b.l_c_min,
                reason: "a cable length cannot be negative".into(),
            });
        }
        // The anchor distance L(theta) falls monotonically in |theta| only below 2 pi; the
        // slack/taut split of the solver relies on it.
        if self.bend_min <= -2.0 * PI || self.bend_max >= 2.0 * PI || self.bend_min >= 0.0 || self.bend_max <= 0.0 {
            return Err(BistableError::InvalidParameter {
                name: "bend_min/max",
                value: rad_to_deg(self.bend_min),
                reason: "the bending range must contain 0 and lie within (-360, 360) deg".into(),
            });
        }
        Ok(())
    }

    /// `n (k_t + k_b)`: the linear part of the restoring moment, J/rad.
    pub fn linear_stiffness(&self) -> f64 {
        f64::from(self.n_beams) * (self.k_t + self.k_b)
    }

    /// `n k_b`: how strongly the beams' pre-bend enters the moment balance, J/rad.
    pub fn prebend_stiffness(&self) -> f64 {
        f64::from(self.n_beams) * self.k_b
    }
}

/// The unit-named description of a module used by TOML files and `NAME=VALUE` overrides.
/// Every field is optional: missing ones keep the preset's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModuleSpec {
    /// Starting parameter set (default `thesis-forward`).
    pub preset: Option<Preset>,
    /// Per beam, mJ/rad².
    pub k_b_mj: Option<f64>,
    /// Per tube, mJ/rad².
    pub k_t_mj: Option<f64>,
    pub k_s_mj_per_mm2: Option<f64>,
    pub l_t_mm: Option<f64>,
    pub l_e_mm: Option<f64>,
    pub l_in_mm: Option<f64>,
    /// Beams = tubes.
    pub n_beams: Option<u32>,
    pub theta_in_min_deg: Option<f64>,
    pub theta_in_max_deg: Option<f64>,
    pub lc_min_mm: Option<f64>,
    pub lc_max_mm: Option<f64>,
    pub bend_min_deg: Option<f64>,
    pub bend_max_deg: Option<f64>,
}

impl ModuleSpec {
    /// The keys accepted in files and overrides.
    pub const KEYS: [&'static str; 14] = [
        "preset",
        "k_b_mj",
        "k_t_mj",
        "k_s_mj_per_mm2",
        "l_t_mm",
        "l_e_mm",
        "l_in_mm",
        "n_beams",
        "theta_in_min_deg",
        "theta_in_max_deg",
        "lc_min_mm",
        "lc_max_mm",
        "bend_min_deg",
        "bend_max_deg",
    ];

    /// Parses a module file.
    pub fn from_toml(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| BistableError::ModuleFile(e.to_string()))
    }

    /// Applies one `NAME=VALUE` override.
    pub fn set(&mut self, assignment: &str) -> Result<()> {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| BistableError::ModuleFile(format!("override `{assignment}` is not NAME=VALUE")))?;
        let (name, value) = (name.trim(), value.trim());
        if name == "preset" {
            self.preset = Some(Preset::from_name(value)?);
            return Ok(());
        }
        if name == "n_beams" {
            self.n_beams = Some(value.parse().map_err(|_| {
                BistableError::ModuleFile(format!("n_beams must be a positive integer, got `{value}`"))
            })?);
            return Ok(());
        }
        let v: f64 =
            value.parse().map_err(|_| BistableError::ModuleFile(format!("`{name}` needs a number, got `{value}`")))?;
        let slot = match name {
            "k_b_mj" => &mut self.k_b_mj,
            "k_t_mj" => &mut self.k_t_mj,
            "k_s_mj_per_mm2" => &mut self.k_s_mj_per_mm2,
            "l_t_mm" => &mut self.l_t_mm,
            "l_e_mm" => &mut self.l_e_mm,
            "l_in_mm" => &mut self.l_in_mm,
            "theta_in_min_deg" => &mut self.theta_in_min_deg,
            "theta_in_max_deg" => &mut self.theta_in_max_deg,
            "lc_min_mm" => &mut self.lc_min_mm,
            "lc_max_mm" => &mut self.lc_max_mm,
            "bend_min_deg" => &mut self.bend_min_deg,
            "bend_max_deg" => &mut self.bend_max_deg,
            _ => {
                return Err(BistableError::ModuleFile(format!(
                    "unknown parameter `{name}`; known: {}",
                    Self::KEYS.join(", ")
                )));
            }
        };
        *slot = Some(v);
        Ok(())
    }

    /// The validated module this description stands for.
    pub fn build(&self) -> Result<BistableModule> {
        let mut m = self.preset.unwrap_or(Preset::ThesisForward).module();
        let apply = |dst: &mut f64, src: Option<f64>, conv: fn(f64) -> f64| {
            if let Some(v) = src {
                *dst = conv(v);
            }
        };
        apply(&mut m.k_b, self.k_b_mj, mj_to_j);
        apply(&mut m.k_t, self.k_t_mj, mj_to_j);
        apply(&mut m.k_s, self.k_s_mj_per_mm2, |v| v * N_PER_M_PER_MJ_PER_MM2);
        apply(&mut m.l_t, self.l_t_mm, mm_to_m);
        apply(&mut m.l_e, self.l_e_mm, mm_to_m);
        apply(&mut m.l_in, self.l_in_mm, mm_to_m);
        if let Some(n) = self.n_beams {
            m.n_beams = n;
        }
        apply(&mut m.tuning_box.theta_in_min, self.theta_in_min_deg, deg_to_rad);
        apply(&mut m.tuning_box.theta_in_max, self.theta_in_max_deg, deg_to_rad);
        apply(&mut m.tuning_box.l_c_min, self.lc_min_mm, mm_to_m);
        apply(&mut m.tuning_box.l_c_max, self.lc_max_mm, mm_to_m);
        apply(&mut m.bend_min, self.bend_min_deg, deg_to_rad);
        apply(&mut m.bend_max, self.bend_max_deg, deg_to_rad);
        m.validate()?;
        Ok(m)
    }

    /// The full description of `module` in file units (for `--format json` echoes and files).
    pub fn describe(module: &BistableModule) -> Self {
        Self {
            preset: None,
            k_b_mj: Some(module.k_b * 1e3),
            k_t_mj: Some(module.k_t * 1e3),
            k_s_mj_per_mm2: Some(module.k_s / N_PER_M_PER_MJ_PER_MM2),
            l_t_mm: Some(module.l_t * 1e3),
            l_e_mm: Some(module.l_e * 1e3),
            l_in_mm: Some(module.l_in * 1e3),
            n_beams: Some(module.n_beams),
            theta_in_min_deg: Some(rad_to_deg(module.tuning_box.theta_in_min)),
            theta_in_max_deg: Some(rad_to_deg(module.tuning_box.theta_in_max)),
            lc_min_mm: Some(module.tuning_box.l_c_min * 1e3),
            lc_max_mm: Some(module.tuning_box.l_c_max * 1e3),
            bend_min_deg: Some(rad_to_deg(module.bend_min)),
            bend_max_deg: Some(rad_to_deg(module.bend_max)),
        }
    }
}
