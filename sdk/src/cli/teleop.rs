//! `dexforge teleop`: live teleoperation of a task with a glove (Rokoko Studio's live stream,
//! or a recording played as if live), recording demonstrations into a store; see
//! [`dexforge::demos::teleop`] for what a step does and what is stored.

use clap::Args;
use dexforge::demos::teleop::{Sample, Session, SessionOptions, Stepped};
use dexforge::retarget::keypoints::Frame;
use dexforge::viewer::{Control, Viewer, ViewerOptions};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::live::LiveArgs;
use super::render::{QualityArg, parse_size};
use super::{CliError, s};

/// Arguments of `dexforge teleop`.
#[derive(Args)]
// The glove is the live stream or a replayed recording: one of them, never both.
#[command(mut_arg("live", |a| a.required_unless_present("replay").conflicts_with("replay")))]
pub struct TeleopArgs {
    /// Task name, or a task file (.toml).
    pub task: String,
    /// The glove's live stream.
    #[command(flatten)]
    pub stream: LiveArgs,
    /// A recording played as if it were live, at its own frame rate: Rokoko Studio JSON, BVH
    /// or a keypoint file (whatever `dexforge record` reads).
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
    /// With --replay: the recording's frame rate, for files that declare none (keypoint
    /// files; default 30) or to override the declared one.
    #[arg(long, requires = "replay")]
    pub fps: Option<f64>,
    /// With --replay: start the recording again when it ends.
    #[arg(long = "loop", requires = "replay")]
    pub looped: bool,
    /// The store episodes are appended to (created when missing).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of the first reset; each reset (R) takes the next one.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Cameras whose frames are recorded with each step, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// Their image size (square), pixels.
    #[arg(long, default_value_t = 84)]
    pub size: usize,
    /// Wrist translation scale (stored with the episodes).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Keep the base (the twin: the end effector) at its reset pose.
    #[arg(long)]
    pub hold_base: bool,
    /// Seconds without a frame after which the glove counts as gone.
    #[arg(long, default_value_t = 0.25)]
    pub dropout: f64,
    /// Start recording at the first frame, without a key; the episode is stored when the
    /// recording being replayed ends, at the task's horizon, or at --seconds.
    #[arg(long)]
    pub record: bool,
    /// No window. With --replay the simulation's clock times the recording's frames and the
    /// session runs as fast as it can (deterministic; add --realtime to keep to the clock).
    #[arg(long)]
    pub headless: bool,
    /// With --headless --replay: keep to real time.
    #[arg(long, requires = "headless")]
    pub realtime: bool,
    /// Stop after this many seconds of session time.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Window size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    pub window: (usize, usize),
    /// Camera shown first: one of the task's or `free`.
    #[arg(long)]
    pub camera: Option<String>,
    /// Rendering quality preset of the window.
    #[arg(long, value_enum, default_value_t = QualityArg::Fast)]
    pub quality: QualityArg,
    /// Frames the window shows per second at most (the simulation keeps its control rate).
    #[arg(long, default_value_t = 30.0)]
    pub view_fps: f64,
    /// Write the last frame shown, as PNG, when the session ends.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    #[command(flatten)]
    pub store: super::dataset::StoreArgs,
}

/// A glove frame as it arrived: its keypoints and when.
struct Arrival {
    keypoints: Frame,
    at: Instant,
}

/// Where the frames come from.
trait Source {
    /// The newest frame not yet taken at session time `now` (s), if one came.
    fn newest(&mut self, now: f64) -> Option<Arrival>;
    /// Whether no frame will come any more.
    fn ended(&self, now: f64) -> bool;
    /// Frames received, frames passed over for a newer one, packets that gave no frame.
    fn counts(&self) -> (usize, usize, usize);
    /// The last bad packet, if any.
    fn last_error(&self) -> Option<String>;
    /// The session's clock starts at `at` (a replay's frame i comes at `at` + i / fps).
    fn clock_starts(&mut self, _at: Instant) {}
}

/// A recording played at its own frame rate: frame i comes at i / fps.
struct ReplaySource {
    frames: Vec<Frame>,
    fps: f64,
    looped: bool,
    start: Instant,
    taken: Option<usize>,
    skipped: usize,
}

