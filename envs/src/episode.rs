//! The one episode core behind [`crate::Env`], [`crate::Batch`], replay and Python: seeded
//! reset, the action rule, action noise, the step and its reward, and episode state get/set,
//! each written once here.
//!
//! Resets randomise model quantities (a door's position, a pen target's orientation), as the
//! reference environments do. So that many environments can share one compiled model, those
//! quantities live with each environment (`Slot::params`) and are written into a *physics
//! copy* of the model right before that environment is stepped. Each thread owns one physics
//! copy; the shared model (which every `MjData` points to, and rendering reads) is never
//! modified.

use crate::EnvError;
pub(crate) use crate::error::ActionAt;
use crate::error::StateProblem;
use crate::rng::Rng;
use crate::task::TaskEntry;
use crate::task::{
    Condition, Data, RewardContext, RewardKind, StateKey, Target, TaskLogic, TaskSpec,
};
use dexforge_mjcf::mujoco_rs::mujoco_c::{mj_forward, mj_resetData, mj_step, mjtWarning};
use dexforge_mjcf::mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use std::collections::BTreeMap;
use std::sync::Arc;

/// The largest magnitude a restored position, velocity or scene parameter may have: MuJoCo's
/// own bound (`mjMAXVAL`), past which it declares a simulation unstable.
pub(crate) const MAX_STATE_VALUE: f64 = 1e10;

/// An episode state that restores a scene exactly: joint positions and velocities plus the
/// randomised scene quantities under the reference `get_env_state` keys (for door:
/// `door_body_pos`; hammer: `board_pos`; pen: `desired_orien`; relocate: `obj_pos`,
/// `target_pos`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvState {
    /// Joint positions.
    pub qpos: Vec<f64>,
    /// Joint velocities.
    pub qvel: Vec<f64>,
    /// MuJoCo's constraint-solver warm start. Not part of the reference state; with it a
    /// restored episode continues bit for bit, without it (None: zeros, as after a reset) it
    /// agrees to solver tolerance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qacc_warmstart: Option<Vec<f64>>,
    /// The action-noise stream's state, so a restored noisy episode draws the same noise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_state: Option<[u64; 4]>,
    /// The task's episode memory (the iron task's visited markers); empty for most tasks.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub task_memory: Vec<f64>,
    /// The task's scene quantities, by key.
    #[serde(flatten)]
    pub scene: BTreeMap<String, Vec<f64>>,
}

/// How a seeded reset draws the task's randomisation.
///
/// The default is dexforge's own stream, for every task: one generator across all tasks, the
/// batch rule (environment `i` of a reset with `s` is seeded `s + i`), and every seed that
/// datasets, demonstrations and evaluations recorded so far keep their episodes.
/// [`Seeding::Gymnasium`] is for like-for-like comparisons with gymnasium-robotics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Seeding {
    /// dexforge's stream ([`crate::rng::Rng`], xoshiro256**) through the task's `randomise`.
    #[default]
    Dexforge,
    /// As gymnasium-robotics 1.4.2 seeds `reset(seed=k)`: numpy's `default_rng(k)` stream
    /// ([`crate::rng::NumpyRng`]) through the reference `reset_model`'s draws, so the start
    /// equals the reference environment's. Only for tasks with such a reference (the four
    /// DAPG tasks); the action-noise stream is seeded as by [`Seeding::Dexforge`].
    Gymnasium,
}

/// Whether `task` can be reset with `seeding` (gymnasium seeding needs the task's hook).
/// `tasks_offering` lists the tasks that offer it, for the error: the registry that knows them is
/// above this file.
pub(crate) fn check_seeding(
    shared: &Shared,
    seeding: Seeding,
    tasks_offering: impl FnOnce() -> Vec<&'static str>,
) -> Result<(), EnvError> {
    let offered = match seeding {
        Seeding::Dexforge => true,
        Seeding::Gymnasium => shared
            .task
            .randomise_gymnasium(&mut crate::rng::NumpyRng::new(0))
            .is_some(),
    };
    if offered {
        Ok(())
    } else {
        Err(EnvError::NoGymnasiumSeeding {
            task: shared.spec().name,
            offered: tasks_offering(),
        })
    }
}

