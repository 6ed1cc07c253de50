//! dexforge's half of `scripts/gpu-check.sh`: the encoders and policies on a device against the
//! CPU, the DiT's chunk latency and training step on that device, and which EGL device renders.
//! One JSON object per line; `scripts/gpu_check.py` reads them and prints the table.
//!
//!     cargo run --release -p dexforge-eval --features cuda --example gpu_check -- \
//!         --device cuda [--save DIR] [--iters 10] [--fixtures sdk/encoders/tests/fixtures]
//!
//! `--device cpu` runs the same code with the CPU on both sides (the check's dry run).
//! `--save DIR` writes the DiT's weights and inputs there (`scripts/dit_torch.py` loads them).
//! The parity cases: every encoder of the committed fixtures' manifest (random small weights,
//! the frames of `scripts/gen_encoder_fixtures.py`), the MLP on a batch of 50 observations and
//! the paper's DiT (width 512, 6 + 6 blocks) sampling one 8-step chunk from the same noise.

#[path = "../../encoders/tests/common/parity.rs"]
mod parity;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dexforge_encoders::{Encoder, EncoderSpec, Frames};
use dexforge_policies::{
    Device, DitConfig, DitPolicy, DitTrainConfig, DitTrainer, MlpConfig, MlpPolicy, Rng, Tensor,
};
use serde_json::json;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

struct Args {
    device: String,
    save: Option<PathBuf>,
    iters: usize,
    fixtures: PathBuf,
}

fn args() -> Res<Args> {
    let mut a = Args {
        device: "cuda".into(),
        save: None,
        iters: 10,
        fixtures: Path::new(env!("CARGO_MANIFEST_DIR")).join("../encoders/tests/fixtures"),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--device" => a.device = value()?,
            "--save" => a.save = Some(value()?.into()),
            "--iters" => a.iters = value()?.parse().map_err(|e| format!("--iters: {e}"))?,
            "--fixtures" => a.fixtures = value()?.into(),
            _ => {
                return Err(format!(
                    "unknown argument '{flag}' (--device, --save, --iters, --fixtures)"
                )
                .into());
            }
        }
    }
    if a.iters == 0 {
        return Err("--iters must be at least 1".into());
    }
    Ok(a)
}

/// The device `name` names, refused with the reason when this machine cannot open it.
fn device(name: &str) -> Res<Device> {
    let ordinal = match name {
        "cpu" => return Ok(Device::Cpu),
        "cuda" => 0,
        _ => name
            .strip_prefix("cuda:")
            .and_then(|n| n.parse().ok())
            .ok_or(format!("--device '{name}': use cpu, cuda or cuda:N"))?,
    };
    #[cfg(feature = "cuda")]
    dexforge_eval::cuda::probe(ordinal).map_err(|why| format!("--device '{name}': {why}"))?;
    #[cfg(not(feature = "cuda"))]
    return Err(format!(
        "--device '{name}' (GPU {ordinal}): this build has no CUDA support (build with --features cuda)"
    )
    .into());
    #[cfg(feature = "cuda")]
    Ok(Device::new_cuda(ordinal)?)
}

fn values(t: &Tensor) -> Res<Vec<f32>> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> Res<f32> {
    if a.len() != b.len() {
        return Err(format!("{} values against {}", a.len(), b.len()).into());
    }
    Ok(a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0f32, f32::max))
}

fn parity(what: &str, cpu: &[f32], dev: &[f32]) -> Res<()> {
    let scale = cpu.iter().map(|v| v.abs()).fold(0f32, f32::max);
    println!(
        "{}",
        json!({"kind": "parity", "what": what, "max_abs_diff": max_abs_diff(cpu, dev)?,
               "max_abs": scale, "values": cpu.len()})
    );
    Ok(())
}

fn encoders(dir: &Path, dev: &Device) -> Res<()> {
    if !dir.join("manifest.json").is_file() {
        return Err(format!(
            "no encoder fixtures: {} has no manifest.json",
            dir.display()
        )
        .into());
    }
    let m = parity::manifest(dir);
    let fr = &m["frames"];
    let dim = |k: &str| {
        fr[k]
            .as_u64()
            .map(|v| v as usize)
            .ok_or(format!("frames.{k}"))
    };
    let (n, h, w) = (dim("n")?, dim("height")?, dim("width")?);
    let pixels = parity::frames(n, h, w);
    for case in m["cases"].as_array().ok_or("manifest: no cases")? {
        let field = |k: &str| case[k].as_str().ok_or(format!("manifest case: no {k}"));
        let mut spec = EncoderSpec::named(field("encoder")?)?;
        if let Some(heads) = case["heads"].as_u64() {
            spec = spec.with_heads(heads as usize);
        }
        if let Some(f) = case["feature"].as_str().filter(|f| *f != "pool") {
            spec = spec.with_feature(f.parse()?);
        }
        if let Some(p) = case["pos_resize"].as_str() {
            spec = spec.with_pos_resize(p.parse()?);
        }
        let ckpt = dir.join(field("checkpoint")?);
        let frames = Frames::new(&pixels, n, h, w)?;
        let cpu = spec.load(&ckpt, &Device::Cpu)?.encode(frames)?;
        let on_dev = spec.load(&ckpt, dev)?.encode(frames)?;
        parity(&format!("encoder {}", field("name")?), &cpu, &on_dev)?;
    }
    Ok(())
}

