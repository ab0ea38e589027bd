//! The phase machine: stance or flight, from the simulator's state.
//!
//! Touchdown ([`TouchdownRule`]) when a shin spring compresses past
//! `touchdown_deflection` and, by default, that leg's sole is near the
//! ground: its lowest corner (from the leg's kinematics) less than
//! `touchdown_clearance` above the ground height found at the last
//! touchdown, or its spring has stayed compressed past
//! `sustained_deflection` for `sustained_time` in this flight (a landing on
//! ground higher than the last, a step up). The spring alone cannot tell a
//! landing from a swing: a leg swinging in flight flexes it as much as a
//! landing does, and the first warm start at 0.2 m/s touched down in
//! mid-air 7 times in 11 on the spring alone (`python -m
//! melp.digit.contacts --paper --controller
//! training/digit-trained/initial_policy.json`; the one shipped now: once).
//! Liftoff when the hop's point ([`crate::reference::SlipOrigin`]) is back
//! at its touchdown height, rising, and both shin springs are
//! unloaded (below `liftoff_deflection`): the paper's test, which also
//! keeps a short skip of the feet late in a stance inside that stance
//! rather than starting a new hop. Neither counts before `min_phase_time`
//! in the current phase. The law's flight starts at the liftoff; the feet
//! are reported off the ground (`airborne`) once both soles rise
//! (`airborne_sole_speed`), a few milliseconds later. A touchdown closes
//! the last hop (its mean velocity) and plans the next one
//! ([`crate::reference`]); the start of an episode is a touchdown too.

use crate::config::ControllerConfig;
use crate::frames::{to_heading, Base};
use crate::kinematics::LegKinematics;
use crate::layout::{RobotLayout, LEG_SIGN, SHIN};
use crate::reference::{self, slip_point};
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};

/// Stance or flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Stance,
    Flight,
}

/// Which test marks a touchdown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TouchdownRule {
    /// The paper's (section II.C): a shin spring compressed past
    /// `touchdown_deflection`.
    ShinSpring,
    /// The paper's test on a leg whose sole is near the ground: its lowest
    /// corner less than `touchdown_clearance` above the ground height.
    ShinSpringNearGround,
}

/// A touchdown: closes the last hop (unless `first`, the start of an
/// episode) and plans the next one from the state; `ground_height` (m,
/// world) is the lowest sole corner now.
pub(crate) fn touchdown(
    config: &ControllerConfig,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
    feet: &[[f64; 3]; 2],
    ground_height: f64,
    first: bool,
) {
    let (point, _) = slip_point(config, layout, base);
    if !first {
        let hop_time = sim.time - sim.touchdown_time;
        let x = sim.in_hop_frame(&point)[0];
        if hop_time > 0.0 {
            sim.hop_velocity = (x - sim.touchdown_x) / hop_time;
            sim.update_trim(config);
        }
        sim.touchdowns += 1;
    }
    let command = sim.command;
    sim.origin = reference::midpoint(feet);
    sim.origin_yaw = base.yaw;
    sim.touchdown_time = sim.time;
    sim.phase = Phase::Stance;
    sim.phase_start = sim.time;
    sim.airborne = false;
    sim.ground_height = ground_height;
    let relative = sim.in_hop_frame(&point);
    sim.touchdown_x = relative[0];
    sim.touchdown_height = relative[2];
    sim.reference = reference::plan(
        config,
        layout,
        &relative,
        command.heading_velocity,
        sim.action[13],
    );
    if first {
        sim.stance_duration = if sim.reference.liftoff_time.is_finite() {
            sim.reference.liftoff_time
        } else {
            0.3
        };
    }
}

/// The compression (rad) of each shin spring: its deflection toward
/// loading (negative shin angle in the left leg's convention). After
/// liftoff a spring swings past its rest angle the other way, which is not
/// a load.
fn shin_compressions(layout: &RobotLayout, sim: &Simulation) -> [f64; 2] {
    std::array::from_fn(|leg| -LEG_SIGN[leg] * sim.qpos[layout.legs[leg].qpos[SHIN]])
}

