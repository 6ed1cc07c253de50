//! Features of small-configuration models (same code paths as the full-size ones) against the
//! reference libraries' own outputs on the same checkpoint files and frames
//! (`scripts/gen_encoder_fixtures.py`).

mod common;

use std::path::{Path, PathBuf};

use dexforge_encoders::resample::{Filter, Interp, interpolate_f32, resize_u8};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

#[test]
fn features_match_the_reference_libraries() {
    let outcomes = common::parity::run_cases(&fixtures());
    assert!(outcomes.len() >= 8, "all fixture cases ran");
    for o in &outcomes {
        println!(
            "{:<45} D={:<5} max|diff|={:.2e} (max|ref|={:.2e})",
            o.name, o.dim, o.max_abs, o.ref_max
        );
        assert!(
            o.ref_max > 1e-2,
            "{}: reference features are not trivially small",
            o.name
        );
        assert!(
            o.max_abs <= 1e-4,
            "{}: max abs difference {} > 1e-4",
            o.name,
            o.max_abs
        );
    }
}

#[test]
fn resizing_matches_pillow_and_torch_exactly() {
    let m = common::parity::manifest(&fixtures());
    let cases = m["resample"].as_array().unwrap();
    let src = common::parity::frames(1, 48, 64);
    let u = |v: &serde_json::Value| v.as_u64().unwrap() as usize;
    let mut n = 0;
    for c in cases {
        let (h, w, oh, ow) = (u(&c["h"]), u(&c["w"]), u(&c["out_h"]), u(&c["out_w"]));
        if c["kind"] == "pil" {
            let filter = if c["filter"] == "bilinear" {
                Filter::Bilinear
            } else {
                Filter::Bicubic
            };
            let want: Vec<u8> = c["data"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as u8)
                .collect();
            let got = resize_u8(&src, h, w, oh, ow, filter);
            let off = got.iter().zip(&want).filter(|(a, b)| a != b).count();
            assert_eq!(
                off, 0,
                "PIL {filter:?} {h}x{w} -> {oh}x{ow}: {off} bytes differ"
            );
        } else {
            let f = |k: &str| -> Vec<f32> {
                c[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap() as f32)
                    .collect()
            };
            let mode = if c["mode"] == "aa" {
                Interp::BicubicAntialias
            } else {
                Interp::BicubicScale(c["scale"].as_f64().unwrap())
            };
            let got = interpolate_f32(&f("src"), u(&c["c"]), h, w, oh, ow, mode);
            let err = got
                .iter()
                .zip(f("data"))
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            assert!(
                err < 1e-5,
                "torch {mode:?} {h}x{w} -> {oh}x{ow}: max abs {err}"
            );
        }
        n += 1;
    }
    assert_eq!(n, 10);
}
