//! The left–right mirror of Digit, stated once.
//!
//! The mirror plane is the x-z plane (y → −y) of the world and of the base.
//! A polar vector (position, linear velocity) keeps x and z and negates y
//! ([`POLAR_SIGN`]); an axial vector (angular velocity, the vector part of
//! an orientation quaternion, the roll/pitch/yaw angles) keeps y and
//! negates x and z ([`AXIAL_SIGN`]). Digit's right limbs are the left ones
//! mirrored, and a right hinge at angle `HINGE_SIGN · θ` is the mirror image
//! of the left hinge at `θ` ([`HINGE_SIGN`]: −1, every joint). Everything
//! else is derived from these three: the parities of the observation and of
//! the action ([`crate::spaces`]), the leg signs of the layout
//! ([`crate::layout::LEG_SIGN`]), the mirrored leg kinematics and ankle
//! ([`crate::kinematics`], [`crate::ankle`]), and, through the bindings
//! (`melp._core.MIRROR_*`), Python's right limbs of the embedded model
//! (`melp.digit.model.mirrored`), its symmetric arm targets and the mirror
//! image of a whole MuJoCo state (`melp.digit.symmetry`).

/// Sign of each component of a polar vector (x, y, z) under the mirror.
pub const POLAR_SIGN: [f64; 3] = [1.0, -1.0, 1.0];
/// Sign of each component of an axial vector (x, y, z) under the mirror:
/// roll and yaw change sign, pitch does not.
pub const AXIAL_SIGN: [f64; 3] = [-1.0, 1.0, -1.0];
/// A right hinge's angle over its mirrored left twin's: right joint angles
/// (and motor torques) are the negated mirror of the left ones.
pub const HINGE_SIGN: f64 = -1.0;

/// The mirror image `[x, -y, z]` of a point in the base's x-z plane: a
/// right-foot target as the left-leg target it mirrors (and back).
pub fn mirror_target(p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| POLAR_SIGN[i] * p[i])
}

/// The joint angles of the mirror-image limb: `HINGE_SIGN · q`, every entry.
/// Works for leg joints `[roll, yaw, pitch, knee]` and for ankle pairs alike.
pub fn mirror_joints<const N: usize>(q: &[f64; N]) -> [f64; N] {
    q.map(|v| HINGE_SIGN * v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mirror_is_its_own_inverse() {
        let p = [0.3, -0.2, 0.7];
        assert_eq!(mirror_target(&mirror_target(&p)), p);
        assert_eq!(mirror_target(&p), [0.3, 0.2, 0.7]);
        let q = [0.1, -0.4, 0.2, 1.1];
        assert_eq!(mirror_joints(&mirror_joints(&q)), q);
        assert_eq!(mirror_joints(&q), [-0.1, 0.4, -0.2, -1.1]);
        // A reflection: the product of the polar signs is −1, and an axial
        // vector is a polar one times that determinant.
        let det: f64 = POLAR_SIGN.iter().product();
        assert_eq!(det, -1.0);
        assert_eq!(POLAR_SIGN.map(|s| det * s), AXIAL_SIGN);
    }
}
