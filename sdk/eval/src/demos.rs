//! The demonstrations a run trains on, and their features: DAPG policy rollouts or expert
//! episodes generated once per task (or a dataset the spec names), replayed from their stored initial states with the
//! action noise off, each step's frame rendered from the run's view before its action.

use std::path::{Path, PathBuf};

use dexforge_datasets::{Reals, ZarrFormat};
use dexforge_demos::dapg_policy::DapgPolicy;
use dexforge_demos::generate::{Options, generate};
use dexforge_demos::stored::{StoredEpisode, read_episodes};
use dexforge_envs::Env;
use serde::{Deserialize, Serialize};

use crate::EvalError;
use crate::features::{FeatureSource, render_options};
use crate::spec::{DemoKind, EvalSpec, Labels, RenderSpec};

/// How the demonstrations made here are stored: float64 in zarr v2, as before float32 became
/// the default. A resumed run reuses the datasets earlier runs made under the same names, and
/// float32 actions (executed rounded) would give other episodes than those: every run of a
/// spec trains on the same demonstrations.
const KEPT: (Reals, ZarrFormat) = (Reals::Float64, ZarrFormat::V2);

/// The stored episodes of `task` a run trains on: the first `n` successful ones of the
/// dataset the spec names, or of demonstrations made once into `out/demos/` as
/// `spec.demos.for_task(task)` says (kept, so a resumed run does not make them again):
/// rollouts of the DAPG policy (`<task>-dapg-policy.zarr`), the scripted expert's episodes
/// (`<task>.zarr`, `-whole` and `-noise<sigma>` added to the name with those settings, so
/// `expert-dart`'s are `<task>-whole-noise0.1.zarr`), or the DAPG human demonstrations
/// imported from the pickle the spec names (`<task>-dapg-human.zarr`).
pub fn episodes(
    spec: &EvalSpec,
    task: &str,
    out: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(PathBuf, Vec<StoredEpisode>), EvalError> {
    let plan = spec.demos.for_task(task);
    let (n, kind) = (plan.n, plan.kind);
    // Made by `prepare` for a sweep, or a dataset of the user's: read, not made.
    let named = spec.demos.paths.get(task).or(spec.demos.prepared.get(task));
    let path = match (kind, named) {
        (DemoKind::DapgHuman, None) => {
            return Err(EvalError::Invalid(format!(
                "{task}: demos.source \"dapg-human\" needs the task's pickle in demos.paths"
            )));
        }
        // A dataset made by `prepare` (or any dexforge dataset) is used as it is.
        (DemoKind::DapgHuman, Some(p)) if p.extension().is_some_and(|e| e == "pickle") => {
            let dir = out.join("demos");
            let path = dir.join(format!("{task}-dapg-human.zarr"));
            made_once(&dir, &path, |partial| {
                dexforge_demos::dapg::import(
                    p,
                    task,
                    partial,
                    (&[], 0),
                    KEPT,
                    None,
                    &mut |k, _| progress(k + 1, n),
                )?;
                Ok(())
            })?;
            path
        }
        (_, Some(p)) => p.clone(),
        (DemoKind::DapgPolicy, None) => {
            let dir = out.join("demos");
            let path = dir.join(format!("{task}-dapg-policy.zarr"));
            made_once(&dir, &path, |partial| {
                let policy = std::sync::Arc::new(DapgPolicy::shipped(task)?);
                let mut opts = dexforge_demos::dapg_policy::rollout_options(n);
                (opts.reals, opts.zarr_format) = KEPT;
                opts.seed = spec.demos.seed;
                let tally = dexforge_demos::dapg_policy::generate(
                    task,
                    policy,
                    partial,
                    &opts,
                    &mut |t| progress(t.successes, n),
                )?;
                keep_tally(partial, &tally)
            })?;
            path
        }
        (DemoKind::Expert | DemoKind::ExpertDart, None) => {
            let dir = out.join("demos");
            // The default settings keep the name earlier runs used.
            let mut name = task.to_string();
            if plan.whole_episodes {
                name.push_str("-whole");
            }
            if let Some(sigma) = plan.expert_noise {
                name.push_str(&format!("-noise{sigma}"));
            }
            let path = dir.join(format!("{name}.zarr"));
            made_once(&dir, &path, |partial| {
                let make = dexforge_demos::entry_for(task)
                    .ok_or_else(|| EvalError::Invalid(format!("task '{task}' has no expert")))?
                    .make;
                let mut opts = Options::new(n);
                (opts.reals, opts.zarr_format) = KEPT;
                opts.seed = spec.demos.seed;
                opts.whole_episodes = plan.whole_episodes;
                opts.action_noise = plan.expert_noise;
                let tally = generate(task, &make, partial, &opts, &mut |t| {
                    progress(t.successes, n)
                })?;
                keep_tally(partial, &tally)
            })?;
            path
        }
    };
    // A task named by its file's path stores episodes under the name the file gives it.
    let name = dexforge_envs::spec(task)?.name;
    let chosen: Vec<StoredEpisode> = read_episodes(&path, &name)?
        .into_iter()
        .filter(|ep| ep.meta.success)
        .take(n)
        .collect();
    if chosen.len() < n {
        return Err(EvalError::Invalid(format!(
            "{}: holds {} successful episodes of {task}, the spec asks for {n}",
            path.display(),
            chosen.len()
        )));
    }
    Ok((path, chosen))
}

/// The root attribute of a generated dataset that keeps its [`Demonstrator`] tally.
pub const DEMONSTRATOR_ATTR: &str = "demonstrator";

/// How the demonstrations' maker did while making them: its attempts and how many succeeded,
/// as `dexforge demos` counts them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demonstrator {
    /// Attempts judged.
    pub attempts: usize,
    /// Successful ones.
    pub successes: usize,
}

