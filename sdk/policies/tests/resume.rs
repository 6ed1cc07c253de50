//! A training run saved part-way and continued from its checkpoint ends exactly where the
//! uninterrupted run ends (weights, optimizer moments, step count and random stream restored).

use dexforge_policies::{
    BcDataset, Device, DitConfig, DitPolicy, DitTrainConfig, DitTrainer, MlpConfig, MlpPolicy,
    MlpTrainer, Rng,
};

mod common;
use common::assert_same_weights;

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("dexforge-resume-{name}-{}", std::process::id()))
}

#[test]
fn mlp_resume_equals_uninterrupted() {
    let dev = Device::Cpu;
    let cfg = MlpConfig::new(4, 1, 2);
    let mut r = Rng::new(0);
    let (f, p, a) = (
        r.uniform(100 * 4, -1.0, 1.0),
        r.uniform(100, -1.0, 1.0),
        r.uniform(200, -1.0, 1.0),
    );
    let data = BcDataset::new(&cfg, &f, &p, 1, &a, &dev).unwrap();
    let mut whole = MlpTrainer::new(MlpPolicy::new(cfg.clone(), 1, &dev).unwrap(), 2).unwrap();
    let all = whole.fit(&data, 40).unwrap();

    let mut first = MlpTrainer::new(MlpPolicy::new(cfg, 1, &dev).unwrap(), 2).unwrap();
    let mut parts = first.fit(&data, 25).unwrap();
    let dir = tmp("mlp");
    first.save_state(&dir).unwrap();
    drop(first);
    let mut second = MlpTrainer::load_state(&dir, &dev).unwrap();
    assert_eq!(second.steps(), 25);
    parts.extend(second.fit(&data, 15).unwrap());
    assert_eq!(parts, all);
    assert_same_weights(
        &whole.policy().params().tensors(),
        &second.policy().params().tensors(),
    );
    // Without the optimizer state the run would differ (the test can tell).
    std::fs::remove_file(dir.join("trainer.safetensors")).unwrap();
    let e = MlpTrainer::load_state(&dir, &dev).unwrap_err().to_string();
    assert!(e.contains("trainer.safetensors"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dit_resume_equals_uninterrupted() {
    let dev = Device::Cpu;
    let cfg = DitConfig {
        hidden: 16,
        heads: 2,
        blocks: 2,
        ff: 32,
        time_dim: 8,
        chunk: 4,
        ..DitConfig::new(5, 3)
    };
    let tc = DitTrainConfig {
        warmup_steps: 3,
        total_steps: 10,
        lr: 1e-3,
        ..Default::default()
    };
    let mut data = Rng::new(5);
    let batches: Vec<_> = (0..10)
        .map(|_| {
            (
                data.normal_tensor(&[4, 2, 5], &dev).unwrap(),
                data.normal_tensor(&[4, 4, 3], &dev).unwrap(),
            )
        })
        .collect();
    let mut whole =
        DitTrainer::new(DitPolicy::new(cfg.clone(), 1, &dev).unwrap(), tc.clone(), 2).unwrap();
    let all: Vec<f32> = batches
        .iter()
        .map(|(o, a)| whole.train_step(o, a).unwrap())
        .collect();

    let mut first = DitTrainer::new(DitPolicy::new(cfg, 1, &dev).unwrap(), tc, 2).unwrap();
    let mut parts: Vec<f32> = batches[..6]
        .iter()
        .map(|(o, a)| first.train_step(o, a).unwrap())
        .collect();
    let dir = tmp("dit");
    first.save_state(&dir).unwrap();
    drop(first);
    let mut second = DitTrainer::load_state(&dir, &dev).unwrap();
    assert_eq!(
        (second.steps(), second.learning_rate()),
        (6, whole_lr_at(6))
    );
    parts.extend(
        batches[6..]
            .iter()
            .map(|(o, a)| second.train_step(o, a).unwrap()),
    );
    assert_eq!(parts, all);
    assert_same_weights(
        &whole.policy().params().tensors(),
        &second.policy().params().tensors(),
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn whole_lr_at(step: usize) -> f64 {
    1e-3 * dexforge_policies::lr::cosine_with_warmup(step, 3, 10)
}

#[test]
fn weights_linked_to_dev_zero_are_refused_naming_the_file() {
    let dir = tmp("zero");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let w = dir.join(dexforge_policies::checkpoint::WEIGHTS_FILE);
    std::os::unix::fs::symlink("/dev/zero", &w).unwrap();
    let e = dexforge_policies::checkpoint::read_weights(&dir, &Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.safetensors") && e.contains("a character device, not a file: refused"),
        "{e}"
    );
}
