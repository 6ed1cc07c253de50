//! The real robot's control interface and safety checks.
//!
//! An action is [`ACTION_DIM`] values: the end-effector target pose (site `S_flange`: x, y, z
//! in metres, world frame, then a quaternion w, x, y, z, normalised here) and the 17 hand joint
//! targets (rad, in [`dexforge_assets::orca::JOINTS`] order, clamped to their ranges). At each
//! 10 Hz control step, the arm's joint targets come from damped least-squares differential IK
//! on MuJoCo's site Jacobian ([`ControlConfig::ik_iterations`] Gauss-Newton steps from the
//! measured joints, with a null-space pull towards the home posture), then the change from the
//! measured joints is scaled down, all joints together so the direction is kept, to at most
//! [`ControlConfig::velocity_scale`] times each joint's velocity limit over one control step,
//! and clamped to the joint ranges less [`ControlConfig::limit_margin`]. The Panda's position
//! servos (kp 870 / 120, gravity-compensated) then track those targets over the 50 physics
//! steps.
//!
//! Safety aborts, as the real system's ([`Arm::abort`]): a measured arm joint within
//! [`ControlConfig::abort_limit_margin`] of its range (the IK stops commands short of that only
//! by [`ControlConfig::limit_margin`], so commanding a joint into its limit aborts), a measured
//! joint speed above [`ControlConfig::abort_velocity_scale`] times its limit, or a commanded vs
//! measured joint difference above [`ControlConfig::abort_tracking`] at the end of a step (a
//! collision). The controller reads only the state (joints) and the action, so an episode
//! restored from a saved state replays exactly.

use super::robot::{self, ARM_HOME};
use crate::EnvError;
use crate::task::{Data, id};
use dexforge_assets::{orca, panda};
use dexforge_mjcf::math::nalgebra::{SMatrix, SVector};
use dexforge_mjcf::math::{self, DampedLeastSquares, Quat, UnitQuat, Vec3};
use dexforge_mjcf::mujoco_rs::mujoco_c::{mj_comPos, mj_jacSite, mj_kinematics};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

/// Control rate (Hz) of arm and hand, as on the real robot.
pub const CONTROL_HZ: f64 = 10.0;
/// Physics time step (s): the Panda and ORCA files' own.
pub const TIMESTEP: f64 = 0.002;
/// Physics steps per control step (0.1 s / 0.002 s).
pub const FRAME_SKIP: usize = 50;

/// The hand's joints, in action order.
pub use dexforge_assets::orca::JOINTS as HAND_JOINTS;

/// Arm joints.
pub(crate) const ARM_DIM: usize = 7;
/// Hand joints.
pub(crate) const HAND_DIM: usize = 17;
/// Action length: pose (7) + hand (17).
pub(crate) const ACTION_DIM: usize = 7 + HAND_DIM;

/// The Panda's reach (m) from its base axis, the radius of the action box's position part
/// (its shoulder sits 0.333 m above the base).
pub(crate) const REACH: f64 = 0.855;
/// Default IK speed: fraction of each joint's velocity limit one control step may use.
pub(crate) const VELOCITY_SCALE: f64 = 0.4;
/// Default Gauss-Newton iterations of the IK per control step.
pub(crate) const IK_ITERATIONS: usize = 8;
/// Default damping of the least-squares solve (the damped pseudo-inverse's lambda).
pub(crate) const IK_DAMPING: f64 = 0.05;
/// Default null-space gain pulling the joints towards `ARM_HOME` (per iteration).
pub(crate) const POSTURE_GAIN: f64 = 0.05;
/// Default margin (rad) inside each joint's range that IK commands keep.
pub(crate) const LIMIT_MARGIN: f64 = 0.02;
/// Default abort margin (rad): a measured joint this close to its range aborts.
pub(crate) const ABORT_LIMIT_MARGIN: f64 = 0.03;
/// Default abort speed: this multiple of a joint's velocity limit aborts.
pub(crate) const ABORT_VELOCITY_SCALE: f64 = 1.0;
/// Default abort tracking error (rad) between an arm joint's command and its measured position
/// at the end of a control step. Commands start from the measured joints and move each at most
/// `VELOCITY_SCALE` of its velocity limit over the step (0.087 rad for joints 1-4, 0.104 for
/// 5-7); in free motion the servos close all but 0.07 rad of that (the IK test trajectory and
/// 0.5 m target jumps), while an arm held up by a contact keeps nearly all of it.
pub(crate) const ABORT_TRACKING: f64 = 0.08;

