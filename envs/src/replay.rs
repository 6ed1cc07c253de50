//! Replaying a recorded episode: `{"init_state": {<state keys>}, "actions": [[...], ...]}`
//! with actions in normalised units (values outside [-1, 1] are clipped, as the reference
//! does).

use crate::EnvError;
use crate::env::{Env, EnvState};
use std::path::Path;

/// A recorded episode.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Demo {
    /// The state to start from.
    pub init_state: EnvState,
    /// One action per control step.
    pub actions: Vec<Vec<f64>>,
}

/// The outcome of a replay, as `dexforge replay` prints it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ReplayResult {
    /// Task name.
    pub task: String,
    /// Control steps taken.
    pub steps: usize,
    /// Steps on which the goal held.
    pub goal_achieved_steps: usize,
    /// Episode success by the task's rule.
    pub success: bool,
    /// The last observation.
    pub final_obs: Vec<f64>,
    /// Why the simulation diverged, if it did (the replay stops there).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged: Option<String>,
}

/// Reads a demo file, naming the file and the offending entry on error.
pub fn read_demo(path: &Path) -> Result<Demo, EnvError> {
    let bytes = dexforge_io::read(path, dexforge_io::DEMO).map_err(|e| EnvError::io(path, e))?;
    let bad = |what: String| EnvError::BadFile {
        path: path.into(),
        what,
    };
    let expected = "expected a JSON demo ({\"init_state\": {...}, \"actions\": [[...], ...]})";
    if bytes.starts_with(b"\x93NUMPY") {
        return Err(bad(format!(
            "is a NumPy .npy file; {expected} or a dataset with --episode (`dexforge record` turns a joint trajectory into one)"
        )));
    }
    let text = String::from_utf8(bytes).map_err(|_| bad(format!("is not text; {expected}")))?;
    // JSON has no NaN; a file holding one (as Python writes it) fails here with its line.
    serde_json::from_str(&text).map_err(|e| bad(format!("{expected}: {e}")))
}

/// Replays `demo` in `env` from its initial state.
pub fn replay(env: &mut Env, demo: &Demo) -> Result<ReplayResult, EnvError> {
    replay_observed(env, demo, &mut |_| Ok(()))
}

/// [`replay`], handing `observe` the env at the initial state and after every step (to
/// render a video of the replay, for example).
pub fn replay_observed(
    env: &mut Env,
    demo: &Demo,
    observe: &mut dyn FnMut(&mut Env) -> Result<(), EnvError>,
) -> Result<ReplayResult, EnvError> {
    let spec = env.spec();
    // Every action is checked before the first step, so a bad demo changes nothing.
    for (i, a) in demo.actions.iter().enumerate() {
        crate::episode::check_action(spec, a, crate::episode::ActionAt::Step(i))?;
    }
    // A replay reproduces the recorded actions exactly: no exploration noise.
    let sigma = env.action_noise();
    env.set_action_noise(0.0)?;
    let mut rollout = |env: &mut Env| -> Result<Option<crate::episode::StepInfo>, EnvError> {
        env.set_state(&demo.init_state)?;
        observe(env)?;
        let mut last = None;
        for a in &demo.actions {
            let step = env.step(a)?;
            observe(env)?;
            let stop = step.info.terminated;
            last = Some(step.info);
            if stop {
                break;
            }
        }
        Ok(last)
    };
    let last = rollout(env);
    // The env's own noise level comes back whether or not the replay went through.
    env.set_action_noise(sigma)?;
    let last = last?;
    let (steps, goal_steps, success, diverged) = match last {
        Some(i) => (i.steps, i.goal_steps, i.success, i.divergence),
        None => (0, 0, false, None),
    };
    Ok(ReplayResult {
        task: spec.name.to_string(),
        steps,
        goal_achieved_steps: goal_steps,
        success,
        final_obs: env.observation().to_vec(),
        diverged,
    })
}
