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
//! - each camera vertex up to the first diffuse one (past mirrors, glass,
//!   rough metal and rough glass: [`MergeReach`]) merged with the light
//!   vertices within the pass's radius, through the simultaneous range
//!   search: the camera vertices
//!   are the queries (their index in the query's `pixel` word), the light
//!   vertices the photons (their index in the reserved word), and the
//!   search's weighted leaves evaluate the camera vertex's BSDF and the
//!   pair's weight.
//!
//! Which of those a pixel uses is its [`Mask`]: a pilot pass weighs every
//! sample under all four masks at once (`Lanes`) and reports per pixel
//! what each mask's estimate and cost would have been, from which
//! [`efficiency`] chooses each pixel's mask for the passes after.
//!
//! The radius shrinks pass by pass as the photon mapper's does, so merging
//! (biased, consistent) takes ever less of the weight where the other
//! techniques converge, and carries the paths only it can find (caustics
//! seen through specular surfaces, lamps behind glass).

pub mod bsdf;
pub mod efficiency;
pub mod lights;
pub mod mis;
#[cfg(test)]
mod tests;

use crate::error::Result;
use crate::integrators::path::{camera_ray, path_pass, radiance as path_radiance, NoGather, PATH_STREAM};
use crate::integrators::vertex::PathRay;
use crate::sampling::{hash_words, PathSampler};
use crate::scene::Scene;
use crate::search::{SearchEngine, SearchForm};
use bsdf::{specular_bounce, VertexBsdf};
use efficiency::{luminance, Cost, PilotSample};
use glam::Vec3;
use lights::{area_hit, emit, environment_hit, sample_direct};
use mis::{
    camera_weight, connection_weight, direct_hit_weight, direct_light_sample_weight, hit_weight,
    light_sample_weight, merge_weight, Factors, LightPartial, LightReach, Mask, MergeReach, Partial,
};
use rayon::prelude::*;
use simppm_scheduler::BfsPairs;
use simppm_search::{query_normalization, Photon, Query, SearchParams, SearchStats, NORMAL_COS2_MIN};
use std::time::{Duration, Instant};

/// Domain-separation tags of the camera and light paths' sample streams.
const CAMERA_STREAM: u32 = 0x0076_c3ca;
const LIGHT_STREAM: u32 = 0x0076_c311;
/// Light paths traced per parallel task (fixed: the vertex and splat
/// order does not depend on the thread count).
const LIGHT_CHUNK: usize = 1024;

/// A chunk of light paths as traced: its vertices, each path's end in
/// them, its light-tracing splats, its segments traced.
type LightChunk = (Vec<LightVertex>, Vec<u32>, Vec<Splat>, u64);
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
    /// For tests: every full path weighed 1 by this technique and 0 by
    /// the others instead of by multiple importance sampling (`None`).
    /// Unbiased only where each technique draws each path one way (direct
    /// light: one hit, light sample, light-tracing splat or merge per
    /// path); not in pilot passes.
    pub only: Option<Technique>,
}

/// A technique of vertex connection and merging, by kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Technique {
    /// The camera path finding emission.
    Hit,
    /// A light sample at a camera vertex.
    LightSample,
    /// A camera vertex connected with a light vertex.
    Connection,
    /// A light vertex connected to the camera.
    LightTracing,
    /// A camera vertex merged with a light vertex.
    Merge,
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
    /// Which masks can draw the full paths through it.
    pub reach: LightReach,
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
    /// The partial sums of the image's mask.
    partial: Partial,
    /// In a pilot pass, those of merging alone ([`Mask::EVERY`]`[2]`).
    partial_merge: Partial,
    /// Whether two consecutive vertices of its subpath, the camera and
    /// this one included, are non-specular ([`LightReach::misses`]).
    edge: bool,
    /// Whether merges on the light side beyond it are techniques
    /// ([`MergeReach::beyond`]; a merge at it is).
    beyond: bool,
    depth: u32,
    pixel: u32,
}

