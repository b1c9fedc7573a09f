//! Conversion between numpy arrays and the core's fixed-size vectors. No physics here.

use nalgebra::{SMatrix, SVector};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3,
};
use pyo3::prelude::*;

use crate::errors::input_error;

/// A fixed-size vector from a 1-D array of exactly `N` entries.
pub fn vector<const N: usize>(
    a: &PyReadonlyArray1<'_, f64>,
    what: &str,
) -> PyResult<SVector<f64, N>> {
    let s = a.as_slice()?;
    if s.len() != N {
        return Err(input_error(format!(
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
        return Err(input_error(format!(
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

/// Feedback gains `K_k` (3×6) as an `(n, 3, 6)` array, each row-major.
pub fn gain_array<'py>(
    py: Python<'py>,
    k: &[SMatrix<f64, 3, 6>],
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let flat: Vec<f64> = k
        .iter()
        .flat_map(|g| (0..3).flat_map(move |i| (0..6).map(move |j| g[(i, j)])))
        .collect();
    PyArray1::from_vec(py, flat).reshape([k.len(), 3, 6])
}

/// Matrices `M_k` (R×C) as an `(n, R, C)` array, each row-major.
pub fn matrices<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &[SMatrix<f64, R, C>],
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let flat: Vec<f64> = m
        .iter()
        .flat_map(|g| (0..R).flat_map(move |i| (0..C).map(move |j| g[(i, j)])))
        .collect();
    PyArray1::from_vec(py, flat).reshape([m.len(), R, C])
}

/// An `(n, 3, 6)` array of feedback gains, as [`gain_array`] writes them.
pub fn gains(a: &PyReadonlyArray3<'_, f64>, what: &str) -> PyResult<Vec<SMatrix<f64, 3, 6>>> {
    let view = a.as_array();
    let shape = view.shape();
    if shape[1..] != [3, 6] {
        return Err(input_error(format!(
            "`{what}` must have shape (n, 3, 6), got {shape:?}"
        )));
    }
    Ok(view
        .outer_iter()
        .map(|g| SMatrix::<f64, 3, 6>::from_fn(|i, j| g[(i, j)]))
        .collect())
}
