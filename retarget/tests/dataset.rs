//! Datasets: append without touching completed chunks, survive a recording killed mid-episode.

use dexforge_retarget::dataset::{CHUNK, Column, Dataset};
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
