//! The feature cache: what it stores (copy 0 the encoder's features of the stored frames, the
//! augmented copies seeded), that it resumes where it stopped, and that features of other
//! weights, options or episodes are never reused.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use dexforge_datasets::{Dataset, Dtype, EpisodeBuffer, Feature, Schema, Value};
use dexforge_encoders::embed::{EmbedOptions, embed_dataset, pending};
use dexforge_encoders::{Encoder, EncoderSpec, Frames, NativeEncoder};

const H: usize = 40;
const W: usize = 48;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-embed-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A change to a checkpoint's tensors, and the folder the changed file goes to.
type Edit<'a> = (&'a Path, fn(&mut HashMap<String, Tensor>));

/// The small DINO ViT fixture (2 heads, width 32), or its tensors edited by `edit`.
fn encoder(edit: Option<Edit<'_>>) -> NativeEncoder {
    let spec = EncoderSpec::named("dino-vitb16").unwrap().with_heads(2);
    let Some((dir, edit)) = edit else {
        return spec.load(fixture("vit_dino.pth"), &Device::Cpu).unwrap();
    };
    let ckpt = dexforge_encoders::Checkpoint::load(fixture("vit_dino.pth")).unwrap();
    let mut t: HashMap<String, Tensor> = ckpt
        .keys()
        .map(|k| {
            let mut p = ckpt.params("", &Device::Cpu);
            (k.to_string(), p.get_any(k).unwrap())
        })
        .collect();
    edit(&mut t);
    let path = dir.join("edited.safetensors");
    candle_core::safetensors::save(&t, &path).unwrap();
    spec.load(&path, &Device::Cpu).unwrap()
}

/// Frames of episode `ep`, step `i`: a gradient that moves with both.
fn frame(ep: usize, i: usize) -> Vec<u8> {
    (0..H * W * 3)
        .map(|k| ((k / 3 % W) * 5 + (k / 3 / W) * 3 + k % 3 * 60 + ep * 40 + i * 7) as u8)
        .collect()
}

/// Appends episodes of `steps` steps each, camera `top`.
fn append(ds: &mut Dataset, first: usize, steps: &[usize]) {
    let schema = Schema::new([
        Feature::new("action", Dtype::Float64, &[2]),
        Feature::new("img_top", Dtype::Uint8, &[H, W, 3]),
    ])
    .unwrap();
    for (k, &n) in steps.iter().enumerate() {
        let mut ep = EpisodeBuffer::new(&schema);
        for i in 0..n {
            let img = frame(first + k, i);
            ep.add_frame(&[
                ("action", Value::F64(&[i as f64, 0.0])),
                ("img_top", Value::U8(&img)),
            ])
            .unwrap();
        }
        ds.append(&ep).unwrap();
    }
}

fn opts(augment: usize, seed: u64) -> EmbedOptions {
    EmbedOptions {
        cameras: vec!["top".into()],
        augment,
        seed,
        batch: 4,
        ..Default::default()
    }
}

/// Every copy's cached features, copy-major.
fn cached(ds: &Dataset, enc: &dyn Encoder, o: &EmbedOptions) -> Vec<Vec<f32>> {
    let c = ds.embeddings(&o.spec(enc, "top")).unwrap();
    (0..1 + o.augment)
        .map(|k| c.read(k, 0, ds.len()).unwrap())
        .collect()
}

#[test]
fn copy_zero_is_the_encoders_features_and_augmented_copies_are_seeded() {
    let dir = tmp("copies");
    let mut ds = Dataset::open(&dir.join("d.zarr")).unwrap();
    append(&mut ds, 0, &[5, 3]);
    let enc = encoder(None);
    let o = opts(2, 7);
    assert_eq!(pending(&ds, &enc, &o).unwrap(), 3 * 8);
    let mut seen = 0;
    let r = embed_dataset(&ds, &enc, &o, &mut |n| seen += n).unwrap();
    assert_eq!((r.encoded, seen), (24, 24));
    assert_eq!(r.caches[0].2, enc.dim());
    let got = cached(&ds, &enc, &o);
    let frames: Vec<u8> = (0..2)
        .flat_map(|ep| (0..[5, 3][ep]).flat_map(move |i| frame(ep, i)))
        .collect();
    let direct = enc.encode(Frames::new(&frames, 8, H, W).unwrap()).unwrap();
    // Copy 0 is the encoder's features; the cache encodes in batches of 4 and this call all 8
    // frames at once, and a BLAS product's last bits may depend on how many rows it multiplies.
    let worst = got[0]
        .iter()
        .zip(&direct)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(
        got[0].len() == direct.len() && worst < 1e-5,
        "copy 0 off by {worst}"
    );
    assert!(got[1] != got[0] && got[2] != got[0] && got[1] != got[2]);
    // The same seed gives the same copies in another dataset; another seed, others.
    let mut other = Dataset::open(&dir.join("e.zarr")).unwrap();
    append(&mut other, 0, &[5, 3]);
    embed_dataset(&other, &enc, &o, &mut |_| {}).unwrap();
    assert_eq!(cached(&other, &enc, &o), got);
    embed_dataset(&other, &enc, &opts(2, 8), &mut |_| {}).unwrap();
    let reseeded = cached(&other, &enc, &opts(2, 8));
    assert_eq!(reseeded[0], got[0]);
    assert!(reseeded[1] != got[1]);
    // The cache is a zarr v2 array beside the replay buffer, which is unchanged.
    let reopened = Dataset::open_existing(&dir.join("d.zarr")).unwrap();
    assert_eq!(reopened.episodes(), 2);
    assert_eq!(reopened.arrays().len(), 2);
    let caches = reopened.embedding_caches().unwrap();
    assert_eq!(caches.len(), 1);
    assert_eq!((caches[0].dim, caches[0].episodes_done), (enc.dim(), 2));
    assert_eq!(caches[0].spec.encoder, enc.id());
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(caches[0].path.join(".zarray")).unwrap())
            .unwrap();
    assert_eq!(meta["shape"], serde_json::json!([3, 8, enc.dim()]));
    assert_eq!(meta["dtype"], "<f4");
}

