//! The SLIP hop reference planned at each touchdown: from the position of
//! the hop's point ([`SlipOrigin`]: the base, or the centre of mass)
//! relative to the feet, the commanded speed and the desired jump
//! height (at most [`MAX_JUMP_HEIGHT`]), a stance of the SLIP model (mass and gravity of the robot,
//! stiffness from the policy's last `stiffness` action) and the flight
//! back to the touchdown height. The reference lives in the hop's heading
//! frame with its origin at the feet's midpoint at touchdown.

use crate::config::{ControllerConfig, MAX_JUMP_HEIGHT};
use crate::frames::Base;
use crate::layout::RobotLayout;
use serde::{Deserialize, Serialize};
use slip_core::slip::{self, FlightEnd, HopReference, SlipParams, StanceOptions};

/// The point of the robot whose hop the SLIP model plans and the policy
/// tracks (its position and velocity relative to the feet).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlipOrigin {
    /// The base origin, as in the paper ("the centre of mass can be
    /// reasonably approximated to be the base frame", section II.A).
    Base,
    /// The centre of mass, taken at the layout's `com_offset` from the
    /// base origin (fixed in the base frame: the legs are light).
    CentreOfMass,
}

/// The hop's point ([`SlipOrigin`]) of a robot with this `base`: its
/// position (m) and velocity (m/s), world frame.
pub(crate) fn slip_point(
    config: &ControllerConfig,
    layout: &RobotLayout,
    base: &Base,
) -> ([f64; 3], [f64; 3]) {
    match config.slip_origin {
        SlipOrigin::Base => (base.position, base.velocity),
        SlipOrigin::CentreOfMass => centre_of_mass(layout, base),
    }
}

/// The robot's centre of mass: the layout's `com_offset` fixed in the base
/// frame (the legs' motion moves it by about a centimetre while hopping).
/// Its position (m) and velocity (m/s, including the base's rotation),
/// world frame.
pub(crate) fn centre_of_mass(layout: &RobotLayout, base: &Base) -> ([f64; 3], [f64; 3]) {
    let r = layout.com_offset;
    let w = base.angular_velocity;
    let spin = [
        w[1] * r[2] - w[2] * r[1],
        w[2] * r[0] - w[0] * r[2],
        w[0] * r[1] - w[1] * r[0],
    ];
    let (offset, drift) = (base.to_world(&r), base.to_world(&spin));
    (
        std::array::from_fn(|i| base.position[i] + offset[i]),
        std::array::from_fn(|i| base.velocity[i] + drift[i]),
    )
}

/// The hop to track from a touchdown with the hop's point at `relative`
/// (m, hop frame), the commanded heading speed `speed` (m/s) and the policy's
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_centre_of_mass_turns_and_moves_with_the_base() {
        let config = ControllerConfig {
            slip_origin: SlipOrigin::CentreOfMass,
            ..ControllerConfig::default()
        };
        let layout = RobotLayout {
            com_offset: [-0.05, 0.0, -0.04],
            ..crate::testing::layout()
        };
        // The base yawed by 90°, spinning at 2 rad/s about its z, moving up.
        let (s, c) = std::f64::consts::FRAC_PI_4.sin_cos();
        let qpos = [1.0, 2.0, 1.0, c, 0.0, 0.0, s];
        let qvel = [0.0, 0.0, 0.5, 0.0, 0.0, 2.0];
        let base = Base::from_state(&qpos, &qvel);
        let (p, v) = slip_point(&config, &layout, &base);
        let expected_p = [1.0, 2.0 - 0.05, 1.0 - 0.04];
        // ω × r in the base frame: (0, 0, 2) × (-0.05, 0, -0.04) = (0, -0.1, 0),
        // the world's +x after the yaw.
        let expected_v = [0.1, 0.0, 0.5];
        for i in 0..3 {
            assert!((p[i] - expected_p[i]).abs() < 1e-12, "{p:?}");
            assert!((v[i] - expected_v[i]).abs() < 1e-12, "{v:?}");
        }
        let base_origin = ControllerConfig::default();
        assert_eq!(base_origin.slip_origin, SlipOrigin::Base);
        assert_eq!(
            slip_point(&base_origin, &layout, &base),
            (base.position, base.velocity)
        );
    }
}
