//! `dexforge demo`: every task generated, stepped and rendered; a table of results.

use clap::Args;
use dexforge::envs::{Env, RenderOptions};
use dexforge::mjcf::{Mjcf, ModelSummary};
use std::path::PathBuf;

use super::scene::write_scene;
use super::{CliError, s};

/// Arguments of `dexforge demo`.
#[derive(Args)]
pub struct DemoArgs {
    /// Where scenes and frames are written.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs every task and prints the table.
pub fn run(args: DemoArgs) -> Result<(), CliError> {
    let (out, seed) = (args.out.as_path(), args.seed);
    say!(
        "dexforge {} on MuJoCo {}",
        env!("CARGO_PKG_VERSION"),
        dexforge::mjcf::mujoco_version()
    );
    say!(
        "{:<20} {:>4} {:>4} {:>6} {:>7} {:>10} {:>9} {:>9}  files",
        "task",
        "nq",
        "nu",
        "steps",
        "goal",
        "success",
        "steps/s",
        "frame"
    );
    for task in dexforge::envs::task_names() {
        let scene = write_scene(task, &out.join("scenes"), Some(seed))?;
        // The written scene is the model: compile it back and check it matches the task.
        let model = Mjcf::from_file(&scene)
            .and_then(|m| m.compile())
            .map_err(s)?;
        let mut env = Env::new(task).map_err(s)?;
        env.reset(seed);
        let summary = ModelSummary::of(&model);
        if summary != ModelSummary::of(env.model()) {
            return Err(CliError::at(
                scene.display(),
                format!(
                    "compiles to {summary}, but task '{task}' simulates {}",
                    ModelSummary::of(env.model())
                ),
            ));
        }
        let spec = env.spec();
        let mut rng = dexforge::envs::rng::Rng::new(seed);
        // Uniform in the task's action box ([-1, 1], or the twin's physical bounds).
        let (low, high) = env.action_bounds();
        let start = std::time::Instant::now();
        let mut last = None;
        for _ in 0..spec.horizon {
            let a: Vec<f64> = low
                .iter()
                .zip(&high)
                .map(|(lo, hi)| rng.uniform(*lo, *hi))
                .collect();
            last = Some(env.step(&a).map_err(s)?.info);
        }
        let rate = spec.horizon as f64 / start.elapsed().as_secs_f64();
        let info = last.expect("horizon > 0");
        let camera = if spec.cameras.contains(&"top") {
            "top"
        } else {
            spec.cameras[0]
        };
        let frame = env
            .render(camera, 224, 224, RenderOptions::default())
            .map_err(s)?;
        let png = out.join("frames").join(format!("{task}_{camera}.png"));
        frame.save_png(&png).map_err(s)?;
        say!(
            "{:<20} {:>4} {:>4} {:>6} {:>7} {:>10} {:>9.0} {:>9}  {}, {}",
            task,
            summary.nq,
            summary.nu,
            info.steps,
            info.goal_steps,
            info.success,
            rate,
            format!("{:.0}", frame.mean()),
            scene.display(),
            png.display()
        );
    }
    say!(
        "(random actions; 'goal' counts steps with the goal achieved, 'frame' is the mean pixel value)"
    );
    Ok(())
}
