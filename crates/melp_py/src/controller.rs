//! Bindings of `digit_control`: the MELP phase controller of a
//! batch of Digit simulations. Structured inputs (layout, configuration,
//! command schedules, episode options) cross as JSON text, so unknown or
//! ill-typed fields are rejected by name.

use crate::convert::{floats, matrix, run, to_numpy, value_error, vector};
use crate::kinematics::{AnkleTransmission, LegKinematics};
use digit_control::{self as core, Command, Phase, StepReport, N_ACT, N_OBS};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::de::DeserializeOwned;

fn from_json<T: DeserializeOwned>(name: &str, text: &str) -> PyResult<T> {
    serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// The default controller configuration as JSON.
#[pyfunction]
fn default_controller_config() -> String {
    serde_json::to_string(&core::ControllerConfig::default()).expect("the configuration serializes")
}

/// The phase controller of `nsim` Digit simulations (see melp.digit.controller).
#[pyclass(module = "melp._core")]
pub struct BatchController(core::BatchController);

/// Reports as a dict of numpy arrays, one row per simulation.
fn reports_dict<'py>(py: Python<'py>, reports: &[StepReport]) -> PyResult<Bound<'py, PyDict>> {
    let n = reports.len();
    let column = |f: &dyn Fn(&StepReport) -> f64| reports.iter().map(f).collect::<Vec<f64>>();
    let rows =
        |f: &dyn Fn(&StepReport) -> Vec<f64>| reports.iter().flat_map(f).collect::<Vec<f64>>();
    let flags = |f: &dyn Fn(&StepReport) -> bool| reports.iter().map(f).collect::<Vec<bool>>();
    let dict = PyDict::new(py);
    dict.set_item(
        "observation",
        to_numpy(py, &[n, N_OBS], rows(&|r| r.observation.to_vec())),
    )?;
    dict.set_item("reward", to_numpy(py, &[n], column(&|r| r.reward)))?;
    dict.set_item(
        "terminated",
        numpy::PyArray1::from_vec(py, flags(&|r| r.terminated)),
    )?;
    dict.set_item(
        "diverged",
        numpy::PyArray1::from_vec(py, flags(&|r| r.diverged)),
    )?;
    dict.set_item(
        "flight",
        numpy::PyArray1::from_vec(py, flags(&|r| r.phase == Phase::Flight)),
    )?;
    dict.set_item(
        "touchdowns",
        numpy::PyArray1::from_vec(py, reports.iter().map(|r| r.touchdowns).collect()),
    )?;
    dict.set_item(
        "base_velocity",
        to_numpy(py, &[n, 3], rows(&|r| r.base_velocity.to_vec())),
    )?;
    dict.set_item(
        "reference",
        to_numpy(py, &[n, 7], rows(&|r| r.reference.to_vec())),
    )?;
    dict.set_item("time", to_numpy(py, &[n], column(&|r| r.time)))?;
    let command = |r: &StepReport| {
        vec![
            r.command.heading_velocity,
            r.command.lateral_velocity,
            r.command.heading_yaw,
        ]
    };
    dict.set_item("command", to_numpy(py, &[n, 3], rows(&command)))?;
    Ok(dict)
}

#[pymethods]
impl BatchController {
    /// `layout_json`: the RobotLayout; `config_json`: a full or partial
    /// ControllerConfig (missing fields take their defaults).
    #[new]
    #[pyo3(signature = (layout_json, legs, ankle, nsim, config_json = "{}"))]
    fn new(
        layout_json: &str,
        legs: &LegKinematics,
        ankle: &AnkleTransmission,
        nsim: usize,
        config_json: &str,
    ) -> PyResult<Self> {
        let layout = from_json("layout", layout_json)?;
        let config = from_json("config", config_json)?;
        core::BatchController::new(config, layout, legs.0.clone(), ankle.0.clone(), nsim)
            .map(Self)
            .map_err(value_error)
    }

    #[getter]
    fn nsim(&self) -> usize {
        self.0.nsim()
    }

    /// The configuration in force, as JSON.
    #[getter]
    fn config_json(&self) -> String {
        serde_json::to_string(self.0.config()).expect("the configuration serializes")
    }

