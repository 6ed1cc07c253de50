//! [`Env`]: one environment of a task, with a Gymnasium-like surface (reset, step, state,
//! render). The episode logic itself is the shared core in [`crate::episode`].

use crate::EnvError;
use crate::episode::{
    ActionAt, Seeding, Shared, Slot, StepInfo, check_action, check_horizon, check_noise,
    check_seeding,
};
use crate::render::{Image, RenderOptions, Renderer};
use crate::task::{RewardKind, TaskSpec};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjvCamera};
use std::sync::Arc;

pub use crate::episode::EnvState;

/// The result of one control step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The observation after the step (never NaN: after a divergence, the last finite one).
    pub obs: Vec<f64>,
    /// The step's reward (the task's; for the reference tasks the sparse 10 / -0.1).
    pub reward: f64,
    /// Goal, sub-conditions, episode flags.
    pub info: StepInfo,
}

/// One environment.
///
/// ```no_run
/// let mut env = dexforge_envs::Env::new("door").unwrap();
/// let obs = env.reset(0).to_vec();
/// assert_eq!(obs.len(), 39);
/// let step = env.step(&vec![0.0; 28]).unwrap();
/// assert!(!step.info.terminated);
/// ```
pub struct Env {
    shared: Arc<Shared>,
    physics: MjModel,
    slot: Slot,
    renderer: Option<Renderer>,
}

impl Env {
    /// An environment of the registered task `name` (see [`crate::registry`]).
    pub fn new(name: &str) -> Result<Self, EnvError> {
        Self::from_entry(crate::registry::get(name)?)
    }

    /// An environment of a task entry that need not be registered (a task with other
    /// settings than its registered entry's).
    pub(crate) fn from_entry(entry: &'static crate::TaskEntry) -> Result<Self, EnvError> {
        let shared = Arc::new(Shared::of(entry)?);
        let physics = shared.physics_copy();
        let slot = Slot::new(&shared);
        let mut env = Env {
            shared,
            physics,
            slot,
            renderer: None,
        };
        env.reset(0);
        Ok(env)
    }

