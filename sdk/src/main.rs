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
    /// Retarget a 21-keypoint sequence (.npy/.csv/.json, MediaPipe/OpenPose order, metres, in
    /// the hand's root frame) onto a robot hand; writes the joint trajectory as .npy
    /// (frames x joints) and prints per-sequence diagnostics.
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
        Command::Retarget {
            input,
            hand,
            config,
            out,
        } => retarget(&input, &hand, config.as_deref(), &out)?,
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

fn retarget(
    input: &std::path::Path,
    hand: &str,
    config: Option<&std::path::Path>,
    out: &std::path::Path,
) -> Result<(), String> {
    use dexforge::retarget::{
        config as cfg, keypoints, kinematics::Kinematics, vector::VectorRetargeter,
    };
    let mut kin = if hand == "adroit" {
        let model = dexforge::assets::adroit::hand_model()
            .and_then(|m| m.compile())
            .map_err(s)?;
        Kinematics::from_mujoco(&model, "wrist").map_err(s)?
    } else if hand.ends_with(".urdf") {
        let robot = urdf_rs::read_file(hand).map_err(|e| format!("{hand}: {e}"))?;
        Kinematics::from_urdf(&robot).map_err(|e| format!("{hand}: {e}"))?
    } else if hand.ends_with(".xml") {
        let model = Mjcf::from_file(hand).and_then(|m| m.compile()).map_err(s)?;
        let root = model
            .id_to_name(
                dexforge::mjcf::mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY,
                1,
            )
            .unwrap_or("")
            .to_string();
        Kinematics::from_mujoco(&model, &root).map_err(|e| format!("{hand}: {e}"))?
    } else {
        return Err(format!(
            "--hand '{hand}': use adroit, a .urdf or a .xml (MJCF) file"
        ));
    };
    let config = match (config, hand) {
        (Some(c), _) => cfg::read(c).map_err(s)?,
        (None, "adroit") => {
            cfg::parse(cfg::ADROIT, std::path::Path::new("adroit.yml")).map_err(s)?
        }
        (None, _) => return Err("give --config CFG.yml for this hand".into()),
    };
    if let Some(names) = &config.target_joints {
        kin.freeze_except(names).map_err(s)?;
    }
    let frames = keypoints::read(input).map_err(s)?;
    let dof = kin.dof();
    let names: Vec<String> = kin.joints.iter().map(|j| j.name.clone()).collect();
    let mut r = VectorRetargeter::new(kin, config.vector).map_err(s)?;
    let (mut traj, mut losses, mut times, mut worst, mut limits) =
        (Vec::new(), Vec::new(), Vec::new(), 0.0f64, 0usize);
    for (t, f) in frames.iter().enumerate() {
        let start = std::time::Instant::now();
        let (q, report) = r
            .retarget(f)
            .map_err(|e| format!("{}: frame {t}: {e}", input.display()))?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
        losses.push(report.loss);
        worst = report.vector_error_mm.iter().fold(worst, |a, b| a.max(*b));
        limits += report.at_limits.len();
        traj.extend(q);
    }
    std::fs::write(out, keypoints::npy_f64(&traj, &[frames.len(), dof]))
        .map_err(|e| format!("{}: {e}", out.display()))?;
    times.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "wrote {} ({} frames x {dof} joints: {})",
        out.display(),
        frames.len(),
        names.join(",")
    );
    println!(
        "loss mean {:.3e}, max vector error {:.1} mm, joints at a limit {:.1} per frame, {:.3} ms per frame (p95 {:.3})",
        mean(&losses),
        worst,
        limits as f64 / frames.len() as f64,
        mean(&times),
        times[(times.len() * 95 / 100).min(times.len() - 1)]
    );
    Ok(())
}
