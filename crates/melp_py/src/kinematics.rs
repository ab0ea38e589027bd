//! Bindings of `digit_control::kinematics` and `digit_control::ankle`; every
//! call into the core runs under the panic guard ([`run`]).

use crate::convert::run;
use crate::convert::{matrix, to_numpy, value_error, vector};
use crate::fields::Field;
use digit_control::ankle::{
    ankle_terms, monomial_rows, AnkleTransmission as CoreAnkle, MAX_ANKLE_DEGREE,
};
use digit_control::kinematics::{self as core, Side};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use slip_core::error::finite;

fn side(name: &str) -> PyResult<Side> {
    match name {
        "left" => Ok(Side::Left),
        "right" => Ok(Side::Right),
        other => Err(PyValueError::new_err(format!(
            "side must be 'left' or 'right', got {other:?}"
        ))),
    }
}

/// Rows of `N` floats (`(n, N)`).
fn rows<const N: usize>(name: &'static str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; N]>> {
    let (_, _, data) = matrix(name, obj, Some(N))?;
    Ok(data
        .chunks_exact(N)
        .map(|c| std::array::from_fn(|i| c[i]))
        .collect())
}

/// A finite vector of `N` floats.
fn finite_array<const N: usize>(name: &'static str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    let v = vector(name, obj, Some(N))?;
    finite(name, &v).map_err(value_error)?;
    Ok(std::array::from_fn(|i| v[i]))
}

fn finite_scalar(name: &'static str, value: f64) -> PyResult<f64> {
    finite(name, &[value]).map_err(value_error)?;
    Ok(value)
}

/// Forward and inverse kinematics of Digit's leg (see `melp.digit.kinematics`).
#[pyclass(frozen, module = "melp._core")]
pub struct LegKinematics(pub core::LegKinematics);

#[pymethods]
impl LegKinematics {
    #[new]
    #[pyo3(signature = (positions, quaternions, axes, sole, tarsus, ranges))]
    fn new(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        quaternions: &Bound<'_, PyAny>,
        axes: &Bound<'_, PyAny>,
        sole: &Bound<'_, PyAny>,
        tarsus: &Bound<'_, PyAny>,
        ranges: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let description = core::LegDescription {
            positions: rows("positions", positions)?,
            quaternions: rows("quaternions", quaternions)?,
            axes: rows("axes", axes)?,
            sole: finite_array("sole", sole)?,
            tarsus: vector("tarsus", tarsus, None)?,
            ranges: rows("ranges", ranges)?,
        };
        run(py, None, || core::LegKinematics::new(description)).map(Self)
    }

    /// Sole position (m, base frame) at `q = [hip_roll, hip_yaw, hip_pitch, knee]`.
    #[pyo3(signature = (q, side = "left"))]
    fn foot_position<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        side: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = finite_array("q", q)?;
        let side = self::side(side)?;
        let foot = run(py, None, || Ok(self.0.foot_position_for(side, &q)))?;
        Ok(to_numpy(py, &[3], foot.to_vec()))
    }

    /// `(q, residual, converged)` putting the sole at `target` with the hip yaw at `hip_yaw`.
    #[pyo3(signature = (target, hip_yaw, guess, side = "left"))]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        target: &Bound<'py, PyAny>,
        hip_yaw: f64,
        guess: &Bound<'py, PyAny>,
        side: &str,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, f64, bool)> {
        let target = finite_array("target", target)?;
        let hip_yaw = finite_scalar("hip_yaw", hip_yaw)?;
        let guess = finite_array("guess", guess)?;
        let side = self::side(side)?;
        let s = run(py, None, || {
            Ok(self.0.inverse_for(side, &target, hip_yaw, &guess))
        })?;
        Ok((to_numpy(py, &[4], s.q.to_vec()), s.residual, s.converged))
    }

    /// `(tarsus, d tarsus / d knee)` of the left leg at `knee` (rad).
    fn tarsus_angle(&self, py: Python<'_>, knee: f64) -> PyResult<(f64, f64)> {
        let knee = finite_scalar("knee", knee)?;
        run(py, None, || Ok(self.0.tarsus_angle(knee)))
    }

    /// Joint ranges `[lo, hi]` of hip roll, hip yaw, hip pitch, knee (rad), shape (4, 2).
    #[getter]
    fn ranges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        to_numpy(py, &[4, 2], self.0.ranges().concat())
    }

    fn __repr__(&self) -> String {
        format!("LegKinematics(ranges={:?})", self.0.ranges())
    }
}

