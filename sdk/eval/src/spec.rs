//! The evaluation spec: which tasks, encoders, camera views and policy seeds to score, and the
//! protocol's numbers. Every field has the published protocol as its default, so an empty
//! spec is the paper's run and a quick run only overrides what it shrinks.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dexforge_policies::Device;
use serde::{Deserialize, Serialize};

use crate::EvalError;

/// The name of the encoder whose features are the task's observation vector.
pub const STATE: &str = "state";

/// A whole evaluation: the grid of runs and the protocol each run follows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSpec {
    /// Tasks to score: registry names, task files (`*.toml`, relative to the spec's folder),
    /// or a whole family as `family:dapg`, `family:tool` or `family:twin` (its tasks in the
    /// registry's order).
    #[serde(deserialize_with = "tasks_with_families")]
    pub tasks: Vec<String>,
    /// Encoders to compare (rows of the table).
    pub encoders: Vec<EncoderEntry>,
    /// Camera views; each pixel encoder is scored from each. Default: the task's first three
    /// cameras. The state encoder has no view: it runs once per seed.
    #[serde(default)]
    pub views: Option<Vec<String>>,
    /// Policy seeds (initialisation and minibatch order).
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// The policy trained in every run.
    #[serde(default)]
    pub policy: PolicyKind,
    /// The DiT's settings (when `policy = "dit"`).
    #[serde(default)]
    pub dit: DitSpec,
    /// What the MLP learns to output (with `policy = "mlp"`), for every task: `raw`, the
    /// actions themselves (the R3M harness's), or `standard`, each action dimension
    /// standardised by its mean and standard deviation over the demonstrations, the policy
    /// mapping its output back. Unset, each task's default ([`EvalSpec::mlp_actions_for`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mlp_actions: Option<ActionScaling>,
    /// Gradient steps per run.
    #[serde(default = "default_train_steps")]
    pub train_steps: usize,
    /// An evaluation every this many gradient steps (the last one at `train_steps`).
    #[serde(default = "default_eval_every")]
    pub eval_every: usize,
    /// Rollouts per evaluation, run together in one batch.
    #[serde(default = "default_rollouts")]
    pub rollouts: usize,
    /// The base of the rollouts' reset seeds (see `eval_scenes`).
    #[serde(default = "default_eval_seed")]
    pub eval_seed: u64,
    /// Which scenes each evaluation rolls out in: `harness` (the default) or `fixed`.
    #[serde(default)]
    pub eval_scenes: EvalScenes,
    /// The demonstrations trained on.
    #[serde(default)]
    pub demos: DemoSource,
    /// Rendering of the frames the encoders see.
    #[serde(default)]
    pub render: RenderSpec,
    /// Episode length of rollouts; default: the task's horizon.
    #[serde(default)]
    pub horizon: Option<usize>,
    /// Action noise of rollouts; default: the task's.
    #[serde(default)]
    pub action_noise: Option<f64>,
    /// Where the policies train and act and the pixel encoders run: `cpu` (the default), or
    /// `cuda` / `cuda:N` (GPU N) in a build with the `cuda` feature, where a GPU this machine
    /// cannot open is refused when the spec is read (`cuda::probe`). A run is deterministic for
    /// a seed on the CPU; being part of the spec, the device is also checked on resuming.
    #[serde(default = "default_device")]
    pub device: String,
}

/// One encoder of the comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderEntry {
    /// `state`, or a name of [`dexforge_encoders::ENCODER_NAMES`].
    pub name: String,
    /// The weights file (safetensors or a PyTorch state dict); required for a pixel encoder.
    #[serde(default)]
    pub weights: Option<PathBuf>,
    /// Attention heads, for a ViT whose file holds fewer than the published 12 (small test
    /// models).
    #[serde(default)]
    pub heads: Option<usize>,
    /// The row label in the table; default: the name.
    #[serde(default)]
    pub label: Option<String>,
    /// A Python encoder: `"package.module:factory"`, called with [`EncoderEntry::kwargs`] to
    /// build a callable from `uint8 (N, H, W, 3)` frames to `(N, D)` features (a user's torch
    /// module, for example). Python builds it: `dexforge.eval.run`, a sweep's workers, and
    /// `dexforge eval run`, which hands such a spec to `python -m dexforge eval`. The name is
    /// then free (it is the default label).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub python: Option<String>,
    /// Keyword arguments of the `python` factory.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub kwargs: BTreeMap<String, toml::Value>,
    /// What decides a Python encoder's features (its weights' hash, say), recorded with every
    /// evaluation and keying the feature cache; default: the built encoder's `id` attribute.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// The encoder is given at run time by the caller (`dexforge.eval.run(spec, out,
    /// encoders={label: callable})`, or [`crate::runner::run_with`] from Rust), not built
    /// from the spec.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub supplied: bool,
}

