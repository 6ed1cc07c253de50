//! `dexforge render`: one frame of a task after a reset, as a PNG.

use clap::{Args, ValueEnum};
use dexforge::envs::{Env, Quality, RenderOptions};
use std::path::PathBuf;

use super::{CliError, s};

#[derive(Clone, Copy, ValueEnum)]
/// Rendering quality presets.
pub enum QualityArg {
    /// No shadows, no MSAA, offscreen buffer sized to the image.
    Fast,
    /// The scene's own visual settings (shadows, 8x MSAA).
    Reference,
}

/// Arguments of `dexforge render`.
#[derive(Args)]
pub struct RenderArgs {
    /// Task name, or a task file (.toml).
    pub task: String,
    /// Camera name (see `dexforge tasks`).
    #[arg(long)]
    pub camera: String,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "224x224", value_parser = parse_size)]
    pub size: (usize, usize),
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Rendering quality preset.
    #[arg(long, value_enum, default_value_t = QualityArg::Fast)]
    pub quality: QualityArg,
    /// Output PNG file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Renders and writes the frame.
pub fn run(args: RenderArgs) -> Result<(), CliError> {
    let RenderArgs {
        task,
        camera,
        size,
        seed,
        quality,
        out,
    } = args;
    let task = super::task::resolve(&task)?;
    let mut env = Env::new(&task).map_err(s)?;
    env.reset(seed);
    let quality = match quality {
        QualityArg::Fast => Quality::Fast,
        QualityArg::Reference => Quality::Reference,
    };
    let frame = env
        .render(
            &camera,
            size.0,
            size.1,
            RenderOptions {
                quality,
                depth: false,
            },
        )
        .map_err(s)?;
    frame.save_png(&out).map_err(s)?;
    say!(
        "wrote {} ({}x{}, {task}, camera {camera})",
        out.display(),
        size.0,
        size.1
    );
    Ok(())
}

/// Parses WIDTHxHEIGHT, each side in 1..=8192.
pub(crate) fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let p = |v: &str| v.parse::<usize>().ok().filter(|n| (1..=8192).contains(n));
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!(
            "'{s}': width and height must be integers in 1..=8192"
        )),
    }
}
