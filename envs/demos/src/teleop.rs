//! Live teleoperation: a glove (or any hand tracker) drives a task's hand in the simulation,
//! and demonstrations are recorded as it goes.
//!
//! A [`Session`] takes one control step at a time ([`Session::step`]) with the newest hand
//! sample, if a new one came: it retargets the keypoints onto the task's hand (warm-started
//! from the previous sample), turns the joint targets and the wrist pose into the task's action
//! through [`crate::command::Commander`] (the same code `dexforge record` uses), and steps the
//! environment. The caller keeps the time: a real-time loop (`dexforge teleop`) or as fast as
//! it can (tests, a replay without a window).
//!
//! While an episode is recorded ([`Session::start`] to [`Session::stop`]), every step goes
//! into the store as `demos` writes episodes ([`crate::frames`]: initial state, actions as
//! applied, observations, camera frames, success), and beside it, in
//! `STORE/teleop/episode_<k>.json` ([`EpisodeExtras`]), the raw hand samples, the retargeted
//! targets and the calibration, so that the episode can be retargeted again. The episode
//! starts from the state the environment is in when recording starts (its counters restart
//! there), so it replays from its stored initial state to the same outcome.
//!
//! Dropouts: when no sample has come for [`SessionOptions::dropout`] seconds, the hand holds
//! its last targets; while recording, the simulation waits (recording pauses, so the stored
//! episode stays one contiguous run of applied actions) and goes on when samples return.
//! Samples that cannot be used (not finite, a degenerate wrist frame, a retargeting failure)
//! are counted ([`Status::malformed`]), never fatal.

use std::path::{Path, PathBuf};

use dexforge_datasets::{Dataset, Reals, ZarrFormat};
use dexforge_envs::{Condition, Env, EnvState, StepInfo};
use dexforge_retarget::keypoints::Frame;
use dexforge_retarget::kinematics::Pose;
use dexforge_retarget::vector::VectorRetargeter;
use dexforge_retarget::wrist::Rotation;

use crate::command::{Commander, hand_for};
use crate::frames::{EpisodeMeta, FrameWriter, commit, open_for, reals_of};
use crate::{Error, Observer};

/// The lock file a session holds in its store for as long as it runs: one live session per
/// store (episodes from other writers still append, each under the store's own lock).
pub const SESSION_LOCK: &str = ".dexforge-teleop-lock";

/// Where a store keeps the teleoperation extras of its episodes.
pub const EXTRAS_DIR: &str = "teleop";

/// One hand sample: 21 keypoints (OpenPose order, metres, in the tracker's frame) and, when a
/// separate tracker gives it, the wrist pose in the same frame (otherwise the wrist frame of
/// the keypoints, from keypoints 0, 5 and 9, moves the base).
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The hand's keypoints.
    pub keypoints: Frame,
    /// The wrist pose from a tracker, if any.
    pub wrist: Option<Pose>,
}

impl Sample {
    /// A sample from plain rows: 63 keypoint values (21 x, y, z, metres) and an optional wrist
    /// pose as x, y, z, qw, qx, qy, qz (the quaternion is normalised; a zero one is refused).
    pub fn from_rows(keypoints: &[f64], wrist: Option<[f64; 7]>) -> Result<Sample, Error> {
        if keypoints.len() != 63 {
            return Err(Error::Invalid(format!(
                "a hand sample has 21 keypoints of x, y, z (63 values), got {} values",
                keypoints.len()
            )));
        }
        let mut frame: Frame = [[0.0; 3]; 21];
        for (k, p) in frame.iter_mut().enumerate() {
            p.copy_from_slice(&keypoints[3 * k..3 * k + 3]);
        }
        let wrist = match wrist {
            None => None,
            Some(w) => {
                let n = (w[3] * w[3] + w[4] * w[4] + w[5] * w[5] + w[6] * w[6]).sqrt();
                if !(n.is_finite() && n > 1e-9) {
                    return Err(Error::Invalid(format!(
                        "the wrist quaternion ({}, {}, {}, {}) has no direction",
                        w[3], w[4], w[5], w[6]
                    )));
                }
                let q = [w[3] / n, w[4] / n, w[5] / n, w[6] / n];
                Some(Pose {
                    rot: dexforge_mjcf::math::quat_to_mat(q),
                    pos: [w[0], w[1], w[2]].into(),
                })
            }
        };
        Ok(Sample {
            keypoints: frame,
            wrist,
        })
    }
}

