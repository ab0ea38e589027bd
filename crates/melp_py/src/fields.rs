//! Structured inputs cross typed: Python dicts, lists and numbers into the
//! controller's structs, field by field, and back.
//!
//! Every error is a `ValueError` that names the option by its path
//! (`controller.torque_scale_p[1]`, `schedules[2].initial.heading_velocity`):
//! a wrong type, an unknown or missing key, a negative or too large
//! integer. Values are checked for their domain (finite, positive, within
//! bounds) once, by the core's `validate`, after conversion.

use digit_control::baseline::BalanceConfig;
use digit_control::raibert::RaibertConfig;
use digit_control::slip_tracking::SlipTrackingConfig;
use digit_control::{
    Command, CommandSchedule, ControllerConfig, EpisodeOptions, FlightResidual, HipYawInStance,
    Law, LegLayout, RewardForm, RobotLayout, SlipOrigin, TouchdownRule,
};
use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};

/// A Python value of a known shape into `Self`, naming `path` on failure.
pub trait Field: Sized {
    fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self>;

    /// `value` over `base`: a struct given as a dict keeps the fields of
    /// `base` the dict leaves out, at every depth; any other value replaces
    /// `base` whole.
    fn merge_field(value: &Bound<'_, PyAny>, path: &str, _base: &Self) -> PyResult<Self> {
        Self::extract_field(value, path)
    }
}

/// `repr(value)`, shortened to a line.
fn shown(value: &Bound<'_, PyAny>) -> String {
    let text = value
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unprintable>".into());
    if text.chars().count() > 60 {
        format!("{}...", text.chars().take(57).collect::<String>())
    } else {
        text
    }
}

fn invalid(path: &str, expected: &str, value: &Bound<'_, PyAny>) -> PyErr {
    PyValueError::new_err(format!("{path} must be {expected}, got {}", shown(value)))
}

impl Field for f64 {
    fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
        if value.is_instance_of::<PyBool>() || value.is_instance_of::<PyString>() {
            return Err(invalid(path, "a number", value));
        }
        value
            .extract::<f64>()
            .map_err(|_| invalid(path, "a number", value))
    }
}

fn integer<'py, T: FromPyObjectOwned<'py>>(
    value: &Bound<'py, PyAny>,
    path: &str,
    expected: &str,
) -> PyResult<T> {
    if value.is_instance_of::<PyBool>() {
        return Err(invalid(path, expected, value));
    }
    value
        .extract::<T>()
        .map_err(|_| invalid(path, expected, value))
}

impl Field for u64 {
    fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
        integer(value, path, "an integer in [0, 2**64)")
    }
}

impl Field for usize {
    fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
        integer(value, path, "a non-negative integer")
    }
}

/// The items of a list, tuple or 1-D array (not of a string or a dict).
fn items<'py>(value: &Bound<'py, PyAny>, path: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if value.is_instance_of::<PyString>() || value.is_instance_of::<PyDict>() {
        return Err(invalid(path, "a sequence", value));
    }
    let iter = value
        .try_iter()
        .map_err(|_| invalid(path, "a sequence", value))?;
    iter.collect::<PyResult<Vec<_>>>()
        .map_err(|_| invalid(path, "a sequence", value))
}

impl<T: Field> Field for Vec<T> {
    fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
        items(value, path)?
            .iter()
            .enumerate()
            .map(|(i, v)| T::extract_field(v, &format!("{path}[{i}]")))
            .collect()
    }
}

impl<T: Field, const N: usize> Field for [T; N] {
    fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
        let items = items(value, path)?;
        if items.len() != N {
            return Err(invalid(path, &format!("a sequence of {N}"), value));
        }
        let values: Vec<T> = items
            .iter()
            .enumerate()
            .map(|(i, v)| T::extract_field(v, &format!("{path}[{i}]")))
            .collect::<PyResult<_>>()?;
        Ok(values
            .try_into()
            .unwrap_or_else(|_| unreachable!("length checked")))
    }
}

