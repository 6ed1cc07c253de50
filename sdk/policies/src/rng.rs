//! The one seeded random generator behind initialisation, minibatches, noise and dropout.
//!
//! candle's CPU random tensors cannot be seeded, so every random number here is drawn from a
//! ChaCha8 stream (stable across platforms and crate versions) and copied into a tensor.

use candle_core::{Device, Tensor};
use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Where a [`Rng`] stands, to continue it exactly after a restart.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RngState {
    /// The ChaCha8 key, hex.
    pub seed: String,
    /// The stream number.
    pub stream: u64,
    /// The position in the stream, in 32-bit words (decimal; it can exceed 64 bits).
    pub word_pos: String,
}

/// A seeded random stream.
#[derive(Debug, Clone)]
pub struct Rng(ChaCha8Rng);

impl Rng {
    /// A stream for `seed`; the same seed gives the same numbers.
    pub fn new(seed: u64) -> Self {
        Rng(ChaCha8Rng::seed_from_u64(seed))
    }

    /// The stream's current position.
    pub fn state(&self) -> RngState {
        let seed = self
            .0
            .get_seed()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        RngState {
            seed,
            stream: self.0.get_stream(),
            word_pos: self.0.get_word_pos().to_string(),
        }
    }

    /// The stream at a position saved by [`Rng::state`], or `None` if the state is malformed.
    pub fn from_state(s: &RngState) -> Option<Self> {
        if s.seed.len() != 64 {
            return None;
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(s.seed.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        let mut r = ChaCha8Rng::from_seed(seed);
        r.set_stream(s.stream);
        r.set_word_pos(s.word_pos.parse().ok()?);
        Some(Rng(r))
    }

    /// `n` values uniform in `[lo, hi)`.
    pub fn uniform(&mut self, n: usize, lo: f32, hi: f32) -> Vec<f32> {
        (0..n).map(|_| self.0.random_range(lo..hi)).collect()
    }

    /// `n` standard normal values.
    pub fn normal(&mut self, n: usize) -> Vec<f32> {
        (0..n).map(|_| self.0.sample(StandardNormal)).collect()
    }

    /// `n` indices uniform in `0..len`, drawn with replacement.
    pub fn indices(&mut self, n: usize, len: usize) -> Vec<usize> {
        (0..n).map(|_| self.0.random_range(0..len)).collect()
    }

    /// A standard normal tensor of `shape` on `device`.
    pub fn normal_tensor(
        &mut self,
        shape: &[usize],
        device: &Device,
    ) -> candle_core::Result<Tensor> {
        let n = shape.iter().product();
        Tensor::from_vec(self.normal(n), shape, device)
    }

    /// A dropout multiplier of `shape`: 0 with probability `p`, else `1 / (1 - p)`.
    pub fn dropout_mask(
        &mut self,
        shape: &[usize],
        p: f32,
        device: &Device,
    ) -> candle_core::Result<Tensor> {
        let n: usize = shape.iter().product();
        Tensor::from_vec(self.dropout_values(n, p), shape, device)
    }

    /// `n` dropout multipliers: 0 with probability `p`, else `1 / (1 - p)` (the values of
    /// [`Rng::dropout_mask`], drawn the same way).
    pub fn dropout_values(&mut self, n: usize, p: f32) -> Vec<f32> {
        let keep = 1.0 / (1.0 - p);
        (0..n)
            .map(|_| {
                if self.0.random::<f32>() < p {
                    0.0
                } else {
                    keep
                }
            })
            .collect()
    }
}
