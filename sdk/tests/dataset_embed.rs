//! `dexforge dataset embed`: an encoder's features cached in the dataset, resumed on a second
//! run, and refused for a camera the dataset lacks.

mod common;

use std::path::PathBuf;

use common::{dexforge, tmp};
use dexforge::datasets::{Dataset, Dtype, EpisodeBuffer, Feature, Schema, Value};
use dexforge::encoders::{Encoder, EncoderSpec, Frames, candle_core::Device};

fn weights() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("encoders/tests/fixtures/vit_dino.pth")
}

fn frame(ep: usize, i: usize) -> Vec<u8> {
    (0..20 * 24 * 3)
        .map(|k| (k * 7 + ep * 50 + i * 11) as u8)
        .collect()
}

fn append(ds: &mut Dataset, ep: usize, steps: usize) {
    let schema = Schema::new([
        Feature::new("action", Dtype::Float64, &[1]),
        Feature::new("img_top", Dtype::Uint8, &[20, 24, 3]),
    ])
    .unwrap();
    let mut e = EpisodeBuffer::new(&schema);
    for i in 0..steps {
        let img = frame(ep, i);
        e.add_frame(&[("action", Value::F64(&[0.0])), ("img_top", Value::U8(&img))])
            .unwrap();
    }
    ds.append(&e).unwrap();
}

#[test]
fn embed_caches_features_resumes_and_names_a_missing_camera() {
    let dir = tmp("embed");
    let path = dir.join("d.zarr");
    let mut ds = Dataset::open(&path).unwrap();
    append(&mut ds, 0, 3);
    let w = weights();
    let p = path.to_str().unwrap();
    let args = [
        "dataset",
        "embed",
        p,
        "--encoder",
        "dino-vitb16",
        "--weights",
        w.to_str().unwrap(),
        "--heads",
        "2",
        "--cameras",
        "top",
        "--augment",
        "2",
        "--seed",
        "5",
    ];
    let (code, out, err) = dexforge(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("camera top: 3 copies x 3 steps x 32 features"),
        "{out}"
    );
    assert!(out.contains("9 frames encoded"), "{out}");
    let enc = EncoderSpec::named("dino-vitb16")
        .unwrap()
        .with_heads(2)
        .load(&w, &Device::Cpu)
        .unwrap();
    let opts = dexforge::encoders::embed::EmbedOptions {
        cameras: vec!["top".into()],
        augment: 2,
        seed: 5,
        ..Default::default()
    };
    let cache = ds.embeddings(&opts.spec(&enc, "top")).unwrap();
    let frames: Vec<u8> = (0..3).flat_map(|i| frame(0, i)).collect();
    let direct = enc
        .encode(Frames::new(&frames, 3, 20, 24).unwrap())
        .unwrap();
    // The same features, up to the last bits that a BLAS product's batch size can move.
    let cached = cache.read(0, 0, 3).unwrap();
    assert_eq!(cached.len(), direct.len());
    let worst = cached
        .iter()
        .zip(&direct)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(worst < 1e-5, "cached features off by {worst}");
    // A new episode: the next run encodes only its frames.
    append(&mut ds, 1, 2);
    let (code, out, err) = dexforge(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("1 episodes already cached") && out.contains("6 frames encoded"),
        "{out}"
    );
    let mut bad = args.to_vec();
    bad[args.len() - 5] = "left";
    let (code, _, err) = dexforge(&bad);
    assert_eq!(code, 1);
    assert!(
        err.contains("no frames of camera 'left'") && err.contains("[top]"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
