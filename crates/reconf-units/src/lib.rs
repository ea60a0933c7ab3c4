//! The one set of unit factors and conversions of reconf: the thesis's units (mm, deg, mJ) at
//! the edges, SI and radians inside. Every crate and front end converts through these
//! (`no_std`, so the firmware-side crates may use them too).
//!
//! | quantity | inside | at the edges |
//! |---|---|---|
//! | angle | rad | deg (`*_deg`) |
//! | length | m | mm (`*_mm`) |
//! | energy, bending stiffness | J, J/rad² | mJ, mJ/rad² (`*_mj`) |
//! | spring stiffness | N/m = J/m² | mJ/mm² (`*_mj_per_mm2`) |
//! | SVJ and tube stiffness | N·m/rad | N·m/rad (the thesis's unit, everywhere) |

#![no_std]

/// Metres per millimetre.
pub const M_PER_MM: f64 = 1e-3;
/// Joules per millijoule.
pub const J_PER_MJ: f64 = 1e-3;
/// N/m per mJ/mm² (1 mJ/mm² = 1e-3 J / 1e-6 m²).
pub const N_PER_M_PER_MJ_PER_MM2: f64 = 1e3;

/// Degrees to radians.
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}
/// Radians to degrees.
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}
/// Millimetres to metres.
pub fn mm_to_m(mm: f64) -> f64 {
    mm * M_PER_MM
}
/// Metres to millimetres.
pub fn m_to_mm(m: f64) -> f64 {
    m / M_PER_MM
}
/// Millijoules to joules.
pub fn mj_to_j(mj: f64) -> f64 {
    mj * J_PER_MJ
}
/// Joules to millijoules.
pub fn j_to_mj(j: f64) -> f64 {
    j / J_PER_MJ
}
/// A point in millimetres to metres.
pub fn mm3_to_m(p: [f64; 3]) -> [f64; 3] {
    p.map(mm_to_m)
}
/// A point in metres to millimetres.
pub fn m3_to_mm(p: [f64; 3]) -> [f64; 3] {
    p.map(m_to_mm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_invert_each_other() {
        for v in [0.0, 1.0, -37.5, 1e-9, 123.456] {
            assert!((m_to_mm(mm_to_m(v)) - v).abs() <= 1e-12 * v.abs().max(1.0));
            assert!((j_to_mj(mj_to_j(v)) - v).abs() <= 1e-12 * v.abs().max(1.0));
            assert!((rad_to_deg(deg_to_rad(v)) - v).abs() <= 1e-12 * v.abs().max(1.0));
        }
        assert_eq!(mm_to_m(1000.0), 1.0);
        assert_eq!(m3_to_mm([0.001, 0.0, -0.002]), [1.0, 0.0, -2.0]);
    }
}
