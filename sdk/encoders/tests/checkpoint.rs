//! Checkpoint refusals (missing, extra, misshapen tensors name the key and the shapes), prefix
//! handling, frame checks and the stability of encoder ids.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use dexforge_encoders::{Encoder, EncoderSpec, Error, Frames};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn dinov2() -> EncoderSpec {
    EncoderSpec::named("dinov2-vitb14").unwrap().with_heads(2)
}

/// Writes the DINOv2 fixture's tensors, edited by `edit`, to a fresh safetensors file.
fn edited(tag: &str, edit: impl FnOnce(&mut HashMap<String, Tensor>)) -> PathBuf {
    let mut t =
        candle_core::safetensors::load(fixture("vit_dinov2.safetensors"), &Device::Cpu).unwrap();
    edit(&mut t);
    let dir = std::env::temp_dir().join(format!("dexforge-encoders-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("edited.safetensors");
    candle_core::safetensors::save(&t, &path).unwrap();
    path
}

fn load_err(path: &Path) -> Error {
    match dinov2().load(path, &Device::Cpu) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => e,
    }
}

#[test]
fn a_missing_tensor_is_refused_by_key() {
    let p = edited("missing", |t| {
        t.remove("blocks.1.mlp.fc2.bias");
    });
    let e = load_err(&p);
    assert!(
        matches!(&e, Error::Missing { key, .. } if key == "blocks.1.mlp.fc2.bias"),
        "{e}"
    );
    assert!(e.to_string().contains("blocks.1.mlp.fc2.bias"), "{e}");
}

#[test]
fn an_extra_tensor_is_refused_with_its_shape() {
    let p = edited("extra", |t| {
        t.insert(
            "blocks.0.attn.q_norm.weight".into(),
            Tensor::zeros(7, candle_core::DType::F32, &Device::Cpu).unwrap(),
        );
    });
    let e = load_err(&p);
    assert!(
        matches!(&e, Error::Extra { keys, .. } if keys == &["blocks.0.attn.q_norm.weight [7]"]),
        "{e}"
    );
}

#[test]
fn a_misshapen_tensor_names_both_shapes() {
    let p = edited("shape", |t| {
        t.insert(
            "blocks.1.attn.proj.weight".into(),
            Tensor::zeros((32, 31), candle_core::DType::F32, &Device::Cpu).unwrap(),
        );
    });
    let e = load_err(&p);
    let msg = e.to_string();
    assert!(
        matches!(&e, Error::Shape { key, expected, found, .. }
        if key == "blocks.1.attn.proj.weight" && expected == &[32, 32] && found == &[32, 31]),
        "{msg}"
    );
    assert!(
        msg.contains("[32, 31]") && msg.contains("[32, 32]"),
        "{msg}"
    );
}

#[test]
fn known_unused_keys_are_accepted() {
    // DINOv2 hub files carry `mask_token`; timm files with a classifier carry `head.*`; MAE
    // (VC-1) files carry the decoder.
    let p = edited("ignored", |t| {
        t.insert(
            "decoder_embed.weight".into(),
            Tensor::zeros((16, 32), candle_core::DType::F32, &Device::Cpu).unwrap(),
        );
        t.insert(
            "mask_token".into(),
            Tensor::zeros((1, 32), candle_core::DType::F32, &Device::Cpu).unwrap(),
        );
        t.insert(
            "head.weight".into(),
            Tensor::zeros((10, 32), candle_core::DType::F32, &Device::Cpu).unwrap(),
        );
    });
    dinov2().load(&p, &Device::Cpu).unwrap();
}

#[test]
fn prefixes_are_found_and_an_explicit_wrong_one_is_refused() {
    // R3M's file nests its state dict under "r3m" with `module.convnet.` keys and a language
    // head beside it; the open_clip file holds the text tower beside `visual.`.
    EncoderSpec::named("r3m-resnet50")
        .unwrap()
        .load(fixture("r3m.pt"), &Device::Cpu)
        .unwrap();
    EncoderSpec::named("clip-vitb16")
        .unwrap()
        .with_heads(2)
        .load(fixture("clip.pt"), &Device::Cpu)
        .unwrap();
    let mut spec = EncoderSpec::named("r3m-resnet50").unwrap();
    spec.prefix = Some("convnet.".into());
    let e = spec
        .load(fixture("r3m.pt"), &Device::Cpu)
        .err()
        .expect("wrong prefix accepted");
    assert!(
        e.to_string().contains("convnet.layer1.0.conv1.weight"),
        "{e}"
    );
    // A ViT spec on a ResNet file says what it looked for.
    let e = dinov2()
        .load(fixture("r3m.pt"), &Device::Cpu)
        .err()
        .expect("ResNet file taken as ViT");
    assert!(e.to_string().contains("patch_embed.proj.weight"), "{e}");
}

#[test]
fn an_unreadable_file_is_an_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("dexforge-encoders-{}-bad", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("garbage.pt");
    std::fs::write(&p, b"not a zip").unwrap();
    let e = dinov2()
        .load(&p, &Device::Cpu)
        .err()
        .expect("garbage accepted");
    assert!(e.to_string().contains("garbage.pt"), "{e}");
}

#[test]
fn a_checkpoint_linked_to_dev_zero_is_refused_at_once_naming_it() {
    let dir = std::env::temp_dir().join(format!("dexforge-encoders-{}-zero", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["zero.safetensors", "zero.pt"] {
        let p = dir.join(name);
        let _ = std::fs::remove_file(&p);
        std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
        let started = std::time::Instant::now();
        let e = load_err(&p).to_string();
        assert!(
            e.contains(name) && e.contains("a character device, not a file: refused"),
            "{e}"
        );
        assert!(
            e.contains("a checkpoint is read whole, at most 8 GiB"),
            "{e}"
        );
        assert!(started.elapsed().as_secs() < 5, "{name}");
    }
}

#[test]
fn frames_of_the_wrong_size_are_refused() {
    let px = vec![0u8; 2 * 10 * 12 * 3 - 1];
    let e = Frames::new(&px, 2, 10, 12).unwrap_err();
    assert!(e.to_string().contains("719 bytes"), "{e}");
}

#[test]
fn the_id_tracks_weights_feature_and_preprocessing() {
    let dev = Device::Cpu;
    let base = EncoderSpec::named("dino-vitb16").unwrap().with_heads(2);
    let a = base.load(fixture("vit_dino.pth"), &dev).unwrap();
    let again = base.load(fixture("vit_dino.pth"), &dev).unwrap();
    assert_eq!(a.id(), again.id());
    let mean = base
        .clone()
        .with_feature("mean".parse().unwrap())
        .load(fixture("vit_dino.pth"), &dev)
        .unwrap();
    assert_ne!(a.id(), mean.id());
    let mut flipped = base.clone();
    flipped.preprocess.vflip = true;
    let flipped = flipped.load(fixture("vit_dino.pth"), &dev).unwrap();
    assert_ne!(a.id(), flipped.id());
    let p = edited("id", |t| {
        let w = t["norm.bias"].affine(1.0, 0.5).unwrap();
        t.insert("norm.bias".into(), w);
    });
    let b = dinov2().load(&p, &dev).unwrap();
    let b0 = dinov2()
        .load(fixture("vit_dinov2.safetensors"), &dev)
        .unwrap();
    assert_ne!(b.id(), b0.id());
    let timm_pos = dinov2().with_pos_resize("timm".parse().unwrap());
    assert_ne!(
        timm_pos
            .load(fixture("vit_dinov2.safetensors"), &dev)
            .unwrap()
            .id(),
        b0.id()
    );
    // The flip is applied: an image and its mirror give the same features with and without it.
    let px = common_frames();
    let mirrored: Vec<u8> = px.chunks_exact(40 * 3).rev().flatten().copied().collect();
    let f1 = a.encode(Frames::new(&px, 1, 30, 40).unwrap()).unwrap();
    let f2 = flipped
        .encode(Frames::new(&mirrored, 1, 30, 40).unwrap())
        .unwrap();
    assert_eq!(f1, f2);
    assert_ne!(
        f1,
        a.encode(Frames::new(&mirrored, 1, 30, 40).unwrap())
            .unwrap()
    );
}

fn common_frames() -> Vec<u8> {
    (0..30 * 40 * 3).map(|i| ((i * 37) % 251) as u8).collect()
}

#[test]
fn non_finite_or_overflowing_weights_are_refused_naming_the_tensor() {
    for (tag, value) in [("nan", f32::NAN), ("inf", f32::INFINITY), ("huge", 3e38)] {
        let p = edited(tag, |t| {
            let w = &t["blocks.1.mlp.fc1.weight"];
            let mut v = w.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            v[5] = value;
            let edited = Tensor::from_vec(v, w.dims(), &Device::Cpu).unwrap();
            t.insert("blocks.1.mlp.fc1.weight".into(), edited);
        });
        let msg = load_err(&p).to_string();
        assert!(
            msg.contains("`blocks.1.mlp.fc1.weight`") && msg.contains("at index 5"),
            "{tag}: {msg}"
        );
    }
}
