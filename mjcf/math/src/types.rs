//! The vocabulary's types (nalgebra's, at f64) and their conversions to and from the arrays
//! MuJoCo hands out, with the small point and camera helpers.

/// A 3-vector.
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3x3 matrix (a rotation where the name says so).
pub type Mat3 = nalgebra::Matrix3<f64>;
/// A quaternion (nalgebra's storage order is x, y, z, w; see [`quat_from_wxyz`]).
pub type Quat = nalgebra::Quaternion<f64>;
/// A unit quaternion: an orientation (`UnitQuat::new_normalize(quat_from_wxyz(q))`).
pub type UnitQuat = nalgebra::UnitQuaternion<f64>;
/// A dynamically sized matrix, for Jacobians and normal equations.
pub type MatX = nalgebra::DMatrix<f64>;
/// A dynamically sized vector.
pub type VecX = nalgebra::DVector<f64>;

/// The matrix of MuJoCo's row-major 9 values (`xmat`, `site_xmat`, ...).
pub fn mat3_from_row_major(m: &[f64; 9]) -> Mat3 {
    Mat3::from_row_slice(m)
}

/// MuJoCo's row-major 9 values of a matrix.
pub fn mat3_to_row_major(m: &Mat3) -> [f64; 9] {
    std::array::from_fn(|i| m[(i / 3, i % 3)])
}

/// The matrix with rows `r`.
pub fn mat3_from_rows(r: &[[f64; 3]; 3]) -> Mat3 {
    Mat3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    )
}

/// The rows of a matrix.
pub fn mat3_to_rows(m: &Mat3) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// nalgebra's quaternion of MuJoCo's (w, x, y, z).
pub fn quat_from_wxyz(q: [f64; 4]) -> Quat {
    Quat::new(q[0], q[1], q[2], q[3])
}

/// MuJoCo's (w, x, y, z) of a quaternion.
pub fn quat_to_wxyz(q: &Quat) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Euclidean distance between two points as MuJoCo's data hands them out.
///
/// ```
/// assert_eq!(dexforge_math::dist([1.0, 2.0, 3.0], [1.0, 5.0, 7.0]), 5.0);
/// ```
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (Vec3::from(a) - Vec3::from(b)).norm()
}

/// The x and y axes (MJCF `xyaxes`, 6 values) of a camera at `pos` looking at `target`, with
/// the image's up towards world +z (+y when looking straight up or down).
///
/// ```
/// let a = dexforge_math::look_at([0.0, -1.0, 0.0], [0.0, 0.0, 0.0]);
/// // Looking along +y: image right is +x, image up is +z.
/// assert_eq!(a, [1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
/// ```
pub fn look_at(pos: [f64; 3], target: [f64; 3]) -> [f64; 6] {
    // The camera looks along its -z axis.
    let z = (Vec3::from(pos) - Vec3::from(target)).normalize();
    let up = if z[2].abs() > 0.99 {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let x = up.cross(&z).normalize();
    let y = z.cross(&x);
    [x[0], x[1], x[2], y[0], y[1], y[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_conversions_keep_mujocos_row_major_order() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let m = mat3_from_row_major(&a);
        assert_eq!(m[(0, 1)], 2.0);
        assert_eq!(m[(1, 0)], 4.0);
        assert_eq!(mat3_to_row_major(&m), a);
        let rows = mat3_to_rows(&m);
        assert_eq!(rows[2], [7.0, 8.0, 9.0]);
        assert_eq!(mat3_from_rows(&rows), m);
        let q = quat_from_wxyz([0.1, 0.2, 0.3, 0.4]);
        assert_eq!((q.w, q.i, q.j, q.k), (0.1, 0.2, 0.3, 0.4));
        assert_eq!(quat_to_wxyz(&q), [0.1, 0.2, 0.3, 0.4]);
    }

    #[test]
    fn look_at_gives_a_right_handed_frame_facing_the_target() {
        let (pos, target) = ([-0.75, -0.6, 0.65], [0.0, 0.05, 0.05]);
        let a = look_at(pos, target);
        let (x, y) = (Vec3::new(a[0], a[1], a[2]), Vec3::new(a[3], a[4], a[5]));
        let view = (Vec3::from(target) - Vec3::from(pos)).normalize();
        assert!((x.norm() - 1.0).abs() < 1e-12 && (y.norm() - 1.0).abs() < 1e-12);
        assert!(x.dot(&y).abs() < 1e-12);
        // -z = x × y points at the target; up has a positive world z.
        assert!((x.cross(&y) + view).norm() < 1e-12);
        assert!(y[2] > 0.0);
        // Straight down: up falls back to +y.
        let d = look_at([0.0, 0.0, 1.0], [0.0; 3]);
        assert_eq!([d[3], d[4], d[5]], [0.0, 1.0, 0.0]);
    }
}
