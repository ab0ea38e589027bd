//! Bindings of `digit_control`: the MELP phase controller of a batch of
//! Digit simulations. Structured inputs (layout, configuration, command
//! schedules, episode options) cross as dicts, converted field by field
//! ([`crate::fields`]), so an error names the option; every call runs under
//! the panic guard ([`run`]).

use crate::convert::{floats, matrix, run, to_numpy, value_error, vector};
use crate::fields::{config_dict, Field};
use crate::kinematics::{AnkleTransmission, LegKinematics};
use digit_control::{self as core, Command, Phase, StepReport, N_ACT, N_OBS};
use numpy::{PyArrayDyn, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The controller's constants: `overrides` (a dict of some of them, or
/// None) on the defaults, checked; an unknown name, a wrong type or a value
/// out of its domain is a ValueError naming the option.
fn checked_config(overrides: Option<&Bound<'_, PyAny>>) -> PyResult<core::ControllerConfig> {
    let config = match overrides {
        Some(o) if !o.is_none() => core::ControllerConfig::extract_field(o, "controller")?,
        _ => core::ControllerConfig::default(),
    };
    config.validate().map_err(value_error)?;
    Ok(config)
}

/// The default controller configuration, a dict.
#[pyfunction]
fn default_controller_config(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    config_dict(py, &core::ControllerConfig::default())
}

/// The full, checked controller configuration from a dict of overrides.
#[pyfunction]
#[pyo3(signature = (overrides = None))]
fn controller_config<'py>(
    py: Python<'py>,
    overrides: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    config_dict(py, &checked_config(overrides)?)
}

/// Checks per-episode options (a dict: obs_noise, randomize_scales,
/// torque_limit_scale, seed); a ValueError names the first bad one
/// (`name.field` in a type error).
#[pyfunction]
#[pyo3(signature = (options, name = "options"))]
fn check_episode_options(options: &Bound<'_, PyAny>, name: &str) -> PyResult<()> {
    core::EpisodeOptions::extract_field(options, name)?
        .validate()
        .map_err(value_error)
}

