//! Bindings of `slip_core::policy`.

use crate::convert::{floats, guard, matrix, run, threads, to_numpy, value_error, vector};
use numpy::PyArrayDyn;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::IntoPyDict;
use slip_core::nalgebra::DMatrix;
use slip_core::policy::{self as core};
use std::path::PathBuf;

/// A sparse linear policy `action = W ((s - mean) / std)` with a mask of
/// trainable entries and named observations (columns) and actions (rows).
#[pyclass(eq, from_py_object, module = "melp._core")]
#[derive(Clone, PartialEq)]
pub struct SparseLinearPolicy(pub core::SparseLinearPolicy);

fn default_names(prefix: &str, n: usize) -> Vec<String> {
    (0..n).map(|i| format!("{prefix}{i}")).collect()
}

fn row_major(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

fn weights_matrix(obj: &Bound<'_, PyAny>) -> PyResult<DMatrix<f64>> {
    let (rows, cols, data) = matrix("weights", obj, None)?;
    Ok(row_major(rows, cols, &data))
}

/// The mask of trainable entries: booleans, or numbers that are 0 or 1.
fn mask_matrix(obj: &Bound<'_, PyAny>, n_act: usize, n_obs: usize) -> PyResult<DMatrix<bool>> {
    let m = floats("mask", obj)?;
    if m.shape != [n_act, n_obs] {
        return Err(PyValueError::new_err(format!(
            "mask must have the shape of weights ({n_act}, {n_obs}), got {:?}",
            m.shape
        )));
    }
    if let Some(bad) = m.data.iter().find(|v| **v != 0.0 && **v != 1.0) {
        return Err(PyValueError::new_err(format!(
            "mask must hold booleans (or 0 and 1), got {bad}"
        )));
    }
    Ok(DMatrix::from_row_iterator(
        n_act,
        n_obs,
        m.data.iter().map(|v| *v == 1.0),
    ))
}

#[pymethods]
impl SparseLinearPolicy {
    /// `weights` is `(n_actions, n_observations)`; `mask` (same shape,
    /// booleans) marks the trainable entries, all by default; names default
    /// to `s0, s1, ...` and `a0, a1, ...`.
    #[new]
    #[pyo3(signature = (weights, mask = None, observation_names = None, action_names = None))]
    fn new(
        weights: &Bound<'_, PyAny>,
        mask: Option<&Bound<'_, PyAny>>,
        observation_names: Option<Vec<String>>,
        action_names: Option<Vec<String>>,
    ) -> PyResult<Self> {
        guard(|| {
            let w = weights_matrix(weights)?;
            let (n_act, n_obs) = w.shape();
            let mask = match mask {
                None => DMatrix::from_element(n_act, n_obs, true),
                Some(m) => mask_matrix(m, n_act, n_obs)?,
            };
            core::SparseLinearPolicy::new(
                w,
                mask,
                observation_names.unwrap_or_else(|| default_names("s", n_obs)),
                action_names.unwrap_or_else(|| default_names("a", n_act)),
            )
            .map(Self)
            .map_err(value_error)
        })
    }

    /// `(n_actions, n_observations)`.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.0.n_actions(), self.0.n_observations())
    }
    #[getter]
    fn n_observations(&self) -> usize {
        self.0.n_observations()
    }
    #[getter]
    fn n_actions(&self) -> usize {
        self.0.n_actions()
    }
    /// A copy of W, shape (n_actions, n_observations).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok(to_numpy(
                py,
                &[self.0.n_actions(), self.0.n_observations()],
                self.0.to_file().weights.concat(),
            ))
        })
    }
    /// A copy of the mask of trainable entries (bool), shape of W.
    #[getter]
    fn mask<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let rows = self.0.to_file().mask;
            let numpy = py.import("numpy")?;
            numpy.call_method1("array", (rows,))
        })
    }
    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.0.observation_names().to_vec()
    }
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.0.action_names().to_vec()
    }
    #[getter]
    fn observation_mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok(to_numpy(
                py,
                &[self.0.n_observations()],
                self.0.observation_mean().as_slice().to_vec(),
            ))
        })
    }
    #[getter]
    fn observation_std<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok(to_numpy(
                py,
                &[self.0.n_observations()],
                self.0.observation_std().as_slice().to_vec(),
            ))
        })
    }

    /// The action for one observation, shape (n_actions,).
    fn act<'py>(
        &self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            let s = vector("observation", observation, Some(self.0.n_observations()))?;
            let a = self.0.act(&s).map_err(value_error)?;
            Ok(to_numpy(py, &[a.len()], a))
        })
    }

    /// The trainable entries of W, row-major, shape (n_trainable,).
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            let p = self.0.parameters();
            Ok(to_numpy(py, &[p.len()], p))
        })
    }

    /// Adds `delta` (one value per trainable entry) to the trainable entries.
    fn add_to_parameters(&mut self, delta: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            let d = vector("delta", delta, None)?;
            self.0.add_to_parameters(&d).map_err(value_error)
        })
    }

    /// Replaces W (same shape).
    fn set_weights(&mut self, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            self.0
                .set_weights(weights_matrix(weights)?)
                .map_err(value_error)
        })
    }

    /// Sets the observation normalization `(s - mean) / std`.
    fn set_normalization(
        &mut self,
        mean: &Bound<'_, PyAny>,
        std: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        guard(|| {
            let n = Some(self.0.n_observations());
            let (mean, std) = (vector("mean", mean, n)?, vector("std", std, n)?);
            self.0.set_normalization(&mean, &std).map_err(value_error)
        })
    }

    /// The options of the controller this policy was trained with, by name
    /// (a dict; empty: the controller's defaults).
    #[getter]
    fn controller_options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = py.import("json")?;
        json.call_method1("loads", (self.0.controller_options_json(),))
    }

    /// Sets them from a dict of JSON values (checked by the controller that
    /// uses them); anything else is a `ValueError` that changes nothing.
    fn set_controller_options(&mut self, options: &Bound<'_, PyAny>) -> PyResult<()> {
        if !options.is_instance_of::<pyo3::types::PyDict>() {
            return Err(PyValueError::new_err(format!(
                "controller_options must be a dict of options by name, got {:.80}",
                options.repr()?.to_string()
            )));
        }
        let json = options.py().import("json")?;
        let text: String = json
            .call_method(
                "dumps",
                (options,),
                Some(&[("allow_nan", false)].into_py_dict(options.py())?),
            )
            .map_err(|e| {
                // json.dumps's own refusals; anything else (a KeyboardInterrupt
                // landing here, say) goes on as it is.
                let py = options.py();
                if e.is_instance_of::<PyTypeError>(py) || e.is_instance_of::<PyValueError>(py) {
                    PyValueError::new_err(format!("controller_options must be JSON values: {e}"))
                } else {
                    e
                }
            })?
            .extract()?;
        guard(|| {
            self.0
                .set_controller_options_json(&text)
                .map_err(value_error)
        })
    }

    /// Writes the policy (JSON, see the module docs) atomically to `path`.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        guard(|| self.0.save(&path).map_err(value_error))
    }

    /// Reads a policy written by `save`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            core::SparseLinearPolicy::load(&path)
                .map(Self)
                .map_err(value_error)
        })
    }

    fn to_json(&self) -> PyResult<String> {
        guard(|| Ok(self.0.to_json()))
    }

    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        guard(|| {
            let file = serde_json_from_str(text)?;
            core::SparseLinearPolicy::from_file(file)
                .map(Self)
                .map_err(|e| PyValueError::new_err(format!("policy file: {e}")))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "SparseLinearPolicy(n_actions={}, n_observations={}, trainable={})",
            self.0.n_actions(),
            self.0.n_observations(),
            self.0.trainable_indices().len()
        )
    }
}

