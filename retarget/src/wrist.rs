//! The wrist: the one transform that takes keypoints from a reader's frame into the robot
//! hand's frame, and the wrist pose that drives the hand's base joints.
//!
//! # The wrist frame
//! Readers hand over keypoints in metres in their own frame (a keypoint file's frame is
//! whatever its producer used; the glove readers give z up, see [`crate::glove`]). The wrist
//! frame of a right hand is built from three keypoints, whatever frame they come in:
//! - origin: keypoint 0, the wrist;
//! - z: from the wrist towards keypoint 9, the middle finger's base (along the fingers);
//! - y: the part of the wrist-to-keypoint-5 vector (the index finger's base) perpendicular to
//!   z, which points to the thumb side;
//! - x = y × z: the palm normal, out of the palm.
//!
//! # Into the robot's frame
//! The retargeter sees each keypoint p as `A Rᵀ (p - p0)` ([`to_robot_frame`]). Here R holds
//! the wrist frame's axes as columns, p0 is keypoint 0 and A is the config's `wrist_to_robot`
//! rotation, which gives the wrist frame's axes in the robot's base frame. A is the identity
//! for hands whose base frame has fingers along +z, the palm normal along +x and the thumb side
//! along +y, as dex-retargeting's hands (Allegro, Shadow, ...) do. The Adroit hand's base frame
//! has fingers +z, thumb side +x and palm normal -y, so its config turns by -90° about z (and
//! 6.3° about the palm normal: its config holds the wrist frame of the hand's own knuckles).
//!
//! # The wrist pose and the base
//! The wrist pose (R, p0) of each frame is where the tracked hand is. For Rokoko, that is the
//! hand bone, which a Coil Pro tracker places when one is worn. For BVH, it is the hand joint
//! after the skeleton root's motion. For keypoint files, it is keypoint 0. [`BaseFollower`]
//! turns these poses into values of a scene's base joints. The robot's wrist moves as the human
//! wrist has moved since the first frame, 1:1 in metres and expressed in the hand's own frame,
//! so where the person stood in the tracker's room does not matter. It starts from where the
//! task's reset put it.
//!
//! ```
//! use dexforge_retarget::wrist::{to_robot_frame, wrist_pose, IDENTITY};
//! let mut f = [[0.0; 3]; 21];
//! f[5] = [0.0, 0.02, 0.09]; // index base: thumb side (+y), up the fingers
//! f[9] = [0.0, 0.0, 0.09]; // middle base: straight up the fingers (+z)
//! f[8] = [0.01, 0.02, 0.17]; // index tip, slightly out of the palm (+x)
//! // The same hand moved 1 m along x: the keypoints the retargeter sees do not change.
//! let moved = f.map(|p| [p[0] + 1.0, p[1], p[2]]);
//! let w = wrist_pose(&moved).unwrap();
//! assert_eq!(<[f64; 3]>::from(w.pos), [1.0, 0.0, 0.0]);
//! let seen = to_robot_frame(&moved, &w, &IDENTITY);
//! assert!((0..3).all(|c| (seen[8][c] - f[8][c]).abs() < 1e-12));
//! ```

use crate::keypoints::Frame;
use crate::kinematics::{Kinematics, KinematicsError, Pose};
use dexforge_mjcf::math::{
    DampedLeastSquares, Mat3, MatX, Vec3, VecX, mat_to_quat, quat_from_wxyz,
};
pub use dexforge_mjcf::math::{angle_between, check_rotation};

/// A rotation matrix.
pub type Rotation = Mat3;

/// The identity rotation.
pub const IDENTITY: Rotation = Pose::IDENTITY.rot;

/// Smallest distance (m) of the index finger's base from the wrist-to-middle-finger axis for
/// which the wrist frame is defined.
pub const MIN_WIDTH: f64 = 1e-4;

/// Why no wrist frame could be built, or the base could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum WristError {
    /// Keypoints 0, 5 and 9 span no frame.
    #[error("no wrist frame: {0}")]
    Degenerate(String),
    /// A frame or joint the scene lacks.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// Inconsistent setup.
    #[error("{0}")]
    Setup(String),
}

