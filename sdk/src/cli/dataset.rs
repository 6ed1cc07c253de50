//! `dexforge dataset`: a dataset inspected, or exported to LeRobot's layout.

use clap::{Args, Subcommand};
use std::path::PathBuf;

use super::{CliError, s};

#[derive(Subcommand)]
/// Dataset subcommands.
pub enum DatasetCmd {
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
        /// Steps per second, a whole number as LeRobot keeps it (default: the recorded
        /// control rate).
        #[arg(long)]
        fps: Option<u32>,
        /// Camera frames as AV1 MP4 video features (ffmpeg's libsvtav1, as LeRobot encodes)
        /// instead of PNG images in the data files.
        #[arg(long)]
        video: bool,
        /// Export dataset key KEY as LeRobot feature NAME (repeatable), over the default
        /// names: e.g. a Diffusion Policy store's `--rename img=observation.images.top
        /// --rename state=observation.state`.
        #[arg(long, value_name = "KEY=NAME", value_parser = key_name)]
        rename: Vec<(String, String)>,
    },
    /// Cache a frozen encoder's features of camera frames in the dataset
    /// (`embeddings/<camera>/<key>`: copies x steps x dim float32), keyed by the encoder's id
    /// (name, weights hash, preprocessing), the copies, the seed and the augmentation, so a
    /// stale cache is never used. Resumes at the first episode not yet cached.
    Embed(EmbedArgs),
    /// Import the DAPG human demonstrations (a `hand_dapg` pickle: episodes of `actions` and
    /// `init_state_dict`), replaying each from its initial state (actions clipped as the task
    /// clips them, noise off) to re-render its images. The pickle is read by a restricted
    /// reader that runs no code: numpy arrays, lists, dicts, tuples, strings and scalars only.
    ImportDapg {
        /// The pickle (`door-v0_demos.pickle`).
        pickle: PathBuf,
        /// The task the demonstrations are of.
        #[arg(long)]
        task: String,
        /// The dataset (created when missing; episodes are appended).
        #[arg(long)]
        out: PathBuf,
        /// Cameras to render, comma-separated.
        #[arg(long, value_delimiter = ',')]
        cameras: Vec<String>,
        /// Image size (square), pixels.
        #[arg(long, default_value_t = 224)]
        size: usize,
        /// Import only the first N episodes.
        #[arg(long)]
        limit: Option<usize>,
        #[command(flatten)]
        store: StoreArgs,
    },
}

/// How a command that records episodes stores them in a new dataset (an existing one keeps
/// its own format and dtypes).
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct StoreArgs {
    /// The zarr format of a new dataset: 2 (what Diffusion Policy's zarr 2 reads) or 3
    /// (zarr-python 3's default). An existing dataset keeps its format.
    #[arg(long, default_value_t = dexforge::datasets::ZarrFormat::V2)]
    pub zarr_format: dexforge::datasets::ZarrFormat,
    /// The dtype of a new dataset's actions, observations and rewards: float32 (as Diffusion
    /// Policy and LeRobot store them; actions are executed rounded to float32, so that they
    /// replay exactly) or float64. Flags are bool and the simulator state float64 either way;
    /// an existing dataset keeps its dtypes.
    #[arg(long, default_value_t = dexforge::datasets::Reals::Float32)]
    pub dtype: dexforge::datasets::Reals,
}

/// Arguments of `dexforge dataset`.
#[derive(Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    pub what: DatasetCmd,
}

/// `KEY=NAME` of `--rename`.
fn key_name(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, n)) if !k.is_empty() && !n.is_empty() => Ok((k.to_string(), n.to_string())),
        _ => Err(format!("'{s}' is not KEY=NAME")),
    }
}

