//! Image comparison: the error measures that `simppm compare` and
//! `simppm bench-quality` report, and the per-pixel error map.

use crate::error::{Error, Result};
use crate::film::{write_exr, write_png};
use std::path::Path;

/// The floor in the relative squared error's denominator: errors in black
/// regions are weighed as if the reference were 0.1.
pub const REL_MSE_EPSILON: f64 = 0.01;

/// How far an image is from a reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageError {
    /// Mean over pixels and channels of `(a − r)² / (r² + 0.01)`.
    pub rel_mse: f64,
    /// Root of the mean over pixels and channels of `(a − r)²`.
    pub rmse: f64,
    /// Mean luminance of the image over the reference's (1 when unbiased on
    /// average; bias at edges and corners hides from this one).
    pub luminance_ratio: f64,
    /// Share of `rel_mse` in the worst 1% of the pixels (about 0.01 for
    /// noise spread evenly; near 1 when a few pixels, an edge or a corner,
    /// carry the error).
    pub worst_percent_share: f64,
    /// Pixels compared.
    pub pixels: usize,
}

fn luminance(c: [f32; 3]) -> f64 {
    0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
}

/// Per-pixel relative squared error (mean over the channels).
pub fn rel_se_map(image: &[[f32; 3]], reference: &[[f32; 3]]) -> Vec<f64> {
    image
        .iter()
        .zip(reference)
        .map(|(a, r)| {
            (0..3)
                .map(|c| {
                    let (a, r) = (f64::from(a[c]), f64::from(r[c]));
                    (a - r) * (a - r) / (r * r + REL_MSE_EPSILON)
                })
                .sum::<f64>()
                / 3.0
        })
        .collect()
}

/// Compares `image` with `reference` (same size, pixel order).
pub fn compare(image: &[[f32; 3]], reference: &[[f32; 3]]) -> ImageError {
    assert_eq!(image.len(), reference.len(), "images of different sizes");
    let n = image.len();
    if n == 0 {
        return ImageError::default();
    }
    let mut map = rel_se_map(image, reference);
    let rel_sum: f64 = map.iter().sum();
    let se: f64 = image
        .iter()
        .zip(reference)
        .map(|(a, r)| {
            (0..3)
                .map(|c| (f64::from(a[c]) - f64::from(r[c])).powi(2))
                .sum::<f64>()
        })
        .sum();
    let la: f64 = image.iter().map(|&c| luminance(c)).sum();
    let lr: f64 = reference.iter().map(|&c| luminance(c)).sum();
    map.sort_unstable_by(|a, b| b.total_cmp(a));
    let worst: f64 = map[..n.div_ceil(100)].iter().sum();
    ImageError {
        rel_mse: rel_sum / n as f64,
        rmse: (se / (3 * n) as f64).sqrt(),
        luminance_ratio: if lr > 0.0 { la / lr } else { f64::NAN },
        worst_percent_share: if rel_sum > 0.0 { worst / rel_sum } else { 0.0 },
        pixels: n,
    }
}

/// Checks that `image` (read from `path`, `width` pixels a row) holds only
/// finite, non-negative values, as radiance does: a NaN, infinite or
/// negative pixel would make every error measure NaN or meaningless. The
/// error counts each kind and names the first pixel of them.
pub fn check_pixels(path: &Path, width: u32, image: &[[f32; 3]]) -> Result<()> {
    let non_finite = |px: &[f32; 3]| px.iter().any(|v| !v.is_finite());
    let negative = |px: &[f32; 3]| !non_finite(px) && px.iter().any(|&v| v < 0.0);
    let bad_finite = image.iter().filter(|px| non_finite(px)).count();
    let bad_negative = image.iter().filter(|px| negative(px)).count();
    let Some(first) = image.iter().position(|px| non_finite(px) || negative(px)) else {
        return Ok(());
    };
    let w = width.max(1) as usize;
    Err(Error::Image {
        path: path.to_owned(),
        message: format!(
            "{bad_finite} pixel(s) not finite (NaN or infinite) and {bad_negative} negative, the first at \
             x {} y {} ({:?}): the images compared must hold finite radiance of at least 0",
            first % w,
            first / w,
            image[first]
        ),
    })
}

/// What `--error-map` writes, by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorMapFormat {
    /// `.png`: a heat map of the per-pixel relative squared error.
    Png,
    /// `.exr`: the per-pixel relative squared error itself (the same value
    /// in R, G and B).
    Exr,
}

impl ErrorMapFormat {
    /// The format `path`'s extension names; an error for any other.
    pub fn of(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "png" => Ok(Self::Png),
            "exr" => Ok(Self::Exr),
            _ => Err(Error::Image {
                path: path.to_owned(),
                message: format!(
                    "cannot write an error map as {}: name a .png (a heat map) or an .exr (the error values)",
                    if ext.is_empty() {
                        "a file without an extension".to_string()
                    } else {
                        format!(".{ext}")
                    }
                ),
            }),
        }
    }
}

