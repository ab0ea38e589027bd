//! Task-space SLIP trajectory tracking on Digit, the second baseline of
//! the paper's Table I.
//!
//! - **Stance:** at each touchdown the core's [`slip::hop_reference`] plans a
//!   SLIP hop of the centre of mass relative to the feet's midpoint (from
//!   its position then, the hop's speed and the descent speed of the
//!   desired jump; the hop's speed is the measured one moved toward the
//!   command by at most `speed_step`); the legs track it in task space, the force
//!   `m (a_ref + K_p e + K_d ė) + m g` made through the leg Jacobians
//!   ([`crate::baseline`]), with the same torso, roll and ankle regulation
//!   as the Raibert baseline ([`BalanceConfig`]).
//! - **Flight:** the feet go to the touchdown angle of the period-one SLIP
//!   gait at the hop's speed, read from a look-up table built from the
//!   core's return map and fixed points ([`TouchdownTable`]), with a speed
//!   correction `k_ẋ (ẋ − ẋ_d)`.

use crate::ankle::AnkleTransmission;
use crate::baseline::{self, BalanceConfig, ComState};
use crate::config::ControllerConfig;
use crate::config::{within, MAX_JUMP_HEIGHT};
use crate::frames::Base;
use crate::kinematics::LegKinematics;
use crate::layout::RobotLayout;
use crate::phase::Phase;
use crate::simulation::Simulation;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use slip_core::error::{finite, positive, Interrupt, MelpError, Result};
use slip_core::slip::{self, FlightEnd, HopReference, SlipParams, StanceOptions};

/// Integration tolerances of the table's return maps: its angles are then
/// good to about 1e-8 rad, far below what a foot placement can use.
const TABLE_RTOL: f64 = 1e-8;
const TABLE_ATOL: f64 = 1e-10;

/// The SLIP-tracking controller's constants, tuned like the Raibert
/// baseline's ([`crate::raibert::RaibertConfig`]: signs by hand, then a
/// local random search on this law scored on 20–30 s episodes at 0 and
/// 0.1 m/s with flight phases counted from MuJoCo's contacts), with the
/// touchdown of a 10 mrad shin deflection alone. The earlier default
/// touchdown (2 mrad, sole near the ground: the stance starts before the
/// springs have slowed the fall) made that set fall after 4.3 s in place;
/// re-tuned by one gain, `stiffness` 3.66e4 → 4.5e4 N/m (screened: 3e4
/// falls at 0.9 s, 4e4 at 27 s in place, 5e4 keeps hopping but falls at
/// 13 s under the push; `jump_height` 0.04 also hops, drifting more).
/// What they give now (30 s, from the simulator): hops in place at 0 m/s
/// (110 flights, median 0.14 s airborne; +0.05 m/s drift), hops on at
/// 0.1, 0.2 and 0.3 m/s commands reaching 0.085, 0.17 and 0.24 m/s;
/// falls after 20.6 s under a 40 N forward push in every stance. Retune
/// after changing the phase machine. `balance.liftoff_retraction` came
/// later, from a sweep of the phase agreement (`python -m
/// melp.digit.contacts --controller slip`, 15 s at 0–0.3 m/s): a 3 cm lift
/// for 20 ms raised it from 0.953–0.962 to 0.959–0.965 with no false
/// touchdown; 6 cm gave two false touchdowns at 0.3 m/s, 10 cm fell in
/// place. The figures above are from before it (with it: 0.084, 0.17 and
/// 0.25 m/s over the last 10 s of 30).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlipTrackingConfig {
    pub balance: BalanceConfig,
    /// SLIP stiffness (N/m) of the reference and of the look-up table.
    pub stiffness: f64,
    /// Desired apex height above the touchdown height (m).
    pub jump_height: f64,
    /// Leg length (m, centre of mass to the feet at touchdown) of the
    /// look-up table.
    pub leg_length: f64,
    /// Tracking gains on the position (1/s²) and velocity (1/s) errors,
    /// x (heading), y (lateral), z.
    pub position_gains: [f64; 3],
    pub velocity_gains: [f64; 3],
    /// Speeds (m/s) of the look-up table: 0 to `table_speed` in steps of
    /// `table_step` (negative speeds by symmetry, held beyond the ends).
    pub table_speed: f64,
    pub table_step: f64,
    /// Largest change (m/s) per hop of the speed a hop is planned for,
    /// from the centre of mass's speed at touchdown toward the command.
    pub speed_step: f64,
}

impl Default for SlipTrackingConfig {
    fn default() -> Self {
        Self {
            balance: BalanceConfig {
                pitch_reference: 0.0504,
                hip_pitch_gains: [400.0, 72.7],
                roll_gains: [386.0, 31.7],
                ankle_pitch_gains: [-0.921, -0.0971],
                toe_gains: [400.0, 4.0],
                foot_offset: [0.0, 0.109, -1.04],
                speed_gains: [0.115, 0.12],
                liftoff_retraction: [0.03, 0.02],
            },
            stiffness: 4.5e4,
            jump_height: 0.0288,
            leg_length: 1.0,
            position_gains: [131.0, 46.1, 280.0],
            velocity_gains: [17.2, 9.18, 32.3],
            table_speed: 0.8,
            table_step: 0.1,
            speed_step: 0.1,
        }
    }
}

