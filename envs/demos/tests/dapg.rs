//! The DAPG door demonstrations, read by the restricted pickle reader and imported; a pickle
//! that would run code is refused.

use std::path::PathBuf;

use dexforge_datasets::{Column, Dataset, Reals, ZarrFormat};
use dexforge_demos::dapg::{import, read_dapg};
use dexforge_demos::frames::episode_meta;
use dexforge_demos::stored::{read_episode, replay_episode};
use dexforge_envs::Env;

/// `shared/datasets/dapg/door-v0_demos.pickle` beside the repository (as CI has it), or
/// under `$DEXFORGE_SHARED`.
fn door_pickle() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let shared = std::env::var_os("DEXFORGE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("../shared"));
    let p = shared.join("datasets/dapg/door-v0_demos.pickle");
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED: {} is absent (the DAPG door demonstrations; set DEXFORGE_SHARED to the folder holding datasets/)",
            p.display()
        );
        None
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-dapg-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn the_door_demonstrations_read_and_import_and_replay_to_their_stored_outcome() {
    let Some(pickle) = door_pickle() else { return };
    let episodes = read_dapg(&pickle).unwrap();
    assert_eq!(episodes.len(), 25);
    let env = Env::new("door").unwrap();
    for (k, ep) in episodes.iter().enumerate() {
        assert!((223..=300).contains(&ep.actions.len()), "episode {k}");
        assert!(ep.actions.iter().all(|a| a.len() == 28));
        assert_eq!(ep.init_state.qpos.len(), env.data().qpos().len());
        assert_eq!(ep.init_state.qvel.len(), env.data().qvel().len());
        assert_eq!(ep.init_state.scene["door_body_pos"].len(), 3);
    }
    // The README's facts: some actions lie outside [-1, 1]; the first one is not all zeros.
    assert!(
        episodes
            .iter()
            .flat_map(|e| e.actions.iter().flatten())
            .any(|a| a.abs() > 1.0)
    );
    assert!(episodes[0].actions[0].iter().any(|a| *a != 0.0));

    let out = tmp("door.zarr");
    let cams = ["top".to_string()];
    let store = (Reals::Float32, ZarrFormat::V2);
    let r = import(
        &pickle,
        "door",
        &out,
        (&cams, 8),
        store,
        Some(1),
        &mut |_, _| {},
    )
    .unwrap();
    let d = Dataset::open_existing(&out).unwrap();
    assert_eq!((r.episodes, d.episodes()), (1, 1));
    let steps: usize = episodes[..1].iter().map(|e| e.actions.len()).sum();
    assert_eq!((r.steps, d.len()), (steps, steps));
    // Stored actions are the recorded ones clipped to [-1, 1], as the task applies them, and
    // rounded to float32, as they were executed.
    let Column::F64 { data, .. } = d.read("action").unwrap() else {
        panic!("action is f64")
    };
    let clipped: Vec<f64> = episodes[..1]
        .iter()
        .flat_map(|e| {
            e.actions
                .iter()
                .flatten()
                .map(|a| a.clamp(-1.0, 1.0) as f32 as f64)
        })
        .collect();
    assert_eq!(data, clipped);
    let Column::U8 { tail, data: img } = d.read("img_top").unwrap() else {
        panic!("images are bytes")
    };
    assert_eq!(
        (tail.as_slice(), img.len()),
        ([8, 8, 3].as_slice(), steps * 192)
    );
    // Door demonstrations are longer than the task's horizon: the outcome within it is kept.
    let meta = episode_meta(&d, &out).unwrap();
    let m0 = meta[0].as_ref().unwrap();
    assert_eq!((m0.source.as_str(), m0.source_index), ("dapg", Some(0)));
    assert!(m0.goal_steps_in_horizon.unwrap() <= m0.goal_steps);
    let mut env = Env::new("door").unwrap();
    for k in 0..1 {
        let ep = read_episode(&out, "door", k).unwrap();
        let rep = replay_episode(&mut env, &ep).unwrap();
        let m = meta[k].as_ref().unwrap();
        assert_eq!(
            (rep.success, rep.goal_achieved_steps, rep.steps),
            (m.success, m.goal_steps, m.steps)
        );
    }
}

#[test]
fn a_pickle_that_would_run_code_is_refused_naming_the_global_and_its_offset() {
    // pickle.dumps of an object whose __reduce__ returns (os.system, ('echo pwned',)),
    // protocol 2: PROTO 2, GLOBAL 'posix system', SHORT_BINUNICODE... REDUCE, STOP.
    let mut evil =
        b"\x80\x02cposix\nsystem\nq\x00X\x0a\x00\x00\x00echo pwnedq\x01\x85q\x02Rq\x03.".to_vec();
    let path = tmp("evil.pickle");
    std::fs::write(&path, &evil).unwrap();
    let e = read_dapg(&path).unwrap_err().to_string();
    assert!(
        e.contains("evil.pickle: byte 2: global 'posix.system' is refused"),
        "{e}"
    );
    // Hidden after a list of data, as os.system.
    evil = b"\x80\x03]q\x00(K\x01cos\nsystem\nX\x02\x00\x00\x00lsq\x01\x85R\x65.".to_vec();
    std::fs::write(&path, &evil).unwrap();
    let e = read_dapg(&path).unwrap_err().to_string();
    assert!(e.contains("byte 8: global 'os.system' is refused"), "{e}");
    // Plain data that is not a list of episodes names what it is.
    std::fs::write(&path, b"\x80\x03K\x05.").unwrap();
    let e = read_dapg(&path).unwrap_err().to_string();
    assert!(e.contains("an int, not a list of episodes"), "{e}");
}
