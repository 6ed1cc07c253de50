//! The DiT policy: parity with its PyTorch twin (fixture from `scripts/gen_policy_fixtures.py`:
//! one denoiser pass and a full 8-step DDIM sample with diffusers' scheduler), training
//! reproduces a one-chunk data set, determinism for a seed, and checkpoint round trips and refusals.

use dexforge_policies::{
    Device, DitConfig, DitPolicy, DitTrainConfig, DitTrainer, ObsWindow, PolicyError, Rng, Tensor,
};
use std::collections::BTreeMap;
use std::path::PathBuf;

mod common;
use common::{max_abs, max_abs_diff};

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dit_tiny")
}

fn io() -> BTreeMap<String, Tensor> {
    candle_core::safetensors::load(fixture_dir().join("io.safetensors"), &Device::Cpu)
        .unwrap()
        .into_iter()
        .collect()
}

fn tiny() -> DitConfig {
    DitConfig {
        obs_dim: 5,
        action_dim: 3,
        obs_window: 2,
        chunk: 4,
        hidden: 32,
        heads: 4,
        blocks: 2,
        ff: 64,
        dropout: 0.1,
        time_dim: 16,
        ddim: Default::default(),
    }
}

#[test]
fn denoiser_and_sampler_match_torch() {
    let p = DitPolicy::load(&fixture_dir(), &Device::Cpu).unwrap();
    let io = io();
    let t: Vec<usize> = io["t"]
        .to_vec1::<i64>()
        .unwrap()
        .iter()
        .map(|&t| t as usize)
        .collect();
    let eps = p.forward(&io["obs"], &io["x"], &t).unwrap();
    let d = max_abs_diff(&eps, &io["eps"]);
    println!("denoiser max |rust - torch| = {d:e}");
    assert!(d < 1e-4, "denoiser output differs from torch by {d}");
    let chunk = p.sample(&io["obs"], &io["noise"]).unwrap();
    let d = max_abs_diff(&chunk, &io["chunk"]);
    println!("DDIM sample max |rust - torch| = {d:e}");
    assert!(
        d < 1e-4,
        "8-step DDIM sample differs from torch + diffusers by {d}"
    );
}

#[test]
fn training_on_one_chunk_reproduces_it() {
    // Without dropout the optimum is exactly the one-point data set's noise predictor.
    let cfg = DitConfig {
        dropout: 0.0,
        ..tiny()
    };
    let dev = Device::Cpu;
    let policy = DitPolicy::new(cfg, 3, &dev).unwrap();
    let tc = DitTrainConfig {
        lr: 3e-3,
        warmup_steps: 20,
        total_steps: 1500,
        ..Default::default()
    };
    let mut tr = DitTrainer::new(policy, tc, 4).unwrap();
    let target: Vec<f32> = (0..12).map(|i| ((i as f32) * 0.9).cos() * 0.8).collect();
    let chunk = Tensor::from_vec(target.clone(), (1, 4, 3), &dev).unwrap();
    let obs = Tensor::from_vec((0..10).map(|i| i as f32 * 0.1).collect(), (1, 2, 5), &dev).unwrap();
    let (obs_b, chunk_b) = (
        obs.repeat((32, 1, 1)).unwrap(),
        chunk.repeat((32, 1, 1)).unwrap(),
    );
    let mut losses = Vec::new();
    for _ in 0..1500 {
        losses.push(tr.train_step(&obs_b, &chunk_b).unwrap());
    }
    let early: f32 = losses[..20].iter().sum::<f32>() / 20.0;
    let late: f32 = losses[1480..].iter().sum::<f32>() / 20.0;
    println!("loss {early} -> {late}");
    assert!(
        late < 0.2 * early,
        "noise-prediction loss {early} -> {late}"
    );
    let p = tr.into_policy();
    let mut rng = Rng::new(9);
    for _ in 0..5 {
        let got = p.act_chunk(&obs, &mut rng).unwrap();
        let d = max_abs_diff(&got, &chunk);
        println!("sample error {d}");
        assert!(
            d < 0.05,
            "sampled chunk is {d} away from the only training chunk"
        );
    }
}

#[test]
fn same_seed_same_training_run() {
    let dev = Device::Cpu;
    let run = || {
        let policy = DitPolicy::new(tiny(), 11, &dev).unwrap();
        let mut tr = DitTrainer::new(policy, DitTrainConfig::default(), 12).unwrap();
        let mut data = Rng::new(13);
        let mut losses = Vec::new();
        for _ in 0..5 {
            let obs = data.normal_tensor(&[8, 2, 5], &dev).unwrap();
            let act = data.normal_tensor(&[8, 4, 3], &dev).unwrap();
            losses.push(tr.train_step(&obs, &act).unwrap());
        }
        let p = tr.into_policy();
        (losses, p.params().tensors())
    };
    let (la, wa) = run();
    let (lb, wb) = run();
    assert_eq!(la, lb);
    for (k, a) in &wa {
        assert_eq!(
            max_abs_diff(a, &wb[k]),
            0.0,
            "{k} differs between identical runs"
        );
    }
    // A different trainer seed changes the run (noise, timesteps, dropout all come from it).
    let policy = DitPolicy::new(tiny(), 11, &dev).unwrap();
    let mut tr = DitTrainer::new(policy, DitTrainConfig::default(), 99).unwrap();
    let mut data = Rng::new(13);
    let obs = data.normal_tensor(&[8, 2, 5], &dev).unwrap();
    let act = data.normal_tensor(&[8, 4, 3], &dev).unwrap();
    assert_ne!(tr.train_step(&obs, &act).unwrap(), la[0]);
}

