//! Glove recordings as 21-keypoint sequences: Rokoko Studio JSON (v3, and v2 where it
//! differs) and BVH with finger joints (as Studio exports it).
//!
//! Frames and units: Rokoko and BVH use y up; both readers convert to dexforge's z-up,
//! right-handed frame by `(x, y, z) -> (x, z, y)` (Rokoko's frame is left-handed with z
//! forward, so swapping y and z gives a right-handed one). Positions are metres; BVH offsets are
//! multiplied by `scale` (Studio's BVH is in centimetres: scale 0.01). A hand whose wrist to
//! middle-finger base distance is not between 3 and 20 cm is refused as having the wrong units.
//!
//! Keypoints from bones: per finger, the proximal, medial and distal bone origins give the
//! base, middle and end joints (for the thumb: CMC, MCP, IP); the tip is the distal bone's end
//! (BVH `End Site`), or, for Rokoko JSON, which has no tip, the distal origin plus
//! [`TIP_EXTENSION`] times the medial-to-distal bone.
//!
//! The wrist: keypoint 0 is the hand bone (`leftHand`/`rightHand`), in world coordinates. In
//! Rokoko data it is where Studio puts the hand, from the Coil Pro tracker when one is worn; in
//! BVH it is the hand joint after the root's motion and every parent's channels. Together with
//! the finger bases it gives the wrist pose that [`crate::wrist`] turns into the robot's frame
//! and base motion.

use crate::keypoints::Frame;
use crate::kinematics::Pose;
use dexforge_mjcf::math::{Mat3, rot_axis};
use std::collections::HashMap;
use std::path::Path;

/// Fraction of the medial-to-distal bone that extends the distal joint to the fingertip.
pub const TIP_EXTENSION: f64 = 0.8;

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The left hand (`left...` bones).
    Left,
    /// The right hand (`right...` bones).
    Right,
}

impl Side {
    fn prefix(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Little"];
const SEGMENTS: [&str; 3] = ["Proximal", "Medial", "Distal"];

/// Why a glove file could not be read.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct GloveError {
    /// The file.
    pub file: String,
    /// What is wrong, with frame and bone where it applies.
    pub message: String,
}

fn yup_to_zup(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], p[1]]
}

/// Builds 21 keypoints from named bone positions; `tips` gives fingertip positions when known.
fn keypoints_from_bones(
    bone: &dyn Fn(&str) -> Option<[f64; 3]>,
    tip: &dyn Fn(&str) -> Option<[f64; 3]>,
    side: Side,
) -> Result<Frame, PacketError> {
    let s = side.prefix();
    let get = |name: String| bone(&name).ok_or(PacketError::MissingBone(name));
    let mut f = [[0.0; 3]; 21];
    f[0] = get(format!("{s}Hand"))?;
    for (i, finger) in FINGERS.iter().enumerate() {
        let joints: Vec<[f64; 3]> = SEGMENTS
            .iter()
            .map(|seg| get(format!("{s}{finger}{seg}")))
            .collect::<Result<_, _>>()?;
        for (k, p) in joints.iter().enumerate() {
            f[1 + 4 * i + k] = *p;
        }
        let distal = format!("{s}{finger}Distal");
        f[4 + 4 * i] = match tip(&distal) {
            Some(t) => t,
            None => std::array::from_fn(|c| {
                joints[2][c] + TIP_EXTENSION * (joints[2][c] - joints[1][c])
            }),
        };
    }
    Ok(f)
}