impl Demonstrator {
    /// Successes per attempt.
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.attempts.max(1) as f64
    }
}

/// Keeps the generation's tally in the dataset's root attributes: a later run that finds the
/// dataset made knows the demonstrator's success without making it again.
fn keep_tally(dataset: &Path, tally: &dexforge_demos::generate::Tally) -> Result<(), EvalError> {
    add_tally(dataset, 0, tally)
}

/// Adds a generation's tally to the one kept in the dataset's root attributes, for a
/// generation that appended to a dataset holding `before` episodes: the first tally of a new
/// dataset, the sum with the one kept, or nothing where earlier episodes came without one
/// (their attempts are unknown, so the whole stays unknown).
pub fn add_tally(
    dataset: &Path,
    before: usize,
    tally: &dexforge_demos::generate::Tally,
) -> Result<(), EvalError> {
    let d = dexforge_datasets::store::Dataset::open_existing(dataset)
        .map_err(|e| EvalError::Invalid(e.to_string()))?;
    // Read and written under the store's lock: another process's tally is not lost.
    d.update_attrs(|attrs| {
        let kept = match before {
            0 => Some(Demonstrator {
                attempts: 0,
                successes: 0,
            }),
            // A kept tally that does not read stays as it is: reading it names the dataset.
            _ => attrs
                .get(DEMONSTRATOR_ATTR)
                .and_then(|v| serde_json::from_value::<Demonstrator>(v.clone()).ok()),
        };
        if let Some(kept) = kept {
            let sum = Demonstrator {
                attempts: kept.attempts + tally.attempts,
                successes: kept.successes + tally.successes,
            };
            attrs[DEMONSTRATOR_ATTR] = serde_json::json!(sum);
        }
    })
    .map_err(|e| EvalError::Invalid(e.to_string()))
}

