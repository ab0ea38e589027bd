//! The control law of one simulation into saturated motor controls. Under
//! [`Law::Melp`], the action of eq. (5): the left leg follows the action,
//! the right leg its mirror image ([`ACTION_PARITY`]); each leg runs the
//! stance law ([`crate::stance`]) or the flight law ([`crate::flight`]) of
//! the current phase, with hip-yaw PD in both. Under a baseline law, the
//! legs follow [`crate::raibert`] or [`crate::slip_tracking`]. The arms are
//! held by PD.

use crate::ankle::AnkleTransmission;
use crate::config::{ControllerConfig, Law};
use crate::frames::Base;
use crate::kinematics::LegKinematics;
use crate::layout::{RobotLayout, HIP_YAW, LEG_SIGN};
use crate::phase::Phase;
use crate::simulation::Simulation;
use crate::slip_tracking::{self, TouchdownTable};
use crate::spaces::{ACTION_PARITY, N_ACT};
use crate::{flight, raibert, stance};

/// Joint-level torque `torque` (N m) into the control of `motor`, saturated
/// at the episode's torque limit.
fn apply(layout: &RobotLayout, sim: &Simulation, ctrl: &mut [f64], motor: usize, torque: f64) {
    let limit = layout.ctrl_limit[motor] * sim.options.torque_limit_scale;
    ctrl[motor] = (torque / layout.gear[motor]).clamp(-limit, limit);
}

/// Writes the motor controls `ctrl` (`nu`) of `sim`: the law of
/// `config.law`, from the last action (MELP) or from the state alone (the
/// baselines; `table`: the SLIP-tracking touchdown angles).
pub(crate) fn control(
    config: &ControllerConfig,
    legs: &LegKinematics,
    ankle: &AnkleTransmission,
    layout: &RobotLayout,
    table: Option<&TouchdownTable>,
    sim: &mut Simulation,
    ctrl: &mut [f64],
) {
    let base = Base::from_state(&sim.qpos, &sim.qvel);
    let torques = match (config.law, table) {
        (Law::Raibert, _) => raibert::torques(config, legs, ankle, layout, sim, &base),
        (Law::Slip, Some(table)) => {
            slip_tracking::torques(config, table, legs, ankle, layout, sim, &base)
        }
        _ => melp_torques(config, legs, ankle, layout, sim, &base),
    };
    for (leg, sign) in LEG_SIGN.into_iter().enumerate() {
        for (m, torque) in layout.legs[leg].motors.iter().zip(torques[leg]) {
            apply(layout, sim, ctrl, *m, sign * torque);
        }
    }
    let [kp, kd] = config.arm_gains;
    for j in 0..layout.arm_qpos.len() {
        let torque = kp * (layout.arm_targets[j] - sim.qpos[layout.arm_qpos[j]])
            - kd * sim.qvel[layout.arm_dof[j]];
        apply(layout, sim, ctrl, layout.arm_motors[j], torque);
    }
}

/// The MELP phase controller's leg torques (joint side, each leg's own
/// convention) for the last action.
fn melp_torques(
    config: &ControllerConfig,
    legs: &LegKinematics,
    ankle: &AnkleTransmission,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
) -> [[f64; 6]; 2] {
    let f = &sim.scale_factors;
    let sp: [f64; 3] = std::array::from_fn(|j| config.torque_scale_p[j] * f[j]);
    let sv: [f64; 3] = std::array::from_fn(|j| config.torque_scale_v[j] * f[3 + j]);
    let sf: [f64; 3] = std::array::from_fn(|j| config.foot_scale[j] * f[6 + j]);
    let mut all = [[0.0; 6]; 2];
    for (leg, torques) in all.iter_mut().enumerate() {
        let a: [f64; N_ACT] = if leg == 0 {
            sim.action
        } else {
            std::array::from_fn(|j| ACTION_PARITY[j] * sim.action[j])
        };
        let (q, qd) = sim.leg_joints(layout, leg);
        let [kp_yaw, kd_yaw] = config.hip_yaw_gains;
        torques[1] = kp_yaw * (a[12] - q[HIP_YAW]) - kd_yaw * qd[HIP_YAW];
        match sim.phase {
            Phase::Stance => stance::torques(config, ankle, &sp, &sv, &a, &q, &qd, torques),
            Phase::Flight => {
                flight::torques(config, legs, sim, leg, base, &sf, &a, &q, &qd, torques)
            }
        }
    }
    all
}
