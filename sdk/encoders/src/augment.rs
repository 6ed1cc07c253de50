//! Seeded image augmentation for cached features: a random shift (the frame padded by
//! repeating its edge pixels, then cropped back to its size at a random offset, as DrQ shifts
//! frames) and colour jitter (brightness, contrast and saturation factors drawn uniformly from
//! `[1 - j, 1 + j]`, applied in that order as torchvision's `ColorJitter` defines each: scaling,
//! blending with the frame's mean grey, blending with each pixel's grey).
//!
//! Every frame gets its own draws from a ChaCha8 stream seeded from the caller's seed and the
//! frame's place (camera, episode, copy), so a resumed or partial run draws what a full run
//! draws.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

/// Augmentation parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augment {
    /// Largest shift in pixels, each axis.
    pub shift: usize,
    /// Brightness jitter `j` (factor in `[1 - j, 1 + j]`).
    pub brightness: f32,
    /// Contrast jitter.
    pub contrast: f32,
    /// Saturation jitter.
    pub saturation: f32,
}

impl Default for Augment {
    /// Shift up to 8 pixels, brightness, contrast and saturation jitter 0.2.
    fn default() -> Self {
        Augment {
            shift: 8,
            brightness: 0.2,
            contrast: 0.2,
            saturation: 0.2,
        }
    }
}

/// The stream of draws for the frames at one place.
pub fn stream(seed: u64, camera: &str, episode: usize, copy: usize) -> ChaCha8Rng {
    let digest = Sha256::digest(format!("{seed}/{camera}/{episode}/{copy}").as_bytes());
    let mut s = [0u8; 32];
    s.copy_from_slice(&digest);
    ChaCha8Rng::from_seed(s)
}

fn grey(p: &[f32]) -> f32 {
    0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]
}

impl Augment {
    /// The parameters in words (part of a cache's key).
    pub fn describe(&self) -> String {
        format!(
            "shift {} px (edge pad), brightness {}, contrast {}, saturation {}",
            self.shift, self.brightness, self.contrast, self.saturation
        )
    }

    /// An augmented copy of one `height x width x 3` frame, drawing from `rng`.
    pub fn apply(&self, rgb: &[u8], height: usize, width: usize, rng: &mut ChaCha8Rng) -> Vec<u8> {
        let s = self.shift as i64;
        let dy = rng.random_range(-s..=s);
        let dx = rng.random_range(-s..=s);
        let mut factor = |j: f32| {
            if j > 0.0 {
                rng.random_range(1.0 - j..=1.0 + j)
            } else {
                1.0
            }
        };
        let (b, c, sat) = (
            factor(self.brightness),
            factor(self.contrast),
            factor(self.saturation),
        );
        let (h, w) = (height as i64, width as i64);
        let mut px = Vec::with_capacity(rgb.len());
        for y in 0..h {
            let sy = (y + dy).clamp(0, h - 1) as usize;
            for x in 0..w {
                let sx = (x + dx).clamp(0, w - 1) as usize;
                let i = (sy * width + sx) * 3;
                px.extend(rgb[i..i + 3].iter().map(|&v| (v as f32 * b).min(255.0)));
            }
        }
        let mean = px.chunks_exact(3).map(grey).sum::<f32>() / (height * width) as f32;
        for p in px.chunks_exact_mut(3) {
            for v in p.iter_mut() {
                *v = (c * *v + (1.0 - c) * mean).clamp(0.0, 255.0);
            }
            let g = grey(p);
            for v in p.iter_mut() {
                *v = (sat * *v + (1.0 - sat) * g).clamp(0.0, 255.0);
            }
        }
        px.into_iter().map(|v| v.round() as u8).collect()
    }
}
