//! `dexforge view` on a real X server (Xvfb): an X screenshot of its window (xwd) shows the
//! same pixels as the offscreen render of the same state and camera, when paused at reset,
//! after seeded random steps and from the free camera; keys typed into it (xdotool) step,
//! reset, switch actions and cameras, pause and quit; without a display it fails with the
//! reason. Skipped, with the reason printed, only where Xvfb is not installed
//! (scripts/setup.sh installs it, xwd and xdotool).

mod common;

use common::{Notes, Xvfb, dexforge, read_png, tmp};
use dexforge::envs::rng::Rng;
use dexforge::envs::{Env, Image, RenderOptions};
use dexforge::mjcf::mujoco_rs::prelude::MjvCamera;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Command, Stdio};

/// Runs `dexforge view` on a private X server.
trait Grab {
    fn view_and_grab(&self, dir: &Path, args: &[&str]) -> (Image, String);
}

impl Grab for Xvfb {
    /// Runs `dexforge view ARGS --hold` on this display until its frames are shown, takes an
    /// X screenshot of its window, lets it exit, and returns the screenshot and its stdout line.
    fn view_and_grab(&self, dir: &Path, args: &[&str]) -> (Image, String) {
        let mut view = Command::new(env!("CARGO_BIN_EXE_dexforge"))
            .arg("view")
            .args(args)
            .arg("--hold")
            .env("DISPLAY", &self.display)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(view.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let xwd = dir.join("window.xwd");
        let grabbed = Command::new("xwd")
            .args(["-silent", "-name", "dexforge view: relocate", "-out"])
            .arg(&xwd)
            .env("DISPLAY", &self.display)
            .status();
        // Closing its standard input ends the hold.
        drop(view.stdin.take());
        let status = view.wait().unwrap();
        let mut err = String::new();
        view.stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        assert!(status.success(), "dexforge view: {status}: {err}");
        assert!(
            grabbed
                .expect("xwd (scripts/setup.sh installs x11-apps)")
                .success(),
            "xwd failed"
        );
        (xwd_image(&xwd), line)
    }
}

/// An XWD screenshot as RGB, decoded by ffmpeg (which scripts/setup.sh installs).
fn xwd_image(xwd: &Path) -> Image {
    let png = xwd.with_extension("png");
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i"])
        .arg(xwd)
        .args(["-pix_fmt", "rgb24"])
        .arg(&png)
        .output()
        .expect("ffmpeg");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    png_image(&png)
}

fn png_image(path: &Path) -> Image {
    let (width, height, rgb) = read_png(path);
    Image {
        width: width as usize,
        height: height as usize,
        rgb,
        depth: None,
    }
}

/// Asserts two frames of one size agree within 2 levels per channel everywhere (one frame
/// drawn by the same renderer: they differ only if the window does not show it).
fn assert_close(window: &Image, expected: &Image, what: &str) {
    assert_eq!(
        (window.width, window.height),
        (expected.width, expected.height),
        "{what}: window size"
    );
    let worst = window
        .rgb
        .iter()
        .zip(&expected.rgb)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap();
    assert!(worst <= 2, "{what}: a pixel differs by {worst}");
    assert!(expected.mean() > 20.0, "{what}: the expected frame is dark");
}

#[test]
fn the_window_shows_the_reset_state_as_dexforge_render_draws_it() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tmp("view-reset");
    let reference = dir.join("render.png");
    // The options both commands take.
    let scene = [
        "relocate",
        "--camera",
        "vil_camera",
        "--size",
        "320x240",
        "--seed",
        "3",
    ];
    let render = [
        &["render"][..],
        &scene,
        &["--out", reference.to_str().unwrap()],
    ]
    .concat();
    let (code, _, err) = dexforge(&render);
    assert_eq!(code, 0, "{err}");
    let (window, line) =
        x.view_and_grab(&dir, &[&scene[..], &["--paused", "--frames", "1"]].concat());
    assert_eq!(
        line.trim(),
        "shown 1 frames of relocate (seed 3, step 0, camera vil_camera)"
    );
    assert_close(&window, &png_image(&reference), "reset state");
}

#[test]
fn the_window_follows_seeded_random_steps() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tmp("view-steps");
    let shot = dir.join("last.png");
    let (window, line) = x.view_and_grab(
        &dir,
        &[
            "relocate",
            "--size",
            "160x120",
            "--actions",
            "random",
            "--frames",
            "9",
            "--screenshot",
            shot.to_str().unwrap(),
        ],
    );
    assert!(line.contains("(seed 0, step 8, camera fixed)"), "{line}");
    // The same eight steps here: uniform actions in the bounds, drawn from the seed's stream.
    let mut env = Env::new("relocate").unwrap();
    env.reset(0);
    let mut rng = Rng::new(0);
    let (low, high) = env.action_bounds();
    let at_reset = env
        .render("fixed", 160, 120, RenderOptions::default())
        .unwrap();
    for _ in 0..8 {
        let a: Vec<f64> = low
            .iter()
            .zip(&high)
            .map(|(&l, &h)| rng.uniform(l, h))
            .collect();
        env.step(&a).unwrap();
    }
    let stepped = env
        .render("fixed", 160, 120, RenderOptions::default())
        .unwrap();
    assert_close(&window, &stepped, "after 8 random steps");
    assert_eq!(
        png_image(&shot),
        stepped,
        "--screenshot writes the frame shown"
    );
    assert_ne!(stepped.rgb, at_reset.rgb, "the hand moved");
}

#[test]
fn the_free_camera_shows_the_scene_from_the_models_centre() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tmp("view-free");
    let (window, line) = x.view_and_grab(
        &dir,
        &[
            "relocate", "--camera", "free", "--size", "200x150", "--paused", "--frames", "1",
        ],
    );
    assert!(line.contains("camera free"), "{line}");
    let mut env = Env::new("relocate").unwrap();
    env.reset(0);
    let free = MjvCamera::new_free(env.model());
    let expected = env
        .render_from(free, 200, 150, RenderOptions::default())
        .unwrap();
    assert_close(&window, &expected, "free camera");
}

#[test]
fn without_a_display_view_says_why() {
    let run = |display: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_dexforge"));
        cmd.args(["view", "relocate", "--frames", "1"]);
        match display {
            Some(d) => cmd.env("DISPLAY", d),
            None => cmd.env_remove("DISPLAY"),
        };
        let out = cmd.output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = run(None);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no display: $DISPLAY is not set"), "{err}");
    // A display number no server listens on.
    let (code, err) = run(Some(":65534"));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("cannot open the X display ':65534'"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn the_keys_step_reset_switch_actions_and_cameras_pause_and_quit() {
    let Some(x) = Xvfb::start() else { return };
    let mut view = x
        .dexforge()
        .args(["view", "relocate", "--size", "160x120", "--paused"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let notes = Notes::of(&mut view, "dexforge view");
    // Printed once the first frame is up: keys typed from then on reach the window.
    assert!(notes.next().contains("space pause/run"));
    for (key, note) in [
        ("n", "step 1"),
        ("n", "step 2"),
        ("r", "reset with seed 1"),
        ("a", "random actions"),
        ("n", "step 1"),
        ("c", "camera vil_camera"),
        ("space", "running"),
        ("space", "paused"),
        ("z", "zero actions"),
    ] {
        x.press(key);
        assert_eq!(notes.next(), note, "after key {key}");
    }
    x.press("q");
    assert!(view.wait().unwrap().success());
}
