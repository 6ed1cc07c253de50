//! Scripted expert for `orca-sponge` (and `orca-sponge-unseen`), through the twin's action
//! interface only (end-effector pose + hand joint targets): turn the palm down, come down over
//! the sponge with the hand open, close the fingers round it, lift it over the plate, set it
//! down, then carry it round the plate's centre until the rule counts three turns. The circle
//! is steered by where the sponge is now (the target leads its angle round the plate by
//! [`LEAD`]), and a sponge that did not come up with the hand, or slipped out of it, is
//! grasped again: each command is a function of the state and the phase, not of a clock alone.

use super::orca_common::{OrcaHand, find};
use crate::Expert;
use dexforge_envs::math::{UnitQuat, Vec3, quat_from_wxyz, quat_to_wxyz};
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

pub use super::orca_common::PALM_DOWN;
/// Height (m) of the palm site above the sponge's starting centre when grasping: below what the
/// palm can reach, so the palm presses on the sponge while the fingers close.
pub const GRASP_HEIGHT: f64 = 0.03;
/// Height (m) of the palm site above the plate's centre while the sponge is on the plate.
pub const PLATE_HEIGHT: f64 = 0.045;
/// Height (m) of the palm above its targets on the way (approach and transfer).
pub const CLEARANCE: f64 = 0.12;
/// Fraction of each finger joint's range from the open pose to close to.
pub const CLOSE: f64 = 0.8;
/// Height (m) the palm target rises while the fingers close.
pub const CLOSE_RISE: f64 = 0.03;
/// Control steps over which the fingers close.
pub const CLOSE_STEPS: usize = 15;
/// Radius (m) of the sponge's circles.
pub const CIRCLE_RADIUS: f64 = 0.04;
/// Distance (m) from the plate's centre, towards the arm's base, of the centre of the
/// sponge's circles (which still go round the plate's centre): at 0 the far side of the
/// circle was out of the low arm's reach on one more of seeds 0-19.
pub const SHIFT: f64 = 0.015;
/// Angle (rad) by which the circling target leads the sponge's angle round the plate.
pub const LEAD: f64 = std::f64::consts::FRAC_PI_3;
/// Height (m) above its start the sponge must have risen by the end of the transfer's first
/// [`CHECK_STEPS`], else it is grasped again.
pub const LIFTED: f64 = 0.03;
/// Control steps into the transfer after which the lift is checked.
pub const CHECK_STEPS: usize = 10;
/// Horizontal distance (m) of the sponge from the palm beyond which it has slipped out of
/// the hand (while lowered or circling), and is grasped again.
pub const SLIPPED: f64 = 0.06;
/// Control steps of the descent onto the sponge.
pub const DOWN_STEPS: usize = 15;
/// Control steps after which a phase moves on even if its waypoint is not reached.
pub const PHASE_STEPS: usize = 40;
/// Distance (m) of the palm from a waypoint that counts as reached.
pub const REACHED: f64 = 0.01;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Above,
    Down,
    Close,
    Transfer,
    Lower,
    Circle,
}

/// The expert's state.
pub struct OrcaSponge {
    hand: OrcaHand,
    sponge: usize,
    plate: usize,
    quat: [f64; 4],
    phase: Phase,
    t: usize,
    /// The arm's base (world).
    base: [f64; 3],
    /// Where the sponge was when the descent began (the grasp height stays there).
    grasp: [f64; 3],
}

impl OrcaSponge {
    /// An expert for `env` (an `orca-sponge` environment).
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        Ok(OrcaSponge {
            hand: OrcaHand::new(env, "orca-sponge")?,
            sponge: find(env, "orca-sponge", MjtObjBase::mjOBJ_BODY, "sponge")?,
            plate: find(env, "orca-sponge", MjtObjBase::mjOBJ_SITE, "plate_center")?,
            quat: [1.0, 0.0, 0.0, 0.0],
            phase: Phase::Above,
            t: 0,
            grasp: [0.0; 3],
            base: {
                let b = find(env, "orca-sponge", MjtObjBase::mjOBJ_BODY, "panda0_link0")?;
                env.data().xpos()[b]
            },
        })
    }
}