    /// Starts episodes in `sims` from rows of `qpos` / `qvel`; `schedules_json`
    /// and `options_json` are JSON lists (one CommandSchedule and one
    /// EpisodeOptions per listed simulation). Returns their first reports.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        sims: Vec<usize>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
        schedules_json: &str,
        options_json: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        let schedules: Vec<core::CommandSchedule> = from_json("schedules", schedules_json)?;
        let options: Vec<core::EpisodeOptions> = from_json("options", options_json)?;
        let reports = self
            .0
            .reset(&sims, &qpos, &qvel, &schedules, &options)
            .map_err(value_error)?;
        reports_dict(py, &reports)
    }

    /// Holds a new command in simulation `sim` from now on.
    fn set_command(
        &mut self,
        sim: usize,
        heading_velocity: f64,
        lateral_velocity: f64,
        heading_yaw: f64,
    ) -> PyResult<()> {
        let command = Command {
            heading_velocity,
            lateral_velocity,
            heading_yaw,
        };
        self.0.set_command(sim, command).map_err(value_error)
    }

    /// Reads the state of every simulation (`qpos` (nsim, nq), `qvel` (nsim,
    /// nv)) after a control period: phases, re-planning, observations,
    /// rewards, terminations.
    fn observe<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        let controller = &mut self.0;
        let reports = run(py, None, || controller.observe(&qpos, &qvel))?;
        reports_dict(py, &reports)
    }

    /// Motor controls (nsim, nu) for actions (nsim, 14).
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (_, _, actions) = matrix("actions", actions, Some(N_ACT))?;
        let controller = &mut self.0;
        let ctrl = run(py, None, || controller.act(&actions))?;
        let nu = ctrl.len() / self.0.nsim();
        Ok(to_numpy(py, &[self.0.nsim(), nu], ctrl))
    }

    /// Motor controls (nsim, nu) from each simulation's policy (`weights`
    /// (nsim, 14, 14) on `(s - mean) / std`) applied to its last observation.
    #[pyo3(signature = (weights, mean = None, std = None))]
    fn act_policy<'py>(
        &mut self,
        py: Python<'py>,
        weights: &Bound<'py, PyAny>,
        mean: Option<&Bound<'py, PyAny>>,
        std: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (weights, mean, std) = self.policy_inputs(weights, mean, std)?;
        let controller = &mut self.0;
        let ctrl = run(py, None, || controller.act_policy(&weights, &mean, &std))?;
        let nsim = self.0.nsim();
        Ok(to_numpy(py, &[nsim, ctrl.len() / nsim], ctrl))
    }

    /// Motor controls (nsim, nu) of the baseline law in force (Raibert or
    /// SLIP tracking) from the last observed state.
    fn act_law<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let controller = &mut self.0;
        let ctrl = run(py, None, || controller.act_law())?;
        let nsim = self.0.nsim();
        Ok(to_numpy(py, &[nsim, ctrl.len() / nsim], ctrl))
    }

    /// Observes (as `observe`) then acts with the baseline law in force: one
    /// parallel call per control step. Returns `(reports, ctrl)`.
    fn step_law<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArrayDyn<f64>>)> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        self.0.require_law(false).map_err(value_error)?;
        let nsim = self.0.nsim();
        let controller = &mut self.0;
        let (reports, ctrl) = run(py, None, || {
            let reports = controller.observe(&qpos, &qvel)?;
            let ctrl = controller.act_law()?;
            Ok((reports, ctrl))
        })?;
        let nu = ctrl.len() / nsim;
        Ok((reports_dict(py, &reports)?, to_numpy(py, &[nsim, nu], ctrl)))
    }

    /// Observes (as `observe`) then acts with each simulation's policy
    /// (`weights` (nsim, 14, 14) on `(s - mean) / std`): one parallel call
    /// per control step. Returns `(reports, ctrl)`.
    #[pyo3(signature = (qpos, qvel, weights, mean = None, std = None))]
    fn step_policy<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
        weights: &Bound<'py, PyAny>,
        mean: Option<&Bound<'py, PyAny>>,
        std: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArrayDyn<f64>>)> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        let (weights, mean, std) = self.policy_inputs(weights, mean, std)?;
        self.0.require_law(true).map_err(value_error)?;
        let nsim = self.0.nsim();
        let controller = &mut self.0;
        let (reports, ctrl) = run(py, None, || {
            let reports = controller.observe(&qpos, &qvel)?;
            let ctrl = controller.act_policy(&weights, &mean, &std)?;
            Ok((reports, ctrl))
        })?;
        let nu = ctrl.len() / nsim;
        Ok((reports_dict(py, &reports)?, to_numpy(py, &[nsim, nu], ctrl)))
    }
}

impl BatchController {
    /// Checked `(weights, mean, std)` of a policy step (identity normalization
    /// by default).
    #[allow(clippy::type_complexity)]
    fn policy_inputs(
        &self,
        weights: &Bound<'_, PyAny>,
        mean: Option<&Bound<'_, PyAny>>,
        std: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let weights = floats("weights", weights)?;
        let nsim = self.0.nsim();
        if weights.shape != [nsim, N_ACT, N_OBS] {
            return Err(PyValueError::new_err(format!(
                "weights must have shape ({nsim}, {N_ACT}, {N_OBS}), got {:?}",
                weights.shape
            )));
        }
        let mean = mean.map_or(Ok(vec![0.0; N_OBS]), |m| vector("mean", m, Some(N_OBS)))?;
        let std = std.map_or(Ok(vec![1.0; N_OBS]), |s| vector("std", s, Some(N_OBS)))?;
        Ok((weights.data, mean, std))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<BatchController>()?;
    m.add_function(wrap_pyfunction!(default_controller_config, m)?)?;
    m.add("OBSERVATION_NAMES", core::OBSERVATION_NAMES.to_vec())?;
    m.add("ACTION_NAMES", core::ACTION_NAMES.to_vec())?;
    m.add("OBSERVATION_PARITY", core::OBSERVATION_PARITY.to_vec())?;
    m.add("ACTION_PARITY", core::ACTION_PARITY.to_vec())?;
    Ok(())
}
