//! Control steps per second of the twin tasks (10 Hz steps: IK, 50 physics steps, rules), with
//! and without rendering both cameras at 480x270, against the same compiled scene stepped by
//! raw `mj_step` (50 per control step, controls held), and the IK tracking error over the test
//! trajectory. `cargo run --release -p dexforge-envs --example twin_bench -- [STEPS] [RUNS]`.

use dexforge_envs::twin::{
    self, Arm, CAMERAS, ControlConfig, FRAME_SKIP, IMAGE_SIZE, circle_action,
};
use dexforge_envs::{Env, RenderOptions};
use dexforge_mjcf::mujoco_rs::mujoco_c::mj_step;
use dexforge_mjcf::mujoco_rs::prelude::MjData;
use std::sync::Arc;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let steps: usize = args.get(1).map_or(Ok(100), |s| s.parse())?;
    let runs: usize = args.get(2).map_or(Ok(3), |s| s.parse())?;
    let c = ControlConfig::default();
    let tasks: Vec<(
        &str,
        Box<dyn Fn() -> Result<Env, dexforge_envs::EnvError>>,
        dexforge_mjcf::Mjcf,
    )> = vec![
        (
            "orca-bottle",
            Box::new(move || twin::bottle_env(c)),
            dexforge_envs::scene("orca-bottle")?,
        ),
        (
            "orca-pan",
            Box::new(move || twin::pan_env(c, false)),
            dexforge_envs::scene("orca-pan")?,
        ),
        (
            "orca-sponge",
            Box::new(move || twin::sponge_env(c, false)),
            dexforge_envs::scene("orca-sponge")?,
        ),
    ];
    println!(
        "| task | raw mj_step (control steps/s) | env.step (steps/s) | env.step + front + wrist 480x270 (steps/s) |"
    );
    println!("|---|---|---|---|");
    let (w, h) = IMAGE_SIZE;
    for (name, make, scene) in tasks {
        let mut env = make()?;
        let (mut raw, mut plain, mut cams) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..runs {
            // Raw: the same scene from the same start, ctrl held at the start's command.
            env.reset(0);
            let arm = Arm::bind(env.model(), c)?;
            let hold = arm.hold_action(env.data());
            env.step(&hold)?;
            let model = Arc::new(scene.compile()?);
            let mut data = MjData::new(model.clone());
            data.qpos_mut().copy_from_slice(env.data().qpos());
            data.ctrl_mut().copy_from_slice(env.data().ctrl());
            let t = Instant::now();
            for _ in 0..steps * FRAME_SKIP {
                // SAFETY: data was made for model; both live.
                unsafe { mj_step(model.ffi(), data.ffi_mut()) };
            }
            raw.push(steps as f64 / t.elapsed().as_secs_f64());
            // The environment on the IK test trajectory.
            env.reset(0);
            let t = Instant::now();
            for k in 0..steps {
                env.step(&circle_action(&hold, k))?;
            }
            plain.push(steps as f64 / t.elapsed().as_secs_f64());
            env.reset(0);
            let t = Instant::now();
            for k in 0..steps {
                env.step(&circle_action(&hold, k))?;
                for cam in CAMERAS {
                    std::hint::black_box(env.render(cam, w, h, RenderOptions::default())?);
                }
            }
            cams.push(steps as f64 / t.elapsed().as_secs_f64());
        }
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} |",
            median(raw),
            median(plain),
            median(cams)
        );
    }
    let mut env = twin::bottle_env(c)?;
    let (pe, oe) = twin::track_circle(&mut env, 80)?;
    let stats = |v: &[f64]| {
        (
            v.iter().sum::<f64>() / v.len() as f64,
            v.iter().cloned().fold(0.0, f64::max),
        )
    };
    let (pm, px) = stats(&pe);
    let (om, ox) = stats(&oe);
    println!();
    println!(
        "IK tracking over the test trajectory (orca-bottle, 70 steps): position mean {:.1} mm, max {:.1} mm; orientation mean {:.2} deg, max {:.2} deg",
        pm * 1e3,
        px * 1e3,
        om.to_degrees(),
        ox.to_degrees()
    );
    Ok(())
}
