//! Where the controller finds Digit in MuJoCo's arrays: the `qpos`/`qvel`
//! addresses of each leg's joints, the actuators it drives, the arms held
//! by PD, and the physical constants (gears, torque limits, mass, gravity,
//! the soles' corners) the controller needs. Built by name from a model in
//! `melp.digit.controller.robot_layout`.

use crate::mirror::HINGE_SIGN;
use serde::{Deserialize, Serialize};
use slip_core::error::{finite, length, positive, MelpError, Result};

/// Where the controller finds one leg in MuJoCo's arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegLayout {
    /// `qpos` addresses of hip-roll, hip-yaw, hip-pitch, knee, shin,
    /// tarsus, toe-pitch, toe-roll, toe-A, toe-B.
    pub qpos: [usize; 10],
    /// `qvel` addresses of the same joints.
    pub dof: [usize; 10],
    /// Actuator indices of hip-roll, hip-yaw, hip-pitch, knee, toe-A, toe-B.
    pub motors: [usize; 6],
}

/// Where the controller finds the robot in MuJoCo's arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotLayout {
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
    /// Left then right leg.
    pub legs: [LegLayout; 2],
    /// Arm joints (qpos, dof, actuator) held by PD at `arm_targets`.
    pub arm_qpos: Vec<usize>,
    pub arm_dof: Vec<usize>,
    pub arm_motors: Vec<usize>,
    pub arm_targets: Vec<f64>,
    /// Gear ratio and control limit (motor torque, N m) of each actuator.
    pub gear: Vec<f64>,
    pub ctrl_limit: Vec<f64>,
    /// Total mass of the robot (kg): the SLIP mass.
    pub mass: f64,
    /// Gravitational acceleration (m/s², pointing down): the SLIP gravity.
    pub gravity: f64,
    /// The four corners of the left sole (m, in the left toe-roll body's
    /// frame); the right sole is their mirror image. The phase machine
    /// finds the feet's height above the ground from them.
    pub sole_corners: [[f64; 3]; 4],
    /// The robot's centre of mass in the base frame (m), measured on the
    /// standing model: the point the baselines control, and the SLIP
    /// origin `centre_of_mass` ([`crate::reference::SlipOrigin`]).
    pub com_offset: [f64; 3],
}

/// Index of each joint in a leg's joint lists ([`LegLayout::qpos`],
/// [`LegLayout::dof`]); tarsus (5) is read by the kinematics only.
pub const HIP_ROLL: usize = 0;
pub const HIP_YAW: usize = 1;
pub const HIP_PITCH: usize = 2;
pub const KNEE: usize = 3;
pub const SHIN: usize = 4;
pub const TOE_PITCH: usize = 6;
pub const TOE_ROLL: usize = 7;
pub const TOE_A: usize = 8;
pub const TOE_B: usize = 9;

/// Sign that maps each leg's (left, right) joint angles to the left leg's
/// convention (right joints are the negated mirror of the left ones).
pub const LEG_SIGN: [f64; 2] = [1.0, HINGE_SIGN];

impl RobotLayout {
    /// Every index within the model's arrays, lengths that agree, finite
    /// arm targets and sole corners, positive gears, limits, mass and
    /// gravity.
    pub fn validate(&self) -> Result<()> {
        let in_range = |name: &'static str, values: &[usize], bound: usize| -> Result<()> {
            match values.iter().find(|&&v| v >= bound) {
                Some(&v) => Err(MelpError::Invalid {
                    name,
                    message: format!("index {v} out of range (< {bound})"),
                }),
                None => Ok(()),
            }
        };
        for leg in &self.legs {
            in_range("layout.legs.qpos", &leg.qpos, self.nq)?;
            in_range("layout.legs.dof", &leg.dof, self.nv)?;
            in_range("layout.legs.motors", &leg.motors, self.nu)?;
        }
        in_range("layout.arm_qpos", &self.arm_qpos, self.nq)?;
        in_range("layout.arm_dof", &self.arm_dof, self.nv)?;
        in_range("layout.arm_motors", &self.arm_motors, self.nu)?;
        let n_arm = self.arm_qpos.len();
        length("layout.arm_dof", self.arm_dof.len(), n_arm)?;
        length("layout.arm_motors", self.arm_motors.len(), n_arm)?;
        length("layout.arm_targets", self.arm_targets.len(), n_arm)?;
        length("layout.gear", self.gear.len(), self.nu)?;
        length("layout.ctrl_limit", self.ctrl_limit.len(), self.nu)?;
        finite("layout.arm_targets", &self.arm_targets)?;
        finite("layout.sole_corners", self.sole_corners.as_flattened())?;
        finite("layout.com_offset", &self.com_offset)?;
        for (name, values) in [
            ("layout.gear", &self.gear),
            ("layout.ctrl_limit", &self.ctrl_limit),
        ] {
            for &v in values.iter() {
                positive(name, v)?;
            }
        }
        positive("layout.mass", self.mass)?;
        positive("layout.gravity", self.gravity)?;
        if self.nq < 7 || self.nv < 6 {
            return Err(MelpError::Invalid {
                name: "layout",
                message: "the model must start with the base's free joint".into(),
            });
        }
        Ok(())
    }
}
