//! The robot file: masses, dimensions, stiffnesses, friction and the joints' thermal model.
//! Defaults come from the thesis where it gives them (section 2.4: four legs of four modules,
//! a CW + CCW pair of modules on each side of the central body, walls 45 cm apart, 3 V for
//! 20 s to soften an SVJ, 0.1 A to keep it soft); every other default is an assumption,
//! named as such here and in the crate docs. Lengths in the file are mm, masses kg,
//! stiffness N·m/rad, temperatures °C.

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// The whole robot file (every table and key optional).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotFile {
    /// Front and rear body.
    pub body: BodySpec,
    /// The four legs.
    pub legs: LegSpec,
    /// The central body (two CW + CCW module pairs on the fifth tendon).
    pub central: CentralSpec,
    /// Ground, feet and walls.
    pub contact: ContactSpec,
    /// The SVJs' lumped thermal model.
    pub svj: SvjThermal,
}

/// Front and rear body: boxes joined by the sliding guides and the central body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BodySpec {
    /// Front body with the five motors, their drivers, the controller board and the battery,
    /// kg (calibrated: with the rear body's mass it sets how far the robot tips onto its
    /// swinging legs, which carries the walking stride; see the docs).
    pub front_mass_kg: f64,
    /// Rear body, kg (assumed).
    pub rear_mass_kg: f64,
    /// Length of each body along the walking direction, mm (assumed).
    pub length_mm: f64,
    /// Width, mm; the legs hang under its side edges (calibrated: at 110 the released legs of
    /// the inching robot span 455 mm and press the thesis's walls, 450 mm apart, by 2.5 mm
    /// each; at 100 they span 445 and never touch them).
    pub width_mm: f64,
    /// Height, mm (assumed).
    pub height_mm: f64,
}

impl Default for BodySpec {
    fn default() -> Self {
        BodySpec { front_mass_kg: 0.55, rear_mass_kg: 0.15, length_mm: 80.0, width_mm: 110.0, height_mm: 20.0 }
    }
}

/// The legs: four modules each (module 1 at the body, CW and CCW alternating), on one central
/// tendon per leg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LegSpec {
    /// Mass of one plate, kg (a bare 45 mm PETG plate with its tube joints; assumed).
    pub plate_mass_kg: f64,
    /// Mass of one link, kg (assumed).
    pub link_mass_kg: f64,
    /// Stiffness of a soft SVJ of the robot (two short links joined by the silicone tube,
    /// section 2.4.2), N·m/rad (assumed: at 0.02 a leg with one soft joint in module 2 cannot
    /// carry its quarter of the robot and the walk topples; 0.1 stands and still lets 200 N
    /// of tendon collapse module 1 from straight).
    pub soft_stiffness_nm_per_rad: f64,
    /// Stiffness of the silicone tubes joining links and plates, N·m/rad (assumed).
    pub tube_stiffness_nm_per_rad: f64,
    /// Largest tendon tension a motor holds, N (a micro metal gearmotor of the 3078 kind stalls
    /// at about 1 N·m, 200 N on the 5 mm capstan; assumed).
    pub max_tension_n: f64,
    /// How far the walking set-up collapses module 1 (tendon displacement), mm.
    pub walk_collapse_mm: f64,
    /// How far the crawling and inching set-up bends module 1, deg (the thesis: 90).
    pub bend_deg: f64,
}

impl Default for LegSpec {
    fn default() -> Self {
        LegSpec {
            plate_mass_kg: 0.008,
            link_mass_kg: 0.002,
            soft_stiffness_nm_per_rad: 0.1,
            tube_stiffness_nm_per_rad: 0.002,
            max_tension_n: 200.0,
            walk_collapse_mm: 25.0,
            bend_deg: 90.0,
        }
    }
}

/// The central body, reduced to one sliding degree of freedom: the guides keep the rear
/// body parallel to the front one and the CW + CCW pairs' twists cancel, so both pairs
/// contract axially; their Eq. 2.10 energy as a function of the contraction acts along
/// the guides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CentralSpec {
    /// Stiffness of the central body's soft SVJs, N·m/rad (assumed).
    pub soft_stiffness_nm_per_rad: f64,
    /// How far the walking set-up contracts the central body (tendon displacement), mm.
    pub walk_contract_mm: f64,
}

impl Default for CentralSpec {
    fn default() -> Self {
        CentralSpec { soft_stiffness_nm_per_rad: 0.05, walk_contract_mm: 40.0 }
    }
}

