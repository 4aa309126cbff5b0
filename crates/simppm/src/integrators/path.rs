//! The reference path tracer: unbiased, next-event estimation on the area
//! lights, on the same scene code. Emission is counted where the camera sees
//! it directly or through specular bounces, and by next-event estimation at
//! diffuse vertices (never both, so nothing is counted twice); at glossy
//! vertices both count, weighted by multiple importance sampling.
//!
//! The camera paths take a `Gather`: what else a path does at its
//! vertices. The path tracer's own is `NoGather` (nothing);
//! [`crate::integrators::hybrid`] gathers caustic photons at a path's first
//! diffuse, plastic or rough vertex and ends the path where all the light it could
//! still find is those photons'.

use crate::integrators::direct::{direct_glossy, direct_light, EmissionWeight};
use crate::integrators::vertex::{PathRay, PathVertex, Scatter};
use crate::materials::material::Surface;
use crate::materials::microfacet::Glossy;
use crate::sampling::{hash_words, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

/// Domain-separation tag of the path tracer's sample streams (the hybrid's
/// camera paths use the same, so that where it gathers nothing its image is
/// the path tracer's, bit for bit).
pub(crate) const PATH_STREAM: u32 = 0x0070_a7e5;
/// Russian roulette starts after this many diffuse bounces.
const ROULETTE_AFTER: u32 = 3;

/// One sample per pixel for pass `pass`: per-pixel radiance.
pub fn path_pass(scene: &Scene, pass: u32, seed: u32, max_depth: u32) -> Vec<[f32; 3]> {
    let cam = &scene.camera;
    let width = cam.width as usize;
    (0..cam.pixels())
        .into_par_iter()
        .with_min_len(width)
        .map(|pixel| {
            let (x, y) = (pixel % width, pixel / width);
            let mut s = PathSampler::new(u64::from(pass), hash_words(&[seed, PATH_STREAM, pixel as u32]));
            let dir = camera_ray(scene, x, y, &mut s);
            radiance(scene, cam.eye, dir, &mut s, max_depth, &mut NoGather).to_array()
        })
        .collect()
}

/// The jittered direction of pixel `(x, y)`'s camera ray (two sample values).
#[inline]
pub(crate) fn camera_ray(scene: &Scene, x: usize, y: usize, s: &mut PathSampler) -> Vec3 {
    let [jx, jy] = s.next2();
    scene.camera.direction(x as f32 + jx, y as f32 + jy)
}

/// What a camera path does at its vertices besides path tracing, and which
/// light it leaves to others.
pub(crate) trait Gather {
    /// Whether the path goes on after its last vertex; `false` where
    /// another estimator carries all the light it could still find.
    fn goes_on(&self) -> bool {
        true
    }
    /// At the front of a diffuse vertex of reflectance `kd`, after its
    /// light sample, before Russian roulette.
    fn diffuse(&mut self, _v: &PathVertex<'_>, _kd: Vec3, _s: &mut PathSampler) {}
    /// At a glossy vertex of BSDF `bsdf` (textures looked up), after its
    /// light sample, before Russian roulette.
    fn glossy(&mut self, _v: &PathVertex<'_>, _bsdf: &Glossy, _s: &mut PathSampler) {}
    /// At a mirror or smooth glass.
    fn specular(&mut self) {}
}

/// The path tracer's [`Gather`]: nothing besides path tracing.
#[derive(Debug)]
pub(crate) struct NoGather;

impl Gather for NoGather {}

/// The radiance a camera path from `origin` in `dir` sees (times nothing:
/// its weight starts at 1), `gather` doing its part at each vertex.
pub(crate) fn radiance(
    scene: &Scene,
    origin: Vec3,
    dir: Vec3,
    s: &mut PathSampler,
    max_depth: u32,
    gather: &mut impl Gather,
) -> Vec3 {
    let mut l = Vec3::ZERO;
    let mut ray = PathRay {
        origin,
        dir,
        weight: Vec3::ONE,
    };
    let mut emission = EmissionWeight::Full;
    let mut diffuse_bounces = 0;
    // A camera background is seen, never lighting: it counts until the path
    // scatters off a diffuse surface (an environment lights everything).
    let mut background_seen = true;
    // `bounce` scattering events so far: emission seen now closes a path of
    // `bounce` bounces, a light sample here one of `bounce + 1`.
    for bounce in 0..=max_depth {
        let Some(mut v) = ray.trace(scene, bounce) else {
            if background_seen || scene.environment.is_some() {
                l += ray.escaped_radiance(scene, emission);
            }
            break;
        };
        if let Some(e) = v.emitted_radiance(scene, emission) {
            l += e;
        }
        if bounce == max_depth {
            break;
        }
        let Some(next) = scatter(scene, &mut v, &mut l, &mut diffuse_bounces, s, gather) else {
            break;
        };
        if !gather.goes_on() {
            break;
        }
        background_seen &= !matches!(v.material.surface, Surface::Diffuse);
        ray = v.next(next.direction, next.weight);
        if ray.weight.max_element() <= 0.0 {
            break;
        }
        emission = next.emission;
    }
    l
}

/// The light sample at vertex `v` into `l` and the way on (`None`: the path
/// ends there); Russian roulette folded into `v.weight`.
fn scatter(
    scene: &Scene,
    v: &mut PathVertex<'_>,
    l: &mut Vec3,
    bounces: &mut u32,
    s: &mut PathSampler,
    gather: &mut impl Gather,
) -> Option<Scatter> {
    match v.material.surface {
        Surface::Diffuse => {
            let kd = v.reflectance(scene);
            if !v.hit.front || kd.max_element() <= 0.0 {
                return None;
            }
            let f = kd / PI;
            *l += v.weight * f * direct_light(scene, &v.hit, s);
            gather.diffuse(v, kd, s);
            // Continue with a cosine-weighted bounce: f·cos/pdf = kd.
            if !roulette(&mut v.weight, bounces, s) {
                return None;
            }
            Some(Scatter {
                direction: v.diffuse_bounce(s)?,
                weight: kd,
                emission: EmissionWeight::Skip,
            })
        }
        Surface::Glossy(g) => {
            let bsdf = v.bsdf(scene, g);
            *l += v.weight * direct_glossy(scene, &v.hit, &bsdf, 1.0, v.wo, s);
            gather.glossy(v, &bsdf, s);
            if !roulette(&mut v.weight, bounces, s) {
                return None;
            }
            v.glossy_scatter(&bsdf, v.material.tf, s)
        }
        Surface::Mirror | Surface::Dielectric => {
            let e = v.specular(scene, s);
            gather.specular();
            // The weight times `weight · radiance_scale`, then the tint.
            v.weight *= e.weight * e.radiance_scale;
            Some(Scatter {
                direction: e.direction,
                weight: e.tint,
                emission: EmissionWeight::Full,
            })
        }
    }
}

/// Russian roulette after [`ROULETTE_AFTER`] non-specular bounces: `false`
/// ends the path, else `weight` is divided by the survival probability.
fn roulette(weight: &mut Vec3, bounces: &mut u32, s: &mut PathSampler) -> bool {
    *bounces += 1;
    if *bounces > ROULETTE_AFTER {
        let survive = weight.max_element().min(0.95);
        if s.next_1d() >= survive {
            return false;
        }
        *weight /= survive;
    }
    true
}
