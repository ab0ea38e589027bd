//! Bindings of `slip_core::slip`.

use crate::convert::{
    guard, optional_real, real, rows4, run, run_interruptible, threads, to_numpy, value_error,
    vector,
};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use slip_core::slip::{self as core, Apex, FlightEnd, StanceOptions};

/// Physical parameters of the SLIP model (SI units): mass `m` (kg), rest leg
/// length `l0` (m), leg stiffness `k` (N/m), gravity `g` (m/s²). Each must
/// be finite and > 0.
#[pyclass(frozen, eq, from_py_object, module = "melp._core")]
#[derive(Clone, PartialEq)]
pub struct SlipParams(pub core::SlipParams);

#[pymethods]
impl SlipParams {
    #[new]
    #[pyo3(signature = (mass, leg_length, stiffness, gravity = 9.81))]
    fn new(
        #[pyo3(from_py_with = real)] mass: f64,
        #[pyo3(from_py_with = real)] leg_length: f64,
        #[pyo3(from_py_with = real)] stiffness: f64,
        #[pyo3(from_py_with = real)] gravity: f64,
    ) -> PyResult<Self> {
        guard(|| {
            core::SlipParams::new(mass, leg_length, stiffness, gravity)
                .map(Self)
                .map_err(value_error)
        })
    }

    #[getter]
    fn mass(&self) -> f64 {
        self.0.mass
    }

    #[getter]
    fn leg_length(&self) -> f64 {
        self.0.leg_length
    }

    #[getter]
    fn stiffness(&self) -> f64 {
        self.0.stiffness
    }

    #[getter]
    fn gravity(&self) -> f64 {
        self.0.gravity
    }

    fn __repr__(&self) -> String {
        let p = &self.0;
        format!(
            "SlipParams(mass={}, leg_length={}, stiffness={}, gravity={})",
            p.mass, p.leg_length, p.stiffness, p.gravity
        )
    }
}

/// One parameter set.
fn one_params(obj: &Bound<'_, PyAny>) -> PyResult<core::SlipParams> {
    obj.extract::<SlipParams>()
        .map(|p| p.0)
        .map_err(|_| PyValueError::new_err("params must be a SlipParams"))
}

/// One parameter set, or a sequence of them (one per batch row).
fn params_list(obj: &Bound<'_, PyAny>) -> PyResult<Vec<core::SlipParams>> {
    if let Ok(p) = obj.extract::<SlipParams>() {
        return Ok(vec![p.0]);
    }
    obj.extract::<Vec<SlipParams>>()
        .map(|v| v.into_iter().map(|p| p.0).collect())
        .map_err(|_| {
            PyValueError::new_err("params must be a SlipParams or a sequence of SlipParams")
        })
}

fn options(rtol: f64, atol: f64, t_max: f64) -> StanceOptions {
    StanceOptions {
        t_max,
        ..StanceOptions::with_tolerances(rtol, atol)
    }
}

fn state4(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; 4]> {
    let v = vector(name, obj, Some(4))?;
    Ok([v[0], v[1], v[2], v[3]])
}

/// A stance phase: the solver's accepted steps and the liftoff.
#[pyclass(frozen, module = "melp._core")]
pub struct StanceResult {
    trajectory: core::StanceTrajectory,
}

