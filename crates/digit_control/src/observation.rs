//! What the controller reports after each control period: the observation
//! of eq. (4) (attitude, tracking errors of the SLIP reference and of the
//! command, nominal foot placement, bias), with the reward and termination
//! of the task ([`crate::task`]), as a [`StepReport`].

use crate::config::ControllerConfig;
use crate::frames::{to_heading, wrap_angle, Base};
use crate::phase::Phase;
use crate::reference::slip_point;
use crate::simulation::Simulation;
use crate::spaces::N_OBS;
use crate::task::{self, Command};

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

/// The observation of eq. (4), the reward of eq. (13) (zero unless
/// `rewarded`) and the termination of `sim` with this `base`; stores the
/// observation and the termination in `sim`.
pub(crate) fn observe(
    config: &ControllerConfig,
    sim: &mut Simulation,
    base: &Base,
    rewarded: bool,
) -> StepReport {
    let command = sim.schedule.at(sim.time - sim.schedule_start);
    let tau = sim.time - sim.touchdown_time;
    let reference = sim.reference.at(tau);
    let (point, point_velocity) = slip_point(config, base);
    let position = sim.in_hop_frame(&point);
    let velocity = to_heading(sim.origin_yaw, &point_velocity);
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
    sim.options
        .add_observation_noise(sim.steps, &mut observation);
    sim.observation = observation;
    let reward = task::reward(
        config,
        base.roll,
        base.pitch,
        yaw_error,
        hop_velocity_error,
        sim.phase == Phase::Flight,
    );
    let base_height = sim.in_hop_frame(&base.position)[2];
    sim.done = task::terminated(config, base.roll, base.pitch, base_height);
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

/// The report of a simulation whose episode has ended: its last
/// observation, zero reward.
pub(crate) fn frozen(sim: &Simulation) -> StepReport {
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