/// How the glove's wrist maps onto the hand's base: the glove pose that maps to the hand's
/// start pose (the reset's), and the scale of wrist translation away from it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    /// The wrist origin, as x, y, z, qw, qx, qy, qz in the tracker's frame; `None` until the
    /// first sample (which then becomes it) or the calibration key.
    pub origin: Option<[f64; 7]>,
    /// Wrist translation is scaled by this from the origin (1: as measured).
    pub scale: f64,
}

/// A session's settings.
#[derive(Clone, Debug)]
pub struct SessionOptions {
    /// The store to record into (`None`: nothing is recorded; [`Session::start`] refuses).
    pub out: Option<PathBuf>,
    /// The first reset's seed; each [`Session::reset`] takes the next one.
    pub seed: u64,
    /// Cameras whose frames are recorded with each step.
    pub cameras: Vec<String>,
    /// Their image size (square), pixels.
    pub size: usize,
    /// Wrist translation scale (see [`Calibration`]).
    pub scale: f64,
    /// Keep the base (the twin: the end effector) at its reset pose.
    pub hold_base: bool,
    /// Seconds without a new sample after which the glove counts as gone.
    pub dropout: f64,
    /// Where the samples come from, stored with each episode (`replay FILE`, `live PORT`).
    pub source: String,
    /// The dtype of the stored reals (a store that exists keeps its own; see
    /// [`crate::frames`]).
    pub reals: Reals,
    /// The zarr format of a new store.
    pub zarr_format: ZarrFormat,
}

impl Default for SessionOptions {
    fn default() -> Self {
        SessionOptions {
            out: None,
            seed: 0,
            cameras: Vec::new(),
            size: 84,
            scale: 1.0,
            hold_base: false,
            dropout: 0.25,
            source: "unknown".into(),
            reals: Reals::Float32,
            zarr_format: ZarrFormat::V2,
        }
    }
}

/// What a step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stepped {
    /// The environment stepped.
    Stepped,
    /// No sample has come yet: the hand waits at its reset pose.
    Waiting,
    /// Recording and the glove is gone: the simulation waits for it.
    DropoutPaused,
    /// Paused by the user.
    Paused,
}

/// The session's state for a status line.
#[derive(Clone, Debug)]
pub struct Status {
    /// The current episode's reset seed.
    pub seed: u64,
    /// Steps since the reset (or since recording started).
    pub steps: usize,
    /// Whether an episode is being recorded, and its steps so far.
    pub recording: Option<usize>,
    /// Episodes this session has stored.
    pub stored: usize,
    /// Whether no sample has come for the dropout time.
    pub dropout: bool,
    /// Whether the user paused the simulation.
    pub paused: bool,
    /// The task's sub-conditions after the last step.
    pub conditions: Vec<Condition>,
    /// Episode success by the task's rule so far.
    pub success: bool,
    /// Samples that could not be used.
    pub malformed: usize,
    /// The last reason a sample could not be used.
    pub last_malformed: Option<String>,
}

/// What is stored beside each teleoperated episode (`STORE/teleop/episode_<k>.json`): per step
/// the hand sample it used (`fresh`: whether it was new at that step), the retargeted joint
/// targets and the wrist pose given to the base; the calibration; the final state.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EpisodeExtras {
    /// The episode's index in the store.
    pub episode: usize,
    /// Where the samples came from.
    pub source: String,
    /// The hand's joints, in the order of `targets`.
    pub joints: Vec<String>,
    /// The calibration in force.
    pub calibration: Calibration,
    /// Per step: the 21 keypoints (x, y, z each) of the sample used.
    pub keypoints: Vec<Vec<f64>>,
    /// Per step: the tracker's wrist pose of the sample (x, y, z, qw, qx, qy, qz), if it had one.
    pub tracker_wrist: Vec<Option<[f64; 7]>>,
    /// Per step: whether the sample was new at that step.
    pub fresh: Vec<bool>,
    /// Per step: the retargeted hand joint targets.
    pub targets: Vec<Vec<f64>>,
    /// Per step: the calibrated wrist pose that drove the base.
    pub wrist: Vec<[f64; 7]>,
    /// The state after the last step.
    pub final_state: EnvState,
    /// The observation after the last step.
    pub final_obs: Vec<f64>,
}

