//! What the controller reports after each control period: the observation
//! of eq. (4) (attitude, tracking errors of the SLIP reference and of the
//! command, nominal foot placement, bias), with the reward and termination
//! of the task ([`crate::task`]), as a [`StepReport`].

use crate::config::ControllerConfig;
use crate::frames::{to_heading, wrap_angle, Base};
use crate::layout::RobotLayout;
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
    /// The law's phase: its flight starts at the liftoff.
    pub phase: Phase,
    /// The phase machine's estimate that no foot touches the ground: in
    /// flight, once the soles have cleared it (`airborne_sole_speed`).
    pub airborne: bool,
    pub touchdowns: u32,
    /// Base velocity in the world frame (m/s).
    pub base_velocity: [f64; 3],
    /// The SLIP reference row `[t, x, xdot, xddot, z, zdot, zddot]` now.
    pub reference: [f64; 7],
    /// Time since reset (s).
    pub time: f64,
    /// The user's command now (the schedule's; the law follows it
    /// rate-limited by `command_acceleration`).
    pub command: Command,
}

/// The observation of eq. (4), the reward of eq. (13) (zero unless
/// `rewarded`) and the termination of `sim` with this `base`; stores the
/// observation and the termination in `sim`.
pub(crate) fn observe(
    config: &ControllerConfig,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
    rewarded: bool,
) -> StepReport {
    let command = sim.command;
    let tau = sim.time - sim.touchdown_time;
    let reference = sim.reference.at(tau);
    let (point, point_velocity) = slip_point(config, layout, base);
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
    schedule_on_speed(config, command.heading_velocity, &mut observation);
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
        airborne: sim.airborne,
        touchdowns: sim.touchdowns,
        base_velocity: base.velocity,
        reference,
        time: sim.time,
        command: sim.user_command(),
    }
}

/// `observation` scaled by the commanded speed `heading_velocity` (m/s) as
/// `observation_speed_gains` says; with a zero gain an entry keeps its bits.
fn schedule_on_speed(
    config: &ControllerConfig,
    heading_velocity: f64,
    observation: &mut [f64; N_OBS],
) {
    let speed = heading_velocity.abs();
    for (o, &gain) in observation.iter_mut().zip(&config.observation_speed_gains) {
        if gain != 0.0 {
            *o *= (1.0 + gain * speed).max(0.0);
        }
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
        airborne: sim.airborne,
        touchdowns: sim.touchdowns,
        base_velocity: [sim.qvel[0], sim.qvel[1], sim.qvel[2]],
        reference: sim.reference.at(sim.time - sim.touchdown_time),
        time: sim.time,
        command: sim.user_command(),
    }
}

#[cfg(test)]
mod tests {
    use crate::spaces::{N_OBS, OBSERVATION_PARITY};
    use crate::task::{Command, CommandSchedule, EpisodeOptions};
    use crate::testing::{controller, mirrored, observe1, set_attitude, standing, start};

    const TOLERANCE: f64 = 1e-12;

    #[test]
    fn an_upright_robot_on_its_reference_sees_zero_errors_and_earns_the_full_reward() {
        let mut c = controller(1);
        let (q, v) = standing();
        let first = start(&mut c, &[&q], &[&v], &[Command::default()]).remove(0);
        assert_eq!(first.reward, 0.0, "no reward for the reset");
        let o = first.observation;
        // At touchdown the reference starts where the base is, and at rest.
        for (i, value) in o.iter().enumerate().take(12) {
            if i != 10 {
                assert!(value.abs() < TOLERANCE, "observation {i} = {value}");
            }
        }
        // ... but for its vertical velocity: it lands from the jump height.
        let landing = -(2.0 * 9.81 * 0.04_f64).sqrt();
        assert!(
            (o[10] - landing).abs() < TOLERANCE,
            "zdot error {} vs {landing}",
            o[10]
        );
        assert_eq!((o[12], o[13]), (0.0, 1.0));
        let report = observe1(&mut c, &q, &v);
        assert_eq!(report.reward, 4.0, "four kernels at zero error, in stance");
        assert!(!report.terminated);
    }

