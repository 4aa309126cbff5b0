//! The reference path tracer: unbiased, next-event estimation on the area
//! lights, on the same scene code. Emission is counted where the camera sees
//! it directly or through specular bounces, and by next-event estimation at
//! diffuse vertices (never both, so nothing is counted twice); at glossy
//! vertices both count, weighted by multiple importance sampling.

use crate::integrators::direct::{direct_glossy, direct_light, EmissionWeight};
use crate::integrators::vertex::{PathRay, PathVertex, Scatter};
use crate::materials::material::Surface;
use crate::sampling::{hash_words, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

const PATH_STREAM: u32 = 0x0070_a7e5;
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
            let [jx, jy] = s.next2();
            let dir = cam.direction(x as f32 + jx, y as f32 + jy);
            radiance(scene, cam.eye, dir, &mut s, max_depth).to_array()
        })
        .collect()
}

fn radiance(scene: &Scene, origin: Vec3, dir: Vec3, s: &mut PathSampler, max_depth: u32) -> Vec3 {
    let mut l = Vec3::ZERO;
    let mut ray = PathRay {
        origin,
        dir,
        weight: Vec3::ONE,
    };
    let mut emission = EmissionWeight::Full;
    let mut diffuse_bounces = 0;
    // `bounce` scattering events so far: emission seen now closes a path of
    // `bounce` bounces, a light sample here one of `bounce + 1`.
    for bounce in 0..=max_depth {
        let Some(mut v) = ray.trace(scene, bounce) else {
            l += ray.escaped_radiance(scene, emission);
            break;
        };
        if let Some(e) = v.emitted_radiance(scene, emission) {
            l += e;
        }
        if bounce == max_depth {
            break;
        }
        let Some(next) = scatter(scene, &mut v, &mut l, &mut diffuse_bounces, s) else {
            break;
        };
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
) -> Option<Scatter> {
    match v.material.surface {
        Surface::Diffuse => {
            let kd = v.reflectance(scene);
            if !v.hit.front || kd.max_element() <= 0.0 {
                return None;
            }
            let f = kd / PI;
            *l += v.weight * f * direct_light(scene, &v.hit, s);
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
            if !roulette(&mut v.weight, bounces, s) {
                return None;
            }
            v.glossy_scatter(&bsdf, v.material.tf, s)
        }
        Surface::Mirror | Surface::Dielectric => {
            let e = v.specular(scene, s);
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
