//! The control law of one simulation into saturated motor controls. Under
//! [`Law::Melp`], the action of eq. (5): the left leg follows the action,
//! the right leg its mirror image ([`ACTION_PARITY`]); each leg runs the
//! stance law ([`crate::stance`]) or the flight law ([`crate::flight`]) of
//! the current phase, with hip-yaw PD in both. Under a baseline law, the
//! legs follow [`crate::raibert`] or [`crate::slip_tracking`]. The arms are
//! held by PD.

use crate::ankle::AnkleTransmission;
use crate::config::{ControllerConfig, HipYawInStance, Law};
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
        let hip_yaw = match (sim.phase, config.hip_yaw_in_stance) {
            (Phase::Stance, HipYawInStance::Neutral) => 0.0,
            _ => a[12],
        };
        torques[1] = kp_yaw * (hip_yaw - q[HIP_YAW]) - kd_yaw * qd[HIP_YAW];
        match sim.phase {
            Phase::Stance => stance::torques(config, ankle, &sp, &sv, &a, &q, &qd, torques),
            Phase::Flight => {
                flight::torques(config, legs, sim, leg, base, &sf, &a, &q, &qd, torques)
            }
        }
    }
    all
}

#[cfg(test)]
mod tests {
    use crate::config::ControllerConfig;
    use crate::phase::Phase;
    use crate::spaces::{ACTION_PARITY, N_ACT};
    use crate::task::{Command, CommandSchedule, EpisodeOptions};
    use crate::testing::{
        controller, legs, mirrored, mirrored_ctrl, observe1, set_attitude, standing, start,
        CTRL_LIMIT, LEFT_QPOS, NU, RIGHT_QPOS,
    };

    const TOLERANCE: f64 = 1e-12;

    fn action(entries: &[(usize, f64)]) -> [f64; N_ACT] {
        let mut a = [0.0; N_ACT];
        a[13] = 1.0;
        for &(i, v) in entries {
            a[i] = v;
        }
        a
    }

    /// The controls of one standing simulation for `a`.
    fn stance_ctrl(a: &[f64; N_ACT]) -> Vec<f64> {
        let mut c = controller(1);
        let (q, v) = standing();
        start(&mut c, &[&q], &[&v], &[Command::default()]);
        c.act(a).unwrap()
    }

    fn assert_ctrl(ctrl: &[f64], expected: &[(usize, f64)]) {
        for &(m, e) in expected {
            assert!(
                (ctrl[m] - e).abs() < TOLERANCE,
                "motor {m}: {} vs {e}",
                ctrl[m]
            );
        }
    }

    #[test]
    fn stance_torques_scale_the_actions_and_the_right_leg_gets_the_mirror() {
        // hip_roll_p, hip_pitch_v, knee_p, knee_lateral; gear 2.
        let ctrl = stance_ctrl(&action(&[(0, 0.1), (3, 0.2), (4, 0.1), (6, 0.05)]));
        #[rustfmt::skip]
        assert_ctrl(&ctrl, &[
            (0, 40.0 * 0.1 / 2.0), (1, 0.0), (2, 10.0 * 0.2 / 2.0), (3, 80.0 * 0.05 / 2.0),
            (6, 40.0 * 0.1 / 2.0), (7, 0.0), (8, -10.0 * 0.2 / 2.0), (9, -80.0 * 0.15 / 2.0),
        ]);
        // Arms held by PD at their targets (+-0.1 rad) from 0.
        assert_ctrl(&ctrl, &[(12, 100.0 * 0.1 / 2.0), (13, -100.0 * 0.1 / 2.0)]);
    }

    #[test]
    fn toe_targets_go_through_the_ankle_transmission() {
        // Left: pitch -0.2, roll -0.1 (F = -1) -> A = -0.15, B = -0.05 rad.
        // Right (mirrored action): pitch -0.2, roll 0.1 -> A = -0.05, B = -0.15.
        let ctrl = stance_ctrl(&action(&[(7, 0.2), (8, 0.1)]));
        let c = |target: f64| 30.0 * target / 2.0;
        #[rustfmt::skip]
        assert_ctrl(&ctrl, &[
            (4, c(-0.15)), (5, c(-0.05)), (10, -c(-0.05)), (11, -c(-0.15)),
        ]);
    }

    #[test]
    fn controls_saturate_at_the_episode_torque_limit() {
        let mut c = controller(1);
        let (q, v) = standing();
        let options = EpisodeOptions {
            torque_limit_scale: 0.5,
            ..EpisodeOptions::default()
        };
        c.reset(&[0], &q, &v, &[CommandSchedule::default()], &[options])
            .unwrap();
        let ctrl = c.act(&action(&[(0, 1e3), (2, -1e3)])).unwrap();
        let limit = 0.5 * CTRL_LIMIT;
        assert_ctrl(&ctrl, &[(0, limit), (2, -limit), (6, limit), (8, limit)]);
    }

