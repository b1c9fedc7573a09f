//! The experiments' set-ups as frozen Python classes over the core's typed set-ups.
//! Conversion only: parsing, merging, validation and keys are the core's (`regen_core::setup`).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use regen_core::setup::plausibility::{self, Warning};
use regen_core::setup::{self, CircuitSetup, PendulumSetup, ReachSetup, Setup, fields::Plausible};
use toml::{Table, Value};

use crate::errors::{IntoPyResult, config_error};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyReachSetup>()?;
    m.add_class::<PyPendulumSetup>()?;
    m.add_class::<PyCircuitSetup>()?;
    m.add_function(wrap_pyfunction!(field_docs, m)?)?;
    m.add_function(wrap_pyfunction!(plausibility_warning, m)?)?;
    Ok(())
}

/// The warning (a dict, as `setup.warnings()` gives) for `value` at `path` of the set-up
/// `name`, or None when it is plausible or the field has no plausible range.
#[pyfunction]
fn plausibility_warning<'py>(
    py: Python<'py>,
    name: &str,
    path: &str,
    value: f64,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    match plausibility::check(name, path, value) {
        None => Ok(None),
        Some(w) => Ok(Some(warning_dicts(py, &[w])?.get_item(0)?)),
    }
}

/// Every field of the set-up `name` (`reach`, `pendulum`, `circuit-test`): dicts of
/// `path` (a trailing `.*` covers an optional section), `unit`, `range` and `meaning`.
#[pyfunction]
fn field_docs<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyList>> {
    let docs = setup::fields::docs(name);
    if docs.is_empty() {
        return Err(crate::errors::input_error(format!(
            "no set-up named {name:?} (reach, pendulum, circuit-test)"
        )));
    }
    let out = PyList::empty(py);
    for d in docs {
        let item = PyDict::new(py);
        item.set_item("path", d.path)?;
        item.set_item("unit", d.unit)?;
        item.set_item("range", d.range)?;
        item.set_item("meaning", d.meaning)?;
        let plausible = PyDict::new(py);
        match d.plausible {
            Plausible::None => {}
            Plausible::Range {
                lo,
                hi,
                zero,
                source,
            } => {
                plausible.set_item("lo", lo)?;
                plausible.set_item("hi", hi)?;
                plausible.set_item("zero", zero)?;
                plausible.set_item("source", source)?;
            }
            Plausible::Like(section) => plausible.set_item("like", section)?,
        }
        item.set_item("plausible", plausible)?;
        out.append(item)?;
    }
    Ok(out)
}

/// Implausible values as dicts: `path`, `value`, `unit`, `lo`, `hi`, `zero` (0 also
/// plausible), `source`, `likely_unit` and `likely_value` (the slip, or None) and the
/// one-line `message`.
fn warning_dicts<'py>(py: Python<'py>, warnings: &[Warning]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for w in warnings {
        let item = PyDict::new(py);
        item.set_item("path", &w.path)?;
        item.set_item("value", w.value)?;
        item.set_item("unit", w.unit)?;
        item.set_item("lo", w.lo)?;
        item.set_item("hi", w.hi)?;
        item.set_item("zero", w.zero)?;
        item.set_item("source", w.source)?;
        item.set_item("likely_unit", w.likely.map(|l| l.0))?;
        item.set_item("likely_value", w.likely.map(|l| l.1))?;
        item.set_item("message", w.message())?;
        out.append(item)?;
    }
    Ok(out)
}

/// Hand implausible values to Python, which logs each as one warning of the logger
/// `regendamp` (`regendamp.plausibility.emit`), `origin` leading (a file's path).
fn emit(py: Python<'_>, warnings: &[Warning], origin: &str) -> PyResult<()> {
    if warnings.is_empty() {
        return Ok(());
    }
    py.import("regendamp.plausibility")?
        .call_method1("emit", (warning_dicts(py, warnings)?, origin))?;
    Ok(())
}

/// How deep a set-up value may nest (the packaged ones nest 4 deep): a deeper one, or a
/// list that holds itself, is a config error, not a stack overflow.
const MAX_DEPTH: usize = 32;

/// A Python value as TOML (numbers, strings, booleans, lists, dicts).
pub fn to_toml(v: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    to_toml_at(v, path, 0)
}

