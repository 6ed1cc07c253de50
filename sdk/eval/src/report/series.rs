//! What a learning curve is drawn from: its points ([`CurvePoint`]) and the demonstrator's
//! own success ([`DemonstratorSuccess`]), the reference line it is read against.

use serde::Serialize;

/// The demonstrator's own success on one task: how often the policy or expert that made the
/// demonstrations succeeded while making them, the reference a learning curve is read against.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemonstratorSuccess {
    /// The task.
    pub task: String,
    /// Attempts it made (none: unknown).
    pub attempts: Option<usize>,
    /// Successful ones (none: unknown).
    pub successes: Option<usize>,
    /// `successes / attempts` (none: unknown).
    pub success_rate: Option<f64>,
}

impl DemonstratorSuccess {
    /// The legend's words for it: the rate and its counts, or that it is unknown and why.
    pub fn legend(&self) -> String {
        match (self.success_rate, self.attempts, self.successes) {
            (Some(r), Some(a), Some(k)) => {
                format!("demonstrator: {:.1} % ({k} of {a} attempts)", 100.0 * r)
            }
            _ => "demonstrator: unknown (no tally kept, no line)".into(),
        }
    }
}

/// One point of a learning curve: the success rates of an encoder's runs (seeds and views) at
/// one gradient step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    /// Gradient steps.
    pub step: usize,
    /// Mean success rate over the runs evaluated there.
    pub mean: f64,
    /// Their standard deviation (population).
    pub std: f64,
    /// How many runs were evaluated there.
    pub n: usize,
}