impl SlipTrackingConfig {
    pub(crate) fn validate(&self) -> Result<()> {
        self.balance.validate("slip_tracking.balance")?;
        for v in [
            self.stiffness,
            self.jump_height,
            self.leg_length,
            self.table_speed,
            self.table_step,
            self.speed_step,
        ] {
            positive("slip_tracking", v)?;
        }
        within(
            "slip_tracking.jump_height",
            self.jump_height,
            0.0,
            MAX_JUMP_HEIGHT,
        )?;
        within(
            "slip_tracking.table_speed",
            self.table_speed,
            0.0,
            MAX_TABLE_SPEED,
        )?;
        let rows = self.table_speed / self.table_step;
        if rows.round() + 1.0 > MAX_TABLE_ROWS as f64 {
            return Err(MelpError::Invalid {
                name: "slip_tracking.table_step",
                message: format!(
                    "the touchdown table would have {rows:.0} rows, at most {MAX_TABLE_ROWS}"
                ),
            });
        }
        finite("slip_tracking.position_gains", &self.position_gains)?;
        finite("slip_tracking.velocity_gains", &self.velocity_gains)
    }
}

/// Fastest speed (m/s) of the touchdown table: well past the robot's.
pub const MAX_TABLE_SPEED: f64 = 5.0;
/// Most rows of the touchdown table (each a few hundred SLIP return maps,
/// computed once when the controller is built).
pub const MAX_TABLE_ROWS: usize = 101;

/// Touchdown angles (rad, from the vertical, positive with the centre of
/// mass ahead of the foot) of the period-one SLIP gaits over a grid of
/// speeds: at each speed, the fixed point of the apex return map nearest
/// to the vertical ([`slip::fixed_points`]), at the apex
/// `leg_length + jump_height`.
#[derive(Debug, Clone, PartialEq)]
pub struct TouchdownTable {
    step: f64,
    /// Angle at speeds `0, step, 2 step, ...`.
    angles: Vec<f64>,
}

impl TouchdownTable {
    /// The table of `config` for a robot of `mass` (kg) under `gravity`.
    pub fn new(config: &SlipTrackingConfig, mass: f64, gravity: f64) -> Result<Self> {
        config.validate()?;
        let params = SlipParams::new(mass, config.leg_length, config.stiffness, gravity)?;
        let apex = config.leg_length + config.jump_height;
        let count = (config.table_speed / config.table_step).round() as usize + 1;
        let options = StanceOptions::with_tolerances(TABLE_RTOL, TABLE_ATOL);
        let angles = (0..count)
            .into_par_iter()
            .map(|i| {
                let speed = i as f64 * config.table_step;
                let roots =
                    slip::fixed_points(&params, speed, apex, &options, &Interrupt::default())?;
                roots
                    .into_iter()
                    .min_by(|a, b| a.abs().total_cmp(&b.abs()))
                    .ok_or_else(|| MelpError::Invalid {
                        name: "slip_tracking",
                        message: format!("no period-one SLIP gait at {speed} m/s"),
                    })
            })
            .collect::<Result<Vec<f64>>>()?;
        Ok(Self {
            step: config.table_step,
            angles,
        })
    }

    /// The touchdown angle (rad) at `speed` (m/s): linear between the
    /// grid's speeds, odd in the speed, held beyond the last one.
    pub fn angle(&self, speed: f64) -> f64 {
        let position = (speed.abs() / self.step).min((self.angles.len() - 1) as f64);
        let i = (position.floor() as usize).min(self.angles.len().saturating_sub(2));
        let w = position - i as f64;
        let angle = if self.angles.len() == 1 {
            self.angles[0]
        } else {
            self.angles[i] + w * (self.angles[i + 1] - self.angles[i])
        };
        angle * speed.signum()
    }
}