/// Everything that is the same for all environments of one task.
pub(crate) struct Shared {
    pub entry: &'static TaskEntry,
    pub task: Box<dyn TaskLogic>,
    pub model: Arc<MjModel>,
    /// Resolved state-key targets: (kind, index).
    pub targets: Vec<(Target, usize)>,
    pub ctrl_mid: Vec<f64>,
    pub ctrl_half: Vec<f64>,
}

impl Shared {
    /// Compiles the scene of a registered task and binds its logic.
    pub fn of(entry: &'static TaskEntry) -> Result<Self, EnvError> {
        let model = Arc::new((entry.scene)()?.compile()?);
        let task = (entry.bind)(&model)?;
        Shared::new(entry, task, model)
    }

    fn new(
        entry: &'static TaskEntry,
        task: Box<dyn TaskLogic>,
        model: Arc<MjModel>,
    ) -> Result<Self, EnvError> {
        let mut targets = Vec::new();
        for k in task.state_keys() {
            let (ty, name) = match k.target {
                Target::BodyPos(n) | Target::BodyQuat(n) => (MjtObjBase::mjOBJ_BODY, n),
                Target::SitePos(n) => (MjtObjBase::mjOBJ_SITE, n),
            };
            targets.push((k.target, crate::task::id(&model, ty, name)?));
        }
        let range = model.actuator_ctrlrange();
        let ctrl_mid = range.iter().map(|r| 0.5 * (r[0] + r[1])).collect();
        let ctrl_half = range.iter().map(|r| 0.5 * (r[1] - r[0])).collect();
        let spec = &entry.spec;
        let nu = model.ffi().nu as usize;
        if !task.custom_actions() && nu != spec.action_dim {
            return Err(EnvError::Count {
                user: format!("task '{}'", spec.name),
                what: "actuators",
                expected: spec.action_dim,
                found: nu,
            });
        }
        Ok(Shared {
            entry,
            task,
            model,
            targets,
            ctrl_mid,
            ctrl_half,
        })
    }

    /// The task's numbers.
    pub fn spec(&self) -> &'static TaskSpec {
        &self.entry.spec
    }

    /// The reference values of the state keys (what the compiled model holds).
    pub fn default_params(&self) -> Vec<Vec<f64>> {
        self.targets
            .iter()
            .map(|(t, i)| match t {
                Target::BodyPos(_) => self.model.body_pos()[*i].to_vec(),
                Target::BodyQuat(_) => self.model.body_quat()[*i].to_vec(),
                Target::SitePos(_) => self.model.site_pos()[*i].to_vec(),
            })
            .collect()
    }

    /// A physics copy of the shared model.
    pub fn physics_copy(&self) -> MjModel {
        (*self.model).clone()
    }

    pub fn state_keys(&self) -> &'static [StateKey] {
        self.task.state_keys()
    }
}

/// Warnings that mean the simulation became unstable.
const INSTABILITY: [mjtWarning; 3] = [
    mjtWarning::mjWARN_BADQACC,
    mjtWarning::mjWARN_BADQVEL,
    mjtWarning::mjWARN_BADQPOS,
];

