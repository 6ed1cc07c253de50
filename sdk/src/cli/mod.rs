//! The subcommands of the `dexforge` command line, one module each, and their one error type.

/// Prints one line to standard output, returning a [`CliError`] from the enclosing function
/// when standard output cannot be written (full disk, closed pipe) instead of panicking as
/// `println!` does.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::write_line(&mut std::io::stdout().lock(), format_args!($($arg)*))
            .map_err(|e| $crate::cli::CliError::at("standard output", e))?
    };
}

/// Prints one progress line to standard error; a failure to write it is ignored, since there
/// is nowhere left to report it.
macro_rules! note {
    ($($arg:tt)*) => {
        {
            let _ = $crate::cli::write_line(&mut std::io::stderr().lock(), format_args!($($arg)*));
        }
    };
}

pub mod asset;
pub mod bench;
pub mod contact_sheet;
pub mod dataset;
pub mod decompose;
pub mod demo;
pub mod demos;
pub mod eval;
pub mod model;
pub mod progress;
pub mod record;
pub mod render;
pub mod replay;
pub mod retarget;
pub mod scene;
pub mod task;
pub mod tasks;
pub mod teleop;
pub mod video;
pub mod view;

use clap::Subcommand;
use std::fmt::Display;

/// Why a command failed: what went wrong and, when the cause does not say it already, where
/// (a file, a task, an argument).
#[derive(Debug, thiserror::Error)]
#[error("{}{what}", place.as_ref().map(|p| format!("{p}: ")).unwrap_or_default())]
pub struct CliError {
    /// The file, task or argument concerned, when the message does not name it.
    pub place: Option<String>,
    /// What went wrong.
    pub what: String,
}

impl CliError {
    /// An error about `place`.
    pub fn at(place: impl Display, what: impl Display) -> CliError {
        CliError {
            place: Some(place.to_string()),
            what: what.to_string(),
        }
    }
}

impl From<String> for CliError {
    fn from(what: String) -> CliError {
        CliError { place: None, what }
    }
}

impl From<&str> for CliError {
    fn from(what: &str) -> CliError {
        what.to_string().into()
    }
}

