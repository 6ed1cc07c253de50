//! The R3M-harness MLP: its layout, behaviour cloning on a synthetic regression, BatchNorm's
//! train/eval behaviour, determinism for a seed, and checkpoints.

mod common;
use common::{max_abs, max_abs_diff};
use dexforge_policies::{
    BcDataset, Device, MlpConfig, MlpPolicy, MlpTrainer, Rng, Standardisation, Tensor,
};

/// A smooth nonlinear map from 6 features + 2 proprio values to 3 actions in [-1, 1].
fn synthetic(n: usize, seed: u64) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut r = Rng::new(seed);
    let feats = r.uniform(n * 6, -2.0, 2.0);
    // Four proprio values per sample of which the policy uses the first two.
    let prop = r.uniform(n * 4, -1.0, 1.0);
    let mut act = Vec::with_capacity(n * 3);
    for i in 0..n {
        let f = &feats[i * 6..i * 6 + 6];
        let p = &prop[i * 4..i * 4 + 2];
        act.push((0.5 * f[0] - 0.3 * f[1] + p[0]).tanh());
        act.push((f[2] * f[3] * 0.4 + 0.2 * p[1]).tanh());
        act.push((0.7 * f[4] - 0.5 * f[5] * p[0]).sin() * 0.8);
    }
    (feats, prop, act)
}

fn cfg() -> MlpConfig {
    MlpConfig::new(6, 2, 3)
}

#[test]
fn defaults_are_the_r3m_harness() {
    let c = cfg();
    assert_eq!(
        (c.hidden.as_slice(), c.lr, c.batch_size, c.last_layer_scale),
        (&[256, 256][..], 1e-3, 32, 1e-2)
    );
    assert_eq!((c.bn_momentum, c.bn_eps), (0.1, 1e-5));
    let p = MlpPolicy::new(c, 0, &Device::Cpu).unwrap();
    let names: Vec<&str> = p.params().specs().iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "bn.weight",
            "bn.bias",
            "bn.running_mean",
            "bn.running_var",
            "fc_layers.0.weight",
            "fc_layers.0.bias",
            "fc_layers.1.weight",
            "fc_layers.1.bias",
            "fc_layers.2.weight",
            "fc_layers.2.bias",
        ]
    );
    // The output layer starts 100x smaller than torch's default bound 1/sqrt(256).
    let max = |n: &str| max_abs(&p.params().get(n));
    assert!(max("fc_layers.2.weight") <= 1e-2 / 16.0 && max("fc_layers.2.weight") > 1e-2 / 32.0);
    assert!(max("fc_layers.1.weight") > 0.5 / 16.0);
}

#[test]
fn behaviour_cloning_loss_falls() {
    let dev = Device::Cpu;
    let (f, p, a) = synthetic(512, 1);
    let data = BcDataset::new(&cfg(), &f, &p, 4, &a, &dev).unwrap();
    let mut tr = MlpTrainer::new(MlpPolicy::new(cfg(), 2, &dev).unwrap(), 3).unwrap();
    let before = tr.eval_loss(&data).unwrap();
    let losses = tr.fit(&data, 1500).unwrap();
    let after = tr.eval_loss(&data).unwrap();
    let (ft, pt, at) = synthetic(256, 4);
    let held_out = tr
        .eval_loss(&BcDataset::new(&cfg(), &ft, &pt, 4, &at, &dev).unwrap())
        .unwrap();
    println!(
        "MSE before {before}, after {after}, held out {held_out}; first minibatch {}",
        losses[0]
    );
    assert_eq!(tr.steps(), 1500);
    assert!(after < 0.1 * before, "training MSE {before} -> {after}");
    assert!(
        held_out < 0.15 * before,
        "held-out MSE {held_out} (start {before})"
    );
}

