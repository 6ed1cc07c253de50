//! What an encoder takes and is: a batch of RGB [`Frames`] and the [`Encoder`] trait.

use crate::Error;

/// A batch of RGB frames as dexforge renders and stores them: `n x height x width x 3` bytes,
/// row-major, top row first.
#[derive(Clone, Copy, Debug)]
pub struct Frames<'a> {
    data: &'a [u8],
    n: usize,
    height: usize,
    width: usize,
}

impl<'a> Frames<'a> {
    /// Wraps `data`, checking that it holds exactly `n x height x width x 3` bytes.
    pub fn new(data: &'a [u8], n: usize, height: usize, width: usize) -> Result<Self, Error> {
        if height == 0 || width == 0 {
            return Err(Error::Input(format!("frames of {height}x{width} pixels")));
        }
        let want = n
            .checked_mul(height * width * 3)
            .ok_or_else(|| Error::Input("frame batch too large".into()))?;
        if data.len() != want {
            return Err(Error::Input(format!(
                "{} bytes given for {n} frames of {height}x{width}x3 ({want} bytes)",
                data.len()
            )));
        }
        Ok(Self {
            data,
            n,
            height,
            width,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Frame height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Frame width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame `i`'s bytes.
    pub fn frame(&self, i: usize) -> &'a [u8] {
        let s = self.height * self.width * 3;
        &self.data[i * s..(i + 1) * s]
    }
}

/// A frozen image encoder: RGB frames in, one feature row per frame out.
pub trait Encoder {
    /// Feature width D.
    fn dim(&self) -> usize;
    /// Stable description of encoder, weights (hash) and preprocessing, for keying caches: two
    /// encoders with the same id give the same features for the same frames.
    fn id(&self) -> &str;
    /// Features of `frames`, `n x dim` row-major.
    fn encode(&self, frames: Frames<'_>) -> Result<Vec<f32>, Error>;
}