/// Refuses sequences whose hand size says the units are not metres.
/// Positions must be finite too: a huge offset or position overflows on its way through the
/// bone chain.
pub fn check_units(file: &str, frames: &[Frame]) -> Result<(), GloveError> {
    for (t, f) in frames.iter().enumerate() {
        if let Some(k) = f.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(GloveError {
                file: file.into(),
                message: format!("frame {t}, keypoint {k}: position {:?} is not finite", f[k]),
            });
        }
    }
    let mut d: Vec<f64> = frames
        .iter()
        .map(|f| dexforge_mjcf::math::dist(f[9], f[0]))
        .collect();
    d.sort_by(f64::total_cmp);
    let median = d.get(d.len() / 2).copied().unwrap_or(0.0);
    if !(0.03..=0.2).contains(&median) {
        return Err(GloveError {
            file: file.into(),
            message: format!(
                "wrist to middle-finger base is {median:.4} (median over frames); a human hand measures 0.03-0.2 m, so the units are wrong (BVH in centimetres needs scale 0.01)"
            ),
        });
    }
    Ok(())
}

/// A recording's text, read within the keypoint files' size limit, and the file's name as its
/// errors give it.
fn read_recording(path: &Path) -> Result<(String, String), GloveError> {
    let file = path.display().to_string();
    match dexforge_io::read_to_string(path, dexforge_io::KEYPOINTS) {
        Ok(text) => Ok((file, text)),
        Err(e) => Err(GloveError {
            message: e.to_string(),
            file,
        }),
    }
}

/// Makes the errors of one file's reader: each names the file.
fn error_in(file: &str) -> impl Fn(String) -> GloveError + '_ {
    move |message| GloveError {
        file: file.to_string(),
        message,
    }
}

/// Reads a Rokoko Studio JSON recording: one packet, an array of packets, or one packet per
/// line. Takes the first actor (or the one named `actor`) and the given hand.
pub fn read_rokoko(path: &Path, side: Side, actor: Option<&str>) -> Result<Vec<Frame>, GloveError> {
    let (file, text) = read_recording(path)?;
    let err = error_in(&file);
    let packets: Vec<serde_json::Value> = match serde_json::from_str::<serde_json::Value>(&text) {
        Ok(serde_json::Value::Array(a)) => a,
        Ok(v) => vec![v],
        Err(_) => text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .enumerate()
            .map(|(i, l)| serde_json::from_str(l).map_err(|e| err(format!("line {}: {e}", i + 1))))
            .collect::<Result<_, _>>()?,
    };
    let frames = packets
        .iter()
        .enumerate()
        .map(|(t, p)| rokoko_frame(p, side, actor).map_err(|m| err(format!("frame {t}: {m}"))))
        .collect::<Result<Vec<_>, _>>()?;
    if frames.is_empty() {
        return Err(err("no frames".into()));
    }
    check_units(&file, &frames)?;
    Ok(frames)
}

/// Why one glove frame (a Rokoko packet, or a BVH frame's bones) gives no keypoints.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PacketError {
    /// The packet lists no actor.
    #[error("no actors")]
    NoActors,
    /// No actor has the name asked for.
    #[error("no actor named '{0}'")]
    NoSuchActor(String),
    /// The actor wears the other hand's glove only.
    #[error("the actor wears only a {} glove; this is a {}-hand retargeting", other(*.0), side_word(*.0))]
    OtherGlove(Side),
    /// A bone the keypoints are made from is missing (or not finite).
    #[error("bone '{0}' missing")]
    MissingBone(String),
}

fn side_word(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

fn other(s: Side) -> &'static str {
    match s {
        Side::Left => "right",
        Side::Right => "left",
    }
}

/// Decodes one Rokoko packet (v3: `scene.actors[].body.<bone>`; v2: `actors[].<bone>`).
pub fn rokoko_frame(
    p: &serde_json::Value,
    side: Side,
    actor: Option<&str>,
) -> Result<Frame, PacketError> {
    let version = p.get("version").and_then(|v| v.as_i64()).unwrap_or(3);
    let actors = if version >= 3 {
        &p["scene"]["actors"]
    } else {
        &p["actors"]
    };
    let actors = actors.as_array().ok_or(PacketError::NoActors)?;
    let a = match actor {
        Some(n) => actors
            .iter()
            .find(|a| a["name"] == n)
            .ok_or_else(|| PacketError::NoSuchActor(n.to_string()))?,
        None => actors.first().ok_or(PacketError::NoActors)?,
    };
    let meta = &a["meta"];
    let (has_left, has_right) = (
        meta["hasLeftGlove"].as_bool(),
        meta["hasRightGlove"].as_bool(),
    );
    match (side, has_left, has_right) {
        (Side::Right, Some(true), Some(false)) => return Err(PacketError::OtherGlove(side)),
        (Side::Left, Some(false), Some(true)) => return Err(PacketError::OtherGlove(side)),
        _ => {}
    }
    let bones = if version >= 3 { &a["body"] } else { a };
    let bone = |name: &str| -> Option<[f64; 3]> {
        let b = bones.get(name)?.get("position")?;
        let v = [b["x"].as_f64()?, b["y"].as_f64()?, b["z"].as_f64()?];
        v.iter().all(|x| x.is_finite()).then_some(yup_to_zup(v))
    };
    keypoints_from_bones(&bone, &|_| None, side)
}

