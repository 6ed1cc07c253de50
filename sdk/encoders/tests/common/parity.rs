//! Shared by the parity test (small fixtures) and the `parity` example (full-size fixtures): runs
//! every case of a `manifest.json` written by `scripts/gen_encoder_fixtures.py`.
#![allow(dead_code)] // each user takes a different part

use std::path::Path;

use candle_core::Device;
use dexforge_encoders::{Encoder, EncoderSpec, Frames};

/// The frames `gen_encoder_fixtures.py` builds: hashed noise over a gradient.
pub fn frames(n: usize, h: usize, w: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(n * h * w * 3);
    for i in 0..n as u64 {
        for y in 0..h as u64 {
            for x in 0..w as u64 {
                for c in 0..3u64 {
                    let hsh =
                        ((x * 73856093) ^ (y * 19349663) ^ ((c * 83492791) ^ (i * 2654435761)))
                            & 0xFFFF_FFFF;
                    let v = ((hsh >> 13) & 127) + ((x + y) * 128) / (w as u64 + h as u64);
                    out.push(v as u8);
                }
            }
        }
    }
    out
}

/// One case's outcome.
pub struct Outcome {
    pub name: String,
    pub dim: usize,
    pub max_abs: f32,
    pub ref_max: f32,
    pub id: String,
}

pub fn manifest(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("manifest.json"))
        .expect("manifest.json (run scripts/gen_encoder_fixtures.py)");
    serde_json::from_str(&text).expect("manifest.json is JSON")
}

/// Runs every encoder case of the manifest in `dir`.
pub fn run_cases(dir: &Path) -> Vec<Outcome> {
    let m = manifest(dir);
    let fr = &m["frames"];
    let (n, h, w) = (
        fr["n"].as_u64().unwrap() as usize,
        fr["height"].as_u64().unwrap() as usize,
        fr["width"].as_u64().unwrap() as usize,
    );
    let pixels = frames(n, h, w);
    let mut out = Vec::new();
    for case in m["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap().to_string();
        let mut spec = EncoderSpec::named(case["encoder"].as_str().unwrap()).unwrap();
        if let Some(heads) = case["heads"].as_u64() {
            spec = spec.with_heads(heads as usize);
        }
        if let Some(f) = case["feature"].as_str().filter(|f| *f != "pool") {
            spec = spec.with_feature(f.parse().unwrap());
        }
        if let Some(p) = case["pos_resize"].as_str() {
            spec = spec.with_pos_resize(p.parse().unwrap());
        }
        let enc = spec
            .load(dir.join(case["checkpoint"].as_str().unwrap()), &Device::Cpu)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let want: Vec<f32> = case["features"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let dim = case["dim"].as_u64().unwrap() as usize;
        assert_eq!(enc.dim(), dim, "{name}: reported dimension");
        let got = enc
            .encode(Frames::new(&pixels, n, h, w).unwrap())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(got.len(), want.len(), "{name}: feature count");
        let max_abs = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        let ref_max = want.iter().map(|v| v.abs()).fold(0f32, f32::max);
        out.push(Outcome {
            name,
            dim,
            max_abs,
            ref_max,
            id: enc.id().to_string(),
        });
    }
    out
}