/// The wrist frame of one keypoint frame (see the module docs), in the reader's frame: the
/// rotation's columns are the frame's axes and the position is keypoint 0.
pub fn wrist_pose(f: &Frame) -> Result<Pose, WristError> {
    let [w, index, middle] = [0, 5, 9].map(|k| Vec3::from(f[k]));
    let z = unit(middle - w, |mm| {
        format!("the middle finger's base (keypoint 9) is {mm:.2} mm from the wrist (keypoint 0)")
    })?;
    let v = index - w;
    let y = unit(v - z * v.dot(&z), |mm| {
        format!(
            "the index finger's base (keypoint 5) is {mm:.2} mm off the line from the wrist (keypoint 0) to the middle finger's base (keypoint 9)"
        )
    })?;
    let x = y.cross(&z);
    Ok(Pose {
        rot: Mat3::from_columns(&[x, y, z]),
        pos: w,
    })
}

/// `v` scaled to unit length, or a [`WristError::Degenerate`] saying `why(length in mm)` when
/// it is shorter than [`MIN_WIDTH`].
fn unit(v: Vec3, why: impl FnOnce(f64) -> String) -> Result<Vec3, WristError> {
    let length = v.norm();
    if length < MIN_WIDTH {
        return Err(WristError::Degenerate(why(1e3 * length)));
    }
    Ok(v * (1.0 / length))
}

/// The keypoints of `f` as the retargeter sees them: `wrist_to_robot · Rᵀ (p - p0)` for the
/// wrist pose `wrist = (R, p0)` of the same frame.
pub fn to_robot_frame(f: &Frame, wrist: &Pose, wrist_to_robot: &Rotation) -> Frame {
    let local = wrist.inverse();
    f.map(|p| (wrist_to_robot * local.apply(p)).into())
}

/// How the wrist has moved from pose `first` to pose `wrist`, expressed in the robot hand's
/// base frame (`wrist_to_robot` is the config's rotation): the hand's base frame at `start`
/// goes to `start.then(&moved(..))` (see the module docs).
pub fn moved(first: &Pose, wrist: &Pose, wrist_to_robot: &Rotation) -> Pose {
    let a = Pose::rotation(*wrist_to_robot);
    a.then(&first.inverse().then(wrist)).then(&a.inverse())
}

/// Base joint values for one frame, from [`BaseFollower::follow`].
#[derive(Clone, Debug, PartialEq)]
pub struct BaseTarget {
    /// Values of the base joints, in the order they were named.
    pub q: Vec<f64>,
    /// Distance (m) between the wrist's target position and where the joints put it (joint
    /// limits and missing degrees of freedom leave some motion unreachable).
    pub position_error: f64,
    /// Angle (rad) between the wrist's target orientation and the one reached.
    pub rotation_error: f64,
}

/// Lever (m) of the points that stand for the wrist's orientation in the base fit: an error
/// of 1 rad weighs as much as 0.1 m.
const LEVER: f64 = 0.1;

/// The base fit's solver: barely damped (the joints' limits bound the motion), no step limit.
const FIT: DampedLeastSquares = DampedLeastSquares {
    lambda: 3.162_277_660_168_379_5e-5, // λ² = 1e-9
    max_step: None,
};

/// Drives a scene's base joints so that the frame carrying the hand follows the human wrist.
pub struct BaseFollower {
    kin: Kinematics,
    parent: usize,
    offset: Pose,
    base: Vec<usize>,
    q: Vec<f64>,
    start: Pose,
    first: Option<Pose>,
    to_robot: Rotation,
}

