//! Bindings of `slip_core::ars`.

use crate::convert::{count, guard, integer, matrix, real, to_numpy, value_error, vector};
use crate::policy::SparseLinearPolicy;
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use slip_core::ars::{self as core, ArsConfig, ArsVersion, MAX_DIMENSION, MAX_DIRECTIONS};
use std::path::PathBuf;

/// Running mean and variance of observations (Welford), mergeable.
#[pyclass(eq, from_py_object, module = "melp._core")]
#[derive(Clone, PartialEq)]
pub struct RunningStats(pub core::RunningStats);

#[pymethods]
impl RunningStats {
    /// Empty statistics of `dim` components (`0 <= dim <= 2**20`).
    #[new]
    fn new(dim: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let dim = count("dim", dim, 0, MAX_DIMENSION)?;
            core::RunningStats::checked(dim)
                .map(Self)
                .map_err(value_error)
        })
    }
    /// Adds one observation (shape (dim,)) or a batch (shape (n, dim)); on
    /// error nothing is added, not even the rows before the bad one.
    fn push(&mut self, observations: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            let dim = self.0.dim();
            let rows = match vector("observations", observations, Some(dim)) {
                Ok(row) => row,
                Err(_) => matrix("observations", observations, Some(dim))?.2,
            };
            let mut updated = self.0.clone();
            for row in rows.chunks(dim.max(1)) {
                updated.push(row).map_err(value_error)?;
            }
            self.0 = updated;
            Ok(())
        })
    }
    /// Adds every observation counted by `other`.
    fn merge(&mut self, other: &RunningStats) -> PyResult<()> {
        guard(|| self.0.merge(&other.0).map_err(value_error))
    }
    #[getter]
    fn count(&self) -> u64 {
        self.0.count
    }
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(to_numpy(py, &[self.0.dim()], self.0.mean.clone())))
    }
    /// Population variance of each component.
    #[getter]
    fn variance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(to_numpy(py, &[self.0.dim()], self.0.variance())))
    }
    fn __repr__(&self) -> String {
        format!("RunningStats(dim={}, count={})", self.0.dim(), self.0.count)
    }
}

/// Augmented Random Search over the trainable entries of a policy.
/// (Named like the paper's algorithm.)
#[allow(clippy::upper_case_acronyms)]
#[pyclass(module = "melp._core")]
pub struct ARS(core::Ars);

fn version(name: &str) -> PyResult<ArsVersion> {
    match name.to_ascii_lowercase().as_str() {
        "v1" | "v1-t" => Ok(ArsVersion::V1),
        "v2" | "v2-t" => Ok(ArsVersion::V2),
        _ => Err(PyValueError::new_err(format!(
            "version must be 'v1' or 'v2', got {name:?}"
        ))),
    }
}

