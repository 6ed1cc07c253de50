//! The one layout of a recorded episode, shared by every writer (`dexforge record`, the
//! demonstration generator, the DAPG import).
//!
//! Per step (Diffusion Policy's `data/<key>`): `action` (the action as applied, after the
//! task's action noise and clipping: [`dexforge_envs::Env::last_action`]), `proprio` and
//! `state` (qpos then qvel, named by joint) before the action, `reward` (the task's reward for
//! the step), `goal_achieved` and `success` (0/1) after it,
//! and `img_<camera>` (H x W x 3 bytes) rendered before the action, the image a policy sees
//! when it chooses that action.
//!
//! Dtypes: `action`, `proprio` and `reward` are float32 by default (as Diffusion Policy and
//! LeRobot store them) or float64 ([`Reals`]); `goal_achieved` and `success` bool; `state`
//! float64 always, since replay restores it bit for bit. A float32 recording has the
//! environment round each applied action to float32 before executing it
//! ([`Env::set_f32_actions`]), so the stored action is exactly the executed one and replaying
//! the stored actions reproduces the episode. An existing dataset keeps its own dtypes and zarr
//! format: [`reals_of`] gives the dtype a recording into it uses.
//!
//! Per episode, in the store's attributes under `episodes` (one entry per stored episode, in
//! order; see [`EpisodeMeta`]): where it came from, its reset seed, its initial state (qpos,
//! qvel and the task's scene keys, as [`EnvState`]'s JSON) and its outcome. The entry is
//! written before the episode is committed, so a recording killed in between leaves one entry
//! too many, which the next commit overwrites and readers ignore: the entries always describe
//! the committed episodes.

use std::path::Path;

use dexforge_datasets::{Dataset, Dtype, EpisodeBuffer, Feature, Reals, Schema, Value, ZarrFormat};
use dexforge_envs::{Env, EnvState, Family, RenderOptions, StepInfo, names};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

use crate::{Error, Observer};

/// The features of an episode of `env`'s task with `size` x `size` images from `cameras`, its
/// reals in `reals`.
pub fn schema(env: &Env, cameras: &[String], size: usize, reals: Reals) -> Result<Schema, Error> {
    let spec = env.spec();
    for cam in cameras {
        if !spec.cameras.contains(&cam.as_str()) {
            return Err(Error::Invalid(format!(
                "task '{}' has no camera '{cam}'; its cameras: {}",
                spec.name,
                spec.cameras.join(", ")
            )));
        }
    }
    if !cameras.is_empty() && size == 0 {
        return Err(Error::Invalid(
            "the image size must be at least 1 pixel".into(),
        ));
    }
    let model = env.model();
    // Custom-action tasks have no one actuator per action value: no names then.
    let actuators: Vec<String> = (0..model.ffi().nu as usize)
        .map(|a| {
            model
                .id_to_name(MjtObjBase::mjOBJ_ACTUATOR, a)
                .unwrap_or("")
                .to_string()
        })
        .collect();
    let mut action = Feature::new("action", reals.dtype(), &[spec.action_dim]);
    if actuators.len() == spec.action_dim {
        action = action.with_names(actuators);
    }
    let mut proprio = Feature::new("proprio", reals.dtype(), &[spec.proprio_dim]);
    if let Some(names) = env.proprio_names() {
        proprio = proprio.with_names(names);
    }
    // The state is qpos then qvel, named by joint.
    let mut state_names = names::qpos_names(model);
    state_names.extend(names::qvel_names(model));
    let mut features = vec![
        action,
        proprio,
        Feature::new("state", Dtype::Float64, &[state_names.len()]).with_names(state_names),
        Feature::new("reward", reals.dtype(), &[]),
        Feature::new("goal_achieved", Dtype::Bool, &[]),
        Feature::new("success", Dtype::Bool, &[]),
    ];
    for cam in cameras {
        features.push(Feature::new(
            &format!("img_{cam}"),
            Dtype::Uint8,
            &[size, size, 3],
        ));
    }
    Ok(Schema::new(features)?)
}

