//! The policy's interface: the observation of eq. (4) and the action of
//! eq. (5) — their sizes, names and signs under the left–right mirror.
//!
//! The policy acts for the left leg; the right leg receives the mirror
//! image of its commands (the lateral actions negated), which is the
//! paper's `F = ±1`.

/// Length of the observation vector.
pub const N_OBS: usize = 14;
/// Length of the action vector.
pub const N_ACT: usize = 14;

/// Observation names, eq. (4).
pub const OBSERVATION_NAMES: [&str; N_OBS] = [
    "roll",
    "pitch",
    "roll_rate",
    "pitch_rate",
    "yaw_error",
    "x_error",
    "y_error",
    "z_error",
    "xdot_error",
    "ydot_error",
    "zdot_error",
    "hop_velocity_error",
    "nominal_foot_x",
    "bias",
];
/// Action names, eq. (5).
pub const ACTION_NAMES: [&str; N_ACT] = [
    "hip_roll_p",
    "hip_roll_v",
    "hip_pitch_p",
    "hip_pitch_v",
    "knee_p",
    "knee_v",
    "knee_lateral",
    "toe_pitch",
    "toe_roll",
    "foot_x",
    "foot_x_residual",
    "foot_y_residual",
    "hip_yaw",
    "stiffness",
];
/// Sign of each observation under the left–right mirror (−1: lateral).
pub const OBSERVATION_PARITY: [f64; N_OBS] =
    [-1., 1., -1., 1., -1., 1., -1., 1., 1., -1., 1., 1., 1., 1.];
/// Sign of each action under the left–right mirror (−1: lateral).
pub const ACTION_PARITY: [f64; N_ACT] =
    [-1., -1., 1., 1., 1., 1., -1., 1., -1., 1., 1., -1., -1., 1.];
