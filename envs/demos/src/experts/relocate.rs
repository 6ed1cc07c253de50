//! Relocate expert: a phase-scripted grasp with feedback on the ball's and the palm's
//! positions. The palm (palm down) goes above the ball, descends, the fingers and thumb close
//! around it, and the grasped ball is carried to the target and held there.

use super::dapg_common::{Servo, add, body, cartesian_step, norm, site, sub};
use crate::Expert;
use dexforge_envs::{Env, EnvError};

/// Height of the palm centre above the ball while approaching (m).
const HOVER: f64 = 0.05;
/// Offset of the palm centre (S_grasp, 5 cm below the fingers' plane) from the ball's centre
/// at the grasp (m, world frame): the ball sits under the finger bases, touching the palm.
const GRASP_OFFSET: [f64; 3] = [0.0, -0.035, -0.003];
/// Largest joint-target lead over the joint (m or rad): sets the arm's top speed.
const MAX_STEP: f64 = 0.15;
/// The same while carrying the ball.
const CARRY_STEP: f64 = 0.05;
/// Most steps spent lowering the palm onto the ball.
const DESCEND_STEPS: usize = 15;
/// Steps of the palm's current motion the arm aims ahead by.
const LEAD: f64 = 4.0;
/// Steps the fingers get to close before lifting.
const CLOSE_STEPS: usize = 12;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Approach,
    Descend(usize),
    Close(usize),
    Carry,
}

/// The relocate expert.
pub struct Relocate {
    servo: Servo,
    palm: usize,
    ball: usize,
    target: usize,
    /// The arm joints that place the palm: the three slides and the pitch hinge (the
    /// vertical slide alone cannot lower the palm to the table).
    reach: Vec<usize>,
    /// The arm hinges held at zero.
    hold: Vec<usize>,
    phase: Phase,
    q_des: Vec<f64>,
    last_palm: Option<[f64; 3]>,
}

/// Makes the relocate expert for `env`.
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    let servo = Servo::new(env)?;
    let reach = ["ARTx", "ARTy", "ARTz", "ARRx"]
        .iter()
        .map(|j| servo.index(j))
        .collect::<Result<_, _>>()?;
    let hold = ["ARRy", "ARRz"]
        .iter()
        .map(|j| servo.index(j))
        .collect::<Result<_, _>>()?;
    Ok(Box::new(Relocate {
        palm: site(env, "S_grasp")?,
        ball: body(env, "Object")?,
        target: site(env, "target")?,
        q_des: vec![0.0; servo.len()],
        servo,
        reach,
        hold,
        phase: Phase::Approach,
        last_palm: None,
    }))
}

impl Relocate {
    /// Finger targets: open, or closed by `c` in [0, 1].
    fn fingers(&mut self, c: f64) {
        let flex = |j: &str| -> Option<f64> {
            Some(match j {
                // Past where the fingers meet the ball, so they squeeze it.
                "FFJ2" | "MFJ2" | "RFJ2" | "LFJ2" => 1.3 * c,
                "FFJ1" | "MFJ1" | "RFJ1" | "LFJ1" => 1.3 * c,
                "FFJ0" | "MFJ0" | "RFJ0" | "LFJ0" => 0.8 * c,
                "THJ4" => 1.0,
                "THJ3" => 1.0 * c,
                "THJ2" => 0.0,
                "THJ1" => 0.4 * c,
                "THJ0" => -0.4 * c,
                _ => return None,
            })
        };
        for j in [
            "FFJ2", "FFJ1", "FFJ0", "MFJ2", "MFJ1", "MFJ0", "RFJ2", "RFJ1", "RFJ0", "LFJ2", "LFJ1",
            "LFJ0", "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
        ] {
            if let (Ok(i), Some(v)) = (self.servo.index(j), flex(j)) {
                self.q_des[i] = v;
            }
        }
    }
}

impl Expert for Relocate {
    fn reset(&mut self, _env: &Env) -> Result<(), EnvError> {
        self.servo.reset();
        self.q_des.iter_mut().for_each(|x| *x = 0.0);
        self.phase = Phase::Approach;
        self.last_palm = None;
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let d = env.data();
        let palm = d.site_xpos()[self.palm];
        let ball = d.xpos()[self.ball];
        let target = d.site_xpos()[self.target];
        let grasp = add(ball, GRASP_OFFSET);
        let (goal, close) = match self.phase {
            Phase::Approach => {
                // Descend as the palm closes in over the ball, so it arrives from above.
                let e = sub(grasp, palm);
                let xy = (e[0] * e[0] + e[1] * e[1]).sqrt();
                let above = add(grasp, [0.0, 0.0, HOVER * (xy / 0.05).min(1.0)]);
                if xy < 0.02 {
                    self.phase = Phase::Descend(0);
                }
                (above, 0.0)
            }
            Phase::Descend(n) => {
                let e = sub(grasp, palm);
                if (e[0] * e[0] + e[1] * e[1]).sqrt() > 0.03 {
                    // Drifted off the ball (or pushed it): line up again from above.
                    self.phase = Phase::Approach;
                } else if norm(e) < 0.02 || n >= DESCEND_STEPS {
                    self.phase = Phase::Close(0);
                } else {
                    self.phase = Phase::Descend(n + 1);
                }
                (grasp, 0.0)
            }
            Phase::Close(n) => {
                self.phase = if n + 1 >= CLOSE_STEPS {
                    Phase::Carry
                } else {
                    Phase::Close(n + 1)
                };
                (grasp, (n as f64 / CLOSE_STEPS as f64).min(1.0))
            }
            // The palm moves by what the ball still has to go, so a ball that slipped in
            // the hand still ends on the target.
            Phase::Carry => {
                if norm(sub(palm, ball)) > 0.1 {
                    // Dropped: go back for it.
                    self.phase = Phase::Approach;
                }
                (add(palm, sub(target, ball)), 1.0)
            }
        };
        self.fingers(close);
        // Aim ahead by the palm's motion over LEAD steps: damps the overshoot of the
        // light slides.
        let moved = self.last_palm.map_or([0.0; 3], |p| sub(palm, p));
        self.last_palm = Some(palm);
        let err = sub(sub(goal, palm), moved.map(|m| LEAD * m));
        let q = self.servo.positions(env);
        // Carry gently so the ball does not shake loose.
        let max_step = if self.phase == Phase::Carry {
            CARRY_STEP
        } else {
            MAX_STEP
        };
        let step = cartesian_step(env, &self.servo, self.palm, err, &self.reach, max_step);
        for (k, &i) in self.reach.iter().enumerate() {
            self.q_des[i] = q[i] + step[k];
        }
        for &i in &self.hold {
            self.q_des[i] = 0.0;
        }
        Ok(self.servo.action(env, &self.q_des))
    }
}