#[pymethods]
impl StanceResult {
    /// Times of the accepted solver steps (s since touchdown), shape (n,).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok(to_numpy(
                py,
                &[self.trajectory.t.len()],
                self.trajectory.t.clone(),
            ))
        })
    }

    /// COM states `[x, xdot, z, zdot]` relative to the foot at `t`, shape (n, 4).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok({
                let s = &self.trajectory.states;
                to_numpy(py, &[s.len(), 4], s.concat())
            })
        })
    }

    /// COM state at liftoff, shape (4,); NaN when the stance failed.
    #[getter]
    fn liftoff<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok({
                let state = self.trajectory.end.map_or([f64::NAN; 4], |e| e.liftoff);
                to_numpy(py, &[4], state.to_vec())
            })
        })
    }

    /// Stance duration (s); on failure, the time the failure was detected.
    #[getter]
    fn duration(&self) -> f64 {
        match self.trajectory.end {
            Ok(end) => end.duration,
            Err((_, t)) => t,
        }
    }

    /// `None`, or why the stance did not end in liftoff: "leg_collapsed",
    /// "com_below_ground", "no_liftoff" or "integration_failed".
    #[getter]
    fn failure(&self) -> Option<&'static str> {
        self.trajectory.end.err().map(|(f, _)| f.name())
    }

    fn __repr__(&self) -> String {
        format!(
            "StanceResult(duration={}, steps={}, failure={})",
            self.duration(),
            self.trajectory.t.len(),
            self.failure().map_or("None".into(), |f| format!("'{f}'"))
        )
    }
}

#[pyfunction]
#[pyo3(signature = (params, touchdown_state, rtol = 1e-10, atol = 1e-12, t_max = 5.0))]
fn stance(
    py: Python<'_>,
    params: &Bound<'_, PyAny>,
    touchdown_state: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
    #[pyo3(from_py_with = real)] t_max: f64,
) -> PyResult<StanceResult> {
    guard(|| {
        let params = one_params(params)?;
        let td = state4("touchdown_state", touchdown_state)?;
        let opts = options(rtol, atol, t_max);
        let trajectory = run(py, None, || core::stance(&params, &td, &opts))?;
        Ok(StanceResult { trajectory })
    })
}

#[pyfunction]
#[pyo3(signature = (params, touchdown_states, rtol = 1e-10, atol = 1e-12, t_max = 5.0, threads = None))]
#[allow(clippy::type_complexity)]
fn stance_batch<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    touchdown_states: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
    #[pyo3(from_py_with = real)] t_max: f64,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
    guard(|| {
        let params = params_list(params)?;
        let states = rows4("touchdown_states", touchdown_states)?;
        let opts = options(rtol, atol, t_max);
        let ends = run_interruptible(py, self::threads(threads)?, |interrupt| {
            core::stance_batch(&params, &states, &opts, interrupt)
        })?;
        let n = ends.len();
        let liftoff = ends
            .iter()
            .flat_map(|e| e.map_or([f64::NAN; 4], |e| e.liftoff))
            .collect();
        let durations = ends
            .iter()
            .map(|e| e.map_or(f64::NAN, |e| e.duration))
            .collect();
        Ok((
            to_numpy(py, &[n, 4], liftoff),
            to_numpy(py, &[n], durations),
        ))
    })
}

#[pyfunction]
fn energy<'py>(
    py: Python<'py>,
    params: &Bound<'_, PyAny>,
    states: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let params = one_params(params)?;
        let single = crate::convert::floats("states", states)?.shape.len() == 1;
        let rows = if single {
            vec![state4("states", states)?]
        } else {
            rows4("states", states)?
        };
        let energies = core::energies(&params, &rows).map_err(value_error)?;
        if single {
            Ok(energies[0].into_pyobject(py)?.into_any())
        } else {
            Ok(to_numpy(py, &[energies.len()], energies).into_any())
        }
    })
}

/// A sampled stance + flight reference in the frame of the stance foot.
#[pyclass(frozen, module = "melp._core")]
pub struct HopReference(pub core::HopReference);

impl HopReference {
    fn column<'py>(&self, py: Python<'py>, j: usize) -> Bound<'py, PyArrayDyn<f64>> {
        let s = &self.0.samples;
        to_numpy(py, &[s.len()], s.iter().map(|row| row[j]).collect())
    }
}

