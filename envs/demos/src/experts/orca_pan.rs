//! Scripted expert for `orca-pan` (and `orca-pan-distractor`), through the twin's action
//! interface only (end-effector pose + hand joint targets): turn the palm down with the
//! fingers pointing into the pan, come down on its wall next to the handle, close the fingers
//! on the wall, lift the pan, carry it (turning the hand) until its bottom is over the stove's
//! plate, lower it onto the plate, open the hand and rise clear of it.
//!
//! Each command is a function of the state the observation holds (the palm, the flange's
//! pose, the hand's joints, the pan's pose, the plate's centre), with no clock and no memory:
//! what to do next is read off where the pan and the hand are ([`Mode`]), so a pan that slips
//! out of the hand is grasped again, and a learner of the observation sees a rule it can
//! represent. Every command moves the palm at most [`STEP`] and the flange's orientation at
//! most [`TURN`] from where they are: the arm stays below its speed limit, where the servos'
//! lag nears the tracking abort, and a learner's error in a command is the error of a small
//! step, not a jump across the workspace.

use super::orca_common::{OrcaHand, PALM_DOWN, find};
use crate::Expert;
use dexforge_envs::math::{Mat3, UnitQuat, Vec3, mat3_from_row_major};
use dexforge_envs::twin::HAND_JOINTS;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

/// Distance (m) from the pan's centre, towards the handle, of the palm centre when gripping:
/// over the wall next to the handle, so the fingers close on the wall from inside the pan.
pub const GRIP_RADIUS: f64 = 0.10;
/// Height (m) of the palm centre above the pan's bottom while gripping.
pub const GRASP_HEIGHT: f64 = 0.07;
/// Height (m) of the palm above its grip point on the way in.
pub const CLEARANCE: f64 = 0.1;
/// Height (m) above the plate's centre the pan's bottom is carried at, far from the plate.
pub const CARRY_HEIGHT: f64 = 0.1;
/// Height (m) above the plate's centre the pan's bottom is lowered to over the plate.
pub const SET_HEIGHT: f64 = 0.02;
/// Horizontal distances (m) of the pan's bottom from the plate's centre between which the
/// carry height falls to the set height: the pan comes down as it comes over the plate.
pub const DESCENT: [f64; 2] = [0.01, 0.05];
/// Height (m) above the plate's centre the pan's bottom must have risen before it is carried
/// sideways (unless it is already over the plate), so it clears the stove's edge.
pub const LIFTED: f64 = 0.05;
/// The hand's yaw (rad, about world z) while it carries the pan: turned clockwise seen from
/// above, which brings the arm's flange nearer its base when the pan is over the stove.
pub const CARRY_YAW: f64 = -0.4;
/// Most the palm target is from the palm (m) in one command.
pub const STEP: f64 = 0.025;
/// Most the commanded orientation is from the flange's (rad) in one command.
pub const TURN: f64 = 0.08;
/// Horizontal distance (m) of the palm from the grip point within which the hand comes down
/// from the clearance height. Over the pans farthest from the arm's base the palm stops about
/// 2.5 cm short of its target, at the limit of the arm's reach (its elbow joint near its
/// range), so the tolerances are wider than the arm's precision elsewhere.
pub const ALIGNED: f64 = 0.03;
/// The same once the hand is on its way down (2 cm below the clearance height): the reach
/// error grows as the hand comes lower, and a descent should not turn back for it.
pub const DESCENDING: f64 = 0.05;
/// Angle (rad) from the grasp orientation within which the hand comes down.
pub const ALIGNED_ANGLE: f64 = 0.1;
/// Height (m) of the palm above the grip point below which the fingers close.
pub const AT_GRIP: f64 = 0.015;
/// Distance (m) of the palm from the grip point within which closing fingers keep closing.
pub const GRIPPING: f64 = 0.05;
/// Distance (m) of the palm from the grip point within which a closed hand holds the pan: the
/// carried pan hangs and tilts in the grasp, moving the grip point read off its pose.
pub const IN_HAND: f64 = 0.08;
/// Closure (0 open, 1 closed) of the flexion joints from which the pan counts as held.
pub const HELD: f64 = 0.5;
/// Closure below which closing fingers count as opening again.
pub const CLOSING: f64 = 0.15;
/// Closure below which the hand has let go of a placed pan and rises.
pub const OPENED: f64 = 0.2;
/// Horizontal distance (m) and height (m) of the pan's bottom from the plate's centre within
/// which the pan is on the plate, to be let go.
pub const ON_PLATE: [f64; 2] = [0.02, 0.035];
/// Height (m) above the plate's centre the palm rises to after letting go.
pub const RISE_HEIGHT: f64 = 0.25;
/// Fraction of each flexion joint's range from the open pose that the fingers close to.
pub const CLOSE: f64 = 1.0;

