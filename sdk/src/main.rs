//! The `dexforge` command line.

mod bench;

use clap::{Parser, Subcommand, ValueEnum};
use dexforge::envs::{Env, Quality, RenderOptions};
use dexforge::mjcf::{Mjcf, ModelSummary};
use std::path::PathBuf;
use std::process::ExitCode;

/// dexforge: scenes, environments and tools for dexterous manipulation on MuJoCo.
#[derive(Parser)]
#[command(name = "dexforge", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum QualityArg {
    /// No shadows, no MSAA, offscreen buffer sized to the image.
    Fast,
    /// The scene's own visual settings (shadows, 8x MSAA).
    Reference,
}

#[derive(Subcommand)]
enum DatasetCmd {
    /// Episodes, steps and arrays of a dataset.
    Info {
        /// The dataset folder (.zarr).
        path: PathBuf,
    },
    /// Export to LeRobot's v3.0 layout (parquet data and episode tables, JSON metadata).
    Export {
        /// The dataset folder (.zarr).
        path: PathBuf,
        /// The LeRobot dataset folder to create.
        #[arg(long)]
        lerobot: PathBuf,
        /// Instruction text for the episodes (default: the recorded task's name).
        #[arg(long)]
        task: Option<String>,
        /// Steps per second (default: the recorded control rate).
        #[arg(long)]
        fps: Option<f64>,
    },
}