/// Default gravity compensation of the hand's bodies (MuJoCo `gravcomp`): 1, the whole
/// weight, as the arm's. See [`ControlConfig::hand_gravcomp`].
pub(crate) const HAND_GRAVCOMP: f64 = 1.0;

/// Settings of the controller and the safety checks; the defaults are the named constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlConfig {
    /// See `VELOCITY_SCALE`.
    pub velocity_scale: f64,
    /// See `IK_ITERATIONS`.
    pub ik_iterations: usize,
    /// See `IK_DAMPING`.
    pub ik_damping: f64,
    /// See `POSTURE_GAIN`.
    pub posture_gain: f64,
    /// See `LIMIT_MARGIN`.
    pub limit_margin: f64,
    /// See `ABORT_LIMIT_MARGIN`.
    pub abort_limit_margin: f64,
    /// See `ABORT_VELOCITY_SCALE`.
    pub abort_velocity_scale: f64,
    /// See `ABORT_TRACKING`.
    pub abort_tracking: f64,
    /// The fraction of their weight that gravity compensation takes off the hand's bodies
    /// (MuJoCo `gravcomp`, default `HAND_GRAVCOMP`). The arm's bodies always carry 1: the
    /// Panda's controller compensates its links and the hand's load, as on the real robot.
    /// MuJoCo applies the compensation to each body itself, so with 1 the ORCA hand's own
    /// joints carry no weight either, which the real hand's do (orca-sim's model has no
    /// gravcomp); 0 gives the fingers their weight and leaves the hand's load to the arm's
    /// servos. Must be finite.
    pub hand_gravcomp: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            velocity_scale: VELOCITY_SCALE,
            ik_iterations: IK_ITERATIONS,
            ik_damping: IK_DAMPING,
            posture_gain: POSTURE_GAIN,
            limit_margin: LIMIT_MARGIN,
            abort_limit_margin: ABORT_LIMIT_MARGIN,
            abort_velocity_scale: ABORT_VELOCITY_SCALE,
            abort_tracking: ABORT_TRACKING,
            hand_gravcomp: HAND_GRAVCOMP,
        }
    }
}

/// The robot's ids in one compiled model, and the controller.
#[derive(Clone, Debug)]
pub struct Arm {
    /// Settings.
    pub config: ControlConfig,
    qadr: [usize; ARM_DIM],
    dadr: [usize; ARM_DIM],
    act: [usize; ARM_DIM],
    range: [[f64; 2]; ARM_DIM],
    names: [&'static str; ARM_DIM],
    hand_qadr: [usize; HAND_DIM],
    hand_act: [usize; HAND_DIM],
    hand_range: [[f64; 2]; HAND_DIM],
    site: usize,
    nv: usize,
}

/// qpos addresses, dof addresses and ranges of N joints.
type JointIds<const N: usize> = ([usize; N], [usize; N], [[f64; 2]; N]);

/// Resolves N joints by name.
fn ids<const N: usize>(
    model: &MjModel,
    names: impl Fn(usize) -> String,
) -> Result<JointIds<N>, EnvError> {
    let mut qadr = [0; N];
    let mut dadr = [0; N];
    let mut range = [[0.0; 2]; N];
    for i in 0..N {
        let j = id(model, MjtObjBase::mjOBJ_JOINT, &names(i))?;
        qadr[i] = model.jnt_qposadr()[j] as usize;
        dadr[i] = model.jnt_dofadr()[j] as usize;
        range[i] = model.jnt_range()[j];
    }
    Ok((qadr, dadr, range))
}

impl Arm {
    /// Resolves the robot's joints, actuators and end-effector site in `model`.
    pub fn bind(model: &MjModel, config: ControlConfig) -> Result<Self, EnvError> {
        let (qadr, dadr, range) = ids::<ARM_DIM>(model, |i| panda::JOINTS[i].to_string())?;
        let (hand_qadr, _, hand_range) =
            ids::<HAND_DIM>(model, |i| robot::hand_joint(orca::JOINTS[i]))?;
        let mut act = [0; ARM_DIM];
        for (i, a) in panda::ACTUATORS.iter().enumerate() {
            act[i] = id(model, MjtObjBase::mjOBJ_ACTUATOR, a)?;
        }
        let mut hand_act = [0; HAND_DIM];
        for (i, j) in orca::JOINTS.iter().enumerate() {
            let name = robot::hand_joint(&format!("{j}_actuator"));
            hand_act[i] = id(model, MjtObjBase::mjOBJ_ACTUATOR, &name)?;
        }
        Ok(Arm {
            config,
            qadr,
            dadr,
            act,
            range,
            names: panda::JOINTS,
            hand_qadr,
            hand_act,
            hand_range,
            site: id(model, MjtObjBase::mjOBJ_SITE, "S_flange")?,
            nv: model.ffi().nv as usize,
        })
    }