impl Source for ReplaySource {
    fn newest(&mut self, now: f64) -> Option<Arrival> {
        // A hair of slack so that frame i is due at exactly i / fps on the simulation clock.
        let due = (now * self.fps + 1e-9).floor() as usize;
        let n = self.frames.len();
        if !self.looped && due >= n {
            return None;
        }
        if self.taken.is_some_and(|t| t >= due) {
            return None;
        }
        self.skipped += due - self.taken.map_or(0, |t| t + 1);
        self.taken = Some(due);
        Some(Arrival {
            keypoints: self.frames[due % n],
            at: self.start + Duration::from_secs_f64(due as f64 / self.fps),
        })
    }

    fn ended(&self, now: f64) -> bool {
        !self.looped && now * self.fps >= self.frames.len() as f64
    }

    fn counts(&self) -> (usize, usize, usize) {
        let got = self.taken.map_or(0, |t| t + 1);
        (got, self.skipped, 0)
    }

    fn last_error(&self) -> Option<String> {
        None
    }

    fn clock_starts(&mut self, at: Instant) {
        self.start = at;
    }
}

/// What the receiving thread shares with the loop.
#[derive(Default)]
struct LiveState {
    newest: Option<Arrival>,
    received: usize,
    skipped: usize,
    bad: usize,
    last_error: Option<String>,
}

