//! Distils a task's scripted expert into the protocol's MLP by DAgger and reports, per round,
//! the learner's own success: an experiment towards demonstrations a state policy can learn.
//!
//! `cargo run --release -p dexforge-eval --example distill -- TASK [ROUNDS] [EPISODES] [STEPS]`
//!
//! Round 0 trains on the expert's own episodes; every later round rolls the learner out from
//! new seeds with the expert running alongside (it sees the same states and its action is
//! recorded as the label, the learner's is executed), adds those samples and trains on.

use dexforge_demos::expert_for;
use dexforge_envs::{Env, Family};
use dexforge_policies::mlp::{BcDataset, MlpConfig, MlpPolicy, MlpTrainer};
use dexforge_policies::{Device, Standardisation};

struct Data {
    features: Vec<f32>,
    proprio: Vec<f32>,
    actions: Vec<f32>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let task = args.get(1).map(String::as_str).unwrap_or("drill");
    let rounds: usize = args.get(2).map_or(Ok(6), |s| s.parse())?;
    let episodes: usize = args.get(3).map_or(Ok(20), |s| s.parse())?;
    let steps: usize = args.get(4).map_or(Ok(2000), |s| s.parse())?;
    let mut env = Env::new(task)?;
    let spec = env.spec();
    let (p, a) = (spec.proprio_dim, spec.action_dim);
    let mut cfg = MlpConfig::new(spec.obs_dim - p, p, a);
    // The twin's actions, in mixed units, standardised (as `mlp_actions = "standard"` does).
    let standard = spec.family == Family::Twin;
    let (lo, hi) = env.action_bounds();
    // Made on the first round's samples, which fix the action map.
    let mut trainer: Option<MlpTrainer> = None;
    let mut data = Data {
        features: Vec::new(),
        proprio: Vec::new(),
        actions: Vec::new(),
    };
    let mut seed = 0u64;
    for round in 0..=rounds {
        let t0 = std::time::Instant::now();
        let (mut successes, mut samples) = (0, 0);
        // Per condition of the task: in how many episodes it ever held, and held at the end.
        let mut ever: Vec<(&'static str, usize, usize)> = Vec::new();
        for _ in 0..episodes {
            env.reset(seed);
            seed += 1;
            let mut expert = expert_for(task, &env).ok_or("no expert")??;
            expert.reset(&env)?;
            let mut held: Vec<bool> = Vec::new();
            loop {
                let obs = env.observation().to_vec();
                let label: Vec<f64> = expert
                    .act(&env)?
                    .iter()
                    .zip(lo.iter().zip(&hi))
                    .map(|(x, (l, h))| x.clamp(*l, *h))
                    .collect();
                let (f, pr): (Vec<f32>, Vec<f32>) = (
                    obs[p..].iter().map(|&x| x as f32).collect(),
                    obs[..p].iter().map(|&x| x as f32).collect(),
                );
                let act: Vec<f64> = if round == 0 {
                    label.clone()
                } else {
                    trainer
                        .as_ref()
                        .ok_or("trained after round 0")?
                        .policy()
                        .act(&f, &pr)?
                        .iter()
                        .map(|&x| x as f64)
                        .collect()
                };
                data.features.extend(&f);
                data.proprio.extend(&pr);
                data.actions.extend(label.iter().map(|&x| x as f32));
                samples += 1;
                let info = env.step(&act)?.info;
                held.resize(info.conditions.len(), false);
                for (h, c) in held.iter_mut().zip(&info.conditions) {
                    *h |= c.holds;
                }
                if info.terminated || info.truncated {
                    successes += usize::from(info.success);
                    if ever.is_empty() {
                        ever = info.conditions.iter().map(|c| (c.name, 0, 0)).collect();
                    }
                    for ((e, h), c) in ever.iter_mut().zip(&held).zip(&info.conditions) {
                        e.1 += usize::from(*h);
                        e.2 += usize::from(c.holds);
                    }
                    break;
                }
            }
        }
        if trainer.is_none() {
            if standard {
                cfg.action_norm = Some(Standardisation::of(&data.actions, a)?);
            }
            trainer = Some(MlpTrainer::new(
                MlpPolicy::new(cfg.clone(), 0, &Device::Cpu)?,
                0,
            )?);
        }
        let trainer = trainer.as_mut().ok_or("made above")?;
        let ds = BcDataset::new(
            &cfg,
            &data.features,
            &data.proprio,
            p,
            &data.actions,
            &Device::Cpu,
        )?;
        let losses = trainer.fit(&ds, steps)?;
        let loss = losses.iter().sum::<f32>() / losses.len().max(1) as f32;
        let conditions: Vec<String> = ever
            .iter()
            .map(|(n, e, end)| format!("{n} ever {e}, at the end {end}"))
            .collect();
        println!(
            "{task} round {round}: {} {successes}/{episodes} succeeded ({}), {samples} samples added ({} in all), loss {loss:.4}, {:.0} s",
            if round == 0 { "expert" } else { "learner" },
            conditions.join("; "),
            ds.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