/// A library error that names its own place (file, task, env) as it is.
pub fn s(e: impl Display) -> CliError {
    e.to_string().into()
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Parse an MJCF file, compile it with MuJoCo and print its sizes on one line.
    ///
    /// Exits 0 when the model compiles, 1 with the error (file, line, element) otherwise.
    Validate(model::ValidateArgs),
    /// Parse an MJCF file and write it back through dexforge's deterministic writer.
    ///
    /// Asset paths are rewritten so that OUT loads from its own location.
    Fmt(model::FmtArgs),
    /// List every registered task with its action, observation and proprio sizes, horizon,
    /// success rule and cameras.
    Tasks(tasks::TasksArgs),
    /// Write a task's scene, DIR/TASK.xml plus every file it references, loadable standalone.
    Scene(scene::SceneArgs),
    /// Render one frame of a task after a reset, from a named camera, to a PNG file.
    Render(render::RenderArgs),
    /// Replay a recorded episode and print one JSON line with the outcome.
    ///
    /// DEMO is `{"init_state": {...task state keys...}, "actions": [[...], ...]}`, actions in
    /// normalised units (clipped to [-1, 1]), or a dataset with `--episode K`: its stored
    /// actions from its stored initial state, noise off, compared with the stored outcome.
    Replay(replay::ReplayArgs),
    /// The main job: generate, step and render every task; print a table of results.
    Demo(demo::DemoArgs),
    /// Generate expert demonstrations of a task into a dataset: seeded attempts (attempt k
    /// resets with seed S + k) in parallel, the first N successful ones stored in attempt order,
    /// in record's layout (actions as applied, proprio, state, goal and success flags, camera
    /// frames; per episode its seed, initial state and outcome).
    Demos(demos::DemosArgs),
    /// The scoring protocol: train policies on demonstrations from frozen encoder features,
    /// evaluate them in batched rollouts, and report the paper's table (see `eval run --help`;
    /// every spec key: docs/reference/eval-spec.md).
    Eval(eval::EvalArgs),
    /// Measure speed (see BENCHMARKS.md for the commands behind each table).
    Bench(bench::BenchArgs),
    /// List the procedural assets, or write one (meshes + MJCF of the asset alone).
    Asset(asset::AssetArgs),
    /// Convex decomposition of a mesh (STL, binary or ASCII, or OBJ) into convex hulls, written as STL files.
    Decompose(decompose::DecomposeArgs),
    /// Retarget hand motion onto a robot hand: a 21-keypoint sequence (.npy/.csv/.json,
    /// MediaPipe/OpenPose order, metres, any frame), a Rokoko Studio JSON recording or a BVH
    /// export (centimetres; right hand). Each frame enters the robot hand's frame through its
    /// wrist frame (keypoints 0, 5, 9) and the config's wrist_to_robot rotation. Writes the
    /// joint trajectory as .npy (frames x joints), the wrist poses beside it as NAME.wrist.npy
    /// (frames x 7: x, y, z, qw, qx, qy, qz) and prints per-sequence diagnostics. With
    /// --live PORT, the input is Rokoko Studio's UDP stream, retargeted as frames arrive.
    Retarget(retarget::RetargetArgs),
    /// Record one episode into a dataset: replay a hand trajectory (a joint trajectory .npy
    /// from `dexforge retarget`, frames x 24 Adroit joints, with its NAME.wrist.npy when
    /// present, or a keypoint or glove file, retargeted first) in a task with PID joint
    /// controllers. The task's base joints follow the wrist's motion since the first frame.
    /// Appends actions (normalised), proprio, state, success flags and camera frames to a zarr
    /// dataset.
    Record(record::RecordArgs),
    /// Work with a dataset: `info` lists its episodes, steps, arrays and feature caches,
    /// `export --lerobot` writes it in LeRobot's v3.0 layout, `embed` caches a frozen encoder's
    /// features of its frames, `import-dapg` imports the DAPG human demonstrations into it.
    Dataset(dataset::DatasetArgs),
    /// Render every tool task from its three cameras into one image (rows: pan, brush,
    /// drill, iron, each after its reset and then at the success step of its expert's
    /// episode; columns: left, right, top).
    ContactSheet(contact_sheet::ContactSheetArgs),
    /// Author tasks as task files: `task new NAME` writes a commented starting file,
    /// `task check FILE` proves it describes a workable task. Every command that takes a
    /// task also takes a task file (a path ending in .toml).
    Task(task::TaskArgs),
    /// An interactive window on a task, for a machine with an X display: space pause/run,
    /// N one step, R reset (next seed), Z zero / A random actions, C cycle the cameras (the
    /// task's and a free one: drag to orbit, wheel to zoom), Esc/Q quit. `--frames N`
    /// (with `--screenshot`, `--hold`) runs it from a script.
    View(view::ViewArgs),
    /// Live teleoperation: a glove drives the task's hand in real time in the viewer window
    /// (or headless), and keys record demonstrations into a store. The glove is Rokoko
    /// Studio's live stream (--live PORT) or a recording played as if live (--replay FILE);
    /// each frame becomes an action as `record` makes it (retargeted fingers, the base
    /// following the wrist, the task's actuators). Keys: S start/stop recording, D discard,
    /// R reset (next seed), space pause, O set the wrist origin, C camera, Esc/Q quit.
    /// Episodes are stored as `demos` stores them, with the glove frames, the retargeted
    /// targets and the calibration beside them (STORE/teleop/episode_K.json). Prints one JSON
    /// line at the end: steps, control rate, latency and jitter, frames, stored episodes.
    Teleop(teleop::TeleopArgs),
}

/// Writes formatted text and a newline.
pub fn write_line(out: &mut impl std::io::Write, args: std::fmt::Arguments) -> std::io::Result<()> {
    out.write_fmt(args)?;
    out.write_all(b"\n")
}

/// Runs one subcommand.
pub fn run(command: Command) -> Result<(), CliError> {
    match command {
        Command::Validate(a) => model::validate(a),
        Command::Fmt(a) => model::fmt(a),
        Command::Tasks(a) => tasks::run(a),
        Command::Scene(a) => scene::run(a),
        Command::Render(a) => render::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Demos(a) => demos::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Asset(a) => asset::run(a),
        Command::Decompose(a) => decompose::run(a),
        Command::Retarget(a) => retarget::run(a),
        Command::Record(a) => record::run(a),
        Command::Dataset(a) => dataset::run(a),
        Command::ContactSheet(a) => contact_sheet::run(a),
        Command::Task(a) => task::run(a),
        Command::View(a) => view::run(a),
        Command::Teleop(a) => teleop::run(a),
    }
}
