//! The accumulating image and its output files.
//!
//! Per-pixel sums are kept in f64 and added in pixel order, so the image is
//! the same bit for bit at any thread count. Files are written to a temporary
//! name beside the target and renamed over it, so an interrupted write never
//! leaves a half-written image under the real name.

use crate::error::{Error as SimError, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The running sum of passes.
#[derive(Clone, Debug)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    sum: Vec<[f64; 3]>,
    passes: u32,
}

impl Film {
    /// An empty film.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            sum: vec![[0.0; 3]; width as usize * height as usize],
            passes: 0,
        }
    }

    /// Adds one pass's per-pixel estimates.
    pub fn add_pass(&mut self, values: &[[f32; 3]]) {
        debug_assert_eq!(values.len(), self.sum.len());
        for (s, v) in self.sum.iter_mut().zip(values) {
            for c in 0..3 {
                s[c] += f64::from(v[c]);
            }
        }
        self.passes += 1;
    }

    /// Passes accumulated.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// The image: sum / passes, linear radiance, row 0 at the top.
    pub fn image(&self) -> Vec<[f32; 3]> {
        let n = f64::from(self.passes.max(1));
        self.sum
            .iter()
            .map(|s| [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32])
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

/// The PNG preview path beside an EXR path: `render.exr` → `render.png`.
pub fn preview_path(exr: &Path) -> PathBuf {
    exr.with_extension("png")
}

/// `DIR/.NAME.tmp.EXT` beside `path` (keeps the extension for encoders that look at it).
fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

fn replace(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        SimError::io(path, e)
    })
}

/// Writes linear RGB float32 EXR.
pub fn write_exr(path: &Path, width: u32, height: u32, image: &[[f32; 3]]) -> Result<()> {
    let tmp = temporary_sibling(path);
    let w = width as usize;
    let file = std::fs::File::create(&tmp).map_err(|e| SimError::io(path, e))?;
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
        .map_err(|e| SimError::Image {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    out.flush().map_err(|e| SimError::io(path, e))?;
    drop(out);
    replace(&tmp, path)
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
    let file = std::fs::File::create(&tmp).map_err(|e| SimError::io(path, e))?;
    let err = |e: png::EncodingError| SimError::Image {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let mut enc = png::Encoder::new(BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(err)?;
    let data: Vec<u8> = image.iter().flat_map(|c| c.map(srgb8)).collect();
    writer.write_image_data(&data).map_err(err)?;
    writer.finish().map_err(err)?;
    replace(&tmp, path)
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
        message: e.to_string(),
    })?;
    let (res, px) = image.layer_data.channel_data.pixels;
    Ok((res.width() as u32, res.height() as u32, px))
}