/// The extras file of episode `k` of the store at `out`.
pub fn extras_file(out: &Path, k: usize) -> PathBuf {
    out.join(EXTRAS_DIR).join(format!("episode_{k}.json"))
}

/// Reads the extras of episode `k` of the store at `out`.
pub fn read_extras(out: &Path, k: usize) -> Result<EpisodeExtras, Error> {
    let f = extras_file(out, k);
    let text =
        std::fs::read_to_string(&f).map_err(|e| Error::Invalid(format!("{}: {e}", f.display())))?;
    serde_json::from_str(&text).map_err(|e| Error::Invalid(format!("{}: {e}", f.display())))
}

fn pose_row(p: &Pose) -> [f64; 7] {
    let q = dexforge_mjcf::math::mat_to_quat(&p.rot);
    [p.pos[0], p.pos[1], p.pos[2], q[0], q[1], q[2], q[3]]
}

/// An episode being recorded.
struct Take {
    writer: FrameWriter,
    init_state: EnvState,
    seed: Option<u64>,
    keypoints: Vec<Vec<f64>>,
    tracker_wrist: Vec<Option<[f64; 7]>>,
    fresh: Vec<bool>,
    targets: Vec<Vec<f64>>,
    wrist: Vec<[f64; 7]>,
    last: Option<StepInfo>,
}

/// The store a session records into, with the session's lock on it.
struct Store {
    path: PathBuf,
    dataset: Dataset,
    _lock: std::fs::File,
}

/// A live teleoperation session on one task (see the module documentation).
pub struct Session {
    env: Env,
    retargeter: VectorRetargeter,
    wrist_to_robot: Rotation,
    names: Vec<String>,
    commander: Commander,
    options: SessionOptions,
    origin: Option<Pose>,
    seed: u64,
    /// The sample last used, with its retargeted targets and calibrated wrist.
    held: Option<(Sample, Vec<f64>, Pose)>,
    /// Session time of the last usable sample.
    last_sample_at: Option<f64>,
    take: Option<Take>,
    store: Option<Store>,
    stored: usize,
    malformed: usize,
    last_malformed: Option<String>,
    paused: bool,
    last_info: Option<StepInfo>,
    steps_since_reset: usize,
    control_at: Option<std::time::Instant>,
    last_stored: Option<(usize, usize, bool)>,
}