#[pymethods]
impl HopReference {
    /// Sampling period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.0.dt
    }
    /// Rows `[t, x, xdot, xddot, z, zdot, zddot]`, shape (n, 7).
    #[getter]
    fn samples<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            Ok({
                let s = &self.0.samples;
                to_numpy(py, &[s.len(), 7], s.concat())
            })
        })
    }
    /// Sample times (s since touchdown).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 0)))
    }
    /// COM x relative to the stance foot (m).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 1)))
    }
    /// Forward velocity (m/s).
    #[getter]
    fn xdot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 2)))
    }
    /// Forward acceleration (m/s²).
    #[getter]
    fn xddot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 3)))
    }
    /// COM height above the stance foot (m).
    #[getter]
    fn z<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 4)))
    }
    /// Vertical velocity (m/s).
    #[getter]
    fn zdot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 5)))
    }
    /// Vertical acceleration (m/s²).
    #[getter]
    fn zddot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(self.column(py, 6)))
    }
    #[getter]
    fn liftoff_time(&self) -> f64 {
        self.0.liftoff_time
    }
    #[getter]
    fn apex_time(&self) -> f64 {
        self.0.apex_time
    }
    #[getter]
    fn touchdown_time(&self) -> f64 {
        self.0.touchdown_time
    }
    #[getter]
    fn liftoff_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(to_numpy(py, &[4], self.0.liftoff_state.to_vec())))
    }
    #[getter]
    fn touchdown_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| Ok(to_numpy(py, &[4], self.0.touchdown_state.to_vec())))
    }
    #[getter]
    fn failure(&self) -> Option<&'static str> {
        self.0.failure.map(|f| f.name())
    }
    /// The row `[t, x, xdot, xddot, z, zdot, zddot]` at time `t` (s since
    /// touchdown), interpolated linearly and held after the last sample.
    fn at<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = real)] t: f64,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        guard(|| {
            if !t.is_finite() {
                return Err(PyValueError::new_err(format!("t must be finite, got {t}")));
            }
            Ok(to_numpy(py, &[7], self.0.at(t).to_vec()))
        })
    }
    fn __len__(&self) -> usize {
        self.0.samples.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "HopReference(samples={}, liftoff_time={}, apex_time={}, touchdown_time={}, failure={})",
            self.0.samples.len(),
            self.0.liftoff_time,
            self.0.apex_time,
            self.0.touchdown_time,
            self.failure().map_or("None".into(), |f| format!("'{f}'"))
        )
    }
}

#[pyfunction]
#[pyo3(signature = (params, touchdown_state, dt, touchdown_angle = None, rtol = 1e-10, atol = 1e-12, t_max = 5.0))]
#[allow(clippy::too_many_arguments)]
fn hop_reference(
    py: Python<'_>,
    params: &Bound<'_, PyAny>,
    touchdown_state: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = real)] dt: f64,
    #[pyo3(from_py_with = optional_real)] touchdown_angle: Option<f64>,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
    #[pyo3(from_py_with = real)] t_max: f64,
) -> PyResult<HopReference> {
    guard(|| {
        let params = one_params(params)?;
        let td = state4("touchdown_state", touchdown_state)?;
        let end = touchdown_angle.map_or(FlightEnd::TouchdownHeight, FlightEnd::TouchdownAngle);
        let opts = options(rtol, atol, t_max);
        run(py, None, || {
            core::hop_reference(&params, &td, dt, end, &opts)
        })
        .map(HopReference)
    })
}

#[pyfunction]
#[pyo3(signature = (params, touchdown_states, dt, touchdown_angle = None, rtol = 1e-10, atol = 1e-12, t_max = 5.0, threads = None))]
#[allow(clippy::too_many_arguments)]
fn hop_reference_batch(
    py: Python<'_>,
    params: &Bound<'_, PyAny>,
    touchdown_states: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = real)] dt: f64,
    #[pyo3(from_py_with = optional_real)] touchdown_angle: Option<f64>,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
    #[pyo3(from_py_with = real)] t_max: f64,
    threads: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<HopReference>> {
    guard(|| {
        let params = params_list(params)?;
        let states = rows4("touchdown_states", touchdown_states)?;
        let end = touchdown_angle.map_or(FlightEnd::TouchdownHeight, FlightEnd::TouchdownAngle);
        let opts = options(rtol, atol, t_max);
        let references = run_interruptible(py, self::threads(threads)?, |interrupt| {
            core::hop_reference_batch(&params, &states, dt, end, &opts, interrupt)
        })?;
        Ok(references.into_iter().map(HopReference).collect())
    })
}

