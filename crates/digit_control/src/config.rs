//! The controller's constants ([`ControllerConfig`]): control period,
//! torque and foot scales, PD gains, SLIP stiffness range, jump height,
//! phase thresholds, reward weights and termination limits.

use crate::phase::TouchdownRule;
use crate::raibert::RaibertConfig;
use crate::reference::SlipOrigin;
use crate::slip_tracking::SlipTrackingConfig;
use crate::spaces::{N_OBS, OBSERVATION_NAMES};
use serde::{Deserialize, Serialize};
use slip_core::error::{finite, positive, MelpError, Result};

/// Longest control period (s): 10 Hz. Longer ones are not a controller of a
/// hopping robot, and would ask the simulator for unbounded work per step.
pub const MAX_CONTROL_DT: f64 = 0.1;
/// Shortest sampling period (s) of the SLIP hop reference. A hop reference
/// holds at most `(5 s of stance + 0.9 s of flight) / reference_dt` samples
/// of 56 bytes (stance: the SLIP's `t_max`; flight: from a jump of
/// [`MAX_JUMP_HEIGHT`]), 3.3 MB at this bound, 0.33 MB at the default 1 ms.
pub const MIN_REFERENCE_DT: f64 = 1e-4;
/// Largest magnitude of either `jump_height` term (m, m per m/s), and the
/// highest jump planned (m).
pub const MAX_JUMP_HEIGHT: f64 = 1.0;

/// Largest `command_acceleration` (m/s²): the fastest command change the
/// law follows is then a step, as with 0.
pub const MAX_COMMAND_ACCELERATION: f64 = 1e3;

/// Largest `flight_foot_lift` (m): 0.3 m, about a third of the leg; higher
/// would ask the leg's inverse kinematics for a crouch it cannot reach.
pub const MAX_FLIGHT_FOOT_LIFT: f64 = 0.3;

/// Largest magnitude of an `observation_speed_gains` entry (s/m): at 10 s/m
/// an observation seen at 0.6 m/s is 7 times the one seen in place.
pub const MAX_OBSERVATION_SPEED_GAIN: f64 = 10.0;

/// Largest magnitude of either `velocity_trim_limits` bound (m/s): the most
/// the followed heading velocity may differ from the user's.
pub const MAX_VELOCITY_TRIM_LIMIT: f64 = 0.3;

/// `Ok(())` when `value` is finite and in `[lo, hi]`.
pub(crate) fn within(name: &'static str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(MelpError::Invalid {
            name,
            message: format!("must be finite and in [{lo}, {hi}], got {value}"),
        })
    }
}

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

/// How the reward ([`crate::task::reward`]) combines the kernels of eq. (13),
/// `k_i = exp(-w_i e_i²)` of roll, pitch, yaw error and hop velocity error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardForm {
    /// The paper's eq. (13): `k_1 + k_2 + k_3 + k_4`.
    #[default]
    Sum,
    /// Reward shaping, not the paper's: `k_4 (1 + k_1 + k_2 + k_3)` (k_1..k_4
    /// of roll, pitch, yaw error and hop velocity error), at most 4, like the
    /// sum. The attitude earns only as far as the hop velocity tracks the
    /// command: with a large `w_4` (200 s²/m²: k_4 = 0.14 for a hop 0.1 m/s
    /// off the command) a hop in place or away under a heading command earns
    /// little more than a fall. With the sum, ARS on the steps terrain learns
    /// to hop backwards, away from the steps (training/README.md, "Steps").
    /// The flight bonus is added to either.
    VelocityGated,
}

/// What the MELP law's hip-yaw motors aim at in stance. In flight they aim
/// at the policy's heading action (`hip_yaw`, the paper's `q_hy^d`), which
/// turns the legs under the torso. The baselines keep their own heading law
/// (the same target in both phases).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HipYawInStance {
    /// The same target as in flight. The feet on the ground then hold the
    /// torso where it is, and the robot barely turns: the shipped trained
    /// policy keeps its torso within 0.05 rad of its start under heading
    /// commands of up to 0.46 rad.
    #[default]
    Action,
    /// Back to 0: with the feet on the ground the torso turns toward where
    /// the last flight aimed them, by that flight's hip yaw each hop. With
    /// it and the trained policy's `hip_yaw` weight on `yaw_error` set to
    /// −1 rad/rad, the 0 → 90° turn at 0.2 m/s is tracked within 0.037 rad
    /// RMS over 30 s (the torso lagged 0.09 rad at most).
    Neutral,
}

