//! `dexforge contact-sheet`: every tool task from its three cameras in one image, each task
//! twice: after its reset, and at the success step of an expert episode.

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
    /// Reset seed; the expert rows start from it too (see [`SUCCESS_TRIES`]).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Pixels between tiles.
pub const GAP: usize = 8;

/// Seeds tried, from `--seed` on, for an expert episode that succeeds (the tool experts
/// succeed on about nine seeds in ten, so a failure of all five means a broken expert).
pub const SUCCESS_TRIES: u64 = 5;

/// Renders the sheet and writes it.
pub fn run(args: ContactSheetArgs) -> Result<(), CliError> {
    let (out, size, seed) = (args.out.as_path(), args.size, args.seed);
    let tasks: Vec<&str> = dexforge::envs::registry::entries()
        .iter()
        .filter(|e| e.spec.family == dexforge::envs::Family::Tool)
        .map(|e| e.spec.name)
        .collect();
    // Every tool task has the same cameras (`left`, `right`, `top`): the first one's.
    let cams = match tasks.first() {
        Some(t) => {
            dexforge::envs::spec(t)
                .map_err(|e| CliError::at(t, e))?
                .cameras
        }
        None => &[],
    };
    // White gaps between tiles (and none around the sheet) keep similar views apart.
    let gap = GAP;
    let (w, h) = (
        size * cams.len() + gap * (cams.len() - 1),
        size * 2 * tasks.len() + gap * (2 * tasks.len()).saturating_sub(1),
    );
    let mut rgb = vec![255u8; w * h * 3];
    let mut row = 0;
    let mut put_row = |env: &mut Env| -> Result<(), CliError> {
        for (c, cam) in cams.iter().enumerate() {
            let tile = env
                .render(cam, size, size, RenderOptions::default())
                .map_err(s)?;
            for y in 0..size {
                let src = &tile.rgb[y * size * 3..(y + 1) * size * 3];
                let at = ((row * (size + gap) + y) * w + c * (size + gap)) * 3;
                rgb[at..at + size * 3].copy_from_slice(src);
            }
        }
        row += 1;
        Ok(())
    };
    let mut moments = Vec::new();
    for task in &tasks {
        let mut env = Env::new(task).map_err(s)?;
        env.reset(seed);
        put_row(&mut env)?;
        // The expert runs from the seed on; its episode stops at the success step, so the
        // environment is left in the state the success was judged on.
        let ep = dexforge::demos::run_to_success(&mut env, seed..seed + SUCCESS_TRIES)
            .map_err(s)?
            .ok_or_else(|| {
                CliError::at(
                    format!("task '{task}'"),
                    format!(
                        "its expert succeeded from none of seeds {seed}..{}",
                        seed + SUCCESS_TRIES - 1
                    ),
                )
            })?;
        put_row(&mut env)?;
        moments.push(format!("{task} seed {} step {}", ep.seed, ep.steps));
    }
    let sheet = dexforge::envs::Image {
        width: w,
        height: h,
        rgb,
        depth: None,
    };
    sheet.save_png(out).map_err(s)?;
    say!(
        "wrote {} (rows: each of {} after its reset, then at its expert's success ({}); columns: {})",
        out.display(),
        tasks.join(", "),
        moments.join(", "),
        cams.join(", ")
    );
    Ok(())
}
