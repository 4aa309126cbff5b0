//! Image files: linear float EXR (written and read back) and the 8-bit sRGB
//! PNG preview, each written through `write_with` (a temporary name
//! beside the target, renamed over it: only a regular file is replaced).

use crate::error::{Error as SimError, Result};
use crate::io::input::{check_pixels, read_file, MAX_IMAGE_BYTES};
use crate::io::output::write_with;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes linear RGB float32 EXR.
pub fn write_exr(path: &Path, width: u32, height: u32, image: &[[f32; 3]]) -> Result<()> {
    let w = width as usize;
    use exr::prelude::*;
    write_with(path, |file| {
        let mut out = BufWriter::new(file);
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
                message: format!("cannot write image: {e}"),
            })?;
        out.flush().map_err(|e| SimError::io(path, e))
    })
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
    let err = |e: png::EncodingError| SimError::Image {
        path: path.to_owned(),
        message: format!("cannot write image: {e}"),
    };
    write_with(path, |file| {
        let mut buffered = BufWriter::new(file);
        let mut enc = png::Encoder::new(&mut buffered, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(err)?;
        let data: Vec<u8> = image.iter().flat_map(|c| c.map(srgb8)).collect();
        writer.write_image_data(&data).map_err(err)?;
        writer.finish().map_err(err)?;
        buffered.flush().map_err(|e| SimError::io(path, e))
    })
}

/// Reads an EXR image file (written by [`write_exr`], a texture, an
/// environment map): a regular file of at most [`MAX_IMAGE_BYTES`].
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let bytes = read_file(path, "EXR image", MAX_IMAGE_BYTES)?;
    decode_exr(path, &bytes)
}

/// Decodes an EXR file's bytes (`path` names it in messages): its first
/// RGB(A) layer, whose declared size is checked before any pixel is
/// decoded.
pub fn decode_exr(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    use exr::prelude::*;
    let fail = |e: exr::error::Error| SimError::Image {
        path: path.to_owned(),
        message: format!("cannot read it as an EXR image: {e}"),
    };
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false).map_err(fail)?;
    for header in &meta.headers {
        let size = header.layer_size;
        check_pixels(path, "EXR image", size.width() as u64, size.height() as u64)?;
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |res: Vec2<usize>, _: &RgbaChannels| (res, vec![[0.0f32; 3]; res.width() * res.height()]),
            |(res, px): &mut (Vec2<usize>, Vec<[f32; 3]>),
             p: Vec2<usize>,
             (r, g, b, _a): (f32, f32, f32, f32)| {
                px[p.y() * res.width() + p.x()] = [r, g, b];
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(fail)?;
    let (res, px) = image.layer_data.channel_data.pixels;
    Ok((res.width() as u32, res.height() as u32, px))
}