/// Whether a leg with this spring `compression` (rad), its sole's lowest
/// corner `clearance` (m) above the ground and its spring compressed past
/// `sustained_deflection` for `compressed_for` (s) has landed.
fn landed(
    config: &ControllerConfig,
    compression: f64,
    clearance: f64,
    compressed_for: f64,
) -> bool {
    let near_ground = match config.touchdown_rule {
        TouchdownRule::ShinSpring => true,
        TouchdownRule::ShinSpringNearGround => {
            clearance < config.touchdown_clearance
                || compressed_for + 0.5 * config.control_dt >= config.sustained_time
        }
    };
    compression > config.touchdown_deflection && near_ground
}

/// Marks the feet off the ground once every sole rises faster than
/// `airborne_sole_speed` over the last control step, or `airborne_time`
/// after the liftoff (`in_phase`, s); the law's flight started at the
/// liftoff either way.
fn confirm_airborne(
    config: &ControllerConfig,
    legs: &LegKinematics,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
    in_phase: f64,
) {
    let soles = sim.sole_heights(legs, layout, base);
    let rising = (0..2).all(|leg| {
        soles[leg] - sim.sole_heights_before[leg] > config.airborne_sole_speed * config.control_dt
    });
    sim.airborne = rising || in_phase + 0.5 * config.control_dt >= config.airborne_time;
    sim.sole_heights_before = soles;
}

