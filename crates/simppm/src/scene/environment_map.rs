//! An `[environment]` table's colour or equirectangular map (EXR or
//! Radiance HDR), read and checked.

use crate::error::{Error, Result};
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
            let file = dir.join(map);
            let ext = file.extension().map(|x| x.to_ascii_lowercase());
            let bytes = std::fs::read(&file).map_err(|e| Error::io(&file, e))?;
            let (w, h, px) = match ext.as_ref().and_then(|x| x.to_str()) {
                Some("exr") => crate::io::image::read_exr(&file)?,
                Some("hdr") => read_hdr(&file, &bytes)?,
                _ => {
                    return Err(Error::SceneDescription {
                        path: file.clone(),
                        message: "environment maps are equirectangular .exr or .hdr (Radiance RGBE) files"
                            .into(),
                    })
                }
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

/// A Radiance HDR (RGBE) image's pixels, row 0 at the top.
fn read_hdr(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let image =
        image::load_from_memory_with_format(bytes, image::ImageFormat::Hdr).map_err(|e| Error::Image {
            path: path.to_owned(),
            message: format!("cannot read it as a Radiance HDR image: {e}"),
        })?;
    let rgb = image.to_rgb32f();
    let (w, h) = rgb.dimensions();
    Ok((w, h, rgb.pixels().map(|p| p.0).collect()))
}
