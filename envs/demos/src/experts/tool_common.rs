//! What the four tool-task experts share: base-joint targets for a desired palm pose (inverse
//! kinematics on a scratch copy of the simulation data, never on the episode's own), hand
//! postures, smooth palm trajectories and the mapping of joint targets to normalised actions.
//!
//! Every tool task has the same actuators: six base servos (ARTx, ARTy, ARTz, ARRx, ARRy,
//! ARRz) followed by the Adroit hand's 24 (wrist, then fingers, then thumb). All are position
//! servos, so an action is a vector of joint targets scaled into [-1, 1].

use dexforge_envs::math::Vec3;
use dexforge_envs::task::Data;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use std::sync::Arc;

/// Number of base joints (three slides, three hinges).
pub const BASE_DOF: usize = 6;
/// Names of the hand's actuated joints, in actuator order after the base.
pub const HAND_JOINTS: [&str; 24] = [
    "WRJ1", "WRJ0", "FFJ3", "FFJ2", "FFJ1", "FFJ0", "MFJ3", "MFJ2", "MFJ1", "MFJ0", "RFJ3", "RFJ2",
    "RFJ1", "RFJ0", "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0", "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
];
const BASE_JOINTS: [&str; BASE_DOF] = ["ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz"];

/// Resolves a name of kind `ty`, naming what is missing (the tasks' own resolver).
pub use dexforge_envs::task::id;

/// A site's world position.
pub fn site(d: &Data, id: usize) -> [f64; 3] {
    d.site_xpos()[id]
}

/// A body's axis `k` in world coordinates.
pub fn body_axis(d: &Data, id: usize, k: usize) -> [f64; 3] {
    let r = d.xmat()[id];
    [r[k], r[3 + k], r[6 + k]]
}

/// `a + s * b`, for points as MuJoCo's data hands them out.
pub fn add(a: [f64; 3], b: [f64; 3], s: f64) -> [f64; 3] {
    (Vec3::from(a) + Vec3::from(b) * s).into()
}

/// `a - b`, for points as MuJoCo's data hands them out.
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    (Vec3::from(a) - Vec3::from(b)).into()
}

/// Euclidean norm.
pub fn norm(a: [f64; 3]) -> f64 {
    Vec3::from(a).norm()
}

/// Wraps an angle into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

/// The desired pose of the hand: where a hand site should be, and the base hinges' angles
/// (ARRx, ARRy, ARRz), which set the hand's orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Target position of the controlled site (world).
    pub pos: [f64; 3],
    /// Base hinge angles (rad).
    pub hinges: [f64; 3],
}

/// A placeholder pose (before the first reset).
pub const REST: Pose = Pose {
    pos: [0.0; 3],
    hinges: [0.0; 3],
};

/// The pose of site `site` now, with the base hinges at zero (where episodes start).
pub fn current(d: &Data, site: usize) -> Pose {
    Pose {
        pos: d.site_xpos()[site],
        hinges: [0.0; 3],
    }
}

/// Smoothstep interpolation between two poses, `t` in [0, 1].
pub fn blend(a: Pose, b: Pose, t: f64) -> Pose {
    let t = t.clamp(0.0, 1.0);
    let s = t * t * (3.0 - 2.0 * t);
    let lerp = |x: f64, y: f64| x + s * (y - x);
    Pose {
        pos: std::array::from_fn(|k| lerp(a.pos[k], b.pos[k])),
        hinges: std::array::from_fn(|k| lerp(a.hinges[k], b.hinges[k])),
    }
}

/// Base-joint targets for hand poses, with integral correction of the servos' steady-state
/// error (a carried tool's weight pulls the base below its target).
pub struct Base {
    /// Scratch data on the task's model: the inverse kinematics runs here, never on the
    /// episode's own data.
    scratch: MjData<Arc<MjModel>>,
    base_qpos: [usize; BASE_DOF],
    hand_qpos: [usize; 24],
    hand_dof: [usize; 24],
    hand_range: [[f64; 2]; 24],
    /// Actuator ctrl midpoints and half ranges.
    mid: Vec<f64>,
    half: Vec<f64>,
    /// Accumulated correction of the site's target (world, m).
    bias: [f64; 3],
}

/// Gain of the integral correction per control step.
const BIAS_GAIN: f64 = 0.04;
/// Largest correction (m) per axis.
const BIAS_LIMIT: f64 = 0.06;

