//! [`Expert`]: a controller that solves a task from privileged state, through the task's
//! action interface only.

use dexforge_envs::{Env, EnvError};

/// A controller that solves a task from privileged state.
pub trait Expert {
    /// Called right after every reset, before the first action of the episode.
    fn reset(&mut self, env: &Env) -> Result<(), EnvError>;
    /// The next normalised action (length `env.spec().action_dim`).
    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError>;
}
