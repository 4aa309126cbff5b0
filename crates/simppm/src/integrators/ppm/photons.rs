//! The photon pass: photon paths from the lights, stored where they land
//! on diffuse surfaces and plastic bases (for the diffuse query locations)
//! and, as caustic photons, on the rough glossy surfaces that glossy query
//! locations gather on.

use super::boundary::{caustic_list, stores_glossy_photons};
use super::DirectLight;
use crate::integrators::vertex::{PathRay, PathVertex};
use crate::materials::material::Surface;
use crate::materials::microfacet::{self, Glossy};
use crate::sampling::{cosine_hemisphere, hash_words, uniform_triangle, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use simppm_search::Photon;
use std::f32::consts::PI;

/// Photon paths traced per parallel task (fixed, so the photon order does not
/// depend on the thread count).
const PHOTON_CHUNK: usize = 4096;
/// Domain-separation tag of the photon paths' sample streams.
const PHOTON_STREAM: u32 = 0x0070_f070;

/// What shapes a pass's photons besides the scene.
#[derive(Clone, Copy, Debug)]
pub struct PhotonSettings {
    /// Photon paths traced.
    pub count: usize,
    /// Seed of the render.
    pub seed: u32,
    /// Longest path in bounces.
    pub max_depth: u32,
    /// Whether photons straight from the lights are stored.
    pub direct: DirectLight,
    /// Also store caustic photons (every bounce since the light specular,
    /// at least one) on glossy surfaces of at least this roughness (see
    /// [`super::CameraSettings::glossy_gather`]).
    pub glossy_gather: Option<f32>,
    /// Store only caustic photons, for the hybrid integrator: where a path
    /// lands on a diffuse, plastic or rough surface straight after a bounce
    /// off a mirror or smooth glass (in the list [`super::caustic_list`]
    /// names).
    pub caustics_only: bool,
}

/// Traces the photon paths of pass `pass` and returns the stored photons.
pub fn photon_pass(scene: &Scene, pass: u32, settings: &PhotonSettings) -> Vec<Photon> {
    let mut buffers = PhotonBuffers::default();
    photon_pass_into(scene, pass, settings, &mut buffers);
    buffers.photons
}

/// Buffers of the photon pass kept from pass to pass, so that a long render
/// stops allocating after its first passes (and memory stays flat).
#[derive(Debug, Default)]
pub struct PhotonBuffers {
    /// One buffer per chunk of paths, filled in parallel.
    chunks: Vec<Vec<Photon>>,
    /// The pass's photons, in path order.
    pub photons: Vec<Photon>,
    /// Per chunk, the photons on glossy surfaces.
    glossy_chunks: Vec<Vec<Photon>>,
    /// The pass's photons on glossy surfaces, in path order.
    pub glossy: Vec<Photon>,
}

/// [`photon_pass`] into reused buffers: `buffers.photons` holds the result.
pub fn photon_pass_into(scene: &Scene, pass: u32, settings: &PhotonSettings, buffers: &mut PhotonBuffers) {
    let &PhotonSettings {
        count,
        seed,
        max_depth,
        direct,
        glossy_gather,
        caustics_only,
    } = settings;
    let chunks = count.div_ceil(PHOTON_CHUNK);
    let pass_seed = hash_words(&[seed, PHOTON_STREAM, pass]);
    buffers.chunks.resize_with(chunks, Vec::new);
    buffers.glossy_chunks.resize_with(chunks, Vec::new);
    buffers
        .chunks
        .par_iter_mut()
        .zip(buffers.glossy_chunks.par_iter_mut())
        .enumerate()
        .for_each(|(c, (out, glossy))| {
            out.clear();
            glossy.clear();
            let begin = c * PHOTON_CHUNK;
            let end = (begin + PHOTON_CHUNK).min(count);
            let mut sink = PhotonSink {
                diffuse: out,
                glossy,
                glossy_gather,
            };
            for i in begin..end {
                let mut s = PathSampler::new(i as u64, pass_seed);
                if caustics_only {
                    trace_caustic_photon(scene, &mut s, count, max_depth, &mut sink);
                } else {
                    trace_photon(scene, &mut s, count, max_depth, direct, &mut sink);
                }
            }
        });
    buffers.photons.clear();
    for p in &buffers.chunks {
        buffers.photons.extend_from_slice(p);
    }
    buffers.glossy.clear();
    for p in &buffers.glossy_chunks {
        buffers.glossy.extend_from_slice(p);
    }
}

/// Where a photon path stores its photons.
struct PhotonSink<'a> {
    diffuse: &'a mut Vec<Photon>,
    glossy: &'a mut Vec<Photon>,
    glossy_gather: Option<f32>,
}

