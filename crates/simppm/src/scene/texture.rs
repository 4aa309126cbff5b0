//! Image textures: diffuse reflectance that varies over a surface.
//!
//! A texture is decoded once, at load: 8-bit images (PNG, JPEG) are kept
//! as their sRGB bytes (3 bytes a texel, decoded through a 256-entry table
//! at each look-up: a 4096² texture takes 48 MiB, not 192), 16-bit ones
//! decoded through the sRGB curve to linear floats, floating-point ones (EXR,
//! Radiance HDR) as they are. Look-ups are bilinear between texel centres, with a
//! wrap mode per axis; coordinates are image-space `(u, v)`: `(0, 0)` the top
//! left corner of the image, `(1, 1)` the bottom right (glTF's convention;
//! OBJ's `vt`, whose `v` points up, is flipped when a mesh is read).
//!
//! There are no mipmaps: a texture seen from far away is point-sampled by
//! each camera ray, and the passes' jittered rays average it over the pixel
//! (the box filter a converged render gives anyway).

use crate::error::{Error, Result};
use glam::{Vec2, Vec3};
use std::path::Path;

/// What a look-up outside `[0, 1]` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// The image tiles the plane (OBJ's default, glTF's `REPEAT`).
    Repeat,
    /// The edge texels continue outwards (OBJ's `-clamp on`, glTF's
    /// `CLAMP_TO_EDGE`).
    Clamp,
    /// Tiles, every other one mirrored (glTF's `MIRRORED_REPEAT`).
    Mirror,
}

impl Wrap {
    /// The texel index that integer column (or row) `i` of a texture `n`
    /// texels wide reads.
    fn texel(self, i: i64, n: i64) -> usize {
        let i = match self {
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::Clamp => i.clamp(0, n - 1),
            Wrap::Mirror => {
                let j = i.rem_euclid(2 * n);
                if j >= n {
                    2 * n - 1 - j
                } else {
                    j
                }
            }
        };
        i as usize
    }

    /// Brings a coordinate into a bounded range that reads the same texels
    /// (so that huge coordinates do not lose the texel grid to rounding).
    fn reduce(self, x: f32) -> f32 {
        match self {
            Wrap::Repeat => x.rem_euclid(1.0),
            Wrap::Mirror => x.rem_euclid(2.0),
            Wrap::Clamp => x.clamp(0.0, 1.0),
        }
    }
}

/// A texture's texels, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub enum Texels {
    /// Linear RGB.
    Linear(Vec<Vec3>),
    /// sRGB-encoded 8-bit RGB.
    Srgb8(Vec<[u8; 3]>),
}

/// The linear value of each sRGB-encoded byte.
fn srgb8_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// A decoded image texture.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Where it came from (for messages).
    pub name: String,
    /// Width in texels.
    pub width: usize,
    /// Height in texels.
    pub height: usize,
    /// The texels.
    pub texels: Texels,
    /// Wrap mode along `u` and along `v`.
    pub wrap: [Wrap; 2],
    /// Scale, then rotation, then offset, applied to the coordinates before
    /// the look-up (OBJ's `-s` and `-o`; glTF's `KHR_texture_transform`).
    pub scale: Vec2,
    /// See [`Texture::scale`]: radians, glTF's sense (`u' = cos·u + sin·v`,
    /// `v' = −sin·u + cos·v`).
    pub rotation: f32,
    /// See [`Texture::scale`].
    pub offset: Vec2,
}

