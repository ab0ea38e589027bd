//! The SLIP hop reference planned at each touchdown: from the base's
//! position relative to the feet, the commanded speed and the desired jump
//! height (at most [`MAX_JUMP_HEIGHT`]), a stance of the SLIP model (mass
//! and gravity of the robot, stiffness from the policy's last `stiffness`
//! action) and the flight back to the touchdown height. The reference lives in the hop's heading
//! frame with its origin at the feet's midpoint at touchdown.

use crate::config::{ControllerConfig, MAX_JUMP_HEIGHT};
use crate::layout::RobotLayout;
use slip_core::slip::{self, FlightEnd, HopReference, SlipParams, StanceOptions};

/// The hop to track from a touchdown with the base at `relative` (m, hop
/// frame), the commanded heading speed `speed` (m/s) and the policy's
/// `stiffness` action. A touchdown the SLIP model cannot start from holds
/// the current state.
pub(crate) fn plan(
    config: &ControllerConfig,
    layout: &RobotLayout,
    relative: &[f64; 3],
    speed: f64,
    stiffness_action: f64,
) -> HopReference {
    let jump =
        (config.jump_height[0] + config.jump_height[1] * speed.abs()).clamp(0.0, MAX_JUMP_HEIGHT);
    let stiffness = (config.stiffness_scale * stiffness_action)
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
    planned.unwrap_or_else(|_| {
        let hold = [0.0, state[0], speed, 0.0, state[2], 0.0, 0.0];
        HopReference::unfinished(
            config.reference_dt,
            vec![hold],
            Some(slip::Failure::IntegrationFailed),
        )
    })
}

/// The midpoint of the two soles (the origin of a hop's frame).
pub(crate) fn midpoint(feet: &[[f64; 3]; 2]) -> [f64; 3] {
    std::array::from_fn(|i| 0.5 * (feet[0][i] + feet[1][i]))
}