/// Traces one photon path, storing its photons in `out`.
fn trace_photon(
    scene: &Scene,
    s: &mut PathSampler,
    count: usize,
    max_depth: u32,
    direct: DirectLight,
    out: &mut PhotonSink<'_>,
) {
    let Some(mut ray) = emit(scene, s, count) else {
        return;
    };
    // `depth`: scattering events so far. A photon stored after `depth`
    // bounces completes, at a query reached through `s` specular bounces, a
    // path of `depth + 1 + s` bounces; the query's depth limit keeps that
    // within `max_depth`, so no stored photon is deeper than `max_depth − 1`.
    // `specular_only`: every bounce so far off a mirror or smooth glass.
    let mut specular_only = true;
    for depth in 0..max_depth {
        let Some(mut v) = ray.trace(scene, depth) else {
            return;
        };
        let next = match v.material.surface {
            Surface::Diffuse => {
                let store = v.depth > 0 || direct == DirectLight::Photons;
                diffuse(scene, &mut v, store, out.diffuse, s)
            }
            Surface::Glossy(g) => glossy(scene, &v, g, direct, specular_only, out, s),
            Surface::Mirror | Surface::Dielectric => specular(scene, &v, s),
        };
        let Some((dir, factor)) = next else {
            return;
        };
        specular_only &= v.material.is_specular();
        ray = v.next(dir, factor);
    }
}

/// Traces one photon path of the hybrid integrator, storing it where it
/// lands on a diffuse, plastic or rough surface straight after a bounce off
/// a mirror or smooth glass (in the list [`super::caustic_list`] names);
/// the path goes on as the photon mapper's does.
fn trace_caustic_photon(
    scene: &Scene,
    s: &mut PathSampler,
    count: usize,
    max_depth: u32,
    out: &mut PhotonSink<'_>,
) {
    let Some(mut ray) = emit(scene, s, count) else {
        return;
    };
    // Whether the last bounce was specular (none yet: a photon straight
    // from the light is the path tracer's).
    let mut after_specular = false;
    for depth in 0..max_depth {
        let Some(mut v) = ray.trace(scene, depth) else {
            return;
        };
        let list = after_specular
            .then(|| caustic_list(v.material, v.hit.front, out.glossy_gather))
            .flatten();
        let next = match v.material.surface {
            Surface::Diffuse => diffuse(scene, &mut v, list == Some(false), out.diffuse, s),
            Surface::Glossy(g) => {
                if list == Some(true) {
                    out.glossy.push(v.photon(v.weight * v.deposit_correction()));
                }
                glossy_bounce(&v, &v.bsdf(scene, g), s)
            }
            Surface::Mirror | Surface::Dielectric => specular(scene, &v, s),
        };
        let Some((dir, factor)) = next else {
            return;
        };
        after_specular = v.material.is_specular();
        ray = v.next(dir, factor);
    }
}

/// A photon path's first ray: a light chosen by power; on an area light a
/// point uniform and a direction cosine-weighted; the flux of one of
/// `count` paths. `None` where the light emits nothing this way.
#[inline(always)]
fn emit(scene: &Scene, s: &mut PathSampler, count: usize) -> Option<PathRay> {
    let (li, pdf) = scene.light_distribution.sample(s.next_1d());
    let (u, v) = (s.next2(), s.next2());
    let (origin, dir, weight) = match scene.lights.get(li) {
        Some(&t) => {
            let tri = &scene.triangles[t as usize];
            let m = &scene.materials[tri.material as usize];
            let (b1, b2) = uniform_triangle(u);
            let [v0, v1, v2] = tri.vertices;
            // Le·cosθ / (pdf_tri · (1/A) · cosθ/π) / N
            (
                v0 * (1.0 - b1 - b2) + v1 * b1 + v2 * b2,
                cosine_hemisphere(tri.normal, v),
                m.ke * (PI * tri.area / (pdf as f32 * count as f32)),
            )
        }
        None => {
            let k = li - scene.lights.len();
            let e = match scene.delta_lights.get(k) {
                Some(light) => light.emit(u),
                None => scene.environment.as_ref().and_then(|env| env.emit(s))?,
            };
            (e.origin, e.direction, e.flux / (pdf as f32 * count as f32))
        }
    };
    Some(PathRay { origin, dir, weight })
}