/// How the flight's foot target brings in the placement residual
/// `S_xf' x_f'` of eq. (10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightResidual {
    /// The paper's eq. (10): added whole from the liftoff on, so the
    /// target x steps by `S_xf' x_f'` at the liftoff.
    #[default]
    Stepped,
    /// Swept in with the straight line: the target x goes from the liftoff
    /// position to `S_xf x_f + S_xf' x_f'` over the planned flight time,
    /// so it starts where the foot is instead of a residual away (the
    /// stepped target can drive a toe that is still at a step's riser
    /// into it). Past the planned touchdown it is eq. (10)'s.
    Ramped,
}

/// The controller's constants; the paper leaves most unspecified, so
/// these are this project's documented choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The control law (default: MELP).
    pub law: Law,
    /// Control period (s): observation, policy and PD run at `1 / control_dt`.
    /// At most [`MAX_CONTROL_DT`].
    pub control_dt: f64,
    /// `S^p` of hip roll, hip pitch, knee (N m per unit action), eqs. (6)–(7).
    pub torque_scale_p: [f64; 3],
    /// `S^v` of hip roll, hip pitch, knee (N m per unit action).
    pub torque_scale_v: [f64; 3],
    /// `S_xf`, `S_xf'`, `S_yf` of eqs. (10)–(11) (m per unit action).
    pub foot_scale: [f64; 3],
    /// `Y_f^off`, `Z_f^off` (m), eqs. (11)–(12).
    pub foot_offset: [f64; 2],
    /// Flight: the sole target raised above `Z_f^off` by this height (m) at
    /// mid-flight, `flight_foot_lift · sin²(π t / T)` over the planned
    /// flight time `T` (0 at liftoff and at the planned touchdown, at rest
    /// relative to the base at both), so that the feet clear the ground by
    /// more than the base rises. 0 (the default): the paper's eq. (12), `z`
    /// held at `Z_f^off`. At most [`MAX_FLIGHT_FOOT_LIFT`].
    pub flight_foot_lift: f64,
    /// Flight: how the placement residual enters the foot target
    /// ([`FlightResidual`]; default `stepped`, the paper's eq. (10)).
    pub flight_residual: FlightResidual,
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
    /// The hip-yaw target in stance ([`HipYawInStance`]; default `action`,
    /// the target of flight).
    pub hip_yaw_in_stance: HipYawInStance,
    /// Largest rate (m/s², 0: none) at which the command the law follows
    /// changes its heading and lateral velocities toward the user's: the
    /// law starts each episode from a zero velocity command and reaches
    /// the commanded velocity in `|v| / command_acceleration` seconds. The
    /// heading yaw is followed as commanded. All three laws follow it (the
    /// observation, the SLIP plan, the reward's hop velocity error, the
    /// baselines' speed); reports keep the user's command. 0 (the default)
    /// follows the command as given, the paper's behaviour.
    pub command_acceleration: f64,
    /// Gain scheduling on the commanded speed (s/m, one per observation of
    /// eq. (4), in [`OBSERVATION_NAMES`](crate::spaces::OBSERVATION_NAMES)
    /// order): the policy sees observation `i` times
    /// `max(0, 1 + observation_speed_gains[i] · |v|)`, `v` the heading
    /// velocity the law follows (m/s), after the observation noise. The
    /// policy's weights on it then grow (or shrink) with the commanded speed
    /// and are the policy's own in place: one linear policy, a roll damping
    /// for 0.6 m/s and another for hopping from rest on a slope. 0 (the
    /// default, every entry): the paper's observation. Each entry in
    /// [−[`MAX_OBSERVATION_SPEED_GAIN`], [`MAX_OBSERVATION_SPEED_GAIN`]].
    pub observation_speed_gains: [f64; N_OBS],
    /// Integral action on the heading velocity, per hop (dimensionless, in
    /// [0, 1]): at every touchdown that closes a hop, the trim grows by
    /// `velocity_trim_gain × (v − v_hop)`, `v` the heading velocity the law
    /// follows before the trim and `v_hop` the hop's mean velocity (the
    /// `hop_velocity_error` of eq. (4)), and is then clamped to
    /// `velocity_trim_limits` and to `±|v|`, so the followed velocity keeps
    /// the sign of `v` and is 0 when `v` is. It is not integrated while `v`
    /// still ramps toward the user's command (`command_acceleration`). The
    /// law follows `v` plus the trim (the
    /// observation, the SLIP plan, `observation_speed_gains`), so a policy
    /// that hops faster or slower than it is told converges to the command
    /// over a few hops; reports keep the user's command. Each episode starts
    /// from no trim. 0 (the default): no trim, the paper's law.
    pub velocity_trim_gain: f64,
    /// The lowest and highest trim (m/s): `lowest <= 0 <= highest`, each of
    /// magnitude at most [`MAX_VELOCITY_TRIM_LIMIT`]; `[-0.1, 0]` only ever
    /// slows the law down.
    pub velocity_trim_limits: [f64; 2],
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
    /// 0.52 m/s); each at most [`MAX_JUMP_HEIGHT`] in magnitude, and the
    /// planned jump is clamped to `[0, MAX_JUMP_HEIGHT]`.
    pub jump_height: [f64; 2],
    /// Which test marks a touchdown ([`TouchdownRule`]; the paper's:
    /// `shin_spring`).
    pub touchdown_rule: TouchdownRule,
    /// Shin-spring compression (rad) that marks a touchdown. 2 mrad under
    /// `shin_spring_near_ground`: of 1, 2 and 3 mrad the one with no false
    /// touchdown in the warm start's 15 s episodes at 0, 0.1, 0.2, 0.3 m/s
    /// (1 mrad: one at 0 and at 0.1 m/s; 3 mrad: one at 0.1 m/s, measured
    /// by `melp.digit.contacts`); it fires 3–5 ms (median) after the first
    /// contact. 10 mrad (the value before, kept for `shin_spring`, which
    /// has nothing else to tell a swing from a landing): 7–10 ms.
    pub touchdown_deflection: f64,
    /// Under `shin_spring_near_ground`, the highest (m) a sole's lowest
    /// corner may be above the ground height found at the last touchdown
    /// for its spring to mark a touchdown. 1.5 cm: 1, 1.5 and 2 cm gave
    /// the same phases in the warm start's episodes, 3 cm let a swinging
    /// foot touch down at 0.1 and 0.3 m/s (springs swinging in flight
    /// compress by up to 80 mrad, as much as in a landing). A landing
    /// higher than this above the last (a step up) is recognised by
    /// `sustained_time`.
    pub touchdown_clearance: f64,
    /// Under `shin_spring_near_ground`, a spring compressed past
    /// `sustained_deflection` (rad) for `sustained_time` (s) in flight
    /// marks a landing wherever its sole is: on ground higher than the
    /// last touchdown's (a step up), which the clearance test cannot see.
    /// Without it a landing on a step more than `touchdown_clearance` high
    /// stayed a flight until the robot fell. 10 mrad for 30 ms: in the
    /// 15 s episodes at 0, 0.1, 0.2 and 0.3 m/s on flat ground of the warm
    /// start, both baselines and the trained policy, no spring stayed past
    /// 10 mrad longer than 24 ms with no foot touching (the warm start
    /// falling at 0.3 m/s; the trained policy 9–19 ms, the baselines
    /// 6–9 ms: `python -m melp.digit.contacts`, its last column), and
    /// their phases there are the same with and without it. The warm start
    /// retuned since (`melp.policy.DIGIT_WARM_START`; the one measured here
    /// is `training/digit-trained/initial_policy.json`) reaches 28 ms at
    /// 0.2 m/s, falling, with the same phases with and without it.
    pub sustained_deflection: f64,
    pub sustained_time: f64,
    /// Shin-spring compression (rad) below which both legs count as
    /// unloaded, which a liftoff needs (10 mrad, the touchdown threshold
    /// it shared before). A lower threshold calls liftoff nearer the soles'
    /// last contact, but the gaits then miss liftoffs and stay in stance
    /// in the air (`melp.digit.contacts.agreement_table`, 15 s at 0, 0.1,
    /// 0.2, 0.3 m/s): Raibert's agreement rises from 0.957–0.962 to
    /// 0.963–0.975 at 1.5 mrad but it falls at 0.3 m/s at 1 mrad; SLIP
    /// tracking stops hopping in place within 7.1 s at 3 mrad (stage 3's
    /// trained policy, `training/digit-trained-stage3/iteration-29.json`, at
    /// 1.5 mrad: 0.936 / 0.952 / 0.966 at 0 / 0.1 / 0.2 m/s,
    /// from 0.932 / 0.946 / 0.960, still falling at 0.3 m/s). Nor does
    /// waiting for both soles to clear the ground help (a liftoff test
    /// tried and dropped: 1, 3 or 6 mm above it): the flight controller's
    /// retraction is what lifts the feet: Raibert then fell in every 15 s
    /// episode, SLIP tracking fell or stood still in most. The converse,
    /// calling the liftoff early once both soles are 2 or 4 mm above the
    /// ground (springs unloaded, rising, before the hop's point is back at
    /// its touchdown height), was tried and dropped too: the warm start's
    /// feet leave 5–30 ms before its liftoff, but with it the warm start
    /// fell within 5 s at 0 m/s (its agreement 0.950 from 0.913) and
    /// within 1.2 s at 0.3 m/s; the trained policy (stage 7, it. 120) fell
    /// at 0.3 m/s after 5.1 or 9.4 s instead of 13.0 s, and its agreement
    /// at 0 m/s dropped to 0.941 or 0.960 from 0.962; both baselines were
    /// within 0.002 of their figures.
    pub liftoff_deflection: f64,
    /// After a liftoff the phase machine reports the feet off the ground
    /// (`airborne`) only once every sole's lowest corner rises faster than
    /// `airborne_sole_speed` (m/s, from its kinematics over one control
    /// step), or `airborne_time` (s) after the liftoff at the latest; 0 s
    /// reports it at the liftoff (the paper's, and this project's before).
    /// The law is not touched: its flight starts at the liftoff, whose
    /// retraction is what lifts the feet. They leave 6–8 ms (median) later:
    /// the springs are not quite unloaded (`liftoff_deflection`) and each
    /// sole, its ankle passive in flight, rolls on its front edge before it
    /// clears. A rolling edge stays at the ground (its speed near zero), a
    /// cleared sole rises at 0.1–0.4 m/s within 2 ms, whatever the ground's
    /// height. 0.05 m/s, 20 ms (the retraction time): the phase agreement
    /// (`python -m melp.digit.contacts`, 15 s at 0, 0.1, 0.2, 0.3 m/s) of
    /// Raibert 0.972–0.982 and SLIP tracking 0.977–0.985 (0.957–0.962 and
    /// 0.959–0.965 on the law's phase). In an offline sweep of the rule
    /// over those logs 0.03 m/s gave within 0.002 of it and 0.2 m/s
    /// 0.973–0.977 and 0.970–0.979; the same test on the sole's height
    /// above the last touchdown's ground instead fell from 0.974 to 0.963
    /// between 1.5 and 1 mm (a touchdown's ground reads 1 mm into the
    /// floor).
    pub airborne_sole_speed: f64,
    pub airborne_time: f64,
    /// The point whose SLIP hop is planned and tracked ([`SlipOrigin`];
    /// the paper's: `base`). `centre_of_mass` takes the layout's
    /// [`com_offset`](crate::layout::RobotLayout::com_offset), measured on
    /// the standing model (−4.7 cm in x, −4.5 cm in z of the base). The
    /// default is the base: from the centre of mass the warm start, tuned
    /// from the base, falls within 3 s at 0 and 0.1 m/s (the retuned one,
    /// `melp.policy.DIGIT_WARM_START`, within 2.3–3.2 s at 0–0.3 m/s).
    pub slip_origin: SlipOrigin,
    /// Shortest stance and flight phases (s) before a phase change counts.
    pub min_phase_time: f64,
    /// Sampling period (s) of the SLIP hop reference, in
    /// [[`MIN_REFERENCE_DT`], [`MAX_CONTROL_DT`]] (it bounds the samples of a
    /// hop: a few seconds of hop at most, see [`MAX_JUMP_HEIGHT`]).
    pub reference_dt: f64,
    /// Reward kernel weights `w_1..w_4` (roll, pitch, yaw error, hop
    /// velocity error; 1/rad², 1/rad², 1/rad², s²/m²) and the flight bonus.
    pub reward_weights: [f64; 4],
    pub flight_reward: f64,
    /// How the kernels combine ([`RewardForm`]; the paper's: `sum`).
    pub reward_form: RewardForm,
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
            flight_foot_lift: 0.0,
            flight_residual: FlightResidual::Stepped,
            ankle_offset: [0.0, 0.0],
            leg_kp: [300.0, 300.0, 300.0],
            leg_kd: [8.0, 8.0, 8.0],
            hip_yaw_gains: [100.0, 4.0],
            hip_yaw_in_stance: HipYawInStance::Action,
            command_acceleration: 0.0,
            observation_speed_gains: [0.0; N_OBS],
            velocity_trim_gain: 0.0,
            velocity_trim_limits: [-0.1, 0.1],
            toe_gains: [30.0, 1.0],
            arm_gains: [100.0, 5.0],
            stiffness_scale: 1e4,
            stiffness_bounds: [2e3, 1e5],
            initial_stiffness: 1e4,
            jump_height: [0.04, 0.11 / 0.52],
            touchdown_rule: TouchdownRule::ShinSpringNearGround,
            touchdown_deflection: 0.002,
            touchdown_clearance: 0.015,
            sustained_deflection: 0.01,
            sustained_time: 0.03,
            liftoff_deflection: 0.01,
            airborne_sole_speed: 0.05,
            airborne_time: 0.02,
            slip_origin: SlipOrigin::Base,
            min_phase_time: 0.05,
            reference_dt: 1e-3,
            reward_weights: [100.0, 100.0, 30.0, 10.0],
            flight_reward: 0.2,
            reward_form: RewardForm::Sum,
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
        within("control_dt", self.control_dt, 0.0, MAX_CONTROL_DT)?;
        within(
            "reference_dt",
            self.reference_dt,
            MIN_REFERENCE_DT,
            MAX_CONTROL_DT,
        )?;
        for &h in &self.jump_height {
            within("jump_height", h, -MAX_JUMP_HEIGHT, MAX_JUMP_HEIGHT)?;
        }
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
            ("touchdown_clearance", self.touchdown_clearance),
            ("sustained_deflection", self.sustained_deflection),
            ("sustained_time", self.sustained_time),
            ("liftoff_deflection", self.liftoff_deflection),
            ("min_phase_time", self.min_phase_time),
            ("max_tilt", self.max_tilt),
            ("min_height", self.min_height),
        ] {
            positive(name, v)?;
        }
        finite("airborne_sole_speed", &[self.airborne_sole_speed])?;
        within("airborne_time", self.airborne_time, 0.0, 1.0)?;
        within(
            "flight_foot_lift",
            self.flight_foot_lift,
            0.0,
            MAX_FLIGHT_FOOT_LIFT,
        )?;
        within(
            "command_acceleration",
            self.command_acceleration,
            0.0,
            MAX_COMMAND_ACCELERATION,
        )?;
        within("velocity_trim_gain", self.velocity_trim_gain, 0.0, 1.0)?;
        let [lowest, highest] = self.velocity_trim_limits;
        // NaN and infinities are outside both ranges.
        if !((-MAX_VELOCITY_TRIM_LIMIT..=0.0).contains(&lowest)
            && (0.0..=MAX_VELOCITY_TRIM_LIMIT).contains(&highest))
        {
            return Err(MelpError::Invalid {
                name: "velocity_trim_limits",
                message: format!(
                    "must be [lowest, highest] m/s with -{MAX_VELOCITY_TRIM_LIMIT} <= lowest <= 0 <= highest <= {MAX_VELOCITY_TRIM_LIMIT}, got {:?}",
                    self.velocity_trim_limits
                ),
            });
        }
        let bound = MAX_OBSERVATION_SPEED_GAIN;
        for (&gain, observation) in self.observation_speed_gains.iter().zip(OBSERVATION_NAMES) {
            if !(gain.is_finite() && gain.abs() <= bound) {
                return Err(MelpError::Invalid {
                    name: "observation_speed_gains",
                    message: format!(
                        "the gain on {observation} must be finite and in [-{bound}, {bound}] s/m, got {gain}"
                    ),
                });
            }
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

    #[test]
    fn periods_and_heights_are_bounded() {
        for config in [
            ControllerConfig {
                control_dt: 1e6,
                ..ControllerConfig::default()
            },
            ControllerConfig {
                reference_dt: 1e-5,
                ..ControllerConfig::default()
            },
            ControllerConfig {
                jump_height: [0.04, 1e9],
                ..ControllerConfig::default()
            },
            ControllerConfig {
                observation_speed_gains: [
                    0.0, 0.0, 11.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
                ..ControllerConfig::default()
            },
            ControllerConfig {
                observation_speed_gains: [f64::NAN; N_OBS],
                ..ControllerConfig::default()
            },
        ] {
            assert!(config.validate().is_err(), "{config:?}");
        }
        let error = ControllerConfig {
            control_dt: 1e6,
            ..ControllerConfig::default()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(
            error.contains("control_dt") && error.contains("0.1"),
            "{error}"
        );
        assert!(ControllerConfig::default().validate().is_ok());
    }
}