#[test]
fn batchnorm_trains_on_batch_statistics_and_acts_on_running_ones() {
    let dev = Device::Cpu;
    let p = MlpPolicy::new(cfg(), 0, &dev).unwrap();
    let x = Tensor::from_vec(
        (0..32 * 8).map(|i| (i % 13) as f32 * 0.5 + 3.0).collect(),
        (32, 8),
        &dev,
    )
    .unwrap();
    let eval_before = p.forward(&x, false).unwrap();
    p.forward(&x, true).unwrap();
    // Running statistics moved 10 % of the way to the batch's (variance unbiased), as torch's.
    let mean = x.mean(0).unwrap();
    let var = x
        .broadcast_sub(&mean)
        .unwrap()
        .sqr()
        .unwrap()
        .sum(0)
        .unwrap()
        .affine(1.0 / 31.0, 0.0)
        .unwrap();
    let rm = p.params().get("bn.running_mean");
    let rv = p.params().get("bn.running_var");
    let d = max_abs_diff;
    assert!(d(&rm, &mean.affine(0.1, 0.0).unwrap()) < 1e-5);
    assert!(d(&rv, &var.affine(0.1, 0.9).unwrap()) < 1e-4);
    // Acting uses the running statistics, so the update changes the action...
    assert!(d(&eval_before, &p.forward(&x, false).unwrap()) > 0.0);
    // ...while a single observation acts without a batch.
    let one = p.act(&[0.1; 6], &[0.2, 0.3, 9.0, 9.0]).unwrap();
    assert_eq!(one.len(), 3);
    assert!(
        p.act(&[0.1; 6], &[0.2])
            .unwrap_err()
            .to_string()
            .contains("proprio has shape [1, 1], expected [1, >= 2]")
    );
}

