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