    #[test]
    fn a_command_acceleration_ramps_the_followed_velocities_and_reports_the_users() {
        let config = crate::config::ControllerConfig {
            command_acceleration: 0.5,
            ..Default::default()
        };
        let dt = config.control_dt;
        let mut c = crate::testing::controller_with(config, 1);
        let (q, v) = standing();
        let command = Command {
            heading_velocity: 0.2,
            lateral_velocity: -0.1,
            heading_yaw: 0.3,
        };
        let first = start(&mut c, &[&q], &[&v], &[command]).remove(0);
        assert_eq!(first.command, command, "reports give the user's command");
        // The commands enter as the lateral velocity error (o[9]) and, before
        // any hop, the hop velocity error (o[11]); the robot stands still.
        let o = first.observation;
        assert!((o[11] - 0.5 * dt).abs() < TOLERANCE, "{}", o[11]);
        assert!((o[9] + 0.5 * dt).abs() < TOLERANCE, "{}", o[9]);
        assert!(
            (o[4] - 0.3).abs() < TOLERANCE,
            "the yaw is followed at once"
        );
        let mut last = first;
        for _ in 0..399 {
            last = observe1(&mut c, &q, &v);
        }
        assert_eq!(last.command, command);
        let o = last.observation;
        assert!(
            (o[11] - 0.2).abs() < TOLERANCE,
            "0.2 m/s by 0.4 s: {}",
            o[11]
        );
        assert!(
            (o[9] + 0.1).abs() < TOLERANCE,
            "-0.1 m/s by 0.2 s: {}",
            o[9]
        );
        let mut unlimited = controller(1);
        let o = start(&mut unlimited, &[&q], &[&v], &[command])
            .remove(0)
            .observation;
        assert_eq!((o[11], o[9]), (0.2, -0.1), "0 follows the command at once");
    }

    #[test]
    fn observation_speed_gains_scale_each_entry_with_the_commanded_speed() {
        let mut gains = [0.0; N_OBS];
        (gains[2], gains[4], gains[13]) = (1.5, -0.5, 2.0);
        let scheduled = crate::config::ControllerConfig {
            observation_speed_gains: gains,
            ..Default::default()
        };
        let (mut q, mut v) = standing();
        set_attitude(&mut q, 0.1, 0.05, 0.0);
        v[3] = 0.4; // a roll rate (rad/s)
        let seen = |config: crate::config::ControllerConfig, heading_velocity: f64| {
            let command = Command {
                heading_velocity,
                lateral_velocity: 0.0,
                heading_yaw: 0.3,
            };
            let mut c = crate::testing::controller_with(config, 1);
            start(&mut c, &[&q], &[&v], &[command])
                .remove(0)
                .observation
        };
        for speed in [0.4, -0.4] {
            let plain = seen(Default::default(), speed);
            let o = seen(scheduled.clone(), speed);
            assert!(plain[2].abs() > 0.1 && plain[4].abs() > 0.1, "{plain:?}");
            for i in 0..N_OBS {
                let factor = 1.0 + gains[i] * 0.4;
                assert!((o[i] - factor * plain[i]).abs() < TOLERANCE, "{i}: {o:?}");
            }
            assert_eq!(o[0], plain[0], "a zero gain keeps the bits");
        }
        assert_eq!(seen(scheduled.clone(), 0.0), seen(Default::default(), 0.0));
        // A factor that would turn negative is held at 0.
        gains[4] = -5.0;
        let o = seen(
            crate::config::ControllerConfig {
                observation_speed_gains: gains,
                ..Default::default()
            },
            0.4,
        );
        assert_eq!(o[4], 0.0);
    }

