//! The task the controller is asked to do and how it is scored: the user's
//! [`Command`] and how it evolves over an episode ([`CommandSchedule`], the
//! paper's curricula), the per-episode perturbations ([`EpisodeOptions`]:
//! observation noise, randomised scale factors, weakened motors), the
//! reward of eq. (13) and the termination.

use crate::config::{within, ControllerConfig, RewardForm};
use crate::spaces::N_OBS;
use serde::{Deserialize, Serialize};
use slip_core::ars::{gaussian, uniform};
use slip_core::error::{finite, positive, MelpError, Result};

/// Largest commanded speed (m/s), heading or lateral, ramped or not.
pub const MAX_COMMAND_SPEED: f64 = 10.0;
/// Largest observation noise (standard deviation, observation units).
pub const MAX_OBS_NOISE: f64 = 1.0;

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
    /// Steady turn: the heading yaw moves linearly by `yaw_turn` (rad) over
    /// the first `yaw_turn_time` seconds, then holds (no turn when
    /// `yaw_turn` is 0). Adds to the wandering above.
    pub yaw_turn: f64,
    pub yaw_turn_time: f64,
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

    /// Finite numbers, positive periods where they are used.
    pub fn validate(&self) -> Result<()> {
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
                self.yaw_turn,
                self.yaw_turn_time,
            ],
        )?;
        for (name, v) in [
            ("command.heading_velocity", c.heading_velocity),
            ("command.lateral_velocity", c.lateral_velocity),
            ("velocity_max", self.velocity_max),
        ] {
            within(name, v, -MAX_COMMAND_SPEED, MAX_COMMAND_SPEED)?;
        }
        if self.velocity_step != 0.0 {
            positive("velocity_period", self.velocity_period)?;
        }
        if self.yaw_amplitude != 0.0 {
            positive("yaw_period", self.yaw_period)?;
        }
        if self.yaw_turn != 0.0 {
            positive("yaw_turn_time", self.yaw_turn_time)?;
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
        if self.yaw_turn != 0.0 {
            command.heading_yaw += self.yaw_turn * (t / self.yaw_turn_time).clamp(0.0, 1.0);
        }
        command
    }
}

/// Per-episode perturbations (the paper's robustness training).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeOptions {
    /// Standard deviation of the Gaussian noise added to every observation
    /// but the bias (in the observation's units), in `[0, MAX_OBS_NOISE]`.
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
    /// Every field in its domain; the error names the first one that is not.
    pub fn validate(&self) -> Result<()> {
        within("obs_noise", self.obs_noise, 0.0, MAX_OBS_NOISE)?;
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

    /// The episode's multipliers of `torque_scale_p`, `torque_scale_v` and
    /// `foot_scale` (in that order), uniform in `[1 - r, 1 + r]`.
    pub fn scale_factors(&self) -> [f64; 9] {
        let r = self.randomize_scales;
        std::array::from_fn(|j| 1.0 + r * (2.0 * uniform(self.seed, u64::MAX, j as u64, 0) - 1.0))
    }

    /// Adds the noise of control step `step` to every observation but the
    /// bias.
    pub fn add_observation_noise(&self, step: u64, observation: &mut [f64; N_OBS]) {
        let noise = self.obs_noise;
        if noise > 0.0 {
            for (j, o) in observation.iter_mut().take(N_OBS - 1).enumerate() {
                *o += noise * gaussian(self.seed, step, 1 + j as u64, 0xab5);
            }
        }
    }
}

/// The reward of eq. (13): Gaussian kernels of roll, pitch, yaw error and
/// hop velocity error (rad, rad, rad, m/s), combined as `reward_form` says
/// (the paper's: their sum), plus the flight bonus.
pub fn reward(
    config: &ControllerConfig,
    roll: f64,
    pitch: f64,
    yaw_error: f64,
    hop_velocity_error: f64,
    in_flight: bool,
) -> f64 {
    let w = &config.reward_weights;
    let flight = if in_flight { config.flight_reward } else { 0.0 };
    let attitude = kernel(w[0], roll) + kernel(w[1], pitch) + kernel(w[2], yaw_error);
    let velocity = kernel(w[3], hop_velocity_error);
    let tracking = match config.reward_form {
        RewardForm::Sum => attitude + velocity,
        RewardForm::VelocityGated => velocity * (1.0 + attitude),
    };
    tracking + flight
}

/// The episode ends when |roll| or |pitch| exceed `max_tilt` (rad) or the
/// base is below `min_height` (m, `height` above the hop's origin).
pub fn terminated(config: &ControllerConfig, roll: f64, pitch: f64, height: f64) -> bool {
    let toppled = roll.abs() > config.max_tilt || pitch.abs() > config.max_tilt;
    let fallen = height < config.min_height;
    toppled || fallen
}

fn kernel(weight: f64, u: f64) -> f64 {
    (-weight * u * u).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_gated_reward_pays_the_attitude_only_as_far_as_the_velocity_tracks() {
        let sum = ControllerConfig::default();
        let gated = ControllerConfig {
            reward_form: RewardForm::VelocityGated,
            ..sum.clone()
        };
        let (roll, pitch, yaw) = (0.05, -0.1, 0.2);
        let w = sum.reward_weights;
        let attitude = kernel(w[0], roll) + kernel(w[1], pitch) + kernel(w[2], yaw);
        for velocity_error in [0.0, 0.1, 0.5] {
            let k = kernel(w[3], velocity_error);
            let paper = reward(&sum, roll, pitch, yaw, velocity_error, false);
            assert!((paper - (attitude + k)).abs() < 1e-12);
            let shaped = reward(&gated, roll, pitch, yaw, velocity_error, true);
            assert!((shaped - (k * (1.0 + attitude) + sum.flight_reward)).abs() < 1e-12);
        }
        // Both pay 4 on the reference, and the gated one nothing far off the command.
        assert!((reward(&gated, 0.0, 0.0, 0.0, 0.0, false) - 4.0).abs() < 1e-12);
        assert!(reward(&gated, 0.0, 0.0, 0.0, 2.0, false) < 1e-6);
    }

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
    fn a_turn_moves_the_heading_yaw_linearly_then_holds() {
        let schedule = CommandSchedule {
            initial: Command {
                heading_yaw: 0.1,
                ..Command::default()
            },
            yaw_turn: 1.5,
            yaw_turn_time: 20.0,
            ..CommandSchedule::default()
        };
        let yaw = |t: f64| schedule.at(t).heading_yaw;
        assert_eq!(yaw(0.0), 0.1);
        assert!((yaw(5.0) - (0.1 + 0.375)).abs() < 1e-12);
        assert!((yaw(20.0) - 1.6).abs() < 1e-12);
        assert_eq!(yaw(25.0), yaw(20.0));
        let untimed = CommandSchedule {
            yaw_turn_time: 0.0,
            ..schedule
        };
        assert!(untimed
            .validate()
            .unwrap_err()
            .to_string()
            .contains("yaw_turn_time"));
    }

    #[test]
    fn bad_episode_options_name_the_field() {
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
