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
        "npy" => to_frames(
            &file,
            &read_npy(&std::fs::read(path).map_err(io)?).map_err(fmt)?,
        )?,
        "csv" => {
            let text = std::fs::read_to_string(path).map_err(io)?;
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
            let text = std::fs::read_to_string(path).map_err(io)?;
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

/// Parses a little-endian float32/float64 `.npy` array: its shape and its values.
pub fn read_npy_shaped(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f64>), String> {
    let values = read_npy(bytes)?;
    let header = String::from_utf8_lossy(&bytes[..bytes.len().min(256)]);
    let shape: Vec<usize> = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or("no shape in the .npy header")?
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse::<usize>().map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    if shape.iter().product::<usize>() != values.len() {
        return Err(format!(
            "shape {shape:?} does not match {} values",
            values.len()
        ));
    }
    Ok((shape, values))
}

/// Parses a little-endian float32/float64 `.npy` array (any shape) into its values.
fn read_npy(bytes: &[u8]) -> Result<Vec<f64>, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file".into());
    }
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes(bytes[8..12].try_into().expect("4")) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = std::str::from_utf8(bytes.get(start..start + hlen).ok_or("truncated header")?)
        .map_err(|e| e.to_string())?;
    if header.contains("'fortran_order': True") {
        return Err("Fortran-ordered arrays are not supported".into());
    }
    let data = &bytes[start + hlen..];
    let conv = |size: usize, f: &dyn Fn(&[u8]) -> f64| -> Result<Vec<f64>, String> {
        if data.len() % size != 0 {
            return Err("truncated data".into());
        }
        Ok(data.chunks(size).map(f).collect())
    };
    if header.contains("'<f8'") {
        conv(8, &|c| f64::from_le_bytes(c.try_into().expect("8")))
    } else if header.contains("'<f4'") {
        conv(4, &|c| f32::from_le_bytes(c.try_into().expect("4")) as f64)
    } else {
        Err(format!("unsupported dtype in header {header}"))
    }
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
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}
