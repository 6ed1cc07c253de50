//! Renders the twin tasks' `front` and `wrist` cameras at 480x270 after a reset:
//! `cargo run --release -p dexforge-envs --example twin_render -- OUT_DIR`.

use dexforge_envs::RenderOptions;
use dexforge_envs::twin::{self, ControlConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out =
        std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out/twin".into()));
    std::fs::create_dir_all(&out)?;
    let c = ControlConfig::default();
    let envs = [
        twin::bottle_env(c)?,
        twin::pan_env(c, false)?,
        twin::pan_env(c, true)?,
        twin::sponge_env(c, false)?,
        twin::sponge_env(c, true)?,
    ];
    let (w, h) = dexforge_envs::twin::IMAGE_SIZE;
    for mut env in envs {
        env.reset(0);
        for cam in dexforge_envs::twin::CAMERAS {
            let img = env.render(cam, w, h, RenderOptions::default())?;
            let path = out.join(format!("{}_{cam}.png", env.spec().name));
            img.save_png(&path)?;
            println!("{}", path.display());
        }
    }
    Ok(())
}