/// Runs the dataset subcommand.
pub fn run(args: DatasetArgs) -> Result<(), CliError> {
    match args.what {
        DatasetCmd::Export {
            path,
            lerobot,
            task,
            fps,
            video,
            rename,
        } => {
            let d = dexforge::datasets::store::Dataset::open_existing(&path).map_err(s)?;
            let attrs = d.attrs().map_err(s)?;
            let recorded = match attrs["fps"].as_f64() {
                // 1 / dt carries rounding from the time step's binary value.
                Some(f) if (f - f.round()).abs() < 1e-6 && f >= 0.5 && f <= u32::MAX as f64 => {
                    Some(f.round() as u32)
                }
                Some(f) => {
                    return Err(CliError::at(
                        path.display(),
                        format!(
                            "recorded fps {f} is not a whole number, as LeRobot needs; pass --fps"
                        ),
                    ));
                }
                None => None,
            };
            let fps = fps.or(recorded);
            let task = task.or(attrs["task"].as_str().map(String::from));
            // Everything missing is named at once, not one per try.
            let missing: Vec<&str> = [(fps.is_none(), "--fps"), (task.is_none(), "--task")]
                .into_iter()
                .filter_map(|(m, flag)| m.then_some(flag))
                .collect();
            let (Some(fps), Some(task)) = (fps, task) else {
                return Err(CliError::at(
                    path.display(),
                    format!(
                        "the store records no {}; pass {}",
                        missing
                            .iter()
                            .map(|f| &f[2..])
                            .collect::<Vec<_>>()
                            .join(" and no "),
                        missing.join(" and ")
                    ),
                ));
            };
            let opts = dexforge::datasets::lerobot::LeRobotOptions {
                fps,
                task,
                robot_type: attrs["robot"].as_str().unwrap_or("unknown").to_string(),
                video,
                rename,
            };
            let bar = super::progress::bar(d.len() as u64, "export", "frames");
            let r = dexforge::datasets::lerobot::export(&d, &lerobot, &opts, &mut |n| {
                bar.inc(n as u64)
            });
            bar.finish_and_clear();
            let r = r.map_err(s)?;
            say!(
                "{}: {} episodes, {} frames in {} data file(s) and {} video file(s); features {}",
                lerobot.display(),
                r.episodes,
                r.frames,
                r.data_files,
                r.video_files,
                r.features.join(", ")
            );
        }
        DatasetCmd::Embed(a) => embed(a)?,
        DatasetCmd::Info { path } => {
            let d = dexforge::datasets::store::Dataset::open_existing(&path).map_err(s)?;
            say!(
                "{}: {} episodes, {} steps, episode ends {:?}",
                path.display(),
                d.episodes(),
                d.len(),
                d.episode_ends()
            );
            say!("  zarr v{}", d.format());
            let attrs = d.attrs().map_err(s)?;
            let fps = attrs["fps"]
                .as_f64()
                .map(|f| format!("{f}"))
                .unwrap_or("not recorded".into());
            say!(
                "  task {}, {fps} steps per second, robot {}",
                attrs["task"].as_str().unwrap_or("not recorded"),
                attrs["robot"].as_str().unwrap_or("not recorded"),
            );
            for (name, tail, dtype) in d.arrays() {
                say!("  data/{name}: per step {tail:?} {dtype}");
            }
            for c in d.embedding_caches().map_err(s)? {
                say!(
                    "  {}: camera {}, {} copies x {} features of {} episodes, encoder {}",
                    c.path.strip_prefix(&path).unwrap_or(&c.path).display(),
                    c.spec.camera,
                    c.spec.copies,
                    c.dim,
                    c.episodes_done,
                    c.spec.encoder
                );
            }
            let meta = dexforge::demos::frames::episode_meta(&d, &path).map_err(s)?;
            let ok = meta.iter().flatten().filter(|m| m.success).count();
            let unknown = meta.iter().filter(|m| m.is_none()).count();
            if unknown == meta.len() {
                // A Diffusion Policy store, say: its episodes carry no success entry.
                say!("  episodes: success unknown (no per-episode entries)");
            } else if unknown > 0 {
                say!(
                    "  episodes: {ok} successful of {}, success unknown for {unknown}",
                    meta.len() - unknown
                );
            } else {
                say!("  episodes: {ok} successful of {}", meta.len());
            }
            for (k, m) in meta.iter().enumerate() {
                let Some(m) = m else {
                    say!("  episode {k}: (no per-episode entry)");
                    continue;
                };
                let from = match (m.seed, m.source_index) {
                    (Some(seed), _) => format!("seed {seed}"),
                    (None, Some(i)) => format!("source episode {i}"),
                    (None, None) => "no seed".into(),
                };
                let horizon = match (m.success_in_horizon, m.goal_steps_in_horizon) {
                    (Some(ok), Some(g)) => {
                        format!(", within the horizon: success {ok}, goal on {g}")
                    }
                    _ => String::new(),
                };
                say!(
                    "  episode {k}: {} {from}, {} steps, goal on {}, success {}{horizon}",
                    m.source,
                    m.steps,
                    m.goal_steps,
                    m.success
                );
            }
        }
        DatasetCmd::ImportDapg {
            pickle,
            task,
            out,
            cameras,
            size,
            limit,
            store,
        } => {
            let view = (cameras.as_slice(), size);
            let store = (store.dtype, store.zarr_format);
            let r = dexforge::demos::dapg::import(
                &pickle,
                &task,
                &out,
                view,
                store,
                limit,
                &mut |k, m| {
                    note!(
                        "episode {k}: {} steps, goal on {}, success {}",
                        m.steps,
                        m.goal_steps,
                        m.success
                    )
                },
            )
            .map_err(s)?;
            say!(
                "{}: {} episodes of {task} imported from {} ({} steps); {} succeed within the task's horizon, {} over all their steps",
                out.display(),
                r.episodes,
                pickle.display(),
                r.steps,
                r.successes_in_horizon,
                r.successes
            );
        }
    }
    Ok(())
}

