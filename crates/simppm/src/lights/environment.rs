//! The environment light: radiance arriving from infinitely far away in
//! every direction, a constant colour or an equirectangular map (EXR or
//! Radiance HDR),
//! seen by camera rays that leave the scene and lighting it through
//! next-event estimation and photons.
//!
//! The map is piecewise constant over its pixels (no filtering), so the
//! radiance looked up and the density it is sampled with agree exactly:
//! directions are drawn by pixel in proportion to luminance × the pixel's
//! solid angle, uniformly within the pixel. Map coordinates: `u`
//! (columns, left to right) is the azimuth φ about +y, from −z turning
//! towards +x, plus the rotation; `v` (rows, top to bottom) is the polar
//! angle θ from +y, so the top row is the sky overhead.

use crate::sampling::{basis, Distribution, PathSampler};
use glam::Vec3;
use std::f32::consts::PI;

/// The environment of a scene.
#[derive(Clone, Debug)]
pub struct Environment {
    /// The map's pixels (row 0 at the top), already scaled; one pixel for a
    /// constant colour.
    pixels: Vec<Vec3>,
    width: usize,
    height: usize,
    /// Rotation about +y (radians).
    rotation: f32,
    /// Pixel choice for sampling: rows (marginal), then within each row.
    rows: Distribution,
    columns: Vec<Distribution>,
    /// ∫ L dω per channel mean (W/m²/sr · sr).
    integral: f64,
    /// The scene's bounding sphere, which photons cover.
    centre: Vec3,
    radius: f32,
}

