//! Input files: every file a scene or a command reads goes through
//! [`read_file`], which reads only a regular file (a FIFO would stall the
//! load, `/dev/zero` would fill the memory), checks its size against a cap
//! for its format before reading a byte, and reads at most one byte more
//! than the cap (a file that grows while it is read is bounded too).
//!
//! Decoded images are bounded by their declared size (`check_pixels`)
//! before any pixel is decoded.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

const MIB: u64 = 1 << 20;
const GIB: u64 = 1 << 30;

/// A TOML scene description.
pub const MAX_TOML_BYTES: u64 = 16 * MIB;
/// An OBJ mesh (its indices are 32-bit: beyond this it could not be
/// indexed anyway).
pub const MAX_OBJ_BYTES: u64 = 4 * GIB;
/// An MTL material library.
pub const MAX_MTL_BYTES: u64 = 64 * MIB;
/// An image file (texture or environment map): an uncompressed float RGBA
/// image of [`MAX_PIXELS`] takes 4 GiB.
pub const MAX_IMAGE_BYTES: u64 = 4 * GIB + 16 * MIB;
/// A render state: its header and 48 bytes a pixel, for an image of
/// [`crate::scene::limits::MAX_RESOLUTION`]².
pub const MAX_STATE_BYTES: u64 = {
    let side = crate::scene::limits::MAX_RESOLUTION as u64;
    side * side * 48 + MIB
};

/// The most pixels a decoded image (texture or environment map) may have:
/// 2^28, a 16384 × 16384 image, or 32768 × 8192 (4 GiB as float RGBA).
pub const MAX_PIXELS: u64 = 1 << 28;

/// What a file that is not a regular file is, in words.
pub(crate) fn kind_of(file_type: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    if file_type.is_dir() {
        "a directory"
    } else if file_type.is_symlink() {
        "a symbolic link"
    } else if file_type.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

fn input_error(path: &Path, message: String) -> Error {
    Error::Input {
        path: path.to_owned(),
        message,
    }
}

/// Reads the whole of `path`, the `what` of the command (e.g. "OBJ mesh"),
/// which must be a regular file (a symbolic link to one is followed) of at
/// most `max_bytes` bytes.
pub fn read_file(path: &Path, what: &str, max_bytes: u64) -> Result<Vec<u8>> {
    if path.as_os_str().is_empty() {
        return Err(input_error(
            path,
            format!("the {what} is an empty path: name a file"),
        ));
    }
    let check = |meta: &std::fs::Metadata| -> Result<()> {
        if !meta.is_file() {
            return Err(input_error(
                path,
                format!("the {what} is {}, not a regular file", kind_of(meta.file_type())),
            ));
        }
        if meta.len() > max_bytes {
            return Err(too_large(path, what, meta.len(), max_bytes));
        }
        Ok(())
    };
    // Before opening: opening a FIFO would wait for a writer.
    check(&std::fs::metadata(path).map_err(|e| Error::io(path, e))?)?;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    // The file opened, which may have been swapped since.
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    check(&meta)?;
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large(path, what, bytes.len() as u64, max_bytes));
    }
    Ok(bytes)
}

fn too_large(path: &Path, what: &str, len: u64, max: u64) -> Error {
    input_error(
        path,
        format!(
            "the {what} is {} ({len} bytes or more), more than the {} a {what} may take",
            size(len),
            size(max)
        ),
    )
}

/// A byte count in words (`3.5 GiB`).
fn size(bytes: u64) -> String {
    let b = bytes as f64;
    if bytes >= GIB {
        format!("{:.1} GiB", b / GIB as f64)
    } else if bytes >= MIB {
        format!("{:.1} MiB", b / MIB as f64)
    } else {
        format!("{bytes} bytes")
    }
}

/// Checks an image's declared size (`what` names it, e.g. "texture")
/// before it is decoded: at least one pixel and at most [`MAX_PIXELS`].
pub(crate) fn check_pixels(path: &Path, what: &str, width: u64, height: u64) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::Image {
            path: path.to_owned(),
            message: format!("the {what} has no pixels ({width}x{height})"),
        });
    }
    let pixels = width.saturating_mul(height);
    if pixels > MAX_PIXELS {
        return Err(Error::Image {
            path: path.to_owned(),
            message: format!(
                "the {what} is {width}x{height} pixels ({pixels}), more than the {MAX_PIXELS} (2^28, \
                 16384x16384) an image may have: scale it down"
            ),
        });
    }
    Ok(())
}

/// Decoder limits for an image whose declared size passed
/// [`check_pixels`]: its own size in float RGBA, twice over (the decoded
/// image and one conversion), in place of the `image` crate's fixed
/// 512 MiB (which refuses a 16384 × 8192 Radiance HDR map).
pub(crate) fn decoder_limits(width: u32, height: u32) -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    limits.max_alloc = Some(u64::from(width) * u64::from(height) * 16 * 2 + 64 * MIB);
    limits
}