impl Base {
    /// Binds to a tool task's environment.
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let model = env.model();
        let qadr = |n: &str| -> Result<usize, EnvError> {
            Ok(model.jnt_qposadr()[id(model, MjtObjBase::mjOBJ_JOINT, n)?] as usize)
        };
        let mut base_qpos = [0; BASE_DOF];
        for (k, n) in BASE_JOINTS.iter().enumerate() {
            base_qpos[k] = qadr(n)?;
        }
        let mut hand_qpos = [0; 24];
        let mut hand_dof = [0; 24];
        let mut hand_range = [[0.0; 2]; 24];
        for (k, n) in HAND_JOINTS.iter().enumerate() {
            let j = id(model, MjtObjBase::mjOBJ_JOINT, n)?;
            hand_qpos[k] = model.jnt_qposadr()[j] as usize;
            hand_dof[k] = model.jnt_dofadr()[j] as usize;
            hand_range[k] = model.jnt_range()[j];
        }
        let range = model.actuator_ctrlrange();
        if range.len() != BASE_DOF + 24 {
            return Err(EnvError::Count {
                user: "a tool-task expert".into(),
                what: "actuators",
                expected: BASE_DOF + 24,
                found: range.len(),
            });
        }
        Ok(Base {
            scratch: MjData::new(env.data().model_clone()),
            base_qpos,
            hand_qpos,
            hand_dof,
            hand_range,
            mid: range.iter().map(|r| 0.5 * (r[0] + r[1])).collect(),
            half: range.iter().map(|r| 0.5 * (r[1] - r[0])).collect(),
            bias: [0.0; 3],
        })
    }

    /// Forgets the accumulated correction (at the start of an episode).
    pub fn reset(&mut self) {
        self.bias = [0.0; 3];
    }

    /// Base-joint targets that put site `site` at `pose.pos` with the base hinges at
    /// `pose.hinges`, given the hand joints' current angles. The slides only translate the
    /// forearm, so placing the hinges on the scratch data with the slides at zero and reading
    /// the site gives the slide values directly.
    pub fn solve(&mut self, d: &Data, site: usize, pose: Pose) -> [f64; BASE_DOF] {
        let q = self.scratch.qpos_mut();
        for &a in &self.hand_qpos {
            q[a] = d.qpos()[a];
        }
        for k in 0..3 {
            q[self.base_qpos[k]] = 0.0;
            q[self.base_qpos[3 + k]] = pose.hinges[k];
        }
        self.scratch.kinematics();
        let p0 = self.scratch.site_xpos()[site];
        let want = add(pose.pos, self.bias, 1.0);
        let dw = sub(want, p0);
        // Forearm frame: x is world -x, y is world +z, z is world +y.
        [
            -dw[0],
            dw[2],
            dw[1],
            pose.hinges[0],
            pose.hinges[1],
            pose.hinges[2],
        ]
    }

    /// Sets the targets of hand joints `joints` (indices into [`HAND_JOINTS`]) in `hand` so
    /// that site `site` (a fingertip) reaches `target`, by damped least squares on the scratch
    /// data from the joints' current angles, the rest of the hand and base as they are.
    pub fn finger_to(
        &mut self,
        d: &Data,
        site: usize,
        joints: &[usize],
        target: [f64; 3],
        hand: &mut [f64; 24],
    ) {
        self.scratch.qpos_mut().copy_from_slice(d.qpos());
        let nv = d.qvel().len();
        for _ in 0..12 {
            self.scratch.kinematics();
            self.scratch.com_pos();
            let e = sub(target, self.scratch.site_xpos()[site]);
            if norm(e) < 1e-4 {
                break;
            }
            let (jacp, _) = self.scratch.jac_site(true, false, site);
            let col = |r: usize, k: usize| jacp[r * nv + self.hand_dof[k]];
            // Jacobian transpose with the step that is optimal along it (Buss): no linear
            // solve, and a handful of iterations suffice for a four-joint finger.
            let g: Vec<f64> = joints
                .iter()
                .map(|&k| (0..3).map(|r| col(r, k) * e[r]).sum())
                .collect();
            let jg: [f64; 3] =
                std::array::from_fn(|r| joints.iter().zip(&g).map(|(&k, gk)| col(r, k) * gk).sum());
            let jg2 = jg.iter().map(|x| x * x).sum::<f64>();
            if jg2 < 1e-12 {
                break;
            }
            let alpha = (0..3).map(|r| e[r] * jg[r]).sum::<f64>() / jg2;
            let q = self.scratch.qpos_mut();
            for (&k, gk) in joints.iter().zip(&g) {
                let adr = self.hand_qpos[k];
                let [lo, hi] = self.hand_range[k];
                q[adr] = (q[adr] + (alpha * gk).clamp(-0.2, 0.2)).clamp(lo, hi);
            }
        }
        for &k in joints {
            hand[k] = self.scratch.qpos()[self.hand_qpos[k]];
        }
    }

    /// Integrates the error between where site `site` should be and where it is.
    pub fn correct(&mut self, d: &Data, site: usize, want: [f64; 3]) {
        let err = sub(want, d.site_xpos()[site]);
        for k in 0..3 {
            self.bias[k] = (self.bias[k] + BIAS_GAIN * err[k]).clamp(-BIAS_LIMIT, BIAS_LIMIT);
        }
    }

    /// The normalised action for base targets and hand joint targets (radians, clipped to
    /// the actuators' ranges).
    pub fn action(&self, base: [f64; BASE_DOF], hand: &[f64; 24]) -> Vec<f64> {
        base.iter()
            .chain(hand.iter())
            .enumerate()
            .map(|(i, t)| ((t - self.mid[i]) / self.half[i]).clamp(-1.0, 1.0))
            .collect()
    }
}

