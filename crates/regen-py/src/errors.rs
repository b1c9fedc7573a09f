//! The project's exception types, created here, and the mapping of `RegenError` onto them.
//! `regendamp.errors` re-exports them. Classes for bad input also derive from
//! `ValueError` (so generic handlers still work), which `create_exception!` cannot express,
//! so those are made with `type(name, bases, ns)` once, at import.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::create_exception;
use pyo3::exceptions::{PyArithmeticError, PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use regen_core::RegenError as CoreError;

create_exception!(
    regendamp.errors,
    RegenError,
    PyException,
    "Root of regendamp's exceptions."
);
create_exception!(
    regendamp.errors,
    Cancelled,
    RegenError,
    "A long run was interrupted; finished work was kept."
);

/// (name, extra built-in base, doc) of the classes with two bases.
const DUAL: [(&str, &str, &str); 4] = [
    (
        "InvalidParameter",
        "ValueError",
        "A parameter is out of its physical or numerical range.",
    ),
    (
        "InvalidInput",
        "ValueError",
        "Inputs are inconsistent (lengths, combinations, files).",
    ),
    (
        "ConfigError",
        "ValueError",
        "A set-up is malformed: an unknown key, a wrong type or an out-of-range value.",
    ),
    (
        "NonFiniteError",
        "ArithmeticError",
        "A computation produced NaN or infinity where a finite value was needed.",
    ),
];

static DUAL_TYPES: PyOnceLock<Vec<Py<PyType>>> = PyOnceLock::new();

fn dual_types(py: Python<'_>) -> &Vec<Py<PyType>> {
    DUAL_TYPES.get_or_init(py, || {
        let type_ = py.get_type::<PyType>();
        DUAL.iter()
            .map(|(name, base, doc)| {
                let base = match *base {
                    "ValueError" => py.get_type::<PyValueError>(),
                    _ => py.get_type::<PyArithmeticError>(),
                };
                let ns = PyDict::new(py);
                ns.set_item("__module__", "regendamp.errors")
                    .expect("dict insert");
                ns.set_item("__doc__", *doc).expect("dict insert");
                let bases = PyTuple::new(py, [py.get_type::<RegenError>(), base]).expect("tuple");
                type_
                    .call1((*name, bases, ns))
                    .and_then(|t| Ok(t.cast_into::<PyType>()?.unbind()))
                    .expect("type() makes a class")
            })
            .collect()
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("RegenError", py.get_type::<RegenError>())?;
    m.add("Cancelled", py.get_type::<Cancelled>())?;
    for ((name, _, _), t) in DUAL.iter().zip(dual_types(py)) {
        m.add(*name, t.bind(py))?;
    }
    Ok(())
}

fn dual(py: Python<'_>, name: &str, message: String) -> PyErr {
    let i = DUAL
        .iter()
        .position(|(n, _, _)| *n == name)
        .expect("a known class");
    PyErr::from_type(dual_types(py)[i].bind(py).clone(), message)
}

pub fn to_pyerr(err: CoreError) -> PyErr {
    // One line, whatever user text the message quotes.
    let message = regen_core::error::escape_controls(&err.to_string());
    Python::attach(|py| match err {
        CoreError::InvalidParameter { .. } => dual(py, "InvalidParameter", message),
        CoreError::InvalidInput(_) => dual(py, "InvalidInput", message),
        CoreError::NonFinite(_) => dual(py, "NonFiniteError", message),
        CoreError::Config(_) => dual(py, "ConfigError", message),
        CoreError::Cancelled => Cancelled::new_err(message),
    })
}

/// A config error (e.g. a field path that a Python value cannot fill).
pub fn config_error(message: String) -> PyErr {
    to_pyerr(CoreError::Config(message))
}

/// An input error raised by the binding's own checks of shapes and sizes.
pub fn input_error(message: String) -> PyErr {
    to_pyerr(CoreError::InvalidInput(message))
}

pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for regen_core::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
}

/// Run core work without the GIL; a panic in it becomes a `RegenError`, never a
/// `PanicException` in Python. A Ctrl-C that arrived meanwhile is raised (as
/// `KeyboardInterrupt`) before any result is converted, so it is neither lost nor met
/// half-way through building arrays.
pub fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> regen_core::Result<T> + Send,
) -> PyResult<T> {
    let result = py.detach(|| {
        catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|panic| {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            Err(CoreError::InvalidInput(format!(
                "internal error in the core (please report): {what}"
            )))
        })
    });
    py.check_signals()?;
    result.py()
}
