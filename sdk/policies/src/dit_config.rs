//! The DiT policy's sizes ([`DitConfig`]) and the parameters they describe.

use crate::ddim::DdimConfig;
use crate::nn::{Init, ParamSpec, linear_spec, push};
use crate::{PolicyError, Result};
use serde::{Deserialize, Serialize};

/// Sizes of the DiT policy and its diffusion schedule; the defaults are the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DitConfig {
    /// Length of one observation (encoder features then proprioception).
    pub obs_dim: usize,
    /// Length of one action.
    pub action_dim: usize,
    /// Observations the policy sees (the current one and those before it).
    pub obs_window: usize,
    /// Actions per predicted chunk.
    pub chunk: usize,
    /// Model width.
    pub hidden: usize,
    /// Attention heads.
    pub heads: usize,
    /// Encoder blocks, and as many decoder blocks.
    pub blocks: usize,
    /// Feed-forward width.
    pub ff: usize,
    /// Dropout probability while training.
    pub dropout: f32,
    /// Width of the sinusoidal timestep embedding.
    pub time_dim: usize,
    /// The diffusion schedule.
    pub ddim: DdimConfig,
}

impl DitConfig {
    /// The paper's configuration (window 2, chunk 10, width 512, 8 heads, 6 + 6 blocks,
    /// feed-forward 2048, dropout 0.1, DDIM 100 / 8 steps) for these observation and action sizes.
    pub fn new(obs_dim: usize, action_dim: usize) -> Self {
        DitConfig {
            obs_dim,
            action_dim,
            obs_window: 2,
            chunk: 10,
            hidden: 512,
            heads: 8,
            blocks: 6,
            ff: 2048,
            dropout: 0.1,
            time_dim: 256,
            ddim: DdimConfig::default(),
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(PolicyError::BadInput(format!("DiT config: {m}")));
        let sizes = [
            ("obs_dim", self.obs_dim),
            ("action_dim", self.action_dim),
            ("obs_window", self.obs_window),
            ("chunk", self.chunk),
            ("hidden", self.hidden),
            ("heads", self.heads),
            ("blocks", self.blocks),
            ("ff", self.ff),
        ];
        if let Some((k, _)) = sizes.iter().find(|(_, v)| *v == 0) {
            return bad(format!("{k} must be positive"));
        }
        if self.hidden % self.heads != 0 {
            return bad(format!(
                "hidden {} is not divisible by heads {}",
                self.hidden, self.heads
            ));
        }
        if self.time_dim < 2 || self.time_dim % 2 != 0 {
            return bad(format!(
                "time_dim {} must be even and at least 2",
                self.time_dim
            ));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad(format!("dropout {} must be in [0, 1)", self.dropout));
        }
        Ok(())
    }

    pub(crate) fn specs(&self) -> Vec<ParamSpec> {
        let (d, ff) = (self.hidden, self.ff);
        let mut s = Vec::new();
        linear_spec(&mut s, "obs_proj", self.obs_dim, d);
        push(&mut s, "obs_pos", &[self.obs_window, d], Init::Normal(0.02));
        linear_spec(&mut s, "time.fc1", self.time_dim, d);
        linear_spec(&mut s, "time.fc2", d, d);
        linear_spec(&mut s, "act_proj", self.action_dim, d);
        push(&mut s, "act_pos", &[self.chunk, d], Init::Normal(0.02));
        let block = |s: &mut Vec<ParamSpec>, p: &str| {
            linear_spec(s, &format!("{p}.attn.qkv"), d, 3 * d);
            linear_spec(s, &format!("{p}.attn.out"), d, d);
            linear_spec(s, &format!("{p}.ff.fc1"), d, ff);
            linear_spec(s, &format!("{p}.ff.fc2"), ff, d);
        };
        for i in 0..self.blocks {
            let p = format!("enc.{i}");
            for ln in ["ln1", "ln2"] {
                push(&mut s, &format!("{p}.{ln}.weight"), &[d], Init::Const(1.0));
                push(&mut s, &format!("{p}.{ln}.bias"), &[d], Init::Const(0.0));
            }
            block(&mut s, &p);
        }
        for i in 0..self.blocks {
            let p = format!("dec.{i}");
            linear_spec(&mut s, &format!("{p}.mod"), d, 4 * d);
            push(
                &mut s,
                &format!("{p}.gate.weight"),
                &[2 * d, d],
                Init::Const(0.0),
            );
            push(
                &mut s,
                &format!("{p}.gate.bias"),
                &[2 * d],
                Init::Const(0.0),
            );
            block(&mut s, &p);
        }
        linear_spec(&mut s, "final.mod", d, 2 * d);
        linear_spec(&mut s, "final.out", d, self.action_dim);
        s
    }
}