/// Observation indices from names or integers.
fn observation_indices(
    policy: &SparseLinearPolicy,
    items: &[Bound<'_, PyAny>],
) -> PyResult<Vec<usize>> {
    let names = policy.0.observation_names();
    let last = names.len() - 1;
    items
        .iter()
        .map(|item| {
            if item.is_instance_of::<pyo3::types::PyInt>() || item.hasattr("__index__")? {
                return count("unnormalized", item, 0, last);
            }
            let name: String = item.extract().map_err(|_| {
                PyValueError::new_err("unnormalized must hold observation names or indices")
            })?;
            names.iter().position(|n| *n == name).ok_or_else(|| {
                PyValueError::new_err(format!("unnormalized: unknown observation name {name:?}"))
            })
        })
        .collect()
}

#[pymethods]
impl ARS {
    #[new]
    #[pyo3(signature = (policy, n_directions = None, top_directions = None, step_size = 0.02, noise = 0.03, version = "v2", seed = None, unnormalized = Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        policy: &SparseLinearPolicy,
        n_directions: Option<&Bound<'_, PyAny>>,
        top_directions: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = real)] step_size: f64,
        #[pyo3(from_py_with = real)] noise: f64,
        version: &str,
        seed: Option<&Bound<'_, PyAny>>,
        unnormalized: Vec<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let n_directions = match n_directions {
                None => 8,
                Some(n) => count("n_directions", n, 1, MAX_DIRECTIONS)?,
            };
            let top_directions = match top_directions {
                Some(b) if !b.is_none() => count("top_directions", b, 1, n_directions)?,
                _ => n_directions,
            };
            let config = ArsConfig {
                version: self::version(version)?,
                n_directions,
                top_directions,
                step_size,
                noise,
                seed: seed.map_or(Ok(0), |s| integer("seed", s, 0, u64::MAX))?,
                unnormalized: observation_indices(policy, &unnormalized)?,
            };
            core::Ars::new(policy.0.clone(), config)
                .map(Self)
                .map_err(value_error)
        })
    }

    /// The `2N` perturbed weight matrices, shape (2N, n_actions,
    /// n_observations): `W + noise δ_k` in rows `k < N`, `W − noise δ_k` in
    /// rows `N + k`.
    fn ask<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            let p = self.0.policy();
            let shape = [
                2 * self.0.config().n_directions,
                p.n_actions(),
                p.n_observations(),
            ];
            Ok(to_numpy(py, &shape, self.0.ask().map_err(value_error)?))
        })
    }

    /// `(mean, std)` the asked policies are evaluated with.
    #[getter]
    #[allow(clippy::type_complexity)]
    fn normalization<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
        guard(|| {
            let n = self.0.normalization();
            let dim = n.mean.len();
            Ok((to_numpy(py, &[dim], n.mean), to_numpy(py, &[dim], n.std)))
        })
    }

    /// Updates W from the `2N` returns of the asked policies and merges
    /// `observations` — a `RunningStats` or an array (n, n_observations) of
    /// states visited — into the normalizer. Returns a report dict.
    #[pyo3(signature = (returns, observations = None))]
    fn tell<'py>(
        &mut self,
        py: Python<'py>,
        returns: &Bound<'py, PyAny>,
        observations: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let r = vector("returns", returns, Some(2 * self.0.config().n_directions))?;
            let stats = match observations {
                None => None,
                Some(o) => Some(match o.extract::<RunningStats>() {
                    Ok(s) => s.0,
                    Err(_) => {
                        let mut s = RunningStats(core::RunningStats::new(self.0.stats().dim()));
                        s.push(o)?;
                        s.0
                    }
                }),
            };
            let report = self.0.tell(&r, stats.as_ref()).map_err(value_error)?;
            let dict = PyDict::new(py);
            dict.set_item("iteration", report.iteration)?;
            dict.set_item("mean_return", report.mean_return)?;
            dict.set_item("max_return", report.max_return)?;
            dict.set_item("reward_std", report.reward_std)?;
            dict.set_item("step_norm", report.step_norm)?;
            Ok(dict)
        })
    }

    /// The current policy with the current normalization built in.
    #[getter]
    fn policy(&self) -> PyResult<SparseLinearPolicy> {
        guard(|| Ok(SparseLinearPolicy(self.0.policy())))
    }
    #[getter]
    fn iteration(&self) -> u64 {
        self.0.iteration()
    }
    #[getter]
    fn stats(&self) -> RunningStats {
        RunningStats(self.0.stats().clone())
    }
    /// The hyper-parameters as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.0.config();
        let dict = PyDict::new(py);
        dict.set_item(
            "version",
            if c.version == ArsVersion::V1 {
                "v1"
            } else {
                "v2"
            },
        )?;
        dict.set_item("n_directions", c.n_directions)?;
        dict.set_item("top_directions", c.top_directions)?;
        dict.set_item("step_size", c.step_size)?;
        dict.set_item("noise", c.noise)?;
        dict.set_item("seed", c.seed)?;
        dict.set_item("unnormalized", c.unnormalized.clone())?;
        Ok(dict)
    }
    /// Writes the full state (JSON) atomically to `path`.
    /// It refuses (`ValueError`) a state that would not load back, so the
    /// file at `path` is never replaced by a worse one.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        guard(|| self.0.save(&path).map_err(value_error))
    }
    /// Restores a state written by `save`; it continues bit for bit.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        guard(|| core::Ars::load(&path).map(Self).map_err(value_error))
    }
    fn to_json(&self) -> PyResult<String> {
        guard(|| Ok(self.0.to_json()))
    }
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        guard(|| core::Ars::from_json(text).map(Self).map_err(value_error))
    }
    fn __eq__(&self, other: &ARS) -> bool {
        self.0 == other.0
    }
    fn __repr__(&self) -> String {
        let c = self.0.config();
        format!(
            "ARS(version={:?}, n_directions={}, top_directions={}, iteration={})",
            c.version,
            c.n_directions,
            c.top_directions,
            self.0.iteration()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<RunningStats>()?;
    m.add_class::<ARS>()?;
    Ok(())
}