impl Session {
    /// A session on `task` (a name or a task file), reset with `options.seed`. Opens the store
    /// (refusing one of another task or layout before anything is recorded) and takes its
    /// session lock.
    pub fn new(task: &str, mut options: SessionOptions) -> Result<Session, Error> {
        if !(options.scale.is_finite() && options.scale > 0.0) {
            return Err(Error::Invalid(format!(
                "the wrist translation scale must be positive, got {}",
                options.scale
            )));
        }
        if !(options.dropout.is_finite() && options.dropout > 0.0) {
            return Err(Error::Invalid(format!(
                "the dropout time must be positive seconds, got {}",
                options.dropout
            )));
        }
        let mut env = Env::new(task)?;
        // Teleoperated actions are stored as applied and replayed without noise.
        env.set_action_noise(0.0)?;
        env.reset(options.seed);
        let (mut hand, cfg) = hand_for(&env)?;
        let names: Vec<String> = hand.joints.iter().map(|j| j.name.clone()).collect();
        if let Some(t) = &cfg.target_joints {
            hand.freeze_except(t)
                .map_err(|e| Error::Invalid(e.to_string()))?;
        }
        let retargeter = VectorRetargeter::new(hand, cfg.vector.clone())
            .map_err(|e| Error::Invalid(e.to_string()))?;
        let commander = Commander::new(
            &env,
            &names,
            cfg.wrist_to_robot,
            true,
            &options.source,
            options.hold_base,
        )?;
        let store = match &options.out {
            None => None,
            Some(path) => {
                let writer = FrameWriter::new(&env, &options.cameras, options.size, options.reals)?;
                let dataset = open_for(path, &env, writer.schema(), options.zarr_format)?;
                // Takes are recorded in the store's own dtype.
                options.reals = reals_of(&dataset, options.reals);
                let lock = dexforge_datasets::lockfile::take(
                    &path.join(SESSION_LOCK),
                    std::time::Duration::ZERO,
                )
                .map_err(|e| {
                    let f = path.join(SESSION_LOCK);
                    Error::Invalid(match e {
                        dexforge_datasets::lockfile::LockError::Busy(who) => format!(
                            "{}: another teleoperation session records here ({who})",
                            path.display()
                        ),
                        dexforge_datasets::lockfile::LockError::Io(e) => {
                            format!("{}: {e}", f.display())
                        }
                    })
                })?;
                Some(Store {
                    path: path.clone(),
                    dataset,
                    _lock: lock,
                })
            }
        };
        Ok(Session {
            seed: options.seed,
            env,
            retargeter,
            wrist_to_robot: cfg.wrist_to_robot,
            names,
            commander,
            options,
            origin: None,
            held: None,
            last_sample_at: None,
            take: None,
            store,
            stored: 0,
            malformed: 0,
            last_malformed: None,
            paused: false,
            last_info: None,
            steps_since_reset: 0,
            control_at: None,
            last_stored: None,
        })
    }

    /// The environment (for rendering it, reading its state).
    pub fn env(&self) -> &Env {
        &self.env
    }

    /// The environment, mutably (rendering needs it); stepping it outside the session breaks
    /// a recording's replay.
    pub fn env_mut(&mut self) -> &mut Env {
        &mut self.env
    }

    /// The hand's joint names, in the order of the targets.
    pub fn joints(&self) -> &[String] {
        &self.names
    }

    /// The control period (s).
    pub fn dt(&self) -> f64 {
        self.env.dt()
    }

    /// The calibration in force.
    pub fn calibration(&self) -> Calibration {
        Calibration {
            origin: self.origin.as_ref().map(pose_row),
            scale: self.options.scale,
        }
    }

    /// The base's note (what it follows, with which joints).
    pub fn base_note(&self) -> &str {
        self.commander.note()
    }

    /// When the last step's control was written (the instant its action went to the
    /// environment), for latency measurements.
    pub fn control_at(&self) -> Option<std::time::Instant> {
        self.control_at
    }

    /// The episode last stored: its index in the store, its steps and success.
    pub fn last_stored(&self) -> Option<(usize, usize, bool)> {
        self.last_stored
    }

    /// Whether an episode is being recorded.
    pub fn recording(&self) -> bool {
        self.take.is_some()
    }

    /// Pauses or resumes the simulation.
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Whether the simulation is paused by the user.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Whether no usable sample has come for the dropout time at session time `now` (s).
    pub fn dropout(&self, now: f64) -> bool {
        self.last_sample_at
            .is_none_or(|t| now - t > self.options.dropout)
    }

    /// The session's state at session time `now` (s).
    pub fn status(&self, now: f64) -> Status {
        let info = self.last_info.as_ref();
        Status {
            seed: self.seed,
            steps: info.map_or(0, |i| i.steps),
            recording: self.take.as_ref().map(|t| t.targets.len()),
            stored: self.stored,
            dropout: self.dropout(now),
            paused: self.paused,
            conditions: info.map(|i| i.conditions.clone()).unwrap_or_default(),
            success: info.is_some_and(|i| i.success),
            malformed: self.malformed,
            last_malformed: self.last_malformed.clone(),
        }
    }