#[pyfunction]
#[pyo3(signature = (params, speed, apex_height, touchdown_angle, rtol = 1e-10, atol = 1e-12))]
fn return_map(
    py: Python<'_>,
    params: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = real)] speed: f64,
    #[pyo3(from_py_with = real)] apex_height: f64,
    #[pyo3(from_py_with = real)] touchdown_angle: f64,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
) -> PyResult<(f64, f64)> {
    guard(|| {
        let params = one_params(params)?;
        let apex = Apex {
            speed,
            height: apex_height,
        };
        let opts = StanceOptions::with_tolerances(rtol, atol);
        let next = run(py, None, || {
            core::return_map(&params, &apex, touchdown_angle, &opts)
        })?;
        Ok(next.map_or((f64::NAN, f64::NAN), |a| (a.speed, a.height)))
    })
}

#[pyfunction]
#[pyo3(signature = (params, speeds, apex_heights, touchdown_angles, rtol = 1e-10, atol = 1e-12, threads = None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn return_map_batch<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    speeds: &Bound<'py, PyAny>,
    apex_heights: &Bound<'py, PyAny>,
    touchdown_angles: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
    guard(|| {
        let params = params_list(params)?;
        let speeds = vector("speeds", speeds, None)?;
        let heights = vector("apex_heights", apex_heights, Some(speeds.len()))?;
        let angles = vector("touchdown_angles", touchdown_angles, Some(speeds.len()))?;
        let apexes: Vec<Apex> = speeds
            .iter()
            .zip(&heights)
            .map(|(&speed, &height)| Apex { speed, height })
            .collect();
        let opts = StanceOptions::with_tolerances(rtol, atol);
        let next = run_interruptible(py, self::threads(threads)?, |interrupt| {
            core::return_map_batch(&params, &apexes, &angles, &opts, interrupt)
        })?;
        let n = next.len();
        let next_speeds = next
            .iter()
            .map(|a| a.map_or(f64::NAN, |a| a.speed))
            .collect();
        let next_heights = next
            .iter()
            .map(|a| a.map_or(f64::NAN, |a| a.height))
            .collect();
        Ok((
            to_numpy(py, &[n], next_speeds),
            to_numpy(py, &[n], next_heights),
        ))
    })
}

#[pyfunction]
#[pyo3(signature = (params, speed, apex_height, rtol = 1e-10, atol = 1e-12))]
fn fixed_points<'py>(
    py: Python<'py>,
    params: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = real)] speed: f64,
    #[pyo3(from_py_with = real)] apex_height: f64,
    #[pyo3(from_py_with = real)] rtol: f64,
    #[pyo3(from_py_with = real)] atol: f64,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    guard(|| {
        let params = one_params(params)?;
        let opts = StanceOptions::with_tolerances(rtol, atol);
        let angles = run_interruptible(py, None, |interrupt| {
            core::fixed_points(&params, speed, apex_height, &opts, interrupt)
        })?;
        Ok(to_numpy(py, &[angles.len()], angles))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SlipParams>()?;
    m.add_class::<StanceResult>()?;
    m.add_class::<HopReference>()?;
    m.add_function(wrap_pyfunction!(stance, m)?)?;
    m.add_function(wrap_pyfunction!(stance_batch, m)?)?;
    m.add_function(wrap_pyfunction!(energy, m)?)?;
    m.add_function(wrap_pyfunction!(hop_reference, m)?)?;
    m.add_function(wrap_pyfunction!(hop_reference_batch, m)?)?;
    m.add_function(wrap_pyfunction!(return_map, m)?)?;
    m.add_function(wrap_pyfunction!(return_map_batch, m)?)?;
    m.add_function(wrap_pyfunction!(fixed_points, m)?)?;
    Ok(())
}
