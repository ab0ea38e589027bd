//! The controller's constants ([`ControllerConfig`]): control period,
//! torque and foot scales, PD gains, SLIP stiffness range, jump height,
//! phase thresholds, reward weights and termination limits.

use crate::raibert::RaibertConfig;
use crate::slip_tracking::SlipTrackingConfig;
use serde::{Deserialize, Serialize};
use slip_core::error::{finite, positive, MelpError, Result};

/// Which control law turns the state into motor torques: the MELP phase
/// controller driven by a policy's actions, or one of the paper's two
/// hand-tuned baselines (no actions). All three share the robot, the phase
/// machine, the observation, reward and termination.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// The MELP phase controller (eqs. 6–12) of the policy's actions.
    #[default]
    Melp,
    /// Raibert's hopping controller ([`crate::raibert`]).
    Raibert,
    /// Task-space SLIP trajectory tracking ([`crate::slip_tracking`]).
    Slip,
}

/// The controller's constants; the paper leaves most unspecified, so
/// these are this project's documented choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The control law (default: MELP).
    pub law: Law,
    /// Control period (s): observation, policy and PD run at `1 / control_dt`.
    pub control_dt: f64,
    /// `S^p` of hip roll, hip pitch, knee (N m per unit action), eqs. (6)–(7).
    pub torque_scale_p: [f64; 3],
    /// `S^v` of hip roll, hip pitch, knee (N m per unit action).
    pub torque_scale_v: [f64; 3],
    /// `S_xf`, `S_xf'`, `S_yf` of eqs. (10)–(11) (m per unit action).
    pub foot_scale: [f64; 3],
    /// `Y_f^off`, `Z_f^off` (m), eqs. (11)–(12).
    pub foot_offset: [f64; 2],
    /// `Q_ap^off`, `Q_ar^off` (rad), eqs. (8)–(9). The paper's 0.04 and
    /// 0.366 rad belong to the hardware's joint zeros; in this model toe
    /// pitch and roll are 0 with the foot in its assembly pose, so 0.
    pub ankle_offset: [f64; 2],
    /// Leg PD in flight: stiffness (N m/rad) and damping (N m s/rad) of hip
    /// roll, hip pitch, knee.
    pub leg_kp: [f64; 3],
    pub leg_kd: [f64; 3],
    /// Hip-yaw PD (both phases).
    pub hip_yaw_gains: [f64; 2],
    /// Toe-A/B motor PD in stance (flight: passive ankles).
    pub toe_gains: [f64; 2],
    /// Arm PD (all phases).
    pub arm_gains: [f64; 2],
    /// SLIP stiffness (N/m) per unit of the `stiffness` action, its bounds,
    /// and the value used before the first action.
    pub stiffness_scale: f64,
    pub stiffness_bounds: [f64; 2],
    pub initial_stiffness: f64,
    /// Desired jump height (m above the touchdown height) at zero speed and
    /// its growth per m/s of heading speed (paper: 0.04 m at 0, 0.15 m at
    /// 0.52 m/s).
    pub jump_height: [f64; 2],
    /// Shin-spring compression (rad) that marks a touchdown; below it both
    /// legs count as unloaded (needed for liftoff).
    pub touchdown_deflection: f64,
    /// Shortest stance and flight phases (s) before a phase change counts.
    pub min_phase_time: f64,
    /// Sampling period (s) of the SLIP hop reference.
    pub reference_dt: f64,
    /// Reward kernel weights `w_1..w_4` (roll, pitch, yaw error, hop
    /// velocity error; 1/rad², 1/rad², 1/rad², s²/m²) and the flight bonus.
    pub reward_weights: [f64; 4],
    pub flight_reward: f64,
    /// Termination: |roll| or |pitch| beyond `max_tilt` (rad) or the base
    /// below `min_height` (m above the feet's touchdown height).
    pub max_tilt: f64,
    pub min_height: f64,
    /// The baselines' constants (used when `law` selects them; the flight
    /// PD `leg_kp`, `leg_kd` and the hip-yaw gains are shared).
    pub raibert: RaibertConfig,
    pub slip_tracking: SlipTrackingConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            law: Law::Melp,
            control_dt: 1e-3,
            torque_scale_p: [40.0, 60.0, 80.0],
            torque_scale_v: [10.0, 10.0, 20.0],
            foot_scale: [20.0, 10.0, 20.0],
            foot_offset: [0.1, -1.0],
            ankle_offset: [0.0, 0.0],
            leg_kp: [300.0, 300.0, 300.0],
            leg_kd: [8.0, 8.0, 8.0],
            hip_yaw_gains: [100.0, 4.0],
            toe_gains: [30.0, 1.0],
            arm_gains: [100.0, 5.0],
            stiffness_scale: 1e4,
            stiffness_bounds: [2e3, 1e5],
            initial_stiffness: 1e4,
            jump_height: [0.04, 0.11 / 0.52],
            touchdown_deflection: 0.01,
            min_phase_time: 0.05,
            reference_dt: 1e-3,
            reward_weights: [100.0, 100.0, 30.0, 10.0],
            flight_reward: 0.2,
            max_tilt: 0.6,
            min_height: 0.55,
            raibert: RaibertConfig::default(),
            slip_tracking: SlipTrackingConfig::default(),
        }
    }
}

impl ControllerConfig {
    /// Every field in its domain; the error names the first one that is not.
    pub fn validate(&self) -> Result<()> {
        positive("control_dt", self.control_dt)?;
        let groups: [(&'static str, &[f64]); 13] = [
            ("torque_scale_p", &self.torque_scale_p),
            ("torque_scale_v", &self.torque_scale_v),
            ("foot_scale", &self.foot_scale),
            ("leg_kp", &self.leg_kp),
            ("leg_kd", &self.leg_kd),
            ("hip_yaw_gains", &self.hip_yaw_gains),
            ("toe_gains", &self.toe_gains),
            ("arm_gains", &self.arm_gains),
            ("stiffness_bounds", &self.stiffness_bounds),
            ("reward_weights", &self.reward_weights),
            (
                "stiffness_scale",
                std::slice::from_ref(&self.stiffness_scale),
            ),
            (
                "initial_stiffness",
                std::slice::from_ref(&self.initial_stiffness),
            ),
            ("reference_dt", std::slice::from_ref(&self.reference_dt)),
        ];
        for (name, values) in groups {
            for &v in values {
                positive(name, v)?;
            }
        }
        finite("foot_offset", &self.foot_offset)?;
        finite("ankle_offset", &self.ankle_offset)?;
        finite("jump_height", &self.jump_height)?;
        for (name, v) in [
            ("touchdown_deflection", self.touchdown_deflection),
            ("min_phase_time", self.min_phase_time),
            ("max_tilt", self.max_tilt),
            ("min_height", self.min_height),
        ] {
            positive(name, v)?;
        }
        finite("flight_reward", &[self.flight_reward])?;
        if self.stiffness_bounds[0] >= self.stiffness_bounds[1] {
            return Err(MelpError::Invalid {
                name: "stiffness_bounds",
                message: "lower bound must be below the upper bound".into(),
            });
        }
        self.raibert.validate()?;
        self.slip_tracking.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_configuration_names_the_field() {
        let config = ControllerConfig {
            control_dt: 0.0,
            ..ControllerConfig::default()
        };
        assert!(config
            .validate()
            .unwrap_err()
            .to_string()
            .contains("control_dt"));
    }
}
