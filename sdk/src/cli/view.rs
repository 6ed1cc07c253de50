//! `dexforge view`: an interactive window on a task (reset, step with zero or random actions,
//! pause, cycle the cameras), and, with `--frames`, a scripted run of it.

use clap::{Args, ValueEnum};
use dexforge::envs::rng::Rng;
use dexforge::envs::{Env, Quality};
use dexforge::viewer::{Control, Viewer, ViewerOptions};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::render::{QualityArg, parse_size};
use super::{CliError, s};

/// The actions the viewer steps with.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ActionsArg {
    /// All zeros (the middle of every actuator's range).
    Zero,
    /// Uniform in the action bounds, seeded by the episode's seed.
    Random,
}

/// Arguments of `dexforge view`.
#[derive(Args)]
pub struct ViewArgs {
    /// Task name, or a task file (.toml).
    pub task: String,
    /// Camera shown first: one of the task's (see `dexforge tasks`) or `free`; default: the
    /// task's first.
    #[arg(long)]
    pub camera: Option<String>,
    /// Window size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    pub size: (usize, usize),
    /// Seed of the first episode; each reset (R, or an episode's end) takes the next one.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Actions to step with at the start (Z and A switch).
    #[arg(long, value_enum, default_value_t = ActionsArg::Zero)]
    pub actions: ActionsArg,
    /// Start paused (space runs, N steps once).
    #[arg(long)]
    pub paused: bool,
    /// Rendering quality preset.
    #[arg(long, value_enum, default_value_t = QualityArg::Fast)]
    pub quality: QualityArg,
    /// Stop after N frames: the first shows the reset state, each later one follows one
    /// control step unless paused. Prints one line when they are shown.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Write the last frame shown, as PNG, when the frames are done or the window closes.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// With --frames: keep the last frame in the window afterwards until standard input
    /// closes (or the window is closed), so that a script can take a screenshot of it.
    #[arg(long, requires = "frames")]
    pub hold: bool,
}

/// Opens the window and runs until it is closed (or the frames are done).
pub fn run(args: ViewArgs) -> Result<(), CliError> {
    let task = super::task::resolve(&args.task)?;
    let mut env = Env::new(&task).map_err(s)?;
    let mut episode = Episode::start(&mut env, args.seed);
    let mut viewer = Viewer::open(
        &env,
        &ViewerOptions {
            width: args.size.0,
            height: args.size.1,
            camera: args.camera.clone(),
            quality: match args.quality {
                QualityArg::Fast => Quality::Fast,
                QualityArg::Reference => Quality::Reference,
            },
            // One control step per frame: real time when rendering keeps up.
            fps: (1.0 / env.dt()).round() as usize,
        },
    )
    .map_err(s)?;
    let (low, high) = env.action_bounds();
    let mut actions = args.actions;
    let mut paused = args.paused;
    let mut camera = viewer.camera().to_string();
    let mut frame = viewer.show(&mut env).map_err(s)?;
    let mut shown = 1;
    // Printed once the window shows its first frame, when keys reach it.
    if args.frames.is_none() {
        note!(
            "{task}: space pause/run, N step, R reset, Z zero / A random actions, C camera \
             (drag to orbit the free one, wheel to zoom), Esc/Q quit"
        );
    }
    while viewer.is_open() && args.frames.is_none_or(|n| shown < n) {
        let mut step = !paused;
        let mut reset = false;
        for &control in viewer.controls() {
            match control {
                Control::Pause => {
                    paused = !paused;
                    step = !paused;
                    note!("{}", if paused { "paused" } else { "running" });
                }
                Control::Reset => reset = true,
                Control::ZeroActions => {
                    actions = ActionsArg::Zero;
                    note!("zero actions");
                }
                Control::RandomActions => {
                    actions = ActionsArg::Random;
                    note!("random actions");
                }
                Control::Step => step = step || paused,
                // Recording keys: `dexforge teleop`'s.
                Control::Record | Control::Discard | Control::Origin => {}
            }
        }
        if reset {
            episode = Episode::start(&mut env, episode.seed + 1);
            note!("reset with seed {}", episode.seed);
        } else if step {
            let action: Vec<f64> = match actions {
                ActionsArg::Zero => vec![0.0; low.len()],
                ActionsArg::Random => low
                    .iter()
                    .zip(&high)
                    .map(|(&lo, &hi)| episode.rng.uniform(lo, hi))
                    .collect(),
            };
            let info = env.step(&action).map_err(s)?.info;
            episode.steps = info.steps;
            if paused {
                note!("step {}", info.steps);
            }
            if info.terminated || info.truncated {
                note!(
                    "episode with seed {}: {} after {} steps; reset with seed {}",
                    episode.seed,
                    if info.success {
                        "success"
                    } else {
                        "no success"
                    },
                    info.steps,
                    episode.seed + 1
                );
                episode = Episode::start(&mut env, episode.seed + 1);
            }
        }
        if viewer.camera() != camera {
            camera = viewer.camera().to_string();
            note!("camera {camera}");
        }
        // A paused view is rendered again only when the camera moved.
        if reset || step || viewer.wait().map_err(s)? {
            frame = viewer.show(&mut env).map_err(s)?;
            shown += 1;
        }
    }
    if let Some(path) = &args.screenshot {
        frame.save_png(path).map_err(s)?;
    }
    if let Some(n) = args.frames.filter(|&n| shown >= n) {
        say!(
            "shown {n} frames of {task} (seed {}, step {}, camera {camera})",
            episode.seed,
            episode.steps
        );
        if args.hold {
            hold(&mut viewer)?;
        }
    }
    Ok(())
}

/// The episode on screen: its seed, its random-action stream (seeded by it) and its steps.
struct Episode {
    seed: u64,
    rng: Rng,
    steps: usize,
}

impl Episode {
    /// Resets `env` with `seed`.
    fn start(env: &mut Env, seed: u64) -> Episode {
        env.reset(seed);
        Episode {
            seed,
            rng: Rng::new(seed),
            steps: 0,
        }
    }
}

/// Keeps presenting the last frame until standard input reaches its end or the window closes.
fn hold(viewer: &mut Viewer) -> Result<(), CliError> {
    let done = Arc::new(AtomicBool::new(false));
    let flag = done.clone();
    std::thread::spawn(move || {
        let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
        flag.store(true, Ordering::Release);
    });
    while viewer.is_open() && !done.load(Ordering::Acquire) {
        viewer.wait().map_err(s)?;
    }
    Ok(())
}