/// Rokoko Studio's live stream, read on a thread of its own: the loop takes the newest frame.
struct LiveSource {
    state: Arc<Mutex<LiveState>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LiveSource {
    fn start(mut rx: dexforge::retarget::live::RokokoReceiver) -> LiveSource {
        let state = Arc::new(Mutex::new(LiveState::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (st, halt) = (state.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            while !halt.load(Ordering::Acquire) {
                rx.poll(Duration::from_millis(20));
                let frames = rx.drain();
                let at = Instant::now();
                let Ok(mut s) = st.lock() else { return };
                s.bad = rx.errors().total();
                s.last_error = rx.errors().last().last().map(str::to_string);
                if let Some(last) = frames.last() {
                    s.received += frames.len();
                    s.skipped += frames.len() - 1 + usize::from(s.newest.is_some());
                    s.newest = Some(Arrival {
                        keypoints: *last,
                        at,
                    });
                }
            }
        });
        LiveSource {
            state,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for LiveSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Source for LiveSource {
    fn newest(&mut self, _: f64) -> Option<Arrival> {
        self.state.lock().ok()?.newest.take()
    }

    fn ended(&self, _: f64) -> bool {
        false
    }

    fn counts(&self) -> (usize, usize, usize) {
        self.state
            .lock()
            .map(|s| (s.received, s.skipped, s.bad))
            .unwrap_or_default()
    }

    fn last_error(&self) -> Option<String> {
        self.state.lock().ok()?.last_error.clone()
    }
}

/// The p-th percentile (0-100) of `v` (sorted here), or 0 for none.
fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let i = ((p / 100.0) * (v.len() - 1) as f64).round() as usize;
    v[i.min(v.len() - 1)]
}

/// The status lines of the window.
fn status_lines(session: &Session, now: f64, rate: f64, latency_ms: Option<f64>) -> Vec<String> {
    let st = session.status(now);
    let state = match (st.paused, st.dropout, st.recording) {
        (true, _, _) => "PAUSED".to_string(),
        (_, true, Some(n)) => format!("REC {n} steps - no glove: waiting"),
        (_, true, None) => "no glove: holding the last targets".to_string(),
        (_, false, Some(n)) => format!("REC {n} steps"),
        (_, false, None) => "ready (S records)".to_string(),
    };
    let conditions: Vec<String> = st
        .conditions
        .iter()
        .map(|c| format!("{} {}", c.name, if c.holds { "yes" } else { "no" }))
        .collect();
    vec![
        format!(
            "{state} | seed {} step {} | stored {}",
            st.seed, st.steps, st.stored
        ),
        format!(
            "{} | success {} | {rate:.0} Hz | latency {} | malformed {}",
            if conditions.is_empty() {
                "no conditions yet".to_string()
            } else {
                conditions.join(", ")
            },
            if st.success { "yes" } else { "no" },
            latency_ms.map_or("-".to_string(), |l| format!("{l:.1} ms")),
            st.malformed
        ),
    ]
}

/// Runs the session until the source ends (a replay without --loop), --seconds pass or the
/// window closes.
pub fn run(args: TeleopArgs) -> Result<(), CliError> {
    let task = super::task::resolve(&args.task)?;
    if let Some(t) = args
        .seconds
        .filter(|t| !(*t > 0.0 && *t <= 365.0 * 86400.0))
    {
        return Err(CliError::at(
            "--seconds",
            format!("{t} is not a duration from 0 to a year"),
        ));
    }
    if !(args.view_fps.is_finite() && args.view_fps > 0.0) {
        return Err(CliError::at(
            "--view-fps",
            format!("must be positive, got {}", args.view_fps),
        ));
    }
    if args.record && args.out.is_none() {
        return Err(CliError::at(
            "--record",
            "needs a store to record into: --out STORE",
        ));
    }
    if args.headless && args.stream.live.is_some() && args.seconds.is_none() && !args.record {
        return Err(
            "--headless --live needs --seconds S (or --record) to know when to stop".into(),
        );
    }
    let start = Instant::now();
    let (mut source, what): (Box<dyn Source>, String) = match (&args.replay, args.stream.live) {
        (Some(file), _) => {
            use dexforge::retarget::glove;
            let frames = glove::read_any(file, glove::Side::Right, 0.01)
                .map_err(|e| CliError::at(file.display(), e))?;
            let declared = glove::frame_rate(file).map_err(s)?;
            let fps = match args.fps.or(declared) {
                Some(f) if f.is_finite() && f > 0.0 => f,
                Some(f) => return Err(CliError::at("--fps", format!("must be positive, got {f}"))),
                None => 30.0,
            };
            let n = frames.len();
            note!(
                "{}: {n} frames at {fps} fps, played as live",
                file.display()
            );
            let src = ReplaySource {
                frames,
                fps,
                looped: args.looped,
                start,
                taken: None,
                skipped: 0,
            };
            (Box::new(src), format!("replay {}", file.display()))
        }
        (None, Some(port)) => {
            let (rx, addr) = args.stream.listen(port)?;
            note!("listening on {addr} for Rokoko Studio's stream (right hand)");
            (Box::new(LiveSource::start(rx)), format!("live {addr}"))
        }
        (None, None) => return Err("give --live PORT or --replay FILE".into()),
    };
    let mut session = Session::new(
        &task,
        SessionOptions {
            out: args.out.clone(),
            seed: args.seed,
            cameras: args.cameras.clone(),
            size: args.size,
            scale: args.scale,
            hold_base: args.hold_base,
            dropout: args.dropout,
            source: what,
            reals: args.store.dtype,
            zarr_format: args.store.zarr_format,
        },
    )
    .map_err(s)?;
    let mut viewer = match args.headless {
        true => None,
        false => Some(
            Viewer::open(
                session.env(),
                &ViewerOptions {
                    width: args.window.0,
                    height: args.window.1,
                    camera: args.camera.clone(),
                    quality: match args.quality {
                        QualityArg::Fast => dexforge::envs::Quality::Fast,
                        QualityArg::Reference => dexforge::envs::Quality::Reference,
                    },
                    // The loop keeps the time.
                    fps: 0,
                },
            )
            .map_err(s)?,
        ),
    };
    // The simulation's clock times a headless replay; real time everything else.
    let virtual_clock = args.headless && args.replay.is_some() && !args.realtime;
    let dt = session.dt();
    let mut frame = None;
    if let Some(v) = &mut viewer {
        v.set_status(status_lines(&session, 0.0, 0.0, None));
        frame = Some(v.show(session.env_mut()).map_err(s)?);
        note!(
            "{task}: S start/stop recording, D discard, R reset (next seed), space pause, O set \
             the wrist origin, C camera, Esc/Q quit"
        );
    }
    let (mut latencies, mut lateness, mut periods) = (Vec::new(), Vec::new(), Vec::new());
    let mut episodes = Vec::new();
    let mut last_render = Instant::now();
    let mut last_tick: Option<Instant> = None;
    let mut started = false;
    let mut steps = 0usize;
    let clock = Instant::now();
    source.clock_starts(clock);
    let mut k = 0u64;
    let say_stored = |session: &Session, episodes: &mut Vec<usize>| {
        if let Some((k, n, success)) = session.last_stored() {
            note!("stored episode {k} ({n} steps, success {success})");
            episodes.push(k);
        }
    };
    loop {
        let due = Duration::from_secs_f64(k as f64 * dt);
        if !virtual_clock {
            let elapsed = clock.elapsed();
            if due > elapsed {
                std::thread::sleep(due - elapsed);
            }
            let tick = Instant::now();
            lateness.push(1e3 * (tick.duration_since(clock).as_secs_f64() - due.as_secs_f64()));
            if let Some(t) = last_tick {
                periods.push(1e3 * tick.duration_since(t).as_secs_f64());
            }
            last_tick = Some(tick);
        }
        let now = if virtual_clock {
            due.as_secs_f64()
        } else {
            clock.elapsed().as_secs_f64()
        };
        if args.seconds.is_some_and(|t| now >= t) || source.ended(now) {
            break;
        }
        let arrival = source.newest(now);
        if args.record && !started && arrival.is_some() {
            session.start().map_err(s)?;
            started = true;
        }
        let arrived = arrival.as_ref().map(|a| a.at);
        let sample = arrival.map(|a| Sample {
            keypoints: a.keypoints,
            wrist: None,
        });
        let was_recording = session.recording();
        let stepped = session.step(sample, now).map_err(s)?;
        if stepped == Stepped::Stepped {
            steps += 1;
            if let (Some(a), Some(c), false) = (arrived, session.control_at(), virtual_clock) {
                latencies.push(1e3 * c.saturating_duration_since(a).as_secs_f64());
            }
        }
        if was_recording && !session.recording() {
            // The task's horizon (or its end) stored the episode.
            say_stored(&session, &mut episodes);
            if args.record {
                break;
            }
        }
        k += 1;
        let Some(v) = &mut viewer else { continue };
        if !v.is_open() {
            break;
        }
        if last_render.elapsed().as_secs_f64() < 1.0 / args.view_fps {
            continue;
        }
        last_render = Instant::now();
        for &control in v.controls().to_vec().iter() {
            match control {
                Control::Pause => {
                    let p = !session.paused();
                    session.set_paused(p);
                    note!("{}", if p { "paused" } else { "running" });
                }
                Control::Reset => {
                    let k = session.reset().map_err(s)?;
                    note!("reset with seed {k}");
                }
                Control::Record if session.recording() => match session.stop().map_err(s)? {
                    Some(_) => say_stored(&session, &mut episodes),
                    None => note!("stopped; no step recorded, nothing stored"),
                },
                Control::Record => match session.start() {
                    Ok(()) => note!("recording"),
                    Err(e) => note!("cannot record: {e}"),
                },
                Control::Discard => {
                    note!(
                        "{}",
                        if session.discard() {
                            "discarded"
                        } else {
                            "nothing to discard"
                        }
                    );
                }
                Control::Origin => match session.set_origin() {
                    Ok(()) => note!("wrist origin set"),
                    Err(e) => note!("{e}"),
                },
                Control::Step | Control::ZeroActions | Control::RandomActions => {}
            }
        }
        let rate = if periods.len() > 10 {
            let recent = &periods[periods.len() - 10..];
            1e3 / (recent.iter().sum::<f64>() / recent.len() as f64)
        } else {
            0.0
        };
        v.set_status(status_lines(&session, now, rate, latencies.last().copied()));
        frame = Some(v.show(session.env_mut()).map_err(s)?);
    }
    if session.stop().map_err(s)?.is_some() {
        say_stored(&session, &mut episodes);
    }
    if let (Some(path), Some(f)) = (&args.screenshot, &frame) {
        f.save_png(path).map_err(s)?;
    }
    let (received, skipped, bad) = source.counts();
    let wall = clock.elapsed().as_secs_f64();
    let st = session.status(0.0);
    let summary = serde_json::json!({
        "task": task,
        "steps": steps,
        "seconds": wall,
        "control_rate_hz": if wall > 0.0 && !virtual_clock { steps as f64 / wall } else { 1.0 / dt },
        "latency_ms": {
            "frames": latencies.len(),
            "p50": percentile(&mut latencies, 50.0),
            "p99": percentile(&mut latencies, 99.0),
            "max": latencies.last().copied().unwrap_or(0.0),
        },
        "jitter_ms": {
            "lateness_p50": percentile(&mut lateness, 50.0),
            "lateness_p99": percentile(&mut lateness, 99.0),
            "period_p50": percentile(&mut periods, 50.0),
            "period_p99": percentile(&mut periods, 99.0),
        },
        "frames": {"received": received, "skipped": skipped, "bad_packets": bad},
        "malformed": st.malformed,
        "last_error": source.last_error().or(st.last_malformed),
        "episodes": episodes,
        "calibration": session.calibration(),
        "base": session.base_note(),
    });
    say!("{summary}");
    Ok(())
}
