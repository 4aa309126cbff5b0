//! Vertex connection and merging (`--integrator vcm`): per pass, light
//! paths and one camera path per pixel, every full path they can make
//! weighed against every other way of making it by multiple importance
//! sampling ([`mis`]; Georgiev et al. 2012, Hachisuka et al. 2012).
//!
//! The techniques, each on the vertices where it can act (mirrors and
//! smooth glass scatter, nothing connects or merges there):
//!
//! - a camera path finding emission (an area light, the environment),
//! - a light sample at each camera vertex,
//! - a connection of each camera vertex with each vertex of one light path
//!   (pixel `p`'s camera path with light path `p mod N_L`),
//! - each light vertex connected to the camera (light tracing: splats
//!   added to the pixels in light-path order, so the image does not
//!   depend on the thread count),
//! - each camera vertex merged with the light vertices within the pass's
//!   radius, through the simultaneous range search: the camera vertices
//!   are the queries (their index in the query's `pixel` word), the light
//!   vertices the photons (their index in the reserved word), and the
//!   search's weighted leaves evaluate the camera vertex's BSDF and the
//!   pair's weight.
//!
//! The radius shrinks pass by pass as the photon mapper's does, so merging
//! (biased, consistent) takes ever less of the weight where the other
//! techniques converge, and carries the paths only it can find (caustics
//! seen through specular surfaces, lamps behind glass).

pub mod bsdf;
pub mod lights;
pub mod mis;
#[cfg(test)]
mod tests;

use crate::integrators::path::camera_ray;
use crate::integrators::vertex::PathRay;
use crate::sampling::{hash_words, PathSampler};
use crate::scene::Scene;
use bsdf::{specular_bounce, VertexBsdf};
use glam::Vec3;
use lights::{area_hit, emit, environment_hit, sample_direct};
use mis::{
    camera_weight, connection_weight, hit_weight, light_sample_weight, merge_weight, Factors, LightPartial,
    Mask, Partial,
};
use rayon::prelude::*;
use simppm_search::{Photon, Query, SearchParams, SearchStats, NORMAL_COS2_MIN};
use std::time::{Duration, Instant};

/// Domain-separation tags of the camera and light paths' sample streams.
const CAMERA_STREAM: u32 = 0x0076_c3ca;
const LIGHT_STREAM: u32 = 0x0076_c311;
/// Light paths traced per parallel task (fixed: the vertex and splat
/// order does not depend on the thread count).
const LIGHT_CHUNK: usize = 1024;
/// A camera path's Russian roulette starts after this many non-specular
/// bounces (as the path tracer's).
const ROULETTE_AFTER: u32 = 3;

/// Whether `x` is positive (not for NaN).
#[inline]
fn positive(x: f32) -> bool {
    x > 0.0
}

/// The merging radius r0 by default: two pixels' footprint at the
/// distance the camera looks at. Merging then carries what only it can
/// (caustics seen through mirrors and glass) without blurring it beyond a
/// pixel or two, and costs little where connections do the work. Measured
/// on cornell-box (256 × 256, footprint 0.011), rel MSE at 30 s: r0 0.01
/// 4.5e-4, 0.004 5.4e-4; the photon mapper's default there (0.054, five
/// pixels) 5.0e-4 at 60 s, its luminance 0.6% low (merging's bias at the
/// walls' edges).
pub fn default_radius(scene: &Scene) -> f32 {
    let cam = &scene.camera;
    2.0 * cam.pixel_footprint((cam.look_at - cam.eye).length())
}

/// What shapes a pass besides the scene.
#[derive(Clone, Copy, Debug)]
pub struct VcmSettings {
    /// Seed of the render.
    pub seed: u32,
    /// Longest path in bounces (scattering events between light and eye).
    pub max_depth: u32,
    /// The pass's merging radius.
    pub radius: f32,
    /// Light paths per pass, `N_L`.
    pub light_paths: usize,
}

/// A light path's vertex on a non-specular surface.
#[derive(Clone, Copy, Debug)]
pub struct LightVertex {
    /// Its scattering.
    pub bsdf: VertexBsdf,
    /// The unit direction back towards the light.
    pub wl: Vec3,
    /// The path's weight arriving here (one path's flux over its density).
    pub weight: Vec3,
    /// The partial MIS weights arriving here.
    pub partial: LightPartial,
    /// Scattering events between the light and here.
    pub depth: u32,
}