#[test]
fn gates_start_at_zero_and_learn() {
    let p = DitPolicy::new(tiny(), 1, &Device::Cpu).unwrap();
    let g = p.params().get("dec.0.gate.weight");
    assert_eq!(max_abs(&g), 0.0);
    let mut tr = DitTrainer::new(
        p,
        DitTrainConfig {
            warmup_steps: 0,
            ..Default::default()
        },
        2,
    )
    .unwrap();
    let mut r = Rng::new(3);
    let dev = Device::Cpu;
    tr.train_step(
        &r.normal_tensor(&[4, 2, 5], &dev).unwrap(),
        &r.normal_tensor(&[4, 4, 3], &dev).unwrap(),
    )
    .unwrap();
    let g = tr.policy().params().get("dec.0.gate.weight");
    assert!(max_abs(&g) > 0.0, "gates receive gradient");
}

#[test]
fn checkpoint_round_trip_and_refusals() {
    let dev = Device::Cpu;
    let dir = std::env::temp_dir().join(format!("dexforge-dit-ckpt-{}", std::process::id()));
    let p = DitPolicy::new(tiny(), 5, &dev).unwrap();
    p.save(&dir).unwrap();
    let q = DitPolicy::load(&dir, &dev).unwrap();
    assert_eq!(q.config(), p.config());
    let mut r = Rng::new(1);
    let obs = r.normal_tensor(&[2, 2, 5], &dev).unwrap();
    let noise = r.normal_tensor(&[2, 4, 3], &dev).unwrap();
    assert_eq!(
        max_abs_diff(
            &p.sample(&obs, &noise).unwrap(),
            &q.sample(&obs, &noise).unwrap()
        ),
        0.0
    );

    // Missing, extra and misshapen tensors are each named.
    let mut t = p.params().tensors();
    t.remove("dec.1.ff.fc2.bias");
    t.insert(
        "bogus".into(),
        Tensor::zeros(3, candle_core::DType::F32, &dev).unwrap(),
    );
    t.insert(
        "act_pos".into(),
        Tensor::zeros((5, 32), candle_core::DType::F32, &dev).unwrap(),
    );
    let bad = dir.join("bad.safetensors");
    candle_core::safetensors::save(&t.into_iter().collect(), &bad).unwrap();
    std::fs::rename(&bad, dir.join("model.safetensors")).unwrap();
    let e = DitPolicy::load(&dir, &dev).unwrap_err().to_string();
    for needle in [
        "model.safetensors",
        "missing tensor 'dec.1.ff.fc2.bias'",
        "unexpected tensor 'bogus'",
        "'act_pos' has shape [5, 32], expected [4, 32]",
    ] {
        assert!(e.contains(needle), "error '{e}' lacks '{needle}'");
    }

    // A checkpoint of the other policy kind is refused by name.
    let mlp =
        dexforge_policies::MlpPolicy::new(dexforge_policies::MlpConfig::new(3, 1, 2), 0, &dev)
            .unwrap();
    mlp.save(&dir).unwrap();
    let e = DitPolicy::load(&dir, &dev).unwrap_err();
    assert!(matches!(e, PolicyError::Config { .. }), "{e}");
    assert!(
        e.to_string().contains("config.json") && e.to_string().contains("Mlp"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_inputs_are_errors() {
    let dev = Device::Cpu;
    let p = DitPolicy::new(tiny(), 0, &dev).unwrap();
    let e = p
        .sample(
            &Tensor::zeros((1, 3, 5), candle_core::DType::F32, &dev).unwrap(),
            &Tensor::zeros((1, 4, 3), candle_core::DType::F32, &dev).unwrap(),
        )
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("observation window has shape [1, 3, 5], expected [1, 2, 5]"),
        "{e}"
    );
    let mut cfg = tiny();
    cfg.heads = 5;
    assert!(
        DitPolicy::new(cfg, 0, &dev)
            .unwrap_err()
            .to_string()
            .contains("not divisible")
    );
    let mut w = ObsWindow::new(2, 5);
    assert!(w.tensor(&dev).is_err());
    assert!(w.push(&[0.0; 4]).is_err());
    w.push(&[1.0; 5]).unwrap();
    w.push(&[2.0; 5]).unwrap();
    w.push(&[3.0; 5]).unwrap();
    let v = w
        .tensor(&dev)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1::<f32>()
        .unwrap();
    assert_eq!(
        v,
        [[2.0f32; 5], [3.0; 5]].concat(),
        "the window holds the two newest observations, oldest first"
    );
}
