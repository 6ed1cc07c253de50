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
    for sub in ["validate", "fmt", "demo"] {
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
