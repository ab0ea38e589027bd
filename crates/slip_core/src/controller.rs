//! The MELP phase controller of Digit, for a batch of simulations.
//!
//! Every control step, for each simulation independently (in parallel):
//! 1. [`BatchController::observe`] reads the state (`qpos`, `qvel` of the
//!    MuJoCo model), updates the phase (touchdown from the shin spring's
//!    deflection, liftoff when the base is back at its touchdown height),
//!    re-plans the SLIP hop reference at every touchdown, and computes the
//!    observation of eq. (4), the reward of eq. (13) and the termination;
//! 2. [`BatchController::act`] (an action per simulation) or
//!    [`BatchController::act_policy`] (a policy matrix per simulation) turns
//!    the action of eq. (5) into motor controls through the phase
//!    controller: stance torque scaling (eqs. 6–7) and ankle targets
//!    (eqs. 8–9) through the ankle transmission; flight foot trajectory
//!    (eqs. 10–12), leg inverse kinematics and joint PD; hip-yaw PD always.
//!
//! The policy acts for the left leg; the right leg receives the mirror image
//! of its commands (the lateral actions negated, [`ACTION_PARITY`]), which
//! is the paper's `F = ±1`. Frames: world z up; the *heading frame* is the
//! world frame turned by the base's yaw; the SLIP reference lives in the
//! heading frame with its origin at the feet's midpoint at touchdown.
//! Units: SI, angles in rad.

use crate::ars::{gaussian, uniform};
use crate::error::{finite, length, positive, MelpError, Result};
use crate::kinematics::{AnkleTransmission, LegKinematics};
use crate::policy::weighted_sum;
use crate::slip::{self, FlightEnd, HopReference, SlipParams, StanceOptions};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Observation names, eq. (4).
pub const OBSERVATION_NAMES: [&str; 14] = [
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
pub const ACTION_NAMES: [&str; 14] = [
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
pub const OBSERVATION_PARITY: [f64; 14] =
    [-1., 1., -1., 1., -1., 1., -1., 1., 1., -1., 1., 1., 1., 1.];
/// Sign of each action under the left–right mirror (−1: lateral).
pub const ACTION_PARITY: [f64; 14] = [-1., -1., 1., 1., 1., 1., -1., 1., -1., 1., 1., -1., -1., 1.];

pub const N_OBS: usize = 14;
pub const N_ACT: usize = 14;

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
}

const HIP_ROLL: usize = 0;
const HIP_YAW: usize = 1;
const HIP_PITCH: usize = 2;
const KNEE: usize = 3;
const SHIN: usize = 4;
const TOE_PITCH: usize = 6;
const TOE_ROLL: usize = 7;
const TOE_A: usize = 8;
const TOE_B: usize = 9;

impl RobotLayout {
    fn validate(&self) -> Result<()> {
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

/// The controller's constants; the paper leaves most unspecified, so
/// these are this project's documented choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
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
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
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
        }
    }
}

impl ControllerConfig {
    fn validate(&self) -> Result<()> {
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
        Ok(())
    }
}

/// The user's commands: heading velocity (m/s, along the commanded
/// heading), lateral velocity (m/s, to the left) and heading yaw (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Command {
    pub heading_velocity: f64,
    pub lateral_velocity: f64,
    pub heading_yaw: f64,
}

/// How the command evolves over an episode (the paper's curricula).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandSchedule {
    /// The command at the start.
    pub initial: Command,
    /// Heading velocity ramp: `+velocity_step` every `velocity_period`
    /// seconds up to `velocity_max` (no ramp when `velocity_step` is 0).
    pub velocity_step: f64,
    pub velocity_period: f64,
    pub velocity_max: f64,
    /// Quasi-static heading yaw: every `yaw_period` seconds a new target
    /// drawn uniformly in `initial ± yaw_amplitude`, approached linearly
    /// (no change when `yaw_amplitude` is 0).
    pub yaw_amplitude: f64,
    pub yaw_period: f64,
    /// Seed of the yaw targets.
    pub seed: u64,
}