impl EncoderEntry {
    /// The row label.
    pub fn label(&self) -> &str {
        self.label.as_deref().unwrap_or(&self.name)
    }

    /// Whether this is the state encoder (no frames).
    pub fn is_state(&self) -> bool {
        self.name == STATE && !self.is_external()
    }

    /// Whether the encoder comes from outside the spec's built-in architectures: a `python`
    /// factory or one `supplied` by the caller.
    pub fn is_external(&self) -> bool {
        self.python.is_some() || self.supplied
    }

    /// An entry of one of the built-in encoders (`state` or a native architecture).
    pub fn native(name: &str, weights: Option<PathBuf>, heads: Option<usize>) -> Self {
        EncoderEntry {
            name: name.to_string(),
            weights,
            heads,
            label: None,
            python: None,
            kwargs: BTreeMap::new(),
            id: None,
            supplied: false,
        }
    }
}

/// Which policy is trained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// The R3M harness's MLP behaviour cloning.
    #[default]
    Mlp,
    /// The DiT diffusion policy (sizes and optimisation in [`DitSpec`]).
    Dit,
}

/// What the MLP policy's network outputs (`mlp_actions`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionScaling {
    /// The actions themselves.
    #[default]
    Raw,
    /// Each action dimension standardised over the demonstrations trained on.
    Standard,
}

/// The most gradient steps (and steps between evaluations, and warm-up steps) a spec may ask
/// for: 100 times the published protocol's longest run.
pub const MAX_STEPS: usize = 100_000_000;

/// The DiT policy's sizes and optimisation; the defaults are the paper's (window 2, chunks of
/// 10, width 512, 8 heads, 6 + 6 blocks, feed-forward 2048, dropout 0.1, Adam 1e-4 with 1,000
/// warm-up steps and a cosine decay to the run's last step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DitSpec {
    /// Observations the policy sees.
    pub obs_window: usize,
    /// Actions per predicted chunk.
    pub chunk: usize,
    /// Actions of a chunk executed before the next inference (default: the whole chunk).
    pub execute: Option<usize>,
    /// Model width.
    pub hidden: usize,
    /// Attention heads.
    pub heads: usize,
    /// Encoder blocks, and as many decoder blocks.
    pub blocks: usize,
    /// Feed-forward width.
    pub ff: usize,
    /// Dropout while training.
    pub dropout: f32,
    /// Peak learning rate.
    pub lr: f64,
    /// Warm-up steps.
    pub warmup_steps: usize,
    /// Samples per minibatch.
    pub batch_size: usize,
}

impl Default for DitSpec {
    fn default() -> Self {
        DitSpec {
            obs_window: 2,
            chunk: 10,
            execute: None,
            hidden: 512,
            heads: 8,
            blocks: 6,
            ff: 2048,
            dropout: 0.1,
            lr: 1e-4,
            warmup_steps: 1000,
            batch_size: 64,
        }
    }
}

/// Which scenes the evaluations of a run see.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EvalScenes {
    /// New scenes at every evaluation, as the R3M harness: it seeds evaluation rollouts with a
    /// base that moves with the training epoch (`seed + epoch`). Here rollout `i` of the
    /// `k`-th evaluation resets with seed `eval_seed + k * rollouts + i`: disjoint scenes per
    /// evaluation, the same for every encoder, view and policy seed.
    #[default]
    Harness,
    /// The same scenes at every evaluation: rollout `i` resets with `eval_seed + i`.
    Fixed,
}

/// Where the demonstrations of a task come from when `demos.paths` names no dataset for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DemoKind {
    /// Rollouts of the task's DAPG expert policy (door, hammer, pen, relocate): whole
    /// horizons, the mean action, noise off, as the R3M harness trains on. The default for
    /// the DAPG tasks.
    DapgPolicy,
    /// The task's scripted expert, each episode cut at its success step (unless
    /// `whole_episodes`), made with the task's own action noise (unless `expert_noise`).
    Expert,
    /// The task's scripted expert, DART's way (Laskey et al., 2017): episodes to the horizon
    /// with noise of standard deviation [`DART_NOISE`] (or `expert_noise`) in the executed
    /// action, each step labelled with the expert's own action at that state, and
    /// [`DART_EPISODES`] of them unless `n` says. The default for the tasks whose expert
    /// entry says so ([`dexforge_demos::ExpertEntry::dart`]): the tool tasks and orca-bottle.
    /// (Not the other twin tasks': with noise 0.03 in its executed action the twin's pan
    /// expert made 3 successful whole episodes in 2.5 minutes, too few for 100.)
    ExpertDart,
    /// The DAPG human demonstrations: `demos.paths` names the task's pickle
    /// (`<task>-v0_demos.pickle` of hand_dapg), imported and replayed.
    DapgHuman,
}

