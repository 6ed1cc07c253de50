//! Inference latency of one DDIM action chunk (8 denoising steps, the observation encoded once)
//! for the full-size DiT policy: width 512, 8 heads, 6 + 6 blocks, feed-forward 2048,
//! observation window 2 of 768 + 30 values, chunk 10 of 30 actions.
//!
//! `cargo run --release -p dexforge-policies --example bench_dit` times it alone;
//! `--save DIR` also writes the weights (a checkpoint) and the inputs (`inputs.safetensors`)
//! and `--load DIR` times that checkpoint on those inputs, printing one JSON line
//! (`scripts/bench_dit_torch.py` runs the same model in PyTorch side by side this way).
//!
//! `--train` times training steps instead (batch 64 unless `--batch N`, dropout 0.1: noise at
//! random timesteps, forward, MSE, backward, Adam), printing the median and each step's
//! milliseconds and the losses; with `--save DIR` it first writes the initial weights and the
//! minibatch (`batch.safetensors`) for `scripts/bench_dit_torch.py --train`.

use dexforge_policies::{Device, DitConfig, DitPolicy, DitTrainConfig, DitTrainer, Rng, Tensor};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let iters: usize = flag("--iters")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(20);
    let dev = Device::Cpu;
    if args.iter().any(|a| a == "--train") {
        let batch: usize = flag("--batch")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(64);
        return train(iters, batch, flag("--save").map(PathBuf::from));
    }
    let (policy, obs, noise) = match flag("--load") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            let p = DitPolicy::load(&dir, &dev)?;
            let io = candle_core::safetensors::load(dir.join("inputs.safetensors"), &dev)?;
            (p, io["obs"].clone(), io["noise"].clone())
        }
        None => {
            let p = DitPolicy::new(DitConfig::new(768 + 30, 30), 0, &dev)?;
            let mut r = Rng::new(1);
            let obs = r.normal_tensor(&[1, 2, 798], &dev)?;
            let noise = r.normal_tensor(&[1, 10, 30], &dev)?;
            if let Some(dir) = flag("--save") {
                let dir = PathBuf::from(dir);
                p.save(&dir)?;
                let io: std::collections::HashMap<String, Tensor> = [
                    ("obs".to_string(), obs.clone()),
                    ("noise".to_string(), noise.clone()),
                ]
                .into();
                candle_core::safetensors::save(&io, dir.join("inputs.safetensors"))?;
            }
            (p, obs, noise)
        }
    };
    // Warm-up (allocations, thread pool).
    let chunk = policy.sample(&obs, &noise)?;
    let mut ms = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t = Instant::now();
        std::hint::black_box(policy.sample(&obs, &noise)?);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let first: Vec<f32> = chunk.flatten_all()?.to_vec1()?;
    println!(
        "{}",
        serde_json::json!({"median_ms": median(&ms), "ms": ms, "chunk": first})
    );
    Ok(())
}

fn median(ms: &[f64]) -> f64 {
    let mut sorted = ms.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[sorted.len() / 2]
}

fn train(
    iters: usize,
    batch: usize,
    save: Option<PathBuf>,
) -> Result<(), Box<dyn std::error::Error>> {
    let dev = Device::Cpu;
    let cfg = DitConfig::new(768 + 30, 30);
    let policy = DitPolicy::new(cfg.clone(), 0, &dev)?;
    let mut r = Rng::new(1);
    let obs = r.normal_tensor(&[batch, cfg.obs_window, cfg.obs_dim], &dev)?;
    // Expert chunks lie in [-1, 1], as dexforge's normalised actions do.
    let actions = r
        .normal_tensor(&[batch, cfg.chunk, cfg.action_dim], &dev)?
        .tanh()?;
    if let Some(dir) = save {
        policy.save(&dir)?;
        let io: std::collections::HashMap<String, Tensor> = [
            ("obs".to_string(), obs.clone()),
            ("actions".to_string(), actions.clone()),
        ]
        .into();
        candle_core::safetensors::save(&io, dir.join("batch.safetensors"))?;
    }
    let mut trainer = DitTrainer::new(policy, DitTrainConfig::default(), 0)?;
    // Warm-up (allocations, thread pool).
    let mut losses = vec![trainer.train_step(&obs, &actions)?];
    let mut ms = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t = Instant::now();
        losses.push(trainer.train_step(&obs, &actions)?);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    println!(
        "{}",
        serde_json::json!({"median_ms": median(&ms), "ms": ms, "loss": losses, "batch": batch})
    );
    Ok(())
}