/// The Rokoko Studio packet (`version` 3 or 2) of one actor named `hand` whose `side` hand
/// bones sit at the keypoints of `f` (the tips are not bones: [`rokoko_frame`] puts them
/// past the distal bones again). Replays keypoints as Studio's stream would send them.
pub fn rokoko_packet(f: &Frame, side: Side, version: u8, timestamp: f64) -> serde_json::Value {
    let s = side.prefix();
    let bone = |p: [f64; 3]| {
        let [x, y, z] = yup_to_zup(p);
        serde_json::json!({"position": {"x": x, "y": y, "z": z}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}})
    };
    let mut bones = serde_json::Map::new();
    bones.insert(format!("{s}Hand"), bone(f[0]));
    for (i, finger) in FINGERS.iter().enumerate() {
        for (k, seg) in SEGMENTS.iter().enumerate() {
            bones.insert(format!("{s}{finger}{seg}"), bone(f[1 + 4 * i + k]));
        }
    }
    let meta = serde_json::json!({
        "hasGloves": true,
        "hasLeftGlove": side == Side::Left,
        "hasRightGlove": side == Side::Right,
        "hasBody": false,
        "hasFace": false,
    });
    if version >= 3 {
        let actor = serde_json::json!({"name": "hand", "meta": meta, "body": bones});
        serde_json::json!({"version": 3, "fps": 30, "scene": {"timestamp": timestamp, "actors": [actor], "props": []}})
    } else {
        bones.insert("name".into(), "hand".into());
        bones.insert("meta".into(), meta);
        serde_json::json!({"version": 2, "fps": 30, "timestamp": timestamp, "actors": [bones], "props": [], "trackers": []})
    }
}

struct BvhJoint {
    name: String,
    parent: Option<usize>,
    offset: [f64; 3],
    channels: Vec<String>,
    end: Option<[f64; 3]>,
}

/// The most channels one BVH joint can have.
const MAX_CHANNELS: usize = 6;

