//! Hammer expert: a phase-scripted pinch of the handle, a lift, and a turn that swings the
//! hammer's striking face into the nail.
//!
//! The arm has only pitch and yaw, so the palm stays 0.16 m or more behind the nail in y: the
//! hammer has to point forward from the hand. The palm (radially deviated, so the hammer lies
//! turned in the hand) comes down behind the handle, the fingers pinch it from the front
//! against the thumb from behind, and the hand lifts it. Then the arm's yaw and the wrist's
//! ulnar deviation both turn to their limits, which swings the head forward and right onto the
//! nail head while the pitch keeps the striking face at the nail's height; the turn pushes the
//! nail in along its axis (a press, not a blow: the nail only has friction to overcome).

use super::dapg_common::{Servo, add, body, cartesian_step, norm, site, sub};
use crate::Expert;
use dexforge_envs::{Env, EnvError};

/// Offset of the palm centre from the hammer's origin (the handle's centre) at the pinch (m,
/// world frame): behind the handle and above its axis, so the curled fingers meet it from
/// the front and the thumb from behind.
const GRASP_OFFSET: [f64; 3] = [-0.01, -0.03, 0.03];
/// Height of the palm centre above the pinch while approaching (m).
const HOVER: f64 = 0.06;
/// Where the palm lifts the hammer to before the turn (m, world frame).
const LIFT_TO: [f64; 3] = [0.0, -0.2, 0.2];
/// Wrist deviation (WRJ1, rad) held until the turn: its radial limit, so the turn that
/// follows runs over the joint's whole range.
const DEVIATION_START: f64 = 0.175;
/// Targets the turn ends at: arm yaw (ARRy) and wrist deviation (WRJ1) at their limits.
const YAW_END: f64 = -0.3;
const DEVIATION_END: f64 = -0.52;
/// Per-step change of the yaw and deviation targets while turning (rad).
const YAW_RATE: f64 = 0.01;
const DEVIATION_RATE: f64 = 0.015;
/// Largest joint-target lead over the joint (rad): sets the arm's top speed.
const MAX_STEP: f64 = 0.15;
/// The same for the pitch that holds the striking face at the nail's height.
const HEIGHT_STEP: f64 = 0.1;
/// Steps after which the approach gives way to the descent even if the palm is not there.
const APPROACH_STEPS: usize = 25;
/// Most steps spent lowering the palm onto the handle.
const DESCEND_STEPS: usize = 25;
/// Steps over which the fingers close, and steps of closing before the lift.
const CLOSE_RAMP: usize = 10;
const CLOSE_STEPS: usize = 15;
/// Steps of lifting before the turn.
const LIFT_STEPS: usize = 30;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Descend(usize),
    Close(usize),
    Lift(usize),
    Turn(usize),
}

/// What moves the arm this step.
enum Drive {
    /// The palm centre goes to this point (arm pitch, yaw and wrist flexion).
    Palm([f64; 3]),
    /// The n-th step of the turn: yaw and deviation sweep, the pitch holds the face's height.
    Turn(usize),
}

/// The hammer expert.
pub struct HammerExpert {
    servo: Servo,
    palm: usize,
    hammer: usize,
    /// The striking face of the head (the task's `tool` site).
    face: usize,
    nail: usize,
    /// Arm pitch, arm yaw and wrist flexion: they place the palm.
    reach: Vec<usize>,
    pitch: usize,
    yaw: usize,
    deviation: usize,
    phase: Phase,
    steps: usize,
    q_des: Vec<f64>,
}

impl HammerExpert {
    /// Binds to a hammer environment.
    pub fn new(env: &Env) -> Result<Self, EnvError> {
        let servo = Servo::new(env)?;
        let reach = ["ARRx", "ARRy", "WRJ0"]
            .iter()
            .map(|j| servo.index(j))
            .collect::<Result<_, _>>()?;
        Ok(HammerExpert {
            palm: site(env, "S_grasp")?,
            hammer: body(env, "Object")?,
            face: site(env, "tool")?,
            nail: site(env, "S_target")?,
            pitch: servo.index("ARRx")?,
            yaw: servo.index("ARRy")?,
            deviation: servo.index("WRJ1")?,
            q_des: vec![0.0; servo.len()],
            reach,
            servo,
            phase: Phase::Approach,
            steps: 0,
        })
    }

