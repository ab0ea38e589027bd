//! Leg kinematics of Digit for the phase controller: the foot position of
//! a leg as a function of its four motor joints and its inverse (a few
//! microseconds, allocation-free, deterministic). The ankle transmission
//! is in [`crate::ankle`].
//!
//! # The leg as a serial chain
//! [`LegKinematics`] describes the **left** leg, in the frame of the base
//! (pelvis) body, as the chain of MuJoCo bodies
//!
//! | index | body      | joint angle used                          |
//! |-------|-----------|-------------------------------------------|
//! | 0     | hip-roll  | `q[0]`                                    |
//! | 1     | hip-yaw   | `q[1]`                                    |
//! | 2     | hip-pitch | `q[2]`                                    |
//! | 3     | knee      | `q[3]`                                    |
//! | 4     | shin      | 0 (the shin spring at rest)               |
//! | 5     | tarsus    | `tarsus(q[3])`, a polynomial in the knee  |
//! | 6     | toe-pitch | 0                                         |
//! | 7     | toe-roll  | 0                                         |
//!
//! followed by the sole site (a point of the toe-roll body). Each body has
//! a fixed position and orientation in its parent's frame and a hinge at
//! its origin, as in MuJoCo: the body's frame is `parent · (pos, quat) ·
//! rot(axis, angle)`. The tarsus is passive: the achilles rod closes the
//! loop hip-pitch → knee → shin → tarsus → heel spring → rod → hip-pitch,
//! so with the springs at rest its angle is a function of the knee angle
//! alone (not of the hip joints, which are outside the loop). The
//! polynomial is fitted to MuJoCo's solution of that loop (see
//! `melp.digit.kinematics`).
//!
//! # Mirroring (the right leg)
//! Digit's right limbs are the left ones mirrored in the base's x-z plane
//! ([`crate::mirror`])
//! (`S = diag(1, -1, 1)`): positions `S p`, orientations `S R S`, joint
//! axes `S a`. A rotation mirrors as `S rot(a, θ) S = rot(S a, -θ)` (S is a
//! reflection, det S = -1), so a right joint at angle `-θ` is the mirror
//! image of the left joint at `θ`. Hence, for the right leg,
//! `foot_right(q) = mirror_target(foot_left(mirror_joints(q)))` with
//! [`mirror_target`]`(p) = [x, -y, z]` and [`mirror_joints`]`(q) = -q`
//! (every joint, the hip yaw included). The same holds for the ankle
//! ([`crate::ankle`]). The `*_for(Side, ..)` methods apply it.

use crate::mirror::HINGE_SIGN;
pub use crate::mirror::{mirror_joints, mirror_target};
use nalgebra::{Matrix3, Quaternion, Rotation3, Unit, UnitQuaternion, Vector3};
use slip_core::error::{finite, MelpError, Result};

/// Number of bodies in the leg chain (hip-roll ... toe-roll).
pub const CHAIN_BODIES: usize = 8;
/// Index of the tarsus in the chain.
const TARSUS: usize = 5;
/// Index of the knee in the chain (and in `q`).
const KNEE: usize = 3;
/// The IK stops, and reports convergence, once the foot is this close to
/// the target (m).
pub const IK_TOLERANCE: f64 = 1e-6;
/// Most Levenberg–Marquardt iterations (each one forward pass) of the IK.
pub const IK_MAX_ITERATIONS: usize = 30;
/// Largest change of a joint angle in one IK iteration (rad).
const IK_MAX_STEP: f64 = 0.5;
/// Most coefficients of the tarsus polynomial (degree 15).
pub const MAX_TARSUS_COEFFICIENTS: usize = 16;

/// Which leg. Descriptions are of the left leg; the right one is its
/// mirror image (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

