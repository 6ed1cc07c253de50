//! Scripted expert for `orca-bottle`, through the twin's action interface only (end-effector
//! pose + hand joint targets): bring the open hand (fingers pointing down) over the cap, come
//! down so the fingers straddle it, close them round it, turn the hand about the vertical
//! through the palm in the opening direction, open the fingers, turn back, and grasp and turn
//! again until the cap is past the task's angle. The palm never leaves the cap between turns,
//! so the whole episode is one attempt by the task's count.
//!
//! The first closing of the fingers sweeps the cap the wrong way (up to about 2 rad on seeds
//! 0-9); the hand turning back open drags it most of the way back, and the second grasp's turn
//! opens it.

use super::orca_common::{OrcaHand, find};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

/// Height (m) of the palm centre above the cap's top while grasping.
pub const GRASP_HEIGHT: f64 = 0.04;
/// Height (m) of the palm above its grasp point on the way in.
pub const CLEARANCE: f64 = 0.1;
/// Fraction of each flexion joint's range from the open pose that the fingers close to.
pub const CLOSE: f64 = 0.8;
/// Turn (rad) of one grasp about the cap's axis.
pub const TURN: f64 = 1.2;
/// Control steps over which the fingers close (and open).
pub const CLOSE_STEPS: usize = 12;
/// Control steps of one turn (and of the turn back).
pub const TURN_STEPS: usize = 20;
/// Control steps of the approach and of the descent.
pub const MOVE_STEPS: usize = 30;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Above,
    Down,
    Close,
    Turn,
    Open,
    Back,
}

/// The expert's state.
pub struct OrcaBottle {
    hand: OrcaHand,
    cap: usize,
    phase: Phase,
    t: usize,
}

impl OrcaBottle {
    /// An expert for `env` (an `orca-bottle` environment).
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        Ok(OrcaBottle {
            hand: OrcaHand::new(env, "orca-bottle")?,
            cap: find(env, "orca-bottle", MjtObjBase::mjOBJ_SITE, "cap_top")?,
            phase: Phase::Above,
            t: 0,
        })
    }
}

impl Expert for OrcaBottle {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        self.hand.reset(env, CLOSE);
        self.phase = Phase::Above;
        self.t = 0;
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let c = env.data().site_xpos()[self.cap];
        let grasp = [c[0], c[1], c[2] + GRASP_HEIGHT];
        let ramp = |n: usize| (self.t as f64 / n as f64).min(1.0);
        let (target, yaw, grip) = match self.phase {
            Phase::Above => ([grasp[0], grasp[1], grasp[2] + CLEARANCE], 0.0, 0.0),
            Phase::Down => (grasp, 0.0, 0.0),
            Phase::Close => (grasp, 0.0, ramp(CLOSE_STEPS)),
            Phase::Turn => (grasp, TURN * ramp(TURN_STEPS), 1.0),
            Phase::Open => (grasp, TURN, 1.0 - ramp(CLOSE_STEPS)),
            Phase::Back => (grasp, TURN * (1.0 - ramp(TURN_STEPS)), 0.0),
        };
        // The home orientation (fingers down, palm facing -y), turned about the vertical.
        let r = self.hand.orientation(0.0, yaw);
        let action = self.hand.action(env, target.into(), &r, grip);
        self.t += 1;
        let next = match self.phase {
            Phase::Above if self.t >= MOVE_STEPS => Some(Phase::Down),
            Phase::Down if self.t >= MOVE_STEPS => Some(Phase::Close),
            Phase::Close if self.t > CLOSE_STEPS => Some(Phase::Turn),
            Phase::Turn if self.t > TURN_STEPS => Some(Phase::Open),
            Phase::Open if self.t > CLOSE_STEPS => Some(Phase::Back),
            Phase::Back if self.t > TURN_STEPS => Some(Phase::Down),
            _ => None,
        };
        if let Some(p) = next {
            self.phase = p;
            self.t = 0;
        }
        Ok(action)
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(OrcaBottle::new(env)?))
}
