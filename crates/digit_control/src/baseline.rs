//! What the two hand-tuned baselines of the paper's Table I share: the
//! centre of mass relative to the stance feet, a desired force on it turned
//! into leg torques through the leg Jacobians, the torso and ankle
//! regulation in stance, and a flight foot placement tracked through the
//! leg inverse kinematics (`flight::track_foot`).
//!
//! Frames: the *hop frame* is the heading frame of the last touchdown with
//! its origin at the feet's midpoint then; forces
//! are on the robot, in N. The law-specific parts (the stance force and the
//! foot placement) are in [`crate::raibert`] and [`crate::slip_tracking`].

use crate::ankle::AnkleTransmission;
use crate::config::ControllerConfig;
use crate::flight;
use crate::frames::{to_heading, wrap_angle, Base};
use crate::kinematics::LegKinematics;
use crate::layout::{RobotLayout, HIP_YAW, LEG_SIGN, TOE_A, TOE_B, TOE_PITCH, TOE_ROLL};
use crate::reference;
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};
use slip_core::error::{finite, positive, MelpError, Result};
use slip_core::slip::HopReference;

/// The gains both baselines use to keep the torso upright and the feet
/// under the robot. Each law has its own tuned set (see its `Default`);
/// this type's `Default` is only a neutral starting point, which also fills
/// the fields a partial JSON `balance` leaves out (Python's
/// `melp.digit.controller.controller_config` merges name by name over the
/// law's tuned set instead).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BalanceConfig {
    /// Torso pitch (rad, positive nose down) the stance servos hold.
    pub pitch_reference: f64,
    /// Stance hip-pitch torque per rad of pitch error and per rad/s of
    /// pitch rate (N m/rad, N m s/rad), added on both legs: the torso
    /// attitude servoed through the hips.
    pub hip_pitch_gains: [f64; 2],
    /// Roll moment on the robot (N m per rad, per rad/s of roll rate), made
    /// by loading one foot more than the other.
    pub roll_gains: [f64; 2],
    /// Stance ankles: toe-pitch target relative to the toe pitch, per rad
    /// of torso pitch error and per rad/s of pitch rate (rad/rad, rad s/rad).
    pub ankle_pitch_gains: [f64; 2],
    /// Toe-A/B motor PD in stance (N m/rad, N m s/rad); flight: passive.
    pub toe_gains: [f64; 2],
    /// Flight: sole target relative to the centre of mass, heading frame
    /// (m): forward offset, outward offset of each foot, height below the
    /// base.
    pub foot_offset: [f64; 3],
    /// Flight: foot placement per m/s of heading and lateral speed error
    /// (s), Raibert's `k_ẋ`.
    pub speed_gains: [f64; 2],
    /// Flight: the sole target raised by this height (m) over this time
    /// (s) after liftoff, then back to `foot_offset`'s height: pulls the
    /// feet off the ground at once. `[0, 0]`: no retraction.
    pub liftoff_retraction: [f64; 2],
}

impl Default for BalanceConfig {
    fn default() -> Self {
        Self {
            pitch_reference: 0.1,
            hip_pitch_gains: [400.0, 40.0],
            roll_gains: [200.0, 20.0],
            ankle_pitch_gains: [-0.6, -0.06],
            toe_gains: [400.0, 4.0],
            foot_offset: [0.0, 0.1, -1.0],
            speed_gains: [0.1, 0.1],
            liftoff_retraction: [0.0, 0.0],
        }
    }
}

impl BalanceConfig {
    pub(crate) fn validate(&self, name: &'static str) -> Result<()> {
        finite(name, &[self.pitch_reference])?;
        for group in [
            &self.hip_pitch_gains[..],
            &self.roll_gains,
            &self.ankle_pitch_gains,
            &self.foot_offset,
            &self.speed_gains,
        ] {
            finite(name, group)?;
        }
        if !self
            .liftoff_retraction
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(MelpError::Invalid {
                name,
                message: "liftoff_retraction (height m, time s) must be finite and >= 0".into(),
            });
        }
        for &v in &self.toe_gains {
            positive(name, v)?;
        }
        if self.foot_offset[2] >= 0.0 {
            return Err(MelpError::Invalid {
                name,
                message: "foot_offset[2] (height below the base) must be negative".into(),
            });
        }
        Ok(())
    }
}

