//! The CPU training step written out by hand (`dit_cpu`) against candle's autograd through
//! the policy's differentiable forward pass: the same loss and the same gradient for every
//! parameter, with dropout on and off. Compiled into the crate (from `dit.rs`), since the
//! reference pass is private.

use super::*;
use crate::ddim::DdimConfig;

fn small(dropout: f32) -> DitConfig {
    DitConfig {
        obs_dim: 7,
        action_dim: 3,
        obs_window: 2,
        chunk: 5,
        hidden: 16,
        heads: 2,
        blocks: 2,
        ff: 24,
        dropout,
        time_dim: 8,
        ddim: DdimConfig::default(),
    }
}

/// Largest difference relative to the largest magnitude of the reference.
fn rel(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-12);
    a.iter().zip(b).fold(0f32, |m, (x, y)| m.max((x - y).abs())) / scale
}

fn check(cfg: DitConfig) {
    let dev = Device::Cpu;
    let mut policy = DitPolicy::new(cfg.clone(), 3, &dev).unwrap();
    // Gates and the final layer start at zero, which would hide most of the gradients: give
    // every weight a random value.
    let mut r = Rng::new(11);
    let tensors: std::collections::BTreeMap<String, Tensor> = policy
        .params()
        .specs()
        .iter()
        .map(|s| {
            let n: usize = s.shape.iter().product();
            let v: Vec<f32> = r.normal(n).into_iter().map(|x| x * 0.3).collect();
            (
                s.name.clone(),
                Tensor::from_vec(v, s.shape.as_slice(), &dev).unwrap(),
            )
        })
        .collect();
    policy = DitPolicy::from_tensors(cfg.clone(), tensors, "test", &dev).unwrap();
    let b = 4;
    let obs = r
        .normal_tensor(&[b, cfg.obs_window, cfg.obs_dim], &dev)
        .unwrap();
    let noise = r
        .normal_tensor(&[b, cfg.chunk, cfg.action_dim], &dev)
        .unwrap();
    let actions = r
        .normal_tensor(&[b, cfg.chunk, cfg.action_dim], &dev)
        .unwrap()
        .tanh()
        .unwrap();
    let t = vec![3, 40, 77, 99];
    let noisy = policy.sched.add_noise(&actions, &noise, &t).unwrap();

    let mut rng_ref = Rng::new(5);
    let mut rng_cpu = rng_ref.clone();
    let mut drop = Some(Drop {
        rng: &mut rng_ref,
        p: cfg.dropout,
    });
    let conds = policy.encode_inner(&obs, &mut drop).unwrap();
    let pred = policy.decode_inner(&noisy, &t, &conds, &mut drop).unwrap();
    let loss = candle_nn::loss::mse(&pred, &noise).unwrap();
    let grads = loss.backward().unwrap();
    let loss_ref = loss.to_scalar::<f32>().unwrap();

    let (loss_cpu, grads_cpu) = crate::dit_cpu::loss_and_grads(
        &cfg,
        &policy.params,
        (&obs, &noisy, &noise),
        &t,
        &mut rng_cpu,
        cfg.dropout,
    )
    .unwrap();
    assert!(
        ((loss_cpu - loss_ref) / loss_ref).abs() < 1e-5,
        "loss {loss_cpu} against candle's {loss_ref}"
    );
    // Both drew the same dropout masks from the same stream.
    assert_eq!(rng_ref.state(), rng_cpu.state());
    let mut checked = 0;
    for s in policy.params().specs() {
        let reference: Vec<f32> = grads
            .get(policy.params().var(&s.name))
            .unwrap_or_else(|| panic!("candle has no gradient for {}", s.name))
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let ours = grads_cpu
            .get(&s.name)
            .unwrap_or_else(|| panic!("no gradient for {}", s.name));
        let e = rel(ours, &reference);
        assert!(e < 1e-5, "{}: relative difference {e:e}", s.name);
        assert!(
            reference.iter().any(|&v| v != 0.0),
            "{}: zero gradient",
            s.name
        );
        checked += 1;
    }
    assert_eq!(checked, policy.params().specs().len());
    assert_eq!(
        grads_cpu.len(),
        checked,
        "a gradient for every parameter, no other"
    );
}

#[test]
fn the_cpu_step_equals_candles_autograd_without_dropout() {
    check(small(0.0));
}

#[test]
fn the_cpu_step_equals_candles_autograd_with_dropout() {
    check(small(0.25));
}
