//! The stepping core shared by [`crate::Env`] and [`crate::Batch`].
//!
//! Resets randomise model quantities (a door's position, a pen target's orientation), as the
//! reference environments do. So that many environments can share one compiled model, those
//! quantities live with each environment ([`Slot::params`]) and are written into a *physics
//! copy* of the model right before that environment is stepped. Each thread owns one physics
//! copy; the shared model (which every `MjData` points to, and rendering reads) is never
//! modified.

use crate::EnvError;
use crate::task::{Condition, Data, StateKey, Target, TaskLogic};
use dexforge_mjcf::mujoco_rs::mujoco_c::{mj_forward, mj_resetData, mj_step, mjtWarning};
use dexforge_mjcf::mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use std::sync::Arc;

/// Everything that is the same for all environments of one task.
pub(crate) struct Shared {
    pub task: Box<dyn TaskLogic>,
    pub model: Arc<MjModel>,
    /// Resolved state-key targets: (kind, index).
    pub targets: Vec<(Target, usize)>,
    pub ctrl_mid: Vec<f64>,
    pub ctrl_half: Vec<f64>,
}

impl Shared {
    pub fn new(task: Box<dyn TaskLogic>, model: Arc<MjModel>) -> Result<Self, EnvError> {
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
        let spec = task.spec();
        let nu = model.ffi().nu as usize;
        let writes_ctrl =
            task.write_ctrl(&vec![0.0; spec.action_dim], &mut MjData::new(model.clone()));
        if nu != spec.action_dim && !writes_ctrl {
            return Err(EnvError::Model(format!(
                "{}: the scene has {nu} actuators, the task expects {}",
                spec.name, spec.action_dim
            )));
        }
        Ok(Shared {
            task,
            model,
            targets,
            ctrl_mid,
            ctrl_half,
        })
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
    /// The last finite observation, returned again after a divergence.
    pub obs: Vec<f64>,
    /// Standard deviation of Gaussian noise added to normalised actions (0: none).
    pub noise_sigma: f64,
    /// The noise stream, reseeded from the episode seed at every seeded reset.
    pub noise: crate::rng::Rng,
    /// The task's per-episode memory (see [`TaskLogic::conditions`]).
    pub memory: Vec<f64>,
    /// The last action as applied: after noise and clipping, in normalised units.
    pub applied: Vec<f64>,
    /// Why the task's safety check ended the episode, if it did.
    pub aborted: Option<String>,
}

/// What one control step produced.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// The per-step goal.
    pub goal_achieved: bool,
    /// Its sub-conditions.
    pub conditions: Vec<Condition>,
    /// The episode ended early: the simulation diverged (see `divergence`).
    pub terminated: bool,
    /// The episode reached the task horizon.
    pub truncated: bool,
    /// Why the simulation was declared diverged, if it was.
    pub divergence: Option<String>,
    /// Why a task's safety check aborted the episode, if it did (the episode is terminated).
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
        Slot {
            data: MjData::new(shared.model.clone()),
            params: shared.default_params(),
            steps: 0,
            goal_steps: 0,
            diverged: None,
            obs: vec![0.0; shared.task.spec().obs_dim],
            noise_sigma: shared.task.spec().action_noise,
            noise: crate::rng::Rng::new(0),
            memory: Vec::new(),
            applied: vec![0.0; shared.task.spec().action_dim],
            aborted: None,
        }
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
    pub fn reset(
        &mut self,
        shared: &Shared,
        physics: &mut MjModel,
        params: Vec<Vec<f64>>,
        rng: &mut crate::rng::Rng,
    ) {
        self.params = params;
        self.apply(shared, physics);
        // SAFETY: the data was made for a model of identical layout; both pointers are live.
        unsafe { mj_resetData(physics.ffi(), self.data.ffi_mut()) };
        shared
            .task
            .initial_qpos(rng, &self.params, self.data.qpos_mut());
        unsafe { mj_forward(physics.ffi(), self.data.ffi_mut()) };
        self.steps = 0;
        self.goal_steps = 0;
        self.diverged = None;
        self.aborted = None;
        self.memory.clear();
        self.observe(shared);
    }

    /// Sets qpos, qvel and scene parameters (an episode state), then recomputes kinematics.
    pub fn set_state(
        &mut self,
        shared: &Shared,
        physics: &mut MjModel,
        qpos: &[f64],
        qvel: &[f64],
        warmstart: &[f64],
        params: Vec<Vec<f64>>,
    ) {
        self.params = params;
        self.apply(shared, physics);
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.qacc_warmstart_mut().copy_from_slice(warmstart);
        self.memory.clear();
        unsafe { mj_forward(physics.ffi(), self.data.ffi_mut()) };
        self.diverged = None;
        self.aborted = None;
        self.observe(shared);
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
        let spec = shared.task.spec();
        StepInfo {
            goal_achieved: false,
            conditions: Vec::new(),
            terminated: self.diverged.is_some() || self.aborted.is_some(),
            truncated: false,
            divergence: self.diverged.clone(),
            abort: self.aborted.clone(),
            steps: self.steps,
            goal_steps: self.goal_steps,
            success: spec.episode_success(self.goal_steps),
        }
    }

    /// One control step with a normalised action already checked for length and NaN.
    pub fn step(&mut self, shared: &Shared, physics: &mut MjModel, action: &[f64]) -> StepInfo {
        let spec = shared.task.spec();
        {
            let sigma = self.noise_sigma;
            let noise = &mut self.noise;
            for (i, a) in action.iter().enumerate() {
                self.applied[i] = if sigma > 0.0 {
                    a + sigma * noise.normal()
                } else {
                    *a
                };
            }
            if !shared.task.write_ctrl(&self.applied, &mut self.data) {
                let ctrl = self.data.ctrl_mut();
                for (i, a) in self.applied.iter_mut().enumerate() {
                    *a = a.clamp(-1.0, 1.0);
                    ctrl[i] = shared.ctrl_mid[i] + *a * shared.ctrl_half[i];
                }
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
        if self.diverged.is_none() && self.aborted.is_none() {
            self.aborted = shared.task.abort(&self.data, &mut self.memory);
        }
        let conditions = if self.diverged.is_some() {
            Vec::new()
        } else {
            shared.task.conditions(&self.data, &mut self.memory)
        };
        let goal = !conditions.is_empty() && conditions.iter().all(|c| c.holds);
        if self.diverged.is_none() {
            self.observe(shared);
        }
        if goal {
            self.goal_steps += 1;
        }
        StepInfo {
            goal_achieved: goal,
            conditions,
            terminated: self.diverged.is_some() || self.aborted.is_some(),
            truncated: self.steps >= spec.horizon,
            divergence: self.diverged.clone(),
            abort: self.aborted.clone(),
            steps: self.steps,
            goal_steps: self.goal_steps,
            success: spec.episode_success(self.goal_steps),
        }
    }
}