    /// Measured arm joint positions.
    pub fn arm_qpos(&self, d: &Data) -> [f64; ARM_DIM] {
        self.qadr.map(|a| d.qpos()[a])
    }

    /// The qpos addresses of the arm's joints, then the hand's (the observation's order).
    pub(crate) fn joint_qpos_adr(&self) -> Vec<usize> {
        [&self.qadr[..], &self.hand_qadr[..]].concat()
    }

    /// Measured hand joint positions.
    pub fn hand_qpos(&self, d: &Data) -> [f64; HAND_DIM] {
        self.hand_qadr.map(|a| d.qpos()[a])
    }

    /// Commanded arm joint positions (the servos' targets).
    pub fn arm_ctrl(&self, d: &Data) -> [f64; ARM_DIM] {
        self.act.map(|a| d.ctrl()[a])
    }

    /// Commanded hand joint positions.
    pub(crate) fn hand_ctrl(&self, d: &Data) -> [f64; HAND_DIM] {
        self.hand_act.map(|a| d.ctrl()[a])
    }

    /// Hand joint ranges (rad).
    pub fn hand_range(&self) -> &[[f64; 2]; HAND_DIM] {
        &self.hand_range
    }

    /// The end-effector pose: position and unit quaternion of site `S_flange`.
    pub fn ee_pose(&self, d: &Data) -> (Vec3, Quat) {
        let r = math::mat3_from_row_major(&d.site_xmat()[self.site]);
        (
            Vec3::from(d.site_xpos()[self.site]),
            math::quat_from_wxyz(math::mat_to_quat(&r)),
        )
    }

    /// Puts the arm at `ARM_HOME` (the hand stays at the model's reference pose).
    pub(crate) fn home(&self, qpos: &mut [f64]) {
        for (a, q) in self.qadr.iter().zip(ARM_HOME) {
            qpos[*a] = q;
        }
    }

    /// The action that holds the current state: the end-effector pose and the hand's
    /// measured joints.
    pub fn hold_action(&self, d: &Data) -> Vec<f64> {
        let (p, q) = self.ee_pose(d);
        let mut a = Vec::with_capacity(ACTION_DIM);
        a.extend_from_slice(p.as_slice());
        a.extend_from_slice(&math::quat_to_wxyz(&q));
        a.extend_from_slice(&self.hand_qpos(d));
        a
    }

