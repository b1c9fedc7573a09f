//! Experiment-level functions (circuit test, pendulum study, reaching): added as the
//! core grows them.

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