/// Reads a BVH file (positions of every joint by forward kinematics, offsets times `scale`)
/// and builds the given hand's keypoints from bones named like Rokoko's (`RightHand`,
/// `RightIndexProximal`, ...; the case of the first letter is ignored).
pub fn read_bvh(path: &Path, side: Side, scale: f64) -> Result<Vec<Frame>, GloveError> {
    let (file, text) = read_recording(path)?;
    let err = error_in(&file);
    let mut tokens = text.split_whitespace().peekable();
    let mut joints: Vec<BvhJoint> = Vec::new();
    let mut stack: Vec<Option<usize>> = Vec::new();
    let num = |t: Option<&str>, what: &str| -> Result<f64, GloveError> {
        t.and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| err(format!("expected a number for {what}")))
    };
    // Counts are whole numbers as written ("3.9", "-1" and "1e19" are refused, not rounded).
    let count = |t: Option<&str>, what: &str| -> Result<usize, GloveError> {
        let t = t.unwrap_or("");
        t.parse::<usize>()
            .map_err(|_| err(format!("{what} '{t}' is not a whole number")))
    };
    if tokens.next() != Some("HIERARCHY") {
        return Err(err("not a BVH file (no HIERARCHY)".into()));
    }
    let mut in_end = false;
    loop {
        let Some(t) = tokens.next() else {
            return Err(err("file ends inside the hierarchy".into()));
        };
        match t {
            "ROOT" | "JOINT" => {
                let name = tokens
                    .next()
                    .ok_or_else(|| err("joint without a name".into()))?
                    .to_string();
                let parent = stack.last().copied().flatten();
                joints.push(BvhJoint {
                    name,
                    parent,
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    end: None,
                });
                stack.push(Some(joints.len() - 1));
            }
            "End" => {
                tokens.next(); // "Site"
                in_end = true;
                stack.push(None);
            }
            "{" => {}
            "}" => {
                stack.pop();
                in_end = false;
            }
            "OFFSET" => {
                let o = [
                    num(tokens.next(), "OFFSET")?,
                    num(tokens.next(), "OFFSET")?,
                    num(tokens.next(), "OFFSET")?,
                ]
                .map(|x| x * scale);
                if in_end {
                    let owner = stack
                        .iter()
                        .rev()
                        .flatten()
                        .next()
                        .copied()
                        .ok_or_else(|| err("End Site outside a joint".into()))?;
                    joints[owner].end = Some(o);
                } else if let Some(j) = joints.last_mut() {
                    j.offset = o;
                }
            }
            "CHANNELS" => {
                let n = count(tokens.next(), "CHANNELS")?;
                if n > MAX_CHANNELS {
                    return Err(err(format!(
                        "CHANNELS {n}: a joint has at most {MAX_CHANNELS} (3 positions, 3 rotations)"
                    )));
                }
                let chans: Vec<String> = (0..n)
                    .map_while(|_| tokens.next().map(str::to_string))
                    .collect();
                if chans.len() < n {
                    return Err(err(format!(
                        "CHANNELS {n}: the file ends after {}",
                        chans.len()
                    )));
                }
                joints
                    .last_mut()
                    .ok_or_else(|| err("CHANNELS before any joint".into()))?
                    .channels = chans;
            }
            "MOTION" => break,
            other => return Err(err(format!("unexpected '{other}' in the hierarchy"))),
        }
    }
    if tokens.next() != Some("Frames:") {
        return Err(err("MOTION without 'Frames:'".into()));
    }
    let nframes = count(tokens.next(), "Frames")?;
    let _ = (tokens.next(), tokens.next()); // "Frame Time:"
    tokens.next(); // frame time value
    let nchan: usize = joints.iter().map(|j| j.channels.len()).sum();
    if nchan == 0 {
        return Err(err(
            "the hierarchy has no CHANNELS: no motion to read".into()
        ));
    }
    // The values are counted before anything is sized by the header's frame count.
    let values: Vec<&str> = tokens.collect();
    let held = values.len() / nchan;
    if held != nframes || values.len() % nchan != 0 {
        let why = if values.len() < nframes.saturating_mul(nchan) {
            "truncated?"
        } else {
            "the header's frame count is wrong"
        };
        return Err(err(format!(
            "'Frames: {nframes}' of {nchan} channels each, but the motion holds {} values ({held} whole frames; {why})",
            values.len(),
        )));
    }
    let lookup: HashMap<String, usize> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.to_ascii_lowercase(), i))
        .collect();
    let mut frames = Vec::with_capacity(nframes);
    for t in 0..nframes {
        let row = &values[t * nchan..(t + 1) * nchan];
        let mut world: Vec<Pose> = Vec::with_capacity(joints.len());
        let mut k = 0;
        for j in &joints {
            let mut pos = j.offset;
            let mut rot = Mat3::identity();
            for c in &j.channels {
                let v: f64 = row[k].parse().map_err(|_| {
                    err(format!(
                        "frame {t}, joint {}: '{}' is not a number",
                        j.name, row[k]
                    ))
                })?;
                if !v.is_finite() {
                    return Err(err(format!(
                        "frame {t}, joint {}: value is not finite",
                        j.name
                    )));
                }
                k += 1;
                match c.as_str() {
                    "Xposition" => pos[0] = v * scale,
                    "Yposition" => pos[1] = v * scale,
                    "Zposition" => pos[2] = v * scale,
                    "Xrotation" | "Yrotation" | "Zrotation" => {
                        let axis = ["Xrotation", "Yrotation", "Zrotation"]
                            .iter()
                            .position(|a| a == c)
                            .expect("matched");
                        rot *= rot_axis(axis, v.to_radians());
                    }
                    other => {
                        return Err(err(format!("joint {}: unknown channel '{other}'", j.name)));
                    }
                }
            }
            let parent = j.parent.map_or(Pose::IDENTITY, |p| world[p]);
            world.push(parent.then(&Pose {
                rot,
                pos: pos.into(),
            }));
        }
        let bone = |name: &str| {
            lookup
                .get(&name.to_ascii_lowercase())
                .map(|&i| yup_to_zup(world[i].pos.into()))
        };
        let tip = |name: &str| {
            let &i = lookup.get(&name.to_ascii_lowercase())?;
            let end = joints[i].end?;
            Some(yup_to_zup(world[i].apply(end).into()))
        };
        frames.push(
            keypoints_from_bones(&bone, &tip, side).map_err(|m| err(format!("frame {t}: {m}")))?,
        );
    }
    check_units(&file, &frames)?;
    Ok(frames)
}

