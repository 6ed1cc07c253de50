//! The command line: validate, fmt, exit codes.

use std::path::PathBuf;
use std::process::Command;

fn dexforge(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scene(task: &str) -> String {
    dexforge::assets::adroit_reference_scene(task)
        .unwrap()
        .display()
        .to_string()
}

#[test]
fn validate_reports_the_reference_sizes() {
    for (task, expect) in [
        ("door", "nq=30 nv=30 nu=28"),
        ("hammer", "nq=33 nv=33 nu=26"),
        ("pen", "nq=30 nv=30 nu=24"),
        ("relocate", "nq=36 nv=36 nu=30"),
    ] {
        let (code, out, err) = dexforge(&["validate", &scene(task)]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(out.lines().count(), 1);
        assert!(
            out.contains(expect) && out.contains("ncam="),
            "{task}: {out}"
        );
    }
}

#[test]
fn validate_fails_with_exit_1_and_a_located_message() {
    let dir = std::env::temp_dir().join(format!("dexforge-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.xml");
    std::fs::write(
        &bad,
        "<mujoco>\n<worldbody>\n<geom size=\"a b\"/>\n</worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let (code, out, err) = dexforge(&["validate", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(out.is_empty());
    assert!(err.contains("bad.xml:3") && err.contains("size"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn fmt_output_loads_from_its_new_location() {
    let dir: PathBuf = std::env::temp_dir()
        .join(format!("dexforge-fmt-{}", std::process::id()))
        .join("nested");
    let out = dir.join("door.xml");
    let (code, _, err) = dexforge(&["fmt", &scene("hammer"), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, stdout, err) = dexforge(&["validate", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("nq=33 nv=33 nu=26"), "{stdout}");
}

#[test]
fn help_explains_every_subcommand() {
    let (code, out, _) = dexforge(&["--help"]);
    assert_eq!(code, 0);
    for sub in [
        "validate", "fmt", "tasks", "scene", "render", "replay", "demo", "bench",
    ] {
        assert!(out.contains(sub), "{out}");
        let (code, sub_help, _) = dexforge(&[sub, "--help"]);
        assert_eq!(code, 0);
        assert!(sub_help.contains("Usage"), "{sub_help}");
    }
    let (_, fmt_help, _) = dexforge(&["fmt", "--help"]);
    assert!(
        fmt_help.contains("--out") && fmt_help.contains("Where to write"),
        "{fmt_help}"
    );
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn tasks_lists_every_task_with_its_numbers() {
    let (code, out, _) = dexforge(&["tasks"]);
    assert_eq!(code, 0);
    for row in [
        ["door", "28", "39", "30", "200"],
        ["hammer", "26", "46", "30", "200"],
        ["pen", "24", "45", "24", "100"],
        ["relocate", "30", "39", "30", "200"],
    ] {
        let line = out
            .lines()
            .find(|l| l.starts_with(row[0]))
            .unwrap_or_else(|| panic!("{out}"));
        let cols: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(&cols[..5], &row, "{line}");
        assert!(line.contains("view_1") && line.contains("top"), "{line}");
    }
}

#[test]
fn scene_writes_a_standalone_folder_with_the_seeded_layout() {
    let dir = tmp("scene");
    let (code, _, err) = dexforge(&[
        "scene",
        "door",
        "--out",
        dir.to_str().unwrap(),
        "--seed",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let xml = dir.join("door.xml");
    assert!(dir.join("assets").join("palm.stl").is_file());
    let (code, out, err) = dexforge(&["validate", xml.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("nq=30 nv=30 nu=28"), "{out}");
    let m = dexforge::mjcf::Mjcf::from_file(&xml).unwrap();
    let pos = m
        .find(dexforge::mjcf::Kind::Body, "frame")
        .unwrap()
        .get_reals("pos")
        .unwrap();
    let mut env = dexforge::envs::Env::new("door").unwrap();
    env.reset(3);
    assert_eq!(pos, env.get_state().scene["door_body_pos"]);
}

#[test]
fn render_writes_a_png_of_the_requested_size() {
    let dir = tmp("render");
    let png = dir.join("door.png");
    let (code, _, err) = dexforge(&[
        "render",
        "door",
        "--camera",
        "view_4",
        "--size",
        "64x48",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), (64, 48));
    let (code, _, err) = dexforge(&[
        "render",
        "door",
        "--camera",
        "nope",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("no camera 'nope'") && err.contains("vil_camera"),
        "{err}"
    );
    let (code, _, err) = dexforge(&[
        "render",
        "doors",
        "--camera",
        "top",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown task 'doors'"), "{err}");
}

#[test]
fn replay_reproduces_a_recorded_episode_and_rejects_bad_files() {
    let dir = tmp("replay");
    let mut env = dexforge::envs::Env::new("pen").unwrap();
    env.reset(5);
    let init = env.get_state();
    let mut rng = dexforge::envs::rng::Rng::new(1);
    let actions: Vec<Vec<f64>> = (0..40)
        .map(|_| (0..24).map(|_| rng.uniform(-1.5, 1.5)).collect())
        .collect();
    let mut goals = 0;
    for a in &actions {
        goals += env.step(a).unwrap().info.goal_achieved as usize;
    }
    let demo = serde_json::json!({"init_state": init, "actions": actions});
    let file = dir.join("demo.json");
    std::fs::write(&file, demo.to_string()).unwrap();
    let (code, out, err) = dexforge(&["replay", "pen", file.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 1);
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["task"], "pen");
    assert_eq!(r["steps"], 40);
    assert_eq!(r["goal_achieved_steps"], goals);
    let final_obs: Vec<f64> = serde_json::from_value(r["final_obs"].clone()).unwrap();
    assert_eq!(final_obs, env.observation());

    let mut bad = demo.clone();
    bad["actions"][3] = serde_json::json!([0.0, 1.0]);
    std::fs::write(&file, bad.to_string()).unwrap();
    let (code, _, err) = dexforge(&["replay", "pen", file.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("action 3 has 2 values"), "{err}");

    let mut bad = demo.clone();
    bad["init_state"]
        .as_object_mut()
        .unwrap()
        .remove("desired_orien");
    std::fs::write(&file, bad.to_string()).unwrap();
    let (code, _, err) = dexforge(&["replay", "pen", file.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("missing key 'desired_orien'"), "{err}");

    let text = demo.to_string().replacen("[", "[NaN,", 3);
    std::fs::write(&file, text).unwrap();
    let (code, _, err) = dexforge(&["replay", "pen", file.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("demo.json") && err.contains("line 1"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn asset_lists_writes_and_rejects_bad_parameters() {
    let (code, out, _) = dexforge(&["asset", "--list"]);
    assert_eq!(code, 0);
    for name in [
        "pan", "stove", "cup", "brush", "board", "drill", "iron", "pants", "table",
    ] {
        assert!(out.lines().any(|l| l.starts_with(name)), "{name}: {out}");
    }
    let dir = tmp("asset");
    let (code, out, err) = dexforge(&[
        "asset",
        "iron",
        "--out",
        dir.to_str().unwrap(),
        "--param",
        "length=0.28",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("iron_bottom") && out.contains("kg"), "{out}");
    let xml = dir.join("iron.xml");
    let (code, out, err) = dexforge(&["validate", xml.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("nq=7"), "{out}");
    let (code, _, err) = dexforge(&[
        "asset",
        "iron",
        "--out",
        dir.to_str().unwrap(),
        "--param",
        "lenght=0.28",
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("no parameter 'lenght'") && err.contains("length"),
        "{err}"
    );
    // The soleplate mesh (a convex prism) decomposes into convex hulls.
    let stl = dir.join("assets").join("iron_soleplate.stl");
    let (code, out, err) = dexforge(&[
        "decompose",
        stl.to_str().unwrap(),
        "--out",
        dir.join("hulls").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("convex hulls"), "{out}");
    assert!(dir.join("hulls").join("hull_000.stl").is_file());
}

#[test]
fn retarget_writes_a_joint_trajectory_and_names_bad_frames() {
    use dexforge::retarget::{keypoints, kinematics::Kinematics};
    let dir = tmp("retarget");
    // Keypoints from the Adroit hand's own kinematics, at human scale (the config's 1.2).
    let model = dexforge::assets::adroit::hand_model()
        .unwrap()
        .compile()
        .unwrap();
    let k = Kinematics::from_mujoco(&model, "wrist").unwrap();
    let tasks = [
        "S_thtip", "S_fftip", "S_mftip", "S_rftip", "S_lftip", "thmiddle", "ffmiddle", "mfmiddle",
        "rfmiddle", "lfmiddle",
    ];
    let human = [4usize, 8, 12, 16, 20, 2, 6, 10, 14, 18];
    let frames: Vec<keypoints::Frame> = (0..20)
        .map(|t| {
            let q: Vec<f64> = k
                .joints
                .iter()
                .map(|j| j.range[0] + (j.range[1] - j.range[0]) * (0.3 + 0.02 * t as f64))
                .collect();
            let poses = k.forward(&q);
            let palm = k.position(&poses, k.frame("palm").unwrap());
            let mut f = [[0.0; 3]; 21];
            for (name, h) in tasks.iter().zip(human) {
                let p = k.position(&poses, k.frame(name).unwrap());
                f[h] = [0, 1, 2].map(|c| (p[c] - palm[c]) / 1.2);
            }
            f
        })
        .collect();
    let input = dir.join("kp.npy");
    std::fs::write(&input, keypoints::npy_bytes(&frames)).unwrap();
    let out = dir.join("traj.npy");
    let (code, stdout, err) = dexforge(&[
        "retarget",
        input.to_str().unwrap(),
        "--hand",
        "adroit",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("20 frames x 24 joints") && stdout.contains("ms per frame"),
        "{stdout}"
    );
    let bytes = std::fs::read(&out).unwrap();
    assert!(String::from_utf8_lossy(&bytes[..128]).contains("'shape': (20, 24)"));

    let mut bad = frames.clone();
    bad[13][8][0] = f64::NAN;
    std::fs::write(&input, keypoints::npy_bytes(&bad)).unwrap();
    let (code, _, err) = dexforge(&[
        "retarget",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("frame 13, keypoint 8"), "{err}");
    let (code, _, err) = dexforge(&[
        "retarget",
        input.to_str().unwrap(),
        "--hand",
        "robot.stl",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("use adroit"), "{err}");
}
