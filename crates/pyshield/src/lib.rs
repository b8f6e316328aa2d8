//! Python bindings (`pyshield._pyshield`). Built out in the Python package issue.

use pyo3::prelude::*;

/// The native module behind the `pyshield` package.
#[pymodule]
fn _pyshield(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
