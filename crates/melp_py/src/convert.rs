//! Conversions shared by the bindings: array-likes to Rust vectors with
//! shape checks, integers with range checks, core errors to `ValueError`,
//! panics caught, thread pools, Ctrl-C.
//!
//! Every binding body runs under [`guard`] (or [`run`] /
//! [`run_interruptible`], which guard the core work they release the GIL
//! for): a panic becomes a `ValueError` saying it is an internal error, and
//! never reaches Python as a `PanicException`.

use numpy::ndarray::{Array, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};
use slip_core::error::Interrupt;
use slip_core::MelpError;
use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc;
use std::time::Duration;

/// Threads a call may ask for (`threads=`).
pub const MAX_THREADS: usize = 1024;

/// How often a long call looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// A core error as the Python `ValueError` it becomes.
pub fn value_error(error: MelpError) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// The `ValueError` of a caught panic (a bug in the core or the bindings).
fn panic_error(panic: Box<dyn Any + Send>) -> PyErr {
    let message = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    PyValueError::new_err(format!("internal error in melp._core: {message}"))
}

/// The panic guard of a binding: runs `body` (with the GIL held) and turns a
/// panic into a `ValueError`, so that no `PanicException` reaches Python.
pub fn guard<T>(body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|panic| Err(panic_error(panic)))
}

/// The thread pool of `threads` (`None`: the global rayon pool).
fn pool(threads: Option<usize>) -> PyResult<Option<rayon::ThreadPool>> {
    match threads {
        None => Ok(None),
        Some(n) if n == 0 || n > MAX_THREADS => Err(PyValueError::new_err(format!(
            "threads must be between 1 and {MAX_THREADS}, got {n}"
        ))),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(Some)
            .map_err(|e| PyValueError::new_err(format!("threads: {e}"))),
    }
}

/// Runs short core work with the GIL released, on `threads` threads (the
/// global rayon pool when `None`); a panic becomes a `ValueError`. For work
/// that is bounded well below a second; longer work goes through
/// [`run_interruptible`].
pub fn run<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    work: impl FnOnce() -> slip_core::Result<T> + Send,
) -> PyResult<T> {
    let pool = pool(threads)?;
    let outcome = py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| match &pool {
            Some(pool) => pool.install(work),
            None => work(),
        }))
    });
    match outcome {
        Ok(result) => result.map_err(value_error),
        Err(panic) => Err(panic_error(panic)),
    }
}

/// [`run`] for work that may take long (batches, searches): the work runs
/// on a helper thread while this one, every 50 ms, takes the GIL to look
/// for signals. On Ctrl-C the work's [`Interrupt`] is raised, the work stops
/// at its next check, and the `KeyboardInterrupt` is raised in Python.
pub fn run_interruptible<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    work: impl FnOnce(&Interrupt) -> slip_core::Result<T> + Send,
) -> PyResult<T> {
    let pool = pool(threads)?;
    let interrupt = Interrupt::default();
    let (sender, receiver) = mpsc::channel();
    std::thread::scope(|scope| {
        let (pool, interrupt) = (&pool, &interrupt);
        scope.spawn(move || {
            let outcome = catch_unwind(AssertUnwindSafe(|| match pool {
                Some(pool) => pool.install(|| work(interrupt)),
                None => work(interrupt),
            }));
            let _ = sender.send(outcome);
        });
        let mut signal: Option<PyErr> = None;
        let mut receiver = receiver;
        loop {
            let wait = if signal.is_some() {
                Duration::MAX
            } else {
                SIGNAL_POLL
            };
            let (back, received) = py.detach(move || {
                let received = receiver.recv_timeout(wait);
                (receiver, received)
            });
            receiver = back;
            match received {
                Ok(outcome) => {
                    return match (signal, outcome) {
                        (Some(error), _) => Err(error),
                        (None, Ok(result)) => result.map_err(value_error),
                        (None, Err(panic)) => Err(panic_error(panic)),
                    };
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(error) = py.check_signals() {
                        interrupt.raise();
                        signal = Some(error);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PyValueError::new_err(
                        "internal error in melp._core: the worker thread ended without a result",
                    ));
                }
            }
        }
    })
}

/// A float argument (`#[pyo3(from_py_with = real)]`): what `float(obj)`
/// gives, except that an integer beyond the range of `f64` is a `ValueError`
/// rather than an `OverflowError` (pyo3 notes which argument).
pub fn real(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    obj.extract::<f64>().map_err(|error| {
        if error.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) {
            PyValueError::new_err(format!(
                "expected a finite number, got an integer beyond the range of f64 ({error})"
            ))
        } else {
            error
        }
    })
}

/// An optional float argument (`None` or [`real`]).
pub fn optional_real(obj: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    if obj.is_none() {
        Ok(None)
    } else {
        real(obj).map(Some)
    }
}

/// An integer argument in `[min, max]`: a Python `int` (or anything with
/// `__index__`, such as a numpy integer; not a bool). Out of range is a
/// `ValueError` naming `name` and the range; not an integer, too.
pub fn integer(name: &str, obj: &Bound<'_, PyAny>, min: u64, max: u64) -> PyResult<u64> {
    let out_of_range = || {
        PyValueError::new_err(format!(
            "{name} must be an integer between {min} and {max}, got {}",
            obj.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    };
    if obj.is_instance_of::<PyBool>() {
        return Err(out_of_range());
    }
    let index = if obj.is_instance_of::<PyInt>() {
        obj.clone()
    } else {
        obj.call_method0("__index__").map_err(|_| {
            PyValueError::new_err(format!(
                "{name} must be an integer, got {}",
                obj.get_type()
                    .name()
                    .map_or_else(|_| "?".into(), |n| n.to_string())
            ))
        })?
    };
    match index.extract::<u64>() {
        Ok(value) if (min..=max).contains(&value) => Ok(value),
        _ => Err(out_of_range()),
    }
}

/// A size or count argument in `[min, max]` (see [`integer`]).
pub fn count(name: &str, obj: &Bound<'_, PyAny>, min: usize, max: usize) -> PyResult<usize> {
    integer(name, obj, min as u64, max as u64).map(|v| v as usize)
}

/// The optional `threads=` argument: `None`, or between 1 and [`MAX_THREADS`].
pub fn threads(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    match obj {
        Some(obj) if !obj.is_none() => count("threads", obj, 1, MAX_THREADS).map(Some),
        _ => Ok(None),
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