/// The numbers of a left leg's chain, in SI units and radians.
#[derive(Debug, Clone, PartialEq)]
pub struct LegDescription {
    /// Origin of each of the [`CHAIN_BODIES`] bodies in its parent's frame
    /// (m); the first in the base frame.
    pub positions: Vec<[f64; 3]>,
    /// Orientation of each body in its parent's frame, unit quaternion
    /// `(w, x, y, z)` (normalized here).
    pub quaternions: Vec<[f64; 4]>,
    /// Hinge axis of each body, in its own frame (normalized here).
    pub axes: Vec<[f64; 3]>,
    /// The sole site in the toe-roll (last) body's frame (m).
    pub sole: [f64; 3],
    /// Tarsus angle as a polynomial of the knee angle:
    /// `tarsus(k) = Σ_i tarsus[i] k^i` (1 to [`MAX_TARSUS_COEFFICIENTS`]
    /// coefficients).
    pub tarsus: Vec<f64>,
    /// `[lo, hi]` of hip roll, hip yaw, hip pitch and knee (rad). The IK
    /// clamps to them; the knee range should be the one the tarsus fit
    /// covers.
    pub ranges: Vec<[f64; 2]>,
}

/// A solution of [`LegKinematics::inverse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// `[hip_roll, hip_yaw, hip_pitch, knee]` (rad), within the ranges.
    pub q: [f64; 4],
    /// Distance from the foot at `q` to the target (m).
    pub residual: f64,
    /// `residual <= IK_TOLERANCE`.
    pub converged: bool,
}

/// Forward kinematics and IK of one leg; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct LegKinematics {
    positions: [Vector3<f64>; CHAIN_BODIES],
    rotations: [Matrix3<f64>; CHAIN_BODIES],
    axes: [Unit<Vector3<f64>>; CHAIN_BODIES],
    sole: Vector3<f64>,
    tarsus: [f64; MAX_TARSUS_COEFFICIENTS],
    tarsus_len: usize,
    ranges: [[f64; 2]; 4],
}

fn shape_error(name: &'static str, expected: &str, found: usize, width: usize) -> MelpError {
    MelpError::Shape {
        name,
        expected: expected.to_string(),
        found: format!("({found}, {width})"),
    }
}

fn rows_of<const N: usize>(name: &'static str, rows: &[[f64; N]], count: usize) -> Result<()> {
    if rows.len() != count {
        return Err(shape_error(name, &format!("({count}, {N})"), rows.len(), N));
    }
    finite(name, rows.as_flattened())
}

fn invalid(name: &'static str, message: String) -> MelpError {
    MelpError::Invalid { name, message }
}

impl LegKinematics {
    /// Checks and stores a description: 8 rows each of `positions`,
    /// `quaternions` (non-zero) and `axes` (non-zero), 4 `ranges` with
    /// `lo <= hi`, 1 to 16 `tarsus` coefficients, all finite.
    pub fn new(description: LegDescription) -> Result<Self> {
        let d = description;
        rows_of("positions", &d.positions, CHAIN_BODIES)?;
        rows_of("quaternions", &d.quaternions, CHAIN_BODIES)?;
        rows_of("axes", &d.axes, CHAIN_BODIES)?;
        finite("sole", &d.sole)?;
        rows_of("ranges", &d.ranges, 4)?;
        if d.tarsus.is_empty() || d.tarsus.len() > MAX_TARSUS_COEFFICIENTS {
            return Err(invalid(
                "tarsus",
                format!(
                    "needs 1 to {MAX_TARSUS_COEFFICIENTS} coefficients, got {}",
                    d.tarsus.len()
                ),
            ));
        }
        finite("tarsus", &d.tarsus)?;
        let mut rotations = [Matrix3::identity(); CHAIN_BODIES];
        let mut axes = [Vector3::z_axis(); CHAIN_BODIES];
        for i in 0..CHAIN_BODIES {
            let [w, x, y, z] = d.quaternions[i];
            let q = Quaternion::new(w, x, y, z);
            if q.norm() < 1e-9 {
                return Err(invalid("quaternions", format!("row {i} is zero")));
            }
            rotations[i] = *UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .matrix();
            axes[i] = Unit::try_new(Vector3::from(d.axes[i]), 1e-9)
                .ok_or_else(|| invalid("axes", format!("row {i} is zero")))?;
        }
        let mut ranges = [[0.0; 2]; 4];
        for (j, r) in d.ranges.iter().enumerate() {
            if r[0] > r[1] {
                return Err(invalid(
                    "ranges",
                    format!("row {j} has lo {} > hi {}", r[0], r[1]),
                ));
            }
            ranges[j] = *r;
        }
        let mut tarsus = [0.0; MAX_TARSUS_COEFFICIENTS];
        tarsus[..d.tarsus.len()].copy_from_slice(&d.tarsus);
        Ok(Self {
            positions: std::array::from_fn(|i| Vector3::from(d.positions[i])),
            rotations,
            axes,
            sole: Vector3::from(d.sole),
            tarsus,
            tarsus_len: d.tarsus.len(),
            ranges,
        })
    }

