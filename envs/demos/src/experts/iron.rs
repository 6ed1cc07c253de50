//! The iron expert: a power grasp of the handle from above (fingers across it, through the gap
//! under it), a small lift, and a pass of the soleplate just above the right leg's markers,
//! steered by feedback on the iron's own bottom site, until three markers are visited.

use super::tool_common::{self as tc, Base, Pose, Script, posture};
use crate::Expert;
use dexforge_envs::{Env, EnvError};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;

/// Grasp-site offset (m) from the handle's centre along the fingers: the curled fingers wrap
/// the handle, so the palm centre sits behind it.
const GRIP_BEHIND: f64 = 0.045;
/// Height (m) of the grasp site relative to the handle's centre when closing: the palm,
/// 4.2 cm above the grasp site, presses lightly on the handle.
const GRIP_HEIGHT: f64 = -0.04;
/// Height (m) above the grasp height from which the hand descends.
const HOVER: f64 = 0.08;
/// Share of the handle's yaw the hand follows (yawing the base swings the palm sideways).
const YAW_SHARE: f64 = 0.5;
/// Pitch (ARRx, rad) of the hand: fingers inclined down towards the handle.
const PITCH: f64 = 0.1;
/// Height (m) the grip rises before the pass.
const LIFT: f64 = 0.05;
/// Height (m) of the iron's bottom site above a marker during the pass.
const PASS_HEIGHT: f64 = 0.012;
/// Markers passed over, in order (0 is at the waist end; the iron starts near the hem).
const ROUTE: [usize; 4] = [6, 5, 4, 3];

const APPROACH_STEPS: usize = 80;
const DESCEND_STEPS: usize = 60;
const CLOSE_STEPS: usize = 50;
const LIFT_STEPS: usize = 80;
const TRANSFER_STEPS: usize = 150;
const PASS_STEPS: usize = 50;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Descend,
    Close,
    Lift,
    Transfer,
    /// Passing to the route's k-th marker.
    Pass(usize),
}

/// The iron expert.
pub struct IronExpert {
    base: Base,
    grasp: usize,
    handle: usize,
    bottom: usize,
    iron: usize,
    markers: Vec<usize>,
    script: Script<Phase>,
    yaw: f64,
    grip: [f64; 3],
}

/// The closed power grasp.
fn closed() -> [f64; 24] {
    let f = [0.0, 1.6, 1.6, 1.6];
    posture::hand([0.0, 0.0], [f, f, f, f], 0.0, [0.0, 1.2, 0.0, 0.3, -0.8])
}

impl IronExpert {
    /// Binds to an iron environment.
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let m = env.model();
        // The leg's marker sites, leg_marker_0, leg_marker_1, ... as many as the scene has.
        let markers: Vec<usize> = (0..)
            .map_while(|k| m.name_to_id(O::mjOBJ_SITE, &format!("leg_marker_{k}")))
            .collect();
        if markers.len() <= ROUTE.iter().copied().max().unwrap_or(0) {
            // It passes over the markers of ROUTE, so it needs the highest-numbered one.
            return Err(EnvError::Count {
                user: "the iron expert".into(),
                what: "leg markers",
                expected: ROUTE.iter().copied().max().unwrap_or(0) + 1,
                found: markers.len(),
            });
        }
        Ok(IronExpert {
            base: Base::new(env)?,
            grasp: tc::id(m, O::mjOBJ_SITE, "S_grasp")?,
            handle: tc::id(m, O::mjOBJ_SITE, "iron_handle")?,
            bottom: tc::id(m, O::mjOBJ_SITE, "iron_bottom")?,
            iron: tc::id(m, O::mjOBJ_BODY, "iron")?,
            markers,
            script: Script::new(Phase::Approach, tc::REST),
            yaw: 0.0,
            grip: [0.0; 3],
        })
    }
}

impl Expert for IronExpert {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        let d = env.data();
        self.base.reset();
        // The handle runs along the iron's nose axis (its body x); fingers go across it.
        let u = tc::body_axis(d, self.iron, 0);
        let heading = u[1].atan2(u[0]);
        // At hand yaw 0 the fingers point along +y, across a handle along x.
        self.yaw = YAW_SHARE * tc::wrap(2.0 * heading) / 2.0;
        let fingers = [-self.yaw.sin(), self.yaw.cos(), 0.0];
        let h = tc::site(d, self.handle);
        self.grip = tc::add([h[0], h[1], h[2] + GRIP_HEIGHT], fingers, -GRIP_BEHIND);
        self.script = Script::new(Phase::Approach, tc::current(d, self.grasp));
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let hinges = [PITCH, self.yaw, 0.0];
        let at = |pos| Pose { pos, hinges };
        let bottom = tc::site(d, self.bottom);
        let palm = tc::site(d, self.grasp);
        let lifted = tc::add(self.grip, [0.0, 0.0, 1.0], LIFT);
        // Where the palm must go for the iron's bottom to reach `p`, assuming the grip holds.
        let palm_for = |p: [f64; 3]| tc::add(palm, tc::sub(p, bottom), 1.0);
        let over = |k: usize| {
            let m = tc::site(d, self.markers[ROUTE[k]]);
            at(palm_for([m[0], m[1], m[2] + PASS_HEIGHT]))
        };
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
                    self.base.reset();
                }
                (s.go(at(self.grip), CLOSE_STEPS, Phase::Lift), hand)
            }
            Phase::Lift => (s.go(at(lifted), LIFT_STEPS, Phase::Transfer), closed()),
            Phase::Transfer => {
                // Over the first marker at the lift's height, then down onto the pass.
                let first = over(0);
                let high = at([first.pos[0], first.pos[1], lifted[2].max(first.pos[2])]);
                (s.go(high, TRANSFER_STEPS, Phase::Pass(0)), closed())
            }
            Phase::Pass(k) => {
                let next = if k + 1 < ROUTE.len() {
                    Phase::Pass(k + 1)
                } else {
                    Phase::Pass(k)
                };
                (s.go(over(k), PASS_STEPS, next), closed())
            }
        };
        self.script.tick();
        if matches!(
            self.script.phase,
            Phase::Lift | Phase::Transfer | Phase::Pass(_)
        ) {
            self.base.correct(d, self.grasp, pose.pos);
        }
        let base = self.base.solve(d, self.grasp, pose);
        Ok(self.base.action(base, &hand))
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(IronExpert::new(env)?))
}
