//! [`Evaluation`]: one evaluation of one run, as the log keeps it and the report reads it.

use crate::demos;
use crate::spec::RunKey;
use serde::{Deserialize, Serialize};

/// One evaluation of one run, as the log keeps it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// The task.
    pub task: String,
    /// The encoder's label.
    pub encoder: String,
    /// The camera view (`-` for the state encoder).
    pub view: String,
    /// The policy seed.
    pub seed: u64,
    /// Gradient steps taken before this evaluation.
    pub step: usize,
    /// Successful rollouts.
    pub successes: usize,
    /// Rollouts run.
    pub rollouts: usize,
    /// `successes / rollouts`.
    pub success_rate: f64,
    /// Mean training loss over the gradient steps since the previous evaluation.
    pub train_loss: f64,
    /// Mean control steps per rollout.
    pub mean_steps: f64,
    /// The rendering preset of the frames (`reference` or `fast`; the state encoder has none).
    pub render: String,
    /// The encoder's id (name, weights hash, preprocessing).
    pub encoder_id: String,
    /// Where the demonstrations trained on came from (`dapg-policy`, `expert`, `dapg-human`,
    /// `record`, ...: their episodes' sources, comma-separated); empty in logs written before
    /// it was recorded.
    #[serde(default)]
    pub demos: String,
    /// The demonstrator's own success while making those demonstrations; none where it is
    /// unknown (imported human demonstrations, a dataset without its tally, logs written
    /// before it was recorded).
    #[serde(default)]
    pub demonstrator: Option<demos::Demonstrator>,
    /// Wall time of the training since the previous evaluation and of this evaluation, s.
    pub seconds: f64,
}

impl Evaluation {
    /// The run it belongs to.
    pub fn key(&self) -> RunKey {
        RunKey {
            task: self.task.clone(),
            encoder: self.encoder.clone(),
            view: self.view.clone(),
            seed: self.seed,
        }
    }
}