/// The demonstrator's tally kept with the dataset at `path`; none where the dataset has none
/// (made before the tally was kept, imported human demonstrations, or a dataset made by
/// other means). A tally that does not read is an error naming the dataset.
pub fn demonstrator(path: &Path) -> Result<Option<Demonstrator>, EvalError> {
    let d = dexforge_datasets::store::Dataset::open_existing(path)
        .map_err(|e| EvalError::Invalid(e.to_string()))?;
    let attrs = d.attrs().map_err(|e| EvalError::Invalid(e.to_string()))?;
    match attrs.get(DEMONSTRATOR_ATTR) {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(v) => {
            let t: Demonstrator = serde_json::from_value(v.clone()).map_err(|e| {
                EvalError::Invalid(format!(
                    "{}/.zattrs: {DEMONSTRATOR_ATTR}: {e}",
                    path.display()
                ))
            })?;
            if t.successes > t.attempts {
                return Err(EvalError::Invalid(format!(
                    "{}/.zattrs: {DEMONSTRATOR_ATTR}: {} successes in {} attempts",
                    path.display(),
                    t.successes,
                    t.attempts
                )));
            }
            Ok(Some(t))
        }
    }
}

/// Makes the dataset at `path` with `make` unless it exists. It is made under another name
/// and renamed when whole: a run killed while making it leaves no half dataset behind under
/// the real name.
fn made_once(
    dir: &Path,
    path: &Path,
    make: impl FnOnce(&Path) -> Result<(), EvalError>,
) -> Result<(), EvalError> {
    if path.exists() {
        return Ok(());
    }
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = PathBuf::from(partial);
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(|e| EvalError::io(&partial, e))?;
    }
    std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
    make(&partial)?;
    std::fs::rename(&partial, path).map_err(|e| EvalError::io(path, e))
}

/// The sources of `episodes` (their metadata's), distinct, in order, comma-separated.
pub fn sources(episodes: &[StoredEpisode]) -> String {
    let mut seen: Vec<&str> = Vec::new();
    for ep in episodes {
        if !seen.contains(&ep.meta.source.as_str()) {
            seen.push(&ep.meta.source);
        }
    }
    seen.join(",")
}

/// Training samples of one (task, encoder, view): per step, the features, the proprioception
/// and the action as applied, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Samples {
    /// Feature width.
    pub dim: usize,
    /// Proprioception values per sample.
    pub proprio_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// `len * dim` features.
    pub features: Vec<f32>,
    /// `len * proprio_dim` proprioception values.
    pub proprio: Vec<f32>,
    /// `len * action_dim` actions.
    pub actions: Vec<f32>,
    /// Where each episode ends (exclusive sample index), in order.
    pub episode_ends: Vec<usize>,
}

impl Samples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.actions.len() / self.action_dim.max(1)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Frames encoded per forward pass while embedding demonstrations.
const ENCODE_BATCH: usize = 32;

/// Splits an observation into what a policy is fed: for the state encoder, the observation
/// after its proprioceptive part as the features (the proprioception follows, as for every
/// encoder, so the policy sees each observation value once); for an image encoder, nothing
/// (its features come from the frame).
pub fn state_part<'a>(source: &FeatureSource, obs: &'a [f64], proprio_dim: usize) -> &'a [f64] {
    if source.needs_frames() {
        &[]
    } else {
        &obs[proprio_dim..]
    }
}