fn serde_json_from_str(text: &str) -> PyResult<core::PolicyFile> {
    slip_core::policy::parse_policy_file(text).map_err(value_error)
}

/// `B` policies on `B` observations in one parallel call.
#[pyfunction]
#[pyo3(signature = (weights, observations, mean = None, std = None, threads = None))]
fn act_batch<'py>(
    py: Python<'py>,
    weights: &Bound<'py, PyAny>,
    observations: &Bound<'py, PyAny>,
    mean: Option<&Bound<'py, PyAny>>,
    std: Option<&Bound<'py, PyAny>>,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    guard(|| {
        let threads = self::threads(threads)?;
        let w = floats("weights", weights)?;
        let (batch, n_obs, obs) = matrix("observations", observations, None)?;
        let [b, n_act, cols] = w.shape[..] else {
            return Err(PyValueError::new_err(format!(
                "weights must have shape (B, n_actions, n_observations), got {:?}",
                w.shape
            )));
        };
        if b != batch || cols != n_obs {
            return Err(PyValueError::new_err(format!(
            "weights must have shape ({batch}, n_actions, {n_obs}) to match observations, got {:?}",
            w.shape
        )));
        }
        let mean = mean.map_or(Ok(vec![0.0; n_obs]), |m| vector("mean", m, Some(n_obs)))?;
        let std = std.map_or(Ok(vec![1.0; n_obs]), |s| vector("std", s, Some(n_obs)))?;
        let actions = run(py, threads, || {
            core::act_batch(&w.data, &obs, n_obs, &mean, &std)
        })?;
        Ok(to_numpy(py, &[batch, n_act], actions))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SparseLinearPolicy>()?;
    m.add_function(wrap_pyfunction!(act_batch, m)?)?;
    Ok(())
}
