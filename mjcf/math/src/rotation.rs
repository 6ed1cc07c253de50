//! Rotation conversions: quaternions (w, x, y, z), matrices, intrinsic x-y-z Euler angles,
//! axis rotations and roll-pitch-yaw.

use crate::{Mat3, UnitQuat, Vec3};

/// Rotation matrix of a quaternion (w, x, y, z), normalised first; the identity for a zero
/// quaternion.
///
/// ```
/// let m = dexforge_math::quat_to_mat([0.5f64.sqrt(), 0.0, 0.0, 0.5f64.sqrt()]); // 90° about z
/// assert!((m[(1, 0)] - 1.0).abs() < 1e-12 && (m[(0, 1)] + 1.0).abs() < 1e-12);
/// ```
pub fn quat_to_mat(q: [f64; 4]) -> Mat3 {
    let [w, x, y, z] = q;
    let n = w * w + x * x + y * y + z * z;
    if n <= f64::EPSILON {
        return Mat3::identity();
    }
    let s = 2.0 / n;
    let (sx, sy, sz) = (x * s, y * s, z * s);
    Mat3::new(
        1.0 - (y * sy + z * sz),
        x * sy - w * sz,
        x * sz + w * sy,
        x * sy + w * sz,
        1.0 - (x * sx + z * sz),
        y * sz - w * sx,
        x * sz - w * sy,
        y * sz + w * sx,
        1.0 - (x * sx + y * sy),
    )
}