/// Replays `episodes` in an environment of `task` and returns every step's features (from
/// `view`, rendered as `render` says, for an image encoder), proprioception and label: the
/// stored action, or with [`Labels::Expert`] the task's scripted expert's action at that
/// state (the expert runs alongside the replay, reset where each episode starts).
/// `progress` sees (episodes done, episodes).
pub fn samples(
    task: &str,
    episodes: &[StoredEpisode],
    source: &FeatureSource,
    view: &str,
    render: &RenderSpec,
    labels: Labels,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Samples, EvalError> {
    let mut env = Env::new(task)?;
    env.set_action_noise(0.0)?;
    let mut expert = match labels {
        Labels::Stored => None,
        Labels::Expert => Some(dexforge_demos::expert_for(task, &env).ok_or_else(|| {
            EvalError::Invalid(format!(
                "{task}: demos.labels is \"expert\", but the task has no scripted expert"
            ))
        })??),
    };
    let (lo, hi) = env.action_bounds();
    let spec = env.spec();
    let (p, a) = (spec.proprio_dim, spec.action_dim);
    let mut out = Samples {
        dim: source.dim(),
        proprio_dim: p,
        action_dim: a,
        features: Vec::new(),
        proprio: Vec::new(),
        actions: Vec::new(),
        episode_ends: Vec::new(),
    };
    let size = render.size;
    let mut rgb: Vec<u8> = Vec::new();
    let mut obs: Vec<f64> = Vec::new();
    let mut pending = 0;
    let flush = |rgb: &mut Vec<u8>,
                 obs: &mut Vec<f64>,
                 pending: &mut usize,
                 out: &mut Samples|
     -> Result<(), EvalError> {
        if *pending > 0 {
            let features = source.encode(rgb, obs, *pending, size)?;
            // A NaN or an infinity cached here would surface only after training, as a
            // non-finite action: refuse it at the frame that gave it.
            if let Some(k) = features.iter().position(|x| !x.is_finite()) {
                let dim = out.dim.max(1);
                let sample = (out.features.len() + k) / dim;
                // Episode ends ascend: the episodes ended by `sample` and where its own began.
                let ended = out.episode_ends.partition_point(|&e| e <= sample);
                let start = ended.checked_sub(1).map_or(0, |i| out.episode_ends[i]);
                return Err(EvalError::Invalid(format!(
                    "encoder '{}' gave a non-finite feature ({}, value {} of {}) for step {} of demonstration {ended}",
                    source.id(),
                    features[k],
                    k % dim,
                    out.dim,
                    sample - start
                )));
            }
            out.features.extend(features);
            rgb.clear();
            obs.clear();
            *pending = 0;
        }
        Ok(())
    };
    for (e, ep) in episodes.iter().enumerate() {
        env.set_state(&ep.meta.init_state)?;
        if let Some(x) = expert.as_mut() {
            x.reset(&env)?;
        }
        let mut last = None;
        for action in &ep.actions {
            let o = env.observation();
            out.proprio.extend(o[..p].iter().map(|&x| x as f32));
            obs.extend_from_slice(state_part(source, o, p));
            if source.needs_frames() {
                let img = env.render(view, size, size, render_options(render))?;
                rgb.extend_from_slice(&img.rgb);
            }
            pending += 1;
            if pending == ENCODE_BATCH {
                flush(&mut rgb, &mut obs, &mut pending, &mut out)?;
            }
            match expert.as_mut() {
                // Asked before the step, as while the episode was made.
                Some(x) => {
                    let want = x.act(&env)?;
                    let clipped = want.iter().zip(lo.iter().zip(&hi));
                    out.actions
                        .extend(clipped.map(|(&w, (&l, &h))| w.clamp(l, h) as f32));
                }
                None => out.actions.extend(action.iter().map(|&x| x as f32)),
            }
            last = Some(env.step(action)?.info);
        }
        // A replay that does not end as the episode was stored would train on other states.
        if last.as_ref().map(|i| i.success) != Some(ep.meta.success) {
            return Err(EvalError::Invalid(format!(
                "{task}: stored episode {} (seed {:?}) does not replay to its stored outcome",
                ep.index, ep.meta.seed
            )));
        }
        out.episode_ends.push(out.actions.len() / a.max(1));
        progress(e + 1, episodes.len());
    }
    flush(&mut rgb, &mut obs, &mut pending, &mut out)?;
    Ok(out)
}

/// What cached samples were computed from; a cache with another key is recomputed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CacheKey {
    /// The encoder's id (name, weights hash, preprocessing).
    pub encoder: String,
    /// The camera view.
    pub view: String,
    /// Frame rendering.
    pub render: RenderSpec,
    /// SHA-256 of the episodes trained on (their initial states and actions): the same
    /// demonstrations wherever the dataset lies.
    pub demos: String,
    /// What the steps are labelled with (absent in caches made before labels could differ).
    #[serde(default)]
    pub labels: Labels,
}