/// The arguments of `dataset embed`.
#[derive(Args)]
pub struct EmbedArgs {
    /// The dataset folder (.zarr).
    pub path: PathBuf,
    /// Encoder name (dino-vitb16, dino-vitb16-mean, maple-vitb16, dinov2-vitb14,
    /// clip-vitb16, r3m-resnet50, ...).
    #[arg(long)]
    pub encoder: String,
    /// Its checkpoint (safetensors or a PyTorch state dict, public layout).
    #[arg(long)]
    pub weights: PathBuf,
    /// Cameras to embed, comma-separated (data/img_<camera>).
    #[arg(long, value_delimiter = ',', required = true)]
    pub cameras: Vec<String>,
    /// Augmented copies per frame (random shift and colour jitter) beside the frame itself.
    #[arg(long, default_value_t = 0)]
    pub augment: usize,
    /// Seed of the augmentations.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Key prefix of the model in the checkpoint (default: the layout's usual prefixes).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Attention heads, for a ViT checkpoint of another width than ViT-B.
    #[arg(long)]
    pub heads: Option<usize>,
    /// ViT feature (cls, mean, clskey:BLOCK, ...) instead of the encoder's own.
    #[arg(long)]
    pub feature: Option<String>,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
}

fn embed(a: EmbedArgs) -> Result<(), CliError> {
    use dexforge::encoders::{Encoder, EncoderSpec, candle_core::Device, embed};
    let d = dexforge::datasets::store::Dataset::open_existing(&a.path).map_err(s)?;
    let mut spec = EncoderSpec::named(&a.encoder).map_err(|e| CliError::at("--encoder", e))?;
    spec.prefix = a.prefix;
    spec.batch = a.batch.max(1);
    if let Some(h) = a.heads {
        spec = spec.with_heads(h);
    }
    if let Some(f) = a.feature {
        spec = spec.with_feature(f.parse().map_err(|e| CliError::at("--feature", e))?);
    }
    let enc = spec.load(&a.weights, &Device::Cpu).map_err(s)?;
    let opts = embed::EmbedOptions {
        cameras: a.cameras,
        augment: a.augment,
        seed: a.seed,
        batch: a.batch.max(1),
        ..Default::default()
    };
    let pending = embed::pending(&d, &enc, &opts).map_err(s)?;
    let bar = super::progress::bar(pending as u64, &a.encoder, "frames");
    let start = std::time::Instant::now();
    let result = embed::embed_dataset(&d, &enc, &opts, &mut |n| bar.inc(n as u64));
    bar.finish_and_clear();
    let r = result.map_err(s)?;
    for cam in &r.rebuilt {
        eprintln!("camera {cam}: the cached features were of other episodes; rebuilt");
    }
    for (cam, dir, dim, done) in &r.caches {
        let resumed = if *done > 0 {
            format!(", {done} episodes already cached")
        } else {
            String::new()
        };
        say!(
            "{}: camera {cam}: {} copies x {} steps x {dim} features{resumed}",
            dir.display(),
            1 + opts.augment,
            d.len()
        );
    }
    let secs = start.elapsed().as_secs_f64();
    say!(
        "encoder {}; {} frames encoded in {secs:.2} s ({:.1} frames/s)",
        enc.id(),
        r.encoded,
        r.encoded as f64 / secs.max(1e-9)
    );
    Ok(())
}
