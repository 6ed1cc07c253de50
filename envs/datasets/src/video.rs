//! MP4 video written by the `ffmpeg` program (Debian's package, installed by
//! `scripts/setup.sh`), raw RGB frames piped to it one at a time, in one of two codecs
//! ([`Codec`]). LeRobot encodes its videos with ffmpeg's SVT-AV1 encoder (`libsvtav1`, yuv420p,
//! keyframe every 2 frames, CRF 30, preset 12) and decodes them with ffmpeg's libraries; no
//! maintained Rust crate encodes AV1 into MP4 at that speed, so the same program writes the
//! same stream for LeRobot exports. SVT-AV1 takes frames of at least 64 x 64 pixels; smaller
//! ones go through ffmpeg's other AV1 encoder, libaom, at the same CRF. Rollout videos, made
//! to be watched, default to H.264 (libx264, yuv420p), which every player and browser opens.

use crate::error::{UnknownChoice, VideoError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// The encoder LeRobot writes its videos with.
pub const CODEC: &str = "libsvtav1";
/// The AV1 encoder of frames too small for [`CODEC`].
pub const SMALL_CODEC: &str = "libaom-av1";
/// The smallest width and height [`CODEC`] encodes.
pub const CODEC_MIN_SIZE: usize = 64;
/// The codec's name in LeRobot's `video.codec`.
pub const CODEC_NAME: &str = "av1";
/// Pixel format of the stream.
pub const PIX_FMT: &str = "yuv420p";
/// Keyframe interval (GOP size), LeRobot's `g`.
pub const GOP: u32 = 2;
/// Quality level, LeRobot's `crf`.
pub const CRF: u32 = 30;
/// [`CODEC`]'s speed preset, LeRobot's default (`video.preset` in its `info.json`).
pub const PRESET: u32 = 12;
/// Quality level of H.264 rollout videos (libx264's CRF; its default).
pub const H264_CRF: u32 = 23;

/// The codec a video is written in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Codec {
    /// H.264 (libx264, yuv420p): plays everywhere; the default of rollout videos.
    #[default]
    H264,
    /// AV1 as LeRobot writes it ([`CODEC`], or [`SMALL_CODEC`] for small frames).
    Av1,
}

impl Codec {
    /// The codec's name, as `ffprobe` and LeRobot's `video.codec` give it.
    pub fn name(self) -> &'static str {
        match self {
            Codec::H264 => "h264",
            Codec::Av1 => CODEC_NAME,
        }
    }
}

impl std::str::FromStr for Codec {
    type Err = UnknownChoice;
    fn from_str(s: &str) -> Result<Self, UnknownChoice> {
        match s {
            "h264" => Ok(Codec::H264),
            "av1" => Ok(Codec::Av1),
            _ => Err(UnknownChoice {
                what: "video codec",
                got: s.to_string(),
                choices: "h264 or av1",
            }),
        }
    }
}

impl std::fmt::Display for Codec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Whether frames of this size go through [`SMALL_CODEC`] rather than [`CODEC`].
pub fn uses_small_codec(width: usize, height: usize) -> bool {
    width < CODEC_MIN_SIZE || height < CODEC_MIN_SIZE
}

/// An MP4 file being written.
pub struct VideoWriter {
    path: PathBuf,
    child: Child,
    stdin: Option<ChildStdin>,
    frame_bytes: usize,
    /// Frames written so far.
    pub frames: usize,
}

impl VideoWriter {
    /// Starts `path` (its folder is created) for `width x height` frames at `fps`, in
    /// `codec`.
    pub fn create(
        path: &Path,
        width: usize,
        height: usize,
        fps: u32,
        codec: Codec,
    ) -> Result<Self, VideoError> {
        if width % 2 != 0 || height % 2 != 0 {
            return Err(VideoError::OddSize {
                width,
                height,
                pix_fmt: PIX_FMT,
            });
        }
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(VideoError::Folder)?;
        }
        let mut child = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args(["-s", &format!("{width}x{height}"), "-r", &fps.to_string()])
            .args(["-i", "-", "-pix_fmt", PIX_FMT])
            .args(match codec {
                Codec::H264 => [
                    "-c:v",
                    "libx264",
                    "-crf",
                    &H264_CRF.to_string(),
                    "-preset",
                    "veryfast",
                    "-movflags",
                    "+faststart",
                ]
                .map(String::from)
                .to_vec(),
                Codec::Av1 if uses_small_codec(width, height) => [
                    "-g",
                    &GOP.to_string(),
                    "-crf",
                    &CRF.to_string(),
                    "-c:v",
                    SMALL_CODEC,
                    "-cpu-used",
                    "8",
                    "-b:v",
                    "0",
                ]
                .map(String::from)
                .to_vec(),
                Codec::Av1 => [
                    "-g",
                    &GOP.to_string(),
                    "-crf",
                    &CRF.to_string(),
                    "-c:v",
                    CODEC,
                    "-preset",
                    &PRESET.to_string(),
                    "-svtav1-params",
                    "log-level=1",
                ]
                .map(String::from)
                .to_vec(),
            })
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(VideoError::NoFfmpeg)?;
        let stdin = child.stdin.take();
        Ok(VideoWriter {
            path: path.to_path_buf(),
            child,
            stdin,
            frame_bytes: width * height * 3,
            frames: 0,
        })
    }

    /// Appends frames (`n x height x width x 3` bytes).
    pub fn write(&mut self, rgb: &[u8]) -> Result<(), VideoError> {
        if rgb.len() % self.frame_bytes != 0 {
            return Err(VideoError::PartialFrames {
                bytes: rgb.len(),
                frame_bytes: self.frame_bytes,
            });
        }
        let stdin = self.stdin.as_mut().expect("open until finish");
        if stdin.write_all(rgb).is_err() {
            // ffmpeg stopped: its message says why.
            return Err(self.wait_error());
        }
        self.frames += rgb.len() / self.frame_bytes;
        Ok(())
    }

    fn wait_error(&mut self) -> VideoError {
        self.stdin.take();
        let (_, how) = exit(&mut self.child);
        VideoError::Ffmpeg {
            path: self.path.clone(),
            how,
        }
    }

    /// Closes the stream and waits for ffmpeg to finish the file; the frames written.
    pub fn finish(mut self) -> Result<usize, VideoError> {
        self.stdin.take();
        match exit(&mut self.child) {
            (true, _) => Ok(self.frames),
            (false, how) => Err(VideoError::Ffmpeg {
                path: self.path.clone(),
                how,
            }),
        }
    }
}

/// Waits for `child`: whether it succeeded, and how it ended with what it wrote on stderr.
fn exit(child: &mut Child) -> (bool, String) {
    let mut msg = String::new();
    if let Some(mut err) = child.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut err, &mut msg);
    }
    match child.wait() {
        Ok(status) => (status.success(), format!("{status}: {}", msg.trim())),
        Err(e) => (false, e.to_string()),
    }
}
