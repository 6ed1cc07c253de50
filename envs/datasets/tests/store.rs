//! Datasets: append without touching completed chunks, survive a recording killed mid-episode;
//! zarr v3 stores as v2 ones, in their own format.

use dexforge_datasets::Column;
use dexforge_datasets::ZarrFormat;
use dexforge_datasets::store::{CHUNK, Dataset};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

fn read_f64(dir: &std::path::Path, key: &str) -> Vec<f64> {
    match Dataset::open_existing(dir).unwrap().read(key).unwrap() {
        Column::F64 { data, .. } => data,
        other => panic!("{key} is {other:?}"),
    }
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
        read_f64(&dir, "action"),
        (0..first * 3).map(|i| i as f64).collect::<Vec<_>>()
    );

    // The next episode continues where the last complete one ended.
    d.append_episode(&episode(20, 5e5)).unwrap();
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.episode_ends(), &[first as i64, first as i64 + 20]);
    let all = read_f64(&dir, "action");
    assert_eq!(all.len(), (first + 20) * 3);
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
    let zarray: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("data/action/.zarray")).unwrap())
            .unwrap();
    assert_eq!(zarray["shape"], serde_json::json!([first + 20, 3]));
    // Compressed as Diffusion Policy's ReplayBuffer compresses by default.
    assert_eq!(zarray["compressor"]["id"], "blosc");
    assert_eq!(zarray["compressor"]["cname"], "lz4");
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
        video: false,
        rename: Vec::new(),
    };
    let mut d = Dataset::open(&root.join("d.zarr")).unwrap();
    let out = root.join("lerobot");
    let e = export(&d, &out, &opts(100), &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("no episode"), "{e}");
    d.append_episode(&episode(5, 0.0)).unwrap();
    let e = export(&d, &out, &opts(0), &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("fps"), "{e}");
    let r = export(&d, &out, &opts(50), &mut |_| {}).unwrap();
    assert_eq!((r.episodes, r.frames, r.data_files), (1, 5, 1));
    assert!(r.features.contains(&"action".to_string()));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["total_frames"], 5);
    assert_eq!(info["fps"], 50);
    let before = std::fs::read(out.join("data/chunk-000/file-000.parquet")).unwrap();
    let e = export(&d, &out, &opts(50), &mut |_| {}).unwrap_err();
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

