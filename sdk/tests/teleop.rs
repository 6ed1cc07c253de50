//! `dexforge teleop` end to end on the real simulation: a shipped glove recording played as if
//! live (headless, on the simulation's clock) and Rokoko datagrams sent to it on 127.0.0.1
//! record episodes of a DAPG task, a tool task, a task file and the orca-pan twin; every one
//! replays from its stored initial state to the stored outcome and to the final state the
//! session stored beside it. Frames become actions exactly as `dexforge record` makes them.
//! Under Xvfb, keys typed with xdotool start, stop, discard, reset, pause and calibrate.

mod common;

use common::{Notes, Xvfb, dexforge, tmp};
use dexforge::demos::stored::read_episode;
use dexforge::demos::teleop::read_extras;
use dexforge::envs::Env;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn data(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/data")
        .join(name)
        .display()
        .to_string()
}

/// The JSON summary line teleop prints last.
fn summary(stdout: &str) -> serde_json::Value {
    let line = stdout.lines().last().expect("a summary line");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

/// `dexforge teleop TASK --replay glove.json --headless --record --out STORE`: the shipped
/// glove recording played on the simulation's clock, recorded into `store`.
fn record_glove(task: &str, store: &Path) -> (i32, String, String) {
    dexforge(&[
        "teleop",
        task,
        "--replay",
        &data("glove.json"),
        "--headless",
        "--record",
        "--out",
        store.to_str().unwrap(),
    ])
}

/// Asserts that episode `k` of `store` replays from its stored initial state to the stored
/// steps, goal steps and success, and to the final observation stored beside it (`task`: a
/// name or task file, `name` the task's name).
fn assert_replays(
    task: &str,
    name: &str,
    store: &Path,
    k: usize,
) -> dexforge::demos::stored::StoredEpisode {
    let ep = read_episode(store, name, k).unwrap();
    assert_eq!(ep.meta.source, "teleop");
    let extras = read_extras(store, k).unwrap();
    assert_eq!(extras.episode, k);
    assert_eq!(extras.targets.len(), ep.meta.steps);
    assert_eq!(extras.keypoints.len(), ep.meta.steps);
    assert!(extras.keypoints.iter().all(|f| f.len() == 63));
    assert!(extras.calibration.origin.is_some());
    let mut env = Env::new(task).unwrap();
    let r = dexforge::demos::stored::replay_episode(&mut env, &ep).unwrap();
    assert_eq!(
        (r.steps, r.goal_achieved_steps, r.success),
        (ep.meta.steps, ep.meta.goal_steps, ep.meta.success),
        "{task}: episode {k}"
    );
    assert_eq!(r.final_obs, extras.final_obs, "{task}: final state");
    assert_eq!(env.get_state().qpos, extras.final_state.qpos);
    ep
}

#[test]
fn a_replayed_glove_recording_records_episodes_that_replay_to_the_same_outcome() {
    let dir = tmp("teleop-replay");
    let (code, _, err) = dexforge(&[
        "task",
        "new",
        "cup-saucer",
        "--out",
        dir.join("cup.toml").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let file = dir.join("cup.toml").display().to_string();
    // A DAPG task, a tool task, a task file and the twin (10 Hz: 20 steps in the 2 s clip).
    for (task, steps) in [
        ("door", 200),
        ("pan", 200),
        (file.as_str(), 200),
        ("orca-pan", 20),
    ] {
        let store = dir.join(format!("{}.zarr", task.len()));
        let (code, out, err) = record_glove(task, &store);
        assert_eq!(code, 0, "{task}: {err}");
        let s = summary(&out);
        assert_eq!(s["episodes"], serde_json::json!([0]), "{task}: {out}");
        // Frames come at 30 fps; the twin, at 10 Hz, takes every third.
        assert!(
            s["frames"]["received"].as_u64().unwrap() >= 58,
            "{task}: {out}"
        );
        assert_eq!(s["malformed"], 0);
        let name = if task == file { "cup-saucer" } else { task };
        let ep = assert_replays(task, name, &store, 0);
        assert_eq!(ep.meta.steps, steps, "{name}");
        assert!(err.contains("stored episode 0"), "{err}");
        // The base follows the glove's wrist: the hand moved away from its reset pose.
        let first = &ep.actions[0];
        assert!(
            ep.actions.iter().any(|a| a != first),
            "{name}: every action is the same"
        );
        // The same seed and recording give the same episode.
        let again = dir.join(format!("{}-again.zarr", task.len()));
        let (code, _, err) = record_glove(task, &again);
        assert_eq!(code, 0, "{err}");
        assert_eq!(
            read_episode(&again, name, 0).unwrap().actions,
            ep.actions,
            "{name}"
        );
    }
}

#[test]
fn frames_become_actions_as_record_makes_them() {
    let dir = tmp("teleop-as-record");
    let (a, b) = (dir.join("record.zarr"), dir.join("teleop.zarr"));
    let kp = data("keypoints.npy");
    let (code, _, err) = dexforge(&["record", "door", &kp, "--out", a.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    // At the control rate (100 Hz), each frame is one step, as record takes them.
    let (code, _, err) = dexforge(&[
        "teleop",
        "door",
        "--replay",
        &kp,
        "--fps",
        "100",
        "--headless",
        "--record",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (ra, rb) = (
        read_episode(&a, "door", 0).unwrap(),
        read_episode(&b, "door", 0).unwrap(),
    );
    assert_eq!(rb.actions.len(), 120);
    assert_eq!(ra.actions, rb.actions);
    assert_eq!(ra.meta.init_state, rb.meta.init_state);
}

#[test]
fn rokoko_datagrams_on_127_0_0_1_record_an_episode_and_bad_packets_are_counted() {
    let dir = tmp("teleop-live");
    let store = dir.join("live.zarr");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args([
            "teleop",
            "relocate",
            "--live",
            "0",
            "--headless",
            "--record",
            "--seconds",
            "3",
            "--out",
        ])
        .arg(&store)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .and_then(|r| r.split(' ').next())
        .unwrap_or_else(|| panic!("{line}"))
        .to_string();
    let frames = dexforge::retarget::glove::read_rokoko(
        Path::new(&data("glove.json")),
        dexforge::retarget::glove::Side::Right,
        None,
    )
    .unwrap();
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    // 100 Hz for 1 s, with two bad packets among them and a gap (the glove off) after.
    for (i, f) in frames.iter().cycle().take(100).enumerate() {
        let p = dexforge::retarget::glove::rokoko_packet(
            f,
            dexforge::retarget::glove::Side::Right,
            3,
            0.0,
        );
        tx.send_to(p.to_string().as_bytes(), &addr).unwrap();
        if i == 10 || i == 50 {
            tx.send_to(b"not json", &addr).unwrap();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(600));
    for f in frames.iter().take(30) {
        let p = dexforge::retarget::glove::rokoko_packet(
            f,
            dexforge::retarget::glove::Side::Right,
            3,
            0.0,
        );
        tx.send_to(p.to_string().as_bytes(), &addr).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert!(out.status.success(), "{rest}");
    let s = summary(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(s["frames"]["bad_packets"], 2, "{s}");
    assert_eq!(s["episodes"], serde_json::json!([0]), "{s}");
    let received = s["frames"]["received"].as_u64().unwrap();
    assert!(received >= 120, "{s}");
    let ep = assert_replays("relocate", "relocate", &store, 0);
    // Recording paused for the gap: fewer steps than the 3 s at 100 Hz.
    assert!(
        ep.meta.steps > 100 && ep.meta.steps < 250,
        "{} steps",
        ep.meta.steps
    );
    assert!(s["latency_ms"]["frames"].as_u64().unwrap() > 50, "{s}");
}

#[test]
fn bad_input_says_what_and_where() {
    let dir = tmp("teleop-bad");
    let store = dir.join("s.zarr");
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "teleop",
                "door",
                "--replay",
                "/nonexistent/glove.json",
                "--headless",
            ],
            "/nonexistent/glove.json",
        ),
        (
            &[
                "teleop",
                "door",
                "--replay",
                &data("glove.json"),
                "--headless",
                "--scale=-1",
                "--out",
                store.to_str().unwrap(),
            ],
            "scale must be positive",
        ),
        (
            &[
                "teleop",
                "door",
                "--replay",
                &data("glove.json"),
                "--headless",
                "--record",
            ],
            "--record: needs a store",
        ),
        (
            &[
                "teleop",
                "nope",
                "--replay",
                &data("glove.json"),
                "--headless",
            ],
            "nope",
        ),
    ];
    for (args, want) in cases {
        let (code, _, err) = dexforge(args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // A store of another task is refused before anything runs.
    let (code, _, err) = record_glove("door", &store);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = record_glove("pan", &store);
    assert_eq!(code, 1);
    assert!(err.contains("records task 'door'"), "{err}");
}

#[test]
fn keys_start_stop_discard_reset_pause_and_calibrate_under_xvfb() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tmp("teleop-keys");
    let store = dir.join("keys.zarr");
    let mut child = x
        .dexforge()
        .args([
            "teleop",
            "door",
            "--replay",
            &data("glove.json"),
            "--loop",
            "--window",
            "160x120",
            "--out",
        ])
        .arg(&store)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let notes = Notes::of(&mut child, "dexforge teleop");
    assert!(notes.next().contains("played as live"));
    assert!(notes.next().contains("S start/stop recording"));
    for (key, note, wait) in [
        ("o", "wrist origin set", 0),
        ("s", "recording", 500),
        ("s", "stored episode 0 (", 0),
        ("r", "reset with seed 1", 0),
        ("s", "recording", 300),
        ("d", "discarded", 0),
        ("space", "paused", 0),
        ("space", "running", 0),
        ("s", "recording", 300),
        ("s", "stored episode 1 (", 0),
    ] {
        x.press(key);
        let got = notes.next();
        assert!(got.starts_with(note), "after key {key}: {got}");
        std::thread::sleep(Duration::from_millis(wait));
    }
    x.press("q");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let s = summary(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(s["episodes"], serde_json::json!([0, 1]), "{s}");
    let first = assert_replays("door", "door", &store, 0);
    let second = assert_replays("door", "door", &store, 1);
    assert_eq!(
        first.meta.seed, None,
        "recording started after the hand had moved"
    );
    assert!(first.meta.steps > 10 && second.meta.steps > 10);
    assert_ne!(first.meta.init_state, second.meta.init_state);
}