/// Advances the phase of `sim` from its current state (see the module docs).
pub(crate) fn update(
    config: &ControllerConfig,
    legs: &LegKinematics,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
) {
    let in_phase = sim.time - sim.phase_start;
    let compression = shin_compressions(layout, sim);
    if sim.phase == Phase::Flight {
        for (time, &c) in sim.compressed_for.iter_mut().zip(&compression) {
            *time = if c > config.sustained_deflection {
                *time + config.control_dt
            } else {
                0.0
            };
        }
    }
    if sim.phase == Phase::Flight && !sim.airborne {
        confirm_airborne(config, legs, layout, sim, base, in_phase);
    }
    if in_phase < config.min_phase_time {
        return;
    }
    match sim.phase {
        Phase::Stance => {
            let (point, velocity) = slip_point(config, layout, base);
            let height = sim.in_hop_frame(&point)[2];
            let unloaded = compression.iter().all(|&c| c < config.liftoff_deflection);
            if height >= sim.touchdown_height && velocity[2] > 0.0 && unloaded {
                sim.phase = Phase::Flight;
                sim.phase_start = sim.time;
                sim.stance_duration = in_phase;
                sim.compressed_for = [0.0; 2];
                sim.airborne = config.airborne_time <= 0.0;
                sim.sole_heights_before = sim.sole_heights(legs, layout, base);
                let feet = sim.feet_world(legs, layout, base);
                for (leg, foot) in feet.iter().enumerate() {
                    let d: [f64; 3] = std::array::from_fn(|i| foot[i] - base.position[i]);
                    sim.liftoff_foot_x[leg] = to_heading(base.yaw, &d)[0];
                }
            }
        }
        Phase::Flight => {
            let soles = sim.sole_heights(legs, layout, base);
            let clearance = |leg: usize| soles[leg] - sim.ground_height;
            if (0..2).any(|leg| {
                landed(
                    config,
                    compression[leg],
                    clearance(leg),
                    sim.compressed_for[leg],
                )
            }) {
                let (feet, ground) = (sim.feet_world(legs, layout, base), soles[0].min(soles[1]));
                touchdown(config, layout, sim, base, &feet, ground, false);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::Command;
    use crate::testing::{controller, observe1, standing, start, LEFT_QPOS, RIGHT_QPOS};

    /// Control steps of the shortest phase (default configuration).
    const MIN_STEPS: usize = 50;

    /// The standing robot raised by 3 cm and rising at 0.5 m/s: above its
    /// touchdown height, springs unloaded.
    fn rising() -> (Vec<f64>, Vec<f64>) {
        let (mut q, mut v) = standing();
        q[2] += 0.03;
        v[2] = 0.5;
        (q, v)
    }

    /// Steps of `(q, v)` until the phase changes (or `limit`), counted from 1.
    fn steps_until_change(
        c: &mut crate::BatchController,
        q: &[f64],
        v: &[f64],
        from: Phase,
        limit: usize,
    ) -> Option<usize> {
        (1..=limit).find(|_| observe1(c, q, v).phase != from)
    }

    #[test]
    fn liftoff_comes_once_the_stance_is_min_phase_time_old() {
        let mut c = controller(1);
        let (q0, v0) = standing();
        assert_eq!(
            start(&mut c, &[&q0], &[&v0], &[Command::default()])[0].phase,
            Phase::Stance
        );
        let (q, v) = rising();
        let step = steps_until_change(&mut c, &q, &v, Phase::Stance, 200).unwrap();
        assert!((MIN_STEPS..=MIN_STEPS + 1).contains(&step), "{step}");
    }

    #[test]
    fn no_liftoff_while_falling_loaded_or_below_the_touchdown_height() {
        let (falling, loaded, low) = {
            let (q, mut v) = rising();
            v[2] = -0.5;
            let falling = (q, v);
            let (mut q, v) = rising();
            q[LEFT_QPOS + SHIN] = -0.02; // the left spring compressed
            let loaded = (q, v);
            let (mut q, v) = rising();
            q[2] -= 0.04;
            (falling, loaded, (q, v))
        };
        for (name, (q, v)) in [("falling", falling), ("loaded", loaded), ("low", low)] {
            let mut c = controller(1);
            let (q0, v0) = standing();
            start(&mut c, &[&q0], &[&v0], &[Command::default()]);
            assert_eq!(
                steps_until_change(&mut c, &q, &v, Phase::Stance, 200),
                None,
                "{name}"
            );
        }
    }

    #[test]
    fn the_feet_are_airborne_once_the_soles_rise_or_airborne_time_after_the_liftoff() {
        let config = ControllerConfig::default();
        let limit = (config.airborne_time / config.control_dt).round() as usize;
        // Held still after the liftoff the soles do not rise: airborne at the limit.
        let mut c = controller(1);
        let (q0, v0) = standing();
        start(&mut c, &[&q0], &[&v0], &[Command::default()]);
        let (q, v) = rising();
        steps_until_change(&mut c, &q, &v, Phase::Stance, 200).unwrap();
        let held = (1..=200).find(|_| observe1(&mut c, &q, &v).airborne);
        assert_eq!(held, Some(limit));
        // Rising 1 mm a step (1 m/s): airborne at the first step after the liftoff.
        let mut c = controller(1);
        start(&mut c, &[&q0], &[&v0], &[Command::default()]);
        let (mut q, v) = rising();
        steps_until_change(&mut c, &q, &v, Phase::Stance, 200).unwrap();
        q[2] += 1e-3;
        let report = observe1(&mut c, &q, &v);
        assert_eq!((report.phase, report.airborne), (Phase::Flight, true));
        // Never in stance; the paper's (airborne_time 0): at the liftoff.
        let paper = ControllerConfig {
            airborne_time: 0.0,
            ..config
        };
        let mut c = crate::testing::controller_with(paper, 1);
        start(&mut c, &[&q0], &[&v0], &[Command::default()]);
        let (q, v) = rising();
        let reports: Vec<_> = (0..100).map(|_| observe1(&mut c, &q, &v)).collect();
        assert!(reports.iter().any(|r| r.phase == Phase::Flight));
        assert!(reports
            .iter()
            .all(|r| r.airborne == (r.phase == Phase::Flight)));
    }

    #[test]
    fn a_landing_on_a_step_up_is_a_touchdown_once_its_spring_stays_compressed() {
        let mut c = controller(1);
        let (q0, v0) = standing();
        start(&mut c, &[&q0], &[&v0], &[Command::default()]);
        let (q, v) = rising();
        steps_until_change(&mut c, &q, &v, Phase::Stance, 200).unwrap();
        for _ in 0..MIN_STEPS {
            assert_eq!(observe1(&mut c, &q, &v).phase, Phase::Flight);
        }
        // The soles 5 cm above the ground of the last touchdown, the right
        // spring compressed: a landing once it has stayed so 30 ms.
        let (mut on_step, v) = rising();
        on_step[2] += 0.02;
        on_step[RIGHT_QPOS + SHIN] = 0.02;
        let step = steps_until_change(&mut c, &on_step, &v, Phase::Flight, 200);
        let sustained_steps = (ControllerConfig::default().sustained_time / 1e-3).round() as usize;
        assert_eq!(step, Some(sustained_steps));
    }

    #[test]
    fn touchdown_after_flight_closes_the_hop_and_plans_the_next() {
        let mut c = controller(1);
        let (q0, v0) = standing();
        let command = Command {
            heading_velocity: 0.3,
            ..Command::default()
        };
        let first = start(&mut c, &[&q0], &[&v0], &[command]).remove(0);
        let (q, v) = rising();
        let liftoff = steps_until_change(&mut c, &q, &v, Phase::Stance, 200).unwrap();
        // A spring swinging past rest the other way is no load.
        let (mut swing, v) = rising();
        swing[LEFT_QPOS + SHIN] = 0.02;
        assert_eq!(
            steps_until_change(&mut c, &swing, &v, Phase::Flight, 10),
            None
        );
        // The right spring compressed, the base 0.1 m further on: touchdown,
        // but not before the flight is MIN_STEPS old.
        // (back at the standing height: the sole is near the ground)
        let (mut landed, v) = rising();
        landed[0] += 0.1;
        landed[2] -= 0.03;
        landed[RIGHT_QPOS + SHIN] = 0.02; // right-leg convention: positive is loading
        let step = steps_until_change(&mut c, &landed, &v, Phase::Flight, 200).unwrap();
        assert_eq!(step, MIN_STEPS - 10, "counted from liftoff");
        let report = observe1(&mut c, &landed, &v);
        assert_eq!((report.phase, report.touchdowns), (Phase::Stance, 1));
        let hop_time = report.time - 1e-3 - 0.0; // the touchdown came one step earlier
        let expected_velocity = 0.1 / hop_time;
        let hop_velocity_error = report.observation[11];
        assert!(
            (hop_velocity_error - (0.3 - expected_velocity)).abs() < 1e-9,
            "{hop_velocity_error} vs {}",
            0.3 - expected_velocity
        );
        // The new reference starts at the touchdown, from the new base.
        assert!(
            (report.reference[0] - 1e-3).abs() < 1e-12,
            "{:?}",
            report.reference
        );
        assert_ne!(report.reference[1], first.reference[1]);
        assert!(liftoff >= MIN_STEPS);
    }
}

#[cfg(test)]
mod touchdown_tests {
    use super::*;

    fn config(touchdown_rule: TouchdownRule) -> ControllerConfig {
        ControllerConfig {
            touchdown_rule,
            ..ControllerConfig::default()
        }
    }

    #[test]
    fn a_compressed_spring_high_above_the_ground_is_a_swing_not_a_landing() {
        let c = config(TouchdownRule::ShinSpringNearGround);
        let compressed = 10.0 * c.touchdown_deflection;
        assert!(!landed(&c, compressed, 0.05, 0.0), "5 cm up");
        assert!(!landed(&c, compressed, c.touchdown_clearance + 1e-6, 0.0));
        assert!(landed(&c, compressed, c.touchdown_clearance - 1e-6, 0.0));
        assert!(
            landed(&c, compressed, -0.001, 0.0),
            "sole pressed into the ground"
        );
    }

    #[test]
    fn a_spring_compressed_long_enough_lands_above_the_ground_a_step_up() {
        let c = config(TouchdownRule::ShinSpringNearGround);
        let compressed = 10.0 * c.touchdown_deflection;
        let short = c.sustained_time - 2.0 * c.control_dt;
        assert!(!landed(&c, compressed, 0.05, short), "a swing's flex");
        assert!(landed(&c, compressed, 0.05, c.sustained_time), "5 cm up");
        assert!(
            !landed(&c, 0.5 * c.touchdown_deflection, 0.05, c.sustained_time),
            "unloaded now"
        );
    }

    #[test]
    fn a_sole_on_the_ground_lands_only_once_its_spring_compresses() {
        let c = config(TouchdownRule::ShinSpringNearGround);
        assert!(!landed(&c, 0.0, 0.0, 0.0));
        assert!(!landed(&c, 0.5 * c.touchdown_deflection, 0.0, 0.0));
        assert!(
            !landed(&c, -10.0 * c.touchdown_deflection, 0.0, 0.0),
            "extension"
        );
        assert!(landed(&c, 1.5 * c.touchdown_deflection, 0.0, 0.0));
    }

    #[test]
    fn the_papers_rule_takes_any_compression_for_a_landing() {
        let c = config(TouchdownRule::ShinSpring);
        assert!(
            landed(&c, 1.5 * c.touchdown_deflection, 0.5, 0.0),
            "50 cm up"
        );
        assert!(!landed(&c, 0.5 * c.touchdown_deflection, 0.0, 0.0));
    }
}
