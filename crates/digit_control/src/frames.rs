//! Frames and the base's pose. World z up; the *heading frame* is the
//! world frame turned by the base's yaw about z; the base frame is the
//! pelvis body's. Units: m, m/s, rad, rad/s.

/// The pose and velocity of the base.
#[derive(Debug, Clone, Copy)]
pub struct Base {
    pub position: [f64; 3],
    /// World-from-base rotation, row-major.
    pub rotation: [[f64; 3]; 3],
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    /// Angular velocity in the base frame (rad/s).
    pub angular_velocity: [f64; 3],
    /// Linear velocity in the world frame (m/s).
    pub velocity: [f64; 3],
}

impl Base {
    /// The base of a state (`qpos`, `qvel` of a model starting with the
    /// base's free joint).
    pub fn from_state(qpos: &[f64], qvel: &[f64]) -> Self {
        let [w, x, y, z] = [qpos[3], qpos[4], qpos[5], qpos[6]];
        let n = (w * w + x * x + y * y + z * z).sqrt();
        let (w, x, y, z) = (w / n, x / n, y / n, z / n);
        let rotation = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        Base {
            position: [qpos[0], qpos[1], qpos[2]],
            rotation,
            roll: rotation[2][1].atan2(rotation[2][2]),
            pitch: (-rotation[2][0]).clamp(-1.0, 1.0).asin(),
            yaw: rotation[1][0].atan2(rotation[0][0]),
            angular_velocity: [qvel[3], qvel[4], qvel[5]],
            velocity: [qvel[0], qvel[1], qvel[2]],
        }
    }

    /// A base-frame vector in the world frame.
    pub fn to_world(self, v: &[f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }
}

/// A world vector seen in the frame turned by `yaw` about z.
pub fn to_heading(yaw: f64, v: &[f64; 3]) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
}

/// A heading-frame vector in the base frame, for a base with this roll and
/// pitch (the heading frame shares the base's yaw).
pub fn heading_to_base(roll: f64, pitch: f64, v: &[f64; 3]) -> [f64; 3] {
    // v_base = Rx(roll)^T Ry(pitch)^T v.
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    let u = [cp * v[0] - sp * v[2], v[1], sp * v[0] + cp * v[2]];
    [u[0], cr * u[1] + sr * u[2], -sr * u[1] + cr * u[2]]
}

/// `a` wrapped into `[-π, π)`.
pub fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    a - tau * ((a + std::f64::consts::PI) / tau).floor()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_to_base_undoes_the_base_tilt() {
        let (roll, pitch) = (0.2, -0.3);
        let v = [0.3, -0.1, -1.0];
        let b = heading_to_base(roll, pitch, &v);
        // Back to the heading frame: Ry(pitch) Rx(roll) b.
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let u = [b[0], cr * b[1] - sr * b[2], sr * b[1] + cr * b[2]];
        let w = [cp * u[0] + sp * u[2], u[1], -sp * u[0] + cp * u[2]];
        for (a, e) in w.iter().zip(v) {
            assert!((a - e).abs() < 1e-12, "{w:?}");
        }
    }

    #[test]
    fn angles_wrap_into_minus_pi_to_pi() {
        for (a, e) in [
            (0.1, 0.1),
            (7.0, 7.0 - std::f64::consts::TAU),
            (-4.0, -4.0 + std::f64::consts::TAU),
        ] {
            assert!((wrap_angle(a) - e).abs() < 1e-12);
        }
    }
}
