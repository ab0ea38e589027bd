//! Conversions shared by the bindings: array-likes to Rust vectors with
//! shape checks, core errors to `ValueError`, panics caught, thread pools.

use numpy::ndarray::{Array, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use slip_core::MelpError;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// A core error as the Python `ValueError` it becomes.
pub fn value_error(error: MelpError) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// Runs core work with the GIL released, on `threads` threads (the global
/// rayon pool when `None`); a panic becomes a `ValueError`.
pub fn run<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    work: impl FnOnce() -> slip_core::Result<T> + Send,
) -> PyResult<T> {
    let pool = match threads {
        None => None,
        Some(0) => return Err(PyValueError::new_err("threads must be >= 1, got 0")),
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| PyValueError::new_err(format!("threads: {e}")))?,
        ),
    };
    let outcome = py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| match &pool {
            Some(pool) => pool.install(work),
            None => work(),
        }))
    });
    match outcome {
        Ok(result) => result.map_err(value_error),
        Err(panic) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyValueError::new_err(format!(
                "internal error in melp._core: {message}"
            )))
        }
    }
}

/// An array-like of floats with its shape, in row-major order.
pub struct FloatArray {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// Reads any array-like of numbers as float64, naming `name` on failure.
pub fn floats(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<FloatArray> {
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e: PyErr| {
        PyValueError::new_err(format!("{name} must be an array of numbers: {e}"))
    })?;
    let view = array.as_array();
    Ok(FloatArray {
        shape: view.shape().to_vec(),
        data: view.iter().copied().collect(),
    })
}

fn shape_error(name: &str, expected: &str, found: &[usize]) -> PyErr {
    let found = match found {
        [n] => format!("({n},)"),
        dims => format!(
            "({})",
            dims.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    PyValueError::new_err(format!("{name} must have shape {expected}, got {found}"))
}

/// A 1-D array-like, optionally of a given length.
pub fn vector(name: &str, obj: &Bound<'_, PyAny>, len: Option<usize>) -> PyResult<Vec<f64>> {
    let a = floats(name, obj)?;
    match (a.shape.as_slice(), len) {
        ([n], Some(expected)) if *n == expected => Ok(a.data),
        ([_], None) => Ok(a.data),
        (found, Some(expected)) => Err(shape_error(name, &format!("({expected},)"), found)),
        (found, None) => Err(shape_error(name, "(n,)", found)),
    }
}

/// A 2-D array-like `(rows, cols)`, optionally with a given column count.
pub fn matrix(
    name: &str,
    obj: &Bound<'_, PyAny>,
    cols: Option<usize>,
) -> PyResult<(usize, usize, Vec<f64>)> {
    let a = floats(name, obj)?;
    match (a.shape.as_slice(), cols) {
        ([r, c], Some(expected)) if *c == expected => Ok((*r, *c, a.data)),
        ([r, c], None) => Ok((*r, *c, a.data)),
        (found, Some(expected)) => Err(shape_error(name, &format!("(n, {expected})"), found)),
        (found, None) => Err(shape_error(name, "(rows, cols)", found)),
    }
}

/// Rows of 4 floats (`(B, 4)`) as fixed-size arrays.
pub fn rows4(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 4]>> {
    let (_, _, data) = matrix(name, obj, Some(4))?;
    Ok(data
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect())
}

/// A numpy array of the given shape from row-major data.
pub fn to_numpy<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<f64>,
) -> Bound<'py, PyArrayDyn<f64>> {
    Array::from_shape_vec(IxDyn(shape), data)
        .expect("shape matches the data")
        .into_dyn()
        .into_pyarray(py)
}