    /// The joint ranges `[lo, hi]` of hip roll, hip yaw, hip pitch, knee.
    pub fn ranges(&self) -> [[f64; 2]; 4] {
        self.ranges
    }

    /// The passive tarsus angle (rad) at knee angle `knee` (rad), and its
    /// derivative d tarsus / d knee.
    pub fn tarsus_angle(&self, knee: f64) -> (f64, f64) {
        let c = &self.tarsus[..self.tarsus_len];
        let (mut value, mut slope) = (0.0, 0.0);
        for &ci in c.iter().rev() {
            slope = slope * knee + value;
            value = value * knee + ci;
        }
        (value, slope)
    }

    /// Sole-site position (m, base frame) of the left leg with all eight
    /// chain joints at `angles` (the springs, tarsus and toes free).
    pub fn chain_position(&self, angles: &[f64; CHAIN_BODIES]) -> [f64; 3] {
        let (p, _, _) = self.chain(angles);
        p.into()
    }

    /// Points fixed to the toe-roll (last) body, given in its frame (m), in
    /// the base frame (m) of the left leg with all eight chain joints at
    /// `angles`: the corners of the sole, say.
    pub fn chain_points<const N: usize>(
        &self,
        angles: &[f64; CHAIN_BODIES],
        points: &[[f64; 3]; N],
    ) -> [[f64; 3]; N] {
        let (origin, rotation) = self.last_frame(angles);
        points.map(|p| (origin + rotation * Vector3::from(p)).into())
    }

    /// Origin and orientation of the toe-roll body in the base frame.
    fn last_frame(&self, angles: &[f64; CHAIN_BODIES]) -> (Vector3<f64>, Matrix3<f64>) {
        let mut rotation = Matrix3::identity();
        let mut origin = Vector3::zeros();
        let bodies = self.positions.iter().zip(&self.rotations).zip(&self.axes);
        for (((position, turn), axis), &angle) in bodies.zip(angles) {
            origin += rotation * position;
            rotation *= turn;
            if angle != 0.0 {
                rotation *= Rotation3::from_axis_angle(axis, angle).matrix();
            }
        }
        (origin, rotation)
    }

    /// Sole position, joint origins and world joint axes for `angles`.
    fn chain(
        &self,
        angles: &[f64; CHAIN_BODIES],
    ) -> (
        Vector3<f64>,
        [Vector3<f64>; CHAIN_BODIES],
        [Vector3<f64>; CHAIN_BODIES],
    ) {
        let mut rotation = Matrix3::identity();
        let mut origin = Vector3::zeros();
        let mut origins = [Vector3::zeros(); CHAIN_BODIES];
        let mut axes = [Vector3::zeros(); CHAIN_BODIES];
        for i in 0..CHAIN_BODIES {
            origin += rotation * self.positions[i];
            rotation *= self.rotations[i];
            origins[i] = origin;
            axes[i] = rotation * self.axes[i].into_inner();
            if angles[i] != 0.0 {
                rotation *= Rotation3::from_axis_angle(&self.axes[i], angles[i]).matrix();
            }
        }
        (origin + rotation * self.sole, origins, axes)
    }