impl CommandSchedule {
    /// A command held constant.
    pub fn constant(command: Command) -> Self {
        Self {
            initial: command,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<()> {
        let c = &self.initial;
        finite(
            "command",
            &[c.heading_velocity, c.lateral_velocity, c.heading_yaw],
        )?;
        finite(
            "schedule",
            &[
                self.velocity_step,
                self.velocity_period,
                self.velocity_max,
                self.yaw_amplitude,
                self.yaw_period,
            ],
        )?;
        if self.velocity_step != 0.0 {
            positive("velocity_period", self.velocity_period)?;
        }
        if self.yaw_amplitude != 0.0 {
            positive("yaw_period", self.yaw_period)?;
        }
        Ok(())
    }

    /// The command `t` seconds after the start.
    pub fn at(&self, t: f64) -> Command {
        let mut command = self.initial;
        if self.velocity_step != 0.0 {
            let steps = (t / self.velocity_period).floor();
            let ramped = self.initial.heading_velocity + steps * self.velocity_step;
            command.heading_velocity = if self.velocity_step > 0.0 {
                ramped.min(self.velocity_max.max(self.initial.heading_velocity))
            } else {
                ramped.max(self.velocity_max.min(self.initial.heading_velocity))
            };
        }
        if self.yaw_amplitude != 0.0 {
            let segment = (t / self.yaw_period).floor();
            let target = |i: f64| {
                if i <= 0.0 {
                    return 0.0;
                }
                self.yaw_amplitude * (2.0 * uniform(self.seed, i as u64, 0, 0) - 1.0)
            };
            let w = t / self.yaw_period - segment;
            let (a, b) = (target(segment), target(segment + 1.0));
            command.heading_yaw = self.initial.heading_yaw + a + w * (b - a);
        }
        command
    }
}

/// Per-episode perturbations (the paper's robustness training).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeOptions {
    /// Standard deviation of the Gaussian noise added to every observation
    /// but the bias (in the observation's units).
    pub obs_noise: f64,
    /// The phase controller's scale factors are multiplied by factors drawn
    /// uniformly in `[1 - r, 1 + r]` at reset.
    pub randomize_scales: f64,
    /// Motor torque limits are multiplied by this factor, in (0, 1].
    pub torque_limit_scale: f64,
    /// Seed of the noise and of the scale factors.
    pub seed: u64,
}

impl Default for EpisodeOptions {
    fn default() -> Self {
        Self {
            obs_noise: 0.0,
            randomize_scales: 0.0,
            torque_limit_scale: 1.0,
            seed: 0,
        }
    }
}

impl EpisodeOptions {
    fn validate(&self) -> Result<()> {
        finite("obs_noise", &[self.obs_noise])?;
        if self.obs_noise < 0.0 {
            return Err(MelpError::InvalidValue {
                name: "obs_noise",
                requirement: ">= 0",
                value: self.obs_noise,
            });
        }
        if !(0.0..1.0).contains(&self.randomize_scales) {
            return Err(MelpError::InvalidValue {
                name: "randomize_scales",
                requirement: "in [0, 1)",
                value: self.randomize_scales,
            });
        }
        if !(self.torque_limit_scale > 0.0 && self.torque_limit_scale <= 1.0) {
            return Err(MelpError::InvalidValue {
                name: "torque_limit_scale",
                requirement: "in (0, 1]",
                value: self.torque_limit_scale,
            });
        }
        Ok(())
    }
}

/// Stance or flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Stance,
    Flight,
}

/// What one observation of one simulation reports.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub observation: [f64; N_OBS],
    /// Reward of eq. (13) for the transition into this state.
    pub reward: f64,
    /// Toppled, fell below the height threshold, or diverged.
    pub terminated: bool,
    /// The simulation went unstable (non-finite or exploding state).
    pub diverged: bool,
    pub phase: Phase,
    pub touchdowns: u32,
    /// Base velocity in the world frame (m/s).
    pub base_velocity: [f64; 3],
    /// The SLIP reference row `[t, x, xdot, xddot, z, zdot, zddot]` now.
    pub reference: [f64; 7],
    /// Time since reset (s).
    pub time: f64,
    /// The current command.
    pub command: Command,
}

/// The pose and velocity of the base.
#[derive(Debug, Clone, Copy)]
struct Base {
    position: [f64; 3],
    /// World-from-base rotation, row-major.
    rotation: [[f64; 3]; 3],
    roll: f64,
    pitch: f64,
    yaw: f64,
    /// Angular velocity in the base frame (rad/s).
    angular_velocity: [f64; 3],
    /// Linear velocity in the world frame (m/s).
    velocity: [f64; 3],
}

impl Base {
    fn from_state(qpos: &[f64], qvel: &[f64]) -> Self {
        let [w, x, y, z] = [qpos[3], qpos[4], qpos[5], qpos[6]];
        let n = (w * w + x * x + y * y + z * z).sqrt();
        let (w, x, y, z) = (w / n, x / n, y / n, z / n);
        let rotation = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        Base {
            position: [qpos[0], qpos[1], qpos[2]],
            rotation,
            roll: rotation[2][1].atan2(rotation[2][2]),
            pitch: (-rotation[2][0]).clamp(-1.0, 1.0).asin(),
            yaw: rotation[1][0].atan2(rotation[0][0]),
            angular_velocity: [qvel[3], qvel[4], qvel[5]],
            velocity: [qvel[0], qvel[1], qvel[2]],
        }
    }

