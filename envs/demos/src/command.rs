//! How hand motion becomes a task's actions, written once for every recorder (`dexforge
//! record` from a finished recording, `dexforge teleop` and Python's `teleop.Session` live):
//! the hand joints' retargeted values and, when known, the wrist pose of each frame go in; one
//! normalised action of the task comes out.
//!
//! - The DAPG and tool tasks (and task files on the Adroit hand): PID servo controllers
//!   ([`ServoController`]) drive the hand joints to their targets, and the task's base joints
//!   (the arm above the hand's `wrist` body) to where [`BaseFollower`] puts the hand's base
//!   frame as the wrist has moved since its origin.
//! - The twin (`orca-*`): the action is the end-effector (flange) target pose, 7-D, which the
//!   task's own IK follows, then the 17 ORCA joint targets (the shipped ORCA config's hand).

use dexforge_envs::servo::ServoController;
use dexforge_envs::twin;
use dexforge_envs::{Env, Family};
use dexforge_retarget::config::Config;
use dexforge_retarget::kinematics::{Kinematics, Pose};
use dexforge_retarget::wrist::{BaseFollower, Rotation};

use crate::Error;

fn invalid(e: impl std::fmt::Display) -> Error {
    Error::Invalid(e.to_string())
}

/// The hand that `env`'s task simulates, as the retargeter sees it, with its shipped config:
/// the twin's ORCA hand under its own names and the ORCA config, or the Adroit hand (the tree
/// below the scene's `wrist` body) and the Adroit config.
pub fn hand_for(env: &Env) -> Result<(Kinematics, Config), Error> {
    if env.spec().family == Family::Twin {
        let hand = dexforge_retarget::hand::orca_hand().map_err(invalid)?;
        Ok((hand, dexforge_retarget::config::orca().map_err(invalid)?))
    } else {
        let hand = Kinematics::from_mujoco(env.model(), "wrist").map_err(invalid)?;
        Ok((hand, dexforge_retarget::config::adroit().map_err(invalid)?))
    }
}

/// The twin's wrist-to-flange mapping: the end effector (flange) moves as the wrist has moved
/// since its origin (the first frame, or the calibrated one), expressed in the hand's base
/// frame (the wrist tower, [`twin::mount`] from the flange), from where the flange
/// was when the map was made.
///
/// ```no_run
/// use dexforge_demos::command::{FlangeMap, hand_for};
/// use dexforge_envs::Env;
/// let mut env = Env::new("orca-bottle").unwrap();
/// env.reset(0);
/// let (_, cfg) = hand_for(&env).unwrap();
/// let map = FlangeMap::new(&env, cfg.wrist_to_robot).unwrap();
/// let w = dexforge_retarget::kinematics::Pose::IDENTITY;
/// // The origin itself maps to the flange's pose at the reset.
/// let _flange = map.flange(&w, &w);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlangeMap {
    /// The hand's base frame at the start.
    start: Pose,
    /// The hand's base frame in the flange's.
    mount: Pose,
    to_robot: Rotation,
}

impl FlangeMap {
    /// The map for a flange at `flange` now (world frame); `wrist_to_robot` is the retargeting
    /// config's rotation from the recording's wrist frame to the robot hand's base frame.
    pub fn from_flange(flange: &Pose, wrist_to_robot: Rotation) -> FlangeMap {
        let mount = twin::mount();
        FlangeMap {
            start: flange.then(&mount),
            mount,
            to_robot: wrist_to_robot,
        }
    }

    /// The map for twin task `env` in its current state (its flange's pose now); an error for
    /// a task that is not a twin task.
    pub fn new(env: &Env, wrist_to_robot: Rotation) -> Result<FlangeMap, Error> {
        if env.spec().family != Family::Twin {
            return Err(Error::Invalid(format!(
                "task '{}' is not a twin (orca-*) task: it has no flange",
                env.spec().name
            )));
        }
        let arm = twin::Arm::bind(env.model(), Default::default()).map_err(invalid)?;
        let (p, q) = arm.ee_pose(env.data());
        Ok(FlangeMap::from_flange(
            &Pose::from_quat(p, dexforge_mjcf::math::quat_to_wxyz(&q)),
            wrist_to_robot,
        ))
    }

    /// The flange pose (world frame) for wrist pose `wrist` when `origin` maps to the start.
    pub fn flange(&self, origin: &Pose, wrist: &Pose) -> Pose {
        let moved = dexforge_retarget::wrist::moved(origin, wrist, &self.to_robot);
        self.start.then(&moved).then(&self.mount.inverse())
    }

    /// The flange target of each wrist pose, the first the origin, as rows of (x, y, z, qw,
    /// qx, qy, qz): the first 7 values of the actions `dexforge record` gives a twin task.
    pub fn targets(&self, wrists: &[Pose]) -> Vec<[f64; 7]> {
        let Some(origin) = wrists.first() else {
            return vec![];
        };
        wrists
            .iter()
            .map(|w| {
                let f = self.flange(origin, w);
                let q = dexforge_mjcf::math::mat_to_quat(&f.rot);
                [f.pos[0], f.pos[1], f.pos[2], q[0], q[1], q[2], q[3]]
            })
            .collect()
    }
}

