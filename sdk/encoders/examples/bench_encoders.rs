//! Encoder throughput on this machine (not a test): frames/s of the network on preprocessed
//! 224x224 frames at batch 1 and 32, the full `encode` (preprocessing included) at batch 32, and
//! candle's f32 matmul rate as the peak to compare against, and the rate of the encoders' own
//! GEMM on one ViT-B block's products. One JSON object per line.
//!
//!     RAYON_NUM_THREADS=2 cargo run --release -p dexforge-encoders --example bench_encoders -- DIR [REPEATS]
//!
//! `BENCH_ONLY=a,b` limits the run to those encoders. DIR holds the full-size checkpoints of `scripts/gen_encoder_fixtures.py --full`;
//! `scripts/bench_encoders.py` runs this beside torch on the same files and threads.

#[path = "../tests/common/parity.rs"]
mod parity;

use std::time::Instant;

use candle_core::{Device, Tensor};
use dexforge_encoders::{Encoder, EncoderSpec, Frames};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().expect("usage: bench_encoders DIR [REPEATS]"));
    let repeats: usize = args
        .next()
        .map_or(3, |r| r.parse().expect("REPEATS is a number"));
    let only: Option<String> = std::env::var("BENCH_ONLY").ok();
    let dev = Device::Cpu;

    // Matmul peak: square f32 GEMM, best of several.
    let n = 2048;
    let a = Tensor::randn(0f32, 1.0, (n, n), &dev).unwrap();
    let b = Tensor::randn(0f32, 1.0, (n, n), &dev).unwrap();
    let _ = a.matmul(&b).unwrap();
    let best = (0..5)
        .map(|_| {
            let t = Instant::now();
            let _ = a.matmul(&b).unwrap();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    println!(
        "{{\"side\":\"candle\",\"matmul_gflops\":{:.1}}}",
        2.0 * (n as f64).powi(3) / best / 1e9
    );

    // The GEMMs of one ViT-B/16 forward at batch 32 (M = 32 x 197 tokens; qkv, proj, fc1, fc2 of
    // one block), to separate GEMM speed from everything else in the network.
    let m = 32 * 197;
    let shapes = [(768, 2304), (768, 768), (768, 3072), (3072, 768)];
    let mats: Vec<(Tensor, Tensor)> = shapes
        .iter()
        .map(|&(k, n)| {
            (
                Tensor::randn(0f32, 1.0, (m, k), &dev).unwrap(),
                Tensor::randn(0f32, 1.0, (k, n), &dev).unwrap(),
            )
        })
        .collect();
    let flops: f64 = shapes.iter().map(|&(k, n)| 2.0 * (m * k * n) as f64).sum();
    let t = Instant::now();
    for (x, w) in &mats {
        let _ = x.matmul(w).unwrap();
    }
    println!(
        "{{\"side\":\"candle\",\"vit_block_gemm_gflops\":{:.1}}}",
        flops / t.elapsed().as_secs_f64() / 1e9
    );
    // The same products on the kernels the encoders' ViT runs its linear layers on (OpenBLAS
    // with the default features), after one warm-up round.
    let host: Vec<(Vec<f32>, Vec<f32>)> = mats
        .iter()
        .map(|(x, w)| {
            (
                x.flatten_all().unwrap().to_vec1().unwrap(),
                w.flatten_all().unwrap().to_vec1().unwrap(),
            )
        })
        .collect();
    let own = |timed: bool| {
        let t = Instant::now();
        for (&(k, n), (x, w)) in shapes.iter().zip(&host) {
            let mut y = vec![0f32; m * n];
            dexforge_encoders::vit_linear_matmul(&mut y, x, w, (m, k, n));
        }
        if timed {
            println!(
                "{{\"side\":\"candle\",\"vit_block_own_gemm_gflops\":{:.1}}}",
                flops / t.elapsed().as_secs_f64() / 1e9
            );
        }
    };
    own(false);
    own(true);

    for (name, file, heads) in [
        ("dino-vitb16", "vit_dino.pth", 12),
        ("dinov2-vitb14", "vit_dinov2.safetensors", 12),
        ("clip-vitb16", "clip.pt", 12),
        ("r3m-resnet50", "r3m.pt", 12),
    ] {
        if only
            .as_deref()
            .is_some_and(|o| !o.split(',').any(|x| x == name))
        {
            continue;
        }
        let enc = EncoderSpec::named(name)
            .unwrap()
            .with_heads(heads)
            .load(dir.join(file), &dev)
            .unwrap();
        for batch in [1usize, 32] {
            let px = parity::frames(batch, 224, 224);
            let mut chw = Vec::new();
            for i in 0..batch {
                // Same normalised pixels as the torch side: ToTensor + the encoder's Normalize.
                let f = &px[i * 224 * 224 * 3..(i + 1) * 224 * 224 * 3];
                let p = enc.preprocess();
                for c in 0..3 {
                    for j in 0..224 * 224 {
                        chw.push((f[j * 3 + c] as f32 / 255.0 - p.mean[c]) / p.std[c]);
                    }
                }
            }
            let x = Tensor::from_vec(chw, (batch, 3, 224, 224), &dev).unwrap();
            let _ = enc.forward(&x).unwrap();
            let runs = if batch == 1 { repeats * 3 } else { repeats };
            let times: Vec<f64> = (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    let _ = enc.forward(&x).unwrap();
                    t.elapsed().as_secs_f64()
                })
                .collect();
            let fps = batch as f64 / median(times);
            let mut line = format!(
                "{{\"side\":\"candle\",\"encoder\":\"{name}\",\"batch\":{batch},\"fps\":{fps:.3}"
            );
            if batch == 32 {
                let frames = Frames::new(&px, batch, 224, 224).unwrap();
                let t = Instant::now();
                let _ = enc.encode(frames).unwrap();
                line += &format!(
                    ",\"encode_fps\":{:.3}",
                    batch as f64 / t.elapsed().as_secs_f64()
                );
            }
            println!("{line}}}");
        }
    }
}