/// Writes the per-pixel relative squared error in the format the path's
/// extension names ([`ErrorMapFormat`]). A PNG is a heat map: black where
/// the images agree, through red and yellow to white at 10⁻¹ and above, on
/// a logarithmic scale from 10⁻⁵; an EXR holds the error values.
pub fn write_error_map(
    path: &Path,
    width: u32,
    height: u32,
    image: &[[f32; 3]],
    reference: &[[f32; 3]],
) -> Result<()> {
    let format = ErrorMapFormat::of(path)?;
    if image.len() != (width as usize) * (height as usize) || image.len() != reference.len() {
        return Err(Error::Settings(format!(
            "{}: the images do not have {width}x{height} pixels",
            path.display()
        )));
    }
    let errors = rel_se_map(image, reference);
    if format == ErrorMapFormat::Exr {
        let values: Vec<[f32; 3]> = errors.into_iter().map(|e| [e as f32; 3]).collect();
        return write_exr(path, width, height, &values);
    }
    let colours: Vec<[f32; 3]> = errors
        .into_iter()
        .map(|e| {
            // t in [0, 1] over 1e-5 .. 1e-1; a heat ramp black-red-yellow-white.
            let t = if e > 0.0 {
                ((e.log10() + 5.0) / 4.0).clamp(0.0, 1.0)
            } else {
                0.0
            } as f32;
            let ramp = |x: f32| x.clamp(0.0, 1.0);
            // The PNG writer applies the sRGB curve; square to keep the ramp even.
            let c = [ramp(3.0 * t), ramp(3.0 * t - 1.0), ramp(3.0 * t - 2.0)];
            c.map(|v| v * v)
        })
        .collect();
    write_png(path, width, height, &colours)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_have_no_error() {
        let a = vec![[0.5, 0.25, 1.0]; 100];
        let e = compare(&a, &a);
        assert_eq!(e.rel_mse, 0.0);
        assert_eq!(e.rmse, 0.0);
        assert!((e.luminance_ratio - 1.0).abs() < 1e-12);
    }

    #[test]
    fn closed_forms() {
        // Every channel off by 0.1 from 0.3: rel = 0.01 / (0.09 + 0.01) = 0.1.
        let r = vec![[0.3f32; 3]; 200];
        let a = vec![[0.4f32; 3]; 200];
        let e = compare(&a, &r);
        assert!((e.rel_mse - 0.1).abs() < 1e-6, "{}", e.rel_mse);
        assert!((e.rmse - 0.1).abs() < 1e-6);
        assert!((e.luminance_ratio - 4.0 / 3.0).abs() < 1e-6);
        // Evenly spread: the worst 1% (2 pixels) hold 1% of it.
        assert!((e.worst_percent_share - 0.01).abs() < 1e-9);
        // One bad pixel holds it all.
        let mut b = r.clone();
        b[7] = [1.0; 3];
        let e = compare(&b, &r);
        assert!((e.worst_percent_share - 1.0).abs() < 1e-12);
        assert!((e.rel_mse - 0.49 / 0.1 / 200.0).abs() < 1e-6);
    }

    #[test]
    fn non_finite_and_negative_pixels_are_counted_and_refused() {
        let p = Path::new("a.exr");
        assert!(check_pixels(p, 2, &[[0.0, 1.0, 2.0]; 4]).is_ok());
        let mut image = vec![[0.5f32; 3]; 6];
        image[3] = [f32::NAN, 0.0, 0.0];
        image[4] = [0.0, f32::INFINITY, 0.0];
        image[5] = [0.0, 0.0, -1.0];
        let e = check_pixels(p, 3, &image).expect_err("bad pixels").to_string();
        assert!(e.starts_with("a.exr: "), "{e}");
        assert!(
            e.contains("2 pixel(s) not finite") && e.contains("1 negative"),
            "{e}"
        );
        assert!(e.contains("x 0 y 1"), "{e}");
    }

    #[test]
    fn error_maps_are_written_in_the_format_their_extension_names() {
        let d = tempfile::tempdir().expect("tempdir");
        let r = vec![[0.3f32; 3]; 4];
        let a = vec![[0.4f32; 3]; 4];
        let exr = d.path().join("m.exr");
        write_error_map(&exr, 2, 2, &a, &r).expect("exr map");
        let (w, h, values) = crate::io::image::read_exr(&exr).expect("an EXR");
        assert_eq!((w, h), (2, 2));
        assert!(
            values.iter().flatten().all(|&v| (v - 0.1).abs() < 1e-6),
            "{values:?}"
        );
        let png = d.path().join("m.PNG");
        write_error_map(&png, 2, 2, &a, &r).expect("png map");
        assert_eq!(&std::fs::read(&png).expect("png")[1..4], b"PNG");
        let jpg = d.path().join("m.jpg");
        let e = write_error_map(&jpg, 2, 2, &a, &r).expect_err("jpg").to_string();
        assert!(
            e.contains("m.jpg") && e.contains(".png") && e.contains(".exr"),
            "{e}"
        );
        assert!(!jpg.exists());
    }
}