#[test]
fn same_seed_same_run_and_checkpoint_round_trip() {
    let dev = Device::Cpu;
    let (f, p, a) = synthetic(200, 5);
    let data = BcDataset::new(&cfg(), &f, &p, 4, &a, &dev).unwrap();
    let run = |seed| {
        let mut tr = MlpTrainer::new(MlpPolicy::new(cfg(), seed, &dev).unwrap(), seed + 1).unwrap();
        let l = tr.fit(&data, 50).unwrap();
        (l, tr.into_policy())
    };
    let (la, pa) = run(7);
    let (lb, pb) = run(7);
    let (lc, _) = run(8);
    assert_eq!(la, lb);
    assert_ne!(la, lc);
    let x = data.tensors().0;
    let ya = pa.forward(x, false).unwrap();
    assert_eq!(max_abs_diff(&ya, &pb.forward(x, false).unwrap()), 0.0);

    let dir = std::env::temp_dir().join(format!("dexforge-mlp-ckpt-{}", std::process::id()));
    pa.save(&dir).unwrap();
    let q = MlpPolicy::load(&dir, &dev).unwrap();
    assert_eq!(q.config(), pa.config());
    // Running statistics travel with the weights.
    assert_eq!(max_abs_diff(&ya, &q.forward(x, false).unwrap()), 0.0);
    // A config that does not match the weights is refused, naming the tensor.
    let text = std::fs::read_to_string(dir.join("config.json"))
        .unwrap()
        .replace("\"feature_dim\": 6", "\"feature_dim\": 5");
    std::fs::write(dir.join("config.json"), text).unwrap();
    let e = MlpPolicy::load(&dir, &dev).unwrap_err().to_string();
    assert!(e.contains("'bn.weight' has shape [8], expected [7]"), "{e}");
    std::fs::write(
        dir.join("config.json"),
        "{\"kind\": \"mlp\", \"format\": 1, \"config\": {\"feature_dim\": 6}}",
    )
    .unwrap();
    let e = MlpPolicy::load(&dir, &dev).unwrap_err().to_string();
    assert!(
        e.contains("config.json") && e.contains("proprio_dim"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dataset_lengths_are_checked() {
    let dev = Device::Cpu;
    let e = BcDataset::new(&cfg(), &[0.0; 12], &[0.0; 8], 4, &[0.0; 9], &dev)
        .unwrap_err()
        .to_string();
    assert!(e.contains("features: 12 values for 3 samples of 6"), "{e}");
    let e = BcDataset::new(&cfg(), &[0.0; 18], &[0.0; 3], 1, &[0.0; 9], &dev)
        .unwrap_err()
        .to_string();
    assert!(e.contains("fewer than the policy's proprio_dim 2"), "{e}");
}

/// The synthetic map's actions in mixed units, as the twin's are: the first dimension moves
/// by centimetres round 0.3 (a position in metres), the second by radians, the third is a
/// constant (a quaternion component that never changes).
fn mixed_units(a: &[f32]) -> Vec<f32> {
    a.chunks(3)
        .flat_map(|r| [0.3 + 0.02 * r[0], 2.0 * r[1], 0.7])
        .collect()
}

#[test]
fn standardised_actions_fit_a_small_dimension_that_raw_ones_neglect() {
    let dev = Device::Cpu;
    let (f, p, a) = synthetic(512, 11);
    let a = mixed_units(&a);
    let norm = Standardisation::of(&a, 3).unwrap();
    // Offsets and scales are each dimension's mean and standard deviation; the constant
    // dimension keeps a scale of 1.
    let col = |k: usize| a.iter().skip(k).step_by(3).map(|&x| f64::from(x));
    let mean0 = col(0).sum::<f64>() / 512.0;
    let std0 = (col(0).map(|x| (x - mean0).powi(2)).sum::<f64>() / 512.0).sqrt();
    assert!((f64::from(norm.offset[0]) - mean0).abs() < 1e-6);
    assert!((f64::from(norm.scale[0]) - std0).abs() < 1e-6);
    assert_eq!((norm.offset[2], norm.scale[2]), (0.7, 1.0));

    // Per dimension, the RMS error of a trained policy's actions relative to the spread of
    // that dimension's actions.
    let relative_errors = |cfg: MlpConfig| {
        let data = BcDataset::new(&cfg, &f, &p, 4, &a, &dev).unwrap();
        let mut tr = MlpTrainer::new(MlpPolicy::new(cfg, 2, &dev).unwrap(), 3).unwrap();
        tr.fit(&data, 1500).unwrap();
        let ft = Tensor::from_slice(&f, (512, 6), &dev).unwrap();
        let pt = Tensor::from_slice(&p, (512, 4), &dev).unwrap();
        let got: Vec<f32> = tr
            .policy()
            .act_batch(&ft, &pt)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        (0..2)
            .map(|k| {
                let se: f64 = got
                    .iter()
                    .zip(&a)
                    .skip(k)
                    .step_by(3)
                    .map(|(g, t)| f64::from(g - t).powi(2))
                    .sum();
                (se / 512.0).sqrt() / f64::from(norm.scale[k])
            })
            .collect::<Vec<f64>>()
    };
    let raw = relative_errors(cfg());
    let mut c = cfg();
    c.action_norm = Some(norm.clone());
    let standard = relative_errors(c.clone());
    println!("relative RMS error, raw {raw:?}, standardised {standard:?}");
    // Raw, the MSE is all the radians' and the centimetres are left near their spread;
    // standardised, both are fitted, and the policy acts in the task's units.
    // (measured: raw 0.46 and 0.11 of the spread, standardised 0.07 and 0.09)
    assert!(raw[0] > 0.3, "raw {raw:?}");
    assert!(
        standard[0] < 0.15 && standard[1] < 0.15,
        "standardised {standard:?}"
    );

    // The map travels with the checkpoint.
    let dir = std::env::temp_dir().join(format!("dexforge-mlp-norm-{}", std::process::id()));
    let policy = MlpPolicy::new(c, 4, &dev).unwrap();
    policy.save(&dir).unwrap();
    let back = MlpPolicy::load(&dir, &dev).unwrap();
    assert_eq!(back.config().action_norm, Some(norm));
    let x = (&f[..6], &p[..4]);
    assert_eq!(policy.act(x.0, x.1).unwrap(), back.act(x.0, x.1).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_action_map_is_refused_with_its_reason() {
    let dev = Device::Cpu;
    let mut c = cfg();
    c.action_norm = Some(Standardisation {
        offset: vec![0.0; 2],
        scale: vec![1.0; 2],
    });
    let e = MlpPolicy::new(c.clone(), 0, &dev).unwrap_err().to_string();
    assert!(
        e.contains("one offset and one scale per action dimension"),
        "{e}"
    );
    let e = BcDataset::new(&c, &[0.0; 6], &[0.0; 2], 2, &[0.0; 3], &dev)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("one offset and one scale per action dimension"),
        "{e}"
    );
    c.action_norm = Some(Standardisation {
        offset: vec![0.0; 3],
        scale: vec![1.0, 0.0, 1.0],
    });
    let e = MlpPolicy::new(c, 0, &dev).unwrap_err().to_string();
    assert!(e.contains("scales finite and positive"), "{e}");
    let e = Standardisation::of(&[0.0; 5], 3).unwrap_err().to_string();
    assert!(e.contains("5 values are not whole rows of 3"), "{e}");
}