    fn chain_angles(&self, q: &[f64; 4]) -> ([f64; CHAIN_BODIES], f64) {
        let (tarsus, slope) = self.tarsus_angle(q[KNEE]);
        ([q[0], q[1], q[2], q[3], 0.0, tarsus, 0.0, 0.0], slope)
    }

    /// Foot position and its Jacobian columns for hip roll, hip pitch and
    /// knee (the knee's includes the tarsus coupling).
    fn foot_and_jacobian(&self, q: &[f64; 4]) -> (Vector3<f64>, Matrix3<f64>) {
        let (angles, slope) = self.chain_angles(q);
        let (p, origins, axes) = self.chain(&angles);
        let column = |i: usize| axes[i].cross(&(p - origins[i]));
        let knee = column(KNEE) + slope * column(TARSUS);
        (p, Matrix3::from_columns(&[column(0), column(2), knee]))
    }

    /// Sole-site position (m, base frame) of the left leg at `q = [hip_roll,
    /// hip_yaw, hip_pitch, knee]` (rad), and its Jacobian `d sole / d
    /// [hip_roll, hip_pitch, knee]` (m/rad, rows x, y, z of the base frame;
    /// the knee column includes the tarsus coupling). For a force `f` (N,
    /// base frame) that the sole pushes on the ground with, `Jᵀ f` are the
    /// joint torques that produce it in statics.
    pub fn foot_jacobian(&self, q: &[f64; 4]) -> ([f64; 3], [[f64; 3]; 3]) {
        let (p, j) = self.foot_and_jacobian(q);
        (
            p.into(),
            std::array::from_fn(|r| std::array::from_fn(|c| j[(r, c)])),
        )
    }

    /// Sole-site position (m, base frame) of the left leg at
    /// `q = [hip_roll, hip_yaw, hip_pitch, knee]` (rad), shin spring at
    /// rest, tarsus from the knee, toe joints at 0.
    pub fn foot_position(&self, q: &[f64; 4]) -> [f64; 3] {
        let (angles, _) = self.chain_angles(q);
        self.chain_position(&angles)
    }

    /// [`foot_position`](Self::foot_position) of either leg; `q` are that
    /// leg's own joint angles.
    pub fn foot_position_for(&self, side: Side, q: &[f64; 4]) -> [f64; 3] {
        match side {
            Side::Left => self.foot_position(q),
            Side::Right => mirror_target(&self.foot_position(&mirror_joints(q))),
        }
    }

    fn clamp(&self, q: &mut [f64; 4]) {
        for (v, r) in q.iter_mut().zip(&self.ranges) {
            *v = v.clamp(r[0], r[1]);
        }
    }

