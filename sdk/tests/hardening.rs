//! Hostile input through the command line: what the reliability probe found, each refused
//! with a message naming where, never an abort (RELIABILITY.md).

mod common;

use common::{dexforge, tmp};

#[test]
fn validate_refuses_format_characters_in_class_references_and_names() {
    let d = tmp("validate_format");
    let cases = [
        ("class.xml", "<geom class=\"%n\" size=\"0.1\"/>", "class"),
        (
            "names.xml",
            "<body name=\"%s%s%s\"><geom size=\"0.1\"/></body>",
            "name",
        ),
    ];
    for (file, element, attr) in cases {
        let path = d.join(file);
        let text = format!("<mujoco>\n  <worldbody>\n    {element}\n  </worldbody>\n</mujoco>\n");
        std::fs::write(&path, text).unwrap();
        let (code, out, err) = dexforge(&["validate", path.to_str().unwrap()]);
        assert_eq!(code, 1, "{file}: {err}");
        assert!(out.is_empty(), "{out}");
        assert!(
            err.contains(&format!("{file}:3: <")) && err.contains(&format!("attribute '{attr}'")),
            "{err}"
        );
        assert!(err.contains("%") && !err.contains("MuJoCo:"), "{err}");
    }
}

/// Runs `dexforge ARGS` in the background.
fn spawn(args: &[&str]) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn two_demos_processes_appending_to_one_store_keep_every_episodes_seed_and_state() {
    use dexforge::demos::stored::{read_episodes, replay_episode};
    let d = tmp("demos_race");
    let out = d.join("race.zarr");
    let out_s = out.to_str().unwrap();
    let rounds = 4;
    let mut seeds = Vec::new();
    for round in 0..rounds {
        // Two writers started together, each storing 3 episodes (seeds S, S+1, S+2).
        let (a, b) = (1000 * round + 100, 1000 * round + 500);
        let writers: Vec<_> = [a, b]
            .iter()
            .map(|s| {
                let seed = s.to_string();
                let args = ["demos", "door", "--n", "3", "--out", out_s, "--seed", &seed];
                spawn(&[&args[..], &["--threads", "1"]].concat())
            })
            .collect();
        for w in writers {
            let done = w.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&done.stderr);
            assert!(done.status.success(), "round {round}: {err}");
        }
        // An attempt the expert fails is not stored: the next seed is tried.
        seeds.extend([a..a + 60, b..b + 60]);
    }
    let episodes = read_episodes(&out, "door").unwrap();
    assert_eq!(episodes.len(), 6 * rounds as usize);
    let mut stored: Vec<u64> = episodes.iter().map(|e| e.meta.seed.unwrap()).collect();
    stored.sort();
    stored.dedup();
    assert_eq!(stored.len(), episodes.len(), "a seed stored twice");
    for range in &seeds {
        let of_writer = stored.iter().filter(|&s| range.contains(s)).count();
        assert_eq!(of_writer, 3, "seeds {range:?}: {stored:?}");
    }
    let mut env = dexforge::envs::Env::new("door").unwrap();
    for e in &episodes {
        let seed = e.meta.seed.unwrap();
        // The stored initial state is the one its seed resets to ...
        env.reset(seed);
        let reset = env.get_state();
        assert_eq!(reset.qpos, e.meta.init_state.qpos, "episode {}", e.index);
        assert_eq!(reset.scene, e.meta.init_state.scene, "episode {}", e.index);
        // ... and the stored actions from it give the stored outcome.
        let r = replay_episode(&mut env, e).unwrap();
        assert_eq!(e.actions.len(), e.meta.steps, "episode {}", e.index);
        let outcome = (r.steps, r.goal_achieved_steps, r.success);
        let expected = (e.meta.steps, e.meta.goal_steps, e.meta.success);
        assert_eq!(outcome, expected, "episode {} (seed {seed})", e.index);
    }
}

#[test]
fn the_live_receiver_listens_on_the_loopback_address_unless_told_otherwise() {
    use std::io::BufRead;
    let d = tmp("live_bind");
    let out = d.join("traj.npy");
    let args = ["retarget", "--live", "0", "--seconds", "0.2", "--out"];
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args(args)
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let _ = child.wait();
    assert!(first.starts_with("listening on 127.0.0.1:"), "{first}");
}

/// The repository's root (the sample inputs of `examples/data`).
fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