    /// Writes the servos' targets for `action` (see the module docs). The state `d` holds
    /// afterwards is the one it had, derived quantities included.
    pub(crate) fn write_ctrl(&self, action: &[f64], d: &mut Data) {
        // Commands start from the measured joints, so the controller is a function of the
        // saved state (episodes replay exactly from a restored state).
        let start = self.arm_qpos(d);
        let target_p = Vec3::new(action[0], action[1], action[2]);
        let n = (action[3..7].iter().map(|x| x * x).sum::<f64>()).sqrt();
        let target_q = if n > 1e-9 && n.is_finite() {
            // Already unit: normalising again through nalgebra would change the last bits.
            let q = [action[3] / n, action[4] / n, action[5] / n, action[6] / n];
            Some(UnitQuat::new_unchecked(math::quat_from_wxyz(q)))
        } else {
            None // no orientation given: keep the current one
        };
        let saved: Vec<f64> = d.qpos().to_vec();
        let model: *const _ = d.model().ffi();
        let mut q = SVector::<f64, ARM_DIM>::from(start);
        let home = SVector::<f64, ARM_DIM>::from(ARM_HOME);
        let mut jacp = vec![0.0; 3 * self.nv];
        let mut jacr = vec![0.0; 3 * self.nv];
        let dls = DampedLeastSquares {
            lambda: self.config.ik_damping,
            max_step: None,
        };
        for _ in 0..self.config.ik_iterations {
            for (a, x) in self.qadr.iter().zip(q.iter()) {
                d.qpos_mut()[*a] = *x;
            }
            // SAFETY: `model` is the model `d` was made for; both stay alive and unaliased.
            unsafe {
                mj_kinematics(model, d.ffi_mut());
                mj_comPos(model, d.ffi_mut());
                mj_jacSite(
                    model,
                    d.ffi(),
                    jacp.as_mut_ptr(),
                    jacr.as_mut_ptr(),
                    self.site as i32,
                );
            }
            let (p, cur) = self.ee_pose(d);
            let ep = target_p - p;
            // mat_to_quat's quaternion is unit already.
            let cur = UnitQuat::new_unchecked(cur);
            let er = target_q.map_or(Vec3::zeros(), |t| math::rotation_vector(&cur, &t));
            let e = SVector::<f64, 6>::from([ep[0], ep[1], ep[2], er[0], er[1], er[2]]);
            let mut j = SMatrix::<f64, 6, ARM_DIM>::zeros();
            for (c, dof) in self.dadr.iter().enumerate() {
                for r in 0..3 {
                    j[(r, c)] = jacp[r * self.nv + dof];
                    j[(r + 3, c)] = if target_q.is_some() {
                        jacr[r * self.nv + dof]
                    } else {
                        0.0
                    };
                }
            }
            let posture = (home - q) * self.config.posture_gain;
            let Some(dq) = dls.step_with_nullspace(&j, &e, &posture) else {
                break;
            };
            q += dq;
            for (i, x) in q.iter_mut().enumerate() {
                let [lo, hi] = self.range[i];
                *x = x.clamp(lo + self.config.limit_margin, hi - self.config.limit_margin);
            }
        }
        // One control step moves each joint by at most its share of the velocity limit.
        let dt = 1.0 / CONTROL_HZ;
        let ratio = (0..ARM_DIM)
            .map(|i| {
                (q[i] - start[i]).abs()
                    / (panda::VELOCITY_LIMITS[i] * self.config.velocity_scale * dt)
            })
            .fold(1.0, f64::max);
        d.qpos_mut().copy_from_slice(&saved);
        // SAFETY: as above.
        unsafe {
            mj_kinematics(model, d.ffi_mut());
            mj_comPos(model, d.ffi_mut());
        }
        let ctrl = d.ctrl_mut();
        for i in 0..ARM_DIM {
            let [lo, hi] = self.range[i];
            let x = start[i] + (q[i] - start[i]) / ratio;
            ctrl[self.act[i]] = if x.is_finite() {
                x.clamp(lo + self.config.limit_margin, hi - self.config.limit_margin)
            } else {
                start[i]
            };
        }
        for i in 0..HAND_DIM {
            let [lo, hi] = self.hand_range[i];
            let x = action.get(7 + i).copied().unwrap_or(0.0);
            ctrl[self.hand_act[i]] = if x.is_finite() {
                x.clamp(lo, hi)
            } else {
                lo.max(0.0).min(hi)
            };
        }
    }

