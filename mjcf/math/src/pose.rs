//! Rigid transforms.

use crate::{Mat3, Vec3, axis_angle, quat_to_mat, rpy_to_mat};

/// A rigid transform: a point p of this frame is `rot p + pos` in the parent frame.
///
/// ```
/// use dexforge_math::{Pose, Vec3};
/// let turn = Pose::about(Vec3::z(), std::f64::consts::FRAC_PI_2, [1.0, 0.0, 0.0]);
/// // A quarter turn about the vertical line through (1, 0, 0) takes the origin to (1, -1, 0).
/// assert!((turn.apply([0.0; 3]) - Vec3::new(1.0, -1.0, 0.0)).norm() < 1e-12);
/// assert!((turn.inverse().then(&turn).pos).norm() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation.
    pub rot: Mat3,
    /// Translation.
    pub pos: Vec3,
}

impl Pose {
    /// The identity.
    pub const IDENTITY: Pose = Pose {
        rot: Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        pos: Vec3::new(0.0, 0.0, 0.0),
    };

    /// A pose from a position and a quaternion (w, x, y, z), as MuJoCo stores both.
    pub fn from_quat(pos: impl Into<Vec3>, q: [f64; 4]) -> Pose {
        Pose {
            rot: quat_to_mat(q),
            pos: pos.into(),
        }
    }

    /// A pose from a position and roll-pitch-yaw (URDF: R = Rz(yaw) Ry(pitch) Rx(roll)).
    pub fn from_rpy(pos: impl Into<Vec3>, rpy: [f64; 3]) -> Pose {
        Pose {
            rot: rpy_to_mat(rpy),
            pos: pos.into(),
        }
    }

    /// A pure rotation.
    pub fn rotation(rot: Mat3) -> Pose {
        Pose {
            rot,
            pos: Vec3::zeros(),
        }
    }

    /// A pure translation.
    pub fn translation(pos: Vec3) -> Pose {
        Pose {
            rot: Mat3::identity(),
            pos,
        }
    }

    /// Rotation by `angle` about unit `axis` through point `at`.
    pub fn about(axis: impl Into<Vec3>, angle: f64, at: impl Into<Vec3>) -> Pose {
        let (axis, at) = (axis.into(), at.into());
        let rot = axis_angle(&axis, angle);
        // p -> R (p - at) + at
        Pose {
            rot,
            pos: at - rot * at,
        }
    }

    /// `self` then `other` (other expressed in self's frame).
    pub fn then(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            pos: self.rot * other.pos + self.pos,
        }
    }

    /// The inverse transform: `x.inverse().then(&x)` is the identity.
    pub fn inverse(&self) -> Pose {
        let rot = self.rot.transpose();
        Pose {
            rot,
            pos: -(rot * self.pos),
        }
    }

    /// A point of this frame in the parent frame.
    pub fn apply(&self, p: impl Into<Vec3>) -> Vec3 {
        self.rot * p.into() + self.pos
    }

    /// The pose a fraction `t` of the way to `other`: positions linearly, rotations along
    /// the shorter great arc (slerp).
    pub fn interpolate(&self, other: &Pose, t: f64) -> Pose {
        use nalgebra::{Rotation3, UnitQuaternion};
        let q =
            |m: &Mat3| UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
        let (a, b) = (q(&self.rot), q(&other.rot));
        // Rotations too close to opposite for a defined arc take the nearer end.
        let r = a
            .try_slerp(&b, t, 1e-9)
            .unwrap_or(if t < 0.5 { a } else { b });
        Pose {
            rot: r.to_rotation_matrix().into_inner(),
            pos: self.pos + (other.pos - self.pos) * t,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_halves_the_turn_and_the_shift() {
        let a = Pose::IDENTITY;
        let b = Pose::about(Vec3::z(), 1.0, [0.0; 3])
            .then(&Pose::translation(Vec3::new(2.0, 0.0, 0.0)));
        let m = a.interpolate(&b, 0.5);
        let half = Pose::about(Vec3::z(), 0.5, [0.0; 3]);
        assert!((m.rot - half.rot).norm() < 1e-12);
        assert!((m.pos - b.pos * 0.5).norm() < 1e-12);
        assert_eq!(a.interpolate(&b, 0.0).pos, a.pos);
        assert!((a.interpolate(&b, 1.0).rot - b.rot).norm() < 1e-12);
    }

    #[test]
    fn composition_matches_nalgebras_isometries() {
        let a = Pose::about([0.0, 0.6, 0.8], 0.7, [0.1, 0.2, 0.3]);
        let b = Pose::from_rpy([0.3, -0.1, 0.2], [0.4, 0.5, -0.6]);
        let iso = |p: &Pose| {
            nalgebra::IsometryMatrix3::from_parts(
                nalgebra::Translation3::from(p.pos),
                nalgebra::Rotation3::from_matrix_unchecked(p.rot),
            )
        };
        let ab = iso(&a) * iso(&b);
        let mine = a.then(&b);
        assert!((mine.rot - ab.rotation.matrix()).norm() < 1e-12);
        assert!((mine.pos - ab.translation.vector).norm() < 1e-12);
        let p = Vec3::new(0.3, -0.2, 0.9);
        assert!((mine.apply(p) - ab.transform_point(&p.into()).coords).norm() < 1e-12);
        let back = mine.inverse().then(&mine);
        assert!((back.rot - Mat3::identity()).norm() < 1e-12 && back.pos.norm() < 1e-12);
        assert_eq!(Pose::IDENTITY.then(&a), a);
        let q = crate::mat_to_quat(&a.rot);
        let from = Pose::from_quat(a.pos, q);
        assert!((from.rot - a.rot).norm() < 1e-12);
    }
}