fn mlp(dev: &Device, tmp: &Path) -> Res<()> {
    let cpu = MlpPolicy::new(MlpConfig::new(768, 30, 30), 0, &Device::Cpu)?;
    let dir = tmp.join("mlp");
    std::fs::create_dir_all(&dir)?;
    cpu.save(&dir)?;
    let on_dev = MlpPolicy::load(&dir, dev)?;
    let mut r = Rng::new(3);
    let f = r.normal_tensor(&[50, 768], &Device::Cpu)?;
    let p = r.normal_tensor(&[50, 30], &Device::Cpu)?;
    let a = values(&cpu.act_batch(&f, &p)?)?;
    let b = values(&on_dev.act_batch(&f.to_device(dev)?, &p.to_device(dev)?)?)?;
    parity("policy mlp (50 observations)", &a, &b)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn dit(dev: &Device, save: &Path, iters: usize) -> Res<()> {
    let cpu = DitPolicy::new(DitConfig::new(768 + 30, 30), 0, &Device::Cpu)?;
    std::fs::create_dir_all(save)?;
    cpu.save(save)?;
    let mut r = Rng::new(1);
    let obs = r.normal_tensor(&[1, 2, 798], &Device::Cpu)?;
    let noise = r.normal_tensor(&[1, 10, 30], &Device::Cpu)?;
    let io: HashMap<String, Tensor> = [
        ("obs".to_string(), obs.clone()),
        ("noise".to_string(), noise.clone()),
    ]
    .into();
    candle_core::safetensors::save(&io, save.join("inputs.safetensors"))?;
    let on_dev = DitPolicy::load(save, dev)?;
    let (obs_d, noise_d) = (obs.to_device(dev)?, noise.to_device(dev)?);
    let a = values(&cpu.sample(&obs, &noise)?)?;
    let chunk = values(&on_dev.sample(&obs_d, &noise_d)?)?;
    parity("policy dit (one 8-step chunk)", &a, &chunk)?;
    let mut ms = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t = Instant::now();
        std::hint::black_box(values(&on_dev.sample(&obs_d, &noise_d)?)?);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    println!(
        "{}",
        json!({"kind": "dit_chunk", "median_ms": median(ms.clone()), "ms": ms, "chunk": chunk})
    );
    // One training step of the paper's configuration at batch 64: forward, backward, Adam.
    let mut trainer = DitTrainer::new(on_dev, DitTrainConfig::default(), 0)?;
    let obs = r.normal_tensor(&[64, 2, 798], dev)?;
    let actions = r.normal_tensor(&[64, 10, 30], dev)?;
    trainer.train_step(&obs, &actions)?;
    let mut ms = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t = Instant::now();
        trainer.train_step(&obs, &actions)?;
        dev.synchronize()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    println!(
        "{}",
        json!({"kind": "dit_train_step", "batch": 64, "median_ms": median(ms.clone()), "ms": ms})
    );
    Ok(())
}

fn egl() {
    let line = match dexforge_envs::render::gl_device() {
        Ok(d) => {
            json!({"kind": "egl", "vendor": d.vendor, "renderer": d.renderer, "gpu": d.is_gpu()})
        }
        Err(e) => json!({"kind": "egl", "error": e.to_string()}),
    };
    println!("{line}");
}

fn main() {
    if let Err(e) = run() {
        println!("{}", json!({"kind": "error", "error": e.to_string()}));
        eprintln!("gpu_check: {e}");
        std::process::exit(1);
    }
}

fn run() -> Res<()> {
    let a = args()?;
    let dev = device(&a.device)?;
    println!("{}", json!({"kind": "device", "device": a.device}));
    let tmp = std::env::temp_dir().join(format!("dexforge-gpu-check-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let save = a.save.clone().unwrap_or_else(|| tmp.join("dit"));
    let result = (|| {
        encoders(&a.fixtures, &dev)?;
        mlp(&dev, &tmp)?;
        dit(&dev, &save, a.iters)
    })();
    let _ = std::fs::remove_dir_all(&tmp);
    egl();
    result
}