/// The fingerprint of `episodes` for a [`CacheKey`]: SHA-256 over each episode's initial
/// state (as JSON) and actions (little-endian bytes).
pub fn fingerprint(episodes: &[StoredEpisode]) -> String {
    use sha2::Digest;
    let mut h = sha2::Sha256::new();
    for ep in episodes {
        h.update(serde_json::to_vec(&ep.meta.init_state).unwrap_or_default());
        for a in &ep.actions {
            for x in a {
                h.update(x.to_le_bytes());
            }
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Samples for `key`, read from the cache folder `dir` when it holds them for the same key,
/// else computed by `compute` and stored there.
pub fn cached(
    dir: &Path,
    key: &CacheKey,
    compute: impl FnOnce() -> Result<Samples, EvalError>,
) -> Result<Samples, EvalError> {
    let key_path = dir.join("key.json");
    if let Ok(text) = dexforge_io::read_to_string(&key_path, dexforge_io::METADATA) {
        if serde_json::from_str::<CacheKey>(&text).ok().as_ref() == Some(key) {
            if let Ok(s) = read_samples(dir) {
                return Ok(s);
            }
        }
    }
    let s = compute()?;
    write_samples(dir, &s)?;
    let text = serde_json::to_string_pretty(key).map_err(|e| EvalError::Invalid(e.to_string()))?;
    // The key is written last: a cache killed while being written has no key and is redone.
    std::fs::write(&key_path, text).map_err(|e| EvalError::io(&key_path, e))?;
    Ok(s)
}

fn write_npy(path: &Path, rows: usize, cols: usize, data: &[f32]) -> Result<(), EvalError> {
    use npyz::WriterBuilder;
    let io = |e: std::io::Error| EvalError::io(path, e);
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&[rows as u64, cols as u64])
        .writer(std::io::BufWriter::new(file))
        .begin_nd()
        .map_err(io)?;
    w.extend(data.iter().copied()).map_err(io)?;
    w.finish().map_err(io)
}

fn read_npy(path: &Path) -> Result<(Vec<u64>, Vec<f32>), EvalError> {
    let io = |e: std::io::Error| EvalError::io(path, e);
    let bytes = dexforge_io::read(path, dexforge_io::DEMO).map_err(io)?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(io)?;
    let shape = npy.shape().to_vec();
    Ok((shape, npy.into_vec::<f32>().map_err(io)?))
}

fn write_samples(dir: &Path, s: &Samples) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
    let _ = std::fs::remove_file(dir.join("key.json"));
    let n = s.len();
    write_npy(&dir.join("features.npy"), n, s.dim, &s.features)?;
    write_npy(&dir.join("proprio.npy"), n, s.proprio_dim, &s.proprio)?;
    write_npy(&dir.join("actions.npy"), n, s.action_dim, &s.actions)?;
    let p = dir.join("episode_ends.json");
    let text =
        serde_json::to_string(&s.episode_ends).map_err(|e| EvalError::Invalid(e.to_string()))?;
    std::fs::write(&p, text).map_err(|e| EvalError::io(&p, e))
}

fn read_samples(dir: &Path) -> Result<Samples, EvalError> {
    let (fs, features) = read_npy(&dir.join("features.npy"))?;
    let (ps, proprio) = read_npy(&dir.join("proprio.npy"))?;
    let (as_, actions) = read_npy(&dir.join("actions.npy"))?;
    let p = dir.join("episode_ends.json");
    let text =
        dexforge_io::read_to_string(&p, dexforge_io::METADATA).map_err(|e| EvalError::io(&p, e))?;
    let ends: Vec<usize> = serde_json::from_str(&text).map_err(|e| EvalError::io(&p, e))?;
    let col = |s: &[u64]| s.get(1).copied().unwrap_or(0) as usize;
    Ok(Samples {
        dim: col(&fs),
        proprio_dim: col(&ps),
        action_dim: col(&as_),
        features,
        proprio,
        actions,
        episode_ends: ends,
    })
}