    /// Sets the wrist origin to the last sample's wrist: the glove's pose now maps to the
    /// hand's start pose. An error when no sample has come yet.
    pub fn set_origin(&mut self) -> Result<(), Error> {
        let (sample, _, _) = self.held.as_ref().ok_or_else(|| {
            Error::Invalid("no hand sample yet: the wrist origin is set from one".into())
        })?;
        let raw = self.raw_wrist(sample)?;
        self.origin = Some(raw);
        self.commander.set_origin(raw);
        // The held wrist is recalibrated too, so a dropout holds the new mapping.
        if let Some((s, t, _)) = self.held.take() {
            let w = self.calibrated(&raw);
            self.held = Some((s, t, w));
        }
        Ok(())
    }

    /// The raw wrist pose of a sample: the tracker's, or the keypoints' wrist frame.
    fn raw_wrist(&self, sample: &Sample) -> Result<Pose, Error> {
        match sample.wrist {
            Some(w) => Ok(w),
            None => dexforge_retarget::wrist::wrist_pose(&sample.keypoints)
                .map_err(|e| Error::Invalid(e.to_string())),
        }
    }

    /// The wrist pose `raw` with its translation from the origin scaled.
    fn calibrated(&self, raw: &Pose) -> Pose {
        match (&self.origin, self.options.scale) {
            (Some(o), s) if s != 1.0 => Pose {
                rot: raw.rot,
                pos: o.pos + (raw.pos - o.pos) * s,
            },
            _ => *raw,
        }
    }