    /// A base-frame vector in the world frame.
    fn to_world(self, v: &[f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }
}

/// A world vector seen in the frame turned by `yaw` about z.
fn to_heading(yaw: f64, v: &[f64; 3]) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
}

/// A heading-frame vector in the base frame, for a base with this roll and
/// pitch (the heading frame shares the base's yaw).
fn heading_to_base(roll: f64, pitch: f64, v: &[f64; 3]) -> [f64; 3] {
    // v_base = Rx(roll)^T Ry(pitch)^T v.
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    let u = [cp * v[0] - sp * v[2], v[1], sp * v[0] + cp * v[2]];
    [u[0], cr * u[1] + sr * u[2], -sr * u[1] + cr * u[2]]
}

fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    a - tau * ((a + std::f64::consts::PI) / tau).floor()
}

fn kernel(weight: f64, u: f64) -> f64 {
    (-weight * u * u).exp()
}

/// The controller's memory of one simulation.
#[derive(Debug, Clone)]
struct Simulation {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    time: f64,
    steps: u64,
    phase: Phase,
    phase_start: f64,
    done: bool,
    diverged: bool,
    touchdowns: u32,
    schedule: CommandSchedule,
    schedule_start: f64,
    options: EpisodeOptions,
    /// Multipliers of `torque_scale_p`, `torque_scale_v`, `foot_scale`.
    scale_factors: [f64; 9],
    /// The hop being tracked: its SLIP reference, the world origin (feet
    /// midpoint) and heading of its frame, and when it started.
    reference: HopReference,
    origin: [f64; 3],
    origin_yaw: f64,
    touchdown_time: f64,
    touchdown_height: f64,
    /// Base x (heading frame of the hop) at the last touchdown, for the
    /// mean hop velocity.
    touchdown_base_x: f64,
    hop_velocity: f64,
    stance_duration: f64,
    /// Foot x relative to the base (heading frame) at liftoff, per leg.
    liftoff_foot_x: [f64; 2],
    /// The last action (the stiffness is read from it at touchdown).
    action: [f64; N_ACT],
    observation: [f64; N_OBS],
    /// Last inverse-kinematics solution per leg (the next guess).
    ik_guess: [[f64; 4]; 2],
}

/// The phase controller of a batch of Digit simulations.
pub struct BatchController {
    config: ControllerConfig,
    layout: RobotLayout,
    legs: LegKinematics,
    ankle: AnkleTransmission,
    sims: Vec<Simulation>,
}

/// Sign that maps a leg's joint angles to the left leg's convention.
const LEG_SIGN: [f64; 2] = [1.0, -1.0];

