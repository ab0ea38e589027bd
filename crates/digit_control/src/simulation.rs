//! The controller's memory of one simulation: its last state, clock, phase,
//! the hop being tracked, the command and perturbations of its episode,
//! and the last action. Also the geometry read from that state: each leg's
//! joints in the left leg's convention, the soles in the world and their
//! height.

use crate::baseline::HopMemory;
use crate::config::ControllerConfig;
use crate::frames::{to_heading, Base};
use crate::kinematics::LegKinematics;
use crate::layout::{RobotLayout, LEG_SIGN};
use crate::phase::Phase;
use crate::spaces::{N_ACT, N_OBS};
use crate::task::{Command, CommandSchedule, EpisodeOptions};
use slip_core::slip::HopReference;

/// The controller's memory of one simulation.
#[derive(Debug, Clone)]
pub(crate) struct Simulation {
    pub(crate) qpos: Vec<f64>,
    pub(crate) qvel: Vec<f64>,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) phase: Phase,
    pub(crate) phase_start: f64,
    pub(crate) done: bool,
    pub(crate) diverged: bool,
    pub(crate) touchdowns: u32,
    pub(crate) schedule: CommandSchedule,
    pub(crate) schedule_start: f64,
    /// The command the law follows at this control step: the schedule's,
    /// rate-limited by `command_acceleration` ([`Simulation::follow_command`]).
    pub(crate) command: Command,
    /// The user's command rate-limited by `command_acceleration`, before
    /// the velocity trim; and the trim (m/s), added to its heading velocity
    /// in `command` (`velocity_trim_gain`).
    pub(crate) untrimmed: Command,
    pub(crate) velocity_trim: f64,
    pub(crate) options: EpisodeOptions,
    /// Multipliers of `torque_scale_p`, `torque_scale_v`, `foot_scale`.
    pub(crate) scale_factors: [f64; 9],
    /// The hop being tracked: its SLIP reference, the world origin (feet
    /// midpoint) and heading of its frame, and when it started.
    pub(crate) reference: HopReference,
    pub(crate) origin: [f64; 3],
    pub(crate) origin_yaw: f64,
    pub(crate) touchdown_time: f64,
    /// Height of the hop's point above the origin at the touchdown (m).
    pub(crate) touchdown_height: f64,
    /// The ground's height (m, world): the lowest sole corner at the last
    /// touchdown.
    pub(crate) ground_height: f64,
    /// x of the hop's point (heading frame of the hop) at the last
    /// touchdown, for the mean hop velocity.
    pub(crate) touchdown_x: f64,
    pub(crate) hop_velocity: f64,
    pub(crate) stance_duration: f64,
    /// Foot x relative to the base (heading frame) at liftoff, per leg.
    pub(crate) liftoff_foot_x: [f64; 2],
    /// How long (s) each shin spring has been compressed past
    /// `sustained_deflection` in this flight.
    pub(crate) compressed_for: [f64; 2],
    /// In flight: whether the feet are known to be off the ground yet
    /// (`airborne_sole_speed`), and the soles' heights (m, world) at the
    /// last control step until they are.
    pub(crate) airborne: bool,
    pub(crate) sole_heights_before: [f64; 2],
    /// The last action (the stiffness is read from it at touchdown).
    pub(crate) action: [f64; N_ACT],
    pub(crate) observation: [f64; N_OBS],
    /// Last inverse-kinematics solution per leg (the next guess).
    pub(crate) ik_guess: [[f64; 4]; 2],
    /// What a baseline law remembers of the hop in progress.
    pub(crate) hop: HopMemory,
}

impl Simulation {
    /// A simulation whose episode has not started (`done`).
    pub(crate) fn idle(config: &ControllerConfig, layout: &RobotLayout) -> Self {
        let reference = HopReference::unfinished(config.reference_dt, vec![[0.0; 7]], None);
        Simulation {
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
            command: Command::default(),
            untrimmed: Command::default(),
            velocity_trim: 0.0,
            options: EpisodeOptions::default(),
            scale_factors: [1.0; 9],
            reference,
            origin: [0.0; 3],
            origin_yaw: 0.0,
            touchdown_time: 0.0,
            touchdown_height: 0.0,
            ground_height: 0.0,
            touchdown_x: 0.0,
            hop_velocity: 0.0,
            stance_duration: 0.0,
            liftoff_foot_x: [0.0; 2],
            compressed_for: [0.0; 2],
            airborne: false,
            sole_heights_before: [0.0; 2],
            action: [0.0; N_ACT],
            observation: [0.0; N_OBS],
            ik_guess: [[0.0; 4]; 2],
            hop: HopMemory::default(),
        }
    }

