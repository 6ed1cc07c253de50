//! One evaluation: the spec's rollouts of a policy run together in one [`Batch`]. Per control
//! step, the frames of every environment still running are rendered and encoded as one batch,
//! then the policy acts on the batch.

use dexforge_envs::Batch;
use dexforge_envs::render::Renderer;
use serde::{Deserialize, Serialize};

use crate::EvalError;
use crate::demos::state_part;
use crate::features::{FeatureSource, render_options};
use crate::spec::{EvalSpec, RenderSpec};

/// The outcome of one evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Per rollout, whether its episode met the task's success rule.
    pub success: Vec<bool>,
    /// Per rollout, the control steps it ran (an episode stops at its success step).
    pub steps: Vec<usize>,
}

impl Outcome {
    /// Successful rollouts.
    pub fn successes(&self) -> usize {
        self.success.iter().filter(|&&s| s).count()
    }

    /// Successes per rollout.
    pub fn success_rate(&self) -> f64 {
        self.successes() as f64 / self.success.len().max(1) as f64
    }
}

/// A batch of `spec.rollouts` environments of `task` with the spec's horizon and noise, and
/// the renderer its frames are drawn with.
pub struct Rollouts {
    batch: Batch,
    renderer: Option<Renderer>,
}

impl Rollouts {
    /// The environments of `task` for the spec's evaluations.
    pub fn new(spec: &EvalSpec, task: &str) -> Result<Rollouts, EvalError> {
        Rollouts::with(task, spec.rollouts, spec.horizon, spec.action_noise)
    }

    /// `n` environments of `task`, with a horizon and action noise other than the task's
    /// where given.
    pub fn with(
        task: &str,
        n: usize,
        horizon: Option<usize>,
        action_noise: Option<f64>,
    ) -> Result<Rollouts, EvalError> {
        let mut batch = Batch::new(task, n, None)?;
        if let Some(h) = horizon {
            batch.set_horizon(h)?;
        }
        if let Some(s) = action_noise {
            batch.set_action_noise(s)?;
        }
        Ok(Rollouts {
            batch,
            renderer: None,
        })
    }

    /// Runs every rollout of one evaluation, rollout `i` from the reset of seed
    /// `eval_seed + i`, features from `source` (frames from `view`, rendered as `render` says).
    /// `act(live, features, proprio)` gets the indices of the `k` rollouts still running and
    /// their features (`k x dim`) and proprioception (`k x proprio_dim`), row-major, and
    /// returns their actions (`k x action_dim`).
    pub fn run_with(
        &mut self,
        source: &FeatureSource,
        view: &str,
        render: &RenderSpec,
        eval_seed: u64,
        act: &mut dyn FnMut(&[usize], &[f32], &[f32]) -> Result<Vec<f32>, EvalError>,
    ) -> Result<Outcome, EvalError> {
        let b = &mut self.batch;
        let n = b.len();
        let spec = b.spec();
        let (p, a) = (spec.proprio_dim, spec.action_dim);
        b.reset(eval_seed);
        let mut active = vec![true; n];
        let mut out = Outcome {
            success: vec![false; n],
            steps: vec![0; n],
        };
        let mut actions = vec![0.0; n * a];
        let size = render.size;
        while active.iter().any(|&x| x) {
            let live: Vec<usize> = (0..n).filter(|&i| active[i]).collect();
            let mut rgb = Vec::new();
            let mut state = Vec::new();
            let mut proprio = Vec::with_capacity(live.len() * p);
            for &i in &live {
                let o = b.observation(i)?;
                proprio.extend(o[..p].iter().map(|&x| x as f32));
                state.extend_from_slice(state_part(source, o, p));
                if source.needs_frames() {
                    let img = b.render(
                        &mut self.renderer,
                        i,
                        view,
                        size,
                        size,
                        render_options(render),
                    )?;
                    rgb.extend_from_slice(&img.rgb);
                }
            }
            let k = live.len();
            let features = source.encode(&rgb, &state, k, size)?;
            let acts = act(&live, &features, &proprio)?;
            if acts.len() != k * a {
                return Err(EvalError::Invalid(format!(
                    "{}: the policy returned {} action values for {k} rollouts of {a} actuators",
                    spec.name,
                    acts.len()
                )));
            }
            for (row, &i) in acts.chunks(a).zip(&live) {
                for (dst, &x) in actions[i * a..(i + 1) * a].iter_mut().zip(row) {
                    *dst = x as f64;
                }
            }
            let step = b.step_masked(&actions, Some(&active))?;
            for &i in &live {
                let info = &step.info[i];
                out.steps[i] = info.steps;
                if info.success {
                    out.success[i] = true;
                }
                // Success by the task's rules cannot be taken back, so a rollout stops there.
                if info.success || info.terminated || info.truncated {
                    active[i] = false;
                }
            }
        }
        Ok(out)
    }
}
