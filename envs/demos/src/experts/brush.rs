//! The brush expert: the hand rolled thumb-up (thumb turned away) closes round the brush's
//! handle just above the cup's rim, draws it straight up out of the cup, tilts it so the
//! bristles lead, and presses the bristles onto the board's face, steering by feedback on the
//! brush tip's own position.

use super::tool_common::{self as tc, Base, Pose, Script, posture};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;

/// Roll of the hand (ARRz, rad): palm facing -x, thumb up.
const ROLL: f64 = 1.45;
/// Pitch (ARRx, rad) while presenting the brush: its top, the bristles, leans towards the
/// board ahead of the fingers wrapped round it.
const PRESENT_PITCH: f64 = 0.35;
/// Distance (m) along the brush from its base at which the hand closes.
const GRIP_ALONG: f64 = 0.135;
/// Grasp-site offset (m) along world x from the brush's axis: the grasp site lies 4.2 cm in
/// front of the palm, the handle's radius is 8 mm.
const GRIP_SIDE: f64 = -0.037;
/// Grasp-site offset (m) behind the brush along the fingers: the handle sits under the
/// fingers' middle phalanges, so the bristles lead the knuckles to the board (at 0.02 the
/// proximal phalanges met the board before the bristles on most failed seeds).
const GRIP_BEHIND: f64 = 0.035;
/// Sideways stand-off (m) from which the hand closes in.
const STANDOFF: f64 = 0.08;
/// Height (m) the brush is drawn up: its base clears the cup's rim.
const LIFT: f64 = 0.13;
/// Height (m) of the bristles' tip when presented to the board.
const TIP_HEIGHT: f64 = 0.17;
/// How far (m) short of the face the bristles first stop, then how far past it they are
/// pressed (the face stops them).
const SHORT: f64 = 0.05;
const PRESS: f64 = 0.0;
/// Where across the board (m from its centre) the stroke lands.
const ACROSS: f64 = 0.0;

const APPROACH_STEPS: usize = 90;
const SIDLE_STEPS: usize = 50;
const CLOSE_STEPS: usize = 50;
const LIFT_STEPS: usize = 80;
const CARRY_STEPS: usize = 120;
const PRESS_STEPS: usize = 120;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Sidle,
    Close,
    Lift,
    Carry,
    Press,
}

/// Fingers wrapped round the handle, thumb away.
fn closed() -> [f64; 24] {
    let f = [0.0, 1.6, 1.6, 1.6];
    posture::hand([0.0, 0.0], [f, f, f, f], 0.0, posture::THUMB_AWAY)
}

/// The brush expert.
pub struct BrushExpert {
    base: Base,
    grasp: usize,
    tip: usize,
    face: usize,
    brush: usize,
    script: Script<Phase>,
    grip: [f64; 3],
}

impl BrushExpert {
    /// Binds to a brush environment.
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let m = env.model();
        Ok(BrushExpert {
            base: Base::new(env)?,
            grasp: tc::id(m, O::mjOBJ_SITE, "S_grasp")?,
            tip: tc::id(m, O::mjOBJ_SITE, "brush_tip")?,
            face: tc::id(m, O::mjOBJ_SITE, "board_face")?,
            brush: tc::id(m, O::mjOBJ_BODY, "brush")?,
            script: Script::new(Phase::Approach, tc::REST),
            grip: [0.0; 3],
        })
    }
}

impl Expert for BrushExpert {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        let d = env.data();
        self.base.reset();
        let axis = tc::body_axis(d, self.brush, 2);
        let p = tc::add(d.xpos()[self.brush], axis, GRIP_ALONG);
        self.grip = [p[0] + GRIP_SIDE, p[1] - GRIP_BEHIND, p[2]];
        self.script = Script::new(Phase::Approach, tc::current(d, self.grasp));
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let upright = [0.0, 0.0, ROLL];
        let tilted = [PRESENT_PITCH, 0.0, ROLL];
        let palm = tc::site(d, self.grasp);
        let tip = tc::site(d, self.tip);
        let face = tc::site(d, self.face);
        let palm_for = |p: [f64; 3]| tc::add(palm, tc::sub(p, tip), 1.0);
        let lifted = tc::add(self.grip, [0.0, 0.0, 1.0], LIFT);
        let at = |pos, hinges| Pose { pos, hinges };
        let s = &mut self.script;
        let (pose, hand) = match s.phase {
            Phase::Approach => {
                let beside = at(tc::add(self.grip, [1.0, 0.0, 0.0], STANDOFF), upright);
                (
                    s.go(beside, APPROACH_STEPS, Phase::Sidle),
                    posture::open_thumb_away(),
                )
            }
            Phase::Sidle => (
                s.go(at(self.grip, upright), SIDLE_STEPS, Phase::Close),
                posture::open_thumb_away(),
            ),
            Phase::Close => {
                let hand =
                    posture::mix(&posture::open_thumb_away(), &closed(), s.ramp(CLOSE_STEPS));
                (s.go(at(self.grip, upright), CLOSE_STEPS, Phase::Lift), hand)
            }
            Phase::Lift => (
                s.go(at(lifted, upright), LIFT_STEPS, Phase::Carry),
                closed(),
            ),
            Phase::Carry => {
                let short = [face[0] + ACROSS, face[1] - SHORT, TIP_HEIGHT];
                (
                    s.go(at(palm_for(short), tilted), CARRY_STEPS, Phase::Press),
                    closed(),
                )
            }
            Phase::Press => {
                let on = [face[0] + ACROSS, face[1] + PRESS, TIP_HEIGHT];
                (
                    s.go(at(palm_for(on), tilted), PRESS_STEPS, Phase::Press),
                    closed(),
                )
            }
        };
        self.script.tick();
        if self.script.phase == Phase::Carry {
            self.base.correct(d, self.grasp, pose.pos);
        }
        let base = self.base.solve(d, self.grasp, pose);
        Ok(self.base.action(base, &hand))
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(BrushExpert::new(env)?))
}
