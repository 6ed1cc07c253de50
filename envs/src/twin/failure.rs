//! The paper's failure classes, labelled at the end of a failed episode from the simulator
//! state that [`Tracker`] records at every control step (in the first `TRACKER_LEN` values
//! of the task's episode memory).
//!
//! Rules, in order (DESIGN thresholds, named below):
//! - [`FailureClass::Abort`]: a safety abort ended the episode.
//! - [`FailureClass::Stuck`]: the hand never closed and the arm stood still for at least
//!   `IDLE_SECONDS`.
//! - [`FailureClass::CoarseMisgrasp`]: the hand closed on nothing, the object was never
//!   touched, and then the arm stood still for at least `IDLE_SECONDS` or the hand closed
//!   `MISS_ATTEMPTS` further times without touching it.
//! - [`FailureClass::FineMisgrasp`]: the palm came within `GRASP_RANGE` of the object, or
//!   touched it, but never lifted it by `LIFT_HEIGHT`.
//! - [`FailureClass::Other`]: anything else (knocked over, wrong place, cap not opened
//!   despite a grasp).

use crate::task::Data;

/// Seconds of arm stillness that make an episode stuck (the paper: 15 s).
pub(crate) const IDLE_SECONDS: f64 = 15.0;
/// End-effector speed (m/s) below which the arm counts as still.
pub(crate) const IDLE_SPEED: f64 = 0.01;
/// Hand closings without touching the object after which a miss is coarse (the paper: 6).
pub(crate) const MISS_ATTEMPTS: usize = 6;
/// Mean flexion (rad) of the finger mcp and pip targets above which the hand counts as closed.
pub(crate) const CLOSED_FLEXION: f64 = 0.6;
/// Palm-to-object distance (m) within which the arm is in grasping range.
pub(crate) const GRASP_RANGE: f64 = 0.08;
/// Height (m) above its start that counts as a lift.
pub(crate) const LIFT_HEIGHT: f64 = 0.03;

/// Length of the tracker's part of the episode memory.
pub(crate) const TRACKER_LEN: usize = 11;

/// One failure class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailureClass {
    /// The arm moved away, the hand closed on nothing, then no progress.
    CoarseMisgrasp,
    /// Within grasping range or touched, but not lifted.
    FineMisgrasp,
    /// The hand never closed and the arm stopped.
    Stuck,
    /// A safety abort.
    Abort,
    /// Anything else.
    Other,
}

impl FailureClass {
    /// Its name (`coarse_misgrasp`, `fine_misgrasp`, `stuck`, `abort`, `other`).
    pub fn name(self) -> &'static str {
        match self {
            FailureClass::CoarseMisgrasp => "coarse_misgrasp",
            FailureClass::FineMisgrasp => "fine_misgrasp",
            FailureClass::Stuck => "stuck",
            FailureClass::Abort => "abort",
            FailureClass::Other => "other",
        }
    }
}

// Memory slots.
const INIT: usize = 0;
const START_Z: usize = 1;
const TOUCHED: usize = 2;
const NEAR: usize = 3;
const LIFTED: usize = 4;
const EVER_CLOSED: usize = 5;
const CLOSED_NOW: usize = 6;
const MISSES: usize = 7;
const IDLE_STEPS: usize = 8;
const IDLE_AFTER_MISS: usize = 9;
const STUCK_IDLE: usize = 10;

/// What one control step shows, for [`Tracker::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Height of the object's body (m).
    pub object_z: f64,
    /// Any hand geom touches the object.
    pub touching: bool,
    /// Palm-to-object distance (m).
    pub palm_distance: f64,
    /// Mean flexion of the finger mcp and pip targets (rad).
    pub flexion: f64,
    /// End-effector speed (m/s).
    pub ee_speed: f64,
}

/// Records an episode's failure evidence in the episode memory.
pub struct Tracker;

impl Tracker {
    /// Updates the record with one control step.
    pub fn update(memory: &mut Vec<f64>, o: Observation) {
        if memory.len() < TRACKER_LEN {
            memory.resize(TRACKER_LEN, 0.0);
        }
        let m = memory;
        if m[INIT] == 0.0 {
            m[INIT] = 1.0;
            m[START_Z] = o.object_z;
        }
        if o.touching {
            m[TOUCHED] = 1.0;
        }
        if o.palm_distance < GRASP_RANGE {
            m[NEAR] = 1.0;
        }
        if o.object_z - m[START_Z] > LIFT_HEIGHT {
            m[LIFTED] = 1.0;
        }
        let closed = o.flexion > CLOSED_FLEXION;
        if closed && m[CLOSED_NOW] == 0.0 {
            m[EVER_CLOSED] = 1.0;
            if !o.touching && m[TOUCHED] == 0.0 {
                m[MISSES] += 1.0;
                m[IDLE_AFTER_MISS] = 0.0;
            }
        }
        m[CLOSED_NOW] = f64::from(closed);
        if o.ee_speed < IDLE_SPEED {
            m[IDLE_STEPS] += 1.0;
        } else {
            m[IDLE_STEPS] = 0.0;
        }
        let idle_steps = IDLE_SECONDS * super::control::CONTROL_HZ;
        if m[MISSES] > 0.0 && m[IDLE_STEPS] >= idle_steps {
            m[IDLE_AFTER_MISS] = 1.0;
        }
        if m[EVER_CLOSED] == 0.0 && m[IDLE_STEPS] >= idle_steps {
            m[STUCK_IDLE] = 1.0;
        }
    }