/// What the state before an action gave a frame.
struct Before {
    proprio: Vec<f64>,
    state: Vec<f64>,
    images: Vec<Vec<u8>>,
}

/// Writes an episode's frames: [`FrameWriter::before_step`] before each action, then
/// [`FrameWriter::after_step`] after it.
pub struct FrameWriter {
    reals: Reals,
    cameras: Vec<String>,
    size: usize,
    episode: EpisodeBuffer,
    before: Option<Before>,
}

impl FrameWriter {
    /// A writer of episodes of `env`'s task (see [`schema`]).
    pub fn new(
        env: &Env,
        cameras: &[String],
        size: usize,
        reals: Reals,
    ) -> Result<FrameWriter, Error> {
        Ok(FrameWriter {
            episode: EpisodeBuffer::new(&schema(env, cameras, size, reals)?),
            reals,
            cameras: cameras.to_vec(),
            size,
            before: None,
        })
    }

    /// The schema the frames follow.
    pub fn schema(&self) -> &Schema {
        self.episode.schema()
    }

    /// The frames so far.
    pub fn episode(&self) -> &EpisodeBuffer {
        &self.episode
    }

    /// The episode written.
    pub fn into_episode(self) -> EpisodeBuffer {
        self.episode
    }
}

impl Observer for FrameWriter {
    type Error = Error;

    fn before_step(&mut self, env: &mut Env) -> Result<(), Error> {
        // Set before every step, so that no caller can record float32 actions that were
        // executed in float64 (see the module documentation).
        env.set_f32_actions(self.reals == Reals::Float32);
        let state = [env.data().qpos(), env.data().qvel()].concat();
        let proprio = env.proprio().to_vec();
        let mut images = Vec::with_capacity(self.cameras.len());
        for cam in &self.cameras {
            images.push(
                env.render(cam, self.size, self.size, RenderOptions::default())?
                    .rgb,
            );
        }
        self.before = Some(Before {
            proprio,
            state,
            images,
        });
        Ok(())
    }

    fn after_step(&mut self, env: &Env, info: &StepInfo) -> Result<(), Error> {
        let b = self.before.take().ok_or_else(|| {
            Error::Invalid("a step was recorded without the state before it".into())
        })?;
        let flags = [
            info.goal_achieved as u8 as f64,
            info.success as u8 as f64,
            info.reward,
        ];
        let keys: Vec<String> = self.cameras.iter().map(|c| format!("img_{c}")).collect();
        let mut values = vec![
            ("action", Value::F64(env.last_action())),
            ("proprio", Value::F64(&b.proprio)),
            ("state", Value::F64(&b.state)),
            ("reward", Value::F64(&flags[2..])),
            ("goal_achieved", Value::F64(&flags[..1])),
            ("success", Value::F64(&flags[1..2])),
        ];
        values.extend(
            keys.iter()
                .zip(&b.images)
                .map(|(k, v)| (k.as_str(), Value::U8(v))),
        );
        self.episode.add_frame(&values)?;
        Ok(())
    }
}

/// Where an episode came from and how it went, as stored per episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMeta {
    /// What made it: `expert`, `record`, `dapg`.
    pub source: String,
    /// The reset seed, when the episode started from a reset.
    pub seed: Option<u64>,
    /// The source's own index of the episode (the position in an imported file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_index: Option<usize>,
    /// The state the episode starts from.
    pub init_state: EnvState,
    /// Steps stored.
    pub steps: usize,
    /// Steps on which the per-step goal held.
    pub goal_steps: usize,
    /// Episode success by the task's rule, over the stored steps.
    pub success: bool,
    /// Goal steps within the task's horizon, when more steps than the horizon are stored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_steps_in_horizon: Option<usize>,
    /// Success within the task's horizon, when more steps than the horizon are stored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_in_horizon: Option<bool>,
}

