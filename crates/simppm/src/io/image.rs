//! Image files: linear float EXR (written and read back) and the 8-bit sRGB
//! PNG preview, each written to a temporary name beside the target and
//! renamed over it.

use crate::error::{Error as SimError, Result};
use crate::io::output::{replace, temporary_sibling};
use std::io::BufWriter;
use std::path::Path;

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