    /// The failure class of an episode that ended without success.
    pub fn label(memory: &[f64], aborted: bool) -> FailureClass {
        let get = |i: usize| memory.get(i).copied().unwrap_or(0.0);
        if aborted {
            FailureClass::Abort
        } else if get(EVER_CLOSED) == 0.0 && get(STUCK_IDLE) != 0.0 {
            FailureClass::Stuck
        } else if get(TOUCHED) == 0.0
            && get(MISSES) > 0.0
            && (get(IDLE_AFTER_MISS) != 0.0 || get(MISSES) > MISS_ATTEMPTS as f64)
        {
            FailureClass::CoarseMisgrasp
        } else if (get(NEAR) != 0.0 || get(TOUCHED) != 0.0) && get(LIFTED) == 0.0 {
            FailureClass::FineMisgrasp
        } else {
            FailureClass::Other
        }
    }

    /// Whether the object was lifted by `LIFT_HEIGHT` at some step.
    pub fn lifted(memory: &[f64]) -> bool {
        memory.get(LIFTED).is_some_and(|x| *x != 0.0)
    }
}

/// Whether any geom of the hand (bodies `first_hand_body..` up to the end of the robot's
/// bodies, i.e. the hand's subtree) touches a geom of body `object`.
pub(crate) fn hand_touches(d: &Data, hand: &[bool], object: usize) -> bool {
    let m = d.model();
    let bodies = m.geom_bodyid();
    d.contact().iter().any(|c| {
        let (b1, b2) = (
            bodies[c.geom[0] as usize] as usize,
            bodies[c.geom[1] as usize] as usize,
        );
        (hand[b1] && b2 == object) || (hand[b2] && b1 == object)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(steps: &[Observation], aborted: bool) -> FailureClass {
        let mut mem = Vec::new();
        for o in steps {
            Tracker::update(&mut mem, *o);
        }
        Tracker::label(&mem, aborted)
    }

    const FAR: Observation = Observation {
        object_z: 0.1,
        touching: false,
        palm_distance: 0.3,
        flexion: 0.0,
        ee_speed: 0.1,
    };

    #[test]
    fn each_class_from_its_evidence() {
        let idle = (IDLE_SECONDS * super::super::control::CONTROL_HZ) as usize;
        // Hand never closes, arm still for 15 s: stuck.
        let still = Observation {
            ee_speed: 0.0,
            ..FAR
        };
        assert_eq!(run(&vec![still; idle], false), FailureClass::Stuck);
        assert_eq!(run(&vec![still; idle - 1], false), FailureClass::Other);
        // Closing on nothing, then still: coarse misgrasp.
        let closed = Observation {
            flexion: 1.0,
            ..FAR
        };
        let mut s = vec![FAR, closed];
        s.extend(vec![
            Observation {
                ee_speed: 0.0,
                ..FAR
            };
            idle
        ]);
        assert_eq!(run(&s, false), FailureClass::CoarseMisgrasp);
        // Seven closings on nothing: coarse misgrasp; six: not yet.
        let seven: Vec<_> = (0..7).flat_map(|_| [FAR, closed]).collect();
        assert_eq!(run(&seven, false), FailureClass::CoarseMisgrasp);
        let six: Vec<_> = (0..6).flat_map(|_| [FAR, closed]).collect();
        assert_eq!(run(&six, false), FailureClass::Other);
        // Touched but not lifted: fine misgrasp.
        let touch = Observation {
            touching: true,
            palm_distance: 0.05,
            flexion: 1.0,
            ..FAR
        };
        assert_eq!(run(&[FAR, touch, touch], false), FailureClass::FineMisgrasp);
        // Lifted, then failed anyway: other.
        let up = Observation {
            object_z: 0.2,
            ..touch
        };
        assert_eq!(run(&[FAR, touch, up], false), FailureClass::Other);
        // An abort wins over everything.
        assert_eq!(run(&[FAR, touch], true), FailureClass::Abort);
    }
}
