//! The command line: validate, fmt, exit codes.

mod common;

use common::{dexforge, record, tmp};
use std::path::PathBuf;
use std::process::Command;

fn scene(task: &str) -> String {
    dexforge::envs::reference::scene_path(task)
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
    // The soleplate mesh (a convex prism) is kept whole as one hull.
    let stl = dir.join("assets").join("iron_soleplate.stl");
    let (code, out, err) = dexforge(&[
        "decompose",
        stl.to_str().unwrap(),
        "--out",
        dir.join("hulls").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains(": 1 convex hull (auto)"), "{out}");
    assert!(dir.join("hulls").join("hull_000.stl").is_file());
}

/// Keypoints from the Adroit hand's own kinematics at human scale (the config's 1.2), in the
/// hand's base frame: the palm as the wrist, the index and middle knuckles as the finger bases.
fn adroit_keypoints(frames: usize) -> Vec<dexforge::retarget::keypoints::Frame> {
    use dexforge::retarget::kinematics::Kinematics;
    let model = dexforge::assets::adroit::hand_model()
        .unwrap()
        .compile()
        .unwrap();
    let k = Kinematics::from_mujoco(&model, "wrist").unwrap();
    let named = [
        (0, "palm"),
        (5, "ffknuckle"),
        (9, "mfknuckle"),
        (4, "S_thtip"),
        (8, "S_fftip"),
        (12, "S_mftip"),
        (16, "S_rftip"),
        (20, "S_lftip"),
        (2, "thmiddle"),
        (6, "ffmiddle"),
        (10, "mfmiddle"),
        (14, "rfmiddle"),
        (18, "lfmiddle"),
    ];
    (0..frames)
        .map(|t| {
            let q: Vec<f64> = k
                .joints
                .iter()
                .map(|j| j.range[0] + (j.range[1] - j.range[0]) * (0.3 + 0.02 * t as f64))
                .collect();
            let poses = k.forward(&q);
            let palm = k.position(&poses, k.frame("palm").unwrap());
            let mut f = [[0.0; 3]; 21];
            for (h, name) in named {
                let p = k.position(&poses, k.frame(name).unwrap());
                f[h] = [0, 1, 2].map(|c| (p[c] - palm[c]) / 1.2);
            }
            f
        })
        .collect()
}

fn read_npy(path: &std::path::Path) -> (Vec<usize>, Vec<f64>) {
    dexforge::retarget::keypoints::read_npy_shaped(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn retarget_writes_a_joint_trajectory_and_names_bad_frames() {
    use dexforge::retarget::{keypoints, kinematics::Pose};
    let dir = tmp("retarget");
    let still = adroit_keypoints(20);
    // The same hand carried through the room: turning and moving from frame to frame.
    let motion = |t: usize| {
        let mut m = Pose::about([0.0, 0.6, 0.8], 0.05 * t as f64, [0.0; 3]);
        m.pos = [0.3 + 0.01 * t as f64, -0.2, 1.0].into();
        m
    };
    let frames: Vec<keypoints::Frame> = still
        .iter()
        .enumerate()
        .map(|(t, f)| f.map(|p| motion(t).apply(p).into()))
        .collect();
    let run = |name: &str, frames: &[keypoints::Frame]| {
        let input = dir.join(format!("{name}.npy"));
        std::fs::write(&input, keypoints::npy_bytes(frames)).unwrap();
        let out = dir.join(format!("{name}_traj.npy"));
        let (code, stdout, err) = dexforge(&[
            "retarget",
            input.to_str().unwrap(),
            "--hand",
            "adroit",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        (stdout, out)
    };
    let (stdout, out) = run("moving", &frames);
    assert!(
        stdout.contains("20 frames x 24 joints") && stdout.contains("ms per frame"),
        "{stdout}"
    );
    let (shape, moving) = read_npy(&out);
    assert_eq!(shape, [20, 24]);
    // Where the hand is does not change how its fingers are retargeted.
    let (_, fixed) = read_npy(&run("still", &still).1);
    let worst = moving
        .iter()
        .zip(&fixed)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "moving and still hands differ by {worst} rad");
    // The wrist poses beside the trajectory are where the hand went.
    let (shape, rows) = read_npy(&dir.join("moving_traj.wrist.npy"));
    assert_eq!(shape, [20, 7]);
    assert!(
        stdout.contains("moving_traj.wrist.npy") && stdout.contains("moved up to 0.190 m"),
        "{stdout}"
    );
    for t in [0, 19] {
        let want = motion(t).pos;
        assert!(
            (0..3).all(|c| (rows[7 * t + c] - want[c]).abs() < 1e-12),
            "frame {t}"
        );
    }

    // A NaN, and a frame whose wrist, index and middle bases give no wrist frame, are named.
    let input = dir.join("kp.npy");
    let mut nan = frames.clone();
    nan[13][8][0] = f64::NAN;
    let mut flat = frames.clone();
    flat[4][9] = flat[4][0];
    for (bad, want) in [
        (nan, "frame 13, keypoint 8"),
        (
            flat,
            "kp.npy: frame 4: no wrist frame: the middle finger's base (keypoint 9)",
        ),
    ] {
        std::fs::write(&input, keypoints::npy_bytes(&bad)).unwrap();
        let (code, _, err) = dexforge(&[
            "retarget",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 1);
        assert!(err.contains(want), "{err}");
    }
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

#[test]
fn retarget_live_writes_what_retargeting_the_recording_of_its_packets_writes() {
    use dexforge::retarget::glove::{self, Side};
    use std::io::{BufRead, Write};
    let dir = tmp("retarget_live");
    // Studio's packets for a moving hand, v3 and v2 in turn, one LZ4-compressed.
    let packets: Vec<serde_json::Value> = adroit_keypoints(6)
        .iter()
        .enumerate()
        .map(|(t, f)| glove::rokoko_packet(f, Side::Right, 3 - (t % 2) as u8, t as f64 / 30.0))
        .collect();
    let recording = dir.join("recording.json");
    std::fs::write(&recording, serde_json::to_string(&packets).unwrap()).unwrap();
    let from_file = dir.join("file_traj.npy");
    let (code, _, err) = dexforge(&[
        "retarget",
        recording.to_str().unwrap(),
        "--out",
        from_file.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let live = dir.join("live_traj.npy");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args([
            "retarget",
            "--live",
            "0",
            "--bind",
            "127.0.0.1",
            "--frames",
            "6",
        ])
        .args(["--seconds", "300", "--out", live.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let addr: std::net::SocketAddr = first
        .strip_prefix("listening on ")
        .and_then(|r| r.split_whitespace().next())
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("{first}"));
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    for (t, p) in packets.iter().enumerate() {
        tx.send_to(b"not a packet", addr).unwrap();
        let mut bytes = p.to_string().into_bytes();
        if t == 3 {
            let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
            e.write_all(&bytes).unwrap();
            bytes = e.finish().unwrap();
        }
        tx.send_to(&bytes, addr).unwrap();
        // Paced like a stream, within what the socket's buffer holds.
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let stdout: Vec<String> = lines.map(Result::unwrap).collect();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = stdout.join("\n");
    assert!(
        stdout.contains("received 12 packets: 6 frames, 6 retargeted, 0 dropped")
            && stdout.contains("bad packets: 6 bad json"),
        "{stdout}"
    );
    assert_eq!(read_npy(&live), read_npy(&from_file));
    for side_file in ["live_traj.wrist.npy", "live_traj.joints.json"] {
        let file_twin = side_file.replace("live", "file");
        assert_eq!(
            std::fs::read(dir.join(side_file)).unwrap(),
            std::fs::read(dir.join(file_twin)).unwrap(),
            "{side_file}"
        );
    }
    // A live run needs to know when to stop.
    let (code, _, err) = dexforge(&["retarget", "--live", "0", "--out", live.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("--seconds S or --frames N"), "{err}");
}

#[test]
fn dataset_info_and_export_refuse_a_store_that_lost_a_chunk_naming_it() {
    use dexforge::datasets::{Column, Dataset};
    let dir = tmp("lost_chunk");
    let store = dir.join("d.zarr");
    let mut d = Dataset::open(&store).unwrap();
    let mut cols = std::collections::BTreeMap::new();
    cols.insert(
        "action".to_string(),
        Column::F64 {
            tail: vec![2],
            data: vec![0.0; 600],
        },
    );
    d.append_episode(&cols).unwrap();
    drop(d);
    std::fs::remove_file(store.join("data/action/1.0")).unwrap();
    let out = dir.join("lerobot");
    for args in [
        vec!["dataset", "info", store.to_str().unwrap()],
        vec![
            "dataset",
            "export",
            store.to_str().unwrap(),
            "--lerobot",
            out.to_str().unwrap(),
        ],
    ] {
        let (code, _, err) = dexforge(&args);
        assert_eq!(code, 1, "{args:?}");
        assert!(
            err.contains("data/action") && err.contains("1.0") && err.contains("missing"),
            "{err}"
        );
    }
    assert!(!out.exists());
}

#[test]
fn record_moves_the_base_as_the_wrist_moved() {
    use dexforge::datasets::{Column, Dataset};
    use dexforge::mjcf::mujoco_rs::prelude::MjtObjBase;
    use dexforge::retarget::{config, keypoints, kinematics::Pose};
    let dir = tmp("record_wrist");
    // The hand, held turned in the room, moves 8 cm along its fingers over a second, then
    // stays for a second (the arm is heavy: its servos need the time).
    let room = Pose::about([1.0, 0.0, 0.0], 0.7, [0.0; 3]);
    let hand = adroit_keypoints(1)[0];
    let w0 = dexforge::retarget::wrist::wrist_pose(&hand).unwrap();
    let fingers = [0, 1, 2].map(|r| {
        room.rot[(r, 0)] * w0.rot[(0, 2)]
            + room.rot[(r, 1)] * w0.rot[(1, 2)]
            + room.rot[(r, 2)] * w0.rot[(2, 2)]
    });
    let frames: Vec<keypoints::Frame> = (0..200)
        .map(|t| {
            let s = 0.08 * (t.min(100) as f64 / 100.0);
            hand.map(|p| {
                let q = room.apply(p);
                [0, 1, 2].map(|c| q[c] + s * fingers[c])
            })
        })
        .collect();
    let input = dir.join("kp.json");
    let json: Vec<Vec<[f64; 3]>> = frames.iter().map(|f| f.to_vec()).collect();
    std::fs::write(&input, serde_json::to_string(&json).unwrap()).unwrap();
    let wrist_travel = |ds: &std::path::Path, extra: &[&str]| {
        let (code, stdout, err) = record("relocate", &input, ds, extra);
        assert_eq!(code, 0, "{err}");
        let d = Dataset::open_existing(ds).unwrap();
        let Column::F64 { tail, data } = d.read("state").unwrap() else {
            panic!("state is not f64")
        };
        // The wrist body's world position at the first and last step, placed by MuJoCo.
        let env = dexforge::envs::Env::new("relocate").unwrap();
        let model = env.model();
        let wrist = model.name_to_id(MjtObjBase::mjOBJ_BODY, "wrist").unwrap();
        let nq = model.ffi().nq as usize;
        let mut data_mj = model.make_data();
        let mut at = |row: usize| {
            data_mj
                .qpos_mut()
                .copy_from_slice(&data[row * tail[0]..row * tail[0] + nq]);
            data_mj.forward();
            data_mj.xpos()[wrist]
        };
        let (a, b) = (at(0), at(d.len() - 1));
        (stdout, [0, 1, 2].map(|c| b[c] - a[c]))
    };
    let (stdout, moved) = wrist_travel(&dir.join("follow.zarr"), &[]);
    assert!(
        stdout.contains("base: follows the wrist") && stdout.contains("ARTx"),
        "{stdout}"
    );
    // Expected: 8 cm along what the config maps the human fingers to (the base frame's
    // A·z), in the world as the reset placed the base frame (the wrist body, its joint at 0).
    let mut env = dexforge::envs::Env::new("relocate").unwrap();
    env.reset(0);
    let model = env.model();
    let mut placed = model.make_data();
    placed.qpos_mut().copy_from_slice(env.data().qpos());
    let wrj1 = model.name_to_id(MjtObjBase::mjOBJ_JOINT, "WRJ1").unwrap();
    placed.qpos_mut()[model.jnt_qposadr()[wrj1] as usize] = 0.0;
    placed.forward();
    let wrist = model.name_to_id(MjtObjBase::mjOBJ_BODY, "wrist").unwrap();
    let r = dexforge::mjcf::math::quat_to_mat(placed.xquat()[wrist]);
    let a = config::adroit().unwrap().wrist_to_robot;
    let along = [0, 1, 2].map(|i| (0..3).map(|k| r[(i, k)] * a[(k, 2)]).sum::<f64>() * 0.08);
    let off = (0..3)
        .map(|c| (moved[c] - along[c]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(off < 0.01, "wrist moved {moved:?}, expected {along:?}");
    // Held: the base stays near where the reset put it (it settles by a few millimetres).
    let (stdout, held) = wrist_travel(&dir.join("held.zarr"), &["--hold-base"]);
    assert!(stdout.contains("base: held"), "{stdout}");
    assert!(
        held.iter().map(|x| x * x).sum::<f64>().sqrt() < 0.02,
        "{held:?}"
    );
    // A trajectory from `dexforge retarget` brings its wrist poses along.
    let traj = dir.join("traj.npy");
    let (code, _, err) = dexforge(&[
        "retarget",
        input.to_str().unwrap(),
        "--out",
        traj.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let record = |task: &str, file: &std::path::Path, ds: &str| {
        dexforge(&[
            "record",
            task,
            file.to_str().unwrap(),
            "--out",
            dir.join(ds).to_str().unwrap(),
        ])
    };
    let (code, stdout, err) = record("door", &traj, "door.zarr");
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("traj.wrist.npy) with ARTz, ARRx, ARRy, ARRz"),
        "{stdout}"
    );
    // Pen's hand has no base; a wrist file that does not fit the trajectory is refused.
    let (code, stdout, err) = record("pen", &input, "pen.zarr");
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("task 'pen' has no base joints"), "{stdout}");
    let wf = dir.join("traj.wrist.npy");
    std::fs::write(&wf, keypoints::npy_f64(&vec![0.0; 200 * 6], &[200, 6])).unwrap();
    let (code, _, err) = record("door", &traj, "door2.zarr");
    assert_eq!(code, 1);
    assert!(err.contains("traj.wrist.npy: shape [200, 6]"), "{err}");
}

#[test]
fn retarget_writes_the_joint_names_beside_the_trajectory_and_record_checks_them() {
    let dir = tmp("joints_json");
    let input = dir.join("kp.json");
    let json: Vec<Vec<[f64; 3]>> = adroit_keypoints(10).iter().map(|f| f.to_vec()).collect();
    std::fs::write(&input, serde_json::to_string(&json).unwrap()).unwrap();
    let traj = dir.join("traj.npy");
    let (code, stdout, err) = dexforge(&[
        "retarget",
        input.to_str().unwrap(),
        "--out",
        traj.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let joints_file = dir.join("traj.joints.json");
    assert!(stdout.contains("traj.joints.json"), "{stdout}");
    let names: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(&joints_file).unwrap()).unwrap();
    // One name per column: the hand's joints as the task simulates them, in column order.
    let (shape, _) = read_npy(&traj);
    assert_eq!(names.len(), shape[1]);
    let env = dexforge::envs::Env::new("door").unwrap();
    let hand = dexforge::retarget::kinematics::Kinematics::from_mujoco(env.model(), "wrist")
        .unwrap()
        .joints
        .iter()
        .map(|j| j.name.clone())
        .collect::<Vec<_>>();
    assert_eq!(names, hand);
    let record = |ds: &str| {
        dexforge(&[
            "record",
            "door",
            traj.to_str().unwrap(),
            "--out",
            dir.join(ds).to_str().unwrap(),
        ])
    };
    let (code, _, err) = record("ok.zarr");
    assert_eq!(code, 0, "{err}");
    // Columns in another order: refused, naming the file and both lists.
    let mut swapped = names.clone();
    swapped.swap(0, 1);
    std::fs::write(&joints_file, serde_json::to_string(&swapped).unwrap()).unwrap();
    let (code, _, err) = record("swapped.zarr");
    assert_eq!(code, 1);
    assert!(
        err.contains("traj.joints.json")
            && err.contains(&swapped.join(", "))
            && err.contains(&names.join(", ")),
        "{err}"
    );
    assert!(!dir.join("swapped.zarr").exists());
    std::fs::write(&joints_file, "{\"joints\": 3}").unwrap();
    let (code, _, err) = record("bad.zarr");
    assert_eq!(code, 1);
    assert!(
        err.contains("traj.joints.json") && err.contains("JSON list of joint names"),
        "{err}"
    );
}

#[test]
fn record_refuses_a_store_it_cannot_interpret_before_the_rollout_and_leaves_it_as_it_was() {
    let dir = tmp("record_refuses");
    let traj = dir.join("traj.npy");
    std::fs::write(
        &traj,
        dexforge::retarget::keypoints::npy_f64(&vec![0.0; 5 * 24], &[5, 24]),
    )
    .unwrap();
    let store = dir.join("v3.zarr");
    std::fs::create_dir_all(&store).unwrap();
    let meta = r#"{"zarr_format": 3, "node_type": "group"}"#;
    std::fs::write(store.join("zarr.json"), meta).unwrap();
    let (code, _, err) = dexforge(&[
        "record",
        "door",
        traj.to_str().unwrap(),
        "--out",
        store.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    // A v3 root group without the replay buffer's groups.
    assert!(err.contains("v3.zarr/data/zarr.json"), "{err}");
    let files: Vec<_> = std::fs::read_dir(&store).unwrap().collect();
    assert_eq!(files.len(), 1);
    assert_eq!(
        std::fs::read_to_string(store.join("zarr.json")).unwrap(),
        meta
    );
}

#[test]
fn demos_stores_expert_episodes_that_replay_and_needs_an_expert() {
    let dir = tmp("demos");
    let experts = dexforge::demos::expert_tasks();
    if let Some(t) = dexforge::envs::task_names()
        .into_iter()
        .find(|t| !experts.contains(t))
    {
        let out = dir.join("none.zarr");
        let (code, _, err) = dexforge(&["demos", t, "--n", "1", "--out", out.to_str().unwrap()]);
        assert_eq!(code, 1);
        assert!(err.contains(&format!("task '{t}': has no expert")), "{err}");
    }
    let Some(task) = experts.first() else {
        eprintln!("SKIPPED: no task has an expert");
        return;
    };
    let out = dir.join("expert.zarr");
    let demos = |seed: &str| {
        dexforge(&[
            "demos",
            task,
            "--seed",
            seed,
            "--n",
            "1",
            "--out",
            out.to_str().unwrap(),
            "--cameras",
            dexforge::envs::spec(task).unwrap().cameras[0],
            "--size",
            "16",
        ])
    };
    let (code, stdout, err) = demos("0");
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("1 episodes of") && stdout.contains("success rate"),
        "{stdout}"
    );
    let (code, stdout, _) = dexforge(&["dataset", "info", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(stdout.contains("episodes: 1 successful of 1"), "{stdout}");
    assert!(stdout.contains("episode 0: expert seed "), "{stdout}");
    // The expert's tally stays with its episodes (eval's reference line), and adds up over a
    // second generation into the same store.
    let tally = || dexforge::eval::demos::demonstrator(&out).unwrap().unwrap();
    let first = tally();
    assert!(first.successes == 1 && first.attempts >= 1, "{first:?}");
    let (code, _, err) = demos("100");
    assert_eq!(code, 0, "{err}");
    let both = tally();
    assert!(
        both.successes == 2 && both.attempts > first.attempts,
        "{first:?} then {both:?}"
    );
    let (code, stdout, err) = dexforge(&["replay", task, out.to_str().unwrap(), "--episode", "0"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        (v["reproduced"].clone(), v["success"].clone()),
        (true.into(), true.into()),
        "{stdout}"
    );
}

#[test]
fn demos_makes_a_zarr_v3_float64_store_on_request_and_appends_keep_its_format_and_dtypes() {
    let Some(&dexforge::demos::ExpertEntry { task, .. }) = dexforge::demos::EXPERTS.first() else {
        eprintln!("SKIPPED: no task has an expert");
        return;
    };
    let out = tmp("demos-v3").join("v3.zarr");
    let path = out.to_str().unwrap();
    let demos = |extra: &[&str]| {
        let mut args = vec!["demos", task, "--n", "1", "--out", path];
        args.extend(extra);
        dexforge(&args)
    };
    let (code, _, err) = demos(&["--zarr-format", "4"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown zarr format '4' (2 or 3)"), "{err}");
    let (code, _, err) = demos(&["--dtype", "float16"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown dtype 'float16'"), "{err}");
    assert!(!out.exists(), "refused arguments create nothing");
    let (code, _, err) = demos(&["--zarr-format", "3", "--dtype", "float64"]);
    assert_eq!(code, 0, "{err}");
    let data_type = |key: &str| {
        let f = out.join("data").join(key).join("zarr.json");
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(f).unwrap()).unwrap();
        v["data_type"].as_str().unwrap().to_string()
    };
    assert!(!out.join(".zgroup").exists());
    // Asked for the defaults (zarr v2, float32), the second run appends in the store's own.
    let (code, _, err) = demos(&["--seed", "50"]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.join(".zgroup").exists());
    for (key, want) in [
        ("action", "float64"),
        ("success", "bool"),
        ("state", "float64"),
    ] {
        assert_eq!(data_type(key), want, "{key}");
    }
    let (code, stdout, _) = dexforge(&["dataset", "info", path]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("2 episodes") && stdout.contains("zarr v3"),
        "{stdout}"
    );
    let (code, stdout, err) = dexforge(&["replay", task, path, "--episode", "1"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["reproduced"], true, "{stdout}");
}

#[test]
fn demos_writes_successful_episodes_of_every_dapg_and_tool_task() {
    // `dexforge demos pan --n 3 --out x.zarr --cameras top --size 64` at test scale for each
    // of the eight benchmark tasks: one episode, a task camera at 16x16, then `dataset info`.
    use dexforge::envs::{Family, registry};
    let dir = tmp("demos-every");
    let mut tasks = 0;
    for entry in registry::entries() {
        let spec = &entry.spec;
        if !matches!(spec.family, Family::Dapg | Family::Tool) {
            continue;
        }
        tasks += 1;
        let out = dir.join(format!("{}.zarr", spec.name));
        let camera = spec.cameras[0];
        let (code, stdout, err) = dexforge(&[
            "demos",
            spec.name,
            "--n",
            "1",
            "--out",
            out.to_str().unwrap(),
            "--cameras",
            camera,
            "--size",
            "16",
        ]);
        assert_eq!(code, 0, "{}: {err}", spec.name);
        assert!(stdout.contains("1 episodes of"), "{}: {stdout}", spec.name);
        let (code, stdout, err) = dexforge(&["dataset", "info", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{}: {err}", spec.name);
        assert!(
            stdout.contains("episodes: 1 successful of 1") && stdout.contains(camera),
            "{}: {stdout}",
            spec.name
        );
    }
    assert_eq!(tasks, 8, "the four DAPG and four tool tasks");
}

#[test]
fn imported_dapg_episodes_replay_from_the_dataset() {
    let out = tmp("dapg").join("door.zarr");
    let shared = std::env::var_os("DEXFORGE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    let pickle = shared.join("datasets/dapg/door-v0_demos.pickle");
    if !pickle.is_file() {
        eprintln!("SKIPPED the import: {} is absent", pickle.display());
        return;
    }
    let (code, stdout, err) = dexforge(&[
        "dataset",
        "import-dapg",
        pickle.to_str().unwrap(),
        "--task",
        "door",
        "--out",
        out.to_str().unwrap(),
        "--limit",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("1 episodes of door imported"), "{stdout}");
    let (code, stdout, _) = dexforge(&["dataset", "info", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("episode 0: dapg source episode 0, 300 steps"),
        "{stdout}"
    );
    let (code, stdout, err) =
        dexforge(&["replay", "door", out.to_str().unwrap(), "--episode", "0"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["reproduced"], true, "{stdout}");
    assert_eq!(v["steps"], 300);
    let (code, _, err) = dexforge(&["replay", "door", out.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("say which episode with --episode K"), "{err}");
    let (code, _, err) = dexforge(&["replay", "pen", out.to_str().unwrap(), "--episode", "0"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("holds episodes of task 'door', not 'pen'"),
        "{err}"
    );
}

/// Runs dexforge with standard output on `stdout`; exit code and standard error.
fn dexforge_to(args: &[&str], stdout: std::process::Stdio) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args(args)
        .stdout(stdout)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn an_unwritable_standard_output_is_an_error_with_exit_1_not_a_panic() {
    let door = scene("door");
    let commands: [&[&str]; 4] = [
        &["tasks"],
        &["tasks", "--json"],
        &["asset", "--list"],
        &["validate", &door],
    ];
    for args in commands {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let (code, err) = dexforge_to(args, full.into());
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(
            err.contains("standard output") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
        // A reader that has gone away (`dexforge tasks | head -0`): a broken pipe.
        let mut child = Command::new(env!("CARGO_BIN_EXE_dexforge"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("standard output") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn record_refuses_an_unreadable_wrist_file_instead_of_holding_the_base() {
    let dir = tmp("record_bad_wrist");
    let traj = dir.join("traj.npy");
    std::fs::write(
        &traj,
        dexforge::retarget::keypoints::npy_f64(&[0.0; 24 * 5], &[5, 24]),
    )
    .unwrap();
    // A folder where the wrist poses should be: an error naming it, and no dataset written.
    std::fs::create_dir_all(dir.join("traj.wrist.npy")).unwrap();
    let out = dir.join("ds.zarr");
    let (code, _, err) = dexforge(&[
        "record",
        "relocate",
        traj.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("traj.wrist.npy"), "{err}");
    assert!(!out.exists(), "nothing is recorded");
}

/// A Rokoko Studio v3 recording of a right hand (Y up, Z forward; palm down, fingers forward)
/// that moves `travel` m along its fingers (from the wrist towards the middle finger's base)
/// over `n` frames while its fingers curl.
fn rokoko_recording(n: usize, travel: f64) -> serde_json::Value {
    use serde_json::json;
    let fingers = ["Thumb", "Index", "Middle", "Ring", "Little"];
    let segments = ["Proximal", "Medial", "Distal"];
    let packets: Vec<serde_json::Value> = (0..n)
        .map(|t| {
            let s = t as f64 / (n - 1) as f64;
            // The middle finger's base sits at (0, 0.01, 0.09).
            let (dy, dz) = (travel * s * 0.01 / 0.0906, travel * s * 0.09 / 0.0906);
            let bone = |x: f64, y: f64, z: f64| {
                json!({"position": {"x": x, "y": y + dy, "z": z + dz},
                       "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}})
            };
            let mut body = serde_json::Map::new();
            body.insert("rightHand".into(), bone(0.0, 0.0, 0.0));
            for (i, f) in fingers.iter().enumerate() {
                for (k, seg) in segments.iter().enumerate() {
                    // Curling: the medial and distal bones go down, towards the palm side
                    // (-y), and come back towards the wrist.
                    let curl = 0.6 * s * k as f64;
                    let (y, z) = (
                        0.01 - 0.03 * curl.sin(),
                        0.09 + 0.03 * k as f64 * curl.cos(),
                    );
                    body.insert(
                        format!("right{f}{seg}"),
                        bone(-0.04 + 0.02 * i as f64, y, z),
                    );
                }
            }
            let meta = json!({"hasGloves": true, "hasLeftGlove": false, "hasRightGlove": true});
            json!({"version": 3, "fps": 10, "scene": {"timestamp": t as f64 * 0.1,
                   "actors": [{"name": "a", "meta": meta, "body": body}]}})
        })
        .collect();
    serde_json::Value::Array(packets)
}

#[test]
fn a_rokoko_recording_drives_the_twin_end_to_end() {
    use dexforge::datasets::{Column, Dataset};
    let dir = tmp("twin_glove");
    let glove = dir.join("glove.json");
    std::fs::write(&glove, rokoko_recording(30, 0.05).to_string()).unwrap();
    // Retargeted onto the shipped ORCA hand: 17 columns in the twin's joint order.
    let traj = dir.join("traj.npy");
    let (code, stdout, err) = dexforge(&[
        "retarget",
        glove.to_str().unwrap(),
        "--hand",
        "orca",
        "--out",
        traj.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("30 frames x 17 joints"), "{stdout}");
    let names: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("traj.joints.json")).unwrap())
            .unwrap();
    assert_eq!(names, dexforge::envs::twin::HAND_JOINTS);
    // Recorded straight from the glove file and from the trajectory: the same episode.
    for (input, ds) in [(&glove, "glove.zarr"), (&traj, "traj.zarr")] {
        let out = dir.join(ds);
        let (code, stdout, err) = dexforge(&[
            "record",
            "orca-pan",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        assert!(
            stdout.contains("episode 0 of 30 steps")
                && stdout.contains("base: the end effector follows the wrist"),
            "{stdout}"
        );
        let d = Dataset::open_existing(&out).unwrap();
        let Column::F64 { tail, data } = d.read("action").unwrap() else {
            panic!("action is not f64")
        };
        assert_eq!(tail, [24]);
        let (first, last) = (&data[..24], &data[data.len() - 24..]);
        // The hand moved 5 cm along its fingers; the twin's fingers point down at the reset,
        // so the end-effector target went 5 cm down, its orientation unchanged.
        assert!(
            (last[2] - first[2] + 0.05).abs() < 1e-3,
            "{first:?} {last:?}"
        );
        assert!((last[0] - first[0]).abs() < 1e-3 && (last[1] - first[1]).abs() < 1e-3);
        assert!((3..7).all(|i| (last[i] - first[i]).abs() < 1e-9));
        // The curling fingers bend the hand's flexion joints.
        let mcp = 7 + names.iter().position(|n| n == "right_middle_mcp").unwrap();
        assert!(
            last[mcp] - first[mcp] > 0.1,
            "{} -> {}",
            first[mcp],
            last[mcp]
        );
    }
}

#[test]
fn a_redirected_long_run_prints_progress_lines_at_an_interval() {
    // stderr is a pipe here, as in a batch job's log: no bar, plain lines every 0.1 s.
    let out = tmp("progress").join("door.zarr");
    let run = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args([
            "demos",
            "door",
            "--n",
            "3",
            "--threads",
            "1",
            "--cameras",
            "top",
        ])
        .args(["--size", "96", "--out"])
        .arg(&out)
        .env("DEXFORGE_PROGRESS_INTERVAL", "0.1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("door: ") && l.contains("/3 episodes"))
        .collect();
    assert!(lines.len() >= 2, "{err}");
    // No bar drawing reaches the log.
    assert!(!err.contains('\r') && !err.contains("[="), "{err}");
    // Turned off, the log holds none.
    let run = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args(["demos", "door", "--n", "1", "--threads", "1", "--out"])
        .arg(tmp("progress-off").join("door.zarr"))
        .env("DEXFORGE_PROGRESS_INTERVAL", "0")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!err.contains("/1 episodes"), "{err}");
}