/// Toe pitch/roll to toe-A/B motor targets (see `melp.digit.kinematics`).
#[pyclass(frozen, module = "melp._core")]
pub struct AnkleTransmission(pub CoreAnkle);

#[pymethods]
impl AnkleTransmission {
    #[new]
    #[pyo3(signature = (coefficients, pitch_range, roll_range))]
    fn new(
        py: Python<'_>,
        coefficients: &Bound<'_, PyAny>,
        pitch_range: &Bound<'_, PyAny>,
        roll_range: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let coefficients = rows("coefficients", coefficients)?;
        let pitch_range = vector("pitch_range", pitch_range, Some(2))?;
        let roll_range = vector("roll_range", roll_range, Some(2))?;
        run(py, None, || {
            CoreAnkle::new(
                coefficients,
                [pitch_range[0], pitch_range[1]],
                [roll_range[0], roll_range[1]],
            )
        })
        .map(Self)
    }

    /// `(toe_a, toe_b)` motor joint targets (rad) for toe `pitch` and `roll` (rad).
    #[pyo3(signature = (pitch, roll, side = "left"))]
    fn motor_targets(
        &self,
        py: Python<'_>,
        pitch: f64,
        roll: f64,
        side: &str,
    ) -> PyResult<(f64, f64)> {
        let (pitch, roll) = (finite_scalar("pitch", pitch)?, finite_scalar("roll", roll)?);
        let side = self::side(side)?;
        let [a, b] = run(py, None, || Ok(self.0.motor_targets_for(side, pitch, roll)))?;
        Ok((a, b))
    }

    #[getter]
    fn degree(&self) -> usize {
        self.0.degree()
    }

    /// The coefficient rows, shape (n_terms, 2).
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let c = self.0.coefficients();
        to_numpy(py, &[c.len(), 2], c.concat())
    }

    #[getter]
    fn pitch_range(&self) -> (f64, f64) {
        let (p, _) = self.0.domain();
        (p[0], p[1])
    }

    #[getter]
    fn roll_range(&self) -> (f64, f64) {
        let (_, r) = self.0.domain();
        (r[0], r[1])
    }

    fn __repr__(&self) -> String {
        let (p, r) = self.0.domain();
        format!(
            "AnkleTransmission(degree={}, pitch_range={p:?}, roll_range={r:?})",
            self.0.degree()
        )
    }
}

/// The design matrix (n, n_terms) of the ankle polynomial of total degree
/// `degree` at samples `pitch`, `roll` (n,) (rad): the monomial order of
/// `AnkleTransmission`, from the one statement of it in the core.
#[pyfunction]
fn ankle_monomials<'py>(
    py: Python<'py>,
    pitch: &Bound<'py, PyAny>,
    roll: &Bound<'py, PyAny>,
    degree: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let pitch = vector("pitch", pitch, None)?;
    let roll = vector("roll", roll, None)?;
    let degree = usize::extract_field(degree, "degree")?;
    let rows = run(py, None, || monomial_rows(&pitch, &roll, degree))?;
    Ok(to_numpy(py, &[pitch.len(), ankle_terms(degree)], rows))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ankle_monomials, m)?)?;
    m.add("MAX_ANKLE_DEGREE", MAX_ANKLE_DEGREE)?;
    m.add_class::<LegKinematics>()?;
    m.add_class::<AnkleTransmission>()?;
    Ok(())
}
