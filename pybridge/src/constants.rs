//! The library's constants and bounds, exported once so that Python imports them instead of
//! restating them (`reconf.constants`).

use pyo3::prelude::*;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let (lo, hi) = reconf_origami::design::DESIGN_STIFFNESS_RANGE;
    // The thesis's design range of the SVJ stiffness (section 4.2.2), N·m/rad.
    m.add("DESIGN_STIFFNESS_RANGE", (lo, hi))?;
    // The largest SVJ or tube stiffness any model accepts, N·m/rad.
    m.add("MAX_STIFFNESS", reconf_origami::error::MAX_STIFFNESS)?;
    // The largest length any model accepts, m.
    m.add("MAX_LENGTH_M", reconf_origami::error::MAX_LENGTH)?;
    // Unit factors (the one set, `reconf-units`).
    m.add("M_PER_MM", reconf_units::M_PER_MM)?;
    m.add("J_PER_MJ", reconf_units::J_PER_MJ)?;
    Ok(())
}
