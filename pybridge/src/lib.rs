//! Python bindings: the private native module `reconf._native`; the public API is
//! re-exported from `python/reconf/__init__.py`.
use pyo3::prelude::*;

mod bistable;
mod constants;
mod envs;
mod errors;
mod locomotion;
mod origami;
mod record;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    constants::register(m)?;
    // -- register: bistable --
    bistable::register(m)?;
    // -- register: origami --
    origami::register(m)?;
    // -- register: envs --
    envs::register(m)?;
    // -- register: locomotion --
    locomotion::register(m)?;
    // -- register: record --
    record::register(m)?;
    Ok(())
}
