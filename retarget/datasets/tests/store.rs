//! Datasets: append without touching completed chunks, survive a recording killed mid-episode.

use dexforge_datasets::store::{CHUNK, Column, Dataset};
use std::collections::BTreeMap;

fn episode(steps: usize, base: f64) -> BTreeMap<String, Column> {
    let mut m = BTreeMap::new();
    m.insert(
        "action".into(),
        Column::F64 {
            tail: vec![3],
            data: (0..steps * 3).map(|i| base + i as f64).collect(),
        },
    );
    m.insert(
        "img".into(),
        Column::U8 {
            tail: vec![2, 2, 3],
            data: (0..steps * 12).map(|i| (i % 251) as u8).collect(),
        },
    );
    m
}

fn read_f64(dir: &std::path::Path, key: &str, len: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let mut c = 0;
    while out.len() < len * 3 {
        let bytes = std::fs::read(dir.join("data").join(key).join(format!("{c}.0"))).unwrap();
        out.extend(
            bytes
                .chunks(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap())),
        );
        c += 1;
    }
    out.truncate(len * 3);
    out
}

#[test]
fn appending_keeps_earlier_episodes_and_interruptions_lose_only_the_partial_one() {
    let dir = std::env::temp_dir().join(format!("dexforge-ds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let first = CHUNK + 10; // spans a full chunk and part of the next
    let mut d = Dataset::open(&dir).unwrap();
    d.append_episode(&episode(first, 0.0)).unwrap();
    let full_chunk = dir.join("data/action/0.0");
    let before = std::fs::read(&full_chunk).unwrap();
    let img0 = std::fs::read(dir.join("data/img/0.0.0.0")).unwrap();

    // A recording killed after writing its chunks but before committing.
    d.write_chunks(&episode(50, 1e6)).unwrap();
    drop(d);
    let mut d = Dataset::open(&dir).unwrap();
    assert_eq!(
        (d.episodes(), d.len()),
        (1, first),
        "the partial episode is not part of the dataset"
    );
    assert_eq!(
        read_f64(&dir, "action", first),
        (0..first * 3).map(|i| i as f64).collect::<Vec<_>>()
    );

    // The next episode continues where the last complete one ended.
    d.append_episode(&episode(20, 5e5)).unwrap();
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.episode_ends(), &[first as i64, first as i64 + 20]);
    let all = read_f64(&dir, "action", first + 20);
    assert_eq!(
        all[first * 3],
        5e5,
        "the second episode starts right after the first"
    );
    assert_eq!(
        &all[..first * 3],
        (0..first * 3)
            .map(|i| i as f64)
            .collect::<Vec<_>>()
            .as_slice()
    );
    assert_eq!(
        std::fs::read(&full_chunk).unwrap(),
        before,
        "a chunk of the first episode alone is untouched"
    );
    assert_eq!(std::fs::read(dir.join("data/img/0.0.0.0")).unwrap(), img0);
    let zarray = std::fs::read_to_string(dir.join("data/action/.zarray")).unwrap();
    assert!(
        zarray.contains(&format!("\"shape\": [{}, 3]", first + 20)),
        "{zarray}"
    );
}

#[test]
fn mismatched_episodes_are_refused() {
    let dir = std::env::temp_dir().join(format!("dexforge-ds-bad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut d = Dataset::open(&dir).unwrap();
    d.append_episode(&episode(5, 0.0)).unwrap();
    let mut other = episode(5, 0.0);
    other.remove("img");
    let e = d.append_episode(&other).unwrap_err().to_string();
    assert!(e.contains("differ"), "{e}");
    let mut uneven = episode(5, 0.0);
    uneven.insert(
        "action".into(),
        Column::F64 {
            tail: vec![3],
            data: vec![0.0; 12],
        },
    );
    assert!(
        d.append_episode(&uneven)
            .unwrap_err()
            .to_string()
            .contains("steps")
    );
}

#[test]
fn read_returns_every_committed_step_across_chunks() {
    let dir = std::env::temp_dir().join(format!("dexforge-read-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut d = Dataset::open(&dir).unwrap();
    let (a, b) = (CHUNK + 7, 40);
    d.append_episode(&episode(a, 0.0)).unwrap();
    d.append_episode(&episode(b, 1e6)).unwrap();
    let d = Dataset::open_existing(&dir).unwrap();
    let Column::F64 { tail, data } = d.read("action").unwrap() else {
        panic!("action is f64")
    };
    assert_eq!(tail, vec![3]);
    let want: Vec<f64> = (0..a * 3)
        .map(|i| i as f64)
        .chain((0..b * 3).map(|i| 1e6 + i as f64))
        .collect();
    assert_eq!(data, want);
    let Column::U8 { data, .. } = d.read("img").unwrap() else {
        panic!("img is u8")
    };
    assert_eq!(data.len(), (a + b) * 12);
    assert_eq!(data[a * 12 + 5], 5);
    assert!(
        d.read("nope")
            .unwrap_err()
            .to_string()
            .contains("no such array")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn lerobot_export_refuses_empty_datasets_bad_fps_and_existing_exports() {
    use dexforge_datasets::lerobot::{LeRobotOptions, export};
    let root = std::env::temp_dir().join(format!("dexforge-lerobot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let opts = |fps| LeRobotOptions {
        fps,
        task: "door".into(),
        robot_type: "adroit".into(),
    };
    let mut d = Dataset::open(&root.join("d.zarr")).unwrap();
    let out = root.join("lerobot");
    let e = export(&d, &out, &opts(100.0)).unwrap_err();
    assert!(e.to_string().contains("no episode"), "{e}");
    d.append_episode(&episode(5, 0.0)).unwrap();
    for fps in [0.0, f64::NAN] {
        assert!(
            export(&d, &out, &opts(fps))
                .unwrap_err()
                .to_string()
                .contains("fps")
        );
    }
    let r = export(&d, &out, &opts(50.0)).unwrap();
    assert_eq!((r.episodes, r.frames, r.data_files), (1, 5, 1));
    assert!(r.features.contains(&"action".to_string()));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["total_frames"], 5);
    assert_eq!(info["fps"], 50.0);
    let before = std::fs::read(out.join("data/chunk-000/file-000.parquet")).unwrap();
    let e = export(&d, &out, &opts(50.0)).unwrap_err();
    assert!(e.to_string().contains("already holds"), "{e}");
    assert_eq!(
        std::fs::read(out.join("data/chunk-000/file-000.parquet")).unwrap(),
        before
    );
    assert!(Dataset::open_existing(&root.join("missing.zarr")).is_err());
    assert!(!root.join("missing.zarr").exists());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn the_schema_of_the_first_episode_is_kept_with_its_names_and_binds_later_ones() {
    use dexforge_datasets::{Dtype, EpisodeBuffer, Feature, Schema, Value};
    let dir = std::env::temp_dir().join(format!("dexforge-schema-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let names = vec!["A_J0".to_string(), "A_J1".to_string()];
    let schema = Schema::new([
        Feature::new("action", Dtype::Float64, &[2]).with_names(names.clone()),
        Feature::new("success", Dtype::Float64, &[]),
    ])
    .unwrap();
    let mut ep = EpisodeBuffer::new(&schema);
    for t in 0..3 {
        ep.add_frame(&[
            ("action", Value::F64(&[t as f64, -(t as f64)])),
            ("success", Value::F64(&[0.0])),
        ])
        .unwrap();
    }
    let mut d = Dataset::open(&dir).unwrap();
    d.append(&ep).unwrap();
    let d = Dataset::open_existing(&dir).unwrap();
    assert_eq!(d.schema(), &schema);
    assert_eq!(
        d.schema().get("action").unwrap().names.as_ref(),
        Some(&names)
    );
    // An episode of another shape is refused and leaves the dataset as it was.
    let other = Schema::new([
        Feature::new("action", Dtype::Float64, &[3]),
        Feature::new("success", Dtype::Float64, &[]),
    ])
    .unwrap();
    let mut bad = EpisodeBuffer::new(&other);
    bad.add_frame(&[
        ("action", Value::F64(&[0.0; 3])),
        ("success", Value::F64(&[0.0])),
    ])
    .unwrap();
    let mut d = Dataset::open(&dir).unwrap();
    let e = d.append(&bad).unwrap_err().to_string();
    assert!(e.contains("differ") && e.contains("action"), "{e}");
    assert_eq!(Dataset::open(&dir).unwrap().len(), 3);
    std::fs::remove_dir_all(&dir).unwrap();
}
