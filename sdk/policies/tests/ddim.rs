//! The DDIM scheduler and the learning-rate schedule against diffusers (fixture written by
//! `scripts/gen_policy_fixtures.py`), and DDIM's closed-form case: with the exact noise
//! predictor of a one-point data set, sampling returns that point from any noise.

use dexforge_policies::ddim::{DdimConfig, DdimScheduler};
use dexforge_policies::lr::cosine_with_warmup;
use dexforge_policies::{Device, Rng, Tensor};
use serde_json::Value;

fn fixture() -> Value {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ddim.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn assert_close(got: &[f32], want: &[f32], tol: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * (1.0 + w.abs()),
            "{what}[{i}]: {g} vs diffusers {w}"
        );
    }
}

#[test]
fn schedule_matches_diffusers() {
    let f = fixture();
    let cfg: DdimConfig = serde_json::from_value(f["config"].clone()).unwrap();
    assert_eq!(
        cfg,
        DdimConfig::default(),
        "the fixture uses Diffusion Policy's settings"
    );
    let s = DdimScheduler::new(cfg).unwrap();
    assert_close(s.betas(), &floats(&f["betas"]), 1e-7, "betas");
    assert_close(
        s.alphas_cumprod(),
        &floats(&f["alphas_cumprod"]),
        1e-7,
        "alphas_cumprod",
    );
    let ts: Vec<usize> = f["timesteps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(s.timesteps(), ts.as_slice());
}

#[test]
fn step_and_add_noise_match_diffusers() {
    let f = fixture();
    let s = DdimScheduler::new(DdimConfig::default()).unwrap();
    let dev = Device::Cpu;
    let t = |v: &Value| Tensor::from_vec(floats(v), (3, 4), &dev).unwrap();
    let flat = |x: &Tensor| x.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let mut clipped = 0;
    for st in f["steps"].as_array().unwrap() {
        let ts = st["t"].as_u64().unwrap() as usize;
        let (prev, x0) = s.step(&t(&st["eps"]), ts, &t(&st["sample"])).unwrap();
        assert_close(
            &flat(&prev),
            &floats(&st["prev_sample"]),
            1e-5,
            &format!("prev_sample t={ts}"),
        );
        let want_x0 = floats(&st["pred_original_sample"]);
        clipped += want_x0.iter().filter(|v| v.abs() == 1.0).count();
        assert_close(
            &flat(&x0),
            &want_x0,
            1e-5,
            &format!("pred_original_sample t={ts}"),
        );
    }
    assert!(clipped > 0, "the fixture exercises clip_sample");
    let a = &f["add_noise"];
    let tt: Vec<usize> = a["t"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let noisy = s.add_noise(&t(&a["x0"]), &t(&a["noise"]), &tt).unwrap();
    assert_close(&flat(&noisy), &floats(&a["noisy"]), 1e-6, "add_noise");
}

#[test]
fn cosine_warmup_matches_diffusers() {
    let f = fixture();
    let c = &f["cosine"];
    let (w, n) = (
        c["warmup"].as_u64().unwrap() as usize,
        c["total"].as_u64().unwrap() as usize,
    );
    for (step, want) in c["multipliers"].as_array().unwrap().iter().enumerate() {
        let want = want.as_f64().unwrap();
        let got = cosine_with_warmup(step, w, n);
        assert!((got - want).abs() < 1e-12, "step {step}: {got} vs {want}");
    }
}

#[test]
fn exact_noise_predictor_recovers_the_single_data_point() {
    // For data made of one point x*, the optimal noise prediction at (x_t, t) is
    // (x_t - sqrt(abar_t) x*) / sqrt(1 - abar_t); DDIM must then land on x* from any start.
    let s = DdimScheduler::new(DdimConfig::default()).unwrap();
    let dev = Device::Cpu;
    let target: Vec<f32> = (0..30).map(|i| ((i as f32) * 0.37).sin() * 0.9).collect();
    let xs = Tensor::from_vec(target.clone(), (1, 10, 3), &dev).unwrap();
    let mut x = Rng::new(7).normal_tensor(&[1, 10, 3], &dev).unwrap();
    for &t in s.timesteps() {
        let a = s.alphas_cumprod()[t] as f64;
        let eps = ((&x - (&xs * a.sqrt()).unwrap()).unwrap() / (1.0 - a).sqrt()).unwrap();
        x = s.step(&eps, t, &x).unwrap().0;
    }
    let got = x.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_close(&got, &target, 1e-5, "DDIM sample");
}
