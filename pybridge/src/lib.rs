//! Python bindings: the private native module `reconf._native`; the public API is
//! re-exported from `python/reconf/__init__.py`.
use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // -- register: bistable --
    // -- register: origami --
    Ok(())
}