/// What a baseline remembers of the hop in progress.
#[derive(Debug, Clone)]
pub(crate) struct HopMemory {
    /// Touchdown time (s) of the hop planned below (NaN: none yet).
    pub(crate) planned_for: f64,
    /// Centre of mass relative to the feet at that touchdown (m, hop frame).
    pub(crate) touchdown_com: [f64; 3],
    /// Its distance to the feet's midpoint (m): the leg's rest length.
    pub(crate) leg_length: f64,
    /// Raibert: the leg's extra stiffness for this thrust (N/m), chosen at
    /// the bottom of the stance.
    pub(crate) thrust_stiffness: Option<f64>,
    /// SLIP tracking: the speed the hop is planned for (m/s) and the
    /// reference of the centre of mass.
    pub(crate) speed: f64,
    pub(crate) reference: Option<HopReference>,
}

impl Default for HopMemory {
    fn default() -> Self {
        Self {
            planned_for: f64::NAN,
            touchdown_com: [0.0; 3],
            leg_length: 0.0,
            thrust_stiffness: None,
            speed: 0.0,
            reference: None,
        }
    }
}

/// The state a baseline acts on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ComState {
    /// Centre of mass relative to the hop's origin (m, hop frame).
    pub(crate) position: [f64; 3],
    /// Its velocity (m/s, hop frame).
    pub(crate) velocity: [f64; 3],
    /// Its velocity in the current heading frame (m/s).
    pub(crate) heading_velocity: [f64; 3],
    /// The offset of the centre of mass from the base (m, current heading
    /// frame).
    pub(crate) offset: [f64; 3],
}

/// The centre of mass of `sim` seen from its hop frame
/// ([`reference::centre_of_mass`]).
pub(crate) fn com_state(layout: &RobotLayout, sim: &Simulation, base: &Base) -> ComState {
    let (position, velocity) = reference::centre_of_mass(layout, base);
    let com: [f64; 3] = std::array::from_fn(|i| position[i] - sim.origin[i]);
    let offset: [f64; 3] = std::array::from_fn(|i| position[i] - base.position[i]);
    ComState {
        position: to_heading(sim.origin_yaw, &com),
        velocity: to_heading(sim.origin_yaw, &velocity),
        heading_velocity: to_heading(base.yaw, &velocity),
        offset: to_heading(base.yaw, &offset),
    }
}