impl BaseFollower {
    /// A follower for the scene tree `kin` (e.g. [`Kinematics::from_mujoco`] from the body
    /// that holds the arm's joints). The hand hangs from `link` (Adroit: `wrist`), and what
    /// follows the wrist is that link's placement, before its own joints: the hand's base
    /// frame. The joints in `base` are driven. `q0` holds every joint's value at the start (the
    /// task's reset), and the joints not in `base` stay there. `wrist_to_robot` is the config's
    /// rotation (see the module docs).
    pub fn new(
        kin: Kinematics,
        link: &str,
        base: &[String],
        q0: &[f64],
        wrist_to_robot: Rotation,
    ) -> Result<BaseFollower, WristError> {
        let (index, _) = kin.frame(link)?;
        let l = &kin.links[index];
        let parent = l.parent.ok_or_else(|| {
            WristError::Setup(format!(
                "'{link}' is the root of the tree; nothing above it moves it"
            ))
        })?;
        if q0.len() != kin.dof() {
            return Err(WristError::Setup(format!(
                "{} start values for {} joints",
                q0.len(),
                kin.dof()
            )));
        }
        let base = base
            .iter()
            .map(|n| {
                kin.joint_index(n)
                    .ok_or_else(|| KinematicsError::UnknownFrame(format!("joint {n}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        check_rotation(&wrist_to_robot)
            .map_err(|m| WristError::Setup(format!("wrist_to_robot: {m}")))?;
        let offset = l.offset;
        let start = kin.forward(q0)[parent].then(&offset);
        Ok(BaseFollower {
            kin,
            parent,
            offset,
            base,
            q: q0.to_vec(),
            start,
            first: None,
            to_robot: wrist_to_robot,
        })
    }

    /// A follower for a compiled scene in the state `qpos` (e.g. right after a task's reset).
    /// The tree is the one under the top body above `link`, below the world. It drives every
    /// joint of that tree that is not one of the hand's `hand_joints`: the scene's base joints,
    /// which may be none ([`BaseFollower::joints`] is then empty).
    pub fn for_scene(
        model: &dexforge_mjcf::mujoco_rs::prelude::MjModel,
        qpos: &[f64],
        link: &str,
        hand_joints: &[String],
        wrist_to_robot: Rotation,
    ) -> Result<BaseFollower, WristError> {
        use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;
        let body = model
            .name_to_id(O::mjOBJ_BODY, link)
            .ok_or_else(|| KinematicsError::UnknownFrame(link.into()))?;
        let top = model.body_rootid()[body] as usize;
        let root = model.id_to_name(O::mjOBJ_BODY, top).unwrap_or("");
        let kin = Kinematics::from_mujoco(model, root)?;
        let mut q0 = Vec::with_capacity(kin.dof());
        for j in &kin.joints {
            let id = model
                .name_to_id(O::mjOBJ_JOINT, &j.name)
                .ok_or_else(|| KinematicsError::UnknownFrame(format!("joint {}", j.name)))?;
            let adr = model.jnt_qposadr()[id] as usize;
            q0.push(*qpos.get(adr).ok_or_else(|| {
                WristError::Setup(format!(
                    "qpos has {} values, joint {} needs {adr}",
                    qpos.len(),
                    j.name
                ))
            })?);
        }
        let base: Vec<String> = kin
            .joints
            .iter()
            .map(|j| j.name.clone())
            .filter(|n| !hand_joints.contains(n))
            .collect();
        BaseFollower::new(kin, link, &base, &q0, wrist_to_robot)
    }

    /// The joints it drives, in the order of [`BaseTarget::q`].
    pub fn joints(&self) -> Vec<String> {
        self.base
            .iter()
            .map(|&j| self.kin.joints[j].name.clone())
            .collect()
    }

    /// Takes `origin` as the wrist pose that maps to the start ([`BaseFollower::start`]) from
    /// now on, in place of the first pose followed: a live session's calibration. The joints
    /// go on from where they are.
    pub fn set_origin(&mut self, origin: Pose) {
        self.first = Some(origin);
    }

    /// The base joints' values of the last fit (their start values before the first), in the
    /// order of [`BaseFollower::joints`].
    pub fn base_q(&self) -> Vec<f64> {
        self.base.iter().map(|&j| self.q[j]).collect()
    }

    /// Where the hand's base frame is at the start.
    pub fn start(&self) -> Pose {
        self.start
    }

    /// The hand's base frame for joint values `q`.
    pub fn frame_at(&self, q: &[f64]) -> Pose {
        self.kin.forward(q)[self.parent].then(&self.offset)
    }

    /// Where the hand's base frame should be for wrist pose `wrist`: the start, moved as the
    /// wrist has moved since the first pose followed.
    pub fn target(&mut self, wrist: &Pose) -> Pose {
        let first = *self.first.get_or_insert(*wrist);
        self.start.then(&moved(&first, wrist, &self.to_robot))
    }

    /// Base joint values that bring the hand's base frame to [`BaseFollower::target`] for
    /// `wrist`: a damped Gauss-Newton fit of the frame's origin and two points a lever away
    /// along its x and y axes, within the joints' limits, warm-started from the previous frame.
    pub fn follow(&mut self, wrist: &Pose) -> BaseTarget {
        let target = self.target(wrist);
        let points = [Vec3::zeros(), Vec3::x() * LEVER, Vec3::y() * LEVER];
        let goal = points.map(|p| target.apply(p));
        let n = self.base.len();
        // The three points' offsets stacked: a 9 x n least-squares problem.
        let (mut jac, mut r) = (MatX::zeros(9, n), VecX::zeros(9));
        for _ in 0..50 {
            if n == 0 {
                break;
            }
            let poses = self.kin.forward(&self.q);
            let frame = poses[self.parent].then(&self.offset);
            for (i, (p, g)) in points.iter().zip(&goal).enumerate() {
                let at = frame.apply(*p);
                r.fixed_rows_mut::<3>(3 * i).copy_from(&(g - at));
                let cols = self.kin.jacobian(&poses, &self.q, self.parent, &at);
                for (c, &j) in self.base.iter().enumerate() {
                    jac.fixed_view_mut::<3, 1>(3 * i, c).copy_from(&cols[j]);
                }
            }
            let Some(dq) = FIT.step(&jac, &r) else {
                break;
            };
            let mut moved = 0.0f64;
            for (&j, d) in self.base.iter().zip(&dq) {
                let range = self.kin.joints[j].range;
                let next = (self.q[j] + d).clamp(range[0], range[1]);
                moved = moved.max((next - self.q[j]).abs());
                self.q[j] = next;
            }
            if moved < 1e-12 {
                break;
            }
        }
        let reached = self.frame_at(&self.q);
        BaseTarget {
            q: self.base.iter().map(|&j| self.q[j]).collect(),
            position_error: (reached.pos - target.pos).norm(),
            rotation_error: angle_between(&target.rot, &reached.rot),
        }
    }
}

/// Writes wrist poses as rows of (x, y, z, qw, qx, qy, qz).
pub fn pose_rows(poses: &[Pose]) -> Vec<f64> {
    poses
        .iter()
        .flat_map(|p| {
            let q = mat_to_quat(&p.rot);
            [p.pos[0], p.pos[1], p.pos[2], q[0], q[1], q[2], q[3]]
        })
        .collect()
}

/// Reads wrist poses from rows of (x, y, z, qw, qx, qy, qz); refuses non-finite values and
/// quaternions far from unit length, naming the row.
pub fn poses_from_rows(rows: &[f64]) -> Result<Vec<Pose>, String> {
    if rows.len() % 7 != 0 {
        return Err(format!(
            "{} values is not a whole number of 7-value poses",
            rows.len()
        ));
    }
    rows.chunks(7)
        .enumerate()
        .map(|(t, r)| {
            if let Some(v) = r.iter().find(|v| !v.is_finite()) {
                return Err(format!("frame {t}: value {v} is not finite"));
            }
            let q = [r[3], r[4], r[5], r[6]];
            let n = quat_from_wxyz(q).norm();
            if (n - 1.0).abs() > 1e-3 {
                return Err(format!(
                    "frame {t}: quaternion of length {n:.4}, not a unit quaternion"
                ));
            }
            Ok(Pose::from_quat([r[0], r[1], r[2]], q))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dexforge_mjcf::math::mat3_from_rows;

    fn hand() -> Frame {
        // A right hand with fingers along +z and the thumb side +y, so the palm faces +x; the
        // fingers curl a little out of the palm.
        let mut f = [[0.0; 3]; 21];
        let across = [0.04, 0.02, 0.0, -0.02, -0.035]; // thumb to little finger
        for (finger, y) in across.iter().enumerate() {
            let base = if finger == 0 { 0.02 } else { 0.09 };
            for j in 0..4 {
                f[1 + 4 * finger + j] = [0.005 * j as f64, *y, base + 0.025 * j as f64];
            }
        }
        f
    }

    fn turned(f: &Frame, m: &Pose) -> Frame {
        f.map(|p| m.apply(p).into())
    }

    #[test]
    fn the_wrist_frame_follows_the_hand_and_the_seen_keypoints_do_not() {
        let f = hand();
        let w = wrist_pose(&f).unwrap();
        assert!(angle_between(&w.rot, &IDENTITY) < 1e-12, "{:?}", w.rot);
        let n = (0.3f64 * 0.3 + 0.5 * 0.5 + 0.8 * 0.8).sqrt();
        let m = Pose::about([0.3 / n, -0.5 / n, 0.8 / n], 1.1, [0.2, 0.1, 0.0]).then(&Pose {
            rot: IDENTITY,
            pos: [0.4, -1.0, 0.7].into(),
        });
        let moved = turned(&f, &m);
        let wm = wrist_pose(&moved).unwrap();
        let expect = m.then(&w);
        assert!(angle_between(&wm.rot, &expect.rot) < 1e-12);
        assert!((0..3).all(|c| (wm.pos[c] - expect.pos[c]).abs() < 1e-12));
        let a = mat3_from_rows(&[[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        let (seen, seen_moved) = (to_robot_frame(&f, &w, &a), to_robot_frame(&moved, &wm, &a));
        for k in 0..21 {
            for c in 0..3 {
                assert!((seen[k][c] - seen_moved[k][c]).abs() < 1e-12);
            }
        }
        // A: thumb side (+y) to +x, palm normal (+x) to -y, fingers stay +z.
        assert!((seen[4][0] - 0.04).abs() < 1e-12, "{:?}", seen[4]);
        assert!((seen[12][1] + 0.015).abs() < 1e-12 && (seen[12][2] - 0.165).abs() < 1e-12);
    }

    #[test]
    fn degenerate_hands_and_bad_rotations_are_explained() {
        let mut f = hand();
        f[9] = f[0];
        let e = wrist_pose(&f).unwrap_err().to_string();
        assert!(e.contains("keypoint 9") && e.contains("0.00 mm"), "{e}");
        let mut f = hand();
        f[5] = [0.0, 0.0, 0.05];
        let e = wrist_pose(&f).unwrap_err().to_string();
        assert!(
            e.contains("keypoint 5") && e.contains("off the line"),
            "{e}"
        );
        let mirror = mat3_from_rows(&[[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(
            check_rotation(&mirror)
                .unwrap_err()
                .to_string()
                .contains("determinant")
        );
        let stretched = mat3_from_rows(&[[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(check_rotation(&stretched).is_err());
    }

    #[test]
    fn pose_rows_round_trip_and_refuse_bad_rows() {
        let p = Pose::about([0.0, 0.6, 0.8], 0.7, [0.1, 0.2, 0.3]);
        let back = poses_from_rows(&pose_rows(&[p, Pose::IDENTITY])).unwrap();
        assert!(angle_between(&back[0].rot, &p.rot) < 1e-12);
        assert!((0..3).all(|c| (back[0].pos[c] - p.pos[c]).abs() < 1e-15));
        let mut rows = pose_rows(&[p, p]);
        rows[10] = 3.0;
        assert!(
            poses_from_rows(&rows)
                .unwrap_err()
                .contains("frame 1: quaternion")
        );
        rows[10] = f64::NAN;
        assert!(poses_from_rows(&rows).unwrap_err().contains("frame 1"));
        assert!(
            poses_from_rows(&rows[..9])
                .unwrap_err()
                .contains("whole number")
        );
    }
}
