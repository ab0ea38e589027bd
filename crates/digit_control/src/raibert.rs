//! Raibert's hopping controller on Digit, the first baseline of the
//! paper's Table I.
//!
//! - **Stance:** the legs act as one virtual spring between the feet's
//!   midpoint and the centre of mass, at rest at its touchdown length, and
//!   the hop height is regulated by the energy of the thrust: at the bottom
//!   of the stance the spring stiffens by the amount that returns the
//!   energy missing to the desired apex (`m g (z_td + h) + ½ m ẋ_d²`). The
//!   force is made by the leg Jacobians ([`crate::baseline`]); the torso
//!   attitude is servoed through the hip torques, the roll by loading one
//!   foot more, the ankles by hand-tuned laws ([`BalanceConfig`]).
//! - **Flight:** the feet go to `x_f = ẋ T_s / 2 + k_ẋ (ẋ − ẋ_d)` ahead of
//!   the centre of mass, and the same laterally, with `T_s` the last stance
//!   duration.

use crate::ankle::AnkleTransmission;
use crate::baseline::{self, BalanceConfig, ComState};
use crate::config::ControllerConfig;
use crate::frames::Base;
use crate::kinematics::LegKinematics;
use crate::layout::RobotLayout;
use crate::phase::Phase;
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};
use slip_core::error::{finite, positive, Result};

/// Raibert's hopping controller's constants.
///
/// How the defaults were tuned (flat ground, this model, the default phase
/// machine): the signs of the attitude, roll and ankle terms and their
/// rough sizes by hand, in a prototype driving MuJoCo directly; a forward
/// torso lean (`pitch_reference`) and stiff ankles were what stopped the
/// torso pitching back in flight. Then a local random search (Gaussian
/// steps of 8–15 % on every gain) on this law, keeping the best score over
/// 20–30 s episodes at 0, 0.1 (and 0.2, 0.3) m/s: time hopping, flight
/// phases from MuJoCo's contacts, drift from the command, with the
/// touchdown of a 10 mrad shin deflection alone; they needed no retuning
/// for the earlier default touchdown (2 mrad, sole near the ground). What
/// they give with it (30 s, from the simulator): hops in place at 0 m/s
/// (95 flights, median 0.16 s airborne; 0.01 m/s drift), survives
/// 0.1–0.3 m/s commands but reaches only 0.01, 0.06 and 0.10 m/s, falls
/// after 1.6 s under a 40 N forward push in every stance. Gains tuned for
/// the phase machine they were tuned with: retune after changing it.
/// `balance.liftoff_retraction` came later, from a sweep of the phase
/// agreement (`python -m melp.digit.contacts --controller raibert`, 15 s at
/// 0–0.3 m/s): a 6 cm lift for 20 ms raised it from 0.947–0.949 to
/// 0.957–0.962 with no false touchdown; 3 cm gave 0.950–0.961 with one
/// per episode, 10 cm for 10 ms fell at 0.1 m/s. The figures above are
/// from before it; with it, `python -m melp.eval --controllers raibert
/// --quick` hops through the 40 N push (was 1.6 s) and last-10-s speeds at
/// 0.1–0.3 m/s are 0.03, 0.07 and 0.09 m/s over 30 s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RaibertConfig {
    pub balance: BalanceConfig,
    /// Stiffness of the virtual leg (N/m).
    pub leg_stiffness: f64,
    /// Its damping (N s/m).
    pub leg_damping: f64,
    /// Share of the energy deficit the thrust returns (1: all of it, in the
    /// spring model).
    pub energy_gain: f64,
    /// Largest extra stiffness of the thrust (N/m) and largest leg force (N).
    pub max_thrust_stiffness: f64,
    pub max_leg_force: f64,
    /// Hip-pitch torque per newton of each leg's vertical force (m): leans
    /// the thrust back against the forward push of the extending legs.
    pub hip_thrust: f64,
    /// Desired apex height above the touchdown height (m).
    pub jump_height: f64,
}