/// One environment's simulation and episode bookkeeping.
pub(crate) struct Slot {
    pub data: Data,
    pub params: Vec<Vec<f64>>,
    pub steps: usize,
    pub goal_steps: usize,
    pub diverged: Option<String>,
    /// Why the task's controller aborted the episode, if it did.
    pub aborted: Option<String>,
    /// Episode length for truncation (the spec's horizon unless overridden).
    pub horizon: usize,
    /// Which reward steps return.
    pub reward: RewardKind,
    /// The last finite observation, returned again after a divergence.
    pub obs: Vec<f64>,
    /// Standard deviation of Gaussian noise added to normalised actions (0: none).
    pub noise_sigma: f64,
    /// The noise stream, reseeded from the episode seed at every seeded reset.
    pub noise: Rng,
    /// The task's per-episode memory (see [`TaskLogic::conditions`]).
    pub memory: Vec<f64>,
    /// How seeded resets draw the task's randomisation.
    pub seeding: Seeding,
    /// The last action as applied: after noise and clipping, in normalised units.
    pub applied: Vec<f64>,
    /// Round each applied action to float32 (see `Env::set_f32_actions`).
    pub f32_actions: bool,
}

/// What one control step produced.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// The per-step goal.
    pub goal_achieved: bool,
    /// Its sub-conditions.
    pub conditions: Vec<Condition>,
    /// The step's reward (the task's reward hook; by default the sparse 10 / -0.1).
    pub reward: f64,
    /// The episode ended early: the simulation diverged (see `divergence`) or the task's
    /// controller aborted it (see `abort`).
    pub terminated: bool,
    /// The episode reached the task horizon.
    pub truncated: bool,
    /// Why the simulation was declared diverged, if it was.
    pub divergence: Option<String>,
    /// Why the task's controller aborted the episode, if it did.
    pub abort: Option<String>,
    /// Control steps taken in this episode.
    pub steps: usize,
    /// Steps on which the goal held.
    pub goal_steps: usize,
    /// Episode success by the task's rule (meaningful at any step; final at the end).
    pub success: bool,
}

impl Slot {
    pub fn new(shared: &Shared) -> Self {
        let spec = shared.spec();
        Slot {
            data: MjData::new(shared.model.clone()),
            params: shared.default_params(),
            steps: 0,
            goal_steps: 0,
            diverged: None,
            aborted: None,
            horizon: spec.horizon,
            reward: RewardKind::default(),
            obs: vec![0.0; spec.obs_dim],
            noise_sigma: spec.action_noise,
            noise: Rng::new(0),
            memory: Vec::new(),
            seeding: Seeding::default(),
            applied: vec![0.0; spec.action_dim],
            f32_actions: false,
        }
    }

    /// Starts an episode from `seed`: the task's randomisation drawn from the seed's stream
    /// (by [`Slot::seeding`]), the action noise reseeded from a stream of its own.
    pub fn reset_seeded(&mut self, shared: &Shared, physics: &mut MjModel, seed: u64) {
        let mut rng = Rng::new(seed);
        let gymnasium = match self.seeding {
            Seeding::Dexforge => None,
            Seeding::Gymnasium => shared
                .task
                .randomise_gymnasium(&mut crate::rng::NumpyRng::new(seed)),
        };
        // `check_seeding` let only tasks with the hook choose gymnasium seeding.
        let params = gymnasium.unwrap_or_else(|| shared.task.randomise(&mut rng));
        self.noise = Rng::new(noise_seed(seed));
        self.reset(shared, physics, params, &mut rng);
    }

    /// Writes this slot's scene parameters into a physics copy.
    fn apply(&self, shared: &Shared, physics: &mut MjModel) {
        // SAFETY: `physics` is owned by the caller and borrowed mutably here, so no other
        // reference into it exists; the indices come from name lookups on an identical model.
        let m = unsafe { physics.ffi_mut() };
        for ((t, i), v) in shared.targets.iter().zip(&self.params) {
            let (ptr, n) = match t {
                Target::BodyPos(_) => (m.body_pos, 3),
                Target::BodyQuat(_) => (m.body_quat, 4),
                Target::SitePos(_) => (m.site_pos, 3),
            };
            for (k, x) in v.iter().take(n).enumerate() {
                unsafe { *ptr.add(i * n + k) = *x };
            }
        }
    }

    fn warnings(&self) -> i64 {
        let w = self.data.warning();
        INSTABILITY
            .iter()
            .map(|k| w[*k as usize].number as i64)
            .sum()
    }