/// Decodes an image file's bytes with the `image` crate (format
/// `format`, or recognised by its content), its declared size checked
/// first and the decoder's memory bounded by it.
pub(crate) fn decode_image(
    path: &Path,
    what: &str,
    bytes: &[u8],
    format: Option<image::ImageFormat>,
) -> Result<image::DynamicImage> {
    let fail = |message: String| Error::Image {
        path: path.to_owned(),
        message,
    };
    let reader = || -> Result<image::ImageReader<std::io::Cursor<&[u8]>>> {
        let cursor = std::io::Cursor::new(bytes);
        match format {
            Some(f) => Ok(image::ImageReader::with_format(cursor, f)),
            None => image::ImageReader::new(cursor)
                .with_guessed_format()
                .map_err(|e| fail(format!("cannot read it as a {what}: {e}"))),
        }
    };
    let (width, height) = reader()?
        .into_dimensions()
        .map_err(|e| fail(format!("cannot read it as a {what}: {e}")))?;
    check_pixels(path, "image", width.into(), height.into())?;
    let mut r = reader()?;
    r.limits(decoder_limits(width, height));
    r.decode()
        .map_err(|e| fail(format!("cannot read it as a {what}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_file_is_read_within_its_cap() {
        let dir = tempfile::tempdir().expect("tempdir");
        let f = dir.path().join("a.obj");
        std::fs::write(&f, b"0123456789").expect("write");
        assert_eq!(read_file(&f, "OBJ mesh", 10).expect("fits"), b"0123456789");
        let e = read_file(&f, "OBJ mesh", 9).expect_err("too large");
        assert!(e.to_string().contains("a.obj: the OBJ mesh is 10 bytes"), "{e}");
        let e = read_file(&dir.path().join("none.obj"), "OBJ mesh", 9).expect_err("missing");
        assert!(e.to_string().contains("none.obj: No such file"), "{e}");
        let e = read_file(Path::new(""), "environment map", 9).expect_err("empty");
        assert!(e.to_string().contains("empty path"), "{e}");
    }

    #[test]
    fn special_files_are_refused_before_a_byte_is_read() {
        let dir = tempfile::tempdir().expect("tempdir");
        let e = read_file(dir.path(), "OBJ mesh", 1 << 20).expect_err("dir");
        assert!(
            e.to_string().contains("is a directory, not a regular file"),
            "{e}"
        );
        #[cfg(unix)]
        {
            // /dev/zero would never end; refused at once, whatever the cap.
            let e = read_file(Path::new("/dev/zero"), "environment map", u64::MAX).expect_err("device");
            assert!(
                e.to_string()
                    .contains("/dev/zero: the environment map is a character device"),
                "{e}"
            );
            // A FIFO with no writer would stall an open: refused before it.
            let fifo = dir.path().join("p.toml");
            let made = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .expect("mkfifo");
            assert!(made.success());
            let e = read_file(&fifo, "scene file", 1 << 20).expect_err("fifo");
            assert!(e.to_string().contains("is a FIFO (named pipe)"), "{e}");
            // A symbolic link to a regular file is followed.
            let f = dir.path().join("f.mtl");
            std::fs::write(&f, b"x").expect("write");
            let link = dir.path().join("l.mtl");
            std::os::unix::fs::symlink(&f, &link).expect("symlink");
            assert_eq!(read_file(&link, "MTL", 1).expect("link"), b"x");
        }
    }

    #[test]
    fn declared_image_sizes_are_bounded_before_decoding() {
        let p = Path::new("big.hdr");
        check_pixels(p, "environment map", 16384, 8192).expect("16384x8192 fits");
        check_pixels(p, "environment map", 16384, 16384).expect("2^28 fits");
        let e = check_pixels(p, "texture", 16384, 16385).expect_err("beyond");
        assert!(
            e.to_string()
                .contains("big.hdr: the texture is 16384x16385 pixels"),
            "{e}"
        );
        let e = check_pixels(p, "texture", 0, 5).expect_err("empty");
        assert!(e.to_string().contains("no pixels"), "{e}");
        // The decoder may hold a 16384x8192 float image (the image crate's
        // default, 512 MiB, would refuse it).
        let l = decoder_limits(16384, 8192);
        assert!(l.max_alloc.expect("a cap") >= 16384 * 8192 * 16);
        // A Radiance HDR header declaring 100000 x 100000 pixels (no data)
        // is refused by its size, not by an allocation.
        let header = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n";
        let e =
            decode_image(p, "environment map", header, Some(image::ImageFormat::Hdr)).expect_err("too large");
        assert!(e.to_string().contains("100000x100000 pixels"), "{e}");
    }

    /// A Radiance HDR map whose float pixels take more than the `image`
    /// crate's default 512 MiB (8192 x 5600 x 12 bytes = 525 MiB) decodes.
    #[test]
    fn an_hdr_map_beyond_the_image_crates_default_limit_decodes() {
        let (w, h) = (8192u32, 5600u32);
        let row = vec![image::Rgb([0.25f32, 0.5, 1.0]); w as usize];
        let mut hdr = Vec::new();
        {
            let enc = image::codecs::hdr::HdrEncoder::new(&mut hdr);
            let pixels: Vec<image::Rgb<f32>> = row.iter().copied().cycle().take((w * h) as usize).collect();
            enc.encode(&pixels, w as usize, h as usize).expect("encode");
        }
        assert!(
            image::load_from_memory_with_format(&hdr, image::ImageFormat::Hdr).is_err(),
            "the crate's default refuses it"
        );
        let image = decode_image(
            Path::new("sky.hdr"),
            "Radiance HDR image",
            &hdr,
            Some(image::ImageFormat::Hdr),
        )
        .expect("decodes");
        assert_eq!((image.width(), image.height()), (w, h));
    }
}