    /// The action box: the end-effector position within [`REACH`] m of the arm's base (z from
    /// the table top up), quaternion components in [-1, 1], the hand joints in their ranges.
    pub(crate) fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let b = robot::BASE_POS;
        let mut low = vec![b[0] - REACH, b[1] - REACH, 0.0, -1.0, -1.0, -1.0, -1.0];
        let mut high = vec![
            b[0] + REACH,
            b[1] + REACH,
            b[2] + REACH + 0.333,
            1.0,
            1.0,
            1.0,
            1.0,
        ];
        low.extend(self.hand_range.iter().map(|r| r[0]));
        high.extend(self.hand_range.iter().map(|r| r[1]));
        (low, high)
    }

    /// The real system's safety aborts on the current state (see the module docs).
    pub(crate) fn abort(&self, d: &Data) -> Option<String> {
        let c = &self.config;
        for i in 0..ARM_DIM {
            let q = d.qpos()[self.qadr[i]];
            let [lo, hi] = self.range[i];
            if q < lo + c.abort_limit_margin || q > hi - c.abort_limit_margin {
                return Some(format!(
                    "joint limit: {} at {q:.4} rad (range {lo} .. {hi}, abort margin {})",
                    self.names[i], c.abort_limit_margin
                ));
            }
        }
        for i in 0..ARM_DIM {
            let v = d.qvel()[self.dadr[i]];
            let max = panda::VELOCITY_LIMITS[i] * c.abort_velocity_scale;
            if v.abs() > max {
                return Some(format!(
                    "joint velocity: {} at {v:.3} rad/s (limit {max})",
                    self.names[i]
                ));
            }
        }
        for i in 0..ARM_DIM {
            let err = d.ctrl()[self.act[i]] - d.qpos()[self.qadr[i]];
            if err.abs() > c.abort_tracking {
                return Some(format!(
                    "tracking error: {} commanded {:.4} rad, measured {:.4} rad (limit {})",
                    self.names[i],
                    d.ctrl()[self.act[i]],
                    d.qpos()[self.qadr[i]],
                    c.abort_tracking
                ));
            }
        }
        None
    }
}

/// The angle (rad) between two orientations given as unit quaternions.
pub fn quat_angle(a: &Quat, b: &Quat) -> f64 {
    // Taken as unit, not normalised again: the tracking figures stay as they were.
    let u = |q: &Quat| UnitQuat::new_unchecked(*q);
    math::rotation_vector(&u(b), &u(a)).norm()
}

/// Period (s) of [`circle_action`]'s test trajectory.
pub(crate) const CIRCLE_PERIOD: f64 = 4.0;
/// Radius (m) of [`circle_action`]'s test trajectory.
pub(crate) const CIRCLE_RADIUS: f64 = 0.1;

/// The IK test trajectory at control step `k` from the pose of `hold` (an action, see
/// [`Arm::hold_action`]): a `CIRCLE_RADIUS` (0.1 m) circle in the horizontal plane through the start,
/// bobbing 0.05 m vertically, the orientation rocking +-0.2 rad about world x, one lap per
/// `CIRCLE_PERIOD`; the hand targets stay those of `hold`.
pub fn circle_action(hold: &[f64], k: usize) -> Vec<f64> {
    let t = k as f64 / CONTROL_HZ;
    let w = 2.0 * std::f64::consts::PI / CIRCLE_PERIOD;
    let (s, c) = (w * t).sin_cos();
    let q0 = math::quat_from_wxyz([hold[3], hold[4], hold[5], hold[6]]);
    // A rotation about world x, applied after the start orientation.
    let q = math::quat_to_wxyz(
        &(UnitQuat::from_axis_angle(&Vec3::x_axis(), 0.2 * s).into_inner() * q0),
    );
    let mut action = hold.to_vec();
    action[..3].copy_from_slice(&[
        hold[0] + CIRCLE_RADIUS * s,
        hold[1] + CIRCLE_RADIUS * (1.0 - c),
        hold[2] - 0.05 * s,
    ]);
    action[3..7].copy_from_slice(&q);
    action
}
