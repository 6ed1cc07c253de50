//! Orientation arithmetic shared by the crates that read MJCF orientations.

/// Rotation matrix (row-major) of a quaternion (w, x, y, z), normalised first; the identity
/// for a zero quaternion.
///
/// ```
/// let m = dexforge_mjcf::quat_to_mat([0.5f64.sqrt(), 0.0, 0.0, 0.5f64.sqrt()]); // 90° about z
/// assert!((m[1][0] - 1.0).abs() < 1e-12 && (m[0][1] + 1.0).abs() < 1e-12);
/// ```
pub fn quat_to_mat(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    let n = w * w + x * x + y * y + z * z;
    if n <= f64::EPSILON {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let s = 2.0 / n;
    let (sx, sy, sz) = (x * s, y * s, z * s);
    [
        [1.0 - (y * sy + z * sz), x * sy - w * sz, x * sz + w * sy],
        [x * sy + w * sz, 1.0 - (x * sx + z * sz), y * sz - w * sx],
        [x * sz - w * sy, y * sz + w * sx, 1.0 - (x * sx + y * sy)],
    ]
}

/// Unit quaternion (w, x, y, z) of a rotation matrix (row-major), the inverse of
/// [`quat_to_mat`].
///
/// ```
/// use dexforge_mjcf::{mat_to_quat, quat_to_mat};
/// let q = [0.8f64.sqrt(), 0.0, 0.2f64.sqrt(), 0.0];
/// let back = mat_to_quat(quat_to_mat(q));
/// assert!((0..4).all(|i| (back[i] - q[i]).abs() < 1e-12));
/// ```
pub fn mat_to_quat(m: [[f64; 3]; 3]) -> [f64; 4] {
    let t = m[0][0] + m[1][1] + m[2][2];
    let q = if t > 0.0 {
        let s = 0.5 / (t + 1.0).sqrt();
        [
            0.25 / s,
            (m[2][1] - m[1][2]) * s,
            (m[0][2] - m[2][0]) * s,
            (m[1][0] - m[0][1]) * s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt();
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt();
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}
