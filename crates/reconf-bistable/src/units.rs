//! Named conversions between the thesis's units (mm, deg, mJ) and the SI used inside (the
//! factors and functions are `reconf-units`', re-exported here), and a readable number format.
//!
//! | quantity | inside | at the edges |
//! |---|---|---|
//! | angle | rad | deg (`*_deg`) |
//! | length | m | mm (`*_mm`) |
//! | energy, bending stiffness | J, J/rad² | mJ, mJ/rad² (`*_mj`) |
//! | spring stiffness | N/m = J/m² | mJ/mm² (`*_mj_per_mm2`) |

pub use reconf_units::{
    J_PER_MJ, M_PER_MM, N_PER_M_PER_MJ_PER_MM2, deg_to_rad, j_to_mj, m_to_mm, mj_to_j, mm_to_m, rad_to_deg,
};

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
