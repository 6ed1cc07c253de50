//! Frames per second of each twin camera at 480x270 (orca-bottle after a reset):
//! `cargo run --release -p dexforge-envs --example twin_render_cost -- [FRAMES]`.

use dexforge_envs::RenderOptions;
use dexforge_envs::twin::{CAMERAS, ControlConfig, IMAGE_SIZE};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args().nth(1).map_or(Ok(20), |s| s.parse())?;
    let mut env = dexforge_envs::twin::bottle_env(ControlConfig::default())?;
    env.reset(0);
    let (w, h) = IMAGE_SIZE;
    for cam in CAMERAS {
        env.render(cam, w, h, RenderOptions::default())?;
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(env.render(cam, w, h, RenderOptions::default())?);
        }
        println!(
            "{cam}: {:.1} frames/s",
            n as f64 / t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
