//! Reading hand keypoint sequences: 21 points per frame in MediaPipe/OpenPose order, from
//! `.npy` (shape (T, 21, 3), float32 or float64), `.csv` (one frame per row, 63 numbers, an
//! optional header) or `.json` (`[[[x, y, z] x 21] x T]` or `{"keypoints": ...}`). Units are
//! metres in the reader's frame; [`crate::MANO_TO_OPENPOSE`] reorders MANO-ordered input.

use crate::NUM_KEYPOINTS;
use std::path::Path;

/// One frame of keypoints.
pub type Frame = [[f64; 3]; NUM_KEYPOINTS];

/// Why a keypoint file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum KeypointError {
    /// The file could not be read.
    #[error("{file}: {message}")]
    Io {
        /// The file.
        file: String,
        /// What went wrong.
        message: String,
    },
    /// The file is not a keypoint sequence.
    #[error("{file}: {message}")]
    Format {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A value that is not finite.
    #[error("{file}: frame {frame}, keypoint {keypoint}: value {value} is not finite")]
    NotFinite {
        /// The file.
        file: String,
        /// Frame index.
        frame: usize,
        /// Keypoint index.
        keypoint: usize,
        /// The value.
        value: f64,
    },
}

fn check(file: &str, frames: Vec<Frame>) -> Result<Vec<Frame>, KeypointError> {
    for (t, f) in frames.iter().enumerate() {
        for (k, p) in f.iter().enumerate() {
            if let Some(v) = p.iter().find(|v| !v.is_finite()) {
                return Err(KeypointError::NotFinite {
                    file: file.into(),
                    frame: t,
                    keypoint: k,
                    value: *v,
                });
            }
        }
    }
    if frames.is_empty() {
        return Err(KeypointError::Format {
            file: file.into(),
            message: "no frames".into(),
        });
    }
    Ok(frames)
}

fn to_frames(file: &str, flat: &[f64]) -> Result<Vec<Frame>, KeypointError> {
    if flat.len() % (3 * NUM_KEYPOINTS) != 0 {
        return Err(KeypointError::Format {
            file: file.into(),
            message: format!(
                "{} values is not a whole number of 21-keypoint frames",
                flat.len()
            ),
        });
    }
    Ok(flat
        .chunks(3 * NUM_KEYPOINTS)
        .map(|c| std::array::from_fn(|k| [c[3 * k], c[3 * k + 1], c[3 * k + 2]]))
        .collect())
}

/// Reads a keypoint sequence, choosing the format by extension.
pub fn read(path: &Path) -> Result<Vec<Frame>, KeypointError> {
    let file = path.display().to_string();
    let io = |e: std::io::Error| KeypointError::Io {
        file: file.clone(),
        message: e.to_string(),
    };
    let fmt = |m: String| KeypointError::Format {
        file: file.clone(),
        message: m,
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let frames = match ext.as_str() {
        "npy" => {
            let (shape, values) =
                read_npy_shaped(&dexforge_io::read(path, dexforge_io::KEYPOINTS).map_err(io)?)
                    .map_err(fmt)?;
            if !matches!(shape.as_slice(), [_, NUM_KEYPOINTS, 3]) {
                return Err(fmt(format!(
                    "array shape {shape:?} is not (frames, {NUM_KEYPOINTS}, 3)"
                )));
            }
            to_frames(&file, &values)?
        }
        "csv" => {
            let text = dexforge_io::read_to_string(path, dexforge_io::KEYPOINTS).map_err(io)?;
            let mut flat = Vec::new();
            for (i, line) in text
                .lines()
                .enumerate()
                .filter(|(_, l)| !l.trim().is_empty())
            {
                let vals: Result<Vec<f64>, _> =
                    line.split(',').map(|v| v.trim().parse::<f64>()).collect();
                match vals {
                    Ok(v) if v.len() == 3 * NUM_KEYPOINTS => flat.extend(v),
                    Ok(v) => {
                        return Err(fmt(format!(
                            "line {}: {} values, expected 63",
                            i + 1,
                            v.len()
                        )));
                    }
                    Err(_) if i == 0 => continue, // header
                    Err(e) => return Err(fmt(format!("line {}: {e}", i + 1))),
                }
            }
            to_frames(&file, &flat)?
        }
        "json" => {
            let text = dexforge_io::read_to_string(path, dexforge_io::KEYPOINTS).map_err(io)?;
            let v: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| fmt(e.to_string()))?;
            let seq = v.get("keypoints").unwrap_or(&v);
            let frames: Vec<Vec<Vec<f64>>> = serde_json::from_value(seq.clone())
                .map_err(|e| fmt(format!("expected frames of 21 [x, y, z]: {e}")))?;
            let mut out = Vec::new();
            for (t, f) in frames.iter().enumerate() {
                if f.len() != NUM_KEYPOINTS || f.iter().any(|p| p.len() != 3) {
                    return Err(fmt(format!("frame {t}: expected 21 points of 3 values")));
                }
                out.push(std::array::from_fn(|k| [f[k][0], f[k][1], f[k][2]]));
            }
            out
        }
        other => {
            return Err(fmt(format!(
                "unknown keypoint format '.{other}' (use .npy, .csv or .json)"
            )));
        }
    };
    check(&file, frames)
}

/// Parses a float32/float64 `.npy` array (C order, either byte order): its shape and its
/// values.
pub fn read_npy_shaped(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f64>), String> {
    let npy = npyz::NpyFile::new(bytes).map_err(|e| format!("not a .npy file: {e}"))?;
    if npy.order() == npyz::Order::Fortran {
        return Err("Fortran-ordered arrays are not supported".into());
    }
    let shape: Vec<usize> = npy.shape().iter().map(|&n| n as usize).collect();
    let npyz::DType::Plain(ty) = npy.dtype() else {
        return Err(format!(
            "unsupported dtype {:?} (use float32 or float64)",
            npy.dtype()
        ));
    };
    // The header's shape is checked against the file's size before anything is sized by it.
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| format!("shape {shape:?} is too large"))?;
    let room = bytes.len() / ty.size_field().max(1) as usize;
    if count > room {
        return Err(format!(
            "shape {shape:?} needs {count} values, the file holds at most {room} (truncated?)"
        ));
    }
    let values = match (ty.type_char(), ty.size_field()) {
        (npyz::TypeChar::Float, 8) => npy.into_vec::<f64>(),
        (npyz::TypeChar::Float, 4) => npy
            .into_vec::<f32>()
            .map(|v| v.into_iter().map(f64::from).collect()),
        _ => return Err(format!("unsupported dtype '{ty}' (use float32 or float64)")),
    }
    .map_err(|e| format!("truncated or unreadable data: {e}"))?;
    Ok((shape, values))
}

/// Writes frames as a float64 `.npy` of shape (T, 21, 3).
pub fn npy_bytes(frames: &[Frame]) -> Vec<u8> {
    npy_f64(
        &frames
            .iter()
            .flatten()
            .flatten()
            .copied()
            .collect::<Vec<_>>(),
        &[frames.len(), NUM_KEYPOINTS, 3],
    )
}

/// A little-endian float64 `.npy` of the given shape.
pub fn npy_f64(values: &[f64], shape: &[usize]) -> Vec<u8> {
    let shape: Vec<u64> = shape.iter().map(|&n| n as u64).collect();
    use npyz::WriterBuilder;
    let mut out = Vec::new();
    // Writing into memory cannot fail.
    let mut w = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .shape(&shape)
        .writer(&mut out)
        .begin_nd()
        .expect("in memory");
    w.extend(values.iter().copied()).expect("in memory");
    w.finish().expect("in memory");
    out
}
