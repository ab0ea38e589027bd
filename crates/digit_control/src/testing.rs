//! Test fixtures: a synthetic Digit-like robot (a layout, a leg chain and
//! an ankle), its standing state, the mirror image of a state and of
//! controls, and a controller over it.

use crate::ankle::AnkleTransmission;
use crate::batch::BatchController;
use crate::config::ControllerConfig;
use crate::kinematics::{LegDescription, LegKinematics};
use crate::layout::{LegLayout, RobotLayout};
use crate::mirror::{AXIAL_SIGN, HINGE_SIGN, POLAR_SIGN};
use crate::observation::StepReport;
use crate::task::{Command, CommandSchedule, EpisodeOptions};
use std::f64::consts::FRAC_1_SQRT_2;

/// A synthetic leg: roll about x, yaw about z, pitch about y, then the
/// knee body turned -90° about x so that its z axis (the knee, shin,
/// tarsus and toe-pitch axis) is the base's y and its y axis points
/// down; a tarsus coupled to the knee, a foot pointing forward.
pub(crate) fn leg_description() -> LegDescription {
    let identity = [1.0, 0.0, 0.0, 0.0];
    LegDescription {
        positions: vec![
            [0.0, 0.1, 0.0],
            [0.0, 0.0, -0.05],
            [0.0, 0.0, -0.05],
            [0.0, 0.0, -0.05],
            [0.0, 0.05, 0.0],
            [0.0, 0.4, 0.0],
            [0.0, 0.4, 0.0],
            [0.0, 0.0, 0.0],
        ],
        quaternions: vec![
            identity,
            identity,
            identity,
            [FRAC_1_SQRT_2, -FRAC_1_SQRT_2, 0.0, 0.0],
            identity,
            identity,
            identity,
            identity,
        ],
        axes: vec![
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 2.0], // normalized on construction
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
        ],
        sole: [0.05, 0.03, 0.0],
        tarsus: vec![0.0, -0.9, 0.05, 0.02],
        ranges: vec![[-1.0, 1.0], [-0.7, 0.7], [-1.0, 1.5], [-1.3, 0.9]],
    }
}

/// Base free joint (7 / 6), then per leg 10 joints (left: qpos 7..17, dof
/// 6..16, motors 0..6; right: 17..27, 16..26, 6..12), then one arm joint
/// per side (qpos 27, 28; dof 26, 27; motors 12, 13). Gears 2, limits 50.
pub(crate) const NQ: usize = 29;
pub(crate) const NV: usize = 28;
pub(crate) const NU: usize = 14;
pub(crate) const LEFT_QPOS: usize = 7;
pub(crate) const RIGHT_QPOS: usize = 17;
pub(crate) const GEAR: f64 = 2.0;
pub(crate) const CTRL_LIMIT: f64 = 50.0;

pub(crate) fn layout() -> RobotLayout {
    let leg = |q: usize, d: usize, m: usize| LegLayout {
        qpos: std::array::from_fn(|j| q + j),
        dof: std::array::from_fn(|j| d + j),
        motors: std::array::from_fn(|j| m + j),
    };
    RobotLayout {
        nq: NQ,
        nv: NV,
        nu: NU,
        legs: [leg(LEFT_QPOS, 6, 0), leg(RIGHT_QPOS, 16, 6)],
        arm_qpos: vec![27, 28],
        arm_dof: vec![26, 27],
        arm_motors: vec![12, 13],
        arm_targets: vec![0.1, HINGE_SIGN * 0.1],
        gear: vec![GEAR; NU],
        ctrl_limit: vec![CTRL_LIMIT; NU],
        mass: 40.0,
        gravity: 9.81,
        // The synthetic foot's sole: a 10 cm x 4 cm rectangle at its origin.
        sole_corners: [
            [0.05, 0.02, 0.0],
            [0.05, -0.02, 0.0],
            [-0.05, 0.02, 0.0],
            [-0.05, -0.02, 0.0],
        ],
        com_offset: [-0.047, 0.0, -0.045],
    }
}

pub(crate) fn legs() -> LegKinematics {
    LegKinematics::new(leg_description()).unwrap()
}

