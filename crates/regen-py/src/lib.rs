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
    // The one list of each kind of name, in the core's order.
    use regen_core::{condition::Condition, ilqr::Status, pendulum_study::PendulumCase};
    m.add("CONDITIONS", Condition::ALL.map(|c| c.name()).to_vec())?;
    m.add(
        "PENDULUM_CASES",
        PendulumCase::ALL.map(|c| c.name()).to_vec(),
    )?;
    m.add("STATUSES", Status::ALL.map(|s| s.name()).to_vec())?;
    m.add("MAX_MOVEMENTS", regen_core::setup::MAX_MOVEMENTS)?;
    m.add("MAX_THREADS", regen_core::pipeline::MAX_THREADS)?;
    // The packaged experiment and study files, name → TOML text (`reach`, `sweeps/weights`).
    let packaged = pyo3::types::PyDict::new(m.py());
    for (name, text) in regen_core::setup::packaged::FILES {
        packaged.set_item(*name, *text)?;
    }
    m.add("PACKAGED", packaged)?;
    errors::register(m)?;
    setups::register(m)?;
    functions::register(m)?;
    experiments::register(m)
}
