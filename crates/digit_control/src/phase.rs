//! The phase machine: stance or flight, from the simulator's state.
//!
//! Touchdown when a shin spring compresses past `touchdown_deflection`;
//! liftoff when the base is back at its touchdown height, rising, and both
//! shin springs are unloaded. Neither counts before `min_phase_time` in the
//! current phase. A touchdown closes the last hop (its mean velocity) and
//! plans the next one ([`crate::reference`]); the start of an episode is a
//! touchdown too.

use crate::config::ControllerConfig;
use crate::frames::{to_heading, Base};
use crate::kinematics::LegKinematics;
use crate::layout::{RobotLayout, LEG_SIGN, SHIN};
use crate::reference;
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};

/// Stance or flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Stance,
    Flight,
}

/// A touchdown: closes the last hop (unless `first`, the start of an
/// episode) and plans the next one from the state.
pub(crate) fn touchdown(
    config: &ControllerConfig,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
    feet: &[[f64; 3]; 2],
    first: bool,
) {
    if !first {
        let hop_time = sim.time - sim.touchdown_time;
        let x = sim.base_in_hop_frame(base)[0];
        if hop_time > 0.0 {
            sim.hop_velocity = (x - sim.touchdown_base_x) / hop_time;
        }
        sim.touchdowns += 1;
    }
    let command = sim.schedule.at(sim.time - sim.schedule_start);
    sim.origin = reference::midpoint(feet);
    sim.origin_yaw = base.yaw;
    sim.touchdown_time = sim.time;
    sim.phase = Phase::Stance;
    sim.phase_start = sim.time;
    let relative = sim.base_in_hop_frame(base);
    sim.touchdown_base_x = relative[0];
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

/// The larger compression (rad) of the two shin springs: the deflection
/// toward loading (negative shin angle in the left leg's convention). After
/// liftoff a spring swings past its rest angle the other way, which is not
/// a load.
fn shin_compression(layout: &RobotLayout, sim: &Simulation) -> f64 {
    (0..2)
        .map(|leg| -LEG_SIGN[leg] * sim.qpos[layout.legs[leg].qpos[SHIN]])
        .fold(f64::NEG_INFINITY, f64::max)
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
    if in_phase < config.min_phase_time {
        return;
    }
    match sim.phase {
        Phase::Stance => {
            let height = sim.base_in_hop_frame(base)[2];
            let unloaded = shin_compression(layout, sim) < config.touchdown_deflection;
            if height >= sim.touchdown_height && base.velocity[2] > 0.0 && unloaded {
                sim.phase = Phase::Flight;
                sim.phase_start = sim.time;
                sim.stance_duration = in_phase;
                let feet = sim.feet_world(legs, layout, base);
                for (leg, foot) in feet.iter().enumerate() {
                    let d: [f64; 3] = std::array::from_fn(|i| foot[i] - base.position[i]);
                    sim.liftoff_foot_x[leg] = to_heading(base.yaw, &d)[0];
                }
            }
        }
        Phase::Flight => {
            if shin_compression(layout, sim) > config.touchdown_deflection {
                let feet = sim.feet_world(legs, layout, base);
                touchdown(config, layout, sim, base, &feet, false);
            }
        }
    }
}