#[test]
fn a_link_to_dev_zero_is_refused_by_every_reader_naming_the_file_and_its_limit() {
    let d = tmp("dev_zero");
    let keypoints = root().join("examples/data/keypoints.npy");
    let keypoints = keypoints.to_str().unwrap();
    // (file, arguments with FILE for it, the limit's name)
    let cases: [(&str, &[&str], &str); 10] = [
        ("m.xml", &["validate", "FILE"], "an MJCF file"),
        ("m.stl", &["decompose", "FILE", "--out", "OUT"], "a mesh"),
        ("t.toml", &["task", "check", "FILE"], "a task file"),
        (
            "k.npy",
            &["retarget", "FILE", "--out", "OUT/o.npy"],
            "a keypoint",
        ),
        (
            "g.bvh",
            &["retarget", "FILE", "--out", "OUT/o.npy"],
            "a keypoint or glove",
        ),
        (
            "g.json",
            &["retarget", "FILE", "--out", "OUT/o.npy"],
            "a keypoint or glove",
        ),
        (
            "c.yml",
            &[
                "retarget",
                keypoints,
                "--config",
                "FILE",
                "--out",
                "OUT/o.npy",
            ],
            "a retargeting config",
        ),
        (
            "h.urdf",
            &[
                "retarget",
                keypoints,
                "--hand",
                "FILE",
                "--config",
                "FILE",
                "--out",
                "OUT/o.npy",
            ],
            "a URDF file",
        ),
        ("d.json", &["replay", "door", "FILE"], "a demonstration"),
        (
            "s.toml",
            &["eval", "run", "FILE", "--out", "OUT/ev"],
            "an eval spec",
        ),
    ];
    let out = d.join("out");
    for (name, args, limit) in cases {
        let file = d.join(name);
        let _ = std::fs::remove_file(&file);
        std::os::unix::fs::symlink("/dev/zero", &file).unwrap();
        let args: Vec<String> = args
            .iter()
            .map(|a| {
                a.replace("FILE", file.to_str().unwrap())
                    .replace("OUT", out.to_str().unwrap())
            })
            .collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let started = std::time::Instant::now();
        let (code, _, err) = dexforge(&args);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(
            err.contains(&format!(
                "{}: a character device, not a file: refused",
                file.display()
            )) && err.contains(limit),
            "{name}: {err}"
        );
        assert!(started.elapsed().as_secs() < 20, "{name}");
    }
}

#[test]
fn a_pipe_that_never_ends_is_read_up_to_the_limit_and_refused() {
    let d = tmp("endless_pipe");
    let fifo = d.join("endless.xml");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    // The writer gives zeros until the reader lets go of the pipe.
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
            let block = vec![0u8; 1 << 16];
            while f.write_all(&block).is_ok() {}
        })
    };
    let (code, _, err) = dexforge(&["validate", fifo.to_str().unwrap()]);
    writer.join().unwrap();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("endless.xml: more bytes: past the limit of 64 MiB on an MJCF file; refused"),
        "{err}"
    );
}

/// Runs `dexforge ARGS` with every write past `bytes` bytes of a file failing, as on a disk
/// that fills (RLIMIT_FSIZE; SIGXFSZ ignored, so the write returns EFBIG): code, stdout,
/// stderr.
fn dexforge_on_a_full_disk(bytes: u64, args: &[&str]) -> (i32, String, String) {
    use std::os::unix::process::CommandExt;
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_dexforge"));
    cmd.args(args);
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every path under `dir`, sorted, relative to it.
fn tree(dir: &std::path::Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            out.push(p.strip_prefix(dir).unwrap().display().to_string());
            if p.is_dir() {
                todo.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn render_retarget_and_scene_on_a_full_disk_fail_and_leave_no_partial_output() {
    let d = tmp("full_disk");
    std::fs::write(d.join("kept.txt"), "there before").unwrap();
    let png = d.join("frame.png");
    let (code, out, err) = dexforge_on_a_full_disk(
        0,
        &[
            "render",
            "door",
            "--camera",
            "top",
            "--size",
            "16x16",
            "--out",
            png.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{out}{err}");
    assert!(!out.contains("wrote"), "{out}");
    assert!(err.contains("frame.png: File too large"), "{err}");
    let keypoints = root().join("examples/data/keypoints.npy");
    let traj = d.join("traj.npy");
    let (code, out, err) = dexforge_on_a_full_disk(
        0,
        &[
            "retarget",
            keypoints.to_str().unwrap(),
            "--out",
            traj.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("traj.npy: File too large"), "{err}");
    // Room for the small files of a scene, not for its largest mesh.
    let scene = d.join("scene/door");
    let (code, out, err) = dexforge_on_a_full_disk(
        64 << 10,
        &["scene", "door", "--out", scene.to_str().unwrap()],
    );
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("File too large"), "{err}");
    assert_eq!(tree(&d), ["kept.txt"], "{err}");
    // With room, each writes its files.
    let (code, _, err) = dexforge(&["scene", "door", "--out", scene.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(scene.join("door.xml").is_file());
    assert!(tree(&scene).iter().all(|p| !p.contains(".partial")));
}

#[test]
fn a_config_naming_a_link_the_hand_lacks_names_the_file_and_the_key() {
    let d = tmp("config_link");
    let cfg = d.join("cfg.yml");
    let adroit = std::fs::read_to_string(root().join("retarget/configs/adroit.yml")).unwrap();
    let edited = adroit.replacen(
        "target_task_link_names: [S_thtip",
        "target_task_link_names: [nolink_thtip",
        1,
    );
    assert_ne!(edited, adroit);
    std::fs::write(&cfg, edited).unwrap();
    let keypoints = root().join("examples/data/keypoints.npy");
    let out = d.join("o.npy");
    let args = [
        "retarget",
        keypoints.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let (code, _, err) = dexforge(&args);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("cfg.yml: target_task_link_names[0]: no link or site named 'nolink_"),
        "{err}"
    );
}