    /// Resets to the model's initial pose with these scene parameters.
    fn reset(
        &mut self,
        shared: &Shared,
        physics: &mut MjModel,
        params: Vec<Vec<f64>>,
        rng: &mut Rng,
    ) {
        self.params = params;
        self.apply(shared, physics);
        // SAFETY: the data was made for a model of identical layout; both pointers are live.
        unsafe { mj_resetData(physics.ffi(), self.data.ffi_mut()) };
        shared
            .task
            .initial_qpos(rng, &self.params, self.data.qpos_mut());
        unsafe { mj_forward(physics.ffi(), self.data.ffi_mut()) };
        self.restart();
        self.memory.clear();
        self.observe(shared);
    }

    /// Zeroes the episode counters and end flags.
    fn restart(&mut self) {
        self.steps = 0;
        self.goal_steps = 0;
        self.diverged = None;
        self.aborted = None;
    }

    /// The episode state (see [`EnvState`]).
    pub fn get_state(&self, shared: &Shared) -> EnvState {
        let scene = shared
            .state_keys()
            .iter()
            .zip(&self.params)
            .map(|(k, v)| (k.key.to_string(), v.clone()))
            .collect();
        EnvState {
            qpos: self.data.qpos().to_vec(),
            qvel: self.data.qvel().to_vec(),
            qacc_warmstart: Some(self.data.qacc_warmstart().to_vec()),
            noise_state: (self.noise_sigma > 0.0).then(|| self.noise.state()),
            task_memory: self.memory.clone(),
            scene,
        }
    }

    /// Restores an episode state, after checking it fits the task (sizes, finite values no
    /// larger than [`MAX_STATE_VALUE`], the task's memory, a live noise state); the episode counters
    /// restart. `env` names the environment of a batch in errors.
    pub fn set_state(
        &mut self,
        shared: &Shared,
        physics: &mut MjModel,
        state: &EnvState,
        env: Option<usize>,
    ) -> Result<(), EnvError> {
        let (nq, nv) = (self.data.qpos().len(), self.data.qvel().len());
        let task = shared.spec().name;
        let bad = |problem| EnvError::BadState { task, env, problem };
        if state.qpos.len() != nq || state.qvel.len() != nv {
            return Err(bad(StateProblem::Sizes {
                qpos: state.qpos.len(),
                qvel: state.qvel.len(),
                nq,
                nv,
            }));
        }
        let mut params = Vec::new();
        for k in shared.state_keys() {
            let v = state
                .scene
                .get(k.key)
                .ok_or_else(|| bad(StateProblem::MissingKey { key: k.key }))?;
            if v.len() != k.target.len() {
                return Err(bad(StateProblem::Len {
                    key: k.key,
                    got: v.len(),
                    expected: k.target.len(),
                }));
            }
            params.push(v.clone());
        }
        let warm = match &state.qacc_warmstart {
            Some(w) if w.len() != nv => {
                return Err(bad(StateProblem::Len {
                    key: "qacc_warmstart",
                    got: w.len(),
                    expected: nv,
                }));
            }
            Some(w) => w.clone(),
            None => vec![0.0; nv],
        };
        let all = state
            .qpos
            .iter()
            .chain(&state.qvel)
            .chain(&warm)
            .chain(params.iter().flatten());
        if let Some(i) = all.clone().position(|x| !x.is_finite()) {
            return Err(bad(StateProblem::NotFinite { index: i }));
        }
        // Positions, velocities and scene parameters beyond this are not a scene any task
        // builds; the observations they give are as meaningless as NaN.
        let sized = state
            .qpos
            .iter()
            .chain(&state.qvel)
            .chain(params.iter().flatten());
        if let Some((i, x)) = sized.enumerate().find(|(_, x)| x.abs() > MAX_STATE_VALUE) {
            return Err(bad(StateProblem::Beyond {
                index: i,
                value: *x,
                limit: MAX_STATE_VALUE,
            }));
        }
        let mut memory = Vec::new();
        shared.task.conditions(&self.data, &mut memory);
        let m = &state.task_memory;
        let finite = m.iter().all(|x| x.is_finite());
        if (!m.is_empty() && m.len() != memory.len()) || !finite {
            return Err(bad(StateProblem::Memory {
                got: m.len(),
                finite,
                expected: memory.len(),
            }));
        }
        if state.noise_state == Some([0; 4]) {
            return Err(bad(StateProblem::NoiseStateZero));
        }
        self.params = params;
        self.apply(shared, physics);
        self.data.qpos_mut().copy_from_slice(&state.qpos);
        self.data.qvel_mut().copy_from_slice(&state.qvel);
        self.data.qacc_warmstart_mut().copy_from_slice(&warm);
        // SAFETY: the data was made for a model of identical layout; both pointers are live.
        unsafe { mj_forward(physics.ffi(), self.data.ffi_mut()) };
        self.restart();
        self.observe(shared);
        self.memory = state.task_memory.clone();
        if let Some(n) = state.noise_state {
            self.noise = Rng::from_state(n);
        }
        Ok(())
    }