    /// Hip roll, hip pitch and knee putting the left sole site at `target`
    /// (m, base frame), with the hip yaw at `hip_yaw` (clamped to its
    /// range), starting from `guess` (normally the previous solution; its
    /// yaw is ignored).
    ///
    /// Levenberg–Marquardt on the analytic 3×3 Jacobian, each step clamped
    /// to the joint ranges, at most [`IK_MAX_ITERATIONS`] forward passes;
    /// stops once the residual is below [`IK_TOLERANCE`]. An unreachable
    /// target gives the closest configuration found and
    /// `converged = false`; a non-finite input gives the clamped guess,
    /// a NaN residual and `converged = false`. Allocation-free.
    pub fn inverse(&self, target: &[f64; 3], hip_yaw: f64, guess: &[f64; 4]) -> IkSolution {
        let mut q = [guess[0], hip_yaw, guess[2], guess[3]];
        if !(q.iter().chain(target).all(|v| v.is_finite())) {
            self.clamp(&mut q);
            return IkSolution {
                q,
                residual: f64::NAN,
                converged: false,
            };
        }
        self.clamp(&mut q);
        let target = Vector3::from(*target);
        let (p, mut jacobian) = self.foot_and_jacobian(&q);
        let mut error = p - target;
        let mut cost = error.norm_squared();
        let mut lambda = 1e-3;
        for _ in 1..IK_MAX_ITERATIONS {
            if cost <= IK_TOLERANCE * IK_TOLERANCE {
                break;
            }
            let jtj = jacobian.transpose() * jacobian;
            let gradient = jacobian.transpose() * error;
            let damping = Matrix3::from_diagonal(&jtj.diagonal().add_scalar(1e-9)) * lambda;
            let Some(cholesky) = (jtj + damping).cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let mut step = -cholesky.solve(&gradient);
            let largest = step.amax();
            if largest > IK_MAX_STEP {
                step *= IK_MAX_STEP / largest;
            }
            let mut trial = q;
            trial[0] += step[0];
            trial[2] += step[1];
            trial[3] += step[2];
            self.clamp(&mut trial);
            let (p_trial, jacobian_trial) = self.foot_and_jacobian(&trial);
            let error_trial = p_trial - target;
            let cost_trial = error_trial.norm_squared();
            if cost_trial < cost {
                (q, jacobian, error, cost) = (trial, jacobian_trial, error_trial, cost_trial);
                lambda = (lambda * 0.2).max(1e-12);
            } else {
                lambda *= 10.0;
                if lambda > 1e8 {
                    break;
                }
            }
        }
        let residual = cost.sqrt();
        IkSolution {
            q,
            residual,
            converged: residual <= IK_TOLERANCE,
        }
    }