/// A camera path's vertex on a non-specular surface, where it merges.
#[derive(Clone, Copy, Debug)]
struct CameraVertex {
    bsdf: VertexBsdf,
    /// The unit direction back towards the eye.
    we: Vec3,
    weight: Vec3,
    partial: Partial,
    depth: u32,
    pixel: u32,
}

/// What one pass produced.
#[derive(Debug, Default)]
pub struct VcmPass {
    /// Per-pixel estimate of the pass.
    pub values: Vec<[f32; 3]>,
    /// Light vertices stored (the photons merged).
    pub light_vertices: usize,
    /// Camera vertices that merged (the queries).
    pub camera_vertices: usize,
    /// Time tracing light paths (light tracing included).
    pub light_time: Duration,
    /// Time tracing camera paths (light samples and connections included).
    pub camera_time: Duration,
    /// Time merging.
    pub merge_time: Duration,
    /// The merging search's statistics.
    pub search_stats: SearchStats,
}

/// The pass's light paths: vertices in path order, where each path's
/// vertices end, and the light-tracing splats.
struct LightPaths {
    vertices: Vec<LightVertex>,
    ends: Vec<u32>,
}

impl LightPaths {
    fn path(&self, i: usize) -> &[LightVertex] {
        let start = if i == 0 { 0 } else { self.ends[i - 1] as usize };
        &self.vertices[start..self.ends[i] as usize]
    }
}

/// Renders pass `pass`, each pixel with the techniques of its mask in
/// `masks` (one per pixel; with neither connections nor merging anywhere,
/// no light path is traced).
///
/// # Panics
/// Where `masks` is not one per pixel.
pub fn vcm_pass(scene: &Scene, pass: u32, settings: &VcmSettings, masks: &[Mask]) -> VcmPass {
    assert_eq!(masks.len(), scene.camera.pixels(), "one mask per pixel");
    let f = Factors::new(settings.radius, settings.light_paths);
    let ctx = Context {
        scene,
        settings,
        f,
        masks,
    };
    let t = Instant::now();
    let (paths, splats) = if masks.iter().any(|m| m.connect || m.merge) {
        ctx.light_paths(pass)
    } else {
        (
            LightPaths {
                vertices: Vec::new(),
                ends: vec![0; settings.light_paths],
            },
            Vec::new(),
        )
    };
    let light_time = t.elapsed();

    let t = Instant::now();
    let cam = &scene.camera;
    let width = cam.width as usize;
    let rows: Vec<(Vec<[f32; 3]>, Vec<CameraVertex>)> = (0..cam.height as usize)
        .into_par_iter()
        .map(|y| {
            let mut merges = Vec::new();
            let row = (0..width)
                .map(|x| {
                    let pixel = y * width + x;
                    let mut s = PathSampler::new(
                        u64::from(pass),
                        hash_words(&[settings.seed, CAMERA_STREAM, pixel as u32]),
                    );
                    let light = paths.path(pixel % settings.light_paths);
                    ctx.camera_path(pixel, x, y, light, &mut s, &mut merges)
                        .to_array()
                })
                .collect();
            (row, merges)
        })
        .collect();
    let mut values = Vec::with_capacity(cam.pixels());
    let mut cams = Vec::new();
    for (row, merges) in rows {
        values.extend(row);
        cams.extend(merges);
    }
    let camera_time = t.elapsed();

    let t = Instant::now();
    let search_stats = if !cams.is_empty() {
        ctx.merge(&cams, &paths.vertices, &mut values)
    } else {
        SearchStats::default()
    };
    let merge_time = t.elapsed();

    let t = Instant::now();
    for chunk in &splats {
        for &(pixel, v) in chunk {
            let p = &mut values[pixel as usize];
            for c in 0..3 {
                p[c] += v[c];
            }
        }
    }
    VcmPass {
        values,
        light_vertices: paths.vertices.len(),
        camera_vertices: cams.len(),
        light_time: light_time + t.elapsed(),
        camera_time,
        merge_time,
        search_stats,
    }
}

/// A pass's shared inputs.
struct Context<'a> {
    scene: &'a Scene,
    settings: &'a VcmSettings,
    f: Factors,
    masks: &'a [Mask],
}