#[test]
fn a_run_resumes_at_the_first_episode_not_committed() {
    let dir = tmp("resume");
    let path = dir.join("d.zarr");
    let mut ds = Dataset::open(&path).unwrap();
    append(&mut ds, 0, &[4]);
    let enc = encoder(None);
    let o = opts(1, 0);
    embed_dataset(&ds, &enc, &o, &mut |_| {}).unwrap();
    // Episodes appended later are the only ones encoded on the next run.
    append(&mut ds, 1, &[3, 2]);
    assert_eq!(pending(&ds, &enc, &o).unwrap(), 2 * 5);
    let r = embed_dataset(&ds, &enc, &o, &mut |_| {}).unwrap();
    assert_eq!((r.encoded, r.caches[0].3), (10, 1));
    let resumed = cached(&ds, &enc, &o);
    let mut fresh = Dataset::open(&dir.join("fresh.zarr")).unwrap();
    append(&mut fresh, 0, &[4, 3, 2]);
    embed_dataset(&fresh, &enc, &o, &mut |_| {}).unwrap();
    assert_eq!(resumed, cached(&fresh, &enc, &o));
    // A run stopped after its features of the last episode were written but before they were
    // committed: the attributes still describe two episodes; only the third is redone.
    let cache = ds.embeddings(&o.spec(&enc, "top")).unwrap();
    let attrs_path = cache.path().join(".zattrs");
    let mut attrs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&attrs_path).unwrap()).unwrap();
    attrs["episode_ends"] = serde_json::json!([4, 7]);
    attrs["episodes_done"] = serde_json::json!(2);
    std::fs::write(&attrs_path, attrs.to_string()).unwrap();
    let ds = Dataset::open_existing(&path).unwrap();
    let r = embed_dataset(&ds, &enc, &o, &mut |_| {}).unwrap();
    assert_eq!(r.encoded, 2 * 2);
    assert_eq!(cached(&ds, &enc, &o), resumed);
}

#[test]
fn features_of_other_weights_options_or_episodes_are_never_reused() {
    let dir = tmp("stale");
    let path = dir.join("d.zarr");
    let mut ds = Dataset::open(&path).unwrap();
    append(&mut ds, 0, &[3]);
    let enc = encoder(None);
    embed_dataset(&ds, &enc, &opts(0, 0), &mut |_| {}).unwrap();
    let first = cached(&ds, &enc, &opts(0, 0));
    // Other weights (one bias changed): another id, another cache, encoded afresh.
    let edited = encoder(Some((&dir, |t| {
        let b = t.get("blocks.0.mlp.fc2.bias").unwrap();
        let b = (b + 0.5).unwrap();
        t.insert("blocks.0.mlp.fc2.bias".into(), b);
    })));
    assert_ne!(edited.id(), enc.id());
    assert_eq!(pending(&ds, &edited, &opts(0, 0)).unwrap(), 3);
    embed_dataset(&ds, &edited, &opts(0, 0), &mut |_| {}).unwrap();
    assert_ne!(cached(&ds, &edited, &opts(0, 0)), first);
    assert_eq!(cached(&ds, &enc, &opts(0, 0)), first);
    // Augmented copies or another seed are other caches too.
    assert_eq!(pending(&ds, &enc, &opts(1, 0)).unwrap(), 6);
    assert_eq!(ds.embedding_caches().unwrap().len(), 2);
    // The dataset replaced by another with other episodes: its cache is rebuilt.
    let other = dir.join("other.zarr");
    let mut ds = Dataset::open(&other).unwrap();
    append(&mut ds, 5, &[2]);
    std::fs::rename(path.join("embeddings"), other.join("embeddings")).unwrap();
    assert_eq!(pending(&ds, &enc, &opts(0, 0)).unwrap(), 2);
    let r = embed_dataset(&ds, &enc, &opts(0, 0), &mut |_| {}).unwrap();
    assert_eq!(r.rebuilt, vec!["top".to_string()]);
    let frames: Vec<u8> = (0..2).flat_map(|i| frame(5, i)).collect();
    let direct = enc.encode(Frames::new(&frames, 2, H, W).unwrap()).unwrap();
    assert_eq!(cached(&ds, &enc, &opts(0, 0))[0], direct);
}

#[test]
fn a_camera_the_dataset_lacks_is_named() {
    let dir = tmp("camera");
    let mut ds = Dataset::open(&dir.join("d.zarr")).unwrap();
    append(&mut ds, 0, &[2]);
    let enc = encoder(None);
    let mut o = opts(0, 0);
    o.cameras = vec!["left".into()];
    let e = embed_dataset(&ds, &enc, &o, &mut |_| {}).unwrap_err();
    assert!(
        e.to_string().contains("'left'") && e.to_string().contains("[top]"),
        "{e}"
    );
}