impl DemoKind {
    /// The name a spec and a dataset's episodes use.
    pub fn name(self) -> &'static str {
        match self {
            DemoKind::DapgPolicy => "dapg-policy",
            DemoKind::Expert => "expert",
            DemoKind::ExpertDart => "expert-dart",
            DemoKind::DapgHuman => "dapg-human",
        }
    }
}

/// Which action a demonstration step is labelled with for training.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Labels {
    /// The action as stored: as it was applied, after the action noise it was made with.
    #[default]
    Stored,
    /// The task's scripted expert's own action at each stored state, clipped to the action
    /// bounds: the expert runs alongside the replay of each stored episode, so it sees the
    /// states it saw while making it. With `expert_noise` this is DART's rule (the executed
    /// action carries the noise, the label does not).
    Expert,
}

/// Where the demonstrations come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoSource {
    /// Demonstrations per task (default: [`DEFAULT_DEMOS`], [`DART_EPISODES`] for
    /// `expert-dart`, and the count of the task's expert entry for its `expert` episodes
    /// where it has one: [`dexforge_demos::ExpertEntry::episodes`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n: Option<usize>,
    /// Seed of the expert's first attempt (attempt k resets with `seed + k`).
    #[serde(default)]
    pub seed: u64,
    /// Datasets to train on instead of generating demonstrations, by task (a dexforge
    /// dataset whose episodes keep their initial state: `dexforge demos`, `dexforge record`,
    /// `dexforge dataset import-dapg`). The first `n` successful episodes are used. With
    /// `source = "dapg-human"`, the DAPG demonstration pickle of each task instead.
    #[serde(default)]
    pub paths: BTreeMap<String, PathBuf>,
    /// How demonstrations are made for the tasks `paths` does not name: `dapg-policy`,
    /// `expert`, `expert-dart` or `dapg-human`. Default: `dapg-policy` for the tasks with a
    /// DAPG policy, `expert-dart` for the tool tasks and orca-bottle, `expert` for the others.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<DemoKind>,
    /// `expert` episodes run on past their success step to the horizon, as the DAPG policy
    /// rollouts do (default: cut at the success step; `expert-dart`'s always are).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub whole_episodes: bool,
    /// The action noise the scripted expert's episodes are generated with (default: the
    /// task's own for `expert`, [`DART_NOISE`] for `expert-dart`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expert_noise: Option<f64>,
    /// What each step is labelled with for training: `stored` (the action as applied, the
    /// default) or `expert` (the scripted expert's own action at that state; the task needs a
    /// scripted expert). `expert-dart` always labels with the expert's action.
    #[serde(default, skip_serializing_if = "is_stored")]
    pub labels: Labels,
    /// Written by [`crate::prepare`] for a sweep's workers: the dataset each task's
    /// demonstrations were made into, by this spec's own settings, so that every worker
    /// trains on them instead of making them again. Unlike `paths`, the datasets are the
    /// spec's own: its `source`'s defaults apply to them.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub prepared: BTreeMap<String, PathBuf>,
}

fn is_stored(l: &Labels) -> bool {
    *l == Labels::Stored
}

/// Demonstrations per task unless `demos.n` says: the R3M harness's 25.
pub const DEFAULT_DEMOS: usize = 25;
/// `expert-dart`'s episodes per task unless `demos.n` says: with 25 the learnt tool-task
/// policies stayed near zero between lucky evaluations (BENCHMARKS.md).
pub const DART_EPISODES: usize = 100;
/// `expert-dart`'s action noise unless `demos.expert_noise` says, in the task's action units
/// (normalised for the Adroit tasks, the twin's metres and radians): at 0.15 the drill expert
/// succeeded on one attempt in six.
pub const DART_NOISE: f64 = 0.1;

/// One task's demonstrations as the spec makes them, its defaults filled in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskDemos {
    /// Where they come from.
    pub kind: DemoKind,
    /// How many are trained on.
    pub n: usize,
    /// Scripted-expert episodes run to the horizon.
    pub whole_episodes: bool,
    /// The scripted expert's action noise (None: the task's own).
    pub expert_noise: Option<f64>,
    /// What each step is labelled with.
    pub labels: Labels,
}

