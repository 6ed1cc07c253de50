//! Running the twin tasks: environments with other controller settings than the registered
//! tasks' defaults, the failure class of an episode just run, and the arm's circle-tracking
//! check.

use super::control::{Arm, CONTROL_HZ, ControlConfig, circle_action, quat_angle};
use super::failure::{FailureClass, Tracker};
use super::{bottle, pan, sponge};
use crate::task::TaskEntry;
use crate::{Env, EnvError};
use dexforge_mjcf::math;

/// An environment of a twin task with its own controller settings. The entry is kept for the
/// program's life, as registered ones are.
fn env_with(entry: TaskEntry) -> Result<Env, EnvError> {
    Env::from_entry(Box::leak(Box::new(entry)))
}

/// An `orca-bottle` environment with controller settings `config` (the hand's gravity
/// compensation included: [`ControlConfig::hand_gravcomp`]).
pub fn bottle_env(config: ControlConfig) -> Result<Env, EnvError> {
    env_with(bottle::entry_with(config))
}

/// An `orca-pan` environment, or its distractor variant, with controller settings `config`.
pub fn pan_env(config: ControlConfig, distractor: bool) -> Result<Env, EnvError> {
    env_with(pan::entry_with(config, distractor))
}

/// An `orca-sponge` environment, or its unseen-object variant, with controller settings
/// `config`.
pub fn sponge_env(config: ControlConfig, unseen: bool) -> Result<Env, EnvError> {
    env_with(sponge::entry_with(config, unseen))
}

/// The failure class of the episode an environment has just run (meaningful when it ended
/// without success); `aborted` is whether a safety abort ended it.
pub fn failure_class(env: &Env, aborted: bool) -> FailureClass {
    Tracker::label(&env.get_state().task_memory, aborted)
}

/// Runs [`circle_action`] for `steps` control steps from a reset with seed 0 and returns the
/// position error (m) and orientation error (rad) of the measured end-effector pose against
/// the command at every step after the first second. Fails if an abort ends the episode.
pub fn track_circle(env: &mut Env, steps: usize) -> Result<(Vec<f64>, Vec<f64>), EnvError> {
    env.reset(0);
    let arm = Arm::bind(env.model(), ControlConfig::default())?;
    let hold = arm.hold_action(env.data());
    let (mut pe, mut oe) = (Vec::new(), Vec::new());
    for k in 0..steps {
        let action = circle_action(&hold, k);
        let s = env.step(&action)?;
        if let Some(why) = s.info.abort {
            return Err(EnvError::TrackingAborted { step: k, why });
        }
        if k as f64 >= CONTROL_HZ {
            let (p, q) = arm.ee_pose(env.data());
            pe.push(math::dist(p.into(), [action[0], action[1], action[2]]));
            let target = math::quat_from_wxyz([action[3], action[4], action[5], action[6]]);
            oe.push(quat_angle(&q, &target));
        }
    }
    Ok((pe, oe))
}
