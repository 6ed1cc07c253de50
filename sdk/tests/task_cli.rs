//! `dexforge task new|check`, and task files where commands take a task: exit codes and the
//! reasons a check gives.

use std::path::PathBuf;
use std::process::Command;

fn dexforge(dir: &PathBuf, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dexforge"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-task-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn task_new_writes_a_file_that_checks_and_never_overwrites() {
    let dir = tmp("new");
    let (code, out, err) = dexforge(&dir, &["task", "new", "mug"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(dir.join("mug.toml").exists());
    let (code, _, err) = dexforge(&dir, &["task", "new", "mug"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("mug.toml: already exists; not overwritten"),
        "{err}"
    );
    let (code, _, err) = dexforge(&dir, &["task", "new", "my mug"]);
    assert_eq!(code, 1);
    assert!(err.contains("must be non-empty ASCII letters"), "{err}");
    let (code, out, err) = dexforge(
        &dir,
        &[
            "task",
            "check",
            "mug.toml",
            "--seeds",
            "2",
            "--cost-steps",
            "10",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("passed") && out.contains("relocate"), "{out}");
    assert!(dir.join("mug.sheet.png").exists());
    // A task file goes where a task name goes.
    let (code, out, err) = dexforge(
        &dir,
        &[
            "render", "mug.toml", "--camera", "top", "--size", "64x48", "--out", "mug.png",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("mug, camera top"), "{out}");
    let (code, out, err) = dexforge(&dir, &["scene", "mug.toml", "--out", "scene"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(dir.join("scene").join("mug.xml").exists());
}

#[test]
fn task_check_exits_1_with_the_reason_and_its_line() {
    let dir = tmp("check");
    dexforge(&dir, &["task", "new", "floater", "--out", "floater.toml"]);
    let path = dir.join("floater.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("pos = [-0.1, -0.05, 0.0]", "pos = [-0.1, -0.05, 0.2]");
    std::fs::write(&path, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.contains("asset = \"cup\""))
        .unwrap()
        + 1;
    let (code, out, err) = dexforge(
        &dir,
        &[
            "task",
            "check",
            "floater.toml",
            "--seeds",
            "1",
            "--cost-steps",
            "0",
        ],
    );
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        err.contains(&format!("floater.toml:{line}:"))
            && err.contains("object 'cup': does not stay where it is put"),
        "{err}"
    );
    // A goal configuration off the table: the cup falls from it, and the sheet's last row
    // shows where it went.
    std::fs::write(
        &path,
        std::fs::read_to_string(&path)
            .unwrap()
            .replace("pos = [-0.1, -0.05, 0.2]", "pos = [-0.1, -0.05, 0.0]")
            .replace(
                "pos = [0.12, 0.1, 0.0]\nsize = 0.05",
                "pos = [1.2, 0.1, 0.0]\nsize = 0.05",
            ),
    )
    .unwrap();
    let (code, out, err) = dexforge(&dir, &["task", "check", "floater.toml", "--seeds", "1"]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("does not hold at rest"), "{err}");
    assert!(
        out.contains("row 2: the last goal configuration after its steps at rest, cup falls"),
        "{out}"
    );
    assert!(dir.join("floater.sheet.png").exists());
    // A file that cannot be read at all: the key and its line.
    std::fs::write(&path, text.replace("horizon = 400", "horizon = -4")).unwrap();
    let (code, _, err) = dexforge(&dir, &["task", "check", "floater.toml"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("task.horizon: must be at least 1, got -4"),
        "{err}"
    );
}

#[test]
fn the_shipped_tool_task_files_pass_their_check() {
    let dir = tmp("shipped");
    let (code, out, err) = dexforge(
        &dir,
        &["task", "check", "iron", "--seeds", "1", "--cost-steps", "0"],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("task 'iron'") && out.contains("passed"),
        "{out}"
    );
}

#[test]
fn a_mesh_outside_the_task_files_folder_needs_allow_assets() {
    let dir = tmp("allow");
    let shared = dir.join("shared-meshes");
    std::fs::create_dir_all(&shared).unwrap();
    let cube = dexforge::assets::mesh::Mesh::cuboid([20.0; 3]).translated([0.0, 0.0, 20.0]);
    std::fs::write(shared.join("cube.stl"), cube.to_stl()).unwrap();
    let task = dir.join("task");
    std::fs::create_dir_all(&task).unwrap();
    dexforge(&task, &["task", "new", "cube-task", "--out", "cube.toml"]);
    let path = task.join("cube.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replacen(
            "asset = \"cup\"\nparams = { radius = 0.035, height = 0.08 }",
            "name = \"cup\"\nmesh = \"../shared-meshes/cube.stl\"\nscale = 0.001",
            1,
        )
        .replace("\"cup_mouth\"", "\"body:cup\"");
    std::fs::write(&path, text).unwrap();
    let render = [
        "render",
        "cube.toml",
        "--camera",
        "top",
        "--size",
        "32x24",
        "--out",
        "c.png",
    ];
    let (code, _, err) = dexforge(&task, &render);
    assert_eq!(code, 1);
    assert!(
        err.contains("'../shared-meshes/cube.stl' is not a file of the task file's folder")
            && err.contains("--allow-assets"),
        "{err}"
    );
    let allowed: Vec<&str> = ["--allow-assets", "../shared-meshes"]
        .into_iter()
        .chain(render)
        .collect();
    let (code, out, err) = dexforge(&task, &allowed);
    assert_eq!(code, 0, "{out}{err}");
    assert!(task.join("c.png").exists());
}

/// The example task file of `examples/tasks/`.
fn push_block() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/tasks/push_block.toml"
    )
    .into()
}

#[test]
fn the_example_task_file_passes_its_check() {
    let dir = tmp("example");
    let (code, out, err) = dexforge(
        &dir,
        &[
            "task",
            "check",
            &push_block(),
            "--seeds",
            "2",
            "--cost-steps",
            "0",
            "--sheet",
            "sheet.png",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("task 'push-block'") && out.contains("passed"),
        "{out}"
    );
}

#[test]
fn demos_plans_a_task_file_with_mpc_into_episodes_that_replay() {
    let dir = tmp("mpc");
    let (code, out, err) = dexforge(
        &dir,
        &[
            "demos",
            &push_block(),
            "--planner",
            "mpc",
            "--n",
            "1",
            "--out",
            "push.zarr",
            "--threads",
            "1",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("1 episodes of push-block stored") && out.contains("1 successes"),
        "{out}"
    );
    let (code, out, err) = dexforge(
        &dir,
        &["replay", &push_block(), "push.zarr", "--episode", "0"],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("\"success\":true") && out.contains("\"reproduced\":true"),
        "{out}"
    );
    let (code, out, err) = dexforge(&dir, &["dataset", "info", "push.zarr"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("episode 0: mpc seed 0"), "{out}");
    // A planner plans instead of an expert or a policy.
    let (code, _, err) = dexforge(
        &dir,
        &[
            "demos",
            &push_block(),
            "--planner",
            "mpc",
            "--source",
            "dapg-policy",
            "--out",
            "x.zarr",
        ],
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("--planner: plans instead of an expert"),
        "{err}"
    );
}