/// `A = (p + r) / 2`, `B = (p - r) / 2` on `[-1, 1]²`.
pub(crate) fn ankle() -> AnkleTransmission {
    AnkleTransmission::new(
        vec![[0.0, 0.0], [0.5, 0.5], [0.5, -0.5]],
        [-1.0, 1.0],
        [-1.0, 1.0],
    )
    .unwrap()
}

pub(crate) fn controller(nsim: usize) -> BatchController {
    controller_with(ControllerConfig::default(), nsim)
}

pub(crate) fn controller_with(config: ControllerConfig, nsim: usize) -> BatchController {
    BatchController::new(config, layout(), legs(), ankle(), nsim).unwrap()
}

/// At rest, upright, every joint at 0, the soles on the ground (z = 0).
pub(crate) fn standing() -> (Vec<f64>, Vec<f64>) {
    let foot = legs().chain_position(&[0.0; 8]);
    let mut qpos = vec![0.0; NQ];
    qpos[2] = -foot[2];
    qpos[3] = 1.0;
    (qpos, vec![0.0; NV])
}

/// The base turned by `roll`, `pitch`, `yaw` (rad; z-y-x order).
pub(crate) fn set_attitude(qpos: &mut [f64], roll: f64, pitch: f64, yaw: f64) {
    let (sr, cr) = (0.5 * roll).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    let (sy, cy) = (0.5 * yaw).sin_cos();
    qpos[3] = cr * cp * cy + sr * sp * sy;
    qpos[4] = sr * cp * cy - cr * sp * sy;
    qpos[5] = cr * sp * cy + sr * cp * sy;
    qpos[6] = cr * cp * sy - sr * sp * cy;
}

/// The left–right mirror image of a state of the synthetic robot.
pub(crate) fn mirrored(qpos: &[f64], qvel: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut q = qpos.to_vec();
    let mut v = qvel.to_vec();
    for i in 0..3 {
        q[i] = POLAR_SIGN[i] * qpos[i];
        q[4 + i] = AXIAL_SIGN[i] * qpos[4 + i];
        v[i] = POLAR_SIGN[i] * qvel[i];
        v[3 + i] = AXIAL_SIGN[i] * qvel[3 + i];
    }
    let swap = |x: &mut [f64], from: &[f64], a: usize, b: usize, n: usize| {
        for j in 0..n {
            x[a + j] = HINGE_SIGN * from[b + j];
            x[b + j] = HINGE_SIGN * from[a + j];
        }
    };
    swap(&mut q, qpos, LEFT_QPOS, RIGHT_QPOS, 10);
    swap(&mut q, qpos, 27, 28, 1);
    swap(&mut v, qvel, 6, 16, 10);
    swap(&mut v, qvel, 26, 27, 1);
    (q, v)
}

/// The mirror image of motor controls: left and right swapped, negated.
pub(crate) fn mirrored_ctrl(ctrl: &[f64]) -> Vec<f64> {
    let mut c = ctrl.to_vec();
    for j in 0..6 {
        c[j] = HINGE_SIGN * ctrl[6 + j];
        c[6 + j] = HINGE_SIGN * ctrl[j];
    }
    c[12] = HINGE_SIGN * ctrl[13];
    c[13] = HINGE_SIGN * ctrl[12];
    c
}

/// Starts every simulation of `c` at the rows of `qpos`/`qvel` with a held
/// command each and default episode options; returns the first reports.
pub(crate) fn start(
    c: &mut BatchController,
    qpos: &[&[f64]],
    qvel: &[&[f64]],
    commands: &[Command],
) -> Vec<StepReport> {
    let n = qpos.len();
    let schedules: Vec<_> = commands
        .iter()
        .map(|&c| CommandSchedule::constant(c))
        .collect();
    let sims: Vec<usize> = (0..n).collect();
    c.reset(
        &sims,
        &qpos.concat(),
        &qvel.concat(),
        &schedules,
        &vec![EpisodeOptions::default(); n],
    )
    .unwrap()
}

/// One observation of a single-simulation controller.
pub(crate) fn observe1(c: &mut BatchController, qpos: &[f64], qvel: &[f64]) -> StepReport {
    c.observe(qpos, qvel, &[false]).unwrap().remove(0)
}
