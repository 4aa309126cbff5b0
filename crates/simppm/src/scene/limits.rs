//! The limits a scene must keep (image size, emitted radiance and power).

/// Largest image side accepted.
pub const MAX_RESOLUTION: u32 = 16384;

/// The largest emitted radiance (per channel of `Ke`, and of the
/// background) a scene may have. Pixel sums are 64.64 fixed point
/// ([`crate::film`]): a pixel's sum over all passes overflows at 2^63 ≈ 9.2e18.
/// At 1e10 per pass that is 9e8 passes of a pixel that sees the light, and
/// still ~1e6 passes where noise in a caustic estimate peaks at a thousand
/// times the light's radiance. (`Ke 2e38` once rendered black, and `Ke 1e20`
/// saturated every pixel.)
pub const MAX_RADIANCE: f32 = 1e10;

/// The largest total emitted power (W) of a scene's lights: photon flux is
/// carried in 32-bit floats, whose range ends at 3.4e38.
pub const MAX_POWER: f64 = 1e30;