/// The dtype of the reals a recording into `d` stores: the dataset's own (that of its
/// `action`) when it has episodes or features, else `requested`.
pub fn reals_of(d: &Dataset, requested: Reals) -> Reals {
    d.schema()
        .get("action")
        .and_then(|f| Reals::of(f.dtype))
        .unwrap_or(requested)
}

/// Opens (or creates, in `format`) the dataset at `out` for episodes of `task` with `schema`:
/// refuses a dataset of another task or with other features before anything is recorded, and
/// names the task, control rate and robot in a new one. An existing dataset keeps its format
/// and dtypes (see [`reals_of`]).
pub fn open_for(
    out: &Path,
    env: &Env,
    schema: &Schema,
    format: ZarrFormat,
) -> Result<Dataset, Error> {
    let task = env.spec().name;
    if let Ok(d) = Dataset::open_existing(out) {
        if let Some(t) = d.attrs()?["task"].as_str() {
            if t != task {
                return Err(Error::Invalid(format!(
                    "{}: records task '{t}', not '{task}'; record into another folder",
                    out.display()
                )));
            }
        }
        if !d.schema().is_empty() && !d.schema().accepts(schema) {
            let keys = |s: &Schema| {
                s.features()
                    .map(|f| format!("{} {:?}", f.key, f.shape))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let why = if d.schema().get("reward").is_none() && schema.get("reward").is_some() {
                "recorded before rewards were stored"
            } else {
                "other cameras or image size?"
            };
            return Err(Error::Invalid(format!(
                "{}: holds features [{}], these episodes have [{}] ({why}); record into another folder",
                out.display(),
                keys(d.schema()),
                keys(schema),
            )));
        }
    }
    let d = Dataset::open_or_create(out, format)?;
    if d.attrs()?["task"].is_null() {
        // Under the store's lock, from the attributes as they are then: another writer may
        // have committed episodes (and their entries) since this one read them.
        let robot = match env.spec().family {
            Family::Dapg | Family::Tool => "adroit",
            Family::Twin => "orca",
            Family::User => "unknown",
        };
        d.update_attrs(|attrs| {
            if attrs["task"].is_null() {
                attrs["task"] = task.into();
                attrs["fps"] = (1.0 / env.dt()).into();
                attrs["robot"] = robot.into();
            }
        })?;
    }
    Ok(d)
}

/// Appends `episode` with its `meta` and commits it (the meta entry first; see the module
/// documentation). Both happen in one hold of the store's lock, the entry list read then:
/// with several processes appending to one store, each episode's entry is at its index.
pub fn commit(d: &mut Dataset, episode: &EpisodeBuffer, meta: &EpisodeMeta) -> Result<(), Error> {
    let entry = serde_json::to_value(meta).map_err(|e| Error::Invalid(e.to_string()))?;
    d.append_updating(episode, |attrs, committed| {
        let mut list = attrs["episodes"].as_array().cloned().unwrap_or_default();
        // Entries past the committed episodes are left by a recording killed before its
        // commit; episodes recorded before entries were kept have none (null).
        list.resize(committed, serde_json::Value::Null);
        list.push(entry);
        attrs["episodes"] = list.into();
    })?;
    Ok(())
}

/// The per-episode entries of the committed episodes (None where an episode has none).
pub fn episode_meta(d: &Dataset, path: &Path) -> Result<Vec<Option<EpisodeMeta>>, Error> {
    let attrs = d.attrs()?;
    let list = attrs["episodes"].as_array().cloned().unwrap_or_default();
    (0..d.episodes())
        .map(|k| match list.get(k) {
            None | Some(serde_json::Value::Null) => Ok(None),
            Some(v) => serde_json::from_value(v.clone()).map(Some).map_err(|e| {
                Error::Invalid(format!("{}/.zattrs: episodes[{k}]: {e}", path.display()))
            }),
        })
        .collect()
}