    /// The user's command now: the schedule's at this time.
    pub(crate) fn user_command(&self) -> Command {
        self.schedule.at(self.time - self.schedule_start)
    }

    /// Moves the followed `command` one control step toward the user's:
    /// the heading and lateral velocities by at most `command_acceleration
    /// × control_dt` (at once when that is 0), the heading yaw at once;
    /// then adds the velocity trim to its heading velocity.
    pub(crate) fn follow_command(&mut self, config: &ControllerConfig) {
        let target = self.user_command();
        let limit = config.command_acceleration * config.control_dt;
        let toward = |from: f64, to: f64| from + (to - from).clamp(-limit, limit);
        self.untrimmed = if limit == 0.0 {
            target
        } else {
            Command {
                heading_velocity: toward(self.untrimmed.heading_velocity, target.heading_velocity),
                lateral_velocity: toward(self.untrimmed.lateral_velocity, target.lateral_velocity),
                heading_yaw: target.heading_yaw,
            }
        };
        self.apply_trim();
    }

    /// `command`: the untrimmed command, its heading velocity plus the trim
    /// held within `±|v|` (so also while `v` ramps down toward a lower
    /// command); the same bits without a trim.
    fn apply_trim(&mut self) {
        self.command = self.untrimmed;
        let speed = self.untrimmed.heading_velocity.abs();
        let trim = self.velocity_trim.clamp(-speed, speed);
        if trim != 0.0 {
            self.command.heading_velocity += trim;
        }
    }

    /// At a touchdown that closes a hop of mean heading velocity
    /// `hop_velocity`: the trim's integral step (`velocity_trim_gain`),
    /// applied to `command` at once.
    pub(crate) fn update_trim(&mut self, config: &ControllerConfig) {
        // Conditional integration: not while the command is still ramping.
        if config.velocity_trim_gain == 0.0 || self.untrimmed != self.user_command() {
            return;
        }
        let followed = self.untrimmed.heading_velocity;
        let error = followed - self.hop_velocity;
        let [lowest, highest] = config.velocity_trim_limits;
        // The integral itself is held within ±|v| as well as where it is applied,
        // so it does not wind up beyond what a slow command can use.
        let speed = followed.abs();
        self.velocity_trim = (self.velocity_trim + config.velocity_trim_gain * error)
            .clamp(lowest.max(-speed), highest.min(speed));
        self.apply_trim();
    }

    /// One leg's joint angles `[hip_roll, hip_yaw, hip_pitch, knee, shin,
    /// tarsus, toe_pitch, toe_roll, toe_A, toe_B]` (and rates) in the left
    /// leg's convention.
    pub(crate) fn leg_joints(&self, layout: &RobotLayout, leg: usize) -> ([f64; 10], [f64; 10]) {
        let l = &layout.legs[leg];
        let sign = LEG_SIGN[leg];
        (
            std::array::from_fn(|j| sign * self.qpos[l.qpos[j]]),
            std::array::from_fn(|j| sign * self.qvel[l.dof[j]]),
        )
    }

