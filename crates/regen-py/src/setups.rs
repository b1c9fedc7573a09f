//! The experiments' set-ups as frozen Python classes over the core's typed set-ups.
//! Conversion only: parsing, merging, validation and keys are the core's (`regen_core::setup`).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use regen_core::setup::{self, CircuitSetup, PendulumSetup, ReachSetup, Setup};
use toml::{Table, Value};

use crate::errors::{IntoPyResult, config_error};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyReachSetup>()?;
    m.add_class::<PyPendulumSetup>()?;
    m.add_class::<PyCircuitSetup>()?;
    m.add_function(wrap_pyfunction!(field_docs, m)?)?;
    Ok(())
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
        out.append(item)?;
    }
    Ok(out)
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
            #[staticmethod]
            fn from_toml(path: &Bound<'_, PyAny>) -> PyResult<Self> {
                let path: PathBuf = path.extract().map_err(|_| {
                    config_error(format!(
                        "from_toml() takes a path (str or os.PathLike), got {}",
                        path.get_type().name().map_or("?".into(), |n| n.to_string())
                    ))
                })?;
                Ok(Self {
                    inner: setup::from_toml_file(&path).py()?,
                })
            }

            /// A set-up from a (possibly partial, nested) dict, as `to_dict()` gives.
            #[staticmethod]
            fn from_dict(data: &Bound<'_, PyAny>) -> PyResult<Self> {
                let data = data.cast::<PyDict>().map_err(|_| {
                    config_error("from_dict() takes a dict, as to_dict() gives".into())
                })?;
                let Value::Table(t) = to_toml(data.as_any(), "")? else {
                    unreachable!()
                };
                Ok(Self {
                    inner: setup::from_table(t).py()?,
                })
            }

            /// Every field, nested as in the TOML file.
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                from_toml(py, &Value::Table(setup::to_table(&self.inner)))
            }

            /// The set-up as TOML text (every field).
            fn to_toml(&self) -> String {
                toml::to_string(&setup::to_table(&self.inner)).expect("a table serialises")
            }

            /// A copy with fields changed, by dotted path: `{"plant.inertia": 0.0045}`.
            fn replace(&self, changes: &Bound<'_, PyAny>) -> PyResult<Self> {
                let changes = changes.cast::<PyDict>().map_err(|_| {
                    config_error("replace() takes a dict {\"dotted.path\": value}".into())
                })?;
                let changes = self::changes(changes)?;
                Ok(Self {
                    inner: setup::replace(&self.inner, changes).py()?,
                })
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
                let from_dict = slf.get_type().getattr("from_dict")?;
                Ok((from_dict, (slf.get().to_dict(slf.py())?,)))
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