impl BatchController {
    /// A controller for `nsim` simulations; call [`Self::reset`] before use.
    pub fn new(
        config: ControllerConfig,
        layout: RobotLayout,
        legs: LegKinematics,
        ankle: AnkleTransmission,
        nsim: usize,
    ) -> Result<Self> {
        config.validate()?;
        layout.validate()?;
        if nsim == 0 {
            return Err(MelpError::InvalidValue {
                name: "nsim",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        let reference = HopReference::unfinished(config.reference_dt, vec![[0.0; 7]], None);
        let sim = Simulation {
            qpos: vec![0.0; layout.nq],
            qvel: vec![0.0; layout.nv],
            time: 0.0,
            steps: 0,
            phase: Phase::Stance,
            phase_start: 0.0,
            done: true,
            diverged: false,
            touchdowns: 0,
            schedule: CommandSchedule::default(),
            schedule_start: 0.0,
            options: EpisodeOptions::default(),
            scale_factors: [1.0; 9],
            reference,
            origin: [0.0; 3],
            origin_yaw: 0.0,
            touchdown_time: 0.0,
            touchdown_height: 0.0,
            touchdown_base_x: 0.0,
            hop_velocity: 0.0,
            stance_duration: 0.0,
            liftoff_foot_x: [0.0; 2],
            action: [0.0; N_ACT],
            observation: [0.0; N_OBS],
            ik_guess: [[0.0; 4]; 2],
        };
        Ok(Self {
            config,
            layout,
            legs,
            ankle,
            sims: vec![sim; nsim],
        })
    }

    pub fn nsim(&self) -> usize {
        self.sims.len()
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    pub fn layout(&self) -> &RobotLayout {
        &self.layout
    }

    fn check_state(&self, qpos: &[f64], qvel: &[f64], n: usize) -> Result<()> {
        length("qpos", qpos.len(), n * self.layout.nq)?;
        length("qvel", qvel.len(), n * self.layout.nv)
    }

    /// Starts an episode in each simulation of `sims` from its state
    /// (`qpos`, `qvel`: one row per listed simulation), treating the start as
    /// a touchdown. Returns the first observations.
    pub fn reset(
        &mut self,
        sims: &[usize],
        qpos: &[f64],
        qvel: &[f64],
        schedules: &[CommandSchedule],
        options: &[EpisodeOptions],
    ) -> Result<Vec<StepReport>> {
        self.check_state(qpos, qvel, sims.len())?;
        length("schedules", schedules.len(), sims.len())?;
        length("options", options.len(), sims.len())?;
        let mut seen = vec![false; self.sims.len()];
        for &i in sims {
            if i >= self.sims.len() || std::mem::replace(&mut seen[i], true) {
                return Err(MelpError::Invalid {
                    name: "sims",
                    message: format!(
                        "index {i} out of range or repeated (nsim = {})",
                        self.sims.len()
                    ),
                });
            }
        }
        for (s, o) in schedules.iter().zip(options) {
            s.validate()?;
            o.validate()?;
        }
        finite("qpos", qpos)?;
        finite("qvel", qvel)?;
        let (nq, nv) = (self.layout.nq, self.layout.nv);
        let mut reports = Vec::with_capacity(sims.len());
        for (row, &i) in sims.iter().enumerate() {
            let sim = &mut self.sims[i];
            sim.qpos.copy_from_slice(&qpos[row * nq..(row + 1) * nq]);
            sim.qvel.copy_from_slice(&qvel[row * nv..(row + 1) * nv]);
            sim.time = 0.0;
            sim.steps = 0;
            sim.done = false;
            sim.diverged = false;
            sim.touchdowns = 0;
            sim.schedule = schedules[row];
            sim.schedule_start = 0.0;
            sim.options = options[row];
            let r = options[row].randomize_scales;
            sim.scale_factors = std::array::from_fn(|j| {
                1.0 + r * (2.0 * uniform(options[row].seed, u64::MAX, j as u64, 0) - 1.0)
            });
            sim.action = [0.0; N_ACT];
            sim.action[13] = self.config.initial_stiffness / self.config.stiffness_scale;
            sim.hop_velocity = 0.0;
            sim.ik_guess = [[0.0; 4]; 2];
            let base = Base::from_state(&sim.qpos, &sim.qvel);
            let feet = feet_world(&self.legs, &self.layout, sim, &base);
            sim.phase = Phase::Stance;
            touchdown(&self.config, &self.layout, sim, &base, &feet, true);
            sim.liftoff_foot_x = [0.0; 2];
            reports.push(observe_sim(&self.config, sim, &base, false));
        }
        Ok(reports)
    }

    /// Replaces the command of one simulation from now on (held constant).
    pub fn set_command(&mut self, sim: usize, command: Command) -> Result<()> {
        let schedule = CommandSchedule::constant(command);
        schedule.validate()?;
        let n = self.sims.len();
        let s = self.sims.get_mut(sim).ok_or_else(|| MelpError::Invalid {
            name: "sim",
            message: format!("index {sim} out of range (nsim = {n})"),
        })?;
        s.schedule = schedule;
        s.schedule_start = s.time;
        Ok(())
    }

    /// Reads the state of every simulation after a control period of
    /// physics: updates the phase, re-plans at touchdown, and reports the
    /// observation, reward and termination. Simulations whose episode has
    /// ended are left alone (their report repeats the last observation
    /// with zero reward).
    pub fn observe(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<StepReport>> {
        let n = self.sims.len();
        self.check_state(qpos, qvel, n)?;
        let (nq, nv) = (self.layout.nq, self.layout.nv);
        let (config, legs, layout) = (&self.config, &self.legs, &self.layout);
        Ok(self
            .sims
            .par_iter_mut()
            .zip(qpos.par_chunks(nq))
            .zip(qvel.par_chunks(nv))
            .map(|((sim, qpos), qvel)| {
                if sim.done {
                    return frozen_report(sim);
                }
                sim.steps += 1;
                sim.time = sim.steps as f64 * config.control_dt;
                let exploded =
                    |v: &[f64], bound: f64| v.iter().any(|x| !x.is_finite() || x.abs() > bound);
                if exploded(qpos, 1e3) || exploded(qvel, 1e4) {
                    sim.done = true;
                    sim.diverged = true;
                    let mut report = frozen_report(sim);
                    report.terminated = true;
                    report.diverged = true;
                    return report;
                }
                sim.qpos.copy_from_slice(qpos);
                sim.qvel.copy_from_slice(qvel);
                let base = Base::from_state(&sim.qpos, &sim.qvel);
                update_phase(config, legs, layout, sim, &base);
                observe_sim(config, sim, &base, true)
            })
            .collect())
    }

    /// Motor controls (`nsim × nu`) for the given actions (`nsim × 14`,
    /// the policy's output for the left leg). Ended simulations get zeros.
    pub fn act(&mut self, actions: &[f64]) -> Result<Vec<f64>> {
        length("actions", actions.len(), self.sims.len() * N_ACT)?;
        for (i, a) in actions.chunks(N_ACT).enumerate() {
            if !self.sims[i].done {
                finite("actions", a)?;
            }
        }
        Ok(self.controls(|i, _| std::array::from_fn(|j| actions[i * N_ACT + j])))
    }

    /// Motor controls with each simulation's own policy: `weights` holds
    /// `nsim` row-major 14 × 14 matrices, applied to `(s - mean) / std`.
    pub fn act_policy(&mut self, weights: &[f64], mean: &[f64], std: &[f64]) -> Result<Vec<f64>> {
        length("weights", weights.len(), self.sims.len() * N_ACT * N_OBS)?;
        finite("weights", weights)?;
        length("mean", mean.len(), N_OBS)?;
        length("std", std.len(), N_OBS)?;
        finite("mean", mean)?;
        for &s in std {
            positive("std", s)?;
        }
        Ok(self.controls(|i, observation| {
            let w = &weights[i * N_ACT * N_OBS..(i + 1) * N_ACT * N_OBS];
            std::array::from_fn(|r| {
                weighted_sum(&w[r * N_OBS..(r + 1) * N_OBS], observation, mean, std)
            })
        }))
    }

    fn controls(
        &mut self,
        action_of: impl Fn(usize, &[f64; N_OBS]) -> [f64; N_ACT] + Sync,
    ) -> Vec<f64> {
        let nu = self.layout.nu;
        let mut ctrl = vec![0.0; self.sims.len() * nu];
        let (config, legs, ankle, layout) = (&self.config, &self.legs, &self.ankle, &self.layout);
        ctrl.par_chunks_mut(nu)
            .zip(self.sims.par_iter_mut())
            .enumerate()
            .for_each(|(i, (ctrl, sim))| {
                if sim.done {
                    return;
                }
                sim.action = action_of(i, &sim.observation);
                control_sim(config, legs, ankle, layout, sim, ctrl);
            });
        ctrl
    }
}

fn frozen_report(sim: &Simulation) -> StepReport {
    StepReport {
        observation: sim.observation,
        reward: 0.0,
        terminated: sim.done,
        diverged: sim.diverged,
        phase: sim.phase,
        touchdowns: sim.touchdowns,
        base_velocity: [sim.qvel[0], sim.qvel[1], sim.qvel[2]],
        reference: sim.reference.at(sim.time - sim.touchdown_time),
        time: sim.time,
        command: sim.schedule.at(sim.time - sim.schedule_start),
    }
}

/// One leg's joint angles `[hip_roll, hip_yaw, hip_pitch, knee, shin,
/// tarsus, toe_pitch, toe_roll]` (and rates) in the left leg's convention.
fn leg_joints(layout: &RobotLayout, sim: &Simulation, leg: usize) -> ([f64; 10], [f64; 10]) {
    let l = &layout.legs[leg];
    let sign = LEG_SIGN[leg];
    (
        std::array::from_fn(|j| sign * sim.qpos[l.qpos[j]]),
        std::array::from_fn(|j| sign * sim.qvel[l.dof[j]]),
    )
}

/// World positions of both soles.
fn feet_world(
    legs: &LegKinematics,
    layout: &RobotLayout,
    sim: &Simulation,
    base: &Base,
) -> [[f64; 3]; 2] {
    std::array::from_fn(|leg| {
        let (q, _) = leg_joints(layout, sim, leg);
        let joints: [f64; 8] = std::array::from_fn(|j| q[j]);
        let mut p = legs.chain_position(&joints);
        p[1] *= LEG_SIGN[leg];
        let w = base.to_world(&p);
        [
            base.position[0] + w[0],
            base.position[1] + w[1],
            base.position[2] + w[2],
        ]
    })
}

fn midpoint(feet: &[[f64; 3]; 2]) -> [f64; 3] {
    std::array::from_fn(|i| 0.5 * (feet[0][i] + feet[1][i]))
}

/// Base position relative to the hop's origin, in the hop's heading frame.
fn base_in_hop_frame(sim: &Simulation, base: &Base) -> [f64; 3] {
    let d: [f64; 3] = std::array::from_fn(|i| base.position[i] - sim.origin[i]);
    to_heading(sim.origin_yaw, &d)
}

/// A touchdown: closes the last hop and plans the next one from the state.
fn touchdown(
    config: &ControllerConfig,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
    feet: &[[f64; 3]; 2],
    first: bool,
) {
    if !first {
        let hop_time = sim.time - sim.touchdown_time;
        let x = base_in_hop_frame(sim, base)[0];
        if hop_time > 0.0 {
            sim.hop_velocity = (x - sim.touchdown_base_x) / hop_time;
        }
        sim.touchdowns += 1;
    }
    let command = sim.schedule.at(sim.time - sim.schedule_start);
    sim.origin = midpoint(feet);
    sim.origin_yaw = base.yaw;
    sim.touchdown_time = sim.time;
    sim.phase = Phase::Stance;
    sim.phase_start = sim.time;
    let relative = base_in_hop_frame(sim, base);
    sim.touchdown_base_x = relative[0];
    sim.touchdown_height = relative[2];
    let speed = command.heading_velocity;
    let jump = (config.jump_height[0] + config.jump_height[1] * speed.abs()).max(0.0);
    let stiffness = (config.stiffness_scale * sim.action[13])
        .clamp(config.stiffness_bounds[0], config.stiffness_bounds[1]);
    let leg_length = relative[0].hypot(relative[2]);
    let state = [
        relative[0],
        speed,
        relative[2],
        -(2.0 * layout.gravity * jump).sqrt(),
    ];
    let planned =
        SlipParams::new(layout.mass, leg_length, stiffness, layout.gravity).and_then(|params| {
            slip::hop_reference(
                &params,
                &state,
                config.reference_dt,
                FlightEnd::TouchdownHeight,
                &StanceOptions::default(),
            )
        });
    // A touchdown the SLIP model cannot start from holds the current state.
    sim.reference = planned.unwrap_or_else(|_| {
        let hold = [0.0, state[0], speed, 0.0, state[2], 0.0, 0.0];
        HopReference::unfinished(
            config.reference_dt,
            vec![hold],
            Some(slip::Failure::IntegrationFailed),
        )
    });
    if first {
        sim.stance_duration = if sim.reference.liftoff_time.is_finite() {
            sim.reference.liftoff_time
        } else {
            0.3
        };
    }
}

/// The larger compression (rad) of the two shin springs: the deflection
/// toward loading (negative shin angle in the left leg's convention). After
/// liftoff a spring swings past its rest angle the other way, which is not
/// a load.
fn shin_compression(layout: &RobotLayout, sim: &Simulation) -> f64 {
    (0..2)
        .map(|leg| -LEG_SIGN[leg] * sim.qpos[layout.legs[leg].qpos[SHIN]])
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Liftoff when the base is back at its touchdown height, rising, and both
/// shin springs are unloaded; touchdown when a shin spring compresses past
/// the threshold.
fn update_phase(
    config: &ControllerConfig,
    legs: &LegKinematics,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
) {
    let in_phase = sim.time - sim.phase_start;
    if in_phase < config.min_phase_time {
        return;
    }
    match sim.phase {
        Phase::Stance => {
            let height = base_in_hop_frame(sim, base)[2];
            let unloaded = shin_compression(layout, sim) < config.touchdown_deflection;
            if height >= sim.touchdown_height && base.velocity[2] > 0.0 && unloaded {
                sim.phase = Phase::Flight;
                sim.phase_start = sim.time;
                sim.stance_duration = in_phase;
                let feet = feet_world(legs, layout, sim, base);
                for (leg, foot) in feet.iter().enumerate() {
                    let d: [f64; 3] = std::array::from_fn(|i| foot[i] - base.position[i]);
                    sim.liftoff_foot_x[leg] = to_heading(base.yaw, &d)[0];
                }
            }
        }
        Phase::Flight => {
            if shin_compression(layout, sim) > config.touchdown_deflection {
                let feet = feet_world(legs, layout, sim, base);
                touchdown(config, layout, sim, base, &feet, false);
            }
        }
    }
}

/// The observation of eq. (4), the reward of eq. (13) and the termination.
fn observe_sim(
    config: &ControllerConfig,
    sim: &mut Simulation,
    base: &Base,
    rewarded: bool,
) -> StepReport {
    let command = sim.schedule.at(sim.time - sim.schedule_start);
    let tau = sim.time - sim.touchdown_time;
    let reference = sim.reference.at(tau);
    let position = base_in_hop_frame(sim, base);
    let velocity = to_heading(sim.origin_yaw, &base.velocity);
    let heading_velocity = to_heading(base.yaw, &base.velocity)[0];
    let lateral_reference = command.lateral_velocity * tau;
    let yaw_error = wrap_angle(command.heading_yaw - base.yaw);
    let hop_velocity_error = command.heading_velocity - sim.hop_velocity;
    let mut observation = [
        base.roll,
        base.pitch,
        base.angular_velocity[0],
        base.angular_velocity[1],
        yaw_error,
        reference[1] - position[0],
        lateral_reference - position[1],
        reference[4] - position[2],
        reference[2] - velocity[0],
        command.lateral_velocity - velocity[1],
        reference[5] - velocity[2],
        hop_velocity_error,
        0.5 * heading_velocity * sim.stance_duration,
        1.0,
    ];
    let noise = sim.options.obs_noise;
    if noise > 0.0 {
        for (j, o) in observation.iter_mut().take(N_OBS - 1).enumerate() {
            *o += noise * gaussian(sim.options.seed, sim.steps, 1 + j as u64, 0xab5);
        }
    }
    sim.observation = observation;
    let w = &config.reward_weights;
    let flight = if sim.phase == Phase::Flight {
        config.flight_reward
    } else {
        0.0
    };
    let reward = kernel(w[0], base.roll)
        + kernel(w[1], base.pitch)
        + kernel(w[2], yaw_error)
        + kernel(w[3], hop_velocity_error)
        + flight;
    let toppled = base.roll.abs() > config.max_tilt || base.pitch.abs() > config.max_tilt;
    let fallen = position[2] < config.min_height;
    sim.done = toppled || fallen;
    StepReport {
        observation,
        reward: if rewarded { reward } else { 0.0 },
        terminated: sim.done,
        diverged: false,
        phase: sim.phase,
        touchdowns: sim.touchdowns,
        base_velocity: base.velocity,
        reference,
        time: sim.time,
        command,
    }
}

/// Joint-level torques into motor controls, saturated.
fn apply(layout: &RobotLayout, sim: &Simulation, ctrl: &mut [f64], motor: usize, torque: f64) {
    let limit = layout.ctrl_limit[motor] * sim.options.torque_limit_scale;
    ctrl[motor] = (torque / layout.gear[motor]).clamp(-limit, limit);
}

/// The phase controller: the action into motor controls.
fn control_sim(
    config: &ControllerConfig,
    legs: &LegKinematics,
    ankle: &AnkleTransmission,
    layout: &RobotLayout,
    sim: &mut Simulation,
    ctrl: &mut [f64],
) {
    let base = Base::from_state(&sim.qpos, &sim.qvel);
    let f = &sim.scale_factors;
    let sp: [f64; 3] = std::array::from_fn(|j| config.torque_scale_p[j] * f[j]);
    let sv: [f64; 3] = std::array::from_fn(|j| config.torque_scale_v[j] * f[3 + j]);
    let sf: [f64; 3] = std::array::from_fn(|j| config.foot_scale[j] * f[6 + j]);
    let lateral_sign = -1.0; // F of the left leg; the right leg is its mirror.
    for (leg, sign) in LEG_SIGN.into_iter().enumerate() {
        let a: [f64; N_ACT] = if leg == 0 {
            sim.action
        } else {
            std::array::from_fn(|j| ACTION_PARITY[j] * sim.action[j])
        };
        let (q, qd) = leg_joints(layout, sim, leg);
        let motors = &layout.legs[leg].motors;
        let [kp_yaw, kd_yaw] = config.hip_yaw_gains;
        let hip_yaw = kp_yaw * (a[12] - q[HIP_YAW]) - kd_yaw * qd[HIP_YAW];
        let mut torques = [0.0; 6];
        torques[1] = hip_yaw;
        match sim.phase {
            Phase::Stance => {
                torques[0] = sp[0] * a[0] + sv[0] * a[1];
                torques[2] = sp[1] * a[2] + sv[1] * a[3];
                torques[3] = sp[2] * (a[4] + lateral_sign * a[6]) + sv[2] * a[5];
                let pitch = q[TOE_PITCH] + lateral_sign * (a[7] - config.ankle_offset[0]);
                let roll = q[TOE_ROLL] + lateral_sign * (a[8] - config.ankle_offset[1]);
                let [target_a, target_b] = ankle.motor_targets(pitch, roll);
                let [kp, kd] = config.toe_gains;
                torques[4] = kp * (target_a - q[TOE_A]) - kd * qd[TOE_A];
                torques[5] = kp * (target_b - q[TOE_B]) - kd * qd[TOE_B];
            }
            Phase::Flight => {
                let t = sim.time - sim.phase_start;
                let flight_time =
                    (sim.reference.touchdown_time - sim.reference.liftoff_time).max(0.05);
                let flight_time = if flight_time.is_finite() {
                    flight_time
                } else {
                    0.2
                };
                let start = sim.liftoff_foot_x[leg];
                let x = if t > flight_time {
                    sf[0] * a[9] + sf[1] * a[10]
                } else {
                    (sf[0] * a[9] - start) * t / flight_time + start + sf[1] * a[10]
                };
                let y = sf[2] * a[11] + config.foot_offset[0];
                let target_heading = [x, y, config.foot_offset[1]];
                let roll = sign * base.roll;
                let target = heading_to_base(roll, base.pitch, &target_heading);
                let solution = legs.inverse(&target, a[12], &sim.ik_guess[leg]);
                if solution.q.iter().all(|v| v.is_finite()) {
                    sim.ik_guess[leg] = solution.q;
                }
                let desired = sim.ik_guess[leg];
                // Motor slots 0, 2, 3 drive joints 0, 2, 3 (hip roll, hip pitch, knee).
                for (k, j) in [HIP_ROLL, HIP_PITCH, KNEE].into_iter().enumerate() {
                    torques[j] = config.leg_kp[k] * (desired[j] - q[j]) - config.leg_kd[k] * qd[j];
                }
            }
        }
        for (m, torque) in motors.iter().zip(torques) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_ramp_steps_every_period_up_to_its_maximum() {
        let schedule = CommandSchedule {
            initial: Command {
                heading_velocity: 0.1,
                ..Command::default()
            },
            velocity_step: 0.1,
            velocity_period: 5.0,
            velocity_max: 0.3,
            ..CommandSchedule::default()
        };
        let speeds: Vec<f64> = [0.0, 4.99, 5.0, 10.0, 20.0]
            .iter()
            .map(|&t| schedule.at(t).heading_velocity)
            .collect();
        let expected = [0.1, 0.1, 0.2, 0.3, 0.3];
        for (s, e) in speeds.iter().zip(expected) {
            assert!((s - e).abs() < 1e-12, "{speeds:?}");
        }
    }

    #[test]
    fn quasi_static_yaw_is_continuous_and_bounded() {
        let schedule = CommandSchedule {
            yaw_amplitude: 0.5,
            yaw_period: 5.0,
            seed: 3,
            ..CommandSchedule::default()
        };
        let mut previous = schedule.at(0.0).heading_yaw;
        for i in 1..=15_000 {
            let yaw = schedule.at(i as f64 * 1e-3).heading_yaw;
            assert!(
                yaw.abs() <= 0.5 && (yaw - previous).abs() < 1e-3,
                "t = {} ms",
                i
            );
            previous = yaw;
        }
    }

    #[test]
    fn heading_to_base_undoes_the_base_tilt() {
        let (roll, pitch) = (0.2, -0.3);
        let v = [0.3, -0.1, -1.0];
        let b = heading_to_base(roll, pitch, &v);
        // Back to the heading frame: Ry(pitch) Rx(roll) b.
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let u = [b[0], cr * b[1] - sr * b[2], sr * b[1] + cr * b[2]];
        let w = [cp * u[0] + sp * u[2], u[1], -sp * u[0] + cp * u[2]];
        for (a, e) in w.iter().zip(v) {
            assert!((a - e).abs() < 1e-12, "{w:?}");
        }
    }

    #[test]
    fn angles_wrap_into_minus_pi_to_pi() {
        for (a, e) in [
            (0.1, 0.1),
            (7.0, 7.0 - std::f64::consts::TAU),
            (-4.0, -4.0 + std::f64::consts::TAU),
        ] {
            assert!((wrap_angle(a) - e).abs() < 1e-12);
        }
    }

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
        let options = EpisodeOptions {
            torque_limit_scale: 1.5,
            ..EpisodeOptions::default()
        };
        assert!(options
            .validate()
            .unwrap_err()
            .to_string()
            .contains("torque_limit_scale"));
    }
}