    /// Recomputes everything derived from the state (kinematics, contacts, sensors), with
    /// this slot's scene parameters, and the observation.
    pub fn forward(&mut self, shared: &Shared, physics: &mut MjModel) {
        self.apply(shared, physics);
        unsafe { mj_forward(physics.ffi(), self.data.ffi_mut()) };
        self.observe(shared);
    }

    /// The task's sub-conditions on the current state (updates the episode memory).
    pub fn conditions(&mut self, shared: &Shared) -> Vec<Condition> {
        shared.task.conditions(&self.data, &mut self.memory)
    }

    fn observe(&mut self, shared: &Shared) {
        let mut obs = vec![0.0; self.obs.len()];
        shared.task.observe(&self.data, &mut obs);
        if obs.iter().all(|x| x.is_finite()) {
            self.obs = obs;
        } else if self.diverged.is_none() {
            self.diverged = Some(format!(
                "non-finite observation at control step {}",
                self.steps
            ));
        }
    }

    /// The step outputs of a slot that was not stepped: its current state.
    pub fn idle_info(&self, shared: &Shared) -> StepInfo {
        StepInfo {
            goal_achieved: false,
            conditions: Vec::new(),
            reward: 0.0,
            terminated: self.diverged.is_some() || self.aborted.is_some(),
            truncated: false,
            divergence: self.diverged.clone(),
            abort: self.aborted.clone(),
            steps: self.steps,
            goal_steps: self.goal_steps,
            success: shared.spec().episode_success(self.goal_steps),
        }
    }

    /// The step outputs of the state as it is, without stepping (after a reset: the
    /// conditions at reset). The conditions are evaluated on a copy of the task's memory, so
    /// the episode goes on as if they had not been.
    pub fn info_now(&self, shared: &Shared) -> StepInfo {
        let mut info = self.idle_info(shared);
        if self.diverged.is_none() {
            let mut memory = self.memory.clone();
            info.conditions = shared.task.conditions(&self.data, &mut memory);
            info.goal_achieved =
                !info.conditions.is_empty() && info.conditions.iter().all(|c| c.holds);
        }
        info
    }

