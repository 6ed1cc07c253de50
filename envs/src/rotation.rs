//! Rotation conversions used by observations and resets (quaternions are w, x, y, z).
//!
//! Euler angles (a, b, c) are intrinsic x-y-z rotations, R = Rx(a) Ry(b) Rz(c): MuJoCo's
//! `euler="a b c"` with the default `eulerseq="xyz"`, and the convention of the DAPG
//! reference environments' observations and pen targets.

pub use dexforge_mjcf::quat_to_mat;

/// Intrinsic x-y-z Euler angles of a rotation matrix (the inverse of [`euler_to_quat`]).
pub fn mat_to_euler(m: [[f64; 3]; 3]) -> [f64; 3] {
    let cy = (m[2][2] * m[2][2] + m[1][2] * m[1][2]).sqrt();
    if cy > 4.0 * f64::EPSILON {
        [
            -(m[1][2]).atan2(m[2][2]),
            -(-m[0][2]).atan2(cy),
            -(m[0][1]).atan2(m[0][0]),
        ]
    } else {
        [0.0, -(-m[0][2]).atan2(cy), -(-m[1][0]).atan2(m[1][1])]
    }
}

/// Euler angles of a quaternion.
pub fn quat_to_euler(q: [f64; 4]) -> [f64; 3] {
    mat_to_euler(quat_to_mat(q))
}

/// Quaternion of intrinsic x-y-z Euler angles (a rotation about x, then the new y, then z).
pub fn euler_to_quat(e: [f64; 3]) -> [f64; 4] {
    let (hx, hy, hz) = (e[0] / 2.0, e[1] / 2.0, e[2] / 2.0);
    let (sx, cx) = hx.sin_cos();
    let (sy, cy) = hy.sin_cos();
    let (sz, cz) = hz.sin_cos();
    [
        cx * cy * cz - sx * sy * sz,
        sx * cy * cz + cx * sy * sz,
        cx * sy * cz - sx * cy * sz,
        cx * cy * sz + sx * sy * cz,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trips_and_matches_axis_rotations() {
        for e in [[0.3, -0.2, 0.9], [-1.0, 0.7, 0.0], [0.0, 0.0, 3.0]] {
            let back = quat_to_euler(euler_to_quat(e));
            for i in 0..3 {
                assert!((back[i] - e[i]).abs() < 1e-12, "{e:?} -> {back:?}");
            }
        }
        // A pure rotation about x by a: quaternion (cos a/2, sin a/2, 0, 0).
        let q = euler_to_quat([0.5, 0.0, 0.0]);
        assert!((q[0] - 0.25f64.cos()).abs() < 1e-15 && (q[1] - 0.25f64.sin()).abs() < 1e-15);
    }
}