/// The (nsim,) mask of simulations the simulator found unstable (None: none).
fn diverged_mask(mask: Option<PyReadonlyArray1<'_, bool>>, nsim: usize) -> PyResult<Vec<bool>> {
    match mask {
        None => Ok(vec![false; nsim]),
        Some(m) => {
            let m = m.as_array();
            if m.len() != nsim {
                return Err(PyValueError::new_err(format!(
                    "diverged must have shape ({nsim},), got ({},)",
                    m.len()
                )));
            }
            Ok(m.to_vec())
        }
    }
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
        "airborne",
        numpy::PyArray1::from_vec(py, flags(&|r| r.airborne)),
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
    /// `layout`: the RobotLayout (a dict); `config`: a dict of controller
    /// constants to override (missing ones take their defaults).
    #[new]
    #[pyo3(signature = (layout, legs, ankle, nsim, config = None))]
    fn new(
        py: Python<'_>,
        layout: &Bound<'_, PyAny>,
        legs: &LegKinematics,
        ankle: &AnkleTransmission,
        nsim: &Bound<'_, PyAny>,
        config: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let layout = core::RobotLayout::extract_field(layout, "layout")?;
        let nsim = usize::extract_field(nsim, "nsim")?;
        let config = checked_config(config)?;
        let (legs, ankle) = (legs.0.clone(), ankle.0.clone());
        run(py, None, || {
            core::BatchController::new(config, layout, legs, ankle, nsim)
        })
        .map(Self)
    }

    #[getter]
    fn nsim(&self) -> usize {
        self.0.nsim()
    }

    /// The configuration in force, a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.0.config())
    }

    /// Starts episodes in `sims` from rows of `qpos` / `qvel`; `schedules`
    /// and `options` are lists of dicts (one CommandSchedule and one
    /// EpisodeOptions per listed simulation). Returns their first reports.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        sims: &Bound<'py, PyAny>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
        schedules: &Bound<'py, PyAny>,
        options: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let sims = Vec::<usize>::extract_field(sims, "sims")?;
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        let schedules = Vec::<core::CommandSchedule>::extract_field(schedules, "schedules")?;
        let options = Vec::<core::EpisodeOptions>::extract_field(options, "options")?;
        let controller = &mut self.0;
        let reports = run(py, None, || {
            controller.reset(&sims, &qpos, &qvel, &schedules, &options)
        })?;
        reports_dict(py, &reports)
    }

    /// Holds a new command in simulation `sim` from now on.
    fn set_command(
        &mut self,
        py: Python<'_>,
        sim: &Bound<'_, PyAny>,
        heading_velocity: &Bound<'_, PyAny>,
        lateral_velocity: &Bound<'_, PyAny>,
        heading_yaw: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let sim = usize::extract_field(sim, "sim")?;
        let command = Command {
            heading_velocity: f64::extract_field(heading_velocity, "heading_velocity")?,
            lateral_velocity: f64::extract_field(lateral_velocity, "lateral_velocity")?,
            heading_yaw: f64::extract_field(heading_yaw, "heading_yaw")?,
        };
        let controller = &mut self.0;
        run(py, None, || controller.set_command(sim, command))
    }

    /// Reads the state of every simulation (`qpos` (nsim, nq), `qvel` (nsim,
    /// nv)) after a control period: phases, re-planning, observations,
    /// rewards, terminations. `diverged` (nsim,) bool: the simulations the
    /// simulator found unstable in that period (their episodes end).
    #[pyo3(signature = (qpos, qvel, diverged = None))]
    fn observe<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
        diverged: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        let diverged = diverged_mask(diverged, self.0.nsim())?;
        let controller = &mut self.0;
        let reports = run(py, None, || controller.observe(&qpos, &qvel, &diverged))?;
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

    /// Observes (as `observe`, `diverged` the same mask) then acts with the
    /// baseline law in force: one parallel call per control step. Returns
    /// `(reports, ctrl)`.
    #[pyo3(signature = (qpos, qvel, diverged = None))]
    fn step_law<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
        diverged: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArrayDyn<f64>>)> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        self.0.require_law(false).map_err(value_error)?;
        let nsim = self.0.nsim();
        let diverged = diverged_mask(diverged, nsim)?;
        let controller = &mut self.0;
        let (reports, ctrl) = run(py, None, || {
            let reports = controller.observe(&qpos, &qvel, &diverged)?;
            let ctrl = controller.act_law()?;
            Ok((reports, ctrl))
        })?;
        let nu = ctrl.len() / nsim;
        Ok((reports_dict(py, &reports)?, to_numpy(py, &[nsim, nu], ctrl)))
    }

    /// Observes (as `observe`) then acts with each simulation's policy
    /// (`weights` (nsim, 14, 14) on `(s - mean) / std`): one parallel call
    /// per control step. Returns `(reports, ctrl)`.
    #[pyo3(signature = (qpos, qvel, weights, mean = None, std = None, diverged = None))]
    #[allow(clippy::too_many_arguments)]
    fn step_policy<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: &Bound<'py, PyAny>,
        weights: &Bound<'py, PyAny>,
        mean: Option<&Bound<'py, PyAny>>,
        std: Option<&Bound<'py, PyAny>>,
        diverged: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArrayDyn<f64>>)> {
        let (_, _, qpos) = matrix("qpos", qpos, None)?;
        let (_, _, qvel) = matrix("qvel", qvel, None)?;
        let (weights, mean, std) = self.policy_inputs(weights, mean, std)?;
        // Checked before observing: a failed call changes nothing.
        self.0
            .check_policy(&weights, &mean, &std)
            .map_err(value_error)?;
        let nsim = self.0.nsim();
        let diverged = diverged_mask(diverged, nsim)?;
        let controller = &mut self.0;
        let (reports, ctrl) = run(py, None, || {
            let reports = controller.observe(&qpos, &qvel, &diverged)?;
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
    m.add_function(wrap_pyfunction!(controller_config, m)?)?;
    m.add_function(wrap_pyfunction!(check_episode_options, m)?)?;
    m.add("MAX_NSIM", core::batch::MAX_NSIM)?;
    m.add("MAX_CONTROL_DT", core::config::MAX_CONTROL_DT)?;
    m.add(
        "MAX_COMMAND_ACCELERATION",
        core::config::MAX_COMMAND_ACCELERATION,
    )?;
    m.add("MAX_FLIGHT_FOOT_LIFT", core::config::MAX_FLIGHT_FOOT_LIFT)?;
    m.add(
        "MAX_VELOCITY_TRIM_LIMIT",
        core::config::MAX_VELOCITY_TRIM_LIMIT,
    )?;
    m.add(
        "MAX_OBSERVATION_SPEED_GAIN",
        core::config::MAX_OBSERVATION_SPEED_GAIN,
    )?;
    m.add("MIRROR_POLAR_SIGN", core::mirror::POLAR_SIGN.to_vec())?;
    m.add("MIRROR_AXIAL_SIGN", core::mirror::AXIAL_SIGN.to_vec())?;
    m.add("MIRROR_HINGE_SIGN", core::mirror::HINGE_SIGN)?;
    m.add("OBSERVATION_NAMES", core::OBSERVATION_NAMES.to_vec())?;
    m.add("ACTION_NAMES", core::ACTION_NAMES.to_vec())?;
    m.add("OBSERVATION_PARITY", core::OBSERVATION_PARITY.to_vec())?;
    m.add("ACTION_PARITY", core::ACTION_PARITY.to_vec())?;
    Ok(())
}
