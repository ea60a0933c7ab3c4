//! Named conversions between the thesis's units (mm, deg, mJ) and the SI used inside.
//!
//! | quantity | inside | at the edges |
//! |---|---|---|
//! | angle | rad | deg (`*_deg`) |
//! | length | m | mm (`*_mm`) |
//! | energy, bending stiffness | J, J/rad² | mJ, mJ/rad² (`*_mj`) |
//! | spring stiffness | N/m = J/m² | mJ/mm² (`*_mj_per_mm2`) |

/// Metres per millimetre.
pub const M_PER_MM: f64 = 1e-3;
/// Joules per millijoule.
pub const J_PER_MJ: f64 = 1e-3;
/// N/m per mJ/mm² (1 mJ/mm² = 1e-3 J / 1e-6 m²).
pub const N_PER_M_PER_MJ_PER_MM2: f64 = 1e3;

pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}
pub fn mm_to_m(mm: f64) -> f64 {
    mm * M_PER_MM
}
pub fn m_to_mm(m: f64) -> f64 {
    m / M_PER_MM
}
pub fn mj_to_j(mj: f64) -> f64 {
    mj * J_PER_MJ
}
pub fn j_to_mj(j: f64) -> f64 {
    j / J_PER_MJ
}

/// A number for messages: three decimals in the everyday range, `1e300`-style scientific
/// notation outside it (so that an absurd input does not print 300 digits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readable(pub f64);

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v.is_finite() && v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v:.3}")
        }
    }
}
