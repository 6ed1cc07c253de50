//! Door expert: a phase-scripted hook grasp with feedback on the handle, latch and hinge.
//! The palm (palm down, fingers towards the door) comes over the handle bar, the fingers
//! hook behind it, the forearm rolls (its axis runs nearly along the latch's) until the latch
//! turns free, and the arm pulls the handle fast along the door's swing circle; past
//! [`RELEASE`] the hand opens and keeps swinging, and the door's momentum carries it open
//! (the arm's yaw cannot follow the handle to the goal angle).

use super::dapg_common::{Servo, add, norm, site, sub};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

/// Offset of the palm centre from the handle site at the hook grasp (m, world frame): the
/// bar lies under the finger bases.
const GRASP_OFFSET: [f64; 3] = [-0.02, -0.05, -0.02];
/// Where the palm waits before moving onto the bar: back from and above the grasp (m).
const PRE_GRASP: [f64; 3] = [0.0, -0.06, 0.05];
/// Latch angle (rad) past which the door is free to swing.
const UNLATCHED: f64 = 1.2;
/// Largest joint-target lead over the joint (m or rad): sets the arm's top speed.
const MAX_STEP: f64 = 0.25;
/// The same while turning and pulling: the door needs speed to swing on.
const FAST_STEP: f64 = 0.3;
/// How far along the handle's circle about the latch axis the palm aims while the roll turns
/// the latch (m): a light press in the direction the bar turns.
const PRESS: f64 = 0.05;
/// How far the forearm roll's target leads the roll while turning the latch (rad).
const ROLL_LEAD: f64 = 0.6;
/// How far along the swing the palm aims ahead of the handle while pulling (m).
const PULL: f64 = 0.3;
/// Hinge angle (rad) at which the hand lets go of the swinging door.
const RELEASE: f64 = 0.7;
/// Slip of the hook (m) at which the pull slows to its slowest.
const SLIP: f64 = 0.04;
/// Steps the fingers get to hook around the bar.
const CLOSE_STEPS: usize = 8;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Hook(usize),
    Close(usize),
    Turn,
    Pull,
    Release,
}

/// The door expert.
pub struct Door {
    servo: Servo,
    palm: usize,
    handle: usize,
    hinge_joint: usize,
    roll_q: usize,
    latch_joint: usize,
    latch_q: usize,
    hinge_q: usize,
    /// The arm joints: the slide towards the door, pitch and yaw.
    reach: Vec<usize>,
    /// The forearm roll, held.
    hold: Vec<usize>,
    phase: Phase,
    q_des: Vec<f64>,
    /// Palm minus handle when the latch came free: kept while pulling.
    hook: [f64; 3],
    /// The forearm roll when the latch came free: held while pulling.
    roll_hold: f64,
}

/// Makes the door expert for `env`.
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    let servo = Servo::new(env)?;
    let idx = |names: &[&str]| -> Result<Vec<usize>, EnvError> {
        names.iter().map(|j| servo.index(j)).collect()
    };
    let m = env.model();
    let joint = |n: &str| {
        m.name_to_id(MjtObjBase::mjOBJ_JOINT, n)
            .ok_or_else(|| EnvError::MissingElement {
                kind: "joint",
                name: n.to_string(),
            })
    };
    let (hinge, latch) = (joint("door_hinge")?, joint("latch")?);
    Ok(Box::new(Door {
        palm: site(env, "S_grasp")?,
        handle: site(env, "S_handle")?,
        hinge_joint: hinge,
        roll_q: m.jnt_qposadr()[joint("ARRz")?] as usize,
        latch_joint: latch,
        latch_q: m.jnt_qposadr()[latch] as usize,
        hinge_q: m.jnt_qposadr()[hinge] as usize,
        reach: idx(&["ARTz", "ARRx", "ARRy"])?,
        hold: idx(&["ARRz"])?,
        q_des: vec![0.0; servo.len()],
        servo,
        phase: Phase::Approach,
        hook: GRASP_OFFSET,
        roll_hold: 0.0,
    }))
}