fn to_toml_at(v: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<Value> {
    if depth > MAX_DEPTH {
        let at = if path.is_empty() { "the set-up" } else { path };
        return Err(config_error(format!(
            "{at}: tables and lists nest more than {MAX_DEPTH} deep"
        )));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(Value::Integer)
            .map_err(|_| config_error(format!("{path}: integer {v} is out of range")));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = Table::new();
        for (k, item) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| config_error(format!("{path}: keys must be strings")))?;
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            t.insert(k, to_toml_at(&item, &p, depth + 1)?);
        }
        return Ok(Value::Table(t));
    }
    // A numpy array or scalar: its `tolist()` is the nested lists (or the scalar) it holds.
    if !v.is_instance_of::<PyList>() && !v.is_instance_of::<PyTuple>() && v.hasattr("tolist")? {
        return to_toml_at(&v.call_method0("tolist")?, path, depth + 1);
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        return items
            .iter()
            .map(|i| to_toml_at(i, path, depth + 1))
            .collect::<PyResult<Vec<_>>>()
            .map(Value::Array);
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(Value::Float(x));
    }
    Err(config_error(format!(
        "{path}: a {} cannot go into a set-up",
        v.get_type().name()?
    )))
}

/// TOML as a Python value.
pub fn from_toml<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(x) => PyFloat::new(py, *x).into_any(),
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(from_toml(py, x)?)?;
            }
            l.into_any()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, from_toml(py, x)?)?;
            }
            d.into_any()
        }
        Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
    })
}

fn changes(changes: &Bound<'_, PyDict>) -> PyResult<Vec<(String, Value)>> {
    changes
        .iter()
        .map(|(k, v)| {
            let k: String = k
                .extract()
                .map_err(|_| config_error("replace() takes {\"dotted.path\": value}".into()))?;
            let value = to_toml(&v, &k)?;
            Ok((k, value))
        })
        .collect()
}