#[derive(Subcommand)]
enum Command {
    /// Parse an MJCF file, compile it with MuJoCo and print its sizes on one line.
    ///
    /// Exits 0 when the model compiles, 1 with the error (file, line, element) otherwise.
    Validate {
        /// The MJCF file to check.
        file: PathBuf,
    },
    /// Parse an MJCF file and write it back through dexforge's deterministic writer.
    ///
    /// Asset paths are rewritten so that OUT loads from its own location.
    Fmt {
        /// The MJCF file to read.
        file: PathBuf,
        /// Where to write the formatted model.
        #[arg(long)]
        out: PathBuf,
    },
    /// List every task with its action, observation and proprio sizes, horizon and cameras.
    Tasks,
    /// Write a task's scene, DIR/TASK.xml plus every file it references, loadable standalone.
    Scene {
        /// Task name (see `dexforge tasks`).
        task: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Write the reset randomisation of this seed into the scene (default: nominal layout).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Render one frame of a task after a reset, from a named camera, to a PNG file.
    Render {
        /// Task name.
        task: String,
        /// Camera name (see `dexforge tasks`).
        #[arg(long)]
        camera: String,
        /// Image size, WIDTHxHEIGHT.
        #[arg(long, default_value = "224x224", value_parser = parse_size)]
        size: (usize, usize),
        /// Reset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Rendering quality preset.
        #[arg(long, value_enum, default_value_t = QualityArg::Fast)]
        quality: QualityArg,
        /// Output PNG file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Replay a recorded episode and print one JSON line with the outcome.
    ///
    /// DEMO is `{"init_state": {...task state keys...}, "actions": [[...], ...]}`, actions in
    /// normalised units (clipped to [-1, 1]).
    Replay {
        /// Task name.
        task: String,
        /// The demo file.
        demo: PathBuf,
    },
    /// The main job: generate, step and render every task; print a table of results.
    Demo {
        /// Where scenes and frames are written.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Reset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Measure speed (see BENCHMARKS.md for the commands behind each table).
    Bench(bench::BenchArgs),
    /// List the procedural assets, or write one (meshes + MJCF of the asset alone).
    Asset {
        /// Asset name (see `--list`).
        name: Option<String>,
        /// List every asset with its parameters and defaults.
        #[arg(long)]
        list: bool,
        /// Output folder (NAME.xml and assets/*.stl).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a parameter, key=value (metres, repeatable).
        #[arg(long = "param", value_parser = parse_param)]
        params: Vec<(String, f64)>,
    },
    /// Convex decomposition of a mesh (binary STL) into convex hulls, written as STL files.
    Decompose {
        /// The mesh to decompose.
        mesh: PathBuf,
        /// Output folder (hull_000.stl, ...).
        #[arg(long)]
        out: PathBuf,
        /// vhacd (parry3d, fast) or coacd (CoACD's library; `scripts/setup.sh --coacd`).
        #[arg(long, default_value = "vhacd")]
        method: String,
        /// V-HACD voxel resolution.
        #[arg(long, default_value_t = 64)]
        resolution: u32,
        /// CoACD concavity threshold.
        #[arg(long, default_value_t = 0.05)]
        threshold: f64,
    },
    /// Retarget hand motion onto a robot hand: a 21-keypoint sequence (.npy/.csv/.json,
    /// MediaPipe/OpenPose order, metres, any frame), a Rokoko Studio JSON recording or a BVH
    /// export (centimetres; right hand). Each frame enters the robot hand's frame through its
    /// wrist frame (keypoints 0, 5, 9) and the config's wrist_to_robot rotation. Writes the
    /// joint trajectory as .npy (frames x joints), the wrist poses beside it as NAME.wrist.npy
    /// (frames x 7: x, y, z, qw, qx, qy, qz) and prints per-sequence diagnostics.
    Retarget {
        /// The keypoint file.
        input: PathBuf,
        /// `adroit`, or a robot description: PATH.urdf or PATH.xml (MJCF).
        #[arg(long, default_value = "adroit")]
        hand: String,
        /// Retargeting config in dex-retargeting's YAML schema (default for adroit: the
        /// shipped one).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output trajectory (.npy).
        #[arg(long)]
        out: PathBuf,
        /// The keypoints are in MANO joint order (reordered to OpenPose order on reading).
        #[arg(long)]
        mano: bool,
    },
    /// Record one episode into a dataset: replay a hand trajectory (a joint trajectory .npy
    /// from `dexforge retarget`, frames x 24 Adroit joints, with its NAME.wrist.npy when
    /// present, or a keypoint or glove file, retargeted first) in a task with PID joint
    /// controllers. The task's base joints follow the wrist's motion since the first frame.
    /// Appends actions (normalised), proprio, state, success flags and camera frames to a zarr
    /// dataset.
    Record {
        /// Task name.
        task: String,
        /// Joint trajectory (.npy, frames x 24) or keypoints (.npy/.csv/.json).
        input: PathBuf,
        /// The dataset (created when missing; episodes are appended).
        #[arg(long)]
        out: PathBuf,
        /// Cameras to record, comma-separated.
        #[arg(long, value_delimiter = ',')]
        cameras: Vec<String>,
        /// Image size (square), pixels.
        #[arg(long, default_value_t = 84)]
        size: usize,
        /// Reset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Keep the base (the arm's joints) at its reset pose instead of following the wrist.
        #[arg(long)]
        hold_base: bool,
    },
    /// Inspect a dataset.
    Dataset {
        #[command(subcommand)]
        what: DatasetCmd,
    },
    /// Render every tool task from its three cameras into one image (rows: pan, brush,
    /// drill, iron; columns: left, right, top).
    ContactSheet {
        /// Output PNG.
        #[arg(long, default_value = "docs/contact_sheet.png")]
        out: PathBuf,
        /// Size of each tile in pixels.
        #[arg(long, default_value_t = 224)]
        size: usize,
        /// Reset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

fn parse_param(s: &str) -> Result<(String, f64), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("'{s}' is not key=value"))?;
    let v: f64 = v
        .parse()
        .map_err(|_| format!("'{v}' (parameter {k}) is not a number"))?;
    Ok((k.to_string(), v))
}

fn parse_size(s: &str) -> Result<(usize, usize), String> {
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn run(command: Command) -> Result<(), String> {
    match command {
        Command::Validate { file } => {
            let model = Mjcf::from_file(&file)
                .and_then(|m| m.compile())
                .map_err(s)?;
            println!("{}: {}", file.display(), ModelSummary::of(&model));
        }
        Command::Fmt { file, out } => {
            Mjcf::from_file(&file).map_err(s)?.save(&out).map_err(s)?;
            println!("wrote {}", out.display());
        }
        Command::Tasks => tasks(),
        Command::Scene { task, out, seed } => {
            let path = write_scene(&task, &out, seed)?;
            println!("wrote {}", path.display());
        }
        Command::Render {
            task,
            camera,
            size,
            seed,
            quality,
            out,
        } => {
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
            println!(
                "wrote {} ({}x{}, {task}, camera {camera})",
                out.display(),
                size.0,
                size.1
            );
        }
        Command::Replay { task, demo } => {
            let mut env = Env::new(&task).map_err(s)?;
            let d = dexforge::envs::replay::read_demo(&demo).map_err(s)?;
            let result = dexforge::envs::replay::replay(&mut env, &d)
                .map_err(|e| format!("{}: {e}", demo.display()))?;
            println!("{}", serde_json::to_string(&result).map_err(s)?);
        }
        Command::Demo { out, seed } => demo(&out, seed)?,
        Command::Bench(args) => bench::run(args)?,
        Command::Asset {
            name,
            list,
            out,
            params,
        } => asset(name, list, out, params)?,
        Command::ContactSheet { out, size, seed } => contact_sheet(&out, size, seed)?,
        Command::Record {
            task,
            input,
            out,
            cameras,
            size,
            seed,
            hold_base,
        } => record(&task, &input, &out, &cameras, size, seed, hold_base)?,
        Command::Dataset {
            what:
                DatasetCmd::Export {
                    path,
                    lerobot,
                    task,
                    fps,
                },
        } => {
            let d = dexforge::datasets::store::Dataset::open_existing(&path).map_err(s)?;
            let attrs = d.attrs().map_err(s)?;
            let opts = dexforge::datasets::lerobot::LeRobotOptions {
                fps: fps
                    .or(attrs["fps"].as_f64())
                    .ok_or_else(|| format!("{}: no recorded fps; pass --fps", path.display()))?,
                task: task
                    .or(attrs["task"].as_str().map(String::from))
                    .ok_or_else(|| format!("{}: no recorded task; pass --task", path.display()))?,
                robot_type: attrs["robot"].as_str().unwrap_or("unknown").to_string(),
            };
            let r = dexforge::datasets::lerobot::export(&d, &lerobot, &opts).map_err(s)?;
            println!(
                "{}: {} episodes, {} frames in {} data file(s); features {}",
                lerobot.display(),
                r.episodes,
                r.frames,
                r.data_files,
                r.features.join(", ")
            );
        }
        Command::Dataset {
            what: DatasetCmd::Info { path },
        } => {
            let d = dexforge::datasets::store::Dataset::open_existing(&path).map_err(s)?;
            println!(
                "{}: {} episodes, {} steps, episode ends {:?}",
                path.display(),
                d.episodes(),
                d.len(),
                d.episode_ends()
            );
            for (name, tail, dtype) in d.arrays() {
                println!("  data/{name}: per step {tail:?} {dtype}");
            }
        }
        Command::Retarget {
            input,
            hand,
            config,
            out,
            mano,
        } => retarget(&input, &hand, config.as_deref(), &out, mano)?,
        Command::Decompose {
            mesh,
            out,
            method,
            resolution,
            threshold,
        } => {
            use dexforge::assets::{decompose, mesh::Mesh};
            let bytes = std::fs::read(&mesh).map_err(|e| format!("{}: {e}", mesh.display()))?;
            let m = Mesh::from_stl(&bytes).map_err(|e| format!("{}: {e}", mesh.display()))?;
            let hulls = match method.as_str() {
                "vhacd" => decompose::vhacd(&m, resolution),
                "coacd" => {
                    decompose::coacd(&m, threshold, &decompose::coacd_library()).map_err(s)?
                }
                other => return Err(format!("unknown method '{other}'; use vhacd or coacd")),
            };
            std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
            for (i, h) in hulls.iter().enumerate() {
                let p = out.join(format!("hull_{i:03}.stl"));
                std::fs::write(&p, h.to_stl()).map_err(|e| format!("{}: {e}", p.display()))?;
            }
            println!(
                "{}: {} convex hulls ({method}) -> {}",
                mesh.display(),
                hulls.len(),
                out.display()
            );
        }
    }
    Ok(())
}

fn write_scene(task: &str, out: &std::path::Path, seed: Option<u64>) -> Result<PathBuf, String> {
    let m = match seed {
        Some(seed) => dexforge::envs::scene_for_seed(task, seed),
        None => dexforge::envs::scene(task),
    }
    .map_err(s)?;
    let path = out.join(format!("{task}.xml"));
    m.save_with_assets(&path).map_err(s)?;
    Ok(path)
}

fn tasks() {
    println!(
        "{:<10} {:>6} {:>5} {:>7} {:>7} {:>8}  cameras",
        "task", "action", "obs", "proprio", "horizon", "success"
    );
    for name in dexforge::envs::task_names() {
        let t = dexforge::envs::spec(name).expect("listed");
        println!(
            "{:<10} {:>6} {:>5} {:>7} {:>7} {:>8}  {}",
            t.name,
            t.action_dim,
            t.obs_dim,
            t.proprio_dim,
            t.horizon,
            format!(">{}", t.success_steps),
            t.cameras.join(",")
        );
    }
}

fn demo(out: &std::path::Path, seed: u64) -> Result<(), String> {
    println!(
        "dexforge {} on MuJoCo {}",
        env!("CARGO_PKG_VERSION"),
        dexforge::mjcf::mujoco_version()
    );
    println!(
        "{:<10} {:>4} {:>4} {:>6} {:>7} {:>10} {:>9} {:>9}  files",
        "task", "nq", "nu", "steps", "goal", "success", "steps/s", "frame"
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
            return Err(format!(
                "{}: compiles to {summary}, but task '{task}' simulates {}",
                scene.display(),
                ModelSummary::of(env.model())
            ));
        }
        let spec = env.spec();
        let mut rng = dexforge::envs::rng::Rng::new(seed);
        let start = std::time::Instant::now();
        let mut last = None;
        for _ in 0..spec.horizon {
            let a: Vec<f64> = (0..spec.action_dim)
                .map(|_| rng.uniform(-1.0, 1.0))
                .collect();
            last = Some(env.step(&a).map_err(s)?.info);
        }
        let rate = spec.horizon as f64 / start.elapsed().as_secs_f64();
        let info = last.expect("horizon > 0");
        let frame = env
            .render("top", 224, 224, RenderOptions::default())
            .map_err(s)?;
        let png = out.join("frames").join(format!("{task}_top.png"));
        frame.save_png(&png).map_err(s)?;
        println!(
            "{:<10} {:>4} {:>4} {:>6} {:>7} {:>10} {:>9.0} {:>9}  {}, {}",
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
    println!(
        "(random actions; 'goal' counts steps with the goal achieved, 'frame' is the mean pixel value)"
    );
    Ok(())
}

fn asset(
    name: Option<String>,
    list: bool,
    out: Option<PathBuf>,
    params: Vec<(String, f64)>,
) -> Result<(), String> {
    use dexforge::assets::tools;
    if list || name.is_none() {
        for k in tools::list() {
            println!("{:<8} {}", k.name, k.summary);
            for (p, d, what) in k.params {
                println!("    {p}={d}  {what}");
            }
        }
        return Ok(());
    }
    let name = name.expect("checked above");
    let out = out.ok_or("give --out DIR to write the asset")?;
    let params: Vec<(&str, f64)> = params.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    let a = tools::build(&name, &params).map_err(s)?;
    let path = out.join(format!("{name}.xml"));
    a.to_mjcf().map_err(s)?.save_with_assets(&path).map_err(s)?;
    let (mass, _, inertia, _) = a.mass_properties();
    println!(
        "wrote {} ({} convex parts, {:.3} kg, principal inertia {:.2e} {:.2e} {:.2e} kg m^2, sites {})",
        path.display(),
        a.parts.len(),
        mass,
        inertia[0],
        inertia[1],
        inertia[2],
        a.sites
            .iter()
            .map(|s| s.0.as_str())
            .collect::<Vec<_>>()
            .join(",")
    );
    Ok(())
}

fn contact_sheet(out: &std::path::Path, size: usize, seed: u64) -> Result<(), String> {
    let tasks = ["pan", "brush", "drill", "iron"];
    let cams = dexforge::envs::tools::CAMERAS;
    let (w, h) = (size * cams.len(), size * tasks.len());
    let mut rgb = vec![0u8; w * h * 3];
    for (r, task) in tasks.iter().enumerate() {
        let mut env = Env::new(task).map_err(s)?;
        env.reset(seed);
        for (c, cam) in cams.iter().enumerate() {
            let tile = env
                .render(cam, size, size, RenderOptions::default())
                .map_err(s)?;
            for y in 0..size {
                let src = &tile.rgb[y * size * 3..(y + 1) * size * 3];
                let at = ((r * size + y) * w + c * size) * 3;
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
    println!(
        "wrote {} (rows: {}; columns: {})",
        out.display(),
        tasks.join(", "),
        cams.join(", ")
    );
    Ok(())
}

/// Mean and 95th percentile of per-frame times (sorts them).
pub(crate) fn mean_p95(times: &mut [f64]) -> (f64, f64) {
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let p95 = times
        .get((times.len() * 95 / 100).min(times.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    (mean, p95)
}

fn retarget(
    input: &std::path::Path,
    hand: &str,
    config: Option<&std::path::Path>,
    out: &std::path::Path,
    mano: bool,
) -> Result<(), String> {
    use dexforge::retarget::{keypoints, wrist};
    let (kin, config) = dexforge::retarget::hand::load_hand(hand, config).map_err(s)?;
    let dof = kin.dof();
    let names: Vec<String> = kin.joints.iter().map(|j| j.name.clone()).collect();
    let seq = retarget_file(input, kin, &config, mano)?;
    let frames = seq.q.len();
    let traj: Vec<f64> = seq.q.concat();
    std::fs::write(out, keypoints::npy_f64(&traj, &[frames, dof]))
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let wrist_out = wrist_file(out);
    std::fs::write(
        &wrist_out,
        keypoints::npy_f64(&wrist::pose_rows(&seq.wrists), &[frames, 7]),
    )
    .map_err(|e| format!("{}: {e}", wrist_out.display()))?;
    let mut times = seq.ms.clone();
    let (ms_mean, ms_p95) = mean_p95(&mut times);
    let loss_mean = seq.reports.iter().map(|r| r.loss).sum::<f64>() / frames as f64;
    let worst = seq
        .reports
        .iter()
        .flat_map(|r| r.vector_error_mm.iter().copied())
        .fold(0.0f64, f64::max);
    let limits: usize = seq.reports.iter().map(|r| r.at_limits.len()).sum();
    println!(
        "wrote {} ({} frames x {dof} joints: {})",
        out.display(),
        frames,
        names.join(",")
    );
    let (travel, turn) = seq.wrist_travel();
    println!(
        "wrote {} (wrist pose per frame: x, y, z, qw, qx, qy, qz in the input's frame; it moved up to {:.3} m and {:.1} deg from the first frame)",
        wrist_out.display(),
        travel,
        turn.to_degrees()
    );
    println!(
        "loss mean {:.3e}, max vector error {:.1} mm, joints at a limit {:.1} per frame, {:.3} ms per frame (p95 {:.3})",
        loss_mean,
        worst,
        limits as f64 / frames as f64,
        ms_mean,
        ms_p95
    );
    Ok(())
}

/// Reads a keypoint or glove file (a right hand; BVH in centimetres) and retargets it onto
/// `kin` with `config` (only its target joints move), through the wrist transform; `mano`:
/// the keypoints are in MANO order.
fn retarget_file(
    input: &std::path::Path,
    mut kin: dexforge::retarget::kinematics::Kinematics,
    config: &dexforge::retarget::config::Config,
    mano: bool,
) -> Result<dexforge::retarget::vector::Sequence, String> {
    use dexforge::retarget::{glove, vector::VectorRetargeter};
    if let Some(names) = &config.target_joints {
        kin.freeze_except(names).map_err(s)?;
    }
    let mut frames = glove::read_any(input, glove::Side::Right, 0.01)?;
    if mano {
        frames = frames
            .iter()
            .map(dexforge::retarget::mano_to_openpose)
            .collect();
    }
    VectorRetargeter::new(kin, config.vector.clone())
        .map_err(s)?
        .retarget_sequence(&frames, &config.wrist_to_robot)
        .map_err(|e| format!("{}: {e}", input.display()))
}

/// Where `dexforge retarget` writes the wrist poses of trajectory `out`: `NAME.wrist.npy`
/// next to `NAME.npy`.
fn wrist_file(out: &std::path::Path) -> PathBuf {
    out.with_extension("wrist.npy")
}

/// A hand trajectory to replay: joint targets per frame and, when known, the wrist pose of
/// each frame (which drives the task's base joints).
struct Replay {
    joints: Vec<Vec<f64>>,
    wrists: Option<Vec<dexforge::retarget::kinematics::Pose>>,
    /// Where the wrist poses came from, for the summary line.
    wrist_source: String,
}

fn read_trajectory(
    input: &std::path::Path,
    hand: dexforge::retarget::kinematics::Kinematics,
    cfg: &dexforge::retarget::config::Config,
) -> Result<Replay, String> {
    use dexforge::retarget::{keypoints, wrist};
    let names: Vec<String> = hand.joints.iter().map(|j| j.name.clone()).collect();
    if input.extension().is_some_and(|e| e == "npy") {
        let bytes = std::fs::read(input).map_err(|e| format!("{}: {e}", input.display()))?;
        // A 2-D array is a joint trajectory; anything else is read as keypoints below.
        if let Some((shape, v)) = keypoints::read_npy_shaped(&bytes)
            .ok()
            .filter(|(shape, _)| shape.len() == 2)
        {
            if shape[1] != names.len() {
                return Err(format!(
                    "{}: {} columns, the Adroit hand has {} joints",
                    input.display(),
                    shape[1],
                    names.len()
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(format!(
                    "{}: frame {}, joint {} is not finite",
                    input.display(),
                    i / shape[1],
                    names[i % shape[1]]
                ));
            }
            let joints: Vec<Vec<f64>> = v.chunks(shape[1]).map(<[f64]>::to_vec).collect();
            // The wrist poses `dexforge retarget` wrote beside the trajectory, if any.
            let wf = wrist_file(input);
            let wrists = match std::fs::read(&wf) {
                Err(_) => None,
                Ok(b) => {
                    let bad = |m: String| format!("{}: {m}", wf.display());
                    let (shape, rows) = keypoints::read_npy_shaped(&b).map_err(bad)?;
                    if shape != [joints.len(), 7] {
                        return Err(bad(format!(
                            "shape {shape:?}; the trajectory needs ({}, 7)",
                            joints.len()
                        )));
                    }
                    Some(wrist::poses_from_rows(&rows).map_err(bad)?)
                }
            };
            let wrist_source = match &wrists {
                Some(_) => wf.display().to_string(),
                None => format!("none ({} not found)", wf.display()),
            };
            return Ok(Replay {
                joints,
                wrists,
                wrist_source,
            });
        }
    }
    let seq = retarget_file(input, hand, cfg, false)?;
    Ok(Replay {
        joints: seq.q,
        wrists: Some(seq.wrists),
        wrist_source: format!("the wrist keypoints of {}", input.display()),
    })
}

/// A dataset holds one task's episodes: refuses to record `task` into a store of another.
fn check_dataset_task(out: &std::path::Path, task: &str) -> Result<(), String> {
    let Ok(d) = dexforge::datasets::store::Dataset::open_existing(out) else {
        return Ok(());
    };
    match d.attrs().map_err(|e| e.to_string())?["task"].as_str() {
        Some(t) if t != task => Err(format!(
            "{}: records task '{t}', not '{task}'; record into another folder",
            out.display()
        )),
        _ => Ok(()),
    }
}

/// How a recording drives the task's base joints.
struct Base {
    /// The follower, when the base follows the wrist.
    follower: Option<dexforge::retarget::wrist::BaseFollower>,
    /// What the base does, for the summary line.
    note: String,
}

impl Base {
    fn held(note: String) -> Base {
        Base {
            follower: None,
            note,
        }
    }
}

/// Follows the replay's wrist poses with the task's base joints (those above the hand's
/// `wrist` body that are not hand joints), or says why the base is held.
fn base_follower(
    env: &Env,
    names: &[String],
    replay: &Replay,
    hold_base: bool,
    wrist_to_robot: dexforge::retarget::wrist::Rotation,
) -> Result<Base, String> {
    use dexforge::retarget::wrist::BaseFollower;
    if hold_base {
        return Ok(Base::held("held at the reset pose (--hold-base)".into()));
    }
    if replay.wrists.is_none() {
        return Ok(Base::held(format!(
            "held at the reset pose; wrist poses: {}",
            replay.wrist_source
        )));
    }
    let f = BaseFollower::for_scene(
        env.model(),
        env.data().qpos(),
        "wrist",
        names,
        wrist_to_robot,
    )
    .map_err(s)?;
    let base = f.joints();
    if base.is_empty() {
        return Ok(Base::held(format!(
            "task '{}' has no base joints; the wrist poses are not used",
            env.spec().name
        )));
    }
    Ok(Base {
        follower: Some(f),
        note: format!(
            "follows the wrist ({}) with {}",
            replay.wrist_source,
            base.join(", ")
        ),
    })
}

fn record(
    task: &str,
    input: &std::path::Path,
    out: &std::path::Path,
    cameras: &[String],
    size: usize,
    seed: u64,
    hold_base: bool,
) -> Result<(), String> {
    use dexforge::datasets::{Dataset, Dtype, EpisodeBuffer, Feature, Schema, Value};
    use dexforge::envs::servo::ServoController;
    use dexforge::mjcf::mujoco_rs::prelude::MjtObjBase as O;
    use dexforge::retarget::kinematics::Kinematics;
    let mut env = Env::new(task).map_err(s)?;
    // The hand as the task simulates it: the tree below its wrist body.
    let hand = Kinematics::from_mujoco(env.model(), "wrist").map_err(s)?;
    let names: Vec<String> = hand.joints.iter().map(|j| j.name.clone()).collect();
    let cfg = dexforge::retarget::config::adroit().map_err(s)?;
    let replay = read_trajectory(input, hand, &cfg)?;
    // Before the rollout, so that a wrong folder costs nothing.
    check_dataset_task(out, task)?;
    env.set_action_noise(0.0).map_err(s)?;
    env.reset(seed);
    for cam in cameras {
        if !env.spec().cameras.contains(&cam.as_str()) {
            return Err(format!(
                "task '{task}' has no camera '{cam}'; its cameras: {}",
                env.spec().cameras.join(", ")
            ));
        }
    }
    let mut base = base_follower(&env, &names, &replay, hold_base, cfg.wrist_to_robot)?;
    let base_joints = base
        .follower
        .as_ref()
        .map(|f| f.joints())
        .unwrap_or_default();
    // Hand joints take the trajectory's targets, base joints the follower's; the rest hold.
    let driven: Vec<String> = names.iter().chain(&base_joints).cloned().collect();
    let mut servo = ServoController::new(&env, &driven);
    let dt = servo.dt();
    let model = env.model();
    let nu = model.ffi().nu as usize;
    // The recording's features, declared once: every frame is checked against them.
    let actuators: Vec<String> = (0..nu)
        .map(|a| {
            model
                .id_to_name(O::mjOBJ_ACTUATOR, a)
                .unwrap_or("")
                .to_string()
        })
        .collect();
    let (nq, nv) = (env.data().qpos().len(), env.data().qvel().len());
    let mut features = vec![
        Feature::new("action", Dtype::Float64, &[nu]).with_names(actuators),
        Feature::new("proprio", Dtype::Float64, &[env.proprio().len()]),
        Feature::new("state", Dtype::Float64, &[nq + nv]),
        Feature::new("goal_achieved", Dtype::Float64, &[]),
        Feature::new("success", Dtype::Float64, &[]),
    ];
    for cam in cameras {
        features.push(Feature::new(
            &format!("img_{cam}"),
            Dtype::Uint8,
            &[size, size, 3],
        ));
    }
    let schema = Schema::new(features).map_err(s)?;
    let mut episode = EpisodeBuffer::new(&schema);
    let mut last = None;
    let (mut base_err_mm, mut base_err_deg) = (0.0f64, 0.0f64);
    for (t, frame) in replay.joints.iter().enumerate() {
        let base_q = match (&mut base.follower, &replay.wrists) {
            (Some(f), Some(w)) => {
                let b = f.follow(&w[t]);
                base_err_mm = base_err_mm.max(1e3 * b.position_error);
                base_err_deg = base_err_deg.max(b.rotation_error.to_degrees());
                b.q
            }
            _ => vec![],
        };
        let (q, qd) = (env.data().qpos().to_vec(), env.data().qvel().to_vec());
        let targets: Vec<f64> = frame.iter().chain(&base_q).copied().collect();
        let action = servo.action(&env, &targets);
        let proprio = env.proprio().to_vec();
        let step = env.step(&action).map_err(s)?;
        let state = [q, qd].concat();
        let flags = [
            step.info.goal_achieved as u8 as f64,
            step.info.success as u8 as f64,
        ];
        let mut images = Vec::new();
        for cam in cameras {
            let img = env
                .render(cam, size, size, RenderOptions::default())
                .map_err(s)?;
            images.push((format!("img_{cam}"), img.rgb));
        }
        let mut values = vec![
            ("action", Value::F64(&action)),
            ("proprio", Value::F64(&proprio)),
            ("state", Value::F64(&state)),
            ("goal_achieved", Value::F64(&flags[..1])),
            ("success", Value::F64(&flags[1..])),
        ];
        values.extend(images.iter().map(|(k, v)| (k.as_str(), Value::U8(v))));
        episode.add_frame(&values).map_err(s)?;
        let stop = step.info.terminated;
        last = Some(step.info);
        if stop {
            break;
        }
    }
    let mut d = Dataset::open(out).map_err(s)?;
    let mut attrs = d.attrs().map_err(s)?;
    if attrs["task"].is_null() {
        attrs["task"] = task.into();
        attrs["fps"] = (1.0 / dt).into();
        attrs["robot"] = "adroit".into();
        d.set_attrs(&attrs).map_err(s)?;
    }
    d.append(&episode).map_err(s)?;
    let info = last.ok_or("the trajectory has no frames")?;
    println!(
        "{}: episode {} of {} steps (goal on {}, success {}), dataset now {} steps",
        out.display(),
        d.episodes(),
        info.steps,
        info.goal_steps,
        info.success,
        d.len()
    );
    if base.follower.is_some() {
        println!(
            "base: {}; worst fit {base_err_mm:.1} mm, {base_err_deg:.2} deg (joint limits and missing degrees of freedom)",
            base.note
        );
    } else {
        println!("base: {}", base.note);
    }
    Ok(())
}
