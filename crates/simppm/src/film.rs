//! The accumulating image and its output files.
//!
//! Per-pixel sums are exact: each pass's f32 value is converted to 64.64
//! fixed point (an exact scaling by 2^64, then truncation below 2^-64) and
//! added as an i128. Integer addition is associative, so the sums do not
//! depend on the order in which passes are added: a render resumed from a
//! state, or merged from shards rendered on several machines, gives the same
//! image bit for bit as one uninterrupted render (and at any thread count).
//! Files are written to a temporary name beside the target and renamed over
//! it, so an interrupted write never leaves a half-written image under the
//! real name.

use crate::error::{Error as SimError, Result};
use crate::output::{replace, temporary_sibling};
use std::io::BufWriter;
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

/// Writes linear RGB float32 EXR.
pub fn write_exr(path: &Path, width: u32, height: u32, image: &[[f32; 3]]) -> Result<()> {
    let tmp = temporary_sibling(path);
    let w = width as usize;
    let file = create_new(&tmp, path)?;
    let mut out = BufWriter::new(file);
    use exr::prelude::*;
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let c = image[p.y() * w + p.x()];
        (c[0], c[1], c[2])
    });
    let layer = Layer::new(
        (width as usize, height as usize),
        LayerAttributes::named("simppm"),
        Encoding::SMALL_LOSSLESS,
        channels,
    );
    Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            SimError::Image {
                path: path.to_owned(),
                message: format!("cannot write image: {e}"),
            }
        })?;
    finish(out, &tmp, path)
}

/// A new temporary file (never an existing one).
fn create_new(tmp: &Path, path: &Path) -> Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)
        .map_err(|e| SimError::io(path, e))
}

/// Flushes and syncs the temporary file, then renames it over `path`.
fn finish(out: BufWriter<std::fs::File>, tmp: &Path, path: &Path) -> Result<()> {
    let synced = out
        .into_inner()
        .map_err(std::io::IntoInnerError::into_error)
        .and_then(|f| f.sync_all());
    if let Err(e) = synced {
        let _ = std::fs::remove_file(tmp);
        return Err(SimError::io(path, e));
    }
    replace(tmp, path)
}

/// The sRGB transfer function of a linear value clamped to [0, 1].
fn srgb8(x: f32) -> u8 {
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    let v = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (v * 255.0 + 0.5) as u8
}

/// Writes an 8-bit sRGB PNG preview: linear values clamped to [0, 1].
pub fn write_png(path: &Path, width: u32, height: u32, image: &[[f32; 3]]) -> Result<()> {
    let tmp = temporary_sibling(path);
    let file = create_new(&tmp, path)?;
    let err = |e: png::EncodingError| {
        let _ = std::fs::remove_file(&tmp);
        SimError::Image {
            path: path.to_owned(),
            message: format!("cannot write image: {e}"),
        }
    };
    let mut buffered = BufWriter::new(file);
    let mut enc = png::Encoder::new(&mut buffered, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(err)?;
    let data: Vec<u8> = image.iter().flat_map(|c| c.map(srgb8)).collect();
    writer.write_image_data(&data).map_err(err)?;
    writer.finish().map_err(err)?;
    finish(buffered, &tmp, path)
}

/// Reads an EXR written by [`write_exr`] back (for tests and tools).
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |res: Vec2<usize>, _| (res, vec![[0.0f32; 3]; res.width() * res.height()]),
        |(res, px): &mut (Vec2<usize>, Vec<[f32; 3]>),
         p: Vec2<usize>,
         (r, g, b, _a): (f32, f32, f32, f32)| {
            px[p.y() * res.width() + p.x()] = [r, g, b];
        },
    )
    .map_err(|e| SimError::Image {
        path: path.to_owned(),
        message: format!("cannot read it as an EXR image: {e}"),
    })?;
    let (res, px) = image.layer_data.channel_data.pixels;
    Ok((res.width() as u32, res.height() as u32, px))
}
