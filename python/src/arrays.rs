//! numpy arrays in and out. Arrays out take over the `Vec` that holds
//! the values (no copy); vectors of `DVec2` become `(n, 2)` arrays (one
//! copy into a flat buffer). Arrays in are borrowed as slices (the Python
//! layer makes them contiguous `float64` first).

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use softshear::dem_core::Vector;

/// A 1-D array owning `v`.
pub fn vec1<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    v.into_pyarray(py)
}

/// An `(n, 2)` array of `x, y` rows.
pub fn vec2<'py>(py: Python<'py>, v: &[Vector]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flat_map(|p| [p.x, p.y]).collect();
    rows(py, flat, 2)
}

/// An `(n, width)` array of the flat row-major `flat`.
pub fn rows<'py, T: numpy::Element>(
    py: Python<'py>,
    flat: Vec<T>,
    width: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let n = flat.len() / width.max(1);
    flat.into_pyarray(py).reshape([n, width])
}

/// A contiguous 1-D `float64` input as a slice.
pub fn slice<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("`{name}` must be a contiguous 1-D array")))
}

/// A contiguous `(n, 2)` `float64` input as pairs.
pub fn pairs(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; 2]>> {
    let shape = a.shape();
    if shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "`{name}` must have shape (n, 2), not ({}, {})",
            shape[0], shape[1]
        )));
    }
    let flat = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("`{name}` must be a contiguous array")))?;
    Ok(flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// A 1-D `float64` array out.
pub type Array<'py> = Bound<'py, PyArray1<f64>>;