    /// World positions of both soles.
    pub(crate) fn feet_world(
        &self,
        legs: &LegKinematics,
        layout: &RobotLayout,
        base: &Base,
    ) -> [[f64; 3]; 2] {
        std::array::from_fn(|leg| {
            let (q, _) = self.leg_joints(layout, leg);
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

    /// Height (m, world) of each sole's lowest corner.
    pub(crate) fn sole_heights(
        &self,
        legs: &LegKinematics,
        layout: &RobotLayout,
        base: &Base,
    ) -> [f64; 2] {
        std::array::from_fn(|leg| {
            let (q, _) = self.leg_joints(layout, leg);
            let joints: [f64; 8] = std::array::from_fn(|j| q[j]);
            legs.chain_points(&joints, &layout.sole_corners)
                .iter()
                .map(|p| {
                    let mirrored = [p[0], LEG_SIGN[leg] * p[1], p[2]];
                    base.position[2] + base.to_world(&mirrored)[2]
                })
                .fold(f64::INFINITY, f64::min)
        })
    }

    /// A world point relative to the hop's origin, in the hop's heading frame.
    pub(crate) fn in_hop_frame(&self, point: &[f64; 3]) -> [f64; 3] {
        let d: [f64; 3] = std::array::from_fn(|i| point[i] - self.origin[i]);
        to_heading(self.origin_yaw, &d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::CommandSchedule;

    fn following(heading_velocity: f64, config: &ControllerConfig) -> Simulation {
        let mut sim = Simulation::idle(config, &crate::testing::layout());
        sim.schedule = CommandSchedule::constant(Command {
            heading_velocity,
            lateral_velocity: 0.05,
            heading_yaw: 0.2,
        });
        sim.follow_command(config);
        sim
    }

    fn trimmed(gain: f64, limits: [f64; 2]) -> ControllerConfig {
        ControllerConfig {
            velocity_trim_gain: gain,
            velocity_trim_limits: limits,
            ..ControllerConfig::default()
        }
    }

    #[test]
    fn the_velocity_trim_integrates_each_hops_error_within_its_limits() {
        let config = trimmed(0.25, [-0.1, 0.08]);
        let mut sim = following(0.3, &config);
        sim.hop_velocity = 0.38; // 0.08 m/s too fast: the trim slows the law by 0.02
        sim.update_trim(&config);
        assert!((sim.velocity_trim + 0.02).abs() < 1e-15);
        assert!((sim.command.heading_velocity - 0.28).abs() < 1e-15);
        assert_eq!(
            (sim.command.lateral_velocity, sim.command.heading_yaw),
            (0.05, 0.2),
            "only the heading velocity is trimmed"
        );
        sim.follow_command(&config);
        assert!((sim.command.heading_velocity - 0.28).abs() < 1e-15, "held");
        for _ in 0..100 {
            sim.update_trim(&config);
        }
        assert_eq!(sim.velocity_trim, -0.1, "the lowest trim");
        sim.hop_velocity = 0.0;
        for _ in 0..100 {
            sim.update_trim(&config);
        }
        assert_eq!(sim.velocity_trim, 0.08, "the highest trim");
    }

    #[test]
    fn the_trim_never_reverses_the_command_nor_moves_it_from_zero() {
        let config = trimmed(1.0, [-0.3, 0.3]);
        let mut sim = following(0.05, &config);
        sim.hop_velocity = 0.3;
        sim.update_trim(&config);
        assert_eq!(sim.command.heading_velocity, 0.0, "held at -|v|");
        let mut sim = following(-0.05, &config);
        sim.hop_velocity = -0.3;
        sim.update_trim(&config);
        assert_eq!(sim.command.heading_velocity, 0.0);
        let mut sim = following(0.0, &config);
        sim.hop_velocity = 0.2;
        sim.update_trim(&config);
        assert_eq!(
            (sim.velocity_trim, sim.command.heading_velocity),
            (0.0, 0.0)
        );
    }

    #[test]
    fn a_command_ramping_down_never_turns_the_trimmed_command_around() {
        let config = ControllerConfig {
            command_acceleration: 0.5,
            ..trimmed(1.0, [-0.1, 0.1])
        };
        let mut sim = following(0.0, &config);
        sim.schedule.initial.heading_velocity = 0.3;
        sim.untrimmed = sim.user_command(); // the ramp is over
        sim.hop_velocity = 0.4; // 0.1 m/s too fast
        sim.update_trim(&config);
        assert!((sim.command.heading_velocity - 0.2).abs() < 1e-15);
        sim.schedule.initial.heading_velocity = 0.0; // told to stop: v ramps down
        for _ in 0..1000 {
            sim.follow_command(&config);
            let v = sim.untrimmed.heading_velocity;
            assert!((0.0..=v).contains(&sim.command.heading_velocity), "{v}");
        }
        assert_eq!(sim.command.heading_velocity, 0.0);
        assert_eq!(sim.velocity_trim, -0.1, "kept until the next hop");
    }

    #[test]
    fn no_gain_or_a_ramping_command_leaves_the_command_as_followed() {
        let plain = ControllerConfig::default();
        let mut sim = following(-0.0, &plain);
        sim.hop_velocity = 0.2;
        sim.update_trim(&plain);
        assert!(
            sim.command.heading_velocity.is_sign_negative(),
            "the same bits"
        );
        let ramped = ControllerConfig {
            command_acceleration: 0.1,
            ..trimmed(0.5, [-0.1, 0.1])
        };
        let mut sim = following(0.3, &ramped);
        assert!(sim.untrimmed.heading_velocity < 0.3);
        sim.hop_velocity = 1.0;
        sim.update_trim(&ramped);
        assert_eq!(
            sim.velocity_trim, 0.0,
            "not integrated while the command ramps"
        );
    }

    #[test]
    fn bad_trim_options_are_refused_by_name() {
        for (gain, limits) in [
            (-0.1, [-0.1, 0.1]),
            (1.5, [-0.1, 0.1]),
            (f64::NAN, [-0.1, 0.1]),
            (0.1, [0.05, 0.1]),
            (0.1, [-0.1, -0.05]),
            (0.1, [-0.5, 0.1]),
            (0.1, [-0.1, f64::INFINITY]),
        ] {
            let error = trimmed(gain, limits).validate().unwrap_err().to_string();
            assert!(error.contains("velocity_trim"), "{error}");
        }
    }
}