/// A photon at a diffuse vertex: stored in `out` where `store` says (the
/// photon mapper's after a bounce, or always with [`DirectLight::Photons`];
/// the hybrid's after a specular bounce), then a cosine-weighted bounce
/// with Russian roulette on the reflectance. The way on: direction and
/// flux factor.
#[inline(always)]
fn diffuse(
    scene: &Scene,
    v: &mut PathVertex<'_>,
    store: bool,
    out: &mut Vec<Photon>,
    s: &mut PathSampler,
) -> Option<(Vec3, Vec3)> {
    let kd = v.reflectance(scene);
    if !v.hit.front || kd.max_element() <= 0.0 {
        return None;
    }
    // Flux per geometric area, seen by the shading normal.
    v.weight *= v.deposit_correction();
    if store {
        out.push(v.photon(v.weight));
    }
    let survive = kd.max_element().min(1.0);
    if s.next_1d() >= survive {
        return None;
    }
    let d = v.diffuse_bounce(s)?;
    // With the deposit's factor above, the adjoint shading-normal
    // correction |wo·ns| |wi·ng| / (|wo·ng| |wi·ns|).
    let g = d.dot(v.hit.shading_normal);
    if g.is_nan() || g <= 0.0 {
        return None;
    }
    Some((d, kd * (d.dot(v.hit.geometric_normal) / (g * survive))))
}

/// A photon at a glossy vertex: a plastic's base stores it (with the share
/// that crosses the coat on the way in); a rough metal or glass that glossy
/// queries gather on stores it where it is a caustic photon
/// (`specular_only`). Then a BSDF sample with Russian roulette on its
/// weight.
#[inline(always)]
fn glossy(
    scene: &Scene,
    v: &PathVertex<'_>,
    g: Glossy,
    direct: DirectLight,
    specular_only: bool,
    out: &mut PhotonSink<'_>,
    s: &mut PathSampler,
) -> Option<(Vec3, Vec3)> {
    let bsdf = v.bsdf(scene, g);
    if let Glossy::Plastic { ior, kd, .. } = bsdf {
        let cos = v.wo.dot(v.hit.shading_normal);
        if !v.hit.front || cos <= 0.0 {
            return None;
        }
        if kd.max_element() > 0.0 && (v.depth > 0 || direct == DirectLight::Photons) {
            let deposit = v.weight * (v.deposit_correction() * microfacet::coat_transmission(cos, ior));
            out.diffuse.push(v.photon(deposit));
        }
    } else if stores_glossy_photons(v.material, out.glossy_gather) && v.depth > 0 && specular_only {
        out.glossy.push(v.photon(v.weight * v.deposit_correction()));
    }
    glossy_bounce(v, &bsdf, s)
}

/// A photon's BSDF sample at a glossy vertex, with Russian roulette on its
/// weight: direction and flux factor.
#[inline(always)]
fn glossy_bounce(v: &PathVertex<'_>, bsdf: &Glossy, s: &mut PathSampler) -> Option<(Vec3, Vec3)> {
    let b = v.sample_glossy(bsdf, v.material.tf, s)?;
    // Flux: no (η_o/η_i)² on refraction; the adjoint shading-normal
    // correction; Russian roulette on the weight.
    let w = b.weight * v.adjoint_correction(b.direction);
    let survive = w.max_element().min(1.0);
    if survive.is_nan() || survive <= 0.0 || s.next_1d() >= survive {
        return None;
    }
    Some((b.direction, w / survive))
}

/// A photon off a mirror or smooth glass, Russian roulette on the event's
/// weight.
#[inline(always)]
fn specular(scene: &Scene, v: &PathVertex<'_>, s: &mut PathSampler) -> Option<(Vec3, Vec3)> {
    let e = v.specular(scene, s);
    let w = e.flux_weight();
    let survive = w.max_element().min(1.0);
    if survive <= 0.0 || s.next_1d() >= survive {
        return None;
    }
    Some((e.direction, w / survive))
}