/// The frame rate (frames per second) a hand-motion file declares: a BVH's `Frame Time:`
/// (its inverse) or the `fps` of a Rokoko Studio recording's first packet; `None` for a
/// keypoint file, which declares none. A declared rate that is not a positive number is an
/// error naming the file.
pub fn frame_rate(path: &Path) -> Result<Option<f64>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext != "bvh" && ext != "json" {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |what: String| format!("{}: {what}", path.display());
    if ext == "bvh" {
        let mut tokens = text.split_whitespace();
        while let Some(t) = tokens.next() {
            if t == "Time:" {
                let v = tokens.next().unwrap_or("");
                return match v.parse::<f64>() {
                    Ok(dt) if dt.is_finite() && dt > 0.0 => Ok(Some(1.0 / dt)),
                    _ => Err(bad(format!("Frame Time '{v}' is not a positive number"))),
                };
            }
        }
        return Err(bad("no 'Frame Time:' in the MOTION section".into()));
    }
    let head = text.trim_start();
    if !head.contains("\"actors\"") {
        return Ok(None);
    }
    let first = match serde_json::from_str::<serde_json::Value>(head) {
        Ok(serde_json::Value::Array(mut a)) if !a.is_empty() => a.swap_remove(0),
        Ok(v) => v,
        Err(_) => {
            let line = head.lines().next().unwrap_or("");
            serde_json::from_str(line).map_err(|e| bad(format!("line 1: {e}")))?
        }
    };
    match first.get("fps") {
        None => Ok(None),
        Some(v) => match v.as_f64() {
            Some(f) if f.is_finite() && f > 0.0 => Ok(Some(f)),
            _ => Err(bad(format!("packet 0: fps {v} is not a positive number"))),
        },
    }
}

/// Reads any supported hand-motion file as keypoints: `.bvh` (scale `bvh_scale`), Rokoko
/// Studio `.json` (recognised by its `version` and actors), or a keypoint file
/// (see [`crate::keypoints::read`]).
pub fn read_any(path: &Path, side: Side, bvh_scale: f64) -> Result<Vec<Frame>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext == "bvh" {
        return read_bvh(path, side, bvh_scale).map_err(|e| e.to_string());
    }
    if ext == "json" {
        let text = dexforge_io::read_to_string(path, dexforge_io::KEYPOINTS)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let head = text.trim_start();
        if head.contains("\"actors\"") && (head.starts_with('{') || head.starts_with("[{")) {
            return read_rokoko(path, side, None).map_err(|e| e.to_string());
        }
    }
    crate::keypoints::read(path).map_err(|e| e.to_string())
}
