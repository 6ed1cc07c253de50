//! `dexforge contact-sheet`: every tool task from its three cameras in one image.

use clap::Args;
use dexforge::envs::{Env, RenderOptions};
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge contact-sheet`.
#[derive(Args)]
pub struct ContactSheetArgs {
    /// Output PNG.
    #[arg(long, default_value = "docs/contact_sheet.png")]
    pub out: PathBuf,
    /// Size of each tile in pixels.
    #[arg(long, default_value_t = 224)]
    pub size: usize,
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Pixels between tiles.
pub const GAP: usize = 8;

/// Renders the sheet and writes it.
pub fn run(args: ContactSheetArgs) -> Result<(), CliError> {
    let (out, size, seed) = (args.out.as_path(), args.size, args.seed);
    let tasks: Vec<&str> = dexforge::envs::registry::entries()
        .iter()
        .filter(|e| e.spec.family == dexforge::envs::Family::Tool)
        .map(|e| e.spec.name)
        .collect();
    let cams = dexforge::envs::tools::CAMERAS;
    // White gaps between tiles (and none around the sheet) keep similar views apart.
    let gap = GAP;
    let (w, h) = (
        size * cams.len() + gap * (cams.len() - 1),
        size * tasks.len() + gap * (tasks.len().max(1) - 1),
    );
    let mut rgb = vec![255u8; w * h * 3];
    for (r, task) in tasks.iter().enumerate() {
        let mut env = Env::new(task).map_err(s)?;
        env.reset(seed);
        for (c, cam) in cams.iter().enumerate() {
            let tile = env
                .render(cam, size, size, RenderOptions::default())
                .map_err(s)?;
            for y in 0..size {
                let src = &tile.rgb[y * size * 3..(y + 1) * size * 3];
                let at = ((r * (size + gap) + y) * w + c * (size + gap)) * 3;
                rgb[at..at + size * 3].copy_from_slice(src);
            }
        }
    }
    let sheet = dexforge::envs::Image {
        width: w,
        height: h,
        rgb,
        depth: None,
    };
    sheet.save_png(out).map_err(s)?;
    say!(
        "wrote {} (rows: {}; columns: {})",
        out.display(),
        tasks.join(", "),
        cams.join(", ")
    );
    Ok(())
}