/// What the expert does, read off the state each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Go over the grip point at the clearance height, turning to the grasp orientation.
    Approach,
    /// Come down onto the grip point, open; close once there.
    Descend,
    /// Close the fingers on the wall, the palm at the grip point.
    Grip,
    /// Carry the held pan: up, over the plate, down onto it.
    Carry,
    /// The pan is on the plate: open the hand, then rise.
    Release,
}

/// The expert's bindings (it keeps no state between steps but the reset's hand targets).
pub struct OrcaPan {
    hand: OrcaHand,
    handle: usize,
    bottom: usize,
    plate: usize,
    flange: usize,
    /// Indices (into the hand's joints) of the flexion joints.
    flexion: Vec<usize>,
}

/// The quantities of the state the expert reads.
struct View {
    palm: Vec3,
    bottom: Vec3,
    plate: Vec3,
    /// The grip point on the pan's wall (world).
    grip: Vec3,
    /// The handle's direction (unit, horizontal, from the pan's centre outwards).
    handle: [f64; 2],
    /// The flange's orientation.
    flange: UnitQuat,
    /// The flexion joints' mean closure (0 open, 1 closed).
    closure: f64,
}

impl OrcaPan {
    /// An expert for `env` (an `orca-pan` environment).
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let site = |n| find(env, "orca-pan", MjtObjBase::mjOBJ_SITE, n);
        Ok(OrcaPan {
            hand: OrcaHand::new(env, "orca-pan")?,
            handle: site("pan_handle")?,
            bottom: site("pan_bottom")?,
            plate: site("plate_center")?,
            flange: site("S_flange")?,
            flexion: HAND_JOINTS
                .iter()
                .enumerate()
                .filter(|(_, j)| j.ends_with("_mcp") || j.ends_with("_pip") || j.ends_with("_dip"))
                .map(|(i, _)| i)
                .collect(),
        })
    }

    fn view(&self, env: &Env) -> View {
        let d = env.data();
        let bottom = Vec3::from(d.site_xpos()[self.bottom]);
        let h = Vec3::from(d.site_xpos()[self.handle]);
        let (ux, uy) = (h[0] - bottom[0], h[1] - bottom[1]);
        let n = (ux * ux + uy * uy).sqrt().max(1e-9);
        let handle = [ux / n, uy / n];
        let q = self.hand.arm.hand_qpos(d);
        let closure = self
            .flexion
            .iter()
            .map(|&i| {
                let span = self.hand.closed[i] - self.hand.open[i];
                if span.abs() < 1e-9 {
                    1.0
                } else {
                    ((q[i] - self.hand.open[i]) / span).clamp(0.0, 1.0)
                }
            })
            .sum::<f64>()
            / self.flexion.len().max(1) as f64;
        View {
            palm: self.hand.palm(env),
            plate: Vec3::from(d.site_xpos()[self.plate]),
            grip: bottom
                + Vec3::new(
                    GRIP_RADIUS * handle[0],
                    GRIP_RADIUS * handle[1],
                    GRASP_HEIGHT,
                ),
            bottom,
            handle,
            flange: UnitQuat::from_matrix(&mat3_from_row_major(&d.site_xmat()[self.flange])),
            closure,
        }
    }

    /// The grasp orientation: palm down, the fingers pointing from the wall into the pan,
    /// away from the handle (the palm-down hand's fingers point (-sin yaw, cos yaw)).
    fn grasp_orientation(&self, v: &View) -> UnitQuat {
        let yaw = v.handle[0].atan2(-v.handle[1]);
        unit(&self.hand.orientation(PALM_DOWN, yaw))
    }
}