impl Default for RaibertConfig {
    fn default() -> Self {
        Self {
            balance: BalanceConfig {
                pitch_reference: 0.0441,
                hip_pitch_gains: [409.0, 83.9],
                roll_gains: [340.0, 14.2],
                ankle_pitch_gains: [-0.392, -0.00342],
                toe_gains: [400.0, 4.0],
                foot_offset: [-0.0220, 0.0944, -1.075],
                speed_gains: [0.122, 0.119],
                liftoff_retraction: [0.06, 0.02],
            },
            leg_stiffness: 2.92e4,
            leg_damping: 0.0,
            energy_gain: 1.15,
            max_thrust_stiffness: 4e4,
            max_leg_force: 2000.0,
            hip_thrust: 0.0611,
            jump_height: 0.0412,
        }
    }
}

impl RaibertConfig {
    pub(crate) fn validate(&self) -> Result<()> {
        self.balance.validate("raibert.balance")?;
        for v in [
            self.leg_stiffness,
            self.energy_gain,
            self.max_thrust_stiffness,
            self.max_leg_force,
            self.jump_height,
        ] {
            positive("raibert", v)?;
        }
        finite("raibert", &[self.leg_damping, self.hip_thrust])
    }
}

/// The leg torques of both legs (joint side, each leg's convention).
pub(crate) fn torques(
    config: &ControllerConfig,
    legs: &LegKinematics,
    ankle: &AnkleTransmission,
    layout: &RobotLayout,
    sim: &mut Simulation,
    base: &Base,
) -> [[f64; 6]; 2] {
    let gains = &config.raibert;
    let com = baseline::com_state(layout, sim, base);
    baseline::new_hop(sim, &com);
    let command = sim.command;
    match sim.phase {
        Phase::Stance => {
            let force = thrust(gains, layout, sim, &com, command.heading_velocity);
            baseline::stance_torques(
                config,
                &gains.balance,
                legs,
                ankle,
                layout,
                sim,
                base,
                &force,
                gains.hip_thrust,
            )
        }
        Phase::Flight => {
            let v = com.heading_velocity;
            let half_stance = 0.5 * sim.stance_duration;
            let [kx, ky] = gains.balance.speed_gains;
            let placement = [
                v[0] * half_stance + kx * (v[0] - command.heading_velocity),
                v[1] * half_stance + ky * (v[1] - command.lateral_velocity),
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

/// The virtual leg's force on the centre of mass (N, hop frame), along
/// the line from the feet's midpoint to it.
fn thrust(
    gains: &RaibertConfig,
    layout: &RobotLayout,
    sim: &mut Simulation,
    com: &ComState,
    speed: f64,
) -> [f64; 3] {
    let (c, v) = (com.position, com.velocity);
    let r = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().max(1e-3);
    let u = [c[0] / r, c[1] / r, c[2] / r];
    let extending = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let rest = sim.hop.leg_length;
    let k = gains.leg_stiffness;
    let stiffness = if extending <= 0.0 {
        sim.hop.thrust_stiffness = None;
        k
    } else {
        let (m, g) = (layout.mass, layout.gravity);
        let compression = (rest - r).max(0.0);
        let kinetic = 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        let energy = kinetic + m * g * c[2] + 0.5 * k * compression * compression;
        let desired =
            m * g * (sim.hop.touchdown_com[2] + gains.jump_height) + 0.5 * m * speed * speed;
        let stroke = compression.max(0.01);
        let extra = *sim.hop.thrust_stiffness.get_or_insert_with(|| {
            (gains.energy_gain * 2.0 * (desired - energy) / (stroke * stroke))
                .clamp(0.0, gains.max_thrust_stiffness)
        });
        k + extra
    };
    let radial =
        (stiffness * (rest - r) - gains.leg_damping * extending).clamp(0.0, gains.max_leg_force);
    u.map(|ui| radial * ui)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_constants_name_the_law_and_the_defaults_are_valid() {
        RaibertConfig::default().validate().unwrap();
        let mut config = RaibertConfig::default();
        config.balance.foot_offset[2] = 0.1;
        let error = config.validate().unwrap_err().to_string();
        assert!(error.contains("raibert.balance"), "{error}");
        let config = RaibertConfig {
            jump_height: f64::NAN,
            ..RaibertConfig::default()
        };
        assert!(config
            .validate()
            .unwrap_err()
            .to_string()
            .contains("raibert"));
        let mut config = RaibertConfig::default();
        config.balance.liftoff_retraction = [-0.01, 0.02];
        let error = config.validate().unwrap_err().to_string();
        assert!(error.contains("liftoff_retraction"), "{error}");
    }
}