macro_rules! setup_class {
    ($py_name:literal, $rust:ident, $core:ty, $doc:literal) => {
        #[doc = $doc]
        #[pyclass(name = $py_name, module = "regendamp", frozen, eq, from_py_object)]
        #[derive(Clone, PartialEq)]
        pub struct $rust {
            pub inner: $core,
        }

        #[pymethods]
        impl $rust {
            /// The set-up's name (its packaged file's stem, its field dictionary's key).
            #[classattr]
            const NAME: &'static str = <$core as Setup>::NAME;

            /// The packaged set-up (the experiment's TOML file in `experiments/`).
            #[staticmethod]
            fn default() -> Self {
                Self {
                    inner: <$core as Setup>::packaged(),
                }
            }

            /// A set-up from a TOML file; keys it does not name keep the packaged defaults.
            /// Its implausible values are logged (logger `regendamp`), one warning each.
            #[staticmethod]
            fn from_toml(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Self> {
                let path: PathBuf = path.extract().map_err(|_| {
                    config_error(format!(
                        "from_toml() takes a path (str or os.PathLike), got {}",
                        path.get_type().name().map_or("?".into(), |n| n.to_string())
                    ))
                })?;
                let inner: $core = setup::from_toml_file(&path).py()?;
                emit(
                    py,
                    &plausibility::warnings(&inner),
                    &format!("{}: ", path.display()),
                )?;
                Ok(Self { inner })
            }

            /// A set-up from a (possibly partial, nested) dict, as `to_dict()` gives; its
            /// implausible values are logged unless `warn` is false (a stored set-up read back).
            #[staticmethod]
            #[pyo3(signature = (data, warn = true))]
            fn from_dict(py: Python<'_>, data: &Bound<'_, PyAny>, warn: bool) -> PyResult<Self> {
                let data = data.cast::<PyDict>().map_err(|_| {
                    config_error("from_dict() takes a dict, as to_dict() gives".into())
                })?;
                let Value::Table(t) = to_toml(data.as_any(), "")? else {
                    unreachable!()
                };
                let inner: $core = setup::from_table(t).py()?;
                if warn {
                    emit(py, &plausibility::warnings(&inner), "")?;
                }
                Ok(Self { inner })
            }

            /// The set-up's values outside their fields' plausible ranges (dicts, see
            /// `regendamp.plausibility`): a unit slip, most often. Nothing is logged.
            fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
                warning_dicts(py, &plausibility::warnings(&self.inner))
            }

            /// Every field, nested as in the TOML file.
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                from_toml(py, &Value::Table(setup::to_table(&self.inner)))
            }

            /// The set-up as TOML text (every field).
            fn to_toml(&self) -> String {
                toml::to_string(&setup::to_table(&self.inner)).expect("a table serialises")
            }

            /// A copy with fields changed, by dotted path: `{"plant.inertia": 0.0045}`. The
            /// changed fields' implausible values are logged, one warning each.
            fn replace(&self, py: Python<'_>, changes: &Bound<'_, PyAny>) -> PyResult<Self> {
                let changes = changes.cast::<PyDict>().map_err(|_| {
                    config_error("replace() takes a dict {\"dotted.path\": value}".into())
                })?;
                let changes = self::changes(changes)?;
                let paths: Vec<String> = changes.iter().map(|(p, _)| p.clone()).collect();
                let inner: $core = setup::replace(&self.inner, changes).py()?;
                // Only what this call changed: the rest was warned of where it was typed.
                let changed: Vec<Warning> = plausibility::warnings(&inner)
                    .into_iter()
                    .filter(|w| {
                        paths.iter().any(|p| {
                            w.path == *p
                                || w.path
                                    .strip_prefix(p.as_str())
                                    .is_some_and(|r| r.starts_with('.'))
                        })
                    })
                    .collect();
                emit(py, &changed, "")?;
                Ok(Self { inner })
            }

            /// The value at a dotted path.
            fn __getitem__<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
                from_toml(
                    py,
                    &setup::get_path(&self.inner, path)
                        .map_err(|e| pyo3::exceptions::PyKeyError::new_err(e.to_string()))?,
                )
            }

            /// A stable digest (16 hex digits) of every setting, with `extra` (e.g. a
            /// condition) mixed in: equal settings give equal keys on every machine.
            #[pyo3(signature = (extra = ""))]
            fn settings_key(&self, extra: &str) -> String {
                setup::settings_key(&self.inner, extra)
            }

            /// `(path, value, other's value)` for every field that differs from `other`
            /// (default: the packaged set-up).
            #[pyo3(signature = (other = None))]
            fn differences<'py>(
                &self,
                py: Python<'py>,
                other: Option<&Self>,
            ) -> PyResult<Vec<(String, Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
                let base = other.map_or_else(<$core as Setup>::packaged, |o| o.inner.clone());
                setup::differences(&self.inner, &base)
                    .into_iter()
                    .map(|(p, a, b)| Ok((p, from_toml(py, &a)?, from_toml(py, &b)?)))
                    .collect()
            }

            /// `ReachSetup.default().replace({...})` with the changed fields, as Python
            /// values (`True`, lists of dicts), so that `eval` gives the set-up back.
            fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                let d = setup::differences(&self.inner, &<$core as Setup>::packaged());
                if d.is_empty() {
                    return Ok(format!("{}.default()", $py_name));
                }
                let items = d
                    .iter()
                    .map(|(p, a, _)| Ok(format!("{p:?}: {}", from_toml(py, a)?.repr()?)))
                    .collect::<PyResult<Vec<String>>>()?;
                Ok(format!(
                    "{}.default().replace({{{}}})",
                    $py_name,
                    items.join(", ")
                ))
            }

            fn __hash__(&self) -> u64 {
                u64::from_str_radix(&setup::settings_key(&self.inner, ""), 16).expect("hex")
            }

            /// Pickling (Dask, multiprocessing) goes through the dict form.
            fn __reduce__<'py>(
                slf: &Bound<'py, Self>,
            ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
                // (Read back quietly: its values were warned of where they were typed.)
                let restore = slf.get_type().getattr("_restore")?;
                Ok((restore, (slf.get().to_dict(slf.py())?,)))
            }

            /// `from_dict` without warnings: unpickling (a worker's copy of a set-up).
            #[staticmethod]
            fn _restore(py: Python<'_>, data: &Bound<'_, PyAny>) -> PyResult<Self> {
                Self::from_dict(py, data, false)
            }
        }
    };
}

setup_class!(
    "ReachSetup",
    PyReachSetup,
    ReachSetup,
    "The consecutive-reaching experiment's set-up (`experiments/reach.toml`)."
);
setup_class!(
    "PendulumSetup",
    PyPendulumSetup,
    PendulumSetup,
    "The pendulum study's set-up (`experiments/pendulum.toml`)."
);
setup_class!(
    "CircuitSetup",
    PyCircuitSetup,
    CircuitSetup,
    "The circuit test's set-up (`experiments/circuit_test.toml`)."
);