/// What to do in state `v`, with `aligned` the angle of the flange from the grasp orientation.
fn mode(v: &View, aligned: f64) -> Mode {
    let over = horizontal(v.bottom - v.plate).norm();
    let on_plate = over < ON_PLATE[0] && v.bottom[2] - v.plate[2] < ON_PLATE[1];
    let at = (v.palm - v.grip).norm();
    let within = if v.palm[2] < v.grip[2] + CLEARANCE - 0.02 {
        DESCENDING
    } else {
        ALIGNED
    };
    if on_plate {
        Mode::Release
    } else if v.closure > HELD && at < IN_HAND {
        Mode::Carry
    } else if v.closure > CLOSING && at < GRIPPING {
        Mode::Grip
    } else if horizontal(v.palm - v.grip).norm() < within && aligned < ALIGNED_ANGLE {
        Mode::Descend
    } else {
        Mode::Approach
    }
}

impl Expert for OrcaPan {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        self.hand.reset(env, CLOSE);
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let v = self.view(env);
        let grasp = self.grasp_orientation(&v);
        let m = mode(&v, v.flange.angle_to(&grasp));
        let over = horizontal(v.bottom - v.plate).norm();
        let (target, orientation, grip) = match m {
            Mode::Approach => {
                let pre = v.grip + Vec3::new(0.0, 0.0, CLEARANCE);
                // A hand low beside the pan rises before it moves across, so its fingers do
                // not sweep through the wall.
                let low = v.palm[2] < pre[2] - 0.03 && horizontal(v.palm - v.grip).norm() > 0.03;
                let t = if low {
                    Vec3::new(v.palm[0], v.palm[1], pre[2])
                } else {
                    pre
                };
                (t, grasp, 0.0)
            }
            Mode::Descend => {
                let close = v.palm[2] - v.grip[2] < AT_GRIP;
                (v.grip, grasp, if close { 1.0 } else { 0.0 })
            }
            Mode::Grip => (v.grip, grasp, 1.0),
            Mode::Carry => {
                // The pan hangs and swings in the grasp: the palm is steered by where the
                // pan's bottom is now.
                let offset = v.palm - v.bottom;
                let fall = ((over - DESCENT[0]) / (DESCENT[1] - DESCENT[0])).clamp(0.0, 1.0);
                let z = v.plate[2] + SET_HEIGHT + fall * (CARRY_HEIGHT - SET_HEIGHT);
                let lifted = v.bottom[2] - v.plate[2] > LIFTED || over < DESCENT[1];
                let xy = if lifted { v.plate } else { v.bottom };
                let yaw = unit(&self.hand.orientation(PALM_DOWN, CARRY_YAW));
                (Vec3::new(xy[0], xy[1], z) + offset, yaw, 1.0)
            }
            Mode::Release => {
                let t = if v.closure > OPENED {
                    v.palm
                } else {
                    let top = v.plate[2] + RISE_HEIGHT;
                    Vec3::new(v.palm[0], v.palm[1], v.palm[2].max(top))
                };
                (t, v.flange, 0.0)
            }
        };
        // Small steps from where the hand is.
        let step = target - v.palm;
        let target = if step.norm() > STEP {
            v.palm + step * (STEP / step.norm())
        } else {
            target
        };
        let angle = v.flange.angle_to(&orientation);
        let r = if angle > TURN {
            v.flange
                .try_slerp(&orientation, TURN / angle, 1e-9)
                .unwrap_or(orientation)
        } else {
            orientation
        };
        let r: Mat3 = r.to_rotation_matrix().into_inner();
        Ok(self.hand.action(env, target, &r, grip))
    }
}

/// The unit quaternion of rotation matrix `m`.
fn unit(m: &Mat3) -> UnitQuat {
    UnitQuat::from_matrix(m)
}

/// `v` without its vertical part.
fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v[0], v[1], 0.0)
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(OrcaPan::new(env)?))
}