/// The sRGB transfer function's inverse: encoded value in [0, 1] to linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl Texture {
    /// A texture from linear texels (row 0 at the top), repeating.
    pub fn from_texels(name: String, width: usize, height: usize, texels: Vec<Vec3>) -> Self {
        assert_eq!(texels.len(), width * height, "texel count of {name}");
        assert!(width > 0 && height > 0, "an empty texture {name}");
        Self {
            name,
            width,
            height,
            texels: Texels::Linear(texels),
            wrap: [Wrap::Repeat; 2],
            scale: Vec2::ONE,
            rotation: 0.0,
            offset: Vec2::ZERO,
        }
    }

    /// Decodes an image file's bytes (`path` names it in messages and picks
    /// EXR by its extension; other formats are recognised by content):
    /// 8- and 16-bit images are taken as sRGB, floating-point ones as
    /// linear. Alpha is dropped. Texels must be finite and non-negative.
    /// The declared size is checked before decoding: at most
    /// [`crate::io::input::MAX_PIXELS`] texels, the decoder's memory
    /// bounded by that size (not by the `image` crate's 512 MiB default).
    pub fn decode(path: &Path, bytes: &[u8]) -> Result<Self> {
        let is_exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
        let (width, height, texels) = if is_exr {
            let (w, h, px) = crate::io::image::decode_exr(path, bytes)?;
            (
                w as usize,
                h as usize,
                px.into_iter().map(Vec3::from).collect::<Vec<_>>(),
            )
        } else {
            let image = crate::io::input::decode_image(
                path,
                "texture (PNG, JPEG, Radiance HDR or EXR)",
                bytes,
                None,
            )?;
            use image::ColorType as C;
            if matches!(image.color(), C::L8 | C::La8 | C::Rgb8 | C::Rgba8) {
                let rgb = image.to_rgb8();
                let (w, h) = rgb.dimensions();
                if w == 0 || h == 0 {
                    return Err(Error::Image {
                        path: path.to_owned(),
                        message: "the texture has no pixels".into(),
                    });
                }
                let mut t = Self::from_texels(path.display().to_string(), 1, 1, vec![Vec3::ZERO]);
                t.width = w as usize;
                t.height = h as usize;
                t.texels = Texels::Srgb8(rgb.pixels().map(|p| p.0).collect());
                return Ok(t);
            }
            let float = matches!(image.color(), C::Rgb32F | C::Rgba32F);
            let rgb = image.to_rgb32f();
            let (w, h) = rgb.dimensions();
            let decode = |c: f32| if float { c } else { srgb_to_linear(c) };
            let texels = rgb
                .pixels()
                .map(|p| Vec3::new(decode(p.0[0]), decode(p.0[1]), decode(p.0[2])))
                .collect::<Vec<_>>();
            (w as usize, h as usize, texels)
        };
        if width == 0 || height == 0 {
            return Err(Error::Image {
                path: path.to_owned(),
                message: "the texture has no pixels".into(),
            });
        }
        if let Some(i) = texels
            .iter()
            .position(|t| !t.is_finite() || t.min_element() < 0.0)
        {
            return Err(Error::Image {
                path: path.to_owned(),
                message: format!(
                    "texel ({}, {}) is {:?}: a reflectance texture must be finite and non-negative",
                    i % width,
                    i / width,
                    texels[i].to_array()
                ),
            });
        }
        Ok(Self::from_texels(
            path.display().to_string(),
            width,
            height,
            texels,
        ))
    }

    /// Bilinear look-up at image-space coordinates `uv` (after
    /// [`Texture::scale`] and [`Texture::offset`]); a non-finite coordinate
    /// reads `(0, 0)`.
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        let uv = uv * self.scale;
        let uv = if self.rotation == 0.0 {
            uv
        } else {
            let (sin, cos) = self.rotation.sin_cos();
            Vec2::new(cos * uv.x + sin * uv.y, -sin * uv.x + cos * uv.y)
        };
        let uv = uv + self.offset;
        let uv = if uv.is_finite() { uv } else { Vec2::ZERO };
        let x = self.wrap[0].reduce(uv.x) * self.width as f32 - 0.5;
        let y = self.wrap[1].reduce(uv.y) * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (w, h) = (self.width as i64, self.height as i64);
        let (xi, yi) = (x0 as i64, y0 as i64);
        let c = [self.wrap[0].texel(xi, w), self.wrap[0].texel(xi + 1, w)];
        let r = [self.wrap[1].texel(yi, h), self.wrap[1].texel(yi + 1, h)];
        let t = |row: usize, col: usize| self.texel(row * self.width + col);
        let top = t(r[0], c[0]) * (1.0 - fx) + t(r[0], c[1]) * fx;
        let bottom = t(r[1], c[0]) * (1.0 - fx) + t(r[1], c[1]) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Texel `i` (row-major), linear.
    #[inline]
    pub fn texel(&self, i: usize) -> Vec3 {
        match &self.texels {
            Texels::Linear(v) => v[i],
            Texels::Srgb8(v) => {
                let table = srgb8_table();
                let [r, g, b] = v[i];
                Vec3::new(table[r as usize], table[g as usize], table[b as usize])
            }
        }
    }

    /// The largest texel in any channel.
    pub fn max_element(&self) -> f32 {
        match &self.texels {
            Texels::Linear(v) => v.iter().fold(0.0f32, |m, t| m.max(t.max_element())),
            // At most 1 by construction.
            Texels::Srgb8(_) => 1.0,
        }
    }

    /// Clamps every channel of every texel to at most 1.
    pub fn clamp_to_one(&mut self) {
        if let Texels::Linear(v) = &mut self.texels {
            for x in v {
                *x = x.min(Vec3::ONE);
            }
        }
    }
}

