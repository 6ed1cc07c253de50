//! The pan expert: a phase-scripted grasp of the handle from above (fingers across it), a
//! lift over the stove's rim, a transport that steers the pan bottom over the plate centre by
//! feedback on the pan's own position, and a lowering onto the plate.

use super::tool_common::{self as tc, Base, Pose, Script, posture};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;

/// Where along the handle (m from the pan's centre) the palm closes.
const GRIP_RADIUS: f64 = 0.19;
/// The nearest grip to the pan (m from its centre): the little finger clears the wall.
const GRIP_RADIUS_MIN: f64 = 0.16;
/// Leftmost grasp-site x (m) the base reaches with the hand pitched and turned.
const REACH_X: f64 = -0.3;
/// Grasp-site offset (m) from the handle point along the fingers' direction: the curled
/// fingers wrap the handle, so the palm centre sits behind it.
const GRIP_BEHIND: f64 = 0.02;
/// Height (m) of the grasp site above the handle's centre when closing.
const GRIP_HEIGHT: f64 = -0.045;
/// Height (m) above the grasp height from which the hand descends.
const HOVER: f64 = 0.1;
/// Share of the handle's yaw the hand follows: yawing the base swings the palm sideways
/// about the forearm's far-away origin, so the hand turns only part of the way.
const YAW_SHARE: f64 = 0.5;
/// Pitch (ARRx, rad) of the hand while grasping: fingers inclined down towards the handle.
const PITCH: f64 = 0.25;
/// Height (m) of the pan bottom above the plate while it is carried over.
const CARRY_CLEARANCE: f64 = 0.06;
/// Height (m) the grip rises before the transport.
const LIFT: f64 = 0.12;
/// Height (m) above the plate at which the pan bottom is let go.
const LAND_HEIGHT: f64 = 0.005;

/// Control steps per phase.
const APPROACH_STEPS: usize = 80;
const DESCEND_STEPS: usize = 70;
const CLOSE_STEPS: usize = 70;
const LIFT_STEPS: usize = 120;
const CARRY_STEPS: usize = 180;
const LOWER_STEPS: usize = 80;
const RELEASE_STEPS: usize = 40;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Descend,
    Close,
    Lift,
    Carry,
    Lower,
    Release,
}

/// The pan expert.
pub struct PanExpert {
    base: Base,
    grasp: usize,
    handle: usize,
    bottom: usize,
    plate: usize,
    pan: usize,
    script: Script<Phase>,
    /// Hand yaw (ARRy) for the grasp.
    yaw: f64,
    /// Grasp-site target at the start of closing.
    grip: [f64; 3],
    /// Grasp site minus pan bottom when the grip closed, the pan flat on the table.
    hold: [f64; 3],
}

/// The closed power grasp: fingers curled round the handle, thumb opposed.
fn closed() -> [f64; 24] {
    let f = [0.0, 1.6, 1.6, 1.6];
    posture::hand([0.0, 0.0], [f, f, f, f], 0.0, [0.0, 1.2, 0.0, 0.3, -0.8])
}

impl PanExpert {
    /// Binds to a pan environment.
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let m = env.model();
        Ok(PanExpert {
            base: Base::new(env)?,
            grasp: tc::id(m, O::mjOBJ_SITE, "S_grasp")?,
            handle: tc::id(m, O::mjOBJ_SITE, "pan_handle")?,
            bottom: tc::id(m, O::mjOBJ_SITE, "pan_bottom")?,
            plate: tc::id(m, O::mjOBJ_SITE, "plate_center")?,
            pan: tc::id(m, O::mjOBJ_BODY, "pan")?,
            script: Script::new(Phase::Approach, tc::REST),
            yaw: 0.0,
            grip: [0.0; 3],
            hold: [0.0; 3],
        })
    }
}

