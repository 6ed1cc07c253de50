//! Rollout videos: `replay --video` and `demos --video` write MP4 files that ffprobe reads,
//! one frame per state shown (the initial state and every step), at the control rate.

mod common;

use common::{dexforge, tmp};

/// ffprobe's codec, size, frame count and rate of the video stream of `path`.
fn probe(path: &std::path::Path) -> (String, u64, u64, usize, String) {
    let out = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_streams",
            "-of",
            "json",
        ])
        .arg(path)
        .output()
        .expect("ffprobe (scripts/setup.sh installs Debian's ffmpeg)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let s = &v["streams"][0];
    (
        s["codec_name"].as_str().unwrap().to_string(),
        s["width"].as_u64().unwrap(),
        s["height"].as_u64().unwrap(),
        s["nb_read_frames"].as_str().unwrap().parse().unwrap(),
        s["r_frame_rate"].as_str().unwrap().to_string(),
    )
}

#[test]
fn replay_video_shows_the_initial_state_and_every_step() {
    let dir = tmp("replay-video");
    let mut env = dexforge::envs::Env::new("door").unwrap();
    env.reset(2);
    let demo =
        serde_json::json!({"init_state": env.get_state(), "actions": vec![vec![0.1; 28]; 12]});
    let file = dir.join("demo.json");
    std::fs::write(&file, demo.to_string()).unwrap();
    let mp4 = dir.join("replay.mp4");
    let (code, out, err) = dexforge(&[
        "replay",
        "door",
        file.to_str().unwrap(),
        "--video",
        mp4.to_str().unwrap(),
        "--size",
        "32",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 1, "stdout stays one JSON line");
    assert!(err.contains("13 frames"), "{err}");
    // H.264 by default, which every player opens; AV1 when asked.
    assert_eq!(probe(&mp4), ("h264".into(), 32, 32, 13, "100/1".into()));
    let av1 = dir.join("replay-av1.mp4");
    let (code, _, err) = dexforge(&[
        "replay",
        "door",
        file.to_str().unwrap(),
        "--video",
        av1.to_str().unwrap(),
        "--size",
        "32",
        "--codec",
        "av1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(probe(&av1), ("av1".into(), 32, 32, 13, "100/1".into()));
    let before = std::fs::read(&mp4).unwrap();
    let (code, _, err) = dexforge(&[
        "replay",
        "door",
        file.to_str().unwrap(),
        "--video",
        mp4.to_str().unwrap(),
        "--camera",
        "nope",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("nope"), "{err}");
    assert_eq!(
        std::fs::read(&mp4).unwrap(),
        before,
        "the earlier video is left as it was"
    );
}

#[test]
fn demos_video_holds_the_stored_episodes_frames() {
    let Some(&dexforge::demos::ExpertEntry { task, .. }) = dexforge::demos::EXPERTS.first() else {
        eprintln!("SKIPPED: no task has an expert");
        return;
    };
    let dir = tmp("demos-video");
    let out = dir.join("d.zarr");
    let mp4 = dir.join("demos.mp4");
    let cam = dexforge::envs::spec(task).unwrap().cameras[0];
    let (code, stdout, err) = dexforge(&[
        "demos",
        task,
        "--n",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--cameras",
        cam,
        "--size",
        "16",
        "--video",
        mp4.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let steps = dexforge::datasets::Dataset::open_existing(&out)
        .unwrap()
        .len();
    assert!(
        stdout.contains(&format!("({steps} frames of camera {cam})")),
        "{stdout}"
    );
    let (codec, w, h, frames, _) = probe(&mp4);
    assert_eq!((codec.as_str(), w, h, frames), ("h264", 16, 16, steps));
    // Without frames there is nothing to show: refused before any attempt.
    let (code, _, err) = dexforge(&[
        "demos",
        task,
        "--n",
        "1",
        "--out",
        dir.join("e.zarr").to_str().unwrap(),
        "--video",
        mp4.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("pass --cameras"), "{err}");
}

#[test]
fn record_video_holds_the_recorded_episode() {
    let dir = tmp("record-video");
    let traj = dir.join("traj.npy");
    let v: Vec<f64> = (0..9 * 24).map(|k| 0.02 * (k / 24) as f64).collect();
    std::fs::write(&traj, dexforge::retarget::keypoints::npy_f64(&v, &[9, 24])).unwrap();
    let (out, mp4) = (dir.join("d.zarr"), dir.join("rec.mp4"));
    let (t, o, m) = (
        traj.to_str().unwrap(),
        out.to_str().unwrap(),
        mp4.to_str().unwrap(),
    );
    let args = [
        "record",
        "door",
        t,
        "--out",
        o,
        "--cameras",
        "top",
        "--size",
        "16",
        "--video",
        m,
    ];
    for _ in 0..2 {
        let (code, stdout, err) = dexforge(&args);
        assert_eq!(code, 0, "{err}");
        // The episode just recorded, not the whole dataset.
        assert!(stdout.contains("(9 frames of camera top)"), "{stdout}");
    }
    assert_eq!(probe(&mp4).3, 9);
    let (code, _, err) = dexforge(&["record", "door", t, "--out", o, "--video", m]);
    assert_eq!(code, 1);
    assert!(err.contains("pass --cameras"), "{err}");
}
