//! Per-encoder preprocessing, step for step as the reference transforms apply it to a PIL image:
//! optional vertical flip, MAPLE's square pad, torchvision `Resize(int)` (shorter side), torchvision
//! `CenterCrop`, `ToTensor` and `Normalize`.

use crate::Error;
use crate::resample::{Filter, resize_u8};

/// ImageNet mean (torchvision, DINO, DINOv2, R3M, MAPLE).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet standard deviation.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];
/// CLIP's mean (OpenAI, open_clip `OPENAI_DATASET_MEAN`).
pub const CLIP_MEAN: [f32; 3] = [0.481_454_66, 0.457_827_5, 0.408_210_73];
/// CLIP's standard deviation.
#[allow(clippy::excessive_precision)] // the digits open_clip writes
pub const CLIP_STD: [f32; 3] = [0.268_629_54, 0.261_302_58, 0.275_777_11];

/// One encoder's preprocessing, applied in field order.
#[derive(Clone, Debug, PartialEq)]
pub struct Preprocess {
    /// Flip rows first. R3M's Adroit harness does `img[::-1]` because mujoco-py returns the bottom
    /// row first; dexforge frames are already top row first, so this is only for bottom-up frames.
    pub vflip: bool,
    /// MAPLE's `SquarePad`: zero rows/columns appended at the bottom/right to a square.
    pub square_pad: bool,
    /// torchvision `Resize(size)` on a PIL image: shorter side to `size`, longer side
    /// `int(size * long / short)`, with Pillow's filter.
    pub resize: Option<(usize, Filter)>,
    /// torchvision `CenterCrop(size)`.
    pub center_crop: Option<usize>,
    /// R3M's harness: `ToTensor` (/255), `* 255`, then the model's own `/ 255` before `Normalize`;
    /// kept as three float32 operations so the rounding is the reference's.
    pub r3m_roundtrip: bool,
    /// `Normalize(mean, std)` after `ToTensor`.
    pub mean: [f32; 3],
    /// See `mean`.
    pub std: [f32; 3],
}

impl Preprocess {
    /// A stable description of every step, part of an encoder's id.
    pub fn id(&self) -> String {
        let mut parts = Vec::new();
        if self.vflip {
            parts.push("vflip".to_string());
        }
        if self.square_pad {
            parts.push("squarepad-br".to_string());
        }
        if let Some((s, f)) = self.resize {
            parts.push(format!(
                "resize{s}-pil-{}",
                if f == Filter::Bilinear {
                    "bilinear"
                } else {
                    "bicubic"
                }
            ));
        }
        if let Some(c) = self.center_crop {
            parts.push(format!("crop{c}"));
        }
        if self.r3m_roundtrip {
            parts.push("r3m255".to_string());
        }
        let name = if self.mean == IMAGENET_MEAN && self.std == IMAGENET_STD {
            "imagenet".to_string()
        } else if self.mean == CLIP_MEAN && self.std == CLIP_STD {
            "clip".to_string()
        } else {
            format!("mean{:?}std{:?}", self.mean, self.std)
        };
        parts.push(name);
        parts.join("+")
    }

    /// Output height and width for an `h x w` frame.
    pub fn output_size(&self, h: usize, w: usize) -> Result<(usize, usize), Error> {
        let (mut h, mut w) = (h, w);
        if self.square_pad {
            let m = h.max(w);
            (h, w) = (m, m);
        }
        if let Some((s, _)) = self.resize {
            (h, w) = shorter_side(h, w, s);
        }
        if let Some(c) = self.center_crop {
            if h < c || w < c {
                return Err(Error::Input(format!(
                    "a {h}x{w} image is smaller than the {c}x{c} centre crop"
                )));
            }
            (h, w) = (c, c);
        }
        Ok((h, w))
    }

    /// Preprocesses one RGB frame (`h x w x 3`, top row first) into `3 x oh x ow` float32 (CHW),
    /// appended to `out`.
    pub fn apply(&self, frame: &[u8], h: usize, w: usize, out: &mut Vec<f32>) -> Result<(), Error> {
        let (mut img, mut h, mut w) = (frame.to_vec(), h, w);
        if self.vflip {
            img = img.chunks_exact(w * 3).rev().flatten().copied().collect();
        }
        if self.square_pad {
            let m = h.max(w);
            let mut padded = vec![0u8; m * m * 3];
            for y in 0..h {
                padded[y * m * 3..y * m * 3 + w * 3]
                    .copy_from_slice(&img[y * w * 3..(y + 1) * w * 3]);
            }
            (img, h, w) = (padded, m, m);
        }
        if let Some((s, filter)) = self.resize {
            let (nh, nw) = shorter_side(h, w, s);
            if (nh, nw) != (h, w) {
                img = resize_u8(&img, h, w, nh, nw, filter);
                (h, w) = (nh, nw);
            }
        }
        let (mut top, mut left, mut oh, mut ow) = (0, 0, h, w);
        if let Some(c) = self.center_crop {
            if h < c || w < c {
                return Err(Error::Input(format!(
                    "a {h}x{w} image is smaller than the {c}x{c} centre crop"
                )));
            }
            top = round_half_even((h - c) as f64 / 2.0);
            left = round_half_even((w - c) as f64 / 2.0);
            (oh, ow) = (c, c);
        }
        out.reserve(3 * oh * ow);
        for c in 0..3 {
            for y in top..top + oh {
                for x in left..left + ow {
                    let mut v = img[(y * w + x) * 3 + c] as f32 / 255.0;
                    if self.r3m_roundtrip {
                        v = v * 255.0 / 255.0;
                    }
                    out.push((v - self.mean[c]) / self.std[c]);
                }
            }
        }
        Ok(())
    }
}

/// torchvision's `_compute_resized_output_size` for an int size: shorter side to `s`, the other
/// `int(s * long / short)`.
fn shorter_side(h: usize, w: usize, s: usize) -> (usize, usize) {
    if h <= w {
        (s, (s as f64 * w as f64 / h as f64) as usize)
    } else {
        ((s as f64 * h as f64 / w as f64) as usize, s)
    }
}

/// Python's `round` (half to even), which `CenterCrop` uses for its offsets.
fn round_half_even(x: f64) -> usize {
    let r = x.round();
    let r = if (x - x.trunc()).abs() == 0.5 && r % 2.0 != 0.0 {
        r - x.signum()
    } else {
        r
    };
    r as usize
}
