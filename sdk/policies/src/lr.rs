//! Learning-rate schedules.

/// The multiplier of the base learning rate at optimizer step `step` (0-based) for a linear
/// warm-up over `warmup` steps followed by a half cosine decay to zero at `total` steps, as
/// diffusers' `get_scheduler("cosine", ...)` (`get_cosine_schedule_with_warmup`, half a cycle)
/// computes it. As there, the first step's multiplier is 0 when `warmup > 0`.
pub fn cosine_with_warmup(step: usize, warmup: usize, total: usize) -> f64 {
    if step < warmup {
        return step as f64 / warmup.max(1) as f64;
    }
    let progress = (step - warmup) as f64 / total.saturating_sub(warmup).max(1) as f64;
    (0.5 * (1.0 + (std::f64::consts::PI * progress).cos())).max(0.0)
}
