//! The command line as people use it: pipes, wrong files, wrong units, frame rates, and the
//! outputs they expect beside the ones asked for.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::{dexforge, record, tmp};

/// A `.npy` file of float64 `rows x cols` values.
fn npy(path: &Path, rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64) {
    let v: Vec<f64> = (0..rows * cols).map(|k| f(k / cols, k % cols)).collect();
    std::fs::write(
        path,
        dexforge::retarget::keypoints::npy_f64(&v, &[rows, cols]),
    )
    .unwrap();
}

#[test]
fn a_closed_pipe_ends_the_program_without_a_panic() {
    use std::os::fd::FromRawFd;
    // A pipe whose reader is already gone: every write to it fails with EPIPE, as when
    // `head -1` has read its line.
    let mut fds = [0i32; 2];
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    unsafe { libc::close(fds[0]) };
    let stdout = unsafe { Stdio::from_raw_fd(fds[1]) };
    let out = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .arg("tasks")
        .stdout(stdout)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // No panic: the write error is reported, naming standard output, and the exit status is 1.
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("standard output"), "{err}");
    assert_eq!(out.status.code(), Some(1), "{err}");
}

#[test]
fn replay_of_a_file_that_is_not_a_json_demo_says_what_it_expected() {
    let dir = tmp("replay");
    let traj = dir.join("traj.npy");
    npy(&traj, 3, 24, |_, _| 0.0);
    let (code, _, err) = dexforge(&["replay", "door", traj.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("is a NumPy .npy file") && err.contains("expected a JSON demo"),
        "{err}"
    );
    let bin = dir.join("demo.bin");
    std::fs::write(&bin, [0xffu8, 0xfe, 0x00, 0x80]).unwrap();
    let (code, _, err) = dexforge(&["replay", "door", bin.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("is not text") && err.contains("expected a JSON demo"),
        "{err}"
    );
    assert!(!err.contains("valid UTF-8"), "{err}");
}

#[test]
fn retarget_refuses_an_output_that_is_not_npy_and_writes_nothing() {
    let dir = tmp("retarget");
    let kp = dir.join("kp.npy");
    npy(&kp, 2, 63, |_, k| k as f64 * 0.001);
    let out = dir.join("t.csv");
    let (code, _, err) = dexforge(&[
        "retarget",
        kp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("t.csv") && err.contains(".npy"), "{err}");
    assert!(!out.exists());
}

#[test]
fn record_refuses_targets_far_outside_the_joint_ranges_and_reports_near_ones() {
    let dir = tmp("record-range");
    let traj = dir.join("traj.npy");
    let ds = dir.join("d.zarr");
    npy(
        &traj,
        4,
        24,
        |t, j| if t == 2 && j == 5 { 50.0 } else { 0.0 },
    );
    let (code, _, err) = record("door", &traj, &ds, &[]);
    assert_eq!(code, 1);
    assert!(
        err.contains("frame 2, joint") && err.contains("target 50"),
        "{err}"
    );
    assert!(!ds.exists(), "nothing is recorded");
    // A little beyond a range: recorded, and said.
    npy(&traj, 4, 24, |_, _| 0.4);
    let (code, _, err) = record("door", &traj, &ds, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("outside their joint's range"), "{err}");
}

#[test]
fn record_fps_resamples_the_input_to_the_control_rate() {
    let dir = tmp("record-fps");
    let traj = dir.join("traj.npy");
    let ds = dir.join("d.zarr");
    // 31 frames at 30 fps: one second, 100 control steps of door (5 x 2 ms) and the last frame.
    npy(
        &traj,
        31,
        24,
        |t, j| if j >= 2 { 0.01 * t as f64 } else { 0.0 },
    );
    let (code, out, err) = record("door", &traj, &ds, &["--fps", "30"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("31 frames at 30 fps resampled to 101 control steps"),
        "{err}"
    );
    // The first episode is episode 0, as `dataset info` lists it and `replay --episode` takes it.
    assert!(out.contains("episode 0 of 101 steps"), "{out}");
    let (_, out, _) = dexforge(&["dataset", "info", ds.to_str().unwrap()]);
    assert!(out.contains("  episode 0: "), "{out}");
    assert!(
        out.contains("task door, 100 steps per second, robot adroit"),
        "{out}"
    );
}

#[test]
fn decompose_writes_an_mjcf_model_of_its_hulls_that_compiles() {
    let dir = tmp("decompose");
    // An L-shaped bar: not convex, so more than one hull.
    let outline = [
        [0.0, 0.0],
        [0.06, 0.0],
        [0.06, 0.02],
        [0.02, 0.02],
        [0.02, 0.06],
        [0.0, 0.06],
    ];
    let mesh = dexforge::assets::mesh::Mesh::prism(&outline, 0.0, 0.02);
    let stl = dir.join("part.stl");
    std::fs::write(&stl, mesh.to_stl()).unwrap();
    let decompose = |mesh: &Path, out: &Path| {
        dexforge(&[
            "decompose",
            mesh.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let out = dir.join("hulls");
    let (code, stdout, err) = decompose(&stl, &out);
    assert_eq!(code, 0, "{err}");
    let xml = out.join("part.xml");
    assert!(stdout.contains(xml.to_str().unwrap()), "{stdout}");
    let hulls = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "stl")
        })
        .count();
    let (code, v, err) = dexforge(&["validate", xml.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(hulls >= 2, "{hulls} hulls");
    assert!(v.contains(&format!("ngeom={hulls}")), "{v}");
    // The same bar as ASCII STL and as OBJ: the same hulls; a convex cube stays whole.
    let cube = dexforge::assets::mesh::Mesh::cuboid([0.02; 3]);
    for (file, text) in [
        ("part_ascii.stl", mesh.to_ascii_stl("part")),
        (
            "part.obj",
            dexforge::assets::mesh::Mesh::from_stl(&mesh.to_stl())
                .unwrap()
                .to_obj(),
        ),
        ("cube.obj", cube.to_obj()),
    ] {
        let path = dir.join(file);
        std::fs::write(&path, text).unwrap();
        let (code, stdout, err) = decompose(&path, &dir.join(format!("hulls-{file}")));
        assert_eq!(code, 0, "{file}: {err}");
        let want = if file == "cube.obj" { 1 } else { hulls };
        let s = if want == 1 { "" } else { "s" };
        assert!(
            stdout.contains(&format!(": {want} convex hull{s} (auto)")),
            "{file}: {stdout}"
        );
    }
}

#[test]
fn the_contact_sheet_has_gaps_between_its_tiles() {
    let dir = tmp("sheet");
    let png = dir.join("sheet.png");
    let (code, out, err) = dexforge(&[
        "contact-sheet",
        "--out",
        png.to_str().unwrap(),
        "--size",
        "16",
    ]);
    assert_eq!(code, 0, "{err}");
    let (width, height, buf) = common::read_png(&png);
    let gap = 8u32;
    // Two rows per tool task: after the reset, and at the expert's success.
    assert_eq!((width, height), (3 * 16 + 2 * gap, 8 * 16 + 7 * gap));
    let w = width as usize;
    let px = |x: usize, y: usize| &buf[(y * w + x) * 3..(y * w + x) * 3 + 3];
    // The column between the first two tiles and the row between the first two rows are white.
    assert!((0..height as usize).all(|y| px(16 + gap as usize / 2, y) == [255, 255, 255]));
    assert!((0..w).all(|x| px(x, 16 + gap as usize / 2) == [255, 255, 255]));
    // Each task's second row is its expert at the success step: another state than the reset.
    let tile = |row: usize| -> Vec<u8> {
        let top = row * (16 + gap as usize);
        (top..top + 16)
            .flat_map(|y| (0..w).flat_map(move |x| px(x, y).to_vec()))
            .collect()
    };
    for (k, task) in ["pan", "brush", "drill", "iron"].iter().enumerate() {
        assert!(out.contains(&format!("{task} seed ")), "{out}");
        assert_ne!(
            tile(2 * k),
            tile(2 * k + 1),
            "{task}: the success row repeats the reset"
        );
    }
}