/// Checks that opening each store fails with the message given and leaves it as it was.
fn refused_untouched(cases: &[(&PathBuf, &str)]) {
    for (dir, want) in cases {
        let before = snapshot(dir);
        let e = Dataset::open(dir).err().expect("refused").to_string();
        assert!(e.contains(want), "{}: {e}", dir.display());
        assert_eq!(snapshot(dir), before, "{} was modified", dir.display());
    }
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &std::path::Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.insert(p.display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn stores_it_cannot_interpret_are_refused_with_the_reason_and_left_untouched() {
    let root = std::env::temp_dir().join(format!("dexforge-refuse-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let make = |name: &str| {
        let dir = root.join(name);
        let mut d = Dataset::open(&dir).unwrap();
        d.append_episode(&episode(5, 0.0)).unwrap();
        dir
    };
    let edit = |file: std::path::PathBuf, f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        f(&mut v);
        std::fs::write(&file, v.to_string()).unwrap();
    };
    let codec = make("codec");
    edit(codec.join("data/action/.zarray"), &|v| {
        v["compressor"] = serde_json::json!({"id": "no-such-codec"})
    });
    let short = make("short");
    edit(short.join("data/action/.zarray"), &|v| {
        v["shape"] = serde_json::json!([3, 3])
    });
    let order = make("order");
    std::fs::write(
        order.join("meta/episode_ends/1"),
        std::fs::read(order.join("meta/episode_ends/0")).unwrap(),
    )
    .unwrap();
    edit(order.join("meta/episode_ends/.zarray"), &|v| {
        v["shape"] = serde_json::json!([1025]);
        v["chunks"] = serde_json::json!([1024]);
    });
    let v3 = root.join("v3");
    std::fs::create_dir_all(&v3).unwrap();
    std::fs::write(
        v3.join("zarr.json"),
        r#"{"zarr_format": 3, "node_type": "group"}"#,
    )
    .unwrap();
    let other = root.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "not a dataset").unwrap();
    refused_untouched(&[
        (&codec, "data/action"),
        (&short, "fewer steps than meta/episode_ends"),
        (&order, "before the one it follows"),
        (&v3, "v3/data/zarr.json"),
        (&other, "no .zgroup or zarr.json"),
    ]);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn any_numeric_dtype_is_read_and_appended_in_its_own_dtype() {
    use dexforge_datasets::{Dtype, EpisodeBuffer, Feature, Schema, Value};
    let dir = std::env::temp_dir().join(format!("dexforge-dtypes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let schema = Schema::new([
        Feature::new("pose", Dtype::Float32, &[2]),
        Feature::new("done", Dtype::Bool, &[]),
        Feature::new("count", Dtype::Int16, &[]),
    ])
    .unwrap();
    let mut ep = EpisodeBuffer::new(&schema);
    for t in 0..300 {
        let x = t as f64 * 0.1;
        ep.add_frame(&[
            ("pose", Value::F64(&[x, -x])),
            ("done", Value::F64(&[(t % 2) as f64])),
            ("count", Value::F64(&[t as f64 - 100.0])),
        ])
        .unwrap();
    }
    // Values the dtype cannot hold are refused when the frame is added.
    for (frame, want) in [
        (
            [
                ("pose", [0.0, 0.0].as_slice()),
                ("done", &[0.5]),
                ("count", &[0.0]),
            ],
            "not a boolean",
        ),
        (
            [
                ("pose", [0.0, 0.0].as_slice()),
                ("done", &[1.0]),
                ("count", &[1e6]),
            ],
            "1000000 is not a value of int16",
        ),
    ] {
        let frame: Vec<(&str, Value)> = frame.iter().map(|(k, v)| (*k, Value::F64(v))).collect();
        let e = ep.add_frame(&frame).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
    let mut d = Dataset::open(&dir).unwrap();
    d.append(&ep).unwrap();
    d.append(&ep).unwrap();
    let d = Dataset::open_existing(&dir).unwrap();
    let dtypes: Vec<String> = d.arrays().into_iter().map(|a| a.2).collect();
    assert_eq!(dtypes, ["<i2", "|b1", "<f4"]);
    let Column::F64 { data, .. } = d.read("pose").unwrap() else {
        panic!("pose holds reals")
    };
    assert_eq!(data.len(), 2 * 300 * 2);
    assert_eq!(
        data[2 * 301],
        (0.1f64 as f32) as f64,
        "float32 keeps float32 rounding"
    );
    let Column::F64 { data, .. } = d.read("done").unwrap() else {
        panic!("done holds reals")
    };
    assert_eq!(&data[298..302], &[0.0, 1.0, 0.0, 1.0]);
    let Column::F64 { data, .. } = d.read("count").unwrap() else {
        panic!("count holds reals")
    };
    assert_eq!((data[0], data[599]), (-100.0, 199.0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn appends_from_two_handles_follow_one_another_and_lose_no_episode() {
    let dir = std::env::temp_dir().join(format!("dexforge-ds-lock-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // Two recordings open the store, then commit in turn: the second takes in the first's
    // episode instead of writing over it as "episode 1".
    let mut a = Dataset::open(&dir).unwrap();
    let mut b = Dataset::open(&dir).unwrap();
    a.append_episode(&episode(3, 0.0)).unwrap();
    b.append_episode(&episode(4, 10.0)).unwrap();
    assert_eq!((b.episodes(), b.len()), (2, 7));
    let d = Dataset::open_existing(&dir).unwrap();
    assert_eq!(d.episode_ends(), [3, 7]);
    assert_eq!(read_f64(&dir, "action")[9], 10.0);
    // While a writer holds the store, the lock file names it.
    let holder = std::fs::read_to_string(dir.join(".dexforge-lock")).unwrap();
    assert!(
        holder.contains(&format!("process {}", std::process::id())),
        "{holder}"
    );
}

#[test]
fn a_failed_append_removes_the_chunks_it_wrote_past_the_committed_steps() {
    // v2 keeps chunks beside the metadata, v3 under `c/`.
    for (format, chunk_dir) in [(ZarrFormat::V2, ""), (ZarrFormat::V3, "c")] {
        let dir =
            std::env::temp_dir().join(format!("dexforge-ds-fail-{format}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut d = Dataset::open_or_create(&dir, format).unwrap();
        d.append_episode(&episode(10, 0.0)).unwrap();
        // The image array's folder turns into a file: the episode's image chunks cannot be
        // written, after its action chunks (written first) were.
        std::fs::rename(dir.join("data/img"), dir.join("img.moved")).unwrap();
        std::fs::write(dir.join("data/img"), b"in the way").unwrap();
        assert!(d.append_episode(&episode(3 * CHUNK, 1e6)).is_err());
        let mut chunks: Vec<String> = std::fs::read_dir(dir.join("data/action").join(chunk_dir))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| !n.starts_with('.') && n != "zarr.json" && n != "c")
            .collect();
        chunks.sort();
        let first = if format == ZarrFormat::V2 { "0.0" } else { "0" };
        assert_eq!(
            chunks,
            [first],
            "v{format}: chunks past the committed steps stay"
        );
        std::fs::remove_file(dir.join("data/img")).unwrap();
        std::fs::rename(dir.join("img.moved"), dir.join("data/img")).unwrap();
        // The dataset goes on from its committed episode.
        d.append_episode(&episode(2, 5.0)).unwrap();
        drop(d);
        let d = Dataset::open_existing(&dir).unwrap();
        assert_eq!((d.episodes(), d.len()), (2, 12));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn episode_ends_past_their_stored_chunks_are_refused_before_anything_is_allocated() {
    let dir = std::env::temp_dir().join(format!("dexforge-ds-ends-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut d = Dataset::open(&dir).unwrap();
    d.append_episode(&episode(3, 0.0)).unwrap();
    drop(d);
    let meta = dir.join("meta/episode_ends/.zarray");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta).unwrap()).unwrap();
    v["shape"] = serde_json::json!([100_000_000_000u64]);
    std::fs::write(&meta, v.to_string()).unwrap();
    let e = Dataset::open_existing(&dir).err().unwrap().to_string();
    assert!(e.contains("episode_ends") && e.contains("chunks"), "{e}");
}

#[test]
fn every_chunk_is_written_and_a_missing_one_is_refused_by_name_without_touching_the_store() {
    use dexforge_datasets::store::EVERY_CHUNK_STORED;
    let dir = std::env::temp_dir().join(format!("dexforge-ds-chunks-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut d = Dataset::open(&dir).unwrap();
    // Chunks of fill values (zeros) are written too.
    let mut zeros = episode(CHUNK + 10, 0.0);
    if let Some(Column::F64 { data, .. }) = zeros.get_mut("action") {
        data.fill(0.0);
    }
    d.append_episode(&zeros).unwrap();
    d.append_episode(&episode(5, 1.0)).unwrap();
    assert!(dir.join("data/action/0.0").is_file() && dir.join("data/action/1.0").is_file());
    assert!(dir.join("data/img/0.0.0.0").is_file());
    // The attributes say so, and keep saying so when a caller replaces them.
    d.set_attrs(&serde_json::json!({"task": "door"})).unwrap();
    let attrs = d.attrs().unwrap();
    assert_eq!(
        (attrs[EVERY_CHUNK_STORED].clone(), attrs["task"].clone()),
        (true.into(), "door".into())
    );
    let mut writer = Dataset::open_existing(&dir).unwrap();
    drop(d);
    std::fs::remove_file(dir.join("data/action/1.0")).unwrap();
    let before = snapshot(&dir);
    let e = Dataset::open_existing(&dir).err().unwrap().to_string();
    assert!(
        e.contains("data/action") && e.contains("1.0") && e.contains("missing"),
        "{e}"
    );
    let e = Dataset::open(&dir).err().unwrap().to_string();
    assert!(e.contains("data/action") && e.contains("1.0"), "{e}");
    // A handle opened before the chunk went missing refuses to append on top of it.
    let e = writer
        .append_episode(&episode(3, 2.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("data/action") && e.contains("1.0"), "{e}");
    let mut after = snapshot(&dir);
    after.retain(|k, _| !k.ends_with(".dexforge-lock"));
    let mut before = before;
    before.retain(|k, _| !k.ends_with(".dexforge-lock"));
    assert_eq!(before, after, "the store was modified");
    // Without the attribute (a store written by zarr-python's ReplayBuffer), a missing
    // chunk is zarr's fill value.
    let mut attrs = attrs;
    attrs.as_object_mut().unwrap().remove(EVERY_CHUNK_STORED);
    std::fs::write(dir.join(".zattrs"), attrs.to_string()).unwrap();
    let action = read_f64(&dir, "action");
    assert_eq!(action[3 * CHUNK..3 * (CHUNK + 10)], [0.0; 30]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failed_lerobot_export_leaves_only_what_was_there_before() {
    use dexforge_datasets::lerobot::{LeRobotOptions, export};
    let root = std::env::temp_dir().join(format!("dexforge-lerobot-fail-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let opts = LeRobotOptions {
        fps: 30,
        task: "door".into(),
        robot_type: "adroit".into(),
        video: false,
        rename: Vec::new(),
    };
    let store = root.join("d.zarr");
    let mut d = Dataset::open(&store).unwrap();
    d.append_episode(&episode(CHUNK, 0.0)).unwrap();
    d.append_episode(&episode(4, 1.0)).unwrap();
    // The second episode's action chunk does not decode: the export fails after writing the
    // first episode's rows.
    std::fs::write(store.join("data/action/1.0"), b"not blosc").unwrap();
    let mut written = 0;
    let out = root.join("exports/lerobot");
    let e = export(&d, &out, &opts, &mut |n| written += n).unwrap_err();
    assert_eq!(
        written, CHUNK,
        "the first episode was written before the failure"
    );
    assert!(e.to_string().contains("data/action"), "{e}");
    assert!(
        !root.join("exports").exists(),
        "the folders it created stay"
    );
    // Into a folder that was there, only what was there stays.
    let mine = root.join("mine");
    std::fs::create_dir_all(mine.join("meta")).unwrap();
    std::fs::write(mine.join("notes.txt"), b"keep").unwrap();
    std::fs::write(mine.join("meta/tasks.txt"), b"keep too").unwrap();
    let before = snapshot(&mine);
    assert!(export(&d, &mine, &opts, &mut |_| {}).is_err());
    assert_eq!(snapshot(&mine), before);
    assert_eq!(std::fs::read_dir(&mine).unwrap().count(), 2);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_second_writer_is_refused_naming_the_holder_or_waits_for_it() {
    use std::io::Write;
    let dir = std::env::temp_dir().join(format!("dexforge-ds-holder-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut d = Dataset::open(&dir).unwrap();
    d.append_episode(&episode(3, 0.0)).unwrap();
    // Another writer takes the store's lock and says who it is, as an append does.
    let hold = || {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(dir.join(".dexforge-lock"))
            .unwrap();
        fs4::FileExt::try_lock(&f).unwrap();
        f.set_len(0).unwrap();
        f.write_all(b"process 4242 (dexforge record door traj.npy)")
            .unwrap();
        f
    };
    let held = hold();
    let before = snapshot(&dir);
    d.set_lock_wait(std::time::Duration::from_millis(200));
    let e = d.append_episode(&episode(4, 1.0)).unwrap_err().to_string();
    assert!(
        e.contains("in use by process 4242 (dexforge record door traj.npy)"),
        "{e}"
    );
    assert_eq!(snapshot(&dir), before, "the refused writer wrote");
    assert_eq!(d.episodes(), 1);
    drop(held);
    // A writer that may wait long enough appends once the holder lets go.
    let held = hold();
    d.set_lock_wait(dexforge_datasets::store::LOCK_WAIT);
    std::thread::scope(|s| {
        s.spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(300));
            drop(held);
        });
        d.append_episode(&episode(4, 1.0)).unwrap();
    });
    assert_eq!(Dataset::open_existing(&dir).unwrap().episode_ends(), [3, 7]);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn tmp_v3(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dexforge-v3-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn actions(dir: &Path) -> Vec<f64> {
    match Dataset::open_existing(dir).unwrap().read("action").unwrap() {
        Column::F64 { data, .. } => data,
        other => panic!("action is {other:?}"),
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn a_v3_store_is_created_on_request_and_keeps_its_format_on_every_append() {
    let dir = tmp_v3("create");
    let first = CHUNK + 10;
    let mut d = Dataset::open_or_create(&dir, ZarrFormat::V3).unwrap();
    assert_eq!(d.format(), ZarrFormat::V3);
    d.append_episode(&episode(first, 0.0)).unwrap();
    assert!(!dir.join(".zgroup").exists() && !dir.join(".zattrs").exists());
    let root = json(&dir.join("zarr.json"));
    assert_eq!(
        (root["zarr_format"].clone(), root["node_type"].clone()),
        (3.into(), "group".into())
    );
    let action = json(&dir.join("data/action/zarr.json"));
    assert_eq!(action["shape"], serde_json::json!([first, 3]));
    assert_eq!(action["data_type"], "float64");
    assert!(dir.join("data/action/c/1/0").is_file(), "v3 chunk keys");

    // A recording killed after its chunks, before its commit: the next open ignores them.
    d.write_chunks(&episode(50, 1e6)).unwrap();
    drop(d);
    // Opening asks for v2, but an existing store keeps its own format.
    let mut d = Dataset::open_or_create(&dir, ZarrFormat::V2).unwrap();
    assert_eq!(
        (d.format(), d.episodes(), d.len()),
        (ZarrFormat::V3, 1, first)
    );
    d.append_episode(&episode(20, 5e5)).unwrap();
    d.update_attrs(|a| a["task"] = "door".into()).unwrap();
    drop(d);
    assert!(!dir.join(".zgroup").exists());
    let d = Dataset::open_existing(&dir).unwrap();
    assert_eq!(d.episode_ends(), &[first as i64, first as i64 + 20]);
    assert_eq!(d.attrs().unwrap()["task"], "door");
    // The feature caches are v2 arrays: refused in a v3 store, before anything is written.
    let spec = dexforge_datasets::EmbeddingSpec {
        encoder: "e".into(),
        camera: "top".into(),
        copies: 0,
        seed: 0,
        augmentation: "none".into(),
    };
    let e = d.embeddings(&spec).err().expect("refused").to_string();
    assert!(e.contains("zarr v2 stores only"), "{e}");
    assert_eq!(
        json(&dir.join("zarr.json"))["node_type"],
        "group",
        "the group's metadata stays"
    );
    let mut want: Vec<f64> = (0..first * 3).map(|i| i as f64).collect();
    want.extend((0..20 * 3).map(|i| 5e5 + i as f64));
    assert_eq!(actions(&dir), want);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn float32_and_bool_features_are_stored_as_v3_data_types() {
    use dexforge_datasets::{Dtype, EpisodeBuffer, Feature, Schema, Value};
    let dir = tmp_v3("dtypes");
    let schema = Schema::new([
        Feature::new("action", Dtype::Float32, &[2]),
        Feature::new("success", Dtype::Bool, &[]),
    ])
    .unwrap();
    let mut ep = EpisodeBuffer::new(&schema);
    for t in 0..3 {
        ep.add_frame(&[
            ("action", Value::F64(&[0.1 * t as f64, -1.0])),
            ("success", Value::F64(&[(t == 2) as u8 as f64])),
        ])
        .unwrap();
    }
    let e = ep
        .add_frame(&[
            ("action", Value::F64(&[1e39, 0.0])),
            ("success", Value::F64(&[0.0])),
        ])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frame 3") && e.contains("beyond float32's range"),
        "{e}"
    );
    let mut d = Dataset::open_or_create(&dir, ZarrFormat::V3).unwrap();
    d.append(&ep).unwrap();
    assert_eq!(
        json(&dir.join("data/action/zarr.json"))["data_type"],
        "float32"
    );
    assert_eq!(
        json(&dir.join("data/success/zarr.json"))["data_type"],
        "bool"
    );
    let d = Dataset::open_existing(&dir).unwrap();
    let Column::F64 { data, .. } = d.read("success").unwrap() else {
        panic!("success holds reals")
    };
    assert_eq!(data, [0.0, 0.0, 1.0]);
    assert_eq!(d.schema().get("action").unwrap().dtype, Dtype::Float32);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn v3_stores_it_cannot_write_or_interpret_are_refused_and_left_untouched() {
    let root = tmp_v3("refuse");
    let make = |name: &str| {
        let dir = root.join(name);
        let mut d = Dataset::open_or_create(&dir, ZarrFormat::V3).unwrap();
        d.append_episode(&episode(4, 0.0)).unwrap();
        dir
    };
    // Consolidated metadata an append would leave stale: read, not written.
    let consolidated = make("consolidated");
    let mut group = json(&consolidated.join("zarr.json"));
    group["consolidated_metadata"] = serde_json::json!({"kind": "inline", "metadata": {}});
    std::fs::write(consolidated.join("zarr.json"), group.to_string()).unwrap();
    let before = snapshot(&consolidated);
    let mut d = Dataset::open_existing(&consolidated).unwrap();
    assert_eq!(d.len(), 4);
    let e = d.append_episode(&episode(2, 0.0)).unwrap_err().to_string();
    assert!(e.contains("consolidated metadata"), "{e}");
    let e = d
        .update_attrs(|a| a["x"] = 1.into())
        .unwrap_err()
        .to_string();
    assert!(e.contains("consolidated metadata"), "{e}");
    drop(d);
    assert_eq!(snapshot(&consolidated), before);
    // A v2 array in a v3 store.
    let mixed = make("mixed");
    std::fs::remove_file(mixed.join("data/img/zarr.json")).unwrap();
    std::fs::write(mixed.join("data/img/.zarray"), "{}").unwrap();
    // A root group alone.
    let bare = root.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::write(
        bare.join("zarr.json"),
        r#"{"zarr_format": 3, "node_type": "group"}"#,
    )
    .unwrap();
    // An array where the root group should be.
    let node = make("node");
    let mut g = json(&node.join("zarr.json"));
    g["node_type"] = "array".into();
    std::fs::write(node.join("zarr.json"), g.to_string()).unwrap();
    refused_untouched(&[
        (&mixed, "data/img: not a zarr v3 array (a zarr v2 array)"),
        (&bare, "zarr.json"),
        (&node, "node_type \"array\""),
    ]);
    std::fs::remove_dir_all(&root).unwrap();
}