/// What one pass produced.
#[derive(Debug, Default)]
pub struct VcmPass {
    /// Per-pixel estimate of the pass.
    pub values: Vec<[f32; 3]>,
    /// In a pilot pass, per pixel: each mask's estimate and cost.
    pub pilot: Option<Vec<PilotSample>>,
    /// The cost of the pass's light paths (shared by every pixel that
    /// needs them; [`Cost`] units): their segments traced, and their
    /// vertices stored for merging.
    pub light_cost: [f32; 2],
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
    /// Which search found the pairs merged (`None`: nothing was merged,
    /// no search ran).
    pub search_form: Option<SearchForm>,
}

/// The pass's light paths: vertices in path order, and where each path's
/// vertices end.
struct LightPaths {
    vertices: Vec<LightVertex>,
    ends: Vec<u32>,
    /// Segments traced.
    segments: u64,
}

impl LightPaths {
    fn path(&self, i: usize) -> &[LightVertex] {
        let start = if i == 0 { 0 } else { self.ends[i - 1] as usize };
        &self.vertices[start..self.ends[i] as usize]
    }
}

/// A light vertex connected to the camera: the pixel, the value added to
/// the image, and (pilot) each mask's luminance and the image's the path
/// tracer misses.
#[derive(Clone, Copy, Debug)]
struct Splat {
    pixel: u32,
    rgb: [f32; 3],
    lum: [f32; 4],
    missed: f32,
}

/// The masks one camera path is weighed under: its pixel's alone, or in a
/// pilot pass all four ([`Mask::EVERY`], the image taking [`Mask::ALL`]).
#[derive(Clone, Copy, Debug)]
struct Lanes {
    masks: [Mask; 4],
    n: usize,
    image: usize,
}

impl Lanes {
    fn one(mask: Mask) -> Self {
        Self {
            masks: [mask; 4],
            n: 1,
            image: 0,
        }
    }

    const PILOT: Lanes = Lanes {
        masks: Mask::EVERY,
        n: 4,
        image: 3,
    };

    /// Whether any lane connects.
    fn connect(&self) -> bool {
        self.masks[..self.n].iter().any(|m| m.connect)
    }

    /// Whether any lane merges.
    fn merge(&self) -> bool {
        self.masks[..self.n].iter().any(|m| m.merge)
    }
}

/// A camera path's findings: the image's radiance, and per lane its
/// luminance and cost; in a pilot pass, the luminance of the image that
/// the path tracer (`[0]`) and connections (`[1]`) cannot draw.
#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    rgb: Vec3,
    lum: [f32; 4],
    cost: [f32; 4],
    missed: [f32; 2],
}

/// A contribution every mask can draw (the path tracer's own).
const DRAWN: [bool; 2] = [false; 2];

impl Tally {
    /// Adds contribution `c` weighted per lane by `w`; `misses` says
    /// which of the path tracer and connections cannot draw its path.
    #[inline]
    fn add(&mut self, lanes: &Lanes, c: Vec3, misses: [bool; 2], mut w: impl FnMut(usize) -> f32) {
        let y = luminance(c);
        for k in 0..lanes.n {
            let wk = w(k);
            if k == lanes.image {
                self.rgb += c * wk;
                if lanes.n == 4 {
                    for (m, &miss) in self.missed.iter_mut().zip(&misses) {
                        if miss {
                            *m += y * wk;
                        }
                    }
                }
            }
            self.lum[k] += y * wk;
        }
    }

    /// Adds `cost` to the lanes `which` selects.
    #[inline]
    fn charge(&mut self, lanes: &Lanes, cost: f32, which: impl Fn(Mask) -> bool) {
        for k in 0..lanes.n {
            if which(lanes.masks[k]) {
                self.cost[k] += cost;
            }
        }
    }
}

/// Renders pass `pass`, each pixel with the techniques of its mask in
/// `masks` (one per pixel; with neither connections nor merging anywhere,
/// no light path is traced), or with `masks` `None` a pilot pass: every
/// technique in the image, and per pixel what each mask would have given
/// and cost ([`VcmPass::pilot`]).
///
/// Merging runs on the CPU search ([`vcm_pass_on`] takes a render's
/// search engine).
///
/// # Panics
/// Where `masks` is not one per pixel.
pub fn vcm_pass(scene: &Scene, pass: u32, settings: &VcmSettings, masks: Option<&[Mask]>) -> VcmPass {
    let cpu = |_: &[Query], _: &[Photon], _: f32| Ok::<_, std::convert::Infallible>((None, SearchForm::Cpu));
    match pass_with(scene, pass, settings, masks, cpu) {
        Ok(out) => out,
        Err(never) => match never {},
    }
}