impl Expert for PanExpert {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        let d = env.data();
        self.base.reset();
        let centre = d.xpos()[self.pan];
        let h = tc::site(d, self.handle);
        let u = tc::sub(h, centre);
        let u = [u[0], u[1], 0.0];
        let u = tc::add([0.0; 3], u, 1.0 / tc::norm(u));
        // Fingers point across the handle: at yaw 0 they point along +y, the handle along -x.
        self.yaw = YAW_SHARE * tc::wrap(u[1].atan2(u[0]) - std::f64::consts::PI);
        let fingers = [-self.yaw.sin(), self.yaw.cos(), 0.0];
        // Far out to the left the base's x slide runs out: grip nearer the pan there.
        let radius = if u[0] < -0.5 {
            ((centre[0] - REACH_X) / -u[0]).clamp(GRIP_RADIUS_MIN, GRIP_RADIUS)
        } else {
            GRIP_RADIUS
        };
        let on_handle = tc::add(centre, u, radius);
        self.grip = tc::add(
            [on_handle[0], on_handle[1], h[2] + GRIP_HEIGHT],
            fingers,
            -GRIP_BEHIND,
        );
        self.script = Script::new(Phase::Approach, tc::current(d, self.grasp));
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let hinges = [PITCH, self.yaw, 0.0];
        let at = |pos| Pose { pos, hinges };
        let plate = tc::site(d, self.plate);
        let bottom = tc::site(d, self.bottom);
        let palm = tc::site(d, self.grasp);
        // Where the palm must go for the pan bottom to reach `p`, assuming the grip holds.
        let palm_for = |p: [f64; 3]| tc::add(palm, tc::sub(p, bottom), 1.0);
        let s = &mut self.script;
        let (pose, hand) = match s.phase {
            Phase::Approach => {
                let hover = at(tc::add(self.grip, [0.0, 0.0, 1.0], HOVER));
                (s.go(hover, APPROACH_STEPS, Phase::Descend), posture::OPEN)
            }
            Phase::Descend => (
                s.go(at(self.grip), DESCEND_STEPS, Phase::Close),
                posture::OPEN,
            ),
            Phase::Close => {
                let hand = posture::mix(&posture::OPEN, &closed(), s.ramp(CLOSE_STEPS));
                if s.t >= CLOSE_STEPS {
                    self.hold = tc::sub(palm, bottom);
                    // The servo error built up against the table is not the load's.
                    self.base.reset();
                }
                (s.go(at(self.grip), CLOSE_STEPS, Phase::Lift), hand)
            }
            Phase::Lift => {
                let up = at(tc::add(self.grip, [0.0, 0.0, 1.0], LIFT));
                (s.go(up, LIFT_STEPS, Phase::Carry), closed())
            }
            Phase::Carry => {
                let over = at(palm_for([plate[0], plate[1], plate[2] + CARRY_CLEARANCE]));
                (s.go(over, CARRY_STEPS, Phase::Lower), closed())
            }
            Phase::Lower => {
                // Height from the grip as it closed (the pan flat), so that the pan lands flat
                // even if it hangs tilted in the grip; across, feedback on the pan itself.
                let xy = palm_for(plate);
                let down = at([xy[0], xy[1], plate[2] + self.hold[2] + LAND_HEIGHT]);
                (s.go(down, LOWER_STEPS, Phase::Release), closed())
            }
            Phase::Release => {
                // The pan did not settle while held (tilted in the grip or on the rim):
                // let go over the plate; a slight drop counts.
                let k = s.ramp(RELEASE_STEPS);
                let up = at(tc::add(s.from.pos, [0.0, 0.0, 1.0], 0.05 * k));
                (up, posture::mix(&closed(), &posture::OPEN, k))
            }
        };
        self.script.tick();
        if matches!(self.script.phase, Phase::Carry | Phase::Lower) {
            self.base.correct(d, self.grasp, pose.pos);
        }
        let base = self.base.solve(d, self.grasp, pose);
        Ok(self.base.action(base, &hand))
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(PanExpert::new(env)?))
}