    /// Retargets a sample: its joint targets and calibrated wrist pose.
    fn retarget(&mut self, sample: &Sample) -> Result<(Vec<f64>, Pose), String> {
        let f = &sample.keypoints;
        if let Some(k) = f.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(format!("keypoint {k} is not finite ({:?})", f[k]));
        }
        if let Some(w) = &sample.wrist {
            let bad = w.pos.iter().chain(w.rot.iter()).any(|v| !v.is_finite());
            if bad {
                return Err("the wrist pose is not finite".into());
            }
        }
        let w = dexforge_retarget::wrist::wrist_pose(f).map_err(|e| e.to_string())?;
        let seen = dexforge_retarget::wrist::to_robot_frame(f, &w, &self.wrist_to_robot);
        let (q, _) = self.retargeter.retarget(&seen).map_err(|e| e.to_string())?;
        let raw = sample.wrist.unwrap_or(w);
        if self.origin.is_none() {
            // The first sample is the origin until the calibration key sets another.
            self.origin = Some(raw);
            self.commander.set_origin(raw);
        }
        Ok((q, self.calibrated(&raw)))
    }

    /// One control step at session time `now` (s) with `sample`, the newest hand sample if a
    /// new one came since the last step. See the module documentation for dropouts. An
    /// unusable sample is counted and the last targets held.
    pub fn step(&mut self, sample: Option<Sample>, now: f64) -> Result<Stepped, Error> {
        let mut fresh = false;
        if let Some(s) = sample {
            match self.retarget(&s) {
                Ok((q, w)) => {
                    self.held = Some((s, q, w));
                    self.last_sample_at = Some(now);
                    fresh = true;
                }
                Err(m) => {
                    self.malformed += 1;
                    self.last_malformed = Some(m);
                }
            }
        }
        if self.paused {
            return Ok(Stepped::Paused);
        }
        let Some((s, q, w)) = self.held.clone() else {
            return Ok(Stepped::Waiting);
        };
        if self.take.is_some() && self.dropout(now) {
            return Ok(Stepped::DropoutPaused);
        }
        let action = self.commander.action(&self.env, &q, Some(&w));
        if let Some(t) = &mut self.take {
            t.writer.before_step(&mut self.env)?;
        }
        // The control is written at the start of the step.
        self.control_at = Some(std::time::Instant::now());
        let step = self.env.step(&action)?;
        self.commander.observe(&self.env, &action);
        self.steps_since_reset += 1;
        let ended = step.info.terminated || step.info.truncated;
        if let Some(t) = &mut self.take {
            t.writer.after_step(&self.env, &step.info)?;
            t.keypoints
                .push(s.keypoints.iter().flatten().copied().collect());
            t.tracker_wrist.push(s.wrist.as_ref().map(pose_row));
            t.fresh.push(fresh);
            t.targets.push(q);
            t.wrist.push(pose_row(&w));
            t.last = Some(step.info.clone());
        }
        self.last_info = Some(step.info);
        if ended && self.take.is_some() {
            // The episode is over (the horizon, or the task ended it): it is stored.
            self.stop()?;
        }
        Ok(Stepped::Stepped)
    }

    /// Starts recording an episode from the current state (its step counters restart here).
    pub fn start(&mut self) -> Result<(), Error> {
        if self.take.is_some() {
            return Err(Error::Invalid(
                "an episode is already being recorded".into(),
            ));
        }
        if self.store.is_none() {
            return Err(Error::Invalid(
                "no store to record into (give one with --out)".into(),
            ));
        }
        let state = self.env.get_state();
        self.env.set_state(&state)?;
        self.last_info = None;
        let writer = FrameWriter::new(
            &self.env,
            &self.options.cameras,
            self.options.size,
            self.options.reals,
        )?;
        self.take = Some(Take {
            writer,
            init_state: state,
            // The seed describes the episode only when it starts at the reset itself.
            seed: (self.steps_since_reset == 0).then_some(self.seed),
            keypoints: Vec::new(),
            tracker_wrist: Vec::new(),
            fresh: Vec::new(),
            targets: Vec::new(),
            wrist: Vec::new(),
            last: None,
        });
        Ok(())
    }

    /// Stops recording and stores the episode; returns its index in the store, or `None` when
    /// it had no step (nothing is stored then) or nothing was being recorded.
    pub fn stop(&mut self) -> Result<Option<usize>, Error> {
        let Some(take) = self.take.take() else {
            return Ok(None);
        };
        let Some(info) = take.last.clone() else {
            return Ok(None);
        };
        let store = self
            .store
            .as_mut()
            .ok_or_else(|| Error::Invalid("no store to record into".into()))?;
        let meta = EpisodeMeta {
            source: "teleop".into(),
            seed: take.seed,
            source_index: None,
            init_state: take.init_state,
            steps: info.steps,
            goal_steps: info.goal_steps,
            success: info.success,
            goal_steps_in_horizon: None,
            success_in_horizon: None,
        };
        commit(&mut store.dataset, &take.writer.into_episode(), &meta)?;
        let k = store.dataset.episodes() - 1;
        let extras = EpisodeExtras {
            episode: k,
            source: self.options.source.clone(),
            joints: self.names.clone(),
            calibration: Calibration {
                origin: self.origin.as_ref().map(pose_row),
                scale: self.options.scale,
            },
            keypoints: take.keypoints,
            tracker_wrist: take.tracker_wrist,
            fresh: take.fresh,
            targets: take.targets,
            wrist: take.wrist,
            final_state: self.env.get_state(),
            final_obs: self.env.observation().to_vec(),
        };
        let file = extras_file(&store.path, k);
        let io = |e: std::io::Error| Error::Invalid(format!("{}: {e}", file.display()));
        std::fs::create_dir_all(file.parent().unwrap_or(&store.path)).map_err(io)?;
        let text = serde_json::to_string(&extras).map_err(|e| Error::Invalid(e.to_string()))?;
        std::fs::write(&file, text).map_err(io)?;
        self.stored += 1;
        self.last_stored = Some((k, info.steps, info.success));
        Ok(Some(k))
    }

    /// Drops the episode being recorded, storing nothing; whether there was one.
    pub fn discard(&mut self) -> bool {
        self.take.take().is_some()
    }

    /// Resets with the next seed (an episode being recorded is stored first); returns the new
    /// seed. The calibration is kept.
    pub fn reset(&mut self) -> Result<u64, Error> {
        self.stop()?;
        self.seed += 1;
        self.env.reset(self.seed);
        self.steps_since_reset = 0;
        self.last_info = None;
        self.commander = Commander::new(
            &self.env,
            &self.names,
            self.wrist_to_robot,
            true,
            &self.options.source,
            self.options.hold_base,
        )?;
        if let Some(o) = self.origin {
            self.commander.set_origin(o);
        }
        Ok(self.seed)
    }
}