    /// Finger targets: open, or pinching by `c` in [0, 1] (the fingers curl to their limits
    /// so that they squeeze the handle against the thumb).
    fn fingers(&mut self, c: f64) {
        let thumb = [
            ("THJ4", 0.5),
            ("THJ3", 1.2 * c),
            ("THJ2", 0.0),
            ("THJ1", 0.5 * c),
            ("THJ0", 0.0),
        ];
        self.servo.curl(&mut self.q_des, c, [1.6, 1.6, 1.0], &thumb);
    }
}

impl Expert for HammerExpert {
    fn reset(&mut self, _env: &Env) -> Result<(), EnvError> {
        self.servo.reset();
        self.q_des.iter_mut().for_each(|x| *x = 0.0);
        self.phase = Phase::Approach;
        self.steps = 0;
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let palm = d.site_xpos()[self.palm];
        let grasp = add(d.xpos()[self.hammer], GRASP_OFFSET);
        let t = self.steps;
        self.steps += 1;
        let (drive, close) = match self.phase {
            Phase::Approach => {
                let above = add(grasp, [0.0, 0.0, HOVER]);
                if norm(sub(above, palm)) < 0.02 || t > APPROACH_STEPS {
                    self.phase = Phase::Descend(0);
                }
                (Drive::Palm(above), 0.0)
            }
            Phase::Descend(n) => {
                self.phase = if norm(sub(grasp, palm)) < 0.01 || n + 1 > DESCEND_STEPS {
                    Phase::Close(0)
                } else {
                    Phase::Descend(n + 1)
                };
                (Drive::Palm(grasp), 0.0)
            }
            Phase::Close(n) => {
                self.phase = if n + 1 > CLOSE_STEPS {
                    Phase::Lift(0)
                } else {
                    Phase::Close(n + 1)
                };
                (Drive::Palm(grasp), (n as f64 / CLOSE_RAMP as f64).min(1.0))
            }
            Phase::Lift(n) => {
                self.phase = if n + 1 > LIFT_STEPS {
                    Phase::Turn(0)
                } else {
                    Phase::Lift(n + 1)
                };
                (Drive::Palm(LIFT_TO), 1.0)
            }
            Phase::Turn(n) => {
                self.phase = Phase::Turn(n + 1);
                (Drive::Turn(n + 1), 1.0)
            }
        };
        self.fingers(close);
        match drive {
            Drive::Palm(goal) => {
                self.servo.reach(
                    env,
                    &mut self.q_des,
                    self.palm,
                    sub(goal, palm),
                    &self.reach,
                    MAX_STEP,
                );
                self.q_des[self.deviation] = DEVIATION_START;
            }
            Drive::Turn(n) => {
                // Yaw and deviation sweep the hammer round; the pitch alone holds the
                // striking face at the nail's height (the wrist flexion stays where the
                // lift left it).
                let rise = d.site_xpos()[self.nail][2] - d.site_xpos()[self.face][2];
                let step = cartesian_step(
                    env,
                    &self.servo,
                    self.palm,
                    [0.0, 0.0, rise],
                    &[self.pitch],
                    HEIGHT_STEP,
                );
                self.q_des[self.pitch] = self.servo.positions(env)[self.pitch] + step[0];
                self.q_des[self.yaw] = (-YAW_RATE * n as f64).max(YAW_END);
                self.q_des[self.deviation] =
                    (DEVIATION_START - DEVIATION_RATE * n as f64).max(DEVIATION_END);
            }
        }
        Ok(self.servo.action(env, &self.q_des))
    }
}

/// Makes the expert for `env` (the expert table's constructor).
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(HammerExpert::new(env)?))
}
