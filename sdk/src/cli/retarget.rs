//! `dexforge retarget`: hand motion retargeted onto a robot hand, written as a joint
//! trajectory with its wrist poses and joint names beside it.

use clap::Args;
use std::path::{Path, PathBuf};

use super::live::LiveArgs;
use super::{CliError, s};

/// Arguments of `dexforge retarget`.
#[derive(Args)]
// The stream stands in for the file here, and the help says what that means for this command.
#[command(mut_arg("live", |a| a
    .help("Retarget Rokoko Studio's live stream received on this UDP port (Studio's default \
        is 14043; 0 picks a free port) instead of a file, until --seconds or --frames")
    .conflicts_with_all(["input", "mano"])))]
#[command(mut_arg("bind", |a| a
    .help("With --live: the address to listen on (this machine only by default; 0.0.0.0 takes \
        packets from every network the machine is on)")))]
pub struct RetargetArgs {
    /// The keypoint file (or --live PORT).
    #[arg(required_unless_present = "live")]
    pub input: Option<PathBuf>,
    /// The live stream instead of the file.
    #[command(flatten)]
    pub stream: LiveArgs,
    /// With --live: stop after this many seconds.
    #[arg(long, requires = "live")]
    pub seconds: Option<f64>,
    /// With --live: stop after this many frames are retargeted.
    #[arg(long, requires = "live")]
    pub frames: Option<usize>,
    /// The robot hand: `adroit` (the DAPG and tool tasks' Adroit hand), `orca` (the ORCA v1
    /// right hand of the digital twin's orca-* tasks), or a robot description: PATH.urdf or
    /// PATH.xml (MJCF).
    #[arg(long, default_value = "adroit")]
    pub hand: String,
    /// Retargeting config in dex-retargeting's YAML schema (default for adroit and orca: the
    /// shipped one, retarget/configs/adroit.yml or orca.yml; other hands need one).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output trajectory (.npy).
    #[arg(long)]
    pub out: PathBuf,
    /// The keypoints are in MANO joint order (reordered to OpenPose order on reading).
    #[arg(long)]
    pub mano: bool,
}

