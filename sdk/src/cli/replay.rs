//! `dexforge replay`: a recorded episode replayed, its outcome as one JSON line.

use clap::Args;
use dexforge::envs::Env;
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// Task name, or a task file (.toml).
    pub task: String,
    /// The demo file (JSON), or a dataset (.zarr folder) with --episode.
    pub demo: PathBuf,
    /// The episode of the dataset to replay (from 0).
    #[arg(long)]
    pub episode: Option<usize>,
    /// Also write the replay as an MP4 video (H.264 unless --codec av1, at the control rate; ffmpeg) of the
    /// initial state and every step.
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// The video's codec: h264 (plays everywhere) or av1 (LeRobot's).
    #[arg(long, default_value_t = dexforge::datasets::video::Codec::H264)]
    pub codec: dexforge::datasets::video::Codec,
    /// The video's camera (default: the task's first).
    #[arg(long)]
    pub camera: Option<String>,
    /// The video's frame size (square, even), pixels.
    #[arg(long, default_value_t = 224)]
    pub size: usize,
}

/// Renders each frame the replay hands it into an MP4 file.
struct Recorder {
    video: dexforge::datasets::video::VideoWriter,
    camera: String,
    size: usize,
}

impl Recorder {
    fn new(
        env: &mut Env,
        path: &std::path::Path,
        camera: Option<String>,
        size: usize,
        codec: dexforge::datasets::video::Codec,
    ) -> Result<Self, CliError> {
        let spec = env.spec();
        let camera = match camera {
            Some(c) => c,
            None => spec
                .cameras
                .first()
                .ok_or_else(|| format!("task '{}' has no camera; pass --camera", spec.name))?
                .to_string(),
        };
        // A camera the scene lacks is refused before the file is touched.
        env.render(&camera, 2, 2, Default::default())
            .map_err(|e| CliError::at("--camera", e))?;
        let fps = (1.0 / env.dt()).round() as u32;
        let video = dexforge::datasets::video::VideoWriter::create(path, size, size, fps, codec)
            .map_err(|e| CliError::at(path.display(), e))?;
        Ok(Recorder {
            video,
            camera,
            size,
        })
    }

    fn frame(&mut self, env: &mut Env) -> Result<(), dexforge::envs::EnvError> {
        let img = env.render(&self.camera, self.size, self.size, Default::default())?;
        self.video
            .write(&img.rgb)
            .map_err(|e| dexforge::envs::EnvError::Observer(Box::new(e)))
    }
}

/// Replays the demo and prints the outcome.
pub fn run(args: ReplayArgs) -> Result<(), CliError> {
    let ReplayArgs {
        task,
        demo,
        episode,
        video,
        codec,
        camera,
        size,
    } = args;
    let task = super::task::resolve(&task)?;
    let mut env = Env::new(&task).map_err(s)?;
    let mut recorder = match &video {
        Some(p) => Some(Recorder::new(&mut env, p, camera, size, codec)?),
        None => None,
    };
    let mut observe = |env: &mut Env| match recorder.as_mut() {
        Some(r) => r.frame(env),
        None => Ok(()),
    };
    if demo.is_dir() {
        let k = episode.ok_or_else(|| {
            CliError::at(
                demo.display(),
                "is a dataset: say which episode with --episode K",
            )
        })?;
        let stored = dexforge::demos::stored::read_episode(&demo, &task, k).map_err(s)?;
        let d = dexforge::envs::replay::Demo {
            init_state: stored.meta.init_state.clone(),
            actions: stored.actions.clone(),
        };
        let result = dexforge::envs::replay::replay_observed(&mut env, &d, &mut observe)
            .map_err(|e| CliError::at(format!("{}: episode {k}", demo.display()), e))?;
        let mut line = serde_json::to_value(&result).map_err(s)?;
        line["episode"] = k.into();
        line["stored"] = serde_json::json!({
            "steps": stored.meta.steps,
            "goal_achieved_steps": stored.meta.goal_steps,
            "success": stored.meta.success,
        });
        line["reproduced"] = (result.success == stored.meta.success
            && result.goal_achieved_steps == stored.meta.goal_steps
            && result.steps == stored.meta.steps)
            .into();
        say!("{line}");
        return finish_video(recorder, video);
    }
    if episode.is_some() {
        return Err(CliError::at(
            demo.display(),
            "--episode is for a dataset (.zarr folder), not a demo file",
        ));
    }
    let d = dexforge::envs::replay::read_demo(&demo).map_err(s)?;
    let result = dexforge::envs::replay::replay_observed(&mut env, &d, &mut observe)
        .map_err(|e| CliError::at(demo.display(), e))?;
    say!("{}", serde_json::to_string(&result).map_err(s)?);
    finish_video(recorder, video)
}

/// Closes the video, if one is written, and says where it is (on stderr: stdout is the one
/// JSON line).
fn finish_video(recorder: Option<Recorder>, path: Option<PathBuf>) -> Result<(), CliError> {
    if let (Some(r), Some(p)) = (recorder, path) {
        let frames = r.video.finish().map_err(|e| CliError::at(p.display(), e))?;
        eprintln!("wrote {} ({frames} frames)", p.display());
    }
    Ok(())
}