/// Clamps a reflectance texture's texels to 1 (with a warning).
pub(crate) fn check_reflectance_texture(t: &mut Texture, material: &str, warnings: &mut Vec<String>) {
    if t.max_element() > 1.0 {
        warnings.push(format!(
            "material '{material}': texture {} has texels above 1 (it would reflect more than it \
             receives); clamped to 1",
            t.name
        ));
        t.clamp_to_one();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Texture {
        // 4 × 2: red ramps along u, green marks the bottom row.
        let texels = (0..2)
            .flat_map(|y| (0..4).map(move |x| Vec3::new(x as f32, y as f32, 1.0)))
            .collect();
        Texture::from_texels("ramp".into(), 4, 2, texels)
    }

    #[test]
    fn texel_centres_read_their_texel_and_between_them_is_linear() {
        let t = ramp();
        // Centre of texel (1, 0): u = 1.5/4, v = 0.5/2.
        assert_eq!(t.sample(Vec2::new(1.5 / 4.0, 0.25)), Vec3::new(1.0, 0.0, 1.0));
        assert_eq!(t.sample(Vec2::new(2.5 / 4.0, 0.75)), Vec3::new(2.0, 1.0, 1.0));
        // A third of the way from texel 1 to texel 2, halfway down.
        let s = t.sample(Vec2::new((1.5 + 1.0 / 3.0) / 4.0, 0.5));
        assert!((s - Vec3::new(1.0 + 1.0 / 3.0, 0.5, 1.0)).abs().max_element() < 1e-5);
    }

    #[test]
    fn wrap_modes_read_what_they_say_outside_the_unit_square() {
        let mut t = ramp();
        // A quarter texel left of texel 0's centre, in row 0: repeat blends
        // in a quarter of texel 3.
        let u = 0.25 / 4.0;
        let v = 0.25;
        assert!((t.sample(Vec2::new(u, v)).x - 0.75).abs() < 1e-5);
        assert!((t.sample(Vec2::new(u + 3.0, v)).x - 0.75).abs() < 1e-4);
        t.wrap = [Wrap::Clamp; 2];
        assert_eq!(t.sample(Vec2::new(u, v)).x, 0.0);
        assert_eq!(t.sample(Vec2::new(-7.0, v)).x, 0.0);
        assert_eq!(t.sample(Vec2::new(9.0, v)).x, 3.0);
        t.wrap = [Wrap::Mirror; 2];
        assert_eq!(t.sample(Vec2::new(u, v)).x, 0.0);
        // Just past u = 1 the mirrored tile starts with texel 3 again.
        assert_eq!(t.sample(Vec2::new(1.0 + 0.5 / 4.0, v)).x, 3.0);
        assert_eq!(t.sample(Vec2::new(-0.5 / 4.0, v)).x, 0.0);
        assert_eq!(
            t.sample(Vec2::new(f32::NAN, v)).x,
            t.sample(Vec2::new(0.0, 0.0)).x
        );
    }

    #[test]
    fn srgb_decoding_matches_the_standard_s_breakpoints() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        // 0.5 encoded is 0.214 linear (IEC 61966-2-1).
        assert!((srgb_to_linear(0.5) - 0.21404).abs() < 1e-4);
        assert!((srgb_to_linear(0.04) - 0.04 / 12.92).abs() < 1e-7);
    }

    #[test]
    fn an_eight_bit_png_decodes_through_the_srgb_curve() {
        let mut png = Vec::new();
        let img = image::RgbImage::from_raw(2, 1, vec![255, 128, 0, 0, 0, 64]).expect("test input");
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("test input");
        let t = Texture::decode(Path::new("t.png"), &png).expect("test input");
        assert_eq!((t.width, t.height), (2, 1));
        assert!(matches!(t.texels, Texels::Srgb8(_)), "8-bit texels stay bytes");
        assert!((t.texel(0) - Vec3::new(1.0, srgb_to_linear(128.0 / 255.0), 0.0)).length() < 1e-6);
        assert!((t.texel(1).z - srgb_to_linear(64.0 / 255.0)).abs() < 1e-6);
        let bad = Texture::decode(Path::new("t.png"), b"not an image").expect_err("an error");
        assert!(bad.to_string().contains("t.png"), "{bad}");
    }

    #[test]
    fn sixteen_bit_pngs_are_srgb_and_radiance_hdr_is_linear() {
        let mut png = Vec::new();
        let img: image::ImageBuffer<image::Rgb<u16>, Vec<u16>> =
            image::ImageBuffer::from_raw(1, 1, vec![65535, 32768, 0]).expect("1x1");
        image::DynamicImage::ImageRgb16(img)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("encode");
        let t = Texture::decode(Path::new("t16.png"), &png).expect("16-bit png");
        assert!((t.texel(0) - Vec3::new(1.0, srgb_to_linear(32768.0 / 65535.0), 0.0)).length() < 1e-5);

        let mut hdr = Vec::new();
        image::codecs::hdr::HdrEncoder::new(&mut hdr)
            .encode(&[image::Rgb([0.25f32, 0.5, 0.75])], 1, 1)
            .expect("encode hdr");
        let t = Texture::decode(Path::new("t.hdr"), &hdr).expect("hdr");
        assert!(
            (t.texel(0) - Vec3::new(0.25, 0.5, 0.75)).length() < 1e-2,
            "{:?}",
            t.texel(0)
        );
    }
}
