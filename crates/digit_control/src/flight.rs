//! The flight law of one leg: a foot trajectory in the heading frame
//! (eqs. 10–12: x moves linearly from its liftoff position to the policy's
//! placement over the planned flight time, with the placement residual
//! stepped in at liftoff or, with `flight_residual = ramped`, swept in along
//! the line; y and z held at their offsets, z optionally lifted mid-flight
//! by `flight_foot_lift`),
//! the leg's inverse kinematics to reach it, and joint PD of hip roll, hip
//! pitch and knee toward the solution. The ankles are passive. In the left
//! leg's convention.

use crate::config::{ControllerConfig, FlightResidual};
use crate::frames::{heading_to_base, Base};
use crate::kinematics::LegKinematics;
use crate::layout::{HIP_PITCH, HIP_ROLL, KNEE, LEG_SIGN};
use crate::simulation::Simulation;
use crate::spaces::N_ACT;

/// Writes the flight torques (N m, joint side) of motor slots 0 (hip
/// roll), 2 (hip pitch) and 3 (knee) of leg `leg` from its action `a`,
/// joint angles `q` and rates `qd`; `sf`: the episode's `S_xf`, `S_xf'`,
/// `S_yf`. Keeps the IK solution as the leg's next guess.
#[allow(clippy::too_many_arguments)]
pub(crate) fn torques(
    config: &ControllerConfig,
    legs: &LegKinematics,
    sim: &mut Simulation,
    leg: usize,
    base: &Base,
    sf: &[f64; 3],
    a: &[f64; N_ACT],
    q: &[f64; 10],
    qd: &[f64; 10],
    torques: &mut [f64; 6],
) {
    let t = sim.time - sim.phase_start;
    let flight_time = (sim.reference.touchdown_time - sim.reference.liftoff_time).max(0.05);
    let flight_time = if flight_time.is_finite() {
        flight_time
    } else {
        0.2
    };
    let x = foot_x(
        config.flight_residual,
        sim.liftoff_foot_x[leg],
        sf[0] * a[9],
        sf[1] * a[10],
        t,
        flight_time,
    );
    let y = sf[2] * a[11] + config.foot_offset[0];
    let z = config.foot_offset[1] + foot_lift(config.flight_foot_lift, t, flight_time);
    let target_heading = [x, y, z];
    track_foot(
        config,
        legs,
        sim,
        leg,
        base,
        &target_heading,
        a[12],
        q,
        qd,
        torques,
    );
}

/// The sole target's x (m, relative to the base in the heading frame) at
/// `t` (s) into a flight planned to last `flight_time` (s): eq. (10), from
/// the liftoff position `start` to the placement `placement + residual`
/// (`S_xf x_f`, `S_xf' x_f'`), along a straight line over the planned flight
/// and held there after it. `residual` is added whole from the liftoff on
/// ([`FlightResidual::Stepped`], the paper's) or swept in along the line
/// ([`FlightResidual::Ramped`]: the target starts where the foot is).
pub(crate) fn foot_x(
    residual_mode: FlightResidual,
    start: f64,
    placement: f64,
    residual: f64,
    t: f64,
    flight_time: f64,
) -> f64 {
    if t > flight_time {
        return placement + residual;
    }
    match residual_mode {
        FlightResidual::Stepped => (placement - start) * t / flight_time + start + residual,
        FlightResidual::Ramped => (placement + residual - start) * t / flight_time + start,
    }
}

/// How far (m) the sole target is raised above `Z_f^off` at `t` (s) into
/// a flight planned to last `flight_time` (s): `lift · sin²(π t / T)`, 0 at
/// both ends, with no rate there, and 0 past the planned touchdown.
pub(crate) fn foot_lift(lift: f64, t: f64, flight_time: f64) -> f64 {
    if (0.0..flight_time).contains(&t) {
        lift * (std::f64::consts::PI * t / flight_time).sin().powi(2)
    } else {
        0.0
    }
}

/// Writes the torques of motor slots 0 (hip roll), 2 (hip pitch) and 3
/// (knee) of leg `leg` that bring its sole to `target_heading` (m, relative
/// to the base in the heading frame, in the left leg's convention: y
/// outward is positive) with the hip yaw at `hip_yaw` (rad): the leg's
/// inverse kinematics, then joint PD (`leg_kp`, `leg_kd`). Keeps the IK
/// solution as the leg's next guess.
#[allow(clippy::too_many_arguments)]
pub(crate) fn track_foot(
    config: &ControllerConfig,
    legs: &LegKinematics,
    sim: &mut Simulation,
    leg: usize,
    base: &Base,
    target_heading: &[f64; 3],
    hip_yaw: f64,
    q: &[f64; 10],
    qd: &[f64; 10],
    torques: &mut [f64; 6],
) {
    let roll = LEG_SIGN[leg] * base.roll;
    let target = heading_to_base(roll, base.pitch, target_heading);
    let solution = legs.inverse(&target, hip_yaw, &sim.ik_guess[leg]);
    if solution.q.iter().all(|v| v.is_finite()) {
        sim.ik_guess[leg] = solution.q;
    }
    let desired = sim.ik_guess[leg];
    // Motor slots 0, 2, 3 drive joints 0, 2, 3 (hip roll, hip pitch, knee).
    for (k, j) in [HIP_ROLL, HIP_PITCH, KNEE].into_iter().enumerate() {
        torques[j] = config.leg_kp[k] * (desired[j] - q[j]) - config.leg_kd[k] * qd[j];
    }
}

#[cfg(test)]
mod tests {
    use super::{foot_lift, foot_x};
    use crate::config::FlightResidual::{Ramped, Stepped};

    #[test]
    fn the_residual_is_stepped_in_at_liftoff_or_swept_in_and_both_end_at_the_placement() {
        let (start, placement, residual, flight_time) = (-0.1, 0.05, 0.02, 0.2);
        let x = |mode, t| foot_x(mode, start, placement, residual, t, flight_time);
        assert_eq!(x(Stepped, 0.0), start + residual, "eq. (10) at liftoff");
        assert_eq!(x(Ramped, 0.0), start, "from where the foot is");
        assert!((x(Stepped, 0.1) - (start + placement) / 2.0 - residual).abs() < 1e-15);
        assert!((x(Ramped, 0.1) - (start + placement + residual) / 2.0).abs() < 1e-15);
        for t in [0.2, 0.3, 10.0] {
            for mode in [Stepped, Ramped] {
                assert!(
                    (x(mode, t) - (placement + residual)).abs() < 1e-15,
                    "t = {t}"
                );
            }
        }
    }

    #[test]
    fn the_foot_lift_peaks_mid_flight_and_is_zero_at_liftoff_and_at_touchdown() {
        let (lift, flight_time) = (0.05, 0.2);
        assert_eq!(foot_lift(lift, 0.0, flight_time), 0.0);
        assert!((foot_lift(lift, 0.1, flight_time) - lift).abs() < 1e-15);
        assert!((foot_lift(lift, 0.05, flight_time) - lift / 2.0).abs() < 1e-15);
        assert!(foot_lift(lift, 0.2 - 1e-9, flight_time) < 1e-15);
        for late in [0.2, 0.3, 10.0] {
            assert_eq!(foot_lift(lift, late, flight_time), 0.0, "t = {late}");
        }
        // At rest relative to the base at both ends: sin² has no slope there.
        let h = 1e-6;
        assert!(foot_lift(lift, h, flight_time) / h < 1e-4);
        assert_eq!(foot_lift(0.0, 0.1, flight_time), 0.0, "no lift: eq. (12)");
    }
}
