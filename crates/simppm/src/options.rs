//! Checks of the render options that need more than the library's own
//! ([`crate::render::Renderer::new`]): the command line and the Python
//! module make them alike, with the same messages, before a render starts.

use crate::error::{Error, Result};
use crate::scene::Scene;

/// The longest light path `--max-depth` accepts, in bounces (far beyond
/// what any scene's light still carries after that many scatterings).
pub const MAX_DEPTH: u32 = 1024;

/// The largest `--radius` in absolute terms: its square, and the density
/// estimate's `1 / (π r²)`, stay well within 32-bit floats below it.
pub const MAX_RADIUS: f32 = 1e15;

/// The smallest `--gpu-memory`: far below it every search would be one
/// brute-force leaf (64K still searches small scenes in batches).
pub const MIN_GPU_MEMORY: u64 = 64 << 10;

/// `--radius r` positive, within [`MAX_RADIUS`] and within the scene
/// (named `scene_name` in the message): a radius larger than the scene's
/// bounding-box diagonal puts every photon in range of every query.
pub fn check_radius(r: f32, scene: &Scene, scene_name: &str) -> Result<()> {
    let size = f64::from((scene.bounds_max - scene.bounds_min).length());
    check_radius_within(r, size, scene_name)
}

/// [`check_radius`] for a scene of diagonal `size`.
fn check_radius_within(r: f32, size: f64, scene_name: &str) -> Result<()> {
    let fail = |m: String| Err(Error::Settings(m));
    if !(r.is_finite() && r > 0.0) {
        return fail(format!(
            "--radius must be a positive number of scene units, got {r}"
        ));
    }
    if r > MAX_RADIUS {
        return fail(format!(
            "--radius {r:e} is too large: at most {MAX_RADIUS:e} scene units (beyond, its square and the \
             density estimate's 1/(pi r^2) leave the range of 32-bit floats and the photons' light vanishes)"
        ));
    }
    if f64::from(r) > size {
        return fail(format!(
            "--radius {r} is larger than the scene {scene_name} (its bounding box's diagonal is {size:.6}): \
             every photon would be in range of every query; give at most {size:.6}"
        ));
    }
    Ok(())
}

/// A byte count as `--gpu-memory` takes it: a number with an optional K,
/// M, G or T suffix (powers of 1024; a trailing `B` or `iB` is accepted),
/// checked by [`check_memory_size`].
pub fn parse_memory_size(text: &str) -> Result<u64> {
    let t = text.trim();
    let t = t.strip_suffix("iB").or_else(|| t.strip_suffix('B')).unwrap_or(t);
    let (number, shift) = match t.chars().last().map(|c| c.to_ascii_uppercase()) {
        Some('K') => (&t[..t.len() - 1], 10),
        Some('M') => (&t[..t.len() - 1], 20),
        Some('G') => (&t[..t.len() - 1], 30),
        Some('T') => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| Error::Settings(format!("{text:?} is not a size (e.g. 512M, 4G, 1500000)")))?;
    check_memory_size(value * (1u64 << shift) as f64, &format!("{text:?}"))
}

/// `bytes` (shown as `shown` in the message) as a device memory budget: at
/// least [`MIN_GPU_MEMORY`], below 16 EiB.
pub fn check_memory_size(bytes: f64, shown: &str) -> Result<u64> {
    let fail = |m: String| Err(Error::Settings(m));
    if bytes.is_nan() || bytes < 1.0 {
        return fail(format!("{shown} is not a positive size"));
    }
    if bytes >= 1.8e19 {
        return fail(format!("{shown} is too large (at most 16E bytes)"));
    }
    if bytes < MIN_GPU_MEMORY as f64 {
        return fail(format!(
            "{shown} is too small: give the Vulkan search at least 64K (below, every search would be one \
             brute-force leaf)"
        ));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_within_f32_squares_and_the_scene() {
        assert!(check_radius_within(0.5, 2.0, "s.toml").is_ok());
        assert!(check_radius_within(2.0, 2.0, "s.toml").is_ok());
        let e = check_radius_within(2.5, 2.0, "s.toml")
            .expect_err("larger than the scene")
            .to_string();
        assert!(e.contains("s.toml") && e.contains("larger than the scene"), "{e}");
        let e = check_radius_within(3e38, 1e30, "s.toml")
            .expect_err("beyond f32 squares")
            .to_string();
        assert!(e.contains("at most 1e15"), "{e}");
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(check_radius_within(bad, 2.0, "s.toml").is_err(), "{bad}");
        }
    }

    #[test]
    fn memory_sizes_take_suffixes_and_refuse_what_cannot_be_a_budget() {
        assert_eq!(parse_memory_size("512M").ok(), Some(512 << 20));
        assert_eq!(parse_memory_size("4GiB").ok(), Some(4 << 30));
        assert_eq!(parse_memory_size(" 1500000 ").ok(), Some(1_500_000));
        assert_eq!(parse_memory_size("64k").ok(), Some(64 << 10));
        for bad in ["", "12X", "-1G", "0", "1K", "20000000T", "nan"] {
            assert!(parse_memory_size(bad).is_err(), "{bad:?}");
        }
        let e = parse_memory_size("12X").expect_err("not a size").to_string();
        assert!(e.contains("\"12X\" is not a size"), "{e}");
    }
}