/// [`vcm_pass`] with the merging pairs found by `engine` (on Vulkan: listed
/// by the breadth-first search and weighed on the host, summed in the
/// order the CPU search sums them, so both give the same image bit for
/// bit).
///
/// # Errors
/// A Vulkan failure where `SIMPPM_REQUIRE_VULKAN=1` forbids falling back
/// to the CPU.
///
/// # Panics
/// Where `masks` is not one per pixel.
pub fn vcm_pass_on(
    scene: &Scene,
    pass: u32,
    settings: &VcmSettings,
    masks: Option<&[Mask]>,
    engine: &mut SearchEngine,
) -> Result<VcmPass> {
    pass_with(scene, pass, settings, masks, |q, p, r| engine.pairs(q, p, r))
}

/// The pairs merging weighs (`None`: the CPU search weighs them in its
/// leaves), and which search found them.
type Listing = (Option<BfsPairs>, SearchForm);

/// [`vcm_pass`], `pairs` listing the merging pairs.
fn pass_with<E>(
    scene: &Scene,
    pass: u32,
    settings: &VcmSettings,
    masks: Option<&[Mask]>,
    pairs: impl FnMut(&[Query], &[Photon], f32) -> std::result::Result<Listing, E>,
) -> std::result::Result<VcmPass, E> {
    let pixels = scene.camera.pixels();
    let all = vec![Mask::ALL; if masks.is_none() { pixels } else { 0 }];
    let pilot = masks.is_none();
    let masks = masks.unwrap_or(&all);
    assert_eq!(masks.len(), pixels, "one mask per pixel");
    if !pilot && masks.iter().all(|&m| m == Mask::NONE) {
        // Every pixel path-traced: the path tracer's pass (each pixel its
        // value below, without the tallies).
        let t = Instant::now();
        let values = path_pass(scene, pass, settings.seed, settings.max_depth);
        return Ok(VcmPass {
            values,
            camera_time: t.elapsed(),
            ..VcmPass::default()
        });
    }
    let f = Factors::new(settings.radius, settings.light_paths);
    let ctx = Context {
        scene,
        settings,
        f,
        masks,
        pilot,
    };
    let t = Instant::now();
    let (paths, splats) = if masks.iter().any(|m| m.needs_light_paths()) {
        ctx.light_paths(pass)
    } else {
        (
            LightPaths {
                vertices: Vec::new(),
                ends: vec![0; settings.light_paths],
                segments: 0,
            },
            Vec::new(),
        )
    };
    let light_time = t.elapsed();

    let t = Instant::now();
    let cam = &scene.camera;
    let width = cam.width as usize;
    let rows: Vec<(Vec<Tally>, Vec<CameraVertex>)> = (0..cam.height as usize)
        .into_par_iter()
        .map(|y| {
            let mut merges = Vec::new();
            let row = (0..width)
                .map(|x| {
                    let pixel = y * width + x;
                    // A path-traced pixel is the path tracer's: its own
                    // rule (light samples alone at diffuse vertices) and
                    // sample stream, the same value bit for bit.
                    let path_traced = || {
                        let mut s = PathSampler::new(
                            u64::from(pass),
                            hash_words(&[settings.seed, PATH_STREAM, pixel as u32]),
                        );
                        let dir = camera_ray(scene, x, y, &mut s);
                        path_radiance(scene, cam.eye, dir, &mut s, settings.max_depth, &mut NoGather)
                    };
                    if !pilot && masks[pixel] == Mask::NONE {
                        let rgb = path_traced();
                        return Tally {
                            rgb,
                            lum: [luminance(rgb), 0.0, 0.0, 0.0],
                            ..Tally::default()
                        };
                    }
                    let mut s = PathSampler::new(
                        u64::from(pass),
                        hash_words(&[settings.seed, CAMERA_STREAM, pixel as u32]),
                    );
                    let light = paths.path(pixel % settings.light_paths);
                    let mut t = ctx.camera_path(pixel, x, y, light, &mut s, &mut merges);
                    if pilot {
                        // The path tracer's lane is the path tracer's own
                        // sample (its cost counted as the camera path's
                        // path-tracing work).
                        t.lum[0] = luminance(path_traced());
                    }
                    t
                })
                .collect();
            (row, merges)
        })
        .collect();
    let mut tallies = Vec::with_capacity(pixels);
    let mut cams = Vec::new();
    for (row, merges) in rows {
        tallies.extend(row);
        cams.extend(merges);
    }
    let camera_time = t.elapsed();

    let t = Instant::now();
    let (search_stats, search_form) = ctx.merge(&cams, &paths.vertices, &mut tallies, pairs)?;
    let merge_time = t.elapsed();

    let t = Instant::now();
    for chunk in &splats {
        for sp in chunk {
            let p = &mut tallies[sp.pixel as usize];
            p.rgb += Vec3::from(sp.rgb);
            for k in 0..4 {
                p.lum[k] += sp.lum[k];
            }
            p.missed[0] += sp.missed;
            if pilot {
                // A splat is a shadow ray of the lanes that connect.
                p.cost[1] += Cost::SHADOW;
                p.cost[3] += Cost::SHADOW;
            }
        }
    }
    let values = tallies.iter().map(|t| t.rgb.to_array()).collect();
    let pilot = pilot.then(|| {
        tallies
            .iter()
            .map(|t| PilotSample {
                lum: t.lum,
                cost: t.cost,
                missed: t.missed,
            })
            .collect()
    });
    Ok(VcmPass {
        values,
        pilot,
        light_cost: [
            paths.segments as f32 * Cost::LIGHT_RAY,
            paths.vertices.len() as f32 * Cost::PHOTON,
        ],
        light_vertices: paths.vertices.len(),
        camera_vertices: cams.len(),
        light_time: light_time + t.elapsed(),
        camera_time,
        merge_time,
        search_stats,
        search_form,
    })
}