impl Context<'_> {
    /// Traces the pass's light paths: their vertices, and per chunk of
    /// paths the light-tracing splats in path order.
    #[allow(clippy::type_complexity)]
    fn light_paths(&self, pass: u32) -> (LightPaths, Vec<Vec<(u32, [f32; 3])>>) {
        let n = self.settings.light_paths;
        let seed = hash_words(&[self.settings.seed, LIGHT_STREAM, pass]);
        let chunks: Vec<(Vec<LightVertex>, Vec<u32>, Vec<(u32, [f32; 3])>)> = (0..n.div_ceil(LIGHT_CHUNK))
            .into_par_iter()
            .map(|c| {
                let (mut vertices, mut ends, mut splats) = (Vec::new(), Vec::new(), Vec::new());
                for i in c * LIGHT_CHUNK..((c + 1) * LIGHT_CHUNK).min(n) {
                    let mut s = PathSampler::new(i as u64, seed);
                    self.light_path(&mut s, &mut vertices, &mut splats);
                    ends.push(vertices.len() as u32);
                }
                (vertices, ends, splats)
            })
            .collect();
        let mut paths = LightPaths {
            vertices: Vec::new(),
            ends: Vec::with_capacity(n),
        };
        let mut splats = Vec::with_capacity(chunks.len());
        for (v, e, s) in chunks {
            let base = paths.vertices.len() as u32;
            paths.ends.extend(e.iter().map(|&x| x + base));
            paths.vertices.extend(v);
            splats.push(s);
        }
        (paths, splats)
    }

    /// One light path: its vertices stored, each connected to the camera.
    fn light_path(&self, s: &mut PathSampler, out: &mut Vec<LightVertex>, splats: &mut Vec<(u32, [f32; 3])>) {
        let (scene, st, f) = (self.scene, self.settings, &self.f);
        let Some(start) = emit(scene, s, f) else {
            return;
        };
        let (mut ray, mut partial) = (start.ray, start.partial);
        for depth in 0..st.max_depth {
            let Some(hit) = scene.intersect(ray.origin, ray.dir) else {
                return;
            };
            let m = &scene.materials[hit.material as usize];
            let wl = -ray.dir;
            let d2 = (hit.position - ray.origin).length_squared();
            let finite = depth > 0 || !start.infinite;
            partial.arrive(finite.then_some(d2), wl.dot(hit.shading_normal).abs());
            let (dir, factor, cos) = if m.is_specular() {
                let (dir, w, cos) = specular_bounce(scene, &hit, m, wl, true, s);
                partial.specular(cos);
                (dir, w, None)
            } else {
                let Some(bsdf) = VertexBsdf::new(scene, &hit, m, wl) else {
                    return;
                };
                let v = LightVertex {
                    bsdf,
                    wl,
                    weight: ray.weight,
                    partial,
                    depth,
                };
                if let Some(splat) = self.to_camera(&v) {
                    splats.push(splat);
                }
                out.push(v);
                // A deeper vertex would complete only paths too long.
                if depth + 1 >= st.max_depth {
                    return;
                }
                let Some(x) = bsdf.sample_light(wl, s) else {
                    return;
                };
                (x.dir, x.weight, Some(x))
            };
            let survive = factor.max_element().min(1.0);
            if !positive(survive) || s.next_1d() >= survive {
                return;
            }
            if let Some(x) = cos {
                partial.scatter(x.cos, x.forward, x.reverse, f);
            }
            ray = PathRay {
                origin: hit.position,
                dir,
                weight: ray.weight * factor / survive,
            };
        }
    }

    /// Light vertex `v` connected to the eye: the pixel and the value
    /// added to it, if it is seen.
    fn to_camera(&self, v: &LightVertex) -> Option<(u32, [f32; 3])> {
        let cam = &self.scene.camera;
        let y = v.bsdf.hit.position;
        let (px, py, cos_cam) = cam.project(y)?;
        let (x, y_px) = (
            (px as usize).min(cam.width as usize - 1),
            (py as usize).min(cam.height as usize - 1),
        );
        let pixel = y_px * cam.width as usize + x;
        let mask = self.masks[pixel];
        if !mask.connect {
            return None;
        }
        let to = cam.eye - y;
        let d2 = to.length_squared();
        let w = to / d2.sqrt();
        let e = v.bsdf.eval(w, v.wl)?;
        if self.scene.occluded(y, cam.eye) {
            return None;
        }
        let dp = cam.image_plane_distance();
        // A camera path's density of reaching y, per unit pixel area.
        let camera_pdf = dp * dp / (cos_cam * cos_cam * cos_cam) * v.bsdf.cos(w) / d2;
        let mw = camera_weight(&v.partial.eval(mask), camera_pdf, e.pdf_l, &self.f, mask);
        let value =
            v.weight * e.f * (v.bsdf.light_correction(v.wl, w) * camera_pdf / self.f.light_paths * mw);
        value.is_finite().then(|| (pixel as u32, value.to_array()))
    }

    /// Pixel `(x, y)`'s camera path: the radiance it finds, its merging
    /// vertices appended to `merges`.
    fn camera_path(
        &self,
        pixel: usize,
        x: usize,
        y: usize,
        light: &[LightVertex],
        s: &mut PathSampler,
        merges: &mut Vec<CameraVertex>,
    ) -> Vec3 {
        let (scene, st, f) = (self.scene, self.settings, &self.f);
        let cam = &scene.camera;
        let dir = camera_ray(scene, x, y, s);
        let cos = dir.dot(cam.forward());
        let dp = cam.image_plane_distance();
        let mask = self.masks[pixel];
        let mut partial = Partial::camera(dp * dp / (cos * cos * cos), f);
        let mut ray = PathRay {
            origin: cam.eye,
            dir,
            weight: Vec3::ONE,
        };
        let mut l = Vec3::ZERO;
        // A camera background is seen, never lighting (as the path
        // tracer's): it counts until the path scatters off a diffuse
        // surface.
        let mut background_seen = true;
        let mut bounces = 0;
        for depth in 0..=st.max_depth {
            let Some(hit) = scene.intersect(ray.origin, ray.dir) else {
                if scene.environment.is_some() {
                    let w = if depth == 0 {
                        1.0
                    } else {
                        let (direct, emission) = environment_hit(scene, ray.dir);
                        hit_weight(&partial, direct, emission)
                    };
                    l += ray.weight * scene.escaped(ray.dir) * w;
                } else if background_seen {
                    l += ray.weight * scene.escaped(ray.dir);
                }
                break;
            };
            let m = &scene.materials[hit.material as usize];
            let we = -ray.dir;
            let d2 = (hit.position - ray.origin).length_squared();
            partial.arrive(d2, we.dot(hit.shading_normal).abs());
            if hit.front && m.is_emissive() {
                let w = match (depth, area_hit(scene, &hit, ray.dir)) {
                    (0, _) | (_, None) => 1.0,
                    (_, Some((direct, emission))) => hit_weight(&partial, direct, emission),
                };
                l += ray.weight * m.ke * w;
            }
            if depth == st.max_depth {
                break;
            }
            if m.is_specular() {
                let (dir, w, cos) = specular_bounce(scene, &hit, m, we, false, s);
                partial.specular(cos);
                ray = PathRay {
                    origin: hit.position,
                    dir,
                    weight: ray.weight * w,
                };
                continue;
            }
            background_seen &= !matches!(m.surface, crate::materials::material::Surface::Diffuse);
            let Some(bsdf) = VertexBsdf::new(scene, &hit, m, we) else {
                break;
            };
            l += ray.weight * self.light_sample(&bsdf, we, &partial, mask, s);
            if mask.connect {
                for v in light {
                    if depth + v.depth + 2 <= st.max_depth {
                        l += ray.weight * self.connect(&bsdf, we, &partial, v, mask);
                    }
                }
            }
            if mask.merge {
                merges.push(CameraVertex {
                    bsdf,
                    we,
                    weight: ray.weight,
                    partial,
                    depth,
                    pixel: pixel as u32,
                });
            }
            bounces += 1;
            let mut weight = ray.weight;
            if bounces > ROULETTE_AFTER {
                let survive = weight.max_element().min(0.95);
                if !positive(survive) || s.next_1d() >= survive {
                    break;
                }
                weight /= survive;
            }
            let Some(x) = bsdf.sample_camera(we, s) else {
                break;
            };
            partial.scatter(x.cos, x.forward, x.reverse, f, mask);
            ray = PathRay {
                origin: hit.position,
                dir: x.dir,
                weight: weight * x.weight,
            };
            if !positive(ray.weight.max_element()) {
                break;
            }
        }
        l
    }

    /// A light sample at the camera vertex `bsdf` (seen from `we`).
    fn light_sample(
        &self,
        bsdf: &VertexBsdf,
        we: Vec3,
        partial: &Partial,
        mask: Mask,
        s: &mut PathSampler,
    ) -> Vec3 {
        let x = bsdf.hit.position;
        let Some(d) = sample_direct(self.scene, x, s) else {
            return Vec3::ZERO;
        };
        let Some(e) = bsdf.eval(we, d.w) else {
            return Vec3::ZERO;
        };
        if self.scene.occluded(x, d.far) {
            return Vec3::ZERO;
        }
        let cos = bsdf.cos(d.w);
        let w = light_sample_weight(
            partial,
            e.pdf_l,
            e.pdf_e,
            d.pdf,
            d.emission_ratio * cos,
            &self.f,
            mask,
        );
        e.f * d.li * (cos * w)
    }

    /// The connection of a camera vertex with light vertex `v`.
    fn connect(&self, bsdf: &VertexBsdf, we: Vec3, partial: &Partial, v: &LightVertex, mask: Mask) -> Vec3 {
        let x = bsdf.hit.position;
        let to = v.bsdf.hit.position - x;
        let d2 = to.length_squared();
        if !(d2 > 0.0 && d2.is_finite()) {
            return Vec3::ZERO;
        }
        let w = to / d2.sqrt();
        let Some(ec) = bsdf.eval(we, w) else {
            return Vec3::ZERO;
        };
        let Some(el) = v.bsdf.eval(-w, v.wl) else {
            return Vec3::ZERO;
        };
        if self.scene.occluded(x, v.bsdf.hit.position) {
            return Vec3::ZERO;
        }
        let (cc, cl) = (bsdf.cos(w), v.bsdf.cos(w));
        let mw = connection_weight(
            partial,
            &v.partial.eval(mask),
            ec.pdf_l * cl / d2,
            el.pdf_e * cc / d2,
            ec.pdf_e,
            el.pdf_l,
            &self.f,
            mask,
        );
        let g = cc * cl * v.bsdf.light_correction(v.wl, -w) / d2;
        ec.f * el.f * v.weight * (g * mw)
    }

    /// Merges the camera vertices `cams` with the light vertices through
    /// the range search, adding to their pixels' `values`.
    fn merge(&self, cams: &[CameraVertex], lights: &[LightVertex], values: &mut [[f32; 3]]) -> SearchStats {
        let (st, f) = (self.settings, &self.f);
        if cams.is_empty() || lights.is_empty() {
            return SearchStats::default();
        }
        let queries: Vec<Query> = cams
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let filter = c.weight / f.light_paths;
                Query::new(
                    c.bsdf.hit.position.to_array(),
                    c.bsdf.hit.shading_normal.to_array(),
                    i as u32,
                    filter.to_array(),
                    st.radius,
                )
            })
            .collect();
        let photons: Vec<Photon> = lights
            .iter()
            .enumerate()
            .map(|(i, v)| Photon {
                _pad1: i as u32,
                ..Photon::new(
                    v.bsdf.hit.position.to_array(),
                    v.bsdf.hit.shading_normal.to_array(),
                    v.wl.to_array(),
                    v.weight.to_array(),
                    v.depth,
                )
            })
            .collect();
        let weight = |q: &Query, p: &Photon| -> [f32; 3] {
            let c = &cams[q.pixel as usize];
            let v = &lights[p._pad1 as usize];
            if c.depth + v.depth + 1 > st.max_depth {
                return [0.0; 3];
            }
            // Only light on the same surface (as the photon mapper's rule).
            let n = c.bsdf.hit.geometric_normal.dot(v.bsdf.hit.geometric_normal);
            if n <= 0.0 || n * n <= NORMAL_COS2_MIN {
                return [0.0; 3];
            }
            let Some(e) = c.bsdf.eval(c.we, v.wl) else {
                return [0.0; 3];
            };
            let mask = self.masks[c.pixel as usize];
            let mw = merge_weight(&c.partial, &v.partial.eval(mask), e.pdf_l, e.pdf_e, f, mask);
            (e.f * v.weight * (v.bsdf.deposit(v.wl) * mw)).to_array()
        };
        let (radiance, stats) =
            simppm_search::weighted_radiance(&queries, &photons, &SearchParams::new(st.radius), &weight);
        for (c, r) in cams.iter().zip(&radiance) {
            let p = &mut values[c.pixel as usize];
            for k in 0..3 {
                p[k] += r[k];
            }
        }
        stats
    }
}
