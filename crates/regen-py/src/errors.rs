//! Maps `RegenError` onto the Python exception hierarchy defined in `regendamp.errors`
//! (classes there subclass both `RegenError` and the matching built-in, e.g. `ValueError`).

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyType;
use regen_core::RegenError;

pub fn to_pyerr(err: RegenError) -> PyErr {
    let class = match &err {
        RegenError::InvalidParameter { .. } => "InvalidParameter",
        RegenError::InvalidInput(_) => "InvalidInput",
        RegenError::NonFinite(_) => "NonFiniteError",
        RegenError::Cancelled => "Cancelled",
    };
    let message = err.to_string();
    Python::attach(|py| {
        match py
            .import("regendamp.errors")
            .and_then(|m| m.getattr(class))
            .and_then(|c| Ok(c.cast_into::<PyType>()?))
        {
            Ok(cls) => PyErr::from_type(cls, message),
            Err(_) => PyRuntimeError::new_err(message),
        }
    })
}

pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for regen_core::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
}