/// How a recording drives a twin task: its action is the end-effector (flange) target pose
/// ([`FlangeMap`]) and the hand's 17 joint targets.
struct TwinPose {
    arm: twin::Arm,
    map: FlangeMap,
    first: Option<Pose>,
    /// The flange's pose at the reset, for a held arm.
    hold: Vec<f64>,
    /// Per hand joint in action order: its column in the trajectory.
    columns: Vec<usize>,
    held: bool,
}

impl TwinPose {
    fn new(env: &Env, names: &[String], to_robot: Rotation, held: bool) -> Result<TwinPose, Error> {
        let arm = twin::Arm::bind(env.model(), Default::default()).map_err(invalid)?;
        let columns = twin::HAND_JOINTS
            .iter()
            .map(|j| {
                names.iter().position(|n| n == j).ok_or_else(|| {
                    Error::Invalid(format!("the trajectory has no column for hand joint {j}"))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let (p, q) = arm.ee_pose(env.data());
        let map = FlangeMap::from_flange(
            &Pose::from_quat(p, dexforge_mjcf::math::quat_to_wxyz(&q)),
            to_robot,
        );
        let hold = arm.hold_action(env.data());
        Ok(TwinPose {
            arm,
            map,
            first: None,
            hold,
            columns,
            held,
        })
    }

    /// The action of one frame: hand joints `joints` (the trajectory's columns), the flange
    /// from `wrist` (held at the reset pose without one).
    fn action(&mut self, joints: &[f64], wrist: Option<&Pose>) -> Vec<f64> {
        let mut a = self.hold[..7].to_vec();
        if let (Some(w), false) = (wrist, self.held) {
            let first = *self.first.get_or_insert(*w);
            let flange = self.map.flange(&first, w);
            a[..3].copy_from_slice(flange.pos.as_slice());
            a[3..7].copy_from_slice(&dexforge_mjcf::math::mat_to_quat(&flange.rot));
        }
        a.extend(self.columns.iter().map(|&c| joints[c]));
        a
    }

    /// Distance (mm) and angle (deg) between the flange's pose and the one `action` commands.
    fn error(&self, env: &Env, action: &[f64]) -> (f64, f64) {
        let (p, q) = self.arm.ee_pose(env.data());
        let mm = 1e3 * dexforge_mjcf::math::dist(p.into(), [action[0], action[1], action[2]]);
        let target =
            dexforge_mjcf::math::quat_from_wxyz([action[3], action[4], action[5], action[6]]);
        (mm, twin::quat_angle(&q, &target).to_degrees())
    }
}

/// Turns a hand's joint targets and wrist poses into `env`'s actions, frame by frame (see the
/// module documentation). Made right after a reset: the base starts from the state then.
pub struct Commander {
    pose: Option<TwinPose>,
    follower: Option<BaseFollower>,
    servo: ServoController,
    note: String,
    worst_mm: f64,
    worst_deg: f64,
}

impl Commander {
    /// A commander for `env`'s task in its current state. `names` are the hand's joints in the
    /// order of the targets given to [`Commander::action`]; `wrists` says whether wrist poses
    /// will be given, and `wrist_source` where they come from (or why there are none), for the
    /// note; `hold_base` keeps the base (the twin: the end effector) at its reset pose.
    pub fn new(
        env: &Env,
        names: &[String],
        wrist_to_robot: Rotation,
        wrists: bool,
        wrist_source: &str,
        hold_base: bool,
    ) -> Result<Commander, Error> {
        let w = wrist_source;
        let twin = env.spec().family == Family::Twin;
        let mut follower = None;
        let (pose, note) = if twin {
            let note = match (wrists, hold_base) {
                (_, true) => "the end effector held at its reset pose (--hold-base)".into(),
                (true, false) => format!("the end effector follows the wrist ({w})"),
                (false, false) => {
                    format!("the end effector held at its reset pose; wrist poses: {w}")
                }
            };
            let pose = TwinPose::new(env, names, wrist_to_robot, hold_base)?;
            (Some(pose), note)
        } else if hold_base {
            (None, "held at the reset pose (--hold-base)".into())
        } else if wrists {
            let f = BaseFollower::for_scene(
                env.model(),
                env.data().qpos(),
                "wrist",
                names,
                wrist_to_robot,
            )
            .map_err(invalid)?;
            let base = f.joints();
            if base.is_empty() {
                let note = format!(
                    "task '{}' has no base joints; the wrist poses are not used",
                    env.spec().name
                );
                (None, note)
            } else {
                let note = format!("follows the wrist ({w}) with {}", base.join(", "));
                follower = Some(f);
                (None, note)
            }
        } else {
            (None, format!("held at the reset pose; wrist poses: {w}"))
        };
        let base_joints = follower.as_ref().map(|f| f.joints()).unwrap_or_default();
        // Hand joints take the trajectory's targets, base joints the follower's; the rest hold.
        let driven: Vec<String> = names.iter().chain(&base_joints).cloned().collect();
        Ok(Commander {
            pose,
            follower,
            servo: ServoController::new(env, &driven),
            note,
            worst_mm: 0.0,
            worst_deg: 0.0,
        })
    }

    /// Takes `origin` as the wrist pose that maps to the hand's start pose (the reset's) from
    /// now on, instead of the first wrist pose given: the calibration of a live session.
    pub fn set_origin(&mut self, origin: Pose) {
        if let Some(p) = &mut self.pose {
            p.first = Some(origin);
        }
        if let Some(f) = &mut self.follower {
            f.set_origin(origin);
        }
    }

    /// Whether the base (the twin: the end effector) follows the wrist.
    pub fn follows(&self) -> bool {
        self.follower.is_some() || self.pose.as_ref().is_some_and(|p| !p.held)
    }

    /// What the base does, one phrase (for a summary line).
    pub fn note(&self) -> &str {
        &self.note
    }

    /// The worst fit of the base to the wrist so far: millimetres and degrees (joint limits and
    /// missing degrees of freedom leave some motion unreachable).
    pub fn worst_fit(&self) -> (f64, f64) {
        (self.worst_mm, self.worst_deg)
    }

    /// The action of one frame in `env`'s current state: hand joint targets `joints` (in the
    /// order of the names given to [`Commander::new`]) and the frame's wrist pose, if known.
    /// Advances the servo's integral terms by one control period.
    pub fn action(&mut self, env: &Env, joints: &[f64], wrist: Option<&Pose>) -> Vec<f64> {
        if let Some(p) = &mut self.pose {
            return p.action(joints, wrist);
        }
        let base_q = match (&mut self.follower, wrist) {
            (Some(f), Some(w)) => {
                let b = f.follow(w);
                self.worst_mm = self.worst_mm.max(1e3 * b.position_error);
                self.worst_deg = self.worst_deg.max(b.rotation_error.to_degrees());
                b.q
            }
            // Without a pose this frame, the base holds the values it was last fitted to.
            (Some(f), None) => f.base_q(),
            (None, _) => vec![],
        };
        let targets: Vec<f64> = joints.iter().chain(&base_q).copied().collect();
        self.servo.action(env, &targets)
    }

    /// Notes how well the step just taken with `action` followed it (the twin: the flange's
    /// distance from its target), for [`Commander::worst_fit`].
    pub fn observe(&mut self, env: &Env, action: &[f64]) {
        if let Some(p) = &self.pose {
            let (mm, deg) = p.error(env, action);
            self.worst_mm = self.worst_mm.max(mm);
            self.worst_deg = self.worst_deg.max(deg);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dexforge_mjcf::math::{Vec3, rot_x, rot_z};

    #[test]
    fn the_flange_moves_as_the_wrist_moved_in_the_hands_base_frame() {
        let flange = Pose::from_rpy([0.4, 0.1, 0.6], [3.1, 0.2, -0.5]);
        let to_robot = rot_x(0.7);
        let map = FlangeMap::from_flange(&flange, to_robot);
        let first = Pose::from_rpy([0.2, -0.3, 1.0], [0.3, 0.4, 0.5]);
        // The origin maps to the flange's own pose.
        let same = map.flange(&first, &first);
        assert!((same.pos - flange.pos).norm() < 1e-12 && (same.rot - flange.rot).norm() < 1e-12);
        // A wrist shifted by d (world) shifts the flange by start.rot · to_robot · firstᵀ d.
        let d = Vec3::new(0.01, -0.02, 0.03);
        let shifted = Pose {
            pos: first.pos + d,
            ..first
        };
        let start = flange.then(&twin::mount());
        let want = start.rot * to_robot * first.rot.transpose() * d;
        let got = map.flange(&first, &shifted).pos - flange.pos;
        assert!((got - want).norm() < 1e-12, "{got:?} {want:?}");
        // Turned rather than shifted: the flange turns, the hand's base frame stays put.
        let turned = first.then(&Pose::rotation(rot_z(0.3)));
        let f = map.flange(&first, &turned);
        let base = f.then(&twin::mount());
        assert!((base.pos - start.pos).norm() < 1e-12);
        assert!((dexforge_mjcf::math::angle_between(&f.rot, &flange.rot) - 0.3).abs() < 1e-12);
        // Rows as the actions carry them, the first the origin.
        let rows = map.targets(&[first, shifted]);
        assert_eq!(rows.len(), 2);
        assert!((Vec3::new(rows[0][0], rows[0][1], rows[0][2]) - flange.pos).norm() < 1e-12);
        assert!(map.targets(&[]).is_empty());
    }
}