/// Unit quaternion (w, x, y, z) of a rotation matrix, the inverse of [`quat_to_mat`].
///
/// ```
/// use dexforge_math::{mat_to_quat, quat_to_mat};
/// let q = [0.8f64.sqrt(), 0.0, 0.2f64.sqrt(), 0.0];
/// let back = mat_to_quat(&quat_to_mat(q));
/// assert!((0..4).all(|i| (back[i] - q[i]).abs() < 1e-12));
/// ```
pub fn mat_to_quat(m: &Mat3) -> [f64; 4] {
    let e = |r: usize, c: usize| m[(r, c)];
    let t = e(0, 0) + e(1, 1) + e(2, 2);
    // Shepperd's method: divide by the largest of the four candidates for accuracy.
    let q = if t > 0.0 {
        let s = 0.5 / (t + 1.0).sqrt();
        [
            0.25 / s,
            (e(2, 1) - e(1, 2)) * s,
            (e(0, 2) - e(2, 0)) * s,
            (e(1, 0) - e(0, 1)) * s,
        ]
    } else if e(0, 0) > e(1, 1) && e(0, 0) > e(2, 2) {
        let s = 2.0 * (1.0 + e(0, 0) - e(1, 1) - e(2, 2)).sqrt();
        [
            (e(2, 1) - e(1, 2)) / s,
            0.25 * s,
            (e(0, 1) + e(1, 0)) / s,
            (e(0, 2) + e(2, 0)) / s,
        ]
    } else if e(1, 1) > e(2, 2) {
        let s = 2.0 * (1.0 + e(1, 1) - e(0, 0) - e(2, 2)).sqrt();
        [
            (e(0, 2) - e(2, 0)) / s,
            (e(0, 1) + e(1, 0)) / s,
            0.25 * s,
            (e(1, 2) + e(2, 1)) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + e(2, 2) - e(0, 0) - e(1, 1)).sqrt();
        [
            (e(1, 0) - e(0, 1)) / s,
            (e(0, 2) + e(2, 0)) / s,
            (e(1, 2) + e(2, 1)) / s,
            0.25 * s,
        ]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Intrinsic x-y-z Euler angles of a rotation matrix (the inverse of [`euler_to_quat`]).
pub fn mat_to_euler(m: &Mat3) -> [f64; 3] {
    let e = |r: usize, c: usize| m[(r, c)];
    let cy = (e(2, 2) * e(2, 2) + e(1, 2) * e(1, 2)).sqrt();
    if cy > 4.0 * f64::EPSILON {
        [
            -(e(1, 2)).atan2(e(2, 2)),
            -(-e(0, 2)).atan2(cy),
            -(e(0, 1)).atan2(e(0, 0)),
        ]
    } else {
        [0.0, -(-e(0, 2)).atan2(cy), -(-e(1, 0)).atan2(e(1, 1))]
    }
}

/// Intrinsic x-y-z Euler angles of a quaternion (w, x, y, z).
pub fn quat_to_euler(q: [f64; 4]) -> [f64; 3] {
    mat_to_euler(&quat_to_mat(q))
}

/// Quaternion (w, x, y, z) of intrinsic x-y-z Euler angles (a rotation about x, then the new
/// y, then z).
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

/// Rotation about x by `a` radians.
pub fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y by `a` radians.
pub fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z by `a` radians.
pub fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Rotation about coordinate axis `axis` (0: x, 1: y, 2: z) by `a` radians.
///
/// # Panics
/// If `axis` is not 0, 1 or 2.
pub fn rot_axis(axis: usize, a: f64) -> Mat3 {
    match axis {
        0 => rot_x(a),
        1 => rot_y(a),
        2 => rot_z(a),
        _ => panic!("coordinate axis {axis} (0, 1 or 2)"),
    }
}

/// Rotation by `angle` radians about the unit vector `axis` (Rodrigues' formula).
pub fn axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let (x, y, z) = (axis[0], axis[1], axis[2]);
    let t = 1.0 - c;
    Mat3::new(
        c + x * x * t,
        x * y * t - z * s,
        x * z * t + y * s,
        y * x * t + z * s,
        c + y * y * t,
        y * z * t - x * s,
        z * x * t - y * s,
        z * y * t + x * s,
        c + z * z * t,
    )
}

/// Rotation of roll-pitch-yaw angles as URDF gives them: R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy_to_mat(rpy: [f64; 3]) -> Mat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Angle (rad) of the rotation taking `a` to `b` (accurate near zero, unlike an arccosine of
/// the trace alone).
pub fn angle_between(a: &Mat3, b: &Mat3) -> f64 {
    // r = aᵀ b; cos from its trace, sin from its skew part.
    let r = a.tr_mul(b);
    let cos = 0.5 * (r.trace() - 1.0);
    let skew = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    (0.5 * skew.norm()).atan2(cos)
}

/// The rotation vector (unit axis times angle in [0, π], world frame) of the shorter rotation
/// taking orientation `from` to `to`: the logarithm of `to from⁻¹`.
///
/// The angle comes from an arctangent of the vector and scalar parts, accurate near zero,
/// where nalgebra's `scaled_axis` (an arccosine of the scalar part) loses half its digits.
///
/// ```
/// use dexforge_math::{UnitQuat, Vec3, rotation_vector};
/// let (a, b) = (UnitQuat::identity(), UnitQuat::from_axis_angle(&Vec3::z_axis(), 0.3));
/// assert!((rotation_vector(&a, &b) - Vec3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
/// ```
pub fn rotation_vector(from: &UnitQuat, to: &UnitQuat) -> Vec3 {
    let mut q = (to * from.inverse()).into_inner();
    if q.w < 0.0 {
        q = -q;
    }
    let v = q.imag();
    let s = v.norm();
    if s < 1e-12 {
        return Vec3::zeros();
    }
    v / s * (2.0 * s.atan2(q.w))
}

/// Why a matrix is not a rotation ([`check_rotation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotARotation {
    /// Rows `rows.0` and `rows.1` are not orthonormal: their dot product is `dot`.
    NotOrthonormal {
        /// The two rows (the same row twice: its length is not 1).
        rows: (usize, usize),
        /// Their dot product.
        dot: f64,
    },
    /// The determinant is -1: a mirror.
    Mirror,
}

impl std::fmt::Display for NotARotation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotARotation::NotOrthonormal { rows: (r, c), dot } => {
                write!(
                    f,
                    "rows {r} and {c} are not orthonormal (dot product {dot})"
                )
            }
            NotARotation::Mirror => write!(f, "its determinant is -1 (a mirror, not a rotation)"),
        }
    }
}

impl std::error::Error for NotARotation {}