    /// The task's numbers.
    pub fn spec(&self) -> &'static TaskSpec {
        self.shared.spec()
    }

    /// The box each action dimension lies in (low, high): [-1, 1] for normalised actions, the
    /// physical bounds for a task with its own action interface.
    pub fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.shared.task.action_bounds(self.spec().action_dim)
    }

    /// The compiled model (shared, never modified by resets).
    pub fn model(&self) -> &MjModel {
        &self.shared.model
    }

    /// The simulation data.
    pub fn data(&self) -> &crate::task::Data {
        &self.slot.data
    }

    /// Seconds of simulated time per control step (timestep x frame skip).
    pub fn dt(&self) -> f64 {
        self.model().opt().timestep * self.spec().frame_skip as f64
    }

    /// Starts an episode: the task's randomisation drawn from `seed` (as [`Env::seeding`]
    /// says), joints at rest, the action noise reseeded.
    pub fn reset(&mut self, seed: u64) -> &[f64] {
        self.slot
            .reset_seeded(&self.shared, &mut self.physics, seed);
        &self.slot.obs
    }

    /// Chooses how later [`Env::reset`]s draw the task's randomisation from their seed:
    /// [`Seeding::Dexforge`] (the default) or [`Seeding::Gymnasium`], the start
    /// gymnasium-robotics' `reset(seed=k)` gives (tasks with that reference only; otherwise
    /// an [`EnvError::NoGymnasiumSeeding`] naming the tasks that offer it).
    ///
    /// ```no_run
    /// use dexforge_envs::{Env, Seeding};
    /// let mut door = Env::new("door").unwrap();
    /// door.set_seeding(Seeding::Gymnasium).unwrap();
    /// let obs = door.reset(7); // AdroitHandDoor-v1's reset(seed=7) observation
    /// # let _ = obs;
    /// ```
    pub fn set_seeding(&mut self, seeding: Seeding) -> Result<(), EnvError> {
        check_seeding(&self.shared, seeding, crate::reference::tasks)?;
        self.slot.seeding = seeding;
        Ok(())
    }

    /// How resets draw the task's randomisation (see [`Env::set_seeding`]).
    pub fn seeding(&self) -> Seeding {
        self.slot.seeding
    }

    /// Adds Gaussian noise of standard deviation `sigma` (normalised units) to every action
    /// before clipping; the noise stream is seeded by each [`Env::reset`]. 0 turns it off.
    /// The task's spec gives the default.
    pub fn set_action_noise(&mut self, sigma: f64) -> Result<(), EnvError> {
        check_noise(sigma)?;
        self.slot.noise_sigma = sigma;
        Ok(())
    }

    /// The action noise standard deviation.
    pub fn action_noise(&self) -> f64 {
        self.slot.noise_sigma
    }

    /// The control steps after which an episode is truncated (the spec's, unless set).
    pub fn horizon(&self) -> usize {
        self.slot.horizon
    }

    /// Truncates episodes after `horizon` control steps instead of the spec's horizon.
    pub fn set_horizon(&mut self, horizon: usize) -> Result<(), EnvError> {
        check_horizon(horizon)?;
        self.slot.horizon = horizon;
        Ok(())
    }

    /// Chooses the reward steps return (default [`RewardKind::Dense`], as gymnasium-robotics).
    pub fn set_reward(&mut self, kind: RewardKind) {
        self.slot.reward = kind;
    }

    /// The current observation vector.
    pub fn observation(&self) -> &[f64] {
        &self.slot.obs
    }

    /// The step outputs of the current state without stepping: after [`Env::reset`], the
    /// goal and each condition at reset, no goal step counted yet (the conditions' memory,
    /// for `held` and `once`, is left as it was).
    pub fn info(&self) -> StepInfo {
        self.slot.info_now(&self.shared)
    }

    /// The proprioceptive part of the observation fed to visual policies.
    pub fn proprio(&self) -> &[f64] {
        &self.slot.obs[..self.spec().proprio_dim]
    }

    /// One name per observation value, when the task names them
    /// ([`crate::task::TaskLogic::observation_names`]).
    pub fn observation_names(&self) -> Option<Vec<String>> {
        self.shared.task.observation_names(&self.shared.model)
    }

    /// Names of the proprioceptive values: the first `proprio_dim` observation names.
    pub fn proprio_names(&self) -> Option<Vec<String>> {
        let mut names = self.observation_names()?;
        names.truncate(self.spec().proprio_dim);
        Some(names)
    }

    /// One control step. `action` is in [-1, 1] per actuator (values outside are clipped);
    /// ctrl = mid + action * half_range; the physics advances `frame_skip` steps.
    pub fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        check_action(self.spec(), action, ActionAt::One)?;
        let info = self.slot.step(&self.shared, &mut self.physics, action);
        Ok(Step {
            obs: self.slot.obs.clone(),
            reward: info.reward,
            info,
        })
    }

    /// Rounds every action [`Env::step`] applies to float32, after the noise and clipping (off
    /// by default). A recording that stores its actions as float32 turns it on: the action
    /// stored is then exactly the action executed, and replaying it reproduces the episode
    /// bit for bit.
    pub fn set_f32_actions(&mut self, on: bool) {
        self.slot.f32_actions = on;
    }

    /// Whether applied actions are rounded to float32 (see [`Env::set_f32_actions`]).
    pub fn f32_actions(&self) -> bool {
        self.slot.f32_actions
    }

    /// The last action as applied by [`Env::step`]: after the action noise and clipping to
    /// [-1, 1]. Replaying these actions with the noise off reproduces the episode.
    pub fn last_action(&self) -> &[f64] {
        &self.slot.applied
    }

    /// The task's planning cost of the current state, the last step's action and `previous`
    /// (the action before it), as a sampling planner minimises it
    /// ([`crate::task::TaskLogic::planning_cost`]); `None` for a task without one.
    pub fn planning_cost(&self, previous: &[f64]) -> Option<f64> {
        self.shared.task.planning_cost(&crate::task::CostContext {
            data: &self.slot.data,
            memory: &self.slot.memory,
            action: &self.slot.applied,
            previous,
        })
    }

    /// The episode state (see [`EnvState`]).
    pub fn get_state(&self) -> EnvState {
        self.slot.get_state(&self.shared)
    }

    /// Restores an episode state; the episode counters restart.
    pub fn set_state(&mut self, state: &EnvState) -> Result<(), EnvError> {
        self.slot
            .set_state(&self.shared, &mut self.physics, state, None)
    }

    /// The task's sub-conditions on the current state, as a step would judge them (the
    /// episode memory, such as the iron's visited markers, is updated).
    pub fn evaluate(&mut self) -> Vec<crate::Condition> {
        self.slot.conditions(&self.shared)
    }

    /// Moves `joints` kinematically (within their ranges; no physics step) so that site `site`
    /// comes as close as it can to `target`, by damped least squares on the site's Jacobian.
    /// Velocities are zeroed. Returns the remaining distance. For scripted checks and
    /// reachability studies.
    pub fn reach(
        &mut self,
        site: &str,
        target: [f64; 3],
        joints: &[&str],
    ) -> Result<f64, EnvError> {
        use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;
        let model = &self.shared.model;
        let site = crate::task::id(model, O::mjOBJ_SITE, site)?;
        let mut dofs = Vec::new();
        for j in joints {
            let id = crate::task::id(model, O::mjOBJ_JOINT, j)?;
            let limited = model.jnt_limited()[id];
            let range = if limited {
                model.jnt_range()[id]
            } else {
                [f64::MIN, f64::MAX]
            };
            dofs.push((
                model.jnt_qposadr()[id] as usize,
                model.jnt_dofadr()[id] as usize,
                range,
            ));
        }
        let nv = self.slot.data.qvel().len();
        let dls = crate::math::DampedLeastSquares {
            lambda: 0.01,
            max_step: Some(0.05),
        };
        let mut err = f64::MAX;
        for _ in 0..300 {
            self.slot.forward(&self.shared, &mut self.physics);
            let e = crate::math::Vec3::from(target)
                - crate::math::Vec3::from(self.slot.data.site_xpos()[site]);
            err = e.norm();
            if err < 1e-5 {
                break;
            }
            let (jacp, _) = self.slot.data.jac_site(true, false, site);
            // MuJoCo's Jacobian is 3 x nv, row-major; keep the chosen dofs' columns.
            let j = crate::math::MatX::from_fn(3, dofs.len(), |r, c| jacp[r * nv + dofs[c].1]);
            let Some(dq) = dls.step(&j, &crate::math::VecX::from_column_slice(e.as_slice())) else {
                break;
            };
            let q = self.slot.data.qpos_mut();
            for (&(qa, _, range), dq) in dofs.iter().zip(dq.iter()) {
                q[qa] = (q[qa] + dq).clamp(range[0], range[1]);
            }
        }
        self.slot.data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
        self.slot.forward(&self.shared, &mut self.physics);
        Ok(err)
    }

    /// Renders the current state from a named camera, offscreen (EGL, headless).
    pub fn render(
        &mut self,
        camera: &str,
        width: usize,
        height: usize,
        options: RenderOptions,
    ) -> Result<Image, EnvError> {
        let camera = crate::render::named_camera(&self.shared, camera)?;
        self.render_from(camera, width, height, options)
    }

    /// Renders the current state from any MuJoCo camera: one of the model's cameras, or a free
    /// camera (`MjvCamera::new_free(env.model())`, then moved), as an interactive viewer orbits.
    pub fn render_from(
        &mut self,
        camera: MjvCamera,
        width: usize,
        height: usize,
        options: RenderOptions,
    ) -> Result<Image, EnvError> {
        crate::render::render_from(
            &mut self.renderer,
            &self.shared,
            &mut self.slot.data,
            camera,
            width,
            height,
            options,
        )
    }
}