impl DemoSource {
    /// The kind of demonstrations `task` trains on, unless `paths` names a dataset for it.
    pub fn kind_of(&self, task: &str) -> DemoKind {
        self.source.unwrap_or_else(|| {
            let has_policy = dexforge_demos::dapg_policy::SHIPPED
                .iter()
                .any(|(t, _)| *t == task);
            if has_policy {
                DemoKind::DapgPolicy
            } else if dexforge_demos::entry_for(task).is_some_and(|e| e.dart) {
                DemoKind::ExpertDart
            } else {
                DemoKind::Expert
            }
        })
    }

    /// How `task`'s demonstrations are made and labelled, with the defaults of its kind.
    pub fn for_task(&self, task: &str) -> TaskDemos {
        let kind = self.kind_of(task);
        // A dataset `paths` names is trained on as the spec's own settings say: expert-dart's
        // defaults are for the episodes it makes.
        let made = !self.paths.contains_key(task);
        let dart = kind == DemoKind::ExpertDart && made;
        // The expert's own count of plain episodes, for the ones the spec makes.
        let plain = if kind == DemoKind::Expert && made {
            dexforge_demos::entry_for(task).and_then(|e| e.episodes)
        } else {
            None
        };
        TaskDemos {
            kind,
            n: self.n.unwrap_or(if dart {
                DART_EPISODES
            } else {
                plain.unwrap_or(DEFAULT_DEMOS)
            }),
            whole_episodes: self.whole_episodes || dart,
            expert_noise: self.expert_noise.or(dart.then_some(DART_NOISE)),
            labels: if dart { Labels::Expert } else { self.labels },
        }
    }
}

impl Default for DemoSource {
    fn default() -> Self {
        DemoSource {
            n: None,
            seed: 0,
            paths: BTreeMap::new(),
            source: None,
            whole_episodes: false,
            expert_noise: None,
            labels: Labels::Stored,
            prepared: BTreeMap::new(),
        }
    }
}

/// How the encoders' frames are rendered.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    /// `reference` (the scene's own look, as the published scores' frames) or `fast`.
    #[serde(default)]
    pub quality: Look,
    /// Frame size (square), pixels; the encoder's preprocessing resizes and crops it.
    #[serde(default = "default_size")]
    pub size: usize,
}

impl Default for RenderSpec {
    fn default() -> Self {
        RenderSpec {
            quality: Look::Reference,
            size: default_size(),
        }
    }
}

/// The rendering preset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Look {
    /// The scene's own visual settings.
    #[default]
    Reference,
    /// No shadows or multisampling.
    Fast,
}

impl From<Look> for dexforge_envs::Quality {
    fn from(l: Look) -> Self {
        match l {
            Look::Reference => dexforge_envs::Quality::Reference,
            Look::Fast => dexforge_envs::Quality::Fast,
        }
    }
}

fn default_device() -> String {
    "cpu".into()
}
fn default_seeds() -> Vec<u64> {
    vec![0, 1, 2]
}
fn default_train_steps() -> usize {
    20_000
}
fn default_eval_every() -> usize {
    1_000
}
fn default_rollouts() -> usize {
    50
}
fn default_eval_seed() -> u64 {
    1_000_000
}
fn default_size() -> usize {
    256
}

/// One cell of the grid: a policy trained and evaluated.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RunKey {
    /// The task.
    pub task: String,
    /// The encoder's label.
    pub encoder: String,
    /// The camera view (`-` for the state encoder).
    pub view: String,
    /// The policy seed.
    pub seed: u64,
}

impl RunKey {
    /// The run's folder below the output folder's `runs/`.
    pub fn dir(&self) -> PathBuf {
        self.samples_dir().join(format!("seed-{}", self.seed))
    }

    /// The folder, below the output folder's `features/`, of the training samples this run
    /// shares with the other seeds of its (task, encoder, view).
    pub fn samples_dir(&self) -> PathBuf {
        Path::new(&task_name(&self.task))
            .join(sanitize(&self.encoder))
            .join(sanitize(&self.view))
    }
}

impl std::fmt::Display for RunKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} / {} / {} / seed {}",
            self.task, self.encoder, self.view, self.seed
        )
    }
}

/// A label as a file name: anything but letters, digits, `-`, `_` and `.` becomes `_`.
/// How a `tasks` entry names a whole family.
pub const FAMILY_PREFIX: &str = "family:";