/// Checks that `m` is a rotation (orthonormal rows, determinant +1) to within 1e-6; the error
/// says what is wrong.
pub fn check_rotation(m: &Mat3) -> Result<(), NotARotation> {
    for r in 0..3 {
        for c in 0..3 {
            let want = if r == c { 1.0 } else { 0.0 };
            let dot = m.row(r).dot(&m.row(c));
            if (dot - want).abs() > 1e-6 {
                return Err(NotARotation::NotOrthonormal { rows: (r, c), dot });
            }
        }
    }
    if m.determinant() < 0.0 {
        return Err(NotARotation::Mirror);
    }
    Ok(())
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
            // Intrinsic x-y-z: R = Rx(a) Ry(b) Rz(c).
            let m = rot_x(e[0]) * rot_y(e[1]) * rot_z(e[2]);
            assert!((quat_to_mat(euler_to_quat(e)) - m).norm() < 1e-12);
        }
        // A pure rotation about x by a: quaternion (cos a/2, sin a/2, 0, 0).
        let q = euler_to_quat([0.5, 0.0, 0.0]);
        assert!((q[0] - 0.25f64.cos()).abs() < 1e-15 && (q[1] - 0.25f64.sin()).abs() < 1e-15);
    }

    #[test]
    fn rotations_agree_with_nalgebras() {
        let axis = Vec3::new(0.3, -0.5, 0.8).normalize();
        let mine = axis_angle(&axis, 1.1);
        let theirs =
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), 1.1);
        assert!((mine - theirs.matrix()).norm() < 1e-12);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&theirs);
        let wxyz = crate::quat_to_wxyz(&q);
        assert!((quat_to_mat(wxyz) - mine).norm() < 1e-12);
        assert!((angle_between(&Mat3::identity(), &mine) - 1.1).abs() < 1e-12);
        let rpy = rpy_to_mat([0.2, -0.4, 0.9]);
        assert!((rpy - rot_z(0.9) * rot_y(-0.4) * rot_x(0.2)).norm() < 1e-12);
        for (i, r) in [rot_x(0.4), rot_y(0.4), rot_z(0.4)].iter().enumerate() {
            assert_eq!(rot_axis(i, 0.4), *r);
        }
    }

    #[test]
    fn rotation_vectors_agree_with_nalgebras_and_take_the_shorter_way() {
        let from = UnitQuat::from_euler_angles(0.3, -0.2, 0.9);
        for (axis, angle) in [
            (Vec3::new(0.3, -0.5, 0.8), 1.1),
            (Vec3::x(), 3.0),
            (Vec3::y(), 1e-9),
        ] {
            let turn = UnitQuat::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let v = rotation_vector(&from, &(turn * from));
            assert!((v - turn.scaled_axis()).norm() < 1e-9, "{v:?}");
            assert!((v.norm() - angle).abs() < 1e-12 * angle.max(1.0));
        }
        // Past a half turn the other way round is shorter; q and -q are one orientation.
        let far = UnitQuat::from_axis_angle(&Vec3::z_axis(), 4.0);
        let v = rotation_vector(&UnitQuat::identity(), &far);
        assert!((v - Vec3::new(0.0, 0.0, 4.0 - std::f64::consts::TAU)).norm() < 1e-12);
        let neg = UnitQuat::new_unchecked(-far.into_inner());
        assert_eq!(rotation_vector(&UnitQuat::identity(), &neg), v);
        assert_eq!(rotation_vector(&from, &from), Vec3::zeros());
    }

    #[test]
    fn matrix_to_quaternion_handles_every_branch() {
        // Half turns about x, y and z take the three non-trace branches.
        for q in [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.1, 0.7, -0.1, 0.7],
        ] {
            let back = quat_to_mat(mat_to_quat(&quat_to_mat(q)).map(|x| x));
            assert!((back - quat_to_mat(q)).norm() < 1e-12, "{q:?}");
        }
    }

    #[test]
    fn check_rotation_explains_what_is_wrong() {
        assert!(check_rotation(&rot_z(0.3)).is_ok());
        let mirror = Mat3::from_diagonal(&Vec3::new(-1.0, 1.0, 1.0));
        assert_eq!(check_rotation(&mirror), Err(NotARotation::Mirror));
        assert!(
            check_rotation(&mirror)
                .unwrap_err()
                .to_string()
                .contains("determinant")
        );
        let stretched = Mat3::from_diagonal(&Vec3::new(2.0, 1.0, 1.0));
        assert_eq!(
            check_rotation(&stretched),
            Err(NotARotation::NotOrthonormal {
                rows: (0, 0),
                dot: 4.0
            })
        );
        assert!(
            check_rotation(&stretched)
                .unwrap_err()
                .to_string()
                .contains("rows 0 and 0")
        );
    }
}
