//! `dexforge record`: one episode recorded into a dataset by replaying a hand trajectory with
//! servo controllers (the orca-* twin tasks: as their pose + hand joint actions).

use clap::Args;
use dexforge::envs::Env;
use std::path::{Path, PathBuf};

use super::retarget::{joints_file, read_joints, retarget_file, wrist_file};
use super::{CliError, s};
use dexforge::demos::record::{Trajectory, check_targets};

/// Arguments of `dexforge record`.
#[derive(Args)]
pub struct RecordArgs {
    /// Task name, or a task file (.toml).
    pub task: String,
    /// Joint trajectory (.npy, frames x the hand's joints: 24 Adroit, 17 ORCA for the orca-*
    /// tasks) or keypoints / a glove recording (.npy/.csv/.json, Rokoko JSON, BVH).
    pub input: PathBuf,
    /// The dataset (created when missing; episodes are appended).
    #[arg(long)]
    pub out: PathBuf,
    /// Cameras to record, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// Image size (square), pixels.
    #[arg(long, default_value_t = 84)]
    pub size: usize,
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep the base (the arm's joints; the orca-* tasks: the end-effector target) at its reset
    /// pose instead of following the wrist.
    #[arg(long)]
    pub hold_base: bool,
    /// Frames per second of the input; it is resampled to the task's control rate (linear
    /// in the joints and wrist positions, slerp in the wrist rotations). Without it, each
    /// input frame is one control step.
    #[arg(long)]
    pub fps: Option<f64>,
    /// Also write the recorded episode as an MP4 video (H.264 unless --codec av1, at the control rate; ffmpeg) of
    /// the first camera's frames.
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// The video's codec: h264 (plays everywhere) or av1 (LeRobot's).
    #[arg(long, default_value_t = dexforge::datasets::video::Codec::H264)]
    pub codec: dexforge::datasets::video::Codec,
    #[command(flatten)]
    pub store: super::dataset::StoreArgs,
}

/// A hand trajectory to replay, and where its wrist poses came from (for the summary line).
struct Replay {
    traj: Trajectory,
    wrist_source: String,
}

/// Reads the trajectory (or keypoints, retargeted onto `hand`) that `task` is to replay.
fn read_trajectory(
    input: &Path,
    task: &str,
    hand: dexforge::retarget::kinematics::Kinematics,
    cfg: &dexforge::retarget::config::Config,
) -> Result<Replay, CliError> {
    use dexforge::retarget::{keypoints, wrist};
    let names: Vec<String> = hand.joints.iter().map(|j| j.name.clone()).collect();
    if input.extension().is_some_and(|e| e == "npy") {
        let bytes = dexforge::io::read(input, dexforge::io::DEMO)
            .map_err(|e| CliError::at(input.display(), e))?;
        // A 2-D array is a joint trajectory; anything else is read as keypoints below.
        if let Some((shape, v)) = keypoints::read_npy_shaped(&bytes)
            .ok()
            .filter(|(shape, _)| shape.len() == 2)
        {
            // The column names `dexforge retarget` wrote beside it must be the task's joints.
            if let Some(joints) = read_joints(input)? {
                if joints != names {
                    return Err(CliError::at(
                        joints_file(input).display(),
                        format!(
                            "the trajectory's joints [{}] are not task '{task}''s hand joints [{}]",
                            joints.join(", "),
                            names.join(", ")
                        ),
                    ));
                }
            }
            if shape[1] != names.len() {
                return Err(CliError::at(
                    input.display(),
                    format!(
                        "{} columns, task '{task}''s hand has {} joints",
                        shape[1],
                        names.len()
                    ),
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CliError::at(
                    input.display(),
                    format!(
                        "frame {}, joint {} is not finite",
                        i / shape[1],
                        names[i % shape[1]]
                    ),
                ));
            }
            let joints: Vec<Vec<f64>> = v.chunks(shape[1]).map(<[f64]>::to_vec).collect();
            // The wrist poses `dexforge retarget` wrote beside the trajectory, if any.
            let wf = wrist_file(input);
            let wrists = match dexforge::io::read(&wf, dexforge::io::DEMO) {
                // Absent only when nothing is there: a directory, a link loop, a dangling link
                // or an unreadable file is an error, not a reason to hold the base.
                Err(e) if wf.symlink_metadata().is_err() => {
                    let _ = e;
                    None
                }
                Err(e) => return Err(CliError::at(wf.display(), e)),
                Ok(b) => {
                    let bad = |m: String| CliError::at(wf.display(), m);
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
                traj: Trajectory { joints, wrists },
                wrist_source,
            });
        }
    }
    let seq = retarget_file(input, hand, cfg, false)?;
    Ok(Replay {
        traj: Trajectory {
            joints: seq.q,
            wrists: Some(seq.wrists),
        },
        wrist_source: format!("the wrist keypoints of {}", input.display()),
    })
}

/// Records the episode and appends it to the dataset.
pub fn run(args: RecordArgs) -> Result<(), CliError> {
    let task = super::task::resolve(&args.task)?;
    let (task, input, out, cameras, size, seed, hold_base) = (
        task.as_str(),
        args.input.as_path(),
        args.out.as_path(),
        &args.cameras,
        args.size,
        args.seed,
        args.hold_base,
    );
    use dexforge::demos::Observer;
    use dexforge::demos::command::Commander;
    use dexforge::demos::frames::{EpisodeMeta, FrameWriter, commit, open_for, reals_of};
    if let (Some(v), true) = (&args.video, cameras.is_empty()) {
        return Err(CliError::at(
            v.display(),
            "a video needs frames: pass --cameras",
        ));
    }
    let mut env = Env::new(task).map_err(s)?;
    // The hand as the task simulates it (the twin: the ORCA hand, the others an Adroit hand).
    let (hand, cfg) = dexforge::demos::command::hand_for(&env).map_err(s)?;
    let names: Vec<String> = hand.joints.iter().map(|j| j.name.clone()).collect();
    let ranges: Vec<[f64; 2]> = hand.joints.iter().map(|j| j.range).collect();
    let mut replay = read_trajectory(input, task, hand, &cfg)?;
    if let Some(fps) = args.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(CliError::at(
                "--fps",
                format!("must be positive, got {fps}"),
            ));
        }
        let (n, rate) = (replay.traj.len(), 1.0 / env.dt());
        replay.traj = replay.traj.resample(fps, rate).map_err(s)?;
        eprintln!(
            "{}: {n} frames at {fps} fps resampled to {} control steps at {rate:.0} Hz",
            input.display(),
            replay.traj.len()
        );
    }
    if let Some(note) = check_targets(&replay.traj.joints, &names, &ranges)
        .map_err(|e| CliError::at(input.display(), e))?
    {
        eprintln!("{}: {note}", input.display());
    }
    env.set_action_noise(0.0).map_err(s)?;
    env.reset(seed);
    let init_state = env.get_state();
    // The recording's features, declared once (every frame is checked against them), and
    // the dataset checked against them before the rollout, so that a wrong folder costs
    // nothing.
    let writer = FrameWriter::new(&env, cameras, size, args.store.dtype).map_err(s)?;
    let mut d = open_for(out, &env, writer.schema(), args.store.zarr_format).map_err(s)?;
    // Recorded in the dataset's own dtype when it has one.
    let reals = reals_of(&d, args.store.dtype);
    let mut writer = FrameWriter::new(&env, cameras, size, reals).map_err(s)?;
    let mut commander = Commander::new(
        &env,
        &names,
        cfg.wrist_to_robot,
        replay.traj.wrists.is_some(),
        &replay.wrist_source,
        hold_base,
    )
    .map_err(s)?;
    let mut last = None;
    let bar = super::progress::bar(replay.traj.len() as u64, task, "steps");
    for (t, frame) in replay.traj.joints.iter().enumerate() {
        bar.inc(1);
        let wrist = replay.traj.wrists.as_ref().map(|w| &w[t]);
        let action = commander.action(&env, frame, wrist);
        writer.before_step(&mut env).map_err(s)?;
        let step = env.step(&action).map_err(s)?;
        writer.after_step(&env, &step.info).map_err(s)?;
        commander.observe(&env, &action);
        let stop = step.info.terminated;
        last = Some(step.info);
        if stop {
            break;
        }
    }
    bar.finish_and_clear();
    let info = last.ok_or("the trajectory has no frames")?;
    let meta = EpisodeMeta {
        source: "record".into(),
        seed: Some(seed),
        source_index: None,
        init_state,
        steps: info.steps,
        goal_steps: info.goal_steps,
        success: info.success,
        goal_steps_in_horizon: None,
        success_in_horizon: None,
    };
    commit(&mut d, &writer.into_episode(), &meta).map_err(s)?;
    // Numbered from 0, as `dataset info` lists episodes and `replay --episode` takes them.
    say!(
        "{}: episode {} of {} steps (goal on {}, success {}), dataset now {} steps",
        out.display(),
        d.episodes() - 1,
        info.steps,
        info.goal_steps,
        info.success,
        d.len()
    );
    if commander.follows() {
        let (mm, deg) = commander.worst_fit();
        say!(
            "base: {}; worst fit {mm:.1} mm, {deg:.2} deg (joint limits and missing degrees of freedom)",
            commander.note()
        );
    } else {
        say!("base: {}", commander.note());
    }
    if let (Some(v), Some(cam)) = (&args.video, cameras.first()) {
        let frames = super::video::episodes_video(out, cam, d.episodes() - 1, v, args.codec)?;
        say!("wrote {} ({frames} frames of camera {cam})", v.display());
    }
    Ok(())
}
