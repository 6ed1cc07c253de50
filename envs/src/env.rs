//! [`Env`]: one environment of a task, with a Gymnasium-like surface (reset, step, state,
//! render). The episode logic itself is the shared core in [`crate::episode`].

use crate::EnvError;
use crate::episode::{ActionAt, Shared, Slot, StepInfo, check_action, check_horizon, check_noise};
use crate::render::{Image, RenderOptions, Renderer};
use crate::task::TaskSpec;
use dexforge_mjcf::mujoco_rs::prelude::MjModel;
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
        let shared = Arc::new(Shared::of(crate::registry::get(name)?)?);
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

    /// Starts an episode: the task's randomisation drawn from `seed`, joints at rest, the
    /// action noise reseeded.
    pub fn reset(&mut self, seed: u64) -> &[f64] {
        self.slot
            .reset_seeded(&self.shared, &mut self.physics, seed);
        &self.slot.obs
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

    /// Truncates episodes after `horizon` control steps instead of the spec's horizon.
    pub fn set_horizon(&mut self, horizon: usize) -> Result<(), EnvError> {
        check_horizon(horizon)?;
        self.slot.horizon = horizon;
        Ok(())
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
        check_action(self.spec(), action, ActionAt::One)?;
        let info = self.slot.step(&self.shared, &mut self.physics, action);
        Ok(Step {
            obs: self.slot.obs.clone(),
            reward: info.reward,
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
        let lambda2 = 1e-4;
        let mut err = f64::MAX;
        for _ in 0..300 {
            self.slot.forward(&self.shared, &mut self.physics);
            let p = self.slot.data.site_xpos()[site];
            let e = [target[0] - p[0], target[1] - p[1], target[2] - p[2]];
            err = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            if err < 1e-5 {
                break;
            }
            let (jacp, _) = self.slot.data.jac_site(true, false, site);
            // J is 3 x k over the chosen dofs; dq = J^T (J J^T + lambda^2 I)^-1 e.
            let col = |r: usize, d: usize| jacp[r * nv + d];
            let mut a = [[0.0; 3]; 3];
            for (r, row) in a.iter_mut().enumerate() {
                for (c, x) in row.iter_mut().enumerate() {
                    *x = dofs
                        .iter()
                        .map(|&(_, d, _)| col(r, d) * col(c, d))
                        .sum::<f64>();
                }
                row[r] += lambda2;
            }
            let y = solve3(a, e);
            let q = self.slot.data.qpos_mut();
            for &(qa, d, range) in &dofs {
                let dq: f64 = (0..3).map(|r| col(r, d) * y[r]).sum();
                q[qa] = (q[qa] + dq.clamp(-0.05, 0.05)).clamp(range[0], range[1]);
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
        crate::render::render_with(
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

/// Solves a symmetric positive definite 3x3 system by Cramer's rule.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    std::array::from_fn(|k| {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        det(m) / d
    })
}
