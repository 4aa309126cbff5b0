//! The reference path tracer: unbiased, next-event estimation on the area
//! lights, on the same scene code. Emission is counted where the camera sees
//! it directly or through specular bounces, and by next-event estimation at
//! diffuse vertices (never both, so nothing is counted twice). The background
//! does not light the scene, as in the photon mapper.

use crate::light::{diffuse_bounce, direct_light};
use crate::material::{scatter_specular, Surface};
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
    let mut count_emission = true;
    let mut diffuse_bounces = 0;
    // `bounce` scattering events so far: emission seen now closes a path of
    // `bounce` bounces, a light sample here one of `bounce + 1`.
    for bounce in 0..=max_depth {
        let Some(hit) = scene.intersect(origin, dir) else {
            if count_emission {
                l += weight * scene.escaped(dir);
            }
            break;
        };
        let m = &scene.materials[hit.material as usize];
        if count_emission && hit.front && m.is_emissive() {
            l += weight * m.ke;
        }
        if bounce == max_depth {
            break;
        }
        if m.surface == Surface::Diffuse {
            let kd = scene.reflectance(&hit);
            if !hit.front || kd.max_element() <= 0.0 {
                break;
            }
            let f = kd / PI;
            l += weight * f * direct_light(scene, &hit, s);
            // Continue with a cosine-weighted bounce: f·cos/pdf = kd.
            diffuse_bounces += 1;
            if diffuse_bounces > ROULETTE_AFTER {
                let survive = weight.max_element().min(0.95);
                if s.next_1d() >= survive {
                    break;
                }
                weight /= survive;
            }
            weight *= kd;
            let Some(d) = diffuse_bounce(&hit, s) else {
                break;
            };
            dir = d;
            count_emission = false;
        } else if let Some(kind) = m.surface.specular() {
            let e = scatter_specular(kind, m, dir, hit.shading_normal, hit.front, s.next_1d());
            weight *= e.weight * e.radiance_scale;
            dir = e.direction;
            count_emission = true;
        }
        if weight.max_element() <= 0.0 {
            break;
        }
        origin = hit.position;
    }
    l
}