    /// [`inverse`](Self::inverse) of either leg: `target` in the base
    /// frame, `hip_yaw` and `guess` that leg's own joint angles; the
    /// solution is that leg's joint angles.
    pub fn inverse_for(
        &self,
        side: Side,
        target: &[f64; 3],
        hip_yaw: f64,
        guess: &[f64; 4],
    ) -> IkSolution {
        match side {
            Side::Left => self.inverse(target, hip_yaw, guess),
            Side::Right => {
                let s = self.inverse(
                    &mirror_target(target),
                    HINGE_SIGN * hip_yaw,
                    &mirror_joints(guess),
                );
                IkSolution {
                    q: mirror_joints(&s.q),
                    ..s
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::leg_description as synthetic;

    fn leg() -> LegKinematics {
        LegKinematics::new(synthetic()).unwrap()
    }

    fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
        (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
    }

    #[test]
    fn foot_position_at_zero_is_the_sum_of_the_offsets() {
        let p = leg().foot_position(&[0.0; 4]);
        let expected = [0.05, 0.1, -(0.05 * 4.0 + 0.8 + 0.03)];
        assert!(distance(&p, &expected) < 1e-12, "{p:?}");
    }

    #[test]
    fn chain_points_move_with_the_toe_roll_body_like_the_sole() {
        let leg = leg();
        let angles = [0.2, -0.1, 0.4, -0.7, 0.05, 0.6, -0.3, 0.2];
        let sole = leg.chain_position(&angles);
        let [p, q] = leg.chain_points(&angles, &[synthetic().sole, [0.15, 0.03, 0.0]]);
        assert!(distance(&p, &sole) < 1e-12, "{p:?} {sole:?}");
        // A point 0.1 m along the toe-roll body's x stays 0.1 m from the sole.
        assert!((distance(&q, &sole) - 0.1).abs() < 1e-12, "{q:?}");
    }

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics_on_a_synthetic_chain() {
        let leg = leg();
        let guess = [0.0, 0.0, 0.3, -0.6];
        let mut worst: f64 = 0.0;
        for i in 0..7 {
            for j in 0..7 {
                for k in 0..5 {
                    let q = [
                        -0.5 + 0.15 * i as f64,
                        0.1,
                        -0.4 + 0.2 * j as f64,
                        -1.0 + 0.2 * k as f64,
                    ];
                    let target = leg.foot_position(&q);
                    let s = leg.inverse(&target, 0.1, &guess);
                    assert!(s.converged, "{q:?}: residual {}", s.residual);
                    worst = worst.max(distance(&leg.foot_position(&s.q), &target));
                }
            }
        }
        assert!(worst <= IK_TOLERANCE, "{worst}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let leg = leg();
        let q = [0.2, -0.1, 0.4, -0.7];
        let (_, jacobian) = leg.foot_jacobian(&q);
        for (column, joint) in [0, 2, 3].into_iter().enumerate() {
            let h = 1e-6;
            let (mut up, mut down) = (q, q);
            up[joint] += h;
            down[joint] -= h;
            let (pu, pd) = (leg.foot_position(&up), leg.foot_position(&down));
            for r in 0..3 {
                let fd = (pu[r] - pd[r]) / (2.0 * h);
                assert!((fd - jacobian[r][column]).abs() < 1e-8, "{joint} {r}");
            }
        }
    }

    #[test]
    fn unreachable_targets_are_reported_not_converged_within_range() {
        let leg = leg();
        let s = leg.inverse(&[0.0, 0.1, -3.0], 0.0, &[0.0, 0.0, 0.3, -0.6]);
        assert!(!s.converged && s.residual > 1.0);
        for (v, r) in s.q.iter().zip(leg.ranges()) {
            assert!(r[0] <= *v && *v <= r[1]);
        }
        let s = leg.inverse(&[f64::NAN, 0.0, -0.8], 0.0, &[0.0; 4]);
        assert!(!s.converged && s.residual.is_nan());
    }

    #[test]
    fn the_right_leg_is_the_mirror_image_of_the_left() {
        let leg = leg();
        let q = [-0.2, 0.1, -0.5, 0.6];
        let p = leg.foot_position_for(Side::Right, &q);
        let left = leg.foot_position(&[0.2, -0.1, 0.5, -0.6]);
        assert_eq!(p, mirror_target(&left));
        let s = leg.inverse_for(Side::Right, &p, 0.1, &[0.0, 0.0, -0.3, 0.6]);
        assert!(s.converged);
        assert!(distance(&leg.foot_position_for(Side::Right, &s.q), &p) <= IK_TOLERANCE);
        assert_eq!(s.q[1], 0.1);
    }

    #[test]
    fn tarsus_polynomial_and_slope() {
        let (t, dt) = leg().tarsus_angle(0.5);
        assert!((t - (-0.45 + 0.0125 + 0.0025)).abs() < 1e-15);
        assert!((dt - (-0.9 + 0.05 + 0.015)).abs() < 1e-15);
    }

    #[test]
    fn bad_descriptions_name_the_argument() {
        let mut d = synthetic();
        d.positions.pop();
        assert!(matches!(
            LegKinematics::new(d),
            Err(MelpError::Shape {
                name: "positions",
                ..
            })
        ));
        let mut d = synthetic();
        d.quaternions[2] = [0.0; 4];
        assert!(matches!(
            LegKinematics::new(d),
            Err(MelpError::Invalid {
                name: "quaternions",
                ..
            })
        ));
        let mut d = synthetic();
        d.axes[1][0] = f64::NAN;
        assert!(matches!(
            LegKinematics::new(d),
            Err(MelpError::NonFinite { name: "axes", .. })
        ));
        let mut d = synthetic();
        d.ranges[3] = [1.0, -1.0];
        assert!(matches!(
            LegKinematics::new(d),
            Err(MelpError::Invalid { name: "ranges", .. })
        ));
        let mut d = synthetic();
        d.tarsus.clear();
        assert!(matches!(
            LegKinematics::new(d),
            Err(MelpError::Invalid { name: "tarsus", .. })
        ));
        let mut d = synthetic();
        d.sole[2] = f64::INFINITY;
        assert!(matches!(
            LegKinematics::new(d),
            Err(MelpError::NonFinite { name: "sole", .. })
        ));
    }
}