/// A pass's shared inputs.
struct Context<'a> {
    scene: &'a Scene,
    settings: &'a VcmSettings,
    f: Factors,
    masks: &'a [Mask],
    /// A pilot pass: every camera path weighed under all four masks.
    pilot: bool,
}

impl Context<'_> {
    /// The weight of a contribution of technique `t` whose MIS weight is
    /// `mis` ([`VcmSettings::only`]).
    #[inline]
    fn weigh(&self, t: Technique, mis: f32) -> f32 {
        match self.settings.only {
            Some(only) if !self.pilot => f32::from(u8::from(only == t)),
            _ => mis,
        }
    }

    fn lanes(&self, pixel: usize) -> Lanes {
        if self.pilot {
            Lanes::PILOT
        } else {
            Lanes::one(self.masks[pixel])
        }
    }

    /// Traces the pass's light paths: their vertices, and per chunk of
    /// paths the light-tracing splats in path order.
    fn light_paths(&self, pass: u32) -> (LightPaths, Vec<Vec<Splat>>) {
        let n = self.settings.light_paths;
        let seed = hash_words(&[self.settings.seed, LIGHT_STREAM, pass]);
        let chunks: Vec<LightChunk> = (0..n.div_ceil(LIGHT_CHUNK))
            .into_par_iter()
            .map(|c| {
                let (mut vertices, mut ends, mut splats, mut segments) =
                    (Vec::new(), Vec::new(), Vec::new(), 0);
                for i in c * LIGHT_CHUNK..((c + 1) * LIGHT_CHUNK).min(n) {
                    let mut s = PathSampler::new(i as u64, seed);
                    segments += self.light_path(&mut s, &mut vertices, &mut splats);
                    ends.push(vertices.len() as u32);
                }
                (vertices, ends, splats, segments)
            })
            .collect();
        let mut paths = LightPaths {
            vertices: Vec::new(),
            ends: Vec::with_capacity(n),
            segments: 0,
        };
        let mut splats = Vec::with_capacity(chunks.len());
        for (v, e, s, segments) in chunks {
            let base = paths.vertices.len() as u32;
            paths.ends.extend(e.iter().map(|&x| x + base));
            paths.vertices.extend(v);
            paths.segments += segments;
            splats.push(s);
        }
        (paths, splats)
    }

    /// One light path: its vertices stored, each connected to the camera;
    /// returns the segments traced.
    fn light_path(&self, s: &mut PathSampler, out: &mut Vec<LightVertex>, splats: &mut Vec<Splat>) -> u64 {
        let (scene, st, f) = (self.scene, self.settings, &self.f);
        let Some(start) = emit(scene, s, f) else {
            return 0;
        };
        let (mut ray, mut partial) = (start.ray, start.partial);
        let mut reach = LightReach::start(start.hittable);
        for depth in 0..st.max_depth {
            let segments = u64::from(depth) + 1;
            let Some(hit) = scene.intersect(ray.origin, ray.dir) else {
                return segments;
            };
            let m = &scene.materials[hit.material as usize];
            let wl = -ray.dir;
            let d2 = (hit.position - ray.origin).length_squared();
            let finite = depth > 0 || !start.infinite;
            partial.arrive(finite.then_some(d2), wl.dot(hit.shading_normal).abs());
            let (dir, factor, cos) = if m.is_specular() {
                let (dir, w, cos) = specular_bounce(scene, &hit, m, wl, true, s);
                partial.specular(cos);
                reach.specular();
                (dir, w, None)
            } else {
                let Some(bsdf) = VertexBsdf::new(scene, &hit, m, wl) else {
                    return segments;
                };
                reach.diffuse(depth == 0);
                if !bsdf.glossy() {
                    partial.close();
                }
                let v = LightVertex {
                    bsdf,
                    wl,
                    weight: ray.weight,
                    partial,
                    reach,
                    depth,
                };
                if let Some(splat) = self.to_camera(&v) {
                    splats.push(splat);
                }
                out.push(v);
                // A deeper vertex would complete only paths too long.
                if depth + 1 >= st.max_depth {
                    return segments;
                }
                let Some(x) = bsdf.sample_light(wl, s) else {
                    return segments;
                };
                (x.dir, x.weight, Some(x))
            };
            let survive = factor.max_element().min(1.0);
            if !positive(survive) || s.next_1d() >= survive {
                return segments;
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
        u64::from(st.max_depth)
    }

    /// Light vertex `v` connected to the eye, if its pixel connects: the
    /// splat (in a pilot pass also where it adds nothing: it counts as a
    /// shadow ray of its pixel).
    fn to_camera(&self, v: &LightVertex) -> Option<Splat> {
        // Direct light is the light samples' ([`direct_light_sample_weight`];
        // a test's technique alone draws it too).
        if v.depth == 0 && self.settings.only.is_none() {
            return None;
        }
        let cam = &self.scene.camera;
        let y = v.bsdf.hit.position;
        let (px, py, cos_cam) = cam.project(y)?;
        let (x, y_px) = (
            (px as usize).min(cam.width as usize - 1),
            (py as usize).min(cam.height as usize - 1),
        );
        let pixel = y_px * cam.width as usize + x;
        let lanes = self.lanes(pixel);
        if !lanes.connect() {
            return None;
        }
        let mut splat = Splat {
            pixel: pixel as u32,
            rgb: [0.0; 3],
            lum: [0.0; 4],
            missed: 0.0,
        };
        let none = self.pilot.then_some(splat);
        let to = cam.eye - y;
        let d2 = to.length_squared();
        let w = to / d2.sqrt();
        let Some(e) = v.bsdf.eval(w, v.wl) else {
            return none;
        };
        if self.scene.occluded(y, cam.eye) {
            return none;
        }
        let dp = cam.image_plane_distance();
        // A camera path's density of reaching y, per unit pixel area.
        let camera_pdf = dp * dp / (cos_cam * cos_cam * cos_cam) * v.bsdf.cos(w) / d2;
        let value = v.weight * e.f * (v.bsdf.light_correction(v.wl, w) * camera_pdf / self.f.light_paths);
        if !value.is_finite() {
            return none;
        }
        let y = luminance(value);
        for k in 0..lanes.n {
            let mask = lanes.masks[k];
            if !mask.connect {
                continue;
            }
            let mw = self.weigh(
                Technique::LightTracing,
                camera_weight(&v.partial.eval(mask, true), camera_pdf, e.pdf_l, &self.f, mask),
            );
            if k == lanes.image {
                splat.rgb = (value * mw).to_array();
                if self.pilot && v.reach.misses(None)[0] {
                    splat.missed = y * mw;
                }
            }
            splat.lum[k] = y * mw;
        }
        Some(splat)
    }

    /// Pixel `(x, y)`'s camera path: what it finds, its merging vertices
    /// appended to `merges`.
    fn camera_path(
        &self,
        pixel: usize,
        x: usize,
        y: usize,
        light: &[LightVertex],
        s: &mut PathSampler,
        merges: &mut Vec<CameraVertex>,
    ) -> Tally {
        let (scene, st, f) = (self.scene, self.settings, &self.f);
        let cam = &scene.camera;
        let dir = camera_ray(scene, x, y, s);
        let cos = dir.dot(cam.forward());
        let dp = cam.image_plane_distance();
        let lanes = self.lanes(pixel);
        let mut partial = [Partial::camera(dp * dp / (cos * cos * cos), f); 4];
        let mut ray = PathRay {
            origin: cam.eye,
            dir,
            weight: Vec3::ONE,
        };
        let mut t = Tally::default();
        // A camera background is seen, never lighting (as the path
        // tracer's): it counts until the path scatters off a diffuse
        // surface.
        let mut background_seen = true;
        let mut bounces = 0;
        // Whether the last vertex was non-specular (the camera is), and
        // whether two consecutive ones were ([`LightReach::misses`]).
        let (mut last_diffuse, mut edge) = (true, false);
        // Where the next non-specular vertex stands for merging.
        let mut merging = MergeReach::START;
        for depth in 0..=st.max_depth {
            t.charge(&lanes, Cost::RAY, |_| true);
            let Some(hit) = scene.intersect(ray.origin, ray.dir) else {
                if scene.environment.is_some() {
                    let c = ray.weight * scene.escaped(ray.dir);
                    if depth == 0 {
                        t.add(&lanes, c, DRAWN, |_| 1.0);
                    } else {
                        let (direct, emission) = environment_hit(scene, ray.dir);
                        let first = depth == 1 && bounces == 1;
                        t.add(&lanes, c, DRAWN, |k| {
                            let mis = if first {
                                direct_hit_weight(&partial[k], direct)
                            } else {
                                hit_weight(&partial[k], direct, emission)
                            };
                            self.weigh(Technique::Hit, mis)
                        });
                    }
                } else if background_seen {
                    t.add(&lanes, ray.weight * scene.escaped(ray.dir), DRAWN, |_| 1.0);
                }
                break;
            };
            let m = &scene.materials[hit.material as usize];
            let we = -ray.dir;
            let d2 = (hit.position - ray.origin).length_squared();
            let cos_in = we.dot(hit.shading_normal).abs();
            for p in &mut partial[..lanes.n] {
                p.arrive(d2, cos_in);
            }
            if hit.front && m.is_emissive() {
                let c = ray.weight * m.ke;
                match (depth, area_hit(scene, &hit, ray.dir)) {
                    (0, _) | (_, None) => t.add(&lanes, c, DRAWN, |_| 1.0),
                    (_, Some((direct, emission))) => {
                        let first = depth == 1 && bounces == 1;
                        t.add(&lanes, c, DRAWN, |k| {
                            let mis = if first {
                                direct_hit_weight(&partial[k], direct)
                            } else {
                                hit_weight(&partial[k], direct, emission)
                            };
                            self.weigh(Technique::Hit, mis)
                        });
                    }
                }
            }
            if depth == st.max_depth {
                break;
            }
            if m.is_specular() {
                let (dir, w, cos) = specular_bounce(scene, &hit, m, we, false, s);
                for p in &mut partial[..lanes.n] {
                    p.specular(cos);
                }
                last_diffuse = false;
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
            edge |= last_diffuse;
            last_diffuse = true;
            let reach = merging.at(bsdf.glossy());
            self.light_sample(
                &bsdf,
                we,
                &partial,
                &lanes,
                reach,
                depth == 0,
                ray.weight,
                s,
                &mut t,
            );
            if lanes.connect() {
                for v in light {
                    if depth + v.depth + 2 <= st.max_depth {
                        t.charge(&lanes, Cost::CONNECT, |m| m.connect);
                        self.connect(&bsdf, we, &partial, &lanes, reach, v, ray.weight, &mut t);
                    }
                }
            }
            if lanes.merge() && reach.here {
                t.charge(&lanes, Cost::QUERY, |m| m.merge);
                merges.push(CameraVertex {
                    bsdf,
                    we,
                    weight: ray.weight,
                    partial: partial[lanes.image],
                    partial_merge: partial[if self.pilot { 2 } else { lanes.image }],
                    edge,
                    beyond: reach.beyond,
                    depth,
                    pixel: pixel as u32,
                });
            }
            merging = reach.next();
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
            for k in 0..lanes.n {
                partial[k].scatter(x.cos, x.forward, x.reverse, f, lanes.masks[k], reach);
            }
            ray = PathRay {
                origin: hit.position,
                dir: x.dir,
                weight: weight * x.weight,
            };
            if !positive(ray.weight.max_element()) {
                break;
            }
        }
        t
    }

    /// A light sample at the camera vertex `bsdf` (seen from `we`, its
    /// merge reach `reach`, `first` whether it is the camera path's first
    /// vertex: [`direct_light_sample_weight`], the camera path's weight
    /// `weight`).
    #[allow(clippy::too_many_arguments)]
    fn light_sample(
        &self,
        bsdf: &VertexBsdf,
        we: Vec3,
        partial: &[Partial; 4],
        lanes: &Lanes,
        reach: MergeReach,
        first: bool,
        weight: Vec3,
        s: &mut PathSampler,
        t: &mut Tally,
    ) {
        let x = bsdf.hit.position;
        let Some(d) = sample_direct(self.scene, x, s) else {
            return;
        };
        let Some(e) = bsdf.eval(we, d.w) else {
            return;
        };
        t.charge(lanes, Cost::SHADOW, |_| true);
        if self.scene.occluded(x, d.far) {
            return;
        }
        let cos = bsdf.cos(d.w);
        let c = weight * e.f * d.li * cos;
        t.add(lanes, c, DRAWN, |k| {
            let mis = if first {
                direct_light_sample_weight(e.pdf_l, d.pdf)
            } else {
                light_sample_weight(
                    &partial[k],
                    e.pdf_l,
                    e.pdf_e,
                    d.pdf,
                    d.emission_ratio * cos,
                    &self.f,
                    lanes.masks[k],
                    reach,
                )
            };
            self.weigh(Technique::LightSample, mis)
        });
    }

    /// The connection of a camera vertex (its merge reach `reach`) with
    /// light vertex `v`.
    #[allow(clippy::too_many_arguments)]
    fn connect(
        &self,
        bsdf: &VertexBsdf,
        we: Vec3,
        partial: &[Partial; 4],
        lanes: &Lanes,
        reach: MergeReach,
        v: &LightVertex,
        weight: Vec3,
        t: &mut Tally,
    ) {
        let x = bsdf.hit.position;
        let to = v.bsdf.hit.position - x;
        let d2 = to.length_squared();
        if !(d2 > 0.0 && d2.is_finite()) {
            return;
        }
        let w = to / d2.sqrt();
        let Some(ec) = bsdf.eval(we, w) else {
            return;
        };
        let Some(el) = v.bsdf.eval(-w, v.wl) else {
            return;
        };
        if self.scene.occluded(x, v.bsdf.hit.position) {
            return;
        }
        let (cc, cl) = (bsdf.cos(w), v.bsdf.cos(w));
        let g = cc * cl * v.bsdf.light_correction(v.wl, -w) / d2;
        let c = weight * ec.f * el.f * v.weight * g;
        t.add(lanes, c, v.reach.misses(None), |k| {
            let mask = lanes.masks[k];
            if !mask.connect {
                return 0.0;
            }
            let mis = connection_weight(
                &partial[k],
                &v.partial.eval(mask, reach.beyond),
                ec.pdf_l * cl / d2,
                el.pdf_e * cc / d2,
                ec.pdf_e,
                el.pdf_l,
                &self.f,
                mask,
                reach,
            );
            self.weigh(Technique::Connection, mis)
        });
    }

    /// Merges the camera vertices `cams` with the light vertices through
    /// the range search (the pairs `pairs` lists, or the CPU search's),
    /// adding to their pixels' tallies.
    fn merge<E>(
        &self,
        cams: &[CameraVertex],
        lights: &[LightVertex],
        tallies: &mut [Tally],
        mut pairs: impl FnMut(&[Query], &[Photon], f32) -> std::result::Result<Listing, E>,
    ) -> std::result::Result<(SearchStats, Option<SearchForm>), E> {
        let (st, f) = (self.settings, &self.f);
        if cams.is_empty() || lights.is_empty() {
            return Ok((SearchStats::default(), None));
        }
        let queries: Vec<Query> = cams
            .iter()
            .enumerate()
            .map(|(i, c)| {
                Query::new(
                    c.bsdf.hit.position.to_array(),
                    c.bsdf.hit.shading_normal.to_array(),
                    i as u32,
                    [1.0; 3],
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
        let pilot = self.pilot;
        // Per pair: the image's value (RGB), in a pilot pass merging
        // alone's luminance and the image's the path tracer and
        // connections miss, and 1 (the pairs counted).
        let weight = |q: &Query, p: &Photon| -> [f32; 7] {
            let c = &cams[q.pixel as usize];
            let v = &lights[p._pad1 as usize];
            let none = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
            // Direct light is the light samples' ([`direct_light_sample_weight`];
            // a test's technique alone draws it too).
            if c.depth + v.depth + 1 > st.max_depth || (c.depth + v.depth == 0 && st.only.is_none()) {
                return none;
            }
            // Only light on the same surface (as the photon mapper's rule).
            let n = c.bsdf.hit.geometric_normal.dot(v.bsdf.hit.geometric_normal);
            if n <= 0.0 || n * n <= NORMAL_COS2_MIN {
                return none;
            }
            let Some(e) = c.bsdf.eval(c.we, v.wl) else {
                return none;
            };
            let mask = if pilot {
                Mask::ALL
            } else {
                self.masks[c.pixel as usize]
            };
            let light = v.partial.eval(mask, c.beyond);
            let mw = self.weigh(
                Technique::Merge,
                merge_weight(&c.partial, &light, e.pdf_l, e.pdf_e, f, mask),
            );
            let value = c.weight * e.f * v.weight * v.bsdf.deposit(v.wl);
            let rgb = value * mw;
            if !pilot {
                return [rgb.x, rgb.y, rgb.z, 0.0, 0.0, 0.0, 1.0];
            }
            let m = Mask::EVERY[2];
            let alone = luminance(value)
                * merge_weight(
                    &c.partial_merge,
                    &v.partial.eval(m, c.beyond),
                    e.pdf_l,
                    e.pdf_e,
                    f,
                    m,
                );
            let y = luminance(rgb);
            let missed = v
                .reach
                .misses(Some(c.edge))
                .map(|miss| if miss { y } else { 0.0 });
            [rgb.x, rgb.y, rgb.z, alone, missed[0], missed[1], 1.0]
        };
        let (listed, form) = pairs(&queries, &photons, st.radius)?;
        let (sums, stats) = match listed {
            Some(l) => (
                simppm_search::weighted_sums_of_pairs(&queries, &photons, &l.offsets, &l.photons, &weight),
                l.stats,
            ),
            None => simppm_search::weighted_sums(&queries, &photons, &SearchParams::new(st.radius), &weight),
        };
        for ((c, q), s) in cams.iter().zip(&queries).zip(&sums) {
            let norm = query_normalization(q) / f.light_paths;
            let t = &mut tallies[c.pixel as usize];
            let rgb = Vec3::new(s[0], s[1], s[2]) * norm;
            t.rgb += rgb;
            if pilot {
                t.lum[3] += luminance(rgb);
                t.lum[2] += s[3] * norm;
                t.missed[0] += s[4] * norm;
                t.missed[1] += s[5] * norm;
                for k in [2, 3] {
                    t.cost[k] += s[6] * Cost::PAIR;
                }
            } else {
                t.lum[0] += luminance(rgb);
            }
        }
        Ok((stats, Some(form)))
    }
}
