//! Step every task (the four DAPG tasks and the four tool tasks) with random actions and
//! render one frame per task.
//!
//! `cargo run --release -p dexforge-examples --example quick_env -- OUT_DIR`

use dexforge::envs::{Env, RenderOptions, rng::Rng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "out".into());
    for task in dexforge::envs::task_names() {
        let mut env = Env::new(task)?;
        env.reset(3);
        let mut rng = Rng::new(11);
        let a = env.spec().action_dim;
        let mut goals = 0;
        for _ in 0..env.spec().horizon {
            let action: Vec<f64> = (0..a).map(|_| rng.uniform(-1.0, 1.0)).collect();
            goals += env.step(&action)?.info.goal_achieved as usize;
        }
        let frame = env.render("top", 224, 224, RenderOptions::default())?;
        let path = format!("{out}/{task}_top.png");
        frame.save_png(&path)?;
        println!(
            "{task}: {} steps, goal on {goals}, frame mean {:.1} -> {path}",
            env.spec().horizon,
            frame.mean()
        );
    }
    Ok(())
}
