//! Conversion between Python values (dicts of parameters, numpy arrays) and core types.
//! No physics here.

use nalgebra::SVector;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use regen_core::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
use regen_core::models::maccepa::MaccepaParams;
use regen_core::models::pendulum::PendulumParams;

use crate::errors::IntoPyResult;

/// A required float entry of a parameter dict.
pub fn item_f64(d: &Bound<'_, PyDict>, key: &str) -> PyResult<f64> {
    d.get_item(key)?
        .ok_or_else(|| PyValueError::new_err(format!("missing parameter `{key}`")))?
        .extract::<f64>()
}

pub fn item<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
    d.get_item(key)?
        .ok_or_else(|| PyValueError::new_err(format!("missing parameter `{key}`")))?
        .extract::<T>()
        .map_err(|e| {
            let e: PyErr = e.into();
            PyValueError::new_err(format!("parameter `{key}`: {e}"))
        })
}

pub fn switch_over(d: &Bound<'_, PyDict>) -> PyResult<SwitchOver> {
    match d.get_item("u_r")? {
        None => Ok(SwitchOver::At(0.5)),
        Some(v) => match v.extract::<f64>() {
            Ok(u_r) => Ok(SwitchOver::At(u_r)),
            Err(_) if v.extract::<String>().is_ok_and(|s| s == "linear") => Ok(SwitchOver::Linear),
            Err(_) => Err(PyValueError::new_err(
                "`u_r` must be a number in (0, 1) or \"linear\"",
            )),
        },
    }
}

#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct PyMotorCircuit {
    k_t: f64,
    r_m: f64,
    r_l: f64,
    n_d: f64,
}

impl From<PyMotorCircuit> for MotorCircuit {
    fn from(c: PyMotorCircuit) -> Self {
        MotorCircuit {
            k_t: c.k_t,
            r_m: c.r_m,
            r_l: c.r_l,
            n_d: c.n_d,
        }
    }
}

/// `{"scheme": ..., "u_r": float | "linear", "fixed_d": float | None,
///   "circuit": {...} | None, "d2_bar", "d3_bar", "alpha" (when no circuit)}`.
pub fn damper(d: &Bound<'_, PyDict>) -> PyResult<DampingModule> {
    let scheme_name: String = d
        .get_item("scheme")?
        .map(|v| v.extract())
        .transpose()?
        .unwrap_or_else(|| "hybrid".into());
    let scheme = match scheme_name.as_str() {
        "hybrid" => Scheme::Hybrid,
        "dynamic" => Scheme::Dynamic,
        "regenerative" => Scheme::Regenerative,
        "fixed" => Scheme::Fixed {
            d: item_f64(d, "fixed_d")?,
        },
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown damping scheme `{other}` (expected hybrid, dynamic, regenerative or fixed)"
            )));
        }
    };
    let switch_over = switch_over(d)?;
    match d.get_item("circuit")? {
        Some(c) if !c.is_none() => {
            let circuit: MotorCircuit = c.extract::<PyMotorCircuit>()?.into();
            DampingModule::from_circuit(&circuit, scheme, switch_over).py()
        }
        _ => DampingModule::from_bounds(
            item_f64(d, "d2_bar")?,
            item_f64(d, "d3_bar")?,
            item_f64(d, "alpha")?,
            scheme,
            switch_over,
        )
        .py(),
    }
}

#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct PyMaccepaParams {
    b_lever: f64,
    c_lever: f64,
    r_drum: f64,
    kappa: f64,
    inertia: f64,
    friction: f64,
    beta: f64,
    tau_ext: f64,
}

impl From<PyMaccepaParams> for MaccepaParams {
    fn from(p: PyMaccepaParams) -> Self {
        MaccepaParams {
            b_lever: p.b_lever,
            c_lever: p.c_lever,
            r_drum: p.r_drum,
            kappa: p.kappa,
            inertia: p.inertia,
            friction: p.friction,
            beta: p.beta,
            tau_ext: p.tau_ext,
        }
    }
}

#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct PyPendulumParams {
    m: f64,
    l: f64,
    b: f64,
    k_max: f64,
}

impl From<PyPendulumParams> for PendulumParams {
    fn from(p: PyPendulumParams) -> Self {
        PendulumParams {
            m: p.m,
            l: p.l,
            b: p.b,
            k_max: p.k_max,
        }
    }
}

/// A fixed-size vector from a 1-D array of exactly `N` entries.
pub fn vector<const N: usize>(
    a: &PyReadonlyArray1<'_, f64>,
    what: &str,
) -> PyResult<SVector<f64, N>> {
    let s = a.as_slice()?;
    if s.len() != N {
        return Err(PyValueError::new_err(format!(
            "`{what}` must have {N} entries, got {}",
            s.len()
        )));
    }
    Ok(SVector::<f64, N>::from_column_slice(s))
}

/// Rows of an `(n, N)` array as fixed-size vectors.
pub fn rows<const N: usize>(
    a: &PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<Vec<SVector<f64, N>>> {
    let view = a.as_array();
    if view.ncols() != N {
        return Err(PyValueError::new_err(format!(
            "`{what}` must have {N} columns, got {}",
            view.ncols()
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| SVector::<f64, N>::from_iterator(r.iter().copied()))
        .collect())
}

/// An `(n, N)` array from fixed-size vectors (numpy is row-major: copy row by row).
pub fn matrix<'py, const N: usize>(
    py: Python<'py>,
    v: &[SVector<f64, N>],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flat_map(|r| r.iter().copied()).collect();
    PyArray1::from_vec(py, flat).reshape([v.len(), N])
}

pub fn array<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}
