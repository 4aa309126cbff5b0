//! The image: the accumulating [`Film`] (this file), render states that
//! resume and merge it ([`state`]), comparison with a reference
//! ([`compare`]), and the live viewer ([`display`]).
//!
//! Per-pixel sums are exact: each pass's f32 value is converted to 64.64
//! fixed point (an exact scaling by 2^64, then truncation below 2^-64) and
//! added as an i128. Integer addition is associative, so the sums do not
//! depend on the order in which passes are added: a render resumed from a
//! state, or merged from shards rendered on several machines, gives the same
//! image bit for bit as one uninterrupted render (and at any thread count).
//! Its files are written through [`crate::io`].

pub mod compare;
pub mod display;
pub mod state;

use crate::error::{Error as SimError, Result};
use crate::io::image::{write_exr, write_png};
use std::path::{Path, PathBuf};

/// Fixed-point scale of the sums: 2^64.
const FIXED_ONE: f64 = 18_446_744_073_709_551_616.0;
/// Largest value a pass may add to a pixel channel (larger is clamped).
const FIXED_MAX: f64 = 9.0e18;

/// One pass's value in fixed point: exact for values that are multiples of
/// 2^-64, NaN and negatives as 0, beyond ~9e18 clamped.
#[inline]
fn to_fixed(v: f32) -> i128 {
    let v = f64::from(v);
    if v.is_nan() || v <= 0.0 {
        0
    } else {
        (v.min(FIXED_MAX) * FIXED_ONE) as i128
    }
}

/// The running sum of a contiguous range of passes.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    sum: Vec<[i128; 3]>,
    /// First pass of the range (1-based).
    first_pass: u32,
    /// Passes accumulated: the range is first_pass .. first_pass + passes.
    passes: u32,
}

impl Film {
    /// An empty film whose first pass will be `first_pass` (1-based).
    pub fn new(width: u32, height: u32, first_pass: u32) -> Self {
        Self {
            width,
            height,
            sum: vec![[0; 3]; width as usize * height as usize],
            first_pass: first_pass.max(1),
            passes: 0,
        }
    }

    /// A film from stored sums.
    pub fn from_parts(
        width: u32,
        height: u32,
        first_pass: u32,
        passes: u32,
        sum: Vec<[i128; 3]>,
    ) -> Result<Self> {
        if sum.len() != width as usize * height as usize || first_pass == 0 {
            return Err(SimError::Settings(format!(
                "film of {width}x{height} pixels cannot hold {} sums from pass {first_pass}",
                sum.len()
            )));
        }
        Ok(Self {
            width,
            height,
            sum,
            first_pass,
            passes,
        })
    }

    /// Adds one pass's per-pixel estimates (the next pass of the range).
    pub fn add_pass(&mut self, values: &[[f32; 3]]) {
        debug_assert_eq!(values.len(), self.sum.len());
        for (s, v) in self.sum.iter_mut().zip(values) {
            for c in 0..3 {
                s[c] = s[c].saturating_add(to_fixed(v[c]));
            }
        }
        self.passes += 1;
    }

    /// Passes accumulated.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// First pass of the range (1-based).
    pub fn first_pass(&self) -> u32 {
        self.first_pass
    }

    /// The next pass to render.
    pub fn next_pass(&self) -> u32 {
        self.first_pass + self.passes
    }

    /// The raw fixed-point sums (2^-64 units).
    pub fn sums(&self) -> &[[i128; 3]] {
        &self.sum
    }

    /// Adds another film of the same size whose range starts where this one
    /// ends.
    pub fn append(&mut self, other: &Film) -> Result<()> {
        if (other.width, other.height) != (self.width, self.height) {
            return Err(SimError::Settings(format!(
                "cannot merge a {}x{} image into a {}x{} one",
                other.width, other.height, self.width, self.height
            )));
        }
        if other.first_pass != self.next_pass() {
            return Err(SimError::Settings(format!(
                "passes {}..{} do not continue passes {}..{}",
                other.first_pass,
                other.next_pass() - 1,
                self.first_pass,
                self.next_pass() - 1
            )));
        }
        for (s, o) in self.sum.iter_mut().zip(&other.sum) {
            for c in 0..3 {
                s[c] = s[c].saturating_add(o[c]);
            }
        }
        self.passes += other.passes;
        Ok(())
    }

    /// The image: sum / passes, linear radiance, row 0 at the top.
    pub fn image(&self) -> Vec<[f32; 3]> {
        let n = f64::from(self.passes.max(1)) * FIXED_ONE;
        self.sum
            .iter()
            .map(|s| {
                [
                    (s[0] as f64 / n) as f32,
                    (s[1] as f64 / n) as f32,
                    (s[2] as f64 / n) as f32,
                ]
            })
            .collect()
    }

    /// Writes the image as EXR (linear RGB float32) and, if `png` is given, a
    /// PNG preview (clamped, sRGB-encoded), each atomically.
    pub fn write(&self, exr: &Path, png: Option<&Path>) -> Result<()> {
        let image = self.image();
        write_exr(exr, self.width, self.height, &image)?;
        if let Some(png) = png {
            write_png(png, self.width, self.height, &image)?;
        }
        Ok(())
    }
}

/// The last pass number: a film's next pass, one more, still fits a u32.
pub const MAX_PASS: u32 = u32::MAX - 1;

/// The PNG preview path beside an EXR path: `render.exr` → `render.png`.
pub fn preview_path(exr: &Path) -> PathBuf {
    exr.with_extension("png")
}
