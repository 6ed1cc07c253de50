//! What the command-line tests share: running the binary, and a fresh scratch folder.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::Duration;

/// Runs `dexforge ARGS`: exit code, stdout, stderr.
pub fn dexforge(args: &[&str]) -> (i32, String, String) {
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

/// Runs `dexforge record TASK INPUT --out STORE EXTRA...`: exit code, stdout, stderr.
#[allow(dead_code)] // not every test file records
pub fn record(task: &str, input: &Path, store: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "record",
        task,
        input.to_str().unwrap(),
        "--out",
        store.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    dexforge(&args)
}

/// An empty folder for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An 8-bit RGB PNG file: width, height and its pixels, top row first.
#[allow(dead_code)] // not every test file reads images
pub fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// A private X server on a display number of its own choosing, stopped when dropped.
#[allow(dead_code)] // not every test file starts one
pub struct Xvfb {
    child: Child,
    /// The display, `:N`.
    pub display: String,
}

#[allow(dead_code)]
impl Xvfb {
    /// Starts Xvfb, or `None` (with the reason printed) where it is not installed.
    pub fn start() -> Option<Xvfb> {
        let spawned = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "640x480x24",
                "-nolisten",
                "tcp",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn();
        let mut child = match spawned {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                eprintln!("skipped: Xvfb is not installed (scripts/setup.sh installs xvfb)");
                return None;
            }
            r => r.expect("starting Xvfb"),
        };
        // Xvfb writes its display number once it accepts connections.
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let number = line.trim();
        assert!(!number.is_empty(), "Xvfb printed no display number");
        Some(Xvfb {
            child,
            display: format!(":{number}"),
        })
    }

    /// `dexforge` to be run on this display, its standard input closed and its standard error
    /// piped (for [`Notes`]).
    pub fn dexforge(&self) -> Command {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_dexforge"));
        cmd.env("DISPLAY", &self.display)
            .stdin(Stdio::null())
            .stderr(Stdio::piped());
        cmd
    }

    /// Types `key` with xdotool. It goes through XTEST, as a keyboard would; the window is
    /// under the pointer, which the X server gives the keyboard when no window manager runs.
    pub fn press(&self, key: &str) {
        let status = Command::new("xdotool")
            .args(["key", key])
            .env("DISPLAY", &self.display)
            .status()
            .expect("xdotool (scripts/setup.sh installs it)");
        assert!(status.success(), "xdotool key {key}");
    }
}

/// The lines a program writes to its standard error, read on a thread so that a line that
/// never comes (a key the window never gets) fails the test instead of hanging it.
#[allow(dead_code)] // not every test file reads them
pub struct Notes {
    lines: Receiver<String>,
    from: &'static str,
}

#[allow(dead_code)]
impl Notes {
    /// Takes `child`'s piped standard error; `from` names the program when a line is missing.
    pub fn of(child: &mut Child, from: &'static str) -> Notes {
        let (send, lines) = std::sync::mpsc::channel();
        let stderr = child.stderr.take().expect("standard error piped");
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let _ = send.send(line.unwrap());
            }
        });
        Notes { lines, from }
    }

    /// The next line, waiting a minute at most.
    pub fn next(&self) -> String {
        self.lines
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|e| panic!("no note from {}: {e:?}", self.from))
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