/// Opens the memory of a new hop at each touchdown: the centre of mass
/// relative to the feet and the leg length; `true` when it did.
pub(crate) fn new_hop(sim: &mut Simulation, com: &ComState) -> bool {
    if sim.hop.planned_for == sim.touchdown_time {
        return false;
    }
    let p = com.position;
    sim.hop = HopMemory {
        planned_for: sim.touchdown_time,
        touchdown_com: p,
        leg_length: (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt(),
        thrust_stiffness: None,
        speed: 0.0,
        reference: None,
    };
    true
}

/// The stance torques of both legs (joint side, each leg in its own
/// convention, slots as in [`LegLayout::motors`](crate::layout::LegLayout))
/// that push the centre of mass with `force` (N, hop frame, on the robot),
/// shared by the legs, plus the balance terms of `gains`: a roll moment
/// from unequal vertical forces, the hip-pitch attitude servo, the ankles
/// and the hip yaw.
#[allow(clippy::too_many_arguments)]
pub(crate) fn stance_torques(
    config: &ControllerConfig,
    gains: &BalanceConfig,
    legs: &LegKinematics,
    ankle: &AnkleTransmission,
    layout: &RobotLayout,
    sim: &Simulation,
    base: &Base,
    force: &[f64; 3],
    hip_thrust: f64,
) -> [[f64; 6]; 2] {
    let feet = sim.feet_world(legs, layout, base);
    let between: [f64; 3] = std::array::from_fn(|i| feet[0][i] - feet[1][i]);
    let half_width = (0.5 * to_heading(sim.origin_yaw, &between)[1].abs()).max(0.05);
    let [kp_roll, kd_roll] = gains.roll_gains;
    let roll_moment = -(kp_roll * base.roll + kd_roll * base.angular_velocity[0]);
    let pitch_error = base.pitch - gains.pitch_reference;
    let pitch_rate = base.angular_velocity[1];
    let (s, c) = sim.origin_yaw.sin_cos();
    let hip_yaw = hip_yaw_target(sim, base);
    std::array::from_fn(|leg| {
        let sign = LEG_SIGN[leg];
        let (q, qd) = sim.leg_joints(layout, leg);
        // This leg's share of the force, hop frame → world → base frame.
        let share = [
            0.5 * force[0],
            0.5 * force[1],
            0.5 * force[2] + sign * roll_moment / (2.0 * half_width),
        ];
        let world = [
            c * share[0] - s * share[1],
            s * share[0] + c * share[1],
            share[2],
        ];
        let r = &base.rotation;
        let mut f: [f64; 3] =
            std::array::from_fn(|i| r[0][i] * world[0] + r[1][i] * world[1] + r[2][i] * world[2]);
        f[1] *= sign; // into the left leg's convention
        let (_, jacobian) = legs.foot_jacobian(&[q[0], q[1], q[2], q[3]]);
        // The sole pushes the ground with -f: τ = Jᵀ (-f).
        let tau: [f64; 3] =
            std::array::from_fn(|j| -(0..3).map(|i| jacobian[i][j] * f[i]).sum::<f64>());
        let mut torques = [0.0; 6];
        torques[0] = tau[0];
        torques[2] =
            tau[1] + gains.hip_pitch_gains[0] * pitch_error + gains.hip_pitch_gains[1] * pitch_rate
                - hip_thrust * f[2];
        torques[3] = tau[2];
        torques[1] = hip_yaw_torque(config, sign * hip_yaw, &q, &qd);
        let toe_pitch = q[TOE_PITCH]
            + gains.ankle_pitch_gains[0] * pitch_error
            + gains.ankle_pitch_gains[1] * pitch_rate;
        let [target_a, target_b] = ankle.motor_targets(toe_pitch, q[TOE_ROLL]);
        let [kp, kd] = gains.toe_gains;
        torques[4] = kp * (target_a - q[TOE_A]) - kd * qd[TOE_A];
        torques[5] = kp * (target_b - q[TOE_B]) - kd * qd[TOE_B];
        torques
    })
}

/// The flight torques of both legs: each sole to `placement` (m, relative
/// to the centre of mass, current heading frame: forward, left) plus the
/// outward offset of `gains.foot_offset`, at the offset's height below the
/// base; ankles passive.
#[allow(clippy::too_many_arguments)]
pub(crate) fn flight_torques(
    config: &ControllerConfig,
    gains: &BalanceConfig,
    legs: &LegKinematics,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
    com: &ComState,
    placement: [f64; 2],
) -> [[f64; 6]; 2] {
    let hip_yaw = hip_yaw_target(sim, base);
    let [raise, raise_time] = gains.liftoff_retraction;
    let height = if sim.time - sim.phase_start < raise_time {
        gains.foot_offset[2] + raise
    } else {
        gains.foot_offset[2]
    };
    std::array::from_fn(|leg| {
        let sign = LEG_SIGN[leg];
        let (q, qd) = sim.leg_joints(layout, leg);
        // Relative to the base, in the leg's convention (y outward).
        let target = [
            placement[0] + gains.foot_offset[0] + com.offset[0],
            sign * (placement[1] + com.offset[1]) + gains.foot_offset[1],
            height,
        ];
        let mut torques = [0.0; 6];
        torques[1] = hip_yaw_torque(config, sign * hip_yaw, &q, &qd);
        flight::track_foot(
            config,
            legs,
            sim,
            leg,
            base,
            &target,
            sign * hip_yaw,
            &q,
            &qd,
            &mut torques,
        );
        torques
    })
}

/// The hip-yaw target (rad, left leg's convention) that turns the robot
/// toward the commanded heading: the heading error times the hip-yaw gain
/// of the MELP warm start (−0.06 rad/rad).
fn hip_yaw_target(sim: &Simulation, base: &Base) -> f64 {
    let command = sim.command;
    HIP_YAW_PER_HEADING_ERROR * wrap_angle(command.heading_yaw - base.yaw)
}

/// Hip-yaw target per rad of heading error (rad/rad).
const HIP_YAW_PER_HEADING_ERROR: f64 = -0.06;

fn hip_yaw_torque(config: &ControllerConfig, target: f64, q: &[f64; 10], qd: &[f64; 10]) -> f64 {
    let [kp, kd] = config.hip_yaw_gains;
    kp * (target - q[HIP_YAW]) - kd * qd[HIP_YAW]
}
