//! The DAPG human demonstrations (the `hand_dapg` pickles: a list of episodes, each a dict
//! with `observations`, `actions` and `init_state_dict`) imported into a dataset of the
//! layout of [`crate::frames`]. Each episode is replayed from its initial state (actions
//! clipped as the environment clips them, the action noise off) and re-rendered; the stored
//! observations of the original recording are not used (they come from MuJoCo 1.5).

use std::path::Path;

use dexforge_envs::{Env, EnvState};

use crate::frames::{EpisodeMeta, FrameWriter, commit, open_for, reals_of};
use crate::{Error, Observer};
use dexforge_datasets::pickle::{self, Value};
use dexforge_datasets::{Reals, ZarrFormat};

/// One DAPG episode: where it starts and what the glove commanded.
#[derive(Clone, Debug)]
pub struct DapgEpisode {
    /// `init_state_dict`: qpos, qvel and the task's scene keys (door: `door_body_pos`).
    pub init_state: EnvState,
    /// `actions`, one row per step, as recorded (some outside [-1, 1]).
    pub actions: Vec<Vec<f64>>,
}

fn floats(v: &Value, at: &dyn Fn() -> String) -> Result<(Vec<usize>, Vec<f64>), Error> {
    match v {
        Value::Array(a) => Ok((
            a.shape.clone(),
            a.to_f64()
                .map_err(|m| Error::Invalid(format!("{}: {m}", at())))?,
        )),
        other => Err(Error::Invalid(format!(
            "{}: {}, not a numpy array",
            at(),
            other.kind()
        ))),
    }
}

/// Reads the episodes of a DAPG demonstration pickle, with the restricted reader of
/// [`dexforge_datasets::pickle`]. Errors name the file, the episode and the key.
pub fn read_dapg(path: &Path) -> Result<Vec<DapgEpisode>, Error> {
    let bytes = dexforge_io::read(path, dexforge_io::DEMO)
        .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
    let value =
        pickle::read(&bytes).map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
    let Value::List(episodes) = value else {
        return Err(Error::Invalid(format!(
            "{}: {}, not a list of episodes",
            path.display(),
            value.kind()
        )));
    };
    let mut out = Vec::with_capacity(episodes.len());
    for (k, ep) in episodes.iter().enumerate() {
        let at = |key: &str| format!("{}: episode {k}: {key}", path.display());
        let get = |key: &str| {
            ep.get(key)
                .ok_or_else(|| Error::Invalid(format!("{} is missing", at(key))))
        };
        let (shape, data) = floats(get("actions")?, &|| at("actions"))?;
        let [steps, width] = shape[..] else {
            return Err(Error::Invalid(format!(
                "{}: shape {shape:?}, not (steps, actions)",
                at("actions")
            )));
        };
        if let Some(i) = data.iter().position(|x| !x.is_finite()) {
            return Err(Error::Invalid(format!(
                "{}: step {}, value {} is {} (a demonstration's actions must be finite)",
                at("actions"),
                i / width.max(1),
                i % width.max(1),
                data[i]
            )));
        }
        let actions: Vec<Vec<f64>> = data.chunks(width.max(1)).map(<[f64]>::to_vec).collect();
        if steps == 0 {
            return Err(Error::Invalid(format!("{}: no steps", at("actions"))));
        }
        let Value::Dict(items) = get("init_state_dict")? else {
            return Err(Error::Invalid(format!(
                "{} is not a dict",
                at("init_state_dict")
            )));
        };
        let mut state = EnvState {
            qpos: vec![],
            qvel: vec![],
            qacc_warmstart: None,
            noise_state: None,
            task_memory: vec![],
            scene: Default::default(),
        };
        for (key, v) in items {
            let Value::Str(key) = key else {
                return Err(Error::Invalid(format!(
                    "{}: {} as a key",
                    at("init_state_dict"),
                    key.kind()
                )));
            };
            let (_, values) = floats(v, &|| at(&format!("init_state_dict['{key}']")))?;
            match key.as_str() {
                "qpos" => state.qpos = values,
                "qvel" => state.qvel = values,
                _ => {
                    state.scene.insert(key.clone(), values);
                }
            }
        }
        out.push(DapgEpisode {
            init_state: state,
            actions,
        });
    }
    Ok(out)
}

/// What an import stored.
#[derive(Clone, Debug, Default)]
pub struct Imported {
    /// Episodes appended.
    pub episodes: usize,
    /// Steps appended.
    pub steps: usize,
    /// Episodes that succeed by the task's rule within its horizon.
    pub successes_in_horizon: usize,
    /// Episodes that succeed by the task's rule over all their steps.
    pub successes: usize,
}

/// Imports the DAPG pickle at `pickle` as episodes of `task` into the dataset at `out`
/// (created in `store`'s format, its reals in `store`'s dtype unless it exists; see
/// [`crate::frames`]), with `size` x `size` images from `cameras`; only its first `limit`
/// episodes when given. `progress` sees each episode's index and meta once it is committed.
pub fn import(
    pickle: &Path,
    task: &str,
    out: &Path,
    (cameras, size): (&[String], usize),
    store: (Reals, ZarrFormat),
    limit: Option<usize>,
    progress: &mut dyn FnMut(usize, &EpisodeMeta),
) -> Result<Imported, Error> {
    let mut episodes = read_dapg(pickle)?;
    episodes.truncate(limit.unwrap_or(usize::MAX));
    let mut env = Env::new(task)?;
    env.set_action_noise(0.0)?;
    let horizon = env.spec().horizon;
    let writer = FrameWriter::new(&env, cameras, size, store.0)?;
    let mut dataset = open_for(out, &env, writer.schema(), store.1)?;
    let reals = reals_of(&dataset, store.0);
    let mut done = Imported::default();
    for (k, ep) in episodes.iter().enumerate() {
        let at = |e: Error| Error::Invalid(format!("{}: episode {k}: {e}", pickle.display()));
        env.set_state(&ep.init_state).map_err(|e| at(e.into()))?;
        let init_state = env.get_state();
        let mut writer = FrameWriter::new(&env, cameras, size, reals)?;
        let (mut last, mut in_horizon) = (None, 0);
        for (t, a) in ep.actions.iter().enumerate() {
            writer.before_step(&mut env)?;
            let step = env
                .step(a)
                .map_err(|e| at(Error::Invalid(format!("step {t}: {e}"))))?;
            writer.after_step(&env, &step.info)?;
            if step.info.steps <= horizon {
                in_horizon = step.info.goal_steps;
            }
            let stop = step.info.terminated;
            last = Some(step.info);
            if stop {
                break;
            }
        }
        let info = last.expect("episodes have steps");
        let longer = info.steps > horizon;
        let meta = EpisodeMeta {
            source: "dapg".into(),
            seed: None,
            source_index: Some(k),
            init_state,
            steps: info.steps,
            goal_steps: info.goal_steps,
            success: info.success,
            goal_steps_in_horizon: longer.then_some(in_horizon),
            success_in_horizon: longer.then(|| env.spec().episode_success(in_horizon)),
        };
        commit(&mut dataset, &writer.into_episode(), &meta)?;
        done.episodes += 1;
        done.steps += info.steps;
        done.successes += meta.success as usize;
        done.successes_in_horizon += meta.success_in_horizon.unwrap_or(meta.success) as usize;
        progress(k, &meta);
    }
    Ok(done)
}
