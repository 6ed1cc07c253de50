//! The drill expert: the hand rolled a quarter turn (thumb up, palm facing the grip's side)
//! and yawed with the drill wraps the grip from the side with the index finger across its
//! front at the trigger, lifts the drill a little and carries it, turning it square to the
//! board, until the bit tip rests just in front of the board, steering by feedback on the bit
//! tip's own position; there it holds still.

use super::tool_common::{self as tc, Base, Pose, Script, posture};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;

/// Roll of the hand (ARRz, rad): palm facing -x, thumb up.
const ROLL: f64 = 1.45;
/// Grasp-site offset (m) behind the grip centre along the fingers.
const GRIP_BEHIND: f64 = 0.035;
/// Grasp-site offset (m) from the grip centre along world x: the grasp site lies 4.2 cm in
/// front of the palm and the grip is 4 cm wide, so at -0.025 the palm presses lightly.
const GRIP_SIDE: f64 = -0.025;
/// Grasp-site offset (m) above the grip's centre (the index finger at the trigger's height).
const GRIP_UP: f64 = 0.0;
/// Sideways stand-off (m) from which the hand closes in on the grip.
const STANDOFF: f64 = 0.1;
/// Height (m) the drill is lifted for the transport.
const LIFT: f64 = 0.03;
/// Where the bit tip is aimed: this far (m) in front of the board's face.
const TIP_GAP: f64 = 0.008;
/// Half width (m) of the part of the face the tip is steered into.
const FACE_X: f64 = 0.1;

/// The index finger's joints (FFJ3..FFJ0) in the hand's joint order.
const INDEX: [usize; 4] = [2, 3, 4, 5];

const APPROACH_STEPS: usize = 90;
const SIDLE_STEPS: usize = 60;
const CLOSE_STEPS: usize = 50;
const LIFT_STEPS: usize = 50;
const CARRY_STEPS: usize = 100;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Sidle,
    Close,
    Lift,
    Carry,
    Hold,
}

/// The drill expert.
pub struct DrillExpert {
    base: Base,
    grasp: usize,
    handle: usize,
    tip: usize,
    face: usize,
    fftip: usize,
    trigger: usize,
    script: Script<Phase>,
    /// Grasp-site target when closing.
    grip: [f64; 3],
    drill: usize,
    /// The drill's yaw (rad) at reset, away from its bit pointing at the board: the hand
    /// takes the grip at the same yaw, so that the index finger meets the trigger as it does
    /// on an unturned drill.
    yaw: f64,
}

/// Fingers wrapped round the grip, the index finger hooked less so that its tip stays at
/// the trigger; thumb away.
fn closed() -> [f64; 24] {
    let f = [0.0, 1.6, 1.6, 1.6];
    let index = [0.0, 1.3, 1.2, 0.8];
    posture::hand([0.0, 0.0], [index, f, f, f], 0.0, posture::THUMB_AWAY)
}

impl DrillExpert {
    /// Binds to a drill environment.
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let m = env.model();
        Ok(DrillExpert {
            base: Base::new(env)?,
            grasp: tc::id(m, O::mjOBJ_SITE, "S_grasp")?,
            handle: tc::id(m, O::mjOBJ_SITE, "drill_handle")?,
            tip: tc::id(m, O::mjOBJ_SITE, "drill_bit_tip")?,
            face: tc::id(m, O::mjOBJ_SITE, "board_face")?,
            fftip: tc::id(m, O::mjOBJ_SITE, "S_fftip")?,
            trigger: tc::id(m, O::mjOBJ_SITE, "drill_trigger")?,
            script: Script::new(Phase::Approach, tc::REST),
            grip: [0.0; 3],
            drill: tc::id(m, O::mjOBJ_BODY, "drill")?,
            yaw: 0.0,
        })
    }
}

impl Expert for DrillExpert {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        let d = env.data();
        self.base.reset();
        let h = tc::site(d, self.handle);
        // The drill's x axis is its bit.
        let bit = tc::body_axis(d, self.drill, 0);
        self.yaw = (-bit[0]).atan2(bit[1]);
        let (s, c) = self.yaw.sin_cos();
        self.grip = [
            h[0] + c * GRIP_SIDE + s * GRIP_BEHIND,
            h[1] + s * GRIP_SIDE - c * GRIP_BEHIND,
            h[2] + GRIP_UP,
        ];
        self.script = Script::new(Phase::Approach, tc::current(d, self.grasp));
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        // ARRy turns the hand about the vertical.
        let hinges = [0.0, self.yaw, ROLL];
        let at = |pos| Pose { pos, hinges };
        let (ys, yc) = self.yaw.sin_cos();
        let palm = tc::site(d, self.grasp);
        let tip = tc::site(d, self.tip);
        let face = tc::site(d, self.face);
        let lifted = tc::add(self.grip, [0.0, 0.0, 1.0], LIFT);
        // Where the palm must go for the bit tip to reach just in front of the face, inside
        // its outline, assuming the grip holds; the hand keeps its carrying height.
        let aim = [
            tip[0].clamp(face[0] - FACE_X, face[0] + FACE_X),
            face[1] - TIP_GAP,
            tip[2],
        ];
        let want = tc::add(palm, tc::sub(aim, tip), 1.0);
        // The carry turns the hand back to yaw 0, the bit square to the board.
        let on_board = Pose {
            pos: [want[0], want[1], lifted[2]],
            hinges: [0.0, 0.0, ROLL],
        };
        let s = &mut self.script;
        let (pose, hand) = match s.phase {
            Phase::Approach => {
                let beside = at(tc::add(self.grip, [yc, ys, 0.0], STANDOFF));
                (
                    s.go(beside, APPROACH_STEPS, Phase::Sidle),
                    posture::open_thumb_away(),
                )
            }
            Phase::Sidle => (
                s.go(at(self.grip), SIDLE_STEPS, Phase::Close),
                posture::open_thumb_away(),
            ),
            Phase::Close => {
                let hand =
                    posture::mix(&posture::open_thumb_away(), &closed(), s.ramp(CLOSE_STEPS));
                (s.go(at(self.grip), CLOSE_STEPS, Phase::Lift), hand)
            }
            Phase::Lift => (s.go(at(lifted), LIFT_STEPS, Phase::Carry), closed()),
            Phase::Carry => (s.go(on_board, CARRY_STEPS, Phase::Hold), closed()),
            // Held where the carry ended: steering on while the bit touches the face levers
            // the drill round in the grasp.
            Phase::Hold => (s.from, closed()),
        };
        self.script.tick();
        let mut hand = hand;
        if matches!(self.script.phase, Phase::Carry | Phase::Hold) {
            // The index finger's tip onto the trigger, by inverse kinematics of the finger.
            let trigger = tc::site(d, self.trigger);
            self.base
                .finger_to(d, self.fftip, &INDEX, trigger, &mut hand);
        }
        if self.script.phase == Phase::Carry {
            self.base.correct(d, self.grasp, pose.pos);
        }
        let base = self.base.solve(d, self.grasp, pose);
        Ok(self.base.action(base, &hand))
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(DrillExpert::new(env)?))
}
