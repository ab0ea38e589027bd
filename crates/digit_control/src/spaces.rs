//! The policy's interface: the observation of eq. (4) and the action of
//! eq. (5) — their sizes, names and signs under the left–right mirror.
//!
//! The policy acts for the left leg; the right leg receives the mirror
//! image of its commands (the lateral actions negated), which is the
//! paper's `F = ±1`.

use crate::mirror::{AXIAL_SIGN, POLAR_SIGN};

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
/// Sign of each observation under the left–right mirror (−1: lateral):
/// attitude and rates are axial, position and velocity errors polar, the
/// hop velocity, foot placement and bias along x.
pub const OBSERVATION_PARITY: [f64; N_OBS] = {
    let (a, p) = (AXIAL_SIGN, POLAR_SIGN);
    [
        a[0], a[1], a[0], a[1], a[2], p[0], p[1], p[2], p[0], p[1], p[2], p[0], p[0], 1.0,
    ]
};
/// Sign of each action under the left–right mirror (−1: lateral): hip roll,
/// toe roll and hip yaw are axial about x or z, hip pitch, knee and toe
/// pitch about y; foot placements are polar; the knee's lateral term is the
/// difference between the legs, which the mirror swaps.
pub const ACTION_PARITY: [f64; N_ACT] = {
    let (a, p) = (AXIAL_SIGN, POLAR_SIGN);
    [
        a[0], a[0], a[1], a[1], a[1], a[1], -1.0, a[1], a[0], p[0], p[0], p[1], a[2], 1.0,
    ]
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parities_are_those_of_the_paper() {
        let obs = [-1., 1., -1., 1., -1., 1., -1., 1., 1., -1., 1., 1., 1., 1.];
        let act = [-1., -1., 1., 1., 1., 1., -1., 1., -1., 1., 1., -1., -1., 1.];
        assert_eq!(OBSERVATION_PARITY, obs);
        assert_eq!(ACTION_PARITY, act);
    }
}