    #[test]
    fn attitude_yaw_error_and_commands_enter_as_eq_4_says() {
        let mut c = controller(1);
        let (mut q, v) = standing();
        set_attitude(&mut q, 0.2, -0.1, 3.0);
        let command = Command {
            heading_velocity: 0.2,
            lateral_velocity: -0.1,
            heading_yaw: -3.0,
        };
        let o = start(&mut c, &[&q], &[&v], &[command])
            .remove(0)
            .observation;
        assert!(
            (o[0] - 0.2).abs() < TOLERANCE && (o[1] + 0.1).abs() < TOLERANCE,
            "{o:?}"
        );
        let wrapped = -6.0 + std::f64::consts::TAU;
        assert!(
            (o[4] - wrapped).abs() < TOLERANCE,
            "yaw error {} vs {wrapped}",
            o[4]
        );
        assert!(
            (o[9] + 0.1).abs() < TOLERANCE,
            "lateral velocity error {}",
            o[9]
        );
        assert!(
            (o[11] - 0.2).abs() < TOLERANCE,
            "no hop yet: the whole command"
        );
        let report = observe1(&mut c, &q, &v);
        let kernel = |w: f64, u: f64| (-w * u * u).exp();
        let expected =
            kernel(100.0, 0.2) + kernel(100.0, 0.1) + kernel(30.0, wrapped) + kernel(10.0, 0.2);
        assert!(
            (report.reward - expected).abs() < TOLERANCE,
            "{}",
            report.reward
        );
    }

    #[test]
    fn toppling_or_sinking_ends_the_episode() {
        for (roll, drop) in [(0.7, 0.0), (0.0, 0.5)] {
            let mut c = controller(1);
            let (q0, v) = standing();
            start(&mut c, &[&q0], &[&v], &[Command::default()]);
            let mut q = q0.clone();
            set_attitude(&mut q, roll, 0.0, 0.0);
            q[2] -= drop;
            let report = observe1(&mut c, &q, &v);
            assert!(
                report.terminated && !report.diverged,
                "roll {roll}, drop {drop}"
            );
            // Ended: the next report repeats the observation with no reward.
            let after = observe1(&mut c, &q0, &v);
            assert_eq!((after.observation, after.reward), (report.observation, 0.0));
        }
    }

    #[test]
    fn observation_noise_is_seeded_and_spares_the_bias() {
        let observe = |seed: u64| {
            let mut c = controller(1);
            let (q, v) = standing();
            let options = EpisodeOptions {
                obs_noise: 0.1,
                seed,
                ..EpisodeOptions::default()
            };
            let schedule = CommandSchedule::default();
            c.reset(&[0], &q, &v, &[schedule], &[options]).unwrap();
            observe1(&mut c, &q, &v).observation
        };
        let (a, again, b) = (observe(1), observe(1), observe(2));
        assert_eq!(a, again);
        assert_eq!(a[N_OBS - 1], 1.0);
        for i in 0..N_OBS - 1 {
            assert_ne!(a[i], b[i], "observation {i}");
        }
    }

    #[test]
    fn the_mirror_image_of_a_state_is_seen_with_the_observation_parity() {
        let mut c = controller(2);
        let (mut q, mut v) = standing();
        set_attitude(&mut q, 0.05, -0.03, 0.2);
        for (j, value) in q.iter_mut().enumerate().skip(7) {
            *value = 0.01 * ((j * 7 % 11) as f64 - 5.0);
        }
        q[1] = 0.02;
        v.iter_mut()
            .enumerate()
            .for_each(|(j, x)| *x = 0.02 * ((j * 5 % 7) as f64 - 3.0));
        let (mq, mv) = mirrored(&q, &v);
        let command = Command {
            heading_velocity: 0.2,
            lateral_velocity: 0.1,
            heading_yaw: 0.3,
        };
        let mirror_command = Command {
            lateral_velocity: -0.1,
            heading_yaw: -0.3,
            ..command
        };
        let reports = start(&mut c, &[&q, &mq], &[&v, &mv], &[command, mirror_command]);
        let state = ([q, mq].concat(), [v, mv].concat());
        let mut all = vec![reports];
        for _ in 0..5 {
            all.push(c.observe(&state.0, &state.1, &[false, false]).unwrap());
        }
        for (k, r) in all.iter().enumerate() {
            for (i, parity) in OBSERVATION_PARITY.iter().enumerate() {
                let (a, b) = (r[0].observation[i], r[1].observation[i]);
                assert!(
                    (b - parity * a).abs() < 1e-9,
                    "step {k}, observation {i}: {a} vs {b}"
                );
            }
            assert!((r[0].reward - r[1].reward).abs() < 1e-12);
        }
    }
}
