//! An `[environment]` table's colour or equirectangular map (EXR or
//! Radiance HDR), read and checked.

use crate::error::{Error, Result};
use crate::io::input::{decode_image, read_file, MAX_IMAGE_BYTES};
use crate::scene::description::EnvironmentDescription;
use crate::scene::digest::{fnv1a, FNV_OFFSET};
use crate::scene::limits::MAX_RADIANCE;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// The pixels of an `[environment]` (scaled, row 0 at the top), their
/// size, the map file if any and the hash of its bytes.
pub(crate) type EnvironmentPixels = (Vec<Vec3>, usize, usize, Option<PathBuf>, u64);

/// Reads and checks an `[environment]` table's colour or map.
pub(crate) fn read_environment(
    e: &EnvironmentDescription,
    dir: &Path,
    path: &Path,
) -> Result<EnvironmentPixels> {
    let err = |message: String| Error::SceneDescription {
        path: path.to_owned(),
        message: format!("environment: {message}"),
    };
    let scale = e.scale.unwrap_or(1.0);
    if !(scale.is_finite() && scale >= 0.0) {
        return Err(err(format!("scale must be a non-negative number, got {scale}")));
    }
    if e.rotation_deg.is_some_and(|r| !r.is_finite()) {
        return Err(err("rotation_deg must be finite".into()));
    }
    let (pixels, w, h, file, hash) = match (&e.color, &e.map) {
        (Some(_), Some(_)) => return Err(err("give color or map, not both".into())),
        (None, None) => return Err(err("needs a color or a map".into())),
        (Some(c), None) => (vec![Vec3::from(*c) * scale], 1, 1, None, 0),
        (None, Some(map)) => {
            if map.as_os_str().is_empty() {
                return Err(err(
                    "map is an empty path: name an equirectangular .exr or .hdr file".into(),
                ));
            }
            let file = dir.join(map);
            // The format by its name, before a byte is read.
            let ext = file.extension().map(|x| x.to_ascii_lowercase());
            let is_exr = match ext.as_ref().and_then(|x| x.to_str()) {
                Some("exr") => true,
                Some("hdr") => false,
                _ => {
                    return Err(Error::SceneDescription {
                        path: file.clone(),
                        message: "environment maps are equirectangular .exr or .hdr (Radiance RGBE) files"
                            .into(),
                    })
                }
            };
            let bytes = read_file(&file, "environment map", MAX_IMAGE_BYTES)?;
            let (w, h, px) = if is_exr {
                crate::io::image::decode_exr(&file, &bytes)?
            } else {
                read_hdr(&file, &bytes)?
            };
            if w < 2 || h < 1 {
                return Err(Error::SceneDescription {
                    path: file.clone(),
                    message: format!("an environment map of {w}x{h} pixels: it needs at least 2x1"),
                });
            }
            let pixels = px.into_iter().map(|p| Vec3::from(p) * scale).collect();
            (
                pixels,
                w as usize,
                h as usize,
                Some(file),
                fnv1a(FNV_OFFSET, &bytes),
            )
        }
    };
    let place = file.as_deref().unwrap_or(path).to_owned();
    if let Some(i) = pixels
        .iter()
        .position(|p: &Vec3| !p.is_finite() || p.min_element() < 0.0)
    {
        return Err(Error::SceneDescription {
            path: place,
            message: format!(
                "environment pixel ({}, {}) is {:?}: radiance must be finite and non-negative",
                i % w,
                i / w,
                pixels[i].to_array()
            ),
        });
    }
    if pixels.iter().any(|p| p.max_element() > MAX_RADIANCE) {
        return Err(Error::SceneDescription {
            path: place,
            message: format!("environment radiance (× scale) above {MAX_RADIANCE:e}, beyond which the image's sums can overflow"),
        });
    }
    Ok((pixels, w, h, file, hash))
}

/// A Radiance HDR (RGBE) image's pixels, row 0 at the top (its declared
/// size bounded by [`crate::io::input::MAX_PIXELS`], not by the `image`
/// crate's default memory limit).
fn read_hdr(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let image = decode_image(path, "Radiance HDR image", bytes, Some(image::ImageFormat::Hdr))?;
    let rgb = image.into_rgb32f();
    let (w, h) = rgb.dimensions();
    Ok((w, h, rgb.pixels().map(|p| p.0).collect()))
}

/// A rotation in degrees brought into [0, 360), reduced in f64 so that a
/// huge value (`1e30`) still turns the map by what it says modulo a turn,
/// instead of swamping the azimuth it is added to.
pub(crate) fn reduce_rotation(degrees: f32) -> f32 {
    let r = f64::from(degrees).rem_euclid(360.0) as f32;
    // Rounding may give 360 itself.
    if r >= 360.0 {
        0.0
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_reduce_to_one_turn_exactly() {
        // 360 · 2^20 + 96 is exact in f32.
        assert_eq!(reduce_rotation(377_487_456.0), 96.0);
        assert_eq!(reduce_rotation(-90.0), 270.0);
        assert_eq!(reduce_rotation(450.0), 90.0);
        let r = reduce_rotation(1e30);
        assert!((0.0..360.0).contains(&r), "{r}");
        assert!(reduce_rotation(-1e-30) < 360.0);
    }
}