/// Hand postures as joint targets in [`HAND_JOINTS`] order.
pub mod posture {
    /// Fingers straight, thumb at rest.
    pub const OPEN: [f64; 24] = [0.0; 24];

    /// The thumb (THJ4..THJ0) turned out of the palm's plane and curled: with the hand rolled
    /// thumb-up it would otherwise push what overhangs the grasp (the drill's housing, the
    /// brush's cup).
    pub const THUMB_AWAY: [f64; 5] = [1.0, 0.0, 0.0, -0.5, -1.5];

    /// Fingers straight, thumb away.
    pub fn open_thumb_away() -> [f64; 24] {
        hand([0.0, 0.0], [[0.0; 4]; 4], 0.0, THUMB_AWAY)
    }

    /// A posture from per-finger flexion: wrist (WRJ1, WRJ0); four fingers' (spread, MCP,
    /// PIP, DIP) for first, middle, ring and little; the little finger's metacarpal; thumb
    /// (THJ4..THJ0).
    pub fn hand(
        wrist: [f64; 2],
        fingers: [[f64; 4]; 4],
        lf_meta: f64,
        thumb: [f64; 5],
    ) -> [f64; 24] {
        let mut h = [0.0; 24];
        h[0] = wrist[0];
        h[1] = wrist[1];
        h[2..6].copy_from_slice(&fingers[0]);
        h[6..10].copy_from_slice(&fingers[1]);
        h[10..14].copy_from_slice(&fingers[2]);
        h[14] = lf_meta;
        h[15..19].copy_from_slice(&fingers[3]);
        h[19..24].copy_from_slice(&thumb);
        h
    }

    /// Linear interpolation between postures.
    pub fn mix(a: &[f64; 24], b: &[f64; 24], t: f64) -> [f64; 24] {
        let t = t.clamp(0.0, 1.0);
        std::array::from_fn(|k| a[k] + t * (b[k] - a[k]))
    }
}

/// A phase machine over hand poses: the current phase, the control steps spent in it and the
/// pose it started from.
pub struct Script<P> {
    /// The current phase.
    pub phase: P,
    /// Control steps spent in it.
    pub t: usize,
    /// The pose the phase started from.
    pub from: Pose,
}

impl<P: Copy + PartialEq> Script<P> {
    /// Starts in `phase` from `from`.
    pub fn new(phase: P, from: Pose) -> Self {
        Script { phase, t: 0, from }
    }

    /// Enters `phase`, starting from `from`.
    pub fn enter(&mut self, phase: P, from: Pose) {
        self.phase = phase;
        self.t = 0;
        self.from = from;
    }

    /// Progress through a phase of `n` steps, in [0, 1].
    pub fn ramp(&self, n: usize) -> f64 {
        (self.t as f64 / n as f64).min(1.0)
    }

    /// Moves smoothly from the phase's start to `to` over `n` steps, then enters `then`.
    pub fn go(&mut self, to: Pose, n: usize, then: P) -> Pose {
        let p = blend(self.from, to, self.ramp(n));
        if self.t >= n {
            self.enter(then, to);
        }
        p
    }

    /// Counts one control step (call once per action).
    pub fn tick(&mut self) {
        self.t += 1;
    }
}