/// Implements [`Field`] for an enum given by name, and `name_of` back.
macro_rules! by_name {
    ($ty:ident { $($name:literal => $variant:ident),* $(,)? }) => {
        impl Field for $ty {
            fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
                let names = [$($name),*];
                let expected = format!("one of {names:?}");
                let text: String = value.extract().map_err(|_| invalid(path, &expected, value))?;
                match text.as_str() {
                    $($name => Ok($ty::$variant),)*
                    _ => Err(invalid(path, &expected, value)),
                }
            }
        }
        impl NameOf for $ty {
            fn name_of(&self) -> &'static str {
                match self { $($ty::$variant => $name,)* }
            }
        }
    };
}

/// The name an enum option is given by (see `by_name!`).
trait NameOf {
    fn name_of(&self) -> &'static str;
}

by_name!(TouchdownRule { "shin_spring" => ShinSpring, "shin_spring_near_ground" => ShinSpringNearGround });
by_name!(SlipOrigin { "base" => Base, "centre_of_mass" => CentreOfMass });
by_name!(HipYawInStance { "action" => Action, "neutral" => Neutral });
by_name!(FlightResidual { "stepped" => Stepped, "ramped" => Ramped });
by_name!(RewardForm { "sum" => Sum, "velocity_gated" => VelocityGated });
by_name!(Law { "melp" => Melp, "raibert" => Raibert, "slip" => Slip });

/// `value` as a dict whose keys are all in `known`.
fn dict<'a, 'py>(
    value: &'a Bound<'py, PyAny>,
    path: &str,
    known: &[&str],
) -> PyResult<&'a Bound<'py, PyDict>> {
    let dict = value
        .cast::<PyDict>()
        .map_err(|_| invalid(path, "a dict", value))?;
    for key in dict.keys() {
        let name: String = key
            .extract()
            .map_err(|_| invalid(path, "a dict with str keys", value))?;
        if !known.contains(&name.as_str()) {
            return Err(PyValueError::new_err(format!(
                "{path}: unknown option '{name}'; known: {known:?}"
            )));
        }
    }
    Ok(dict)
}

/// Implements [`Field`] for a struct read from a dict, listing every field
/// (the struct literal makes the compiler check that none is missing):
/// `defaults` takes a missing key from `Default` (or, nested, from the
/// enclosing struct's value: `{"raibert": {"balance": {"roll_gains": ..}}}`
/// keeps the rest of the Raibert law's tuned gains), `required` rejects it.
macro_rules! from_dict {
    (defaults $ty:ident { $($field:ident),* $(,)? }) => {
        impl Field for $ty {
            fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
                Self::merge_field(value, path, &<$ty>::default())
            }

            fn merge_field(value: &Bound<'_, PyAny>, path: &str, base: &Self) -> PyResult<Self> {
                let dict = dict(value, path, &[$(stringify!($field)),*])?;
                Ok($ty {
                    $($field: match dict.get_item(stringify!($field))? {
                        Some(v) => Field::merge_field(
                            &v, &format!("{path}.{}", stringify!($field)), &base.$field)?,
                        None => base.$field.clone(),
                    },)*
                })
            }
        }
    };
    (required $ty:ident { $($field:ident),* $(,)? }) => {
        impl Field for $ty {
            fn extract_field(value: &Bound<'_, PyAny>, path: &str) -> PyResult<Self> {
                let dict = dict(value, path, &[$(stringify!($field)),*])?;
                Ok($ty {
                    $($field: match dict.get_item(stringify!($field))? {
                        Some(v) => Field::extract_field(
                            &v, &format!("{path}.{}", stringify!($field)))?,
                        None => return Err(PyValueError::new_err(format!(
                            "{path}: missing {:?}", stringify!($field)))),
                    },)*
                })
            }
        }
    };
}

