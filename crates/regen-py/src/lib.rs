//! `regendamp._core`: the thin pyo3 layer over `regen-core`. Conversion and errors only;
//! the physics lives in the core crate, orchestration in the Python package.

mod convert;
mod errors;
mod experiments;
mod functions;
mod setups;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "BUILD_PROFILE",
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
    )?;
    // The commit the extension was built from ("" when built outside a git checkout).
    m.add("GIT_SHA", env!("REGEN_GIT_SHA"))?;
    let dirty = match env!("REGEN_GIT_DIRTY") {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    };
    m.add("GIT_DIRTY", dirty)?;
    errors::register(m)?;
    setups::register(m)?;
    functions::register(m)?;
    experiments::register(m)
}