    #[test]
    fn hip_yaw_is_held_by_pd_at_its_action() {
        let mut c = controller(1);
        let (mut q, mut v) = standing();
        q[LEFT_QPOS + 1] = 0.05;
        v[6 + 1] = 0.2;
        start(&mut c, &[&q], &[&v], &[Command::default()]);
        let ctrl = c.act(&action(&[(12, 0.1)])).unwrap();
        assert_ctrl(&ctrl, &[(1, (100.0 * (0.1 - 0.05) - 4.0 * 0.2) / 2.0)]);
        // The right hip yaw at 0 gets the mirrored target -0.1: torque -10,
        // in its own convention +10.
        assert_ctrl(&ctrl, &[(7, 100.0 * 0.1 / 2.0)]);
    }

    #[test]
    fn a_neutral_hip_yaw_in_stance_aims_at_zero_whatever_the_action() {
        let config = ControllerConfig {
            hip_yaw_in_stance: crate::config::HipYawInStance::Neutral,
            ..ControllerConfig::default()
        };
        let mut c = crate::testing::controller_with(config, 1);
        let (mut q, mut v) = standing();
        q[LEFT_QPOS + 1] = 0.05;
        v[6 + 1] = 0.2;
        start(&mut c, &[&q], &[&v], &[Command::default()]);
        let ctrl = c.act(&action(&[(12, 0.1)])).unwrap();
        assert_ctrl(&ctrl, &[(1, (100.0 * (0.0 - 0.05) - 4.0 * 0.2) / 2.0)]);
        assert_ctrl(&ctrl, &[(7, 0.0)]);
    }

    /// Sims 0 and 1 at a perturbed state and its mirror image; `lift` makes
    /// them rise (so that they lift off).
    fn mirrored_pair(lift: bool) -> (crate::BatchController, Vec<f64>, Vec<f64>) {
        let mut c = controller(2);
        let (mut q, mut v) = standing();
        set_attitude(&mut q, 0.04, -0.02, 0.1);
        for (j, value) in q.iter_mut().enumerate().skip(7) {
            *value = 0.01 * ((j * 3 % 7) as f64 - 3.0);
        }
        q[LEFT_QPOS + 4] = 0.0; // shin springs at rest
        q[RIGHT_QPOS + 4] = 0.0;
        let (mq, mv) = mirrored(&q, &v);
        let command = Command::default();
        start(&mut c, &[&q, &mq], &[&v, &mv], &[command; 2]);
        if lift {
            q[2] += 0.03;
            v[2] = 0.5;
        }
        let (mq, mv) = mirrored(&q, &v);
        (c, [q, mq].concat(), [v, mv].concat())
    }

    #[test]
    fn mirrored_states_and_actions_give_mirrored_controls_in_both_phases() {
        let a = action(&[
            (0, 0.1),
            (1, -0.2),
            (2, 0.3),
            (6, 0.05),
            (8, 0.1),
            (9, 0.01),
            (11, 0.002),
            (12, 0.05),
        ]);
        let mirrored_action: [f64; N_ACT] = std::array::from_fn(|j| ACTION_PARITY[j] * a[j]);
        let actions = [a, mirrored_action].concat();
        for phase in [Phase::Stance, Phase::Flight] {
            let (mut c, q, v) = mirrored_pair(phase == Phase::Flight);
            for _ in 0..60 {
                let reports = c.observe(&q, &v, &[false, false]).unwrap();
                assert_eq!(reports[0].phase, reports[1].phase);
                let ctrl = c.act(&actions).unwrap();
                let (left, right) = ctrl.split_at(NU);
                for (m, (x, y)) in mirrored_ctrl(left).iter().zip(right).enumerate() {
                    assert!((x - y).abs() < 1e-9, "{phase:?}, motor {m}: {x} vs {y}");
                }
            }
            let last = c.observe(&q, &v, &[false, false]).unwrap();
            assert_eq!(last[0].phase, phase);
        }
    }