from_dict!(defaults ControllerConfig {
    law, control_dt, torque_scale_p, torque_scale_v, foot_scale, foot_offset, flight_foot_lift, flight_residual,
    ankle_offset, leg_kp, leg_kd, hip_yaw_gains, hip_yaw_in_stance, toe_gains, arm_gains, stiffness_scale, stiffness_bounds,
    command_acceleration, observation_speed_gains, velocity_trim_gain, velocity_trim_limits, initial_stiffness, jump_height, touchdown_rule, touchdown_deflection, touchdown_clearance,
    sustained_deflection, sustained_time, liftoff_deflection, airborne_sole_speed, airborne_time,
    min_phase_time, slip_origin, reference_dt, reward_weights, reward_form,
    flight_reward, max_tilt, min_height, raibert, slip_tracking,
});
from_dict!(defaults BalanceConfig {
    pitch_reference, hip_pitch_gains, roll_gains, ankle_pitch_gains, toe_gains, foot_offset,
    speed_gains, liftoff_retraction,
});
from_dict!(defaults RaibertConfig {
    balance, leg_stiffness, leg_damping, energy_gain, max_thrust_stiffness, max_leg_force,
    hip_thrust, jump_height,
});
from_dict!(defaults SlipTrackingConfig {
    balance, stiffness, jump_height, leg_length, position_gains, velocity_gains, table_speed,
    table_step, speed_step,
});
from_dict!(defaults Command { heading_velocity, lateral_velocity, heading_yaw });
from_dict!(defaults CommandSchedule {
    initial, velocity_step, velocity_period, velocity_max, yaw_amplitude, yaw_period, yaw_turn,
    yaw_turn_time, seed,
});
from_dict!(defaults EpisodeOptions { obs_noise, randomize_scales, torque_limit_scale, seed });
from_dict!(required LegLayout { qpos, dof, motors });
from_dict!(required RobotLayout {
    nq, nv, nu, legs, arm_qpos, arm_dof, arm_motors, arm_targets, gear, ctrl_limit, mass,
    gravity, sole_corners, com_offset,
});

/// A struct back into a dict of its fields (see `to_dict!`).
trait ToDict {
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>>;
}

/// Implements [`ToDict`]: numbers and arrays as they are (lists), enums by
/// name (`named`), nested structs as dicts (`nested`). Destructuring (no
/// `..`) makes the compiler check that no field is left out.
macro_rules! to_dict {
    ($ty:ident { $($field:ident),* ; named $($named:ident),* ; nested $($nested:ident),* $(,)? }) => {
        impl ToDict for $ty {
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                let $ty { $($field,)* $($named,)* $($nested,)* } = self;
                $(d.set_item(stringify!($field), $field)?;)*
                $(d.set_item(stringify!($named), $named.name_of())?;)*
                $(d.set_item(stringify!($nested), $nested.to_dict(py)?)?;)*
                Ok(d)
            }
        }
    };
}

to_dict!(ControllerConfig {
    control_dt, torque_scale_p, torque_scale_v, foot_scale, foot_offset, flight_foot_lift, ankle_offset, leg_kp,
    leg_kd, hip_yaw_gains, toe_gains, arm_gains, stiffness_scale, stiffness_bounds,
    command_acceleration, observation_speed_gains, velocity_trim_gain, velocity_trim_limits, initial_stiffness,
    jump_height, touchdown_deflection,
    touchdown_clearance, sustained_deflection, sustained_time, liftoff_deflection, airborne_sole_speed,
    airborne_time, min_phase_time, reference_dt, reward_weights, flight_reward, max_tilt, min_height;
    named law, flight_residual, hip_yaw_in_stance, touchdown_rule, slip_origin, reward_form;
    nested raibert, slip_tracking,
});
to_dict!(BalanceConfig {
    pitch_reference, hip_pitch_gains, roll_gains, ankle_pitch_gains, toe_gains, foot_offset,
    speed_gains, liftoff_retraction; named; nested
});
to_dict!(RaibertConfig {
    leg_stiffness, leg_damping, energy_gain, max_thrust_stiffness, max_leg_force, hip_thrust,
    jump_height; named; nested balance
});
to_dict!(SlipTrackingConfig {
    stiffness, jump_height, leg_length, position_gains, velocity_gains, table_speed, table_step,
    speed_step; named; nested balance
});

/// The controller's constants as a dict (lists for the arrays, enums by
/// name, the baselines' groups as nested dicts).
pub fn config_dict<'py>(py: Python<'py>, c: &ControllerConfig) -> PyResult<Bound<'py, PyDict>> {
    c.to_dict(py)
}