impl Expert for OrcaSponge {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        let hold = self.hand.arm.hold_action(env.data());
        let r = UnitQuat::from_axis_angle(&Vec3::x_axis(), PALM_DOWN).into_inner();
        self.quat = quat_to_wxyz(&(r * quat_from_wxyz([hold[3], hold[4], hold[5], hold[6]])));
        self.hand.reset(env, CLOSE);
        self.phase = Phase::Above;
        self.t = 0;
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let palm = self.hand.palm(env);
        let s = d.xpos()[self.sponge];
        let c = d.site_xpos()[self.plate];
        let low = c[2] + PLATE_HEIGHT;
        // The sponge circles a point short of the plate's centre on the arm's side, round
        // the centre still, so that the far side of the circle stays within reach; the palm
        // is steered by where the sponge sits in the hand.
        let ee = self.hand.arm.ee_pose(d).0;
        let out = horizontal(ee - Vec3::from(self.base))
            .try_normalize(1e-9)
            .unwrap_or_else(Vec3::zeros);
        let o = Vec3::from(c) - SHIFT * out;
        let angle = (s[1] - o[1]).atan2(s[0] - o[0]) + LEAD;
        let target = match self.phase {
            Phase::Above => [s[0], s[1], s[2] + CLEARANCE],
            Phase::Down => [s[0], s[1], self.grasp[2] + GRASP_HEIGHT],
            // Rising a little as the fingers close keeps their tips off the table.
            Phase::Close => {
                let rise = CLOSE_RISE * (self.t as f64 / CLOSE_STEPS as f64).min(1.0);
                [s[0], s[1], self.grasp[2] + GRASP_HEIGHT + rise]
            }
            Phase::Transfer => [c[0], c[1], c[2] + CLEARANCE],
            Phase::Lower => [c[0], c[1], low],
            Phase::Circle => [
                o[0] + CIRCLE_RADIUS * angle.cos() + palm[0] - s[0],
                o[1] + CIRCLE_RADIUS * angle.sin() + palm[1] - s[1],
                low,
            ],
        };
        let err = (palm - Vec3::from(target)).norm();
        let grip = match self.phase {
            Phase::Above | Phase::Down => 0.0,
            Phase::Close => (self.t as f64 / CLOSE_STEPS as f64).min(1.0),
            _ => 1.0,
        };
        // The palm site rides on the flange: command the flange where it puts the palm on
        // the target.
        let mut action: Vec<f64> = (0..3).map(|i| target[i] - (palm[i] - ee[i])).collect();
        action.extend_from_slice(&self.quat);
        action.extend(
            self.hand
                .open
                .iter()
                .zip(&self.hand.closed)
                .map(|(o, k)| o + grip * (k - o)),
        );
        self.t += 1;
        let next = match self.phase {
            Phase::Above if (err < REACHED && self.t > 10) || self.t > PHASE_STEPS => {
                Some(Phase::Down)
            }
            Phase::Down if (err < REACHED && self.t > 5) || self.t > DOWN_STEPS => {
                Some(Phase::Close)
            }
            Phase::Close if self.t > CLOSE_STEPS => Some(Phase::Transfer),
            Phase::Transfer if err < REACHED || self.t > PHASE_STEPS => Some(Phase::Lower),
            Phase::Lower if self.t > 10 => Some(Phase::Circle),
            _ => None,
        };
        // A sponge left behind, or out of the hand, is grasped again from where it lies.
        let apart = horizontal(Vec3::from(s) - palm).norm();
        let dropped = match self.phase {
            Phase::Transfer => self.t == CHECK_STEPS && s[2] - self.grasp[2] < LIFTED,
            Phase::Lower | Phase::Circle => apart > SLIPPED,
            _ => false,
        };
        let next = if dropped { Some(Phase::Above) } else { next };
        if let Some(p) = next {
            if p == Phase::Down {
                self.grasp = s;
            }
            self.phase = p;
            self.t = 0;
        }
        Ok(action)
    }
}

/// `v` without its vertical part.
fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v[0], v[1], 0.0)
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(OrcaSponge::new(env)?))
}
