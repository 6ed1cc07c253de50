//! [`Env`]: one environment of a task, with a Gymnasium-like surface (reset, step, state,
//! render).

use crate::EnvError;
use crate::render::{Image, RenderOptions, Renderer};
use crate::rng::Rng;
use crate::sim::{Shared, Slot, StepInfo};
use crate::task::TaskSpec;
use dexforge_mjcf::mujoco_rs::prelude::MjModel;
use std::collections::BTreeMap;
use std::sync::Arc;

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

/// The result of one control step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The observation after the step (never NaN: after a divergence, the last finite one).
    pub obs: Vec<f64>,
    /// Sparse reward of the reference tasks: 10 when the goal holds, else -0.1.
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
    /// An environment of the task `name` (see [`crate::task_names`]).
    pub fn new(name: &str) -> Result<Self, EnvError> {
        Self::from_shared(Arc::new(crate::shared(name)?))
    }

    pub(crate) fn from_shared(shared: Arc<Shared>) -> Result<Self, EnvError> {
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
        self.shared.task.spec()
    }

    /// The compiled model (shared, never modified by resets).
    pub fn model(&self) -> &MjModel {
        &self.shared.model
    }

    /// The simulation data.
    pub fn data(&self) -> &crate::task::Data {
        &self.slot.data
    }

    /// Starts an episode: the reference randomisation drawn from `seed`, joints at rest.
    pub fn reset(&mut self, seed: u64) -> &[f64] {
        let mut rng = Rng::new(seed);
        let params = self.shared.task.randomise(&mut rng);
        self.slot.noise = Rng::new(noise_seed(seed));
        self.slot
            .reset(&self.shared, &mut self.physics, params, &mut rng);
        &self.slot.obs
    }

    /// Adds Gaussian noise of standard deviation `sigma` (normalised units) to every action
    /// before clipping; the noise stream is seeded by each [`Env::reset`]. 0 turns it off.
    pub fn set_action_noise(&mut self, sigma: f64) -> Result<(), EnvError> {
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(EnvError::BadAction(format!(
                "action noise must be a finite sigma >= 0, got {sigma}"
            )));
        }
        self.slot.noise_sigma = sigma;
        Ok(())
    }

    /// The action noise standard deviation.
    pub fn action_noise(&self) -> f64 {
        self.slot.noise_sigma
    }

    /// The current observation vector.
    pub fn observation(&self) -> &[f64] {
        &self.slot.obs
    }

    /// The proprioceptive part of the observation fed to visual policies.
    pub fn proprio(&self) -> &[f64] {
        &self.slot.obs[..self.spec().proprio_dim]
    }

    /// One control step. `action` is in [-1, 1] per actuator (values outside are clipped);
    /// ctrl = mid + action * half_range; the physics advances `frame_skip` steps.
    pub fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        check_action(self.spec(), action, None)?;
        let info = self.slot.step(&self.shared, &mut self.physics, action);
        Ok(Step {
            obs: self.slot.obs.clone(),
            reward: if info.goal_achieved { 10.0 } else { -0.1 },
            info,
        })
    }

    /// The last action as applied by [`Env::step`]: after the action noise and clipping to
    /// [-1, 1]. Replaying these actions with the noise off reproduces the episode.
    pub fn last_action(&self) -> &[f64] {
        &self.slot.applied
    }

    /// The episode state (see [`EnvState`]).
    pub fn get_state(&self) -> EnvState {
        let scene = self
            .shared
            .state_keys()
            .iter()
            .zip(&self.slot.params)
            .map(|(k, v)| (k.key.to_string(), v.clone()))
            .collect();
        EnvState {
            qpos: self.slot.data.qpos().to_vec(),
            qvel: self.slot.data.qvel().to_vec(),
            qacc_warmstart: Some(self.slot.data.qacc_warmstart().to_vec()),
            noise_state: (self.slot.noise_sigma > 0.0).then(|| self.slot.noise.state()),
            task_memory: self.slot.memory.clone(),

            scene,
        }
    }

    /// Restores an episode state; the episode counters restart.
    pub fn set_state(&mut self, state: &EnvState) -> Result<(), EnvError> {
        let (nq, nv) = (self.slot.data.qpos().len(), self.slot.data.qvel().len());
        let task = self.spec().name;
        let bad = |what: String| EnvError::BadState(format!("{task}: {what}"));
        if state.qpos.len() != nq || state.qvel.len() != nv {
            return Err(bad(format!(
                "qpos/qvel have {}/{} values, the scene needs {nq}/{nv}",
                state.qpos.len(),
                state.qvel.len()
            )));
        }
        let mut params = Vec::new();
        for k in self.shared.state_keys() {
            let v = state
                .scene
                .get(k.key)
                .ok_or_else(|| bad(format!("missing key '{}'", k.key)))?;
            if v.len() != k.target.len() {
                return Err(bad(format!(
                    "'{}' has {} values, expected {}",
                    k.key,
                    v.len(),
                    k.target.len()
                )));
            }
            params.push(v.clone());
        }
        let warm = match &state.qacc_warmstart {
            Some(w) if w.len() != nv => {
                return Err(bad(format!(
                    "qacc_warmstart has {} values, expected {nv}",
                    w.len()
                )));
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
            return Err(bad(format!("value {i} of the state is not finite")));
        }
        self.slot.set_state(
            &self.shared,
            &mut self.physics,
            &state.qpos,
            &state.qvel,
            &warm,
            params,
        );
        self.slot.steps = 0;
        self.slot.goal_steps = 0;
        self.slot.memory = state.task_memory.clone();

        if let Some(n) = state.noise_state {
            self.slot.noise = Rng::from_state(n);
        }
        Ok(())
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
        let cam = crate::render::camera_id(&self.shared, camera)?;
        let reuse = self
            .renderer
            .as_ref()
            .is_some_and(|r| r.fits(width, height, options));
        if !reuse {
            self.renderer = None; // release the old context first
            self.renderer = Some(Renderer::new(&self.shared.model, width, height, options)?);
        }
        let r = self.renderer.as_mut().expect("created above");
        r.render(&mut self.slot.data, cam)
    }
}

/// The noise stream's seed for an episode seed (a stream separate from the reset's).
pub(crate) fn noise_seed(seed: u64) -> u64 {
    Rng::derive(seed, 0x6e6f_6973_65)
}

/// Checks an action's length and values.
pub(crate) fn check_action(
    spec: &TaskSpec,
    action: &[f64],
    env: Option<usize>,
) -> Result<(), EnvError> {
    // Built only on error: batches check every environment's action on every step.
    let at = || env.map(|i| format!(" (env {i})")).unwrap_or_default();
    if action.len() != spec.action_dim {
        return Err(EnvError::BadAction(format!(
            "{}{}: action has {} values, the task has {} actuators",
            spec.name,
            at(),
            action.len(),
            spec.action_dim
        )));
    }
    if let Some(i) = action.iter().position(|a| a.is_nan()) {
        return Err(EnvError::BadAction(format!(
            "{}{}: action value {i} is NaN",
            spec.name,
            at()
        )));
    }
    Ok(())
}