/// Luminance of linear Rec. 709 RGB.
fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl Environment {
    /// An environment of `width × height` pixels of radiance (row 0 at the
    /// top; a constant colour is 1 × 1), rotated by `rotation` radians
    /// about +y, around a scene of bounding sphere `centre`, `radius`.
    /// Pixels must be finite and non-negative.
    pub fn new(
        pixels: Vec<Vec3>,
        width: usize,
        height: usize,
        rotation: f32,
        centre: Vec3,
        radius: f32,
    ) -> Self {
        debug_assert_eq!(pixels.len(), width * height);
        let row_sin = |y: usize| ((y as f32 + 0.5) / height as f32 * PI).sin();
        // Constant colour: uniform in solid angle (1 × 1 map: sinθ at the
        // equator, a uniform row, a uniform column — the sinθ of the
        // direction is applied in the density, so it stays uniform).
        let weight = |x: usize, y: usize| {
            let l = luminance(pixels[y * width + x]).max(0.0);
            // Never zero where there is light in some channel.
            let l = if l > 0.0 || pixels[y * width + x].max_element() <= 0.0 {
                l
            } else {
                pixels[y * width + x].max_element()
            };
            f64::from(l * row_sin(y))
        };
        let columns: Vec<Distribution> = (0..height)
            .map(|y| Distribution::new((0..width).map(|x| weight(x, y))))
            .collect();
        let rows = Distribution::new(columns.iter().map(Distribution::total));
        // ∫ L dω = Σ L · (2π/W) · (π/H) · sinθ (midpoint rule in θ).
        let d_omega = f64::from(2.0 * PI / width as f32 * PI / height as f32);
        let integral = if width * height == 1 {
            f64::from((pixels[0].x + pixels[0].y + pixels[0].z) / 3.0) * 4.0 * std::f64::consts::PI
        } else {
            (0..height)
                .flat_map(|y| (0..width).map(move |x| (x, y)))
                .map(|(x, y)| {
                    let p = pixels[y * width + x];
                    f64::from((p.x + p.y + p.z) / 3.0 * row_sin(y)) * d_omega
                })
                .sum()
        };
        Self {
            pixels,
            width,
            height,
            rotation,
            rows,
            columns,
            integral,
            centre,
            radius,
        }
    }

    /// Whether this is a single colour.
    fn constant(&self) -> bool {
        self.width * self.height == 1
    }

    /// Map coordinates in [0, 1)² of direction `d` (unit).
    fn uv(&self, d: Vec3) -> (f32, f32) {
        let theta = (d.x * d.x + d.z * d.z).sqrt().atan2(d.y);
        let phi = d.x.atan2(-d.z) - self.rotation;
        let u = (phi / (2.0 * PI)).rem_euclid(1.0);
        (u, theta / PI)
    }

    /// The pixel of map coordinates `(u, v)`.
    fn pixel(&self, u: f32, v: f32) -> (usize, usize) {
        let x = ((u * self.width as f32) as usize).min(self.width - 1);
        let y = ((v * self.height as f32) as usize).min(self.height - 1);
        (x, y)
    }

    /// Radiance arriving along `-d`, i.e. seen looking in direction `d`.
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        if self.constant() {
            return self.pixels[0];
        }
        let (u, v) = self.uv(d);
        let (x, y) = self.pixel(u, v);
        self.pixels[y * self.width + x]
    }

    /// Emitted power divided by π, per channel mean (the light-choice weight
    /// in the units of an area light's `area · mean(Ke)`): the flux through
    /// a disc of the bounding sphere's radius, `πR² ∫ L dω`, over π.
    pub fn weight(&self) -> f64 {
        f64::from(self.disc_radius()).powi(2) * self.integral
    }

    fn disc_radius(&self) -> f32 {
        self.radius * 1.01
    }

    /// A direction to look in (towards the light) and its density in solid
    /// angle.
    pub fn sample_direction(&self, s: &mut PathSampler) -> Option<(Vec3, f32)> {
        let [a, b] = s.next2();
        let [c, e] = s.next2();
        if self.constant() {
            let z = 1.0 - 2.0 * a;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * b;
            return Some((Vec3::new(r * phi.cos(), z, r * phi.sin()), 1.0 / (4.0 * PI)));
        }
        let (y, py) = self.rows.sample(a);
        let (x, px) = self.columns[y].sample(b);
        let u = (x as f32 + c) / self.width as f32;
        let v = (y as f32 + e) / self.height as f32;
        let theta = v * PI;
        let sin_t = theta.sin();
        if sin_t <= 0.0 {
            return None;
        }
        let phi = u * 2.0 * PI + self.rotation;
        let d = Vec3::new(sin_t * phi.sin(), theta.cos(), -sin_t * phi.cos());
        let pdf = (py * px) as f32 * (self.width * self.height) as f32 / (2.0 * PI * PI * sin_t);
        Some((d, pdf))
    }

    /// The density in solid angle with which [`Environment::sample_direction`]
    /// picks `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        if self.constant() {
            return 1.0 / (4.0 * PI);
        }
        let (u, v) = self.uv(d);
        let (x, y) = self.pixel(u, v);
        // From x and z, not 1 − y²: precise near the poles.
        let sin_t = (d.x * d.x + d.z * d.z).sqrt() / d.length();
        if sin_t <= 0.0 {
            return 0.0;
        }
        let p = self.rows.pdf(y) * self.columns[y].pdf(x);
        p as f32 * (self.width * self.height) as f32 / (2.0 * PI * PI * sin_t)
    }

    /// The density in solid angle with which [`Environment::incident`] about
    /// normal `n` draws direction `d`.
    pub fn sampling_pdf(&self, d: Vec3, n: Vec3) -> f32 {
        if self.constant() {
            d.dot(n).max(0.0) / PI
        } else {
            self.pdf(d)
        }
    }

    /// A light sample for a point `x` with unit shading normal `n`: the
    /// direction towards the light, `L · (1/pdf)` (to be multiplied by the
    /// cosine), and the far end of the shadow ray. A constant environment
    /// is sampled by the cosine about `n` (its light sample is then exact
    /// but for the visibility).
    pub fn incident(&self, x: Vec3, n: Vec3, s: &mut PathSampler) -> Option<(Vec3, Vec3, Vec3)> {
        let (w, l_over_pdf) = if self.constant() {
            let d = crate::sampling::cosine_hemisphere(n, s.next2());
            let _ = s.next2();
            let cos = d.dot(n);
            if cos <= 0.0 {
                return None;
            }
            (d, self.pixels[0] * (PI / cos))
        } else {
            let (d, pdf) = self.sample_direction(s)?;
            if !(pdf > 0.0 && pdf.is_finite()) {
                return None;
            }
            (d, self.radiance(d) / pdf)
        };
        let far = x + w * (2.0 * self.radius + (x - self.centre).length());
        Some((w, l_over_pdf, far))
    }

    /// A photon from the environment: it starts on a disc facing the chosen
    /// direction just outside the bounding sphere and travels into the
    /// scene; flux / pdf of (origin, direction).
    pub fn emit(&self, s: &mut PathSampler) -> Option<crate::lights::delta::Emission> {
        let (d, pdf) = self.sample_direction(s)?;
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let r = self.disc_radius();
        let (t, b) = basis(d);
        let [a, c] = s.next2();
        let rho = r * a.sqrt();
        let phi = 2.0 * PI * c;
        Some(crate::lights::delta::Emission {
            origin: self.centre + d * r + (t * phi.cos() + b * phi.sin()) * rho,
            direction: -d,
            flux: self.radiance(d) * (PI * r * r / pdf),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sampled density is the evaluated one, and it integrates to 1.
    #[test]
    fn sampled_directions_have_the_evaluated_density() {
        let (w, h) = (16, 8);
        let pixels: Vec<Vec3> = (0..w * h)
            .map(|i| Vec3::splat(if i % 7 == 0 { 20.0 } else { 0.5 + (i % 5) as f32 }))
            .collect();
        let env = Environment::new(pixels, w, h, 0.7, Vec3::ZERO, 1.0);
        let mut total = 0.0f64;
        let n = 20_000u64;
        for i in 0..n {
            let mut s = PathSampler::new(i, 3);
            let (d, pdf) = env.sample_direction(&mut s).expect("a direction");
            assert!((d.length() - 1.0).abs() < 1e-4);
            let eval = env.pdf(d);
            assert!(
                (eval - pdf).abs() <= 2e-3 * pdf,
                "sampled {pdf}, evaluated {eval} at {d}"
            );
            // ∫ f dω estimated with f = 1: the mean of 1/pdf is 4π.
            total += 1.0 / f64::from(pdf);
        }
        let estimate = total / n as f64;
        assert!(
            (estimate - 4.0 * std::f64::consts::PI).abs() < 0.03 * 4.0 * std::f64::consts::PI,
            "{estimate}"
        );
    }
}