impl Door {
    /// Finger targets: open, or hooked by `c` in [0, 1].
    fn fingers(&mut self, c: f64) {
        let thumb = [
            ("THJ4", 1.0),
            ("THJ3", 1.0 * c),
            ("THJ1", 0.4 * c),
            ("THJ0", -0.4 * c),
        ];
        self.servo.curl(&mut self.q_des, c, [1.2, 1.4, 1.0], &thumb);
    }
}

impl Door {
    /// `len` metres along the handle's swing circle (the tangent about the hinge axis, +z).
    fn tangent(&self, d: &dexforge_envs::task::Data, handle: [f64; 3], len: f64) -> [f64; 3] {
        let r = sub(handle, d.xanchor()[self.hinge_joint]);
        let t = [-r[1], r[0], 0.0];
        let tn = norm(t).max(1e-9);
        t.map(|x| len * x / tn)
    }
}

impl Expert for Door {
    fn reset(&mut self, _env: &Env) -> Result<(), EnvError> {
        self.servo.reset();
        self.q_des.iter_mut().for_each(|x| *x = 0.0);
        self.phase = Phase::Approach;
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let palm = d.site_xpos()[self.palm];
        let handle = d.site_xpos()[self.handle];
        let (latch, hinge) = (d.qpos()[self.latch_q], d.qpos()[self.hinge_q]);
        let grasp = add(handle, GRASP_OFFSET);
        let (goal, close) = match self.phase {
            Phase::Approach => {
                let pre = add(grasp, PRE_GRASP);
                if norm(sub(pre, palm)) < 0.05 {
                    self.phase = Phase::Hook(0);
                }
                (pre, 0.0)
            }
            Phase::Hook(n) => {
                if norm(sub(grasp, palm)) < 0.015 || n >= 30 {
                    self.phase = Phase::Close(0);
                } else {
                    self.phase = Phase::Hook(n + 1);
                }
                (grasp, 0.0)
            }
            Phase::Close(n) => {
                self.phase = if n + 1 >= CLOSE_STEPS {
                    Phase::Turn
                } else {
                    Phase::Close(n + 1)
                };
                (grasp, n as f64 / CLOSE_STEPS as f64)
            }
            Phase::Turn => {
                if latch > UNLATCHED {
                    self.phase = Phase::Pull;
                    self.hook = sub(palm, handle);
                    self.roll_hold = d.qpos()[self.roll_q];
                }
                // Press the bar along its circle about the latch axis (+y): down, and
                // inwards as it turns.
                let r = sub(handle, d.xanchor()[self.latch_joint]);
                let t = [r[2], 0.0, -r[0]];
                let tn = norm(t).max(1e-9);
                (add(palm, t.map(|x| PRESS * x / tn)), 1.0)
            }
            // Open the hand but keep swinging it along the door's circle: a throw.
            Phase::Release => (add(palm, self.tangent(d, handle, PULL)), 0.0),
            Phase::Pull => {
                if hinge > RELEASE {
                    // The arm reaches no further round the swing: let the door's
                    // momentum carry it open.
                    self.phase = Phase::Release;
                }
                // Along the swing circle, keeping the hook's offset from the handle.
                // Slow down as the hook slips, so the hand does not run off the bar.
                let slip = norm(sub(sub(palm, handle), self.hook));
                let len = PULL * (1.0 - slip / SLIP).max(0.2);
                let pull = add(self.tangent(d, handle, len), [0.0, 0.0, -0.01]);
                (add(add(handle, self.hook), pull), 1.0)
            }
        };
        self.fingers(close);
        self.servo.reach(
            env,
            &mut self.q_des,
            self.palm,
            sub(goal, palm),
            &self.reach,
            match self.phase {
                Phase::Turn | Phase::Pull => FAST_STEP,
                _ => MAX_STEP,
            },
        );
        for &i in &self.hold {
            // The forearm roll turns about nearly the latch's axis (both along y): in the
            // turn it twists the hooked hand like a door knob.
            self.q_des[i] = match self.phase {
                Phase::Turn => d.qpos()[self.roll_q] + ROLL_LEAD,
                Phase::Pull | Phase::Release => self.roll_hold,
                _ => 0.0,
            };
        }
        Ok(self.servo.action(env, &self.q_des))
    }
}