/// The leg torques of both legs (joint side, each leg's convention).
pub(crate) fn torques(
    config: &ControllerConfig,
    table: &TouchdownTable,
    legs: &LegKinematics,
    ankle: &AnkleTransmission,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
) -> [[f64; 6]; 2] {
    let gains = &config.slip_tracking;
    let com = baseline::com_state(layout, sim, base);
    let command = sim.command;
    if baseline::new_hop(sim, &com) {
        let measured = com.velocity[0];
        let step = gains.speed_step;
        sim.hop.speed = measured + (command.heading_velocity - measured).clamp(-step, step);
        sim.hop.reference = Some(plan(
            gains,
            layout,
            &com,
            sim.hop.speed,
            config.reference_dt,
        ));
    }
    match sim.phase {
        Phase::Stance => {
            let tau = sim.time - sim.touchdown_time;
            let reference = sim.hop.reference.as_ref().map_or_else(
                || [0.0, com.position[0], 0.0, 0.0, com.position[2], 0.0, 0.0],
                |r| r.at(tau),
            );
            let (c, v) = (com.position, com.velocity);
            let (kp, kd) = (gains.position_gains, gains.velocity_gains);
            let m = layout.mass;
            let vy = command.lateral_velocity;
            let force = [
                m * (reference[3] + kp[0] * (reference[1] - c[0]) + kd[0] * (reference[2] - v[0])),
                m * (kp[1] * (vy * tau - c[1]) + kd[1] * (vy - v[1])),
                (m * (reference[6]
                    + layout.gravity
                    + kp[2] * (reference[4] - c[2])
                    + kd[2] * (reference[5] - v[2])))
                    .max(0.0),
            ];
            baseline::stance_torques(
                config,
                &gains.balance,
                legs,
                ankle,
                layout,
                sim,
                base,
                &force,
                0.0,
            )
        }
        Phase::Flight => {
            let v = com.heading_velocity;
            let [kx, ky] = gains.balance.speed_gains;
            let angle = table.angle(sim.hop.speed);
            let placement = [
                -sim.hop.leg_length * angle.sin() + kx * (v[0] - sim.hop.speed),
                0.5 * sim.stance_duration * v[1] + ky * (v[1] - command.lateral_velocity),
            ];
            baseline::flight_torques(
                config,
                &gains.balance,
                legs,
                layout,
                sim,
                base,
                &com,
                placement,
            )
        }
    }
}

/// The SLIP hop of the centre of mass from its touchdown state `com`, at
/// the commanded `speed` and the descent speed of the desired jump,
/// sampled every `dt` seconds; a
/// touchdown the model cannot start from holds the state.
fn plan(
    gains: &SlipTrackingConfig,
    layout: &RobotLayout,
    com: &ComState,
    speed: f64,
    dt: f64,
) -> HopReference {
    let p = com.position;
    let state = [
        p[0],
        speed,
        p[2],
        -(2.0 * layout.gravity * gains.jump_height).sqrt(),
    ];
    let leg_length = p[0].hypot(p[2]);
    SlipParams::new(layout.mass, leg_length, gains.stiffness, layout.gravity)
        .and_then(|params| {
            slip::hop_reference(
                &params,
                &state,
                dt,
                FlightEnd::TouchdownHeight,
                &StanceOptions::default(),
            )
        })
        .unwrap_or_else(|_| {
            HopReference::unfinished(
                dt,
                vec![[0.0, p[0], 0.0, 0.0, p[2], 0.0, 0.0]],
                Some(slip::Failure::IntegrationFailed),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MASS: f64 = 47.9;
    const GRAVITY: f64 = 9.81;

    fn table() -> TouchdownTable {
        TouchdownTable::new(&SlipTrackingConfig::default(), MASS, GRAVITY).unwrap()
    }

    #[test]
    fn touchdown_angle_is_vertical_at_rest_odd_in_speed_and_leans_back_forward() {
        let table = table();
        assert!(table.angle(0.0).abs() < 1e-9);
        for speed in [0.05, 0.12, 0.3, 0.55] {
            let forward = table.angle(speed);
            assert!(forward < 0.0, "{speed} m/s: {forward}");
            assert_eq!(table.angle(-speed), -forward);
        }
        assert!(table.angle(0.3) < table.angle(0.1));
    }

    #[test]
    fn table_angles_are_period_one_gaits_of_the_return_map() {
        let config = SlipTrackingConfig::default();
        let params = SlipParams::new(MASS, config.leg_length, config.stiffness, GRAVITY).unwrap();
        let table = table();
        // On the grid the angles are fixed points; between, nearly.
        for (speed, tolerance) in [(0.1, 1e-6), (0.3, 1e-6), (0.5, 1e-6), (0.25, 1e-3)] {
            let apex = slip::Apex {
                speed,
                height: config.leg_length + config.jump_height,
            };
            let next = slip::return_map(
                &params,
                &apex,
                table.angle(speed),
                &StanceOptions::default(),
            )
            .unwrap()
            .unwrap();
            assert!(
                (next.speed - speed).abs() < tolerance,
                "{speed}: {}",
                next.speed
            );
        }
    }

    #[test]
    fn angle_is_linear_between_grid_speeds_and_held_beyond_the_last() {
        let table = table();
        let (a, b) = (table.angle(0.1), table.angle(0.2));
        assert!((table.angle(0.15) - 0.5 * (a + b)).abs() < 1e-12);
        assert_eq!(table.angle(5.0), table.angle(0.8));
    }

    #[test]
    fn bad_tracking_constants_name_the_law() {
        let config = SlipTrackingConfig {
            stiffness: -1.0,
            ..SlipTrackingConfig::default()
        };
        let error = TouchdownTable::new(&config, MASS, GRAVITY).unwrap_err();
        assert!(error.to_string().contains("slip_tracking"), "{error}");
    }
}