    /// One control step with an action already checked by [`check_action`].
    pub fn step(&mut self, shared: &Shared, physics: &mut MjModel, action: &[f64]) -> StepInfo {
        let spec = shared.spec();
        let sigma = self.noise_sigma;
        let custom = shared.task.custom_actions();
        for (i, a) in action.iter().enumerate() {
            let a = if sigma > 0.0 {
                a + sigma * self.noise.normal()
            } else {
                *a
            };
            let a = if custom { a } else { a.clamp(-1.0, 1.0) };
            // A float32 value stays one through the clamp: replaying it changes nothing.
            self.applied[i] = if self.f32_actions && (a as f32).is_finite() {
                a as f32 as f64
            } else {
                a
            };
        }
        if custom {
            shared.task.write_ctrl(&self.applied, &mut self.data);
        } else {
            let ctrl = self.data.ctrl_mut();
            for (i, a) in self.applied.iter().enumerate() {
                ctrl[i] = shared.ctrl_mid[i] + a * shared.ctrl_half[i];
            }
        }
        self.apply(shared, physics);
        let before = self.warnings();
        for _ in 0..spec.frame_skip {
            unsafe { mj_step(physics.ffi(), self.data.ffi_mut()) };
        }
        self.steps += 1;
        if self.diverged.is_none() {
            let finite = self
                .data
                .qpos()
                .iter()
                .chain(self.data.qvel())
                .all(|x| x.is_finite());
            if self.warnings() > before || !finite {
                let dof = self
                    .data
                    .warning()
                    .iter()
                    .find(|w| w.number > 0)
                    .map(|w| w.lastinfo)
                    .unwrap_or(-1);
                self.diverged = Some(format!(
                    "simulation unstable at control step {} (MuJoCo reported a bad qpos/qvel/qacc, dof {dof})",
                    self.steps
                ));
            }
        }
        let conditions = if self.diverged.is_some() {
            Vec::new()
        } else {
            shared.task.conditions(&self.data, &mut self.memory)
        };
        let goal = !conditions.is_empty() && conditions.iter().all(|c| c.holds);
        if self.diverged.is_none() {
            self.observe(shared);
            if self.aborted.is_none() {
                self.aborted = shared.task.abort(&self.data, &mut self.memory);
            }
        }
        if goal {
            self.goal_steps += 1;
        }
        let context = RewardContext {
            data: &self.data,
            obs: &self.obs,
            conditions: &conditions,
            goal,
        };
        let reward = match self.reward {
            RewardKind::Sparse => context.sparse(),
            RewardKind::Dense => shared.task.dense_reward(&context),
        };
        StepInfo {
            goal_achieved: goal,
            reward,
            conditions,
            terminated: self.diverged.is_some() || self.aborted.is_some(),
            truncated: self.steps >= self.horizon,
            divergence: self.diverged.clone(),
            abort: self.aborted.clone(),
            steps: self.steps,
            goal_steps: self.goal_steps,
            success: spec.episode_success(self.goal_steps),
        }
    }
}

/// The noise stream's seed for an episode seed (a stream separate from the reset's).
fn noise_seed(seed: u64) -> u64 {
    Rng::derive(seed, 0x6e6f_6973_65)
}

/// The action rule of every task: `action_dim` values, all finite.
pub(crate) fn check_action(spec: &TaskSpec, action: &[f64], at: ActionAt) -> Result<(), EnvError> {
    if action.len() != spec.action_dim {
        return Err(EnvError::ActionLen {
            task: spec.name,
            at,
            got: action.len(),
            expected: spec.action_dim,
        });
    }
    if let Some(index) = action.iter().position(|a| !a.is_finite()) {
        return Err(EnvError::ActionNotFinite {
            task: spec.name,
            at,
            index,
            value: action[index],
        });
    }
    Ok(())
}

/// The action noise rule: a finite standard deviation >= 0 (0 turns the noise off).
pub(crate) fn check_noise(sigma: f64) -> Result<(), EnvError> {
    if sigma.is_finite() && sigma >= 0.0 {
        Ok(())
    } else {
        Err(EnvError::BadSetting {
            setting: "action noise",
            must: "a finite sigma >= 0",
            got: sigma.to_string(),
        })
    }
}

/// The episode length rule: at least one control step.
pub(crate) fn check_horizon(horizon: usize) -> Result<(), EnvError> {
    if horizon == 0 {
        Err(EnvError::BadSetting {
            setting: "the horizon",
            must: "at least 1 step",
            got: horizon.to_string(),
        })
    } else {
        Ok(())
    }
}