    #[test]
    fn in_flight_the_leg_is_driven_to_the_inverse_kinematics_of_the_foot_target() {
        let mut c = controller(1);
        let (q0, v0) = standing();
        start(&mut c, &[&q0], &[&v0], &[Command::default()]);
        let (mut q, mut v) = (q0, v0);
        q[2] += 0.03;
        v[2] = 0.5;
        let a = action(&[(9, 0.004), (11, 0.001)]);
        for _ in 0..400 {
            observe1(&mut c, &q, &v); // past liftoff and the planned flight time
            c.act(&a).unwrap();
        }
        assert_eq!(observe1(&mut c, &q, &v).phase, Phase::Flight);
        // Eqs. (10)-(12) with the default scales and offsets, base upright.
        let config = ControllerConfig::default();
        let target = [
            config.foot_scale[0] * a[9],
            config.foot_scale[2] * a[11] + config.foot_offset[0],
            config.foot_offset[1],
        ];
        let solution = legs().inverse(&target, 0.0, &[0.0; 4]);
        assert!(solution.converged, "{solution:?}");
        for (j, index) in [0, 1, 2, 3].into_iter().enumerate() {
            q[LEFT_QPOS + index] = solution.q[j];
        }
        v[2] = 0.5;
        observe1(&mut c, &q, &v);
        let ctrl = c.act(&a).unwrap();
        for m in [0, 2, 3] {
            assert!(ctrl[m].abs() < 1e-3, "motor {m}: {}", ctrl[m]);
        }
        q[LEFT_QPOS + 3] += 0.01; // knee off its target: PD pulls it back
        observe1(&mut c, &q, &v);
        let ctrl = c.act(&a).unwrap();
        assert!(
            (ctrl[3] - -300.0 * 0.01 / 2.0).abs() < 0.05,
            "knee {}",
            ctrl[3]
        );
    }

    /// The phase and controls of 400 control steps from a standing start,
    /// thrown upward so that it flies, under `config` and a fixed action with
    /// `foot_x` (9), `foot_x_residual` (10) and `foot_y_residual` (11) set.
    fn flight_controls(config: ControllerConfig) -> Vec<(Phase, Vec<f64>)> {
        let mut c = crate::testing::controller_with(config, 1);
        let (q, mut v) = standing();
        start(&mut c, &[&q], &[&v], &[Command::default()]);
        v[2] = 0.5;
        let a = action(&[(9, 0.004), (10, 0.003), (11, 0.001)]);
        (0..400)
            .map(|_| {
                let phase = observe1(&mut c, &q, &v).phase;
                (phase, c.act(&a).unwrap())
            })
            .collect()
    }

    /// `changed` differs from `paper` in more than 50 control steps, all of
    /// them in flight, and ends with the same controls (past the planned
    /// touchdown the same target; the inverse kinematics, started from
    /// another guess, within its tolerance).
    fn assert_changes_only_the_flight_before_touchdown(
        paper: &[(Phase, Vec<f64>)],
        changed: &[(Phase, Vec<f64>)],
    ) {
        let differ: Vec<_> = paper.iter().zip(changed).filter(|(l, m)| l != m).collect();
        assert!(differ.len() > 50, "{} control steps changed", differ.len());
        assert!(differ.iter().all(|(l, _)| l.0 == Phase::Flight));
        let (l, m) = (paper.last().unwrap(), changed.last().unwrap());
        assert_eq!(l.0, m.0);
        for (a, b) in l.1.iter().zip(&m.1) {
            assert!((a - b).abs() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn a_flight_foot_lift_changes_the_flight_controls_only_before_the_planned_touchdown() {
        let lifted = ControllerConfig {
            flight_foot_lift: 0.05,
            ..Default::default()
        };
        assert_changes_only_the_flight_before_touchdown(
            &flight_controls(ControllerConfig::default()),
            &flight_controls(lifted),
        );
    }

    #[test]
    fn a_ramped_flight_residual_changes_the_flight_controls_only_before_the_planned_touchdown() {
        let ramped = ControllerConfig {
            flight_residual: crate::config::FlightResidual::Ramped,
            ..Default::default()
        };
        assert_changes_only_the_flight_before_touchdown(
            &flight_controls(ControllerConfig::default()),
            &flight_controls(ramped),
        );
    }

    #[test]
    fn ended_simulations_get_zero_controls() {
        let mut c = controller(2);
        let (q, v) = standing();
        start(&mut c, &[&q, &q], &[&v, &v], &[Command::default(); 2]);
        let mut toppled = q.clone();
        set_attitude(&mut toppled, 0.9, 0.0, 0.0);
        let reports = c
            .observe(
                &[q, toppled].concat(),
                &[v.clone(), v].concat(),
                &[false, false],
            )
            .unwrap();
        assert!(!reports[0].terminated && reports[1].terminated);
        let ctrl = c
            .act(&[action(&[(0, 0.1)]), action(&[(0, 0.1)])].concat())
            .unwrap();
        assert!(ctrl[..NU].iter().any(|&x| x != 0.0));
        assert!(ctrl[NU..].iter().all(|&x| x == 0.0));
    }
}
