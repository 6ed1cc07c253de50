//! Scripted expert for `orca-pan` (and `orca-pan-distractor`), through the twin's action
//! interface only (end-effector pose + hand joint targets): turn the palm down with the
//! fingers pointing into the pan, come down on its wall next to the handle, close the fingers
//! on the wall, lift the pan, carry it (turning the hand) until its bottom is over the stove's
//! plate, set it down just above the plate, open the hand and rise clear of it.

use super::orca_common::{OrcaHand, PALM_DOWN, find};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

/// Distance (m) from the pan's centre, towards the handle, of the palm centre when gripping:
/// over the wall next to the handle, so the fingers close on the wall from inside the pan.
pub const GRIP_RADIUS: f64 = 0.10;
/// Height (m) of the palm centre above the pan's bottom while gripping.
pub const GRASP_HEIGHT: f64 = 0.07;
/// Height (m) of the palm above its grip point on the way in.
pub const CLEARANCE: f64 = 0.1;
/// Height (m) the pan's bottom is carried above the plate.
pub const CARRY_HEIGHT: f64 = 0.1;
/// Height (m) of the pan's bottom above the plate when the hand lets go.
pub const SET_HEIGHT: f64 = 0.03;
/// Turn (rad, about world z) of the hand while it carries the pan: clockwise seen from above,
/// which brings the arm's flange nearer its base when the pan is over the stove.
pub const CARRY_YAW: f64 = -0.4;
/// Horizontal distance (m) of the pan's bottom from the plate's centre below which the pan
/// is set down (before the transfer's time is up).
pub const PLACED: f64 = 0.01;
/// Fraction of each flexion joint's range from the open pose that the fingers close to.
pub const CLOSE: f64 = 1.0;
/// Control steps of the approach, the descent, the transfer and the setting down.
pub const MOVE_STEPS: usize = 30;
/// Control steps over which the fingers close (and open).
pub const CLOSE_STEPS: usize = 15;
/// Control steps of the lift.
pub const LIFT_STEPS: usize = 20;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Above,
    Down,
    Close,
    Lift,
    Transfer,
    Lower,
    Open,
    Rise,
}

/// The expert's state.
pub struct OrcaPan {
    hand: OrcaHand,
    handle: usize,
    bottom: usize,
    plate: usize,
    phase: Phase,
    t: usize,
    /// The hand's yaw (rad) about world z, fixed when the approach starts.
    yaw: f64,
    /// Where the palm took the pan (world), for the lift.
    grip: [f64; 3],
    /// Palm minus pan bottom (world) once lifted: where the palm goes for the bottom to be
    /// over the plate.
    carry: [f64; 3],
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
            phase: Phase::Above,
            t: 0,
            yaw: 0.0,
            grip: [0.0; 3],
            carry: [0.0; 3],
        })
    }

    /// The grip point on the pan's wall and the handle's direction (unit, horizontal, from
    /// the pan's centre outwards).
    fn handle(&self, env: &Env) -> ([f64; 3], [f64; 2]) {
        let d = env.data();
        let h = d.site_xpos()[self.handle];
        let b = d.site_xpos()[self.bottom];
        let (ux, uy) = (h[0] - b[0], h[1] - b[1]);
        let n = (ux * ux + uy * uy).sqrt().max(1e-9);
        let u = [ux / n, uy / n];
        (
            [
                b[0] + GRIP_RADIUS * u[0],
                b[1] + GRIP_RADIUS * u[1],
                b[2] + GRASP_HEIGHT,
            ],
            u,
        )
    }
}

impl Expert for OrcaPan {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        self.hand.reset(env, CLOSE);
        self.phase = Phase::Above;
        self.t = 0;
        // Fingers pointing from the wall into the pan, away from the handle: the palm-down
        // hand's fingers point (-sin yaw, cos yaw).
        let (_, u) = self.handle(env);
        self.yaw = u[0].atan2(-u[1]);
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let palm = self.hand.palm(env);
        let bottom = d.site_xpos()[self.bottom];
        let plate = d.site_xpos()[self.plate];
        // While carried, the pan hangs and swings in the grasp: the palm is steered by where
        // the pan's bottom is now, not by where it was when lifted.
        if matches!(self.phase, Phase::Transfer | Phase::Lower) {
            self.carry = [
                palm[0] - bottom[0],
                palm[1] - bottom[1],
                palm[2] - bottom[2],
            ];
        }
        let ramp = |n: usize| (self.t as f64 / n as f64).min(1.0);
        let over = |z: f64| {
            [
                plate[0] + self.carry[0],
                plate[1] + self.carry[1],
                plate[2] + self.carry[2] + z,
            ]
        };
        let (target, grip) = match self.phase {
            Phase::Above => {
                let (g, _) = self.handle(env);
                ([g[0], g[1], g[2] + CLEARANCE], 0.0)
            }
            Phase::Down => (self.handle(env).0, 0.0),
            Phase::Close => (self.grip, ramp(CLOSE_STEPS)),
            Phase::Lift => (
                [
                    self.grip[0],
                    self.grip[1],
                    self.grip[2] + CARRY_HEIGHT * ramp(LIFT_STEPS),
                ],
                1.0,
            ),
            Phase::Transfer => (over(CARRY_HEIGHT), 1.0),
            Phase::Lower => (over(SET_HEIGHT), 1.0),
            Phase::Open => (over(SET_HEIGHT), 1.0 - ramp(CLOSE_STEPS)),
            Phase::Rise => (over(SET_HEIGHT + CLEARANCE * ramp(LIFT_STEPS)), 0.0),
        };
        // Horizontal distance of the pan's bottom from the plate's centre.
        let off = ((bottom[0] - plate[0]).powi(2) + (bottom[1] - plate[1]).powi(2)).sqrt();
        // The hand turns while it carries, so the arm reaches the far side of the stove.
        let turn = match self.phase {
            Phase::Above | Phase::Down | Phase::Close | Phase::Lift => 0.0,
            Phase::Transfer => CARRY_YAW * ramp(MOVE_STEPS),
            _ => CARRY_YAW,
        };
        let r = self.hand.orientation(PALM_DOWN, self.yaw + turn);
        let action = self.hand.action(env, target.into(), &r, grip);
        self.t += 1;
        let next = match self.phase {
            Phase::Above if self.t >= MOVE_STEPS => Some(Phase::Down),
            Phase::Down if self.t >= MOVE_STEPS => Some(Phase::Close),
            Phase::Close if self.t > CLOSE_STEPS => Some(Phase::Lift),
            Phase::Lift if self.t > LIFT_STEPS => Some(Phase::Transfer),
            Phase::Transfer
                if (self.t >= MOVE_STEPS && off < PLACED) || self.t >= 2 * MOVE_STEPS =>
            {
                Some(Phase::Lower)
            }
            Phase::Lower if self.t >= MOVE_STEPS => Some(Phase::Open),
            Phase::Open if self.t > CLOSE_STEPS => Some(Phase::Rise),
            _ => None,
        };
        if let Some(p) = next {
            if p == Phase::Close {
                self.grip = palm.into();
            }
            self.phase = p;
            self.t = 0;
        }
        Ok(action)
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(OrcaPan::new(env)?))
}
