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
    /// The scene's bounding sphere (shadow rays end beyond it, photons
    /// start just outside it).
    centre: Vec3,
    radius: f32,
    /// The scene's bounding box, relative to `centre`: each photon starts
    /// in the rectangle that covers its shadow along the photon's
    /// direction ([`Environment::footprint`]).
    half_extent: Vec3,
    /// The light-choice weight ([`Environment::weight`]).
    weight: f64,
}

/// Directions [`Environment::weight`] averages the footprint over.
const WEIGHT_SAMPLES: u64 = 4096;

/// Luminance of linear Rec. 709 RGB.
fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl Environment {
    /// An environment of `width × height` pixels of radiance (row 0 at the
    /// top; a constant colour is 1 × 1), rotated by `rotation` radians
    /// about +y, around a scene whose bounding box is `bounds_min` to
    /// `bounds_max`. Pixels must be finite and non-negative.
    pub fn new(
        pixels: Vec<Vec3>,
        width: usize,
        height: usize,
        rotation: f32,
        bounds_min: Vec3,
        bounds_max: Vec3,
    ) -> Self {
        let centre = (bounds_min + bounds_max) * 0.5;
        // At least a millimetre across, so that a flat or empty box still
        // has an area to start photons from.
        let half_extent = ((bounds_max - bounds_min) * 0.5).max(Vec3::splat(5e-4));
        let radius = half_extent.length();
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
        let mut env = Self {
            pixels,
            width,
            height,
            rotation,
            rows,
            columns,
            centre,
            radius,
            half_extent,
            weight: 0.0,
        };
        env.weight = env.footprint_weight();
        env
    }

    /// The rectangle, in the plane through the centre facing `d` (unit) and
    /// in the axes `basis(d)`, that covers the scene's bounding box seen
    /// along `d`: its lower corner and its two sides (a hair wide of the
    /// box, against rounding). Every ray along `-d` that meets the scene
    /// crosses it.
    fn footprint(&self, d: Vec3) -> (Vec3, Vec3, [f32; 2], [f32; 2]) {
        let (t, b) = basis(d);
        // The box's projection onto an axis `a` reaches `Σ |a_i| h_i` each
        // side of the centre.
        let reach = |a: Vec3| a.abs().dot(self.half_extent) * 1.001;
        let (rt, rb) = (reach(t), reach(b));
        (t, b, [-rt, -rb], [2.0 * rt, 2.0 * rb])
    }

    /// The area of the rectangle photons along `-d` start from
    /// ([`Environment::emit`]).
    pub fn footprint_area(&self, d: Vec3) -> f32 {
        let (_, _, _, [w, h]) = self.footprint(d);
        w * h
    }

    /// The far end of a shadow ray from `x` towards the environment in
    /// direction `w` (beyond the scene's bounding sphere).
    pub fn far_point(&self, x: Vec3, w: Vec3) -> Vec3 {
        x + w * (2.0 * self.radius + (x - self.centre).length())
    }

    /// `∫ L(d) A(d) dω / π`, per channel mean, with `A(d)` the footprint's
    /// area: the flux through the rectangles that cover the scene's
    /// bounding box, estimated from a fixed
    /// set of directions drawn as the photons draw theirs (a light-choice
    /// weight needs only be positive where the light is: the photons'
    /// flux divides by the choice probability, whatever it is).
    fn footprint_weight(&self) -> f64 {
        let mut sum = 0.0f64;
        for i in 0..WEIGHT_SAMPLES {
            let mut s = PathSampler::new(i, 0x0e4f_0001);
            let Some((d, pdf)) = self.sample_direction(&mut s) else {
                continue;
            };
            if !(pdf > 0.0 && pdf.is_finite()) {
                continue;
            }
            let (_, _, _, [w, h]) = self.footprint(d);
            let l = self.radiance(d);
            sum += f64::from((l.x + l.y + l.z) / 3.0 * w * h / pdf);
        }
        sum / WEIGHT_SAMPLES as f64 / std::f64::consts::PI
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
    /// the rectangles that cover the scene's bounding box, `∫ L(d) A(d) dω`
    /// with `A(d)` the area of the box's footprint seen along `d`, over π (estimated from a fixed
    /// set of directions).
    pub fn weight(&self) -> f64 {
        self.weight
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

    /// A photon from the environment: it starts just outside the bounding
    /// sphere, in the rectangle that covers the scene's bounding box seen
    /// along the chosen direction, and
    /// travels into the scene; flux / pdf of (origin, direction). (A disc
    /// covering the bounding sphere, as pbrt-v4 and Mitsuba emit from,
    /// is larger: the photons through its rim miss the scene.)
    pub fn emit(&self, s: &mut PathSampler) -> Option<crate::lights::delta::Emission> {
        let (d, pdf) = self.sample_direction(s)?;
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let (t, b, [t0, b0], [w, h]) = self.footprint(d);
        let [a, c] = s.next2();
        Some(crate::lights::delta::Emission {
            origin: self.centre + d * (self.radius * 1.01) + t * (t0 + w * a) + b * (b0 + h * c),
            direction: -d,
            flux: self.radiance(d) * (w * h / pdf),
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
        let env = Environment::new(pixels, w, h, 0.7, Vec3::splat(-0.5), Vec3::splat(0.5));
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

    /// Photons from the footprint rectangles carry the right flux: through
    /// a small disc facing up inside a flat box they deliver
    /// `area · ∫ L cosθ dω` over the upper hemisphere, for a constant
    /// colour (`π L`) and for a map (integrated over its pixels), and they
    /// all start outside the bounding sphere.
    #[test]
    fn photons_from_the_footprint_deliver_the_irradiance() {
        let (w, h) = (32, 16);
        let map: Vec<Vec3> = (0..w * h)
            .map(|i| Vec3::splat(if i % 11 == 0 { 9.0 } else { 0.2 + (i % 3) as f32 }))
            .collect();
        let (lo, hi) = (Vec3::new(-2.0, -0.1, -1.0), Vec3::new(2.0, 0.1, 1.0));
        for (name, env) in [
            (
                "constant",
                Environment::new(vec![Vec3::splat(0.8)], 1, 1, 0.0, lo, hi),
            ),
            ("map", Environment::new(map, w, h, 0.3, lo, hi)),
        ] {
            // ∫ L cosθ dω over the upper hemisphere, by a fine midpoint rule.
            let n = 400;
            let mut expected = 0.0f64;
            for i in 0..n {
                for j in 0..4 * n {
                    let theta = (i as f32 + 0.5) / n as f32 * PI / 2.0;
                    let phi = (j as f32 + 0.5) / (4 * n) as f32 * 2.0 * PI;
                    let d = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
                    let l = env.radiance(d);
                    let d_omega = theta.sin() * (PI / 2.0 / n as f32) * (2.0 * PI / (4 * n) as f32);
                    expected += f64::from((l.x + l.y + l.z) / 3.0 * theta.cos() * d_omega);
                }
            }
            // A disc near the box's corner, where only rays through the
            // rectangles' edges reach.
            let (centre, r) = (Vec3::new(1.6, 0.0, 0.6), 0.3f32);
            let area = f64::from(PI * r * r);
            let photons = 400_000u64;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for i in 0..photons {
                let mut s = PathSampler::new(i, 17);
                let Some(e) = env.emit(&mut s) else { continue };
                assert!(
                    (e.origin - env.centre).length() > env.radius,
                    "{name}: starts inside"
                );
                // Down through the plane y = 0 within the disc.
                if e.direction.y < 0.0 {
                    let t = -e.origin.y / e.direction.y;
                    let p = e.origin + e.direction * t - centre;
                    if p.x * p.x + p.z * p.z < r * r {
                        let x = f64::from((e.flux.x + e.flux.y + e.flux.z) / 3.0) / area;
                        sum += x;
                        sum2 += x * x;
                    }
                }
            }
            let n = photons as f64;
            let estimate = sum / n;
            let standard_error = ((sum2 / n - estimate * estimate) / n).sqrt();
            assert!(
                (estimate - expected).abs() < 4.0 * standard_error + 0.005 * expected,
                "{name}: photons deliver {estimate} ± {standard_error}, the closed form {expected}"
            );
        }
    }

    /// The footprint covers the box: every corner of the bounding box,
    /// projected along `d` onto the footprint's plane, lies inside the
    /// rectangle, and the plane lies outside the bounding sphere, for
    /// directions all round (and along the axes, where `basis` turns).
    #[test]
    fn the_footprint_covers_the_box_from_every_direction() {
        let (lo, hi) = (Vec3::new(-2.0, -0.1, -1.0), Vec3::new(3.0, 0.4, 1.5));
        let env = Environment::new(vec![Vec3::ONE], 1, 1, 0.0, lo, hi);
        let mut dirs: Vec<Vec3> = (0..20_000u64)
            .map(|i| {
                let mut s = PathSampler::new(i, 5);
                env.sample_direction(&mut s).expect("a direction").0
            })
            .collect();
        dirs.extend([Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z]);
        for d in dirs {
            let (t, b, [t0, b0], [w, h]) = env.footprint(d);
            assert!(
                env.radius * 1.01 > (hi - lo).length() * 0.5,
                "plane inside the box"
            );
            for k in 0..8 {
                let corner = Vec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                ) - env.centre;
                let (u, v) = (corner.dot(t), corner.dot(b));
                assert!(
                    u >= t0 && u <= t0 + w && v >= b0 && v <= b0 + h,
                    "corner {k} at ({u}, {v}) outside [{t0}, {}] × [{b0}, {}] for {d}",
                    t0 + w,
                    b0 + h
                );
            }
            // Tight: some corner reaches each side within the margin.
            let reach = |a: Vec3| {
                (0..8)
                    .map(|k| {
                        let c = Vec3::new(
                            if k & 1 == 0 { lo.x } else { hi.x },
                            if k & 2 == 0 { lo.y } else { hi.y },
                            if k & 4 == 0 { lo.z } else { hi.z },
                        ) - env.centre;
                        c.dot(a)
                    })
                    .fold(f32::MIN, f32::max)
            };
            assert!(
                reach(t) > 0.99 * (t0 + w) && reach(b) > 0.99 * (b0 + h),
                "loose for {d}"
            );
        }
    }
}
