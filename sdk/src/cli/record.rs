//! `dexforge record`: one episode recorded into a dataset by replaying a hand trajectory with
//! servo controllers (the orca-* twin tasks: as their pose + hand joint actions).

use clap::Args;
use dexforge::envs::Env;
use std::path::{Path, PathBuf};

use super::retarget::{joints_file, read_joints, retarget_file, wrist_file};
use super::{CliError, s};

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

/// `replay` resampled from `from` to `to` frames per second: output frame k is input time
/// k * from / to, interpolated between its neighbouring frames; the last frame ends it.
fn resample(replay: Replay, from: f64, to: f64) -> Replay {
    let n = replay.joints.len();
    if n < 2 {
        return replay;
    }
    let out = ((n - 1) as f64 * to / from).floor() as usize + 1;
    let at = |k: usize| {
        let t = k as f64 * from / to;
        let i = (t.floor() as usize).min(n - 2);
        (i, t - i as f64)
    };
    let joints = (0..out)
        .map(|k| {
            let (i, f) = at(k);
            let (a, b) = (&replay.joints[i], &replay.joints[i + 1]);
            a.iter().zip(b).map(|(x, y)| x + (y - x) * f).collect()
        })
        .collect();
    let wrists = replay.wrists.map(|w| {
        (0..out)
            .map(|k| {
                let (i, f) = at(k);
                w[i].interpolate(&w[i + 1], f)
            })
            .collect()
    });
    Replay {
        joints,
        wrists,
        wrist_source: replay.wrist_source,
    }
}

/// A hand trajectory to replay: joint targets per frame and, when known, the wrist pose of
/// each frame (which drives the task's base joints).
struct Replay {
    joints: Vec<Vec<f64>>,
    wrists: Option<Vec<dexforge::retarget::kinematics::Pose>>,
    /// Where the wrist poses came from, for the summary line.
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

/// Joint targets against the hand's joint ranges: one far outside its range (by more than the
/// range is wide: degrees, or another hand's joints) is an error naming the frame and joint;
/// ones a little outside are reported (the joints stop at their limits).
fn check_targets(
    joints: &[Vec<f64>],
    names: &[String],
    ranges: &[[f64; 2]],
) -> Result<Option<String>, String> {
    let mut outside = 0;
    let mut worst: Option<(f64, usize, usize)> = None;
    for (t, frame) in joints.iter().enumerate() {
        for (j, (&x, &[lo, hi])) in frame.iter().zip(ranges).enumerate() {
            let by = (lo - x).max(x - hi);
            if by <= 0.0 {
                continue;
            }
            let place = format!("frame {t}, joint {}", names[j]);
            if by > hi - lo {
                return Err(format!(
                    "{place}: target {x} is far outside the joint's range [{lo:.3}, {hi:.3}] (radians; degrees given?)"
                ));
            }
            outside += 1;
            if worst.is_none_or(|(w, _, _)| by > w) {
                worst = Some((by, t, j));
            }
        }
    }
    Ok(worst.map(|(by, t, j)| {
        format!(
            "{outside} joint targets are outside their joint's range; the joints stop at their limits (worst: frame {t}, joint {}, {by:.3} beyond [{:.3}, {:.3}])",
            names[j], ranges[j][0], ranges[j][1]
        )
    }))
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
        let (n, rate) = (replay.joints.len(), 1.0 / env.dt());
        replay = resample(replay, fps, rate);
        eprintln!(
            "{}: {n} frames at {fps} fps resampled to {} control steps at {rate:.0} Hz",
            input.display(),
            replay.joints.len()
        );
    }
    if let Some(note) = check_targets(&replay.joints, &names, &ranges)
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
        replay.wrists.is_some(),
        &replay.wrist_source,
        hold_base,
    )
    .map_err(s)?;
    let mut last = None;
    let bar = super::progress::bar(replay.joints.len() as u64, task, "steps");
    for (t, frame) in replay.joints.iter().enumerate() {
        bar.inc(1);
        let wrist = replay.wrists.as_ref().map(|w| &w[t]);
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