/// Replaces every `family:NAME` entry by that family's registered tasks, keeping the order
/// and dropping repeats.
fn tasks_with_families<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<String>, D::Error> {
    let given = Vec::<String>::deserialize(d)?;
    let mut out: Vec<String> = Vec::new();
    for t in given {
        let names = match t.strip_prefix(FAMILY_PREFIX) {
            None => vec![t],
            Some(f) => family_tasks(f).map_err(serde::de::Error::custom)?,
        };
        for n in names {
            if !out.contains(&n) {
                out.push(n);
            }
        }
    }
    Ok(out)
}

fn family_tasks(family: &str) -> Result<Vec<String>, String> {
    use dexforge_envs::Family;
    let f = match family {
        "dapg" => Family::Dapg,
        "tool" => Family::Tool,
        "twin" => Family::Twin,
        "user" => Family::User,
        _ => {
            return Err(format!(
                "unknown family '{family}' in `{FAMILY_PREFIX}{family}`; families: dapg, tool, twin, user"
            ));
        }
    };
    Ok(dexforge_envs::registry::entries()
        .iter()
        .filter(|e| e.spec.family == f)
        .map(|e| e.spec.name.to_string())
        .collect())
}

/// The name a task goes by in folders, file names and the table: the task's own name (for a
/// task file, the name inside it rather than its path).
pub fn task_name(task: &str) -> String {
    if dexforge_envs::taskfile::is_path(task) {
        if let Ok(s) = dexforge_envs::spec(task) {
            return s.name.to_string();
        }
        return sanitize(task);
    }
    task.to_string()
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl EvalSpec {
    /// Reads and checks a spec file; relative weight and dataset paths are taken from the
    /// file's folder.
    pub fn from_file(path: &Path) -> Result<EvalSpec, EvalError> {
        let text = dexforge_io::read_to_string(path, dexforge_io::EVAL_SPEC)
            .map_err(|e| EvalError::io(path, e))?;
        let in_file = |e: EvalError| match e {
            EvalError::Spec { msg, .. } => EvalError::Spec {
                file: path.display().to_string(),
                msg,
            },
            e => e,
        };
        let mut spec = EvalSpec::parse(&text, &path.display().to_string())?;
        let base = path.parent().unwrap_or(Path::new("."));
        let resolve = |p: &Path| {
            if p.is_relative() {
                base.join(p)
            } else {
                p.to_path_buf()
            }
        };
        for e in &mut spec.encoders {
            if let Some(w) = &mut e.weights {
                *w = resolve(w);
            }
        }
        for p in spec
            .demos
            .paths
            .values_mut()
            .chain(spec.demos.prepared.values_mut())
        {
            *p = resolve(p);
        }
        // A task file is named relative to the spec, like every other file it names; the
        // demonstrations given for it follow the new name.
        for t in &mut spec.tasks {
            if dexforge_envs::taskfile::is_path(t) {
                let resolved = resolve(Path::new(t.as_str())).display().to_string();
                for named in [&mut spec.demos.paths, &mut spec.demos.prepared] {
                    if let Some(d) = named.remove(t.as_str()) {
                        named.insert(resolved.clone(), d);
                    }
                }
                *t = resolved;
            }
        }
        spec.check().map_err(in_file)?;
        Ok(spec)
    }

    /// Parses and checks a spec from TOML text.
    pub fn from_toml(text: &str) -> Result<EvalSpec, EvalError> {
        let spec = EvalSpec::parse(text, "spec")?;
        spec.check()?;
        Ok(spec)
    }

    /// Parses the spec text of `file`: errors name the file, line and column, and the key
    /// (as task files' do, through the same parser).
    fn parse(text: &str, file: &str) -> Result<EvalSpec, EvalError> {
        dexforge_envs::taskfile::parse_toml(text, file).map_err(|e| EvalError::Spec {
            file: e.place(),
            msg: e.detail(),
        })
    }

    /// The spec as TOML (what the output folder keeps, to refuse resuming a different spec).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// The GPU ordinal `device` names (`None` for the CPU), or why it names none. In a build
    /// with the `cuda` feature the GPU is probed here (`cuda::probe`): a spec naming
    /// a GPU this machine cannot open is refused when it is read, as a CPU-only build refuses
    /// any.
    fn device_ordinal(&self) -> Result<Option<usize>, String> {
        let d = self.device.as_str();
        let ordinal = match d {
            "cpu" => return Ok(None),
            "cuda" => Some(0),
            _ => d
                .strip_prefix("cuda:")
                .and_then(|n| n.parse::<usize>().ok()),
        };
        match ordinal {
            None => Err(format!("`device` is '{d}': use cpu, cuda or cuda:N")),
            Some(_) if !cfg!(feature = "cuda") => Err(format!(
                "`device` is '{d}', but this build has no CUDA support: build with `--features cuda` (the CUDA toolkit installed), or use device = \"cpu\""
            )),
            #[cfg(feature = "cuda")]
            Some(n) => crate::cuda::probe(n).map(|_| Some(n)).map_err(|why| {
                format!(
                    "`device` is '{d}', but {why}: run it on a machine with an NVIDIA GPU and its driver, or use device = \"cpu\""
                )
            }),
            #[cfg(not(feature = "cuda"))]
            Some(n) => Ok(Some(n)),
        }
    }

    /// The candle device the runs use ([`EvalSpec::device`]).
    pub fn candle_device(&self) -> Result<Device, EvalError> {
        let spec_error = |msg: String| EvalError::Spec {
            file: "spec".into(),
            msg,
        };
        match self.device_ordinal().map_err(spec_error)? {
            None => Ok(Device::Cpu),
            Some(n) => Device::new_cuda(n)
                .map_err(|e| spec_error(format!("`device` is '{}': {e}", self.device))),
        }
    }

    /// Checks every name and number against the registry and the protocol's rules.
    pub fn check(&self) -> Result<(), EvalError> {
        let bad = |msg: String| {
            Err(EvalError::Spec {
                file: "spec".into(),
                msg,
            })
        };
        if self.mlp_actions == Some(ActionScaling::Standard) && self.policy != PolicyKind::Mlp {
            return bad(
                "`mlp_actions` is for `policy = \"mlp\"`: the DiT standardises its own data".into(),
            );
        }
        if let Err(msg) = self.device_ordinal() {
            return bad(msg);
        }
        if self.tasks.is_empty() {
            return bad("`tasks` is empty: name at least one task".into());
        }
        if self.encoders.is_empty() {
            return bad("`encoders` is empty: name at least one (for example `state`)".into());
        }
        if self.seeds.is_empty() {
            return bad("`seeds` is empty".into());
        }
        if self.train_steps == 0 || self.eval_every == 0 || self.rollouts == 0 {
            return bad("`train_steps`, `eval_every` and `rollouts` must be at least 1".into());
        }
        // Counts and sizes are checked against bounds far past any real run before anything
        // is allocated by them (a train_steps of 2^64 - 1 once asked for 1.4e18 bytes).
        let d = &self.dit;
        let bounds = [
            ("train_steps", self.train_steps, MAX_STEPS),
            ("eval_every", self.eval_every, MAX_STEPS),
            ("rollouts", self.rollouts, 100_000),
            ("horizon", self.horizon.unwrap_or(1), 1_000_000),
            ("demos.n", self.demos.n.unwrap_or(1), 100_000),
            ("seeds (their number)", self.seeds.len(), 10_000),
            ("tasks (their number)", self.tasks.len(), 1_000),
            ("encoders (their number)", self.encoders.len(), 1_000),
            (
                "views (their number)",
                self.views.as_ref().map_or(0, Vec::len),
                64,
            ),
            ("dit.obs_window", d.obs_window, 1_000),
            ("dit.chunk", d.chunk, 1_000),
            ("dit.execute", d.execute.unwrap_or(1), d.chunk),
            ("dit.hidden", d.hidden, 16_384),
            ("dit.heads", d.heads, 256),
            ("dit.blocks", d.blocks, 256),
            ("dit.ff", d.ff, 65_536),
            ("dit.warmup_steps", d.warmup_steps, MAX_STEPS),
            ("dit.batch_size", d.batch_size, 65_536),
        ];
        let heads = self.encoders.iter().filter_map(|e| e.heads.map(|h| (e, h)));
        for (key, value, max) in bounds
            .into_iter()
            .chain(heads.map(|(_, h)| ("heads", h, 256)))
        {
            if value > max {
                return bad(format!("`{key}` is {value}: at most {max}"));
            }
        }
        if let Some(s) = self
            .seeds
            .iter()
            .enumerate()
            .find_map(|(i, s)| self.seeds[..i].contains(s).then_some(s))
        {
            return bad(format!(
                "`seeds` names seed {s} twice: each seed is one run, give distinct seeds"
            ));
        }
        if !(d.dropout.is_finite() && (0.0..1.0).contains(&d.dropout)) {
            return bad(format!("`dit.dropout` is {}: use 0 to below 1", d.dropout));
        }
        if !(d.lr.is_finite() && d.lr > 0.0) {
            return bad(format!("`dit.lr` is {}: use a finite value above 0", d.lr));
        }
        if d.obs_window == 0
            || d.chunk == 0
            || d.batch_size == 0
            || d.heads == 0
            || d.hidden % d.heads != 0
        {
            return bad("`dit`: obs_window, chunk, batch_size and heads must be at least 1 and hidden a multiple of heads".into());
        }
        if self.demos.n == Some(0) {
            return bad("`demos.n` must be at least 1".into());
        }
        if self.render.size == 0 || self.render.size > 4096 {
            return bad(format!(
                "`render.size` is {}: use 1 to 4096 pixels",
                self.render.size
            ));
        }
        if let Some(s) = self.demos.expert_noise {
            if !(s.is_finite() && s >= 0.0) {
                return bad(format!(
                    "`demos.expert_noise` is {s}: use a finite value >= 0"
                ));
            }
        }
        if let Some(s) = self.action_noise {
            if !s.is_finite() || s < 0.0 {
                return bad(format!("`action_noise` is {s}: use a finite value >= 0"));
            }
        }
        if self.horizon == Some(0) {
            return bad("`horizon` must be at least 1".into());
        }
        let mut labels = std::collections::BTreeSet::new();
        for e in &self.encoders {
            if !labels.insert(e.label()) {
                return bad(format!(
                    "two encoders are labelled '{}': give one a `label`",
                    e.label()
                ));
            }
            if e.is_external() {
                if let Some(p) = &e.python {
                    let ok = p.split_once(':').is_some_and(|(m, f)| {
                        !m.is_empty()
                            && !f.is_empty()
                            && m.split('.').all(is_identifier)
                            && f.split('.').all(is_identifier)
                    });
                    if !ok {
                        return bad(format!(
                            "encoder '{}': `python = \"{p}\"` is not \"package.module:factory\"",
                            e.label()
                        ));
                    }
                    if e.supplied {
                        return bad(format!(
                            "encoder '{}': `python` and `supplied` exclude each other",
                            e.label()
                        ));
                    }
                }
                if e.weights.is_some() || e.heads.is_some() {
                    return bad(format!(
                        "encoder '{}' is a Python encoder: pass its weights through `kwargs`, not `weights` or `heads`",
                        e.label()
                    ));
                }
                if e.id.as_deref().is_some_and(str::is_empty) {
                    return bad(format!("encoder '{}': `id` is empty", e.label()));
                }
            } else if !e.kwargs.is_empty() || e.id.is_some() {
                return bad(format!(
                    "encoder '{}': `kwargs` and `id` belong to Python encoders (`python = \"module:factory\"`)",
                    e.label()
                ));
            } else if e.is_state() {
                if e.weights.is_some() {
                    return bad("the `state` encoder takes no `weights`".into());
                }
            } else {
                dexforge_encoders::EncoderSpec::named(&e.name).map_err(|_| EvalError::Spec {
                    file: "spec".into(),
                    msg: format!(
                        "unknown encoder '{}'; known: {STATE}, {} (or a Python encoder: `python = \"module:factory\"`)",
                        e.name,
                        dexforge_encoders::ENCODER_NAMES.join(", ")
                    ),
                })?;
                if e.weights.is_none() {
                    return bad(format!(
                        "encoder '{}' needs `weights` (its checkpoint file)",
                        e.name
                    ));
                }
            }
        }
        for t in &self.tasks {
            let spec = dexforge_envs::spec(t).map_err(|e| EvalError::Spec {
                file: "spec".into(),
                msg: format!("tasks: {e}"),
            })?;
            if let Some(views) = &self.views {
                for v in views {
                    if !spec.cameras.contains(&v.as_str()) {
                        return bad(format!(
                            "view '{v}': task '{t}' has no such camera; its cameras: {}",
                            spec.cameras.join(", ")
                        ));
                    }
                }
            }
            let kind = self.demos.kind_of(t);
            let named = self.demos.paths.contains_key(t) || self.demos.prepared.contains_key(t);
            match kind {
                DemoKind::DapgHuman if !named => {
                    return bad(format!(
                        "demos.source is \"dapg-human\": give task '{t}''s DAPG demonstration pickle in `demos.paths`"
                    ));
                }
                DemoKind::DapgPolicy
                    if !named
                        && dexforge_demos::dapg_policy::SHIPPED
                            .iter()
                            .all(|(n, _)| n != t) =>
                {
                    return bad(format!(
                        "demos.source is \"dapg-policy\", but task '{t}' has no DAPG policy (door, hammer, pen and relocate have): give a dataset in `demos.paths` or another source"
                    ));
                }
                DemoKind::Expert | DemoKind::ExpertDart
                    if !named && dexforge_demos::entry_for(t).is_none() =>
                {
                    return bad(format!(
                        "task '{t}' has no expert to generate demonstrations: give a dataset in `demos.paths`"
                    ));
                }
                _ => {}
            }
            if self.demos.for_task(t).labels == Labels::Expert
                && dexforge_demos::entry_for(t).is_none()
            {
                return bad(format!(
                    "demos.labels is \"expert\", but task '{t}' has no scripted expert to label its demonstrations: use `labels = \"stored\"`"
                ));
            }
        }
        for (key, named) in [
            ("paths", &self.demos.paths),
            ("prepared", &self.demos.prepared),
        ] {
            for t in named.keys() {
                if !self.tasks.contains(t) {
                    return bad(format!("demos.{key} names '{t}', which is not in `tasks`"));
                }
            }
        }
        Ok(())
    }

    /// What the MLP learns to output on `task`: the spec's `mlp_actions` if set, else
    /// `standard` where the task's expert entry says so
    /// ([`dexforge_demos::ExpertEntry::standard_actions`]) and `raw` for the others.
    pub fn mlp_actions_for(&self, task: &str) -> ActionScaling {
        self.mlp_actions.unwrap_or(
            if dexforge_demos::entry_for(task).is_some_and(|e| e.standard_actions) {
                ActionScaling::Standard
            } else {
                ActionScaling::Raw
            },
        )
    }

    /// The views of `task` a pixel encoder is scored from.
    pub fn views_of(&self, task: &str) -> Vec<String> {
        match &self.views {
            Some(v) => v.clone(),
            None => dexforge_envs::spec(task)
                .map(|s| s.cameras.iter().take(3).map(|c| c.to_string()).collect())
                .unwrap_or_default(),
        }
    }

    /// The reset seed of rollout 0 of the `k`-th evaluation of a run (see [`EvalScenes`]);
    /// rollout `i` resets with this plus `i`.
    pub fn eval_base(&self, k: usize) -> u64 {
        match self.eval_scenes {
            EvalScenes::Harness => self
                .eval_seed
                .wrapping_add((k as u64).wrapping_mul(self.rollouts as u64)),
            EvalScenes::Fixed => self.eval_seed,
        }
    }

    /// Every run of the grid, in the order they are run: task, encoder, view, seed.
    pub fn runs(&self) -> Vec<RunKey> {
        let mut out = Vec::new();
        for task in &self.tasks {
            for enc in &self.encoders {
                let views = if enc.is_state() {
                    vec!["-".to_string()]
                } else {
                    self.views_of(task)
                };
                for view in views {
                    for &seed in &self.seeds {
                        out.push(RunKey {
                            task: task.clone(),
                            encoder: enc.label().to_string(),
                            view: view.clone(),
                            seed,
                        });
                    }
                }
            }
        }
        out
    }

    /// The evaluation steps of a run: every `eval_every` steps, and the last step.
    pub fn eval_steps(&self) -> Vec<usize> {
        let mut s: Vec<usize> = (1..=self.train_steps / self.eval_every)
            .map(|k| k * self.eval_every)
            .collect();
        if s.last() != Some(&self.train_steps) {
            s.push(self.train_steps);
        }
        s
    }

    /// One spec per run of the grid, each holding that run alone (its task, encoder, view and
    /// seed) and the same protocol: what a sweep hands to separate workers. Their
    /// evaluations, put together, are those of the whole spec.
    pub fn split(&self) -> Vec<(RunKey, EvalSpec)> {
        self.runs()
            .into_iter()
            .map(|key| {
                let mut one = self.clone();
                one.tasks = vec![key.task.clone()];
                one.encoders = self
                    .encoders
                    .iter()
                    .filter(|e| e.label() == key.encoder)
                    .cloned()
                    .collect();
                if key.view != "-" {
                    one.views = Some(vec![key.view.clone()]);
                }
                one.seeds = vec![key.seed];
                one.demos.paths.retain(|t, _| *t == key.task);
                one.demos.prepared.retain(|t, _| *t == key.task);
                (key, one)
            })
            .collect()
    }

    /// The encoder entry with row label `label`.
    pub fn encoder(&self, label: &str) -> Option<&EncoderEntry> {
        self.encoders.iter().find(|e| e.label() == label)
    }
}

/// A Python identifier (ASCII letters, digits and `_`, not starting with a digit).
fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
