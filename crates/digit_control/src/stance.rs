//! The stance law of one leg: hip-roll, hip-pitch and knee torques scaled
//! from the actions (eqs. 6–7), and toe-A/B motor PD toward the targets
//! that give the desired toe pitch and roll (eqs. 8–9) through the ankle
//! transmission. In the left leg's convention.

use crate::ankle::AnkleTransmission;
use crate::config::ControllerConfig;
use crate::layout::{TOE_A, TOE_B, TOE_PITCH, TOE_ROLL};
use crate::spaces::N_ACT;

/// `F` of eqs. (7)–(9) for the left leg; the right leg gets the mirror
/// image of the actions instead of `F = +1`.
const LATERAL_SIGN: f64 = -1.0;

/// Writes the stance torques (N m, joint side) of motor slots 0 (hip roll),
/// 2 (hip pitch), 3 (knee), 4 (toe-A) and 5 (toe-B) of one leg, from its
/// action `a`, joint angles `q` and rates `qd`; `sp`, `sv`: the episode's
/// `S^p`, `S^v` of hip roll, hip pitch, knee.
#[allow(clippy::too_many_arguments)]
pub(crate) fn torques(
    config: &ControllerConfig,
    ankle: &AnkleTransmission,
    sp: &[f64; 3],
    sv: &[f64; 3],
    a: &[f64; N_ACT],
    q: &[f64; 10],
    qd: &[f64; 10],
    torques: &mut [f64; 6],
) {
    torques[0] = sp[0] * a[0] + sv[0] * a[1];
    torques[2] = sp[1] * a[2] + sv[1] * a[3];
    torques[3] = sp[2] * (a[4] + LATERAL_SIGN * a[6]) + sv[2] * a[5];
    let pitch = q[TOE_PITCH] + LATERAL_SIGN * (a[7] - config.ankle_offset[0]);
    let roll = q[TOE_ROLL] + LATERAL_SIGN * (a[8] - config.ankle_offset[1]);
    let [target_a, target_b] = ankle.motor_targets(pitch, roll);
    let [kp, kd] = config.toe_gains;
    torques[4] = kp * (target_a - q[TOE_A]) - kd * qd[TOE_A];
    torques[5] = kp * (target_b - q[TOE_B]) - kd * qd[TOE_B];
}