/// Friction and the walls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactSpec {
    /// Friction of the feet (module 4's top plates) sliding forward, the crawling feet's easy
    /// direction (assumed; calibrated).
    pub foot_friction_forward: f64,
    /// Friction of the feet sliding backward (assumed; calibrated).
    pub foot_friction_backward: f64,
    /// Friction of every other contact (plates, links and bodies on the ground and walls).
    pub friction: f64,
    /// Distance between the two walls of the inching gait, mm (the thesis: 450).
    pub wall_gap_mm: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec { foot_friction_forward: 0.3, foot_friction_backward: 1.0, friction: 0.5, wall_gap_mm: 450.0 }
    }
}

/// One SVJ's lumped thermal model, driven by its heater channel's power: `C dT/dt = P - G (T - T_a)`.
/// The defaults make the thesis's numbers hold together: 3 V over 3.1 ohm (2.9 W) reaches
/// the softening temperature in 20 s, and the 0.1 A hold current (31 mW) keeps a soft joint
/// above it; the price is a slow cool-down (about 5 min to turn rigid), which the set-up
/// waits out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SvjThermal {
    /// Heat capacity, J/K.
    pub capacity_j_per_k: f64,
    /// Loss to the surroundings, W/K.
    pub loss_w_per_k: f64,
    /// Ambient temperature, °C.
    pub ambient_c: f64,
    /// At or above this the joint is soft (PLA's glass transition), °C.
    pub soft_above_c: f64,
    /// At or below this a soft joint is rigid again (holding its shape), °C.
    pub rigid_below_c: f64,
}

impl Default for SvjThermal {
    fn default() -> Self {
        SvjThermal {
            capacity_j_per_k: 1.66,
            loss_w_per_k: 0.0008,
            ambient_c: 25.0,
            soft_above_c: 60.0,
            rigid_below_c: 55.0,
        }
    }
}

fn check(name: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(invalid(format!("{name} = {v} is outside [{lo}, {hi}]")))
    }
}

impl RobotFile {
    /// Reads a robot file (TOML); unknown keys are refused by name.
    pub fn from_toml(text: &str) -> Result<Self> {
        let file: RobotFile = toml::from_str(text).map_err(|e| invalid(format!("robot file: {e}")))?;
        file.validate()?;
        Ok(file)
    }

    /// The file as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every number; errors name the key and its unit.
    pub fn validate(&self) -> Result<()> {
        let b = &self.body;
        check("body.front_mass_kg (kg)", b.front_mass_kg, 0.01, 50.0)?;
        check("body.rear_mass_kg (kg)", b.rear_mass_kg, 0.01, 50.0)?;
        check("body.length_mm (mm)", b.length_mm, 20.0, 1000.0)?;
        check("body.width_mm (mm)", b.width_mm, 50.0, 1000.0)?;
        check("body.height_mm (mm)", b.height_mm, 5.0, 500.0)?;
        let l = &self.legs;
        check("legs.plate_mass_kg (kg)", l.plate_mass_kg, 1e-3, 1.0)?;
        check("legs.link_mass_kg (kg)", l.link_mass_kg, 0.0, 1.0)?;
        check("legs.soft_stiffness_nm_per_rad (N·m/rad)", l.soft_stiffness_nm_per_rad, 1e-4, 2.5)?;
        check("legs.tube_stiffness_nm_per_rad (N·m/rad)", l.tube_stiffness_nm_per_rad, 0.0, 1.0)?;
        check("legs.max_tension_n (N)", l.max_tension_n, 1.0, 2000.0)?;
        check("legs.walk_collapse_mm (mm)", l.walk_collapse_mm, 1.0, 29.0)?;
        check("legs.bend_deg (deg)", l.bend_deg, 10.0, 100.0)?;
        let c = &self.central;
        check("central.soft_stiffness_nm_per_rad (N·m/rad)", c.soft_stiffness_nm_per_rad, 1e-4, 2.5)?;
        check("central.walk_contract_mm (mm)", c.walk_contract_mm, 0.0, 58.0)?;
        let k = &self.contact;
        check("contact.foot_friction_forward", k.foot_friction_forward, 0.0, 5.0)?;
        check("contact.foot_friction_backward", k.foot_friction_backward, 0.0, 5.0)?;
        check("contact.friction", k.friction, 0.0, 5.0)?;
        check("contact.wall_gap_mm (mm)", k.wall_gap_mm, 100.0, 2000.0)?;
        let s = &self.svj;
        check("svj.capacity_j_per_k (J/K)", s.capacity_j_per_k, 1e-3, 1e3)?;
        check("svj.loss_w_per_k (W/K)", s.loss_w_per_k, 1e-6, 10.0)?;
        check("svj.ambient_c (°C)", s.ambient_c, -40.0, 50.0)?;
        check("svj.soft_above_c (°C)", s.soft_above_c, s.ambient_c + 1.0, 200.0)?;
        check("svj.rigid_below_c (°C)", s.rigid_below_c, s.ambient_c + 0.5, s.soft_above_c)?;
        Ok(())
    }
}
