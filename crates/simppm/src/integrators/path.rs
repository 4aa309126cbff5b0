//! The reference path tracer: unbiased, next-event estimation on the area
//! lights, on the same scene code. Emission is counted where the camera sees
//! it directly or through specular bounces, and by next-event estimation at
//! diffuse vertices (never both, so nothing is counted twice); at glossy
//! vertices both count, weighted by multiple importance sampling.

use crate::integrators::direct::{direct_glossy, direct_light, EmissionWeight};
use crate::integrators::vertex::{bsdf_at, diffuse_bounce, sample_glossy, sampling_normal};
use crate::materials::material::{scatter_specular, Surface};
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

fn radiance(scene: &Scene, mut origin: Vec3, mut dir: Vec3, s: &mut PathSampler, max_depth: u32) -> Vec3 {
    let mut l = Vec3::ZERO;
    let mut weight = Vec3::ONE;
    let mut emission = EmissionWeight::Full;
    let mut diffuse_bounces = 0;
    // `bounce` scattering events so far: emission seen now closes a path of
    // `bounce` bounces, a light sample here one of `bounce + 1`.
    for bounce in 0..=max_depth {
        let Some(hit) = scene.intersect(origin, dir) else {
            l += weight * scene.escaped(dir) * emission.weight(scene, dir, None);
            break;
        };
        let m = &scene.materials[hit.material as usize];
        if hit.front && m.is_emissive() {
            l += weight * m.ke * emission.weight(scene, dir, Some(&hit));
        }
        if bounce == max_depth {
            break;
        }
        match m.surface {
            Surface::Diffuse => {
                let kd = scene.reflectance(&hit);
                if !hit.front || kd.max_element() <= 0.0 {
                    break;
                }
                let f = kd / PI;
                l += weight * f * direct_light(scene, &hit, s);
                // Continue with a cosine-weighted bounce: f·cos/pdf = kd.
                if !roulette(&mut weight, &mut diffuse_bounces, s) {
                    break;
                }
                weight *= kd;
                let Some(d) = diffuse_bounce(&hit, s) else {
                    break;
                };
                dir = d;
                emission = EmissionWeight::Skip;
            }
            Surface::Glossy(g) => {
                let bsdf = bsdf_at(scene, &hit, g);
                let wo = -dir;
                l += weight * direct_glossy(scene, &hit, &bsdf, 1.0, wo, s);
                if !roulette(&mut weight, &mut diffuse_bounces, s) {
                    break;
                }
                let Some(b) = sample_glossy(&hit, &bsdf, wo, m.tf, s) else {
                    break;
                };
                weight *= b.weight * b.radiance_scale;
                dir = b.direction;
                emission = EmissionWeight::Mis {
                    position: hit.position,
                    normal: sampling_normal(&hit, wo),
                    pdf: b.pdf,
                };
            }
            Surface::Mirror | Surface::Dielectric => {
                let kind = m.surface.specular().expect("a specular surface");
                let e = scatter_specular(kind, m, dir, hit.shading_normal, hit.front, s.next_1d());
                weight *= e.weight * e.radiance_scale;
                if kind == crate::materials::material::Specular::Mirror {
                    weight *= scene.specular_tint(&hit);
                }
                dir = e.direction;
                emission = EmissionWeight::Full;
            }
        }
        if weight.max_element() <= 0.0 {
            break;
        }
        origin = hit.position;
    }
    l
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