/// Retargets the input and writes the trajectory files.
pub fn run(args: RetargetArgs) -> Result<(), CliError> {
    let (hand, config, out) = (
        args.hand.as_str(),
        args.config.as_deref(),
        args.out.as_path(),
    );
    use dexforge::retarget::{keypoints, wrist};
    if out.extension().is_none_or(|e| e != "npy") {
        return Err(CliError::at(
            out.display(),
            "--out must name a .npy file (the trajectory is written as NumPy's .npy)",
        ));
    }
    let (kin, config) = dexforge::retarget::hand::load_hand(hand, config).map_err(s)?;
    let dof = kin.dof();
    let names: Vec<String> = kin.joints.iter().map(|j| j.name.clone()).collect();
    let seq = match (&args.input, args.stream.live) {
        (_, Some(port)) => retarget_live(&args, port, kin, &config)?,
        (Some(input), None) => retarget_file(input, kin, &config, args.mano)?,
        (None, None) => return Err("give a keypoint file or --live PORT".into()),
    };
    let frames = seq.q.len();
    let traj: Vec<f64> = seq.q.concat();
    // The three files appear together or not at all (a full disk leaves none of them).
    let failed = |e: dexforge::io::WriteError| CliError::at(e.path.display(), e.source);
    let mut written = dexforge::io::Output::new();
    written
        .stage(out, &keypoints::npy_f64(&traj, &[frames, dof]))
        .map_err(failed)?;
    let wrist_out = wrist_file(out);
    let wrists = keypoints::npy_f64(&wrist::pose_rows(&seq.wrists), &[frames, 7]);
    written.stage(&wrist_out, &wrists).map_err(failed)?;
    let joints_out = joints_file(out);
    let list = serde_json::to_string(&names).map_err(|e| CliError::at(joints_out.display(), e))?;
    written
        .stage(&joints_out, list.as_bytes())
        .map_err(failed)?;
    written.commit().map_err(failed)?;
    let mut times = seq.ms.clone();
    let (ms_mean, ms_p95) = mean_p95(&mut times);
    let loss_mean = seq.reports.iter().map(|r| r.loss).sum::<f64>() / frames as f64;
    let worst = seq
        .reports
        .iter()
        .flat_map(|r| r.vector_error_mm.iter().copied())
        .fold(0.0f64, f64::max);
    let limits: usize = seq.reports.iter().map(|r| r.at_limits.len()).sum();
    say!(
        "wrote {} ({} frames x {dof} joints: {})",
        out.display(),
        frames,
        names.join(",")
    );
    say!(
        "wrote {} (the trajectory's column names)",
        joints_out.display()
    );
    let (travel, turn) = seq.wrist_travel();
    say!(
        "wrote {} (wrist pose per frame: x, y, z, qw, qx, qy, qz in the input's frame; it moved up to {:.3} m and {:.1} deg from the first frame)",
        wrist_out.display(),
        travel,
        turn.to_degrees()
    );
    say!(
        "loss mean {:.3e}, max vector error {:.1} mm, joints at a limit {:.1} per frame, {:.3} ms per frame (p95 {:.3})",
        loss_mean,
        worst,
        limits as f64 / frames as f64,
        ms_mean,
        ms_p95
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

/// Reads a keypoint or glove file (a right hand; BVH in centimetres) and retargets it onto
/// `kin` with `config` (only its target joints move), through the wrist transform; `mano`:
/// the keypoints are in MANO order.
pub(crate) fn retarget_file(
    input: &Path,
    mut kin: dexforge::retarget::kinematics::Kinematics,
    config: &dexforge::retarget::config::Config,
    mano: bool,
) -> Result<dexforge::retarget::vector::Sequence, CliError> {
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
        .map_err(|e| CliError::at(input.display(), e))
}

/// Retargets the right hand of Rokoko Studio's live stream on `port`, frame by frame as
/// frames arrive (the same solver state a file's frames go through, so a stream retargets as
/// the recording of its packets does), until `--seconds` or `--frames`. Frames that cannot be
/// retargeted and packets that give no frame are counted and reported, not fatal.
fn retarget_live(
    args: &RetargetArgs,
    port: u16,
    mut kin: dexforge::retarget::kinematics::Kinematics,
    config: &dexforge::retarget::config::Config,
) -> Result<dexforge::retarget::vector::Sequence, CliError> {
    use dexforge::retarget::live::{ErrorRecord, Fault};
    use dexforge::retarget::vector::{Sequence, VectorRetargeter};
    use std::time::{Duration, Instant};
    // Up to a year: the end must be a representable instant.
    if let Some(t) = args
        .seconds
        .filter(|t| !(*t > 0.0 && *t <= 365.0 * 86400.0))
    {
        return Err(CliError::at(
            "--seconds",
            format!("{t} is not a duration from 0 to a year"),
        ));
    }
    if args.frames == Some(0) {
        return Err(CliError::at("--frames", "0: give at least one frame"));
    }
    if args.seconds.is_none() && args.frames.is_none() {
        return Err("--live needs --seconds S or --frames N to know when to stop".into());
    }
    if let Some(names) = &config.target_joints {
        kin.freeze_except(names).map_err(s)?;
    }
    let mut solver = VectorRetargeter::new(kin, config.vector.clone()).map_err(s)?;
    let (mut rx, addr) = args.stream.listen(port)?;
    say!("listening on {addr} for Rokoko Studio's stream (right hand)");
    let end = args
        .seconds
        .map(|t| Instant::now() + Duration::from_secs_f64(t));
    let enough = |seq: &Sequence| args.frames.is_some_and(|n| seq.q.len() >= n);
    let mut seq = Sequence {
        q: Vec::new(),
        wrists: Vec::new(),
        reports: Vec::new(),
        ms: Vec::new(),
    };
    let mut refused = ErrorRecord::default();
    let mut received = 0;
    while !enough(&seq) {
        let left = end.map_or(Duration::from_millis(100), |t| {
            t.saturating_duration_since(Instant::now())
        });
        if left.is_zero() {
            break;
        }
        rx.poll(left.min(Duration::from_millis(100)));
        for f in rx.drain() {
            if enough(&seq) {
                break;
            }
            match solver.retarget_sequence(std::slice::from_ref(&f), &config.wrist_to_robot) {
                Ok(one) => {
                    seq.q.extend(one.q);
                    seq.wrists.extend(one.wrists);
                    seq.reports.extend(one.reports);
                    seq.ms.extend(one.ms);
                }
                Err(e) => refused.add(Fault::Frame, &format!("frame {received}: {}", e.message)),
            }
            received += 1;
        }
    }
    say!(
        "received {} packets: {received} frames, {} retargeted, {} dropped; bad packets: {}; frames not retargeted: {}",
        rx.packets(),
        seq.q.len(),
        rx.dropped(),
        rx.errors().summary(),
        refused.summary()
    );
    if seq.q.is_empty() {
        return Err(CliError::at(addr, "no frame could be retargeted"));
    }
    Ok(seq)
}

/// Where `dexforge retarget` writes the wrist poses of trajectory `out`: `NAME.wrist.npy`
/// next to `NAME.npy`.
pub(crate) fn wrist_file(out: &Path) -> PathBuf {
    out.with_extension("wrist.npy")
}

/// Where `dexforge retarget` writes the joint names of trajectory `out` (a JSON list, one
/// name per column): `NAME.joints.json` next to `NAME.npy`.
pub(crate) fn joints_file(out: &Path) -> PathBuf {
    out.with_extension("joints.json")
}

/// The joint names written beside trajectory `traj`, or `None` when there is no such file.
pub(crate) fn read_joints(traj: &Path) -> Result<Option<Vec<String>>, CliError> {
    let file = joints_file(traj);
    let text = match dexforge::io::read_to_string(&file, dexforge::io::METADATA) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(CliError::at(file.display(), e)),
    };
    serde_json::from_str(&text).map(Some).map_err(|e| {
        CliError::at(
            file.display(),
            format!("expected a JSON list of joint names: {e}"),
        )
    })
}
