//! One pass of progressive photon mapping: query locations from the camera,
//! photons from the lights, the simultaneous range search, and the radius
//! schedule.

use crate::integrators::direct::{direct_glossy, direct_light_coated, EmissionWeight};
use crate::integrators::vertex::{
    adjoint_correction, bsdf_at, deposit_correction, diffuse_bounce, sample_glossy, sampling_normal,
};
use crate::materials::material::Surface;
use crate::materials::microfacet::{self, Glossy};
use crate::sampling::{cosine_hemisphere, hash_words, uniform_triangle, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use simppm_search::{Photon, Query};
use std::f32::consts::PI;

/// Photon paths traced per parallel task (fixed, so the photon order does not
/// depend on the thread count).
const PHOTON_CHUNK: usize = 4096;
/// Expected photons within r0 of a query per pass that the default radius
/// aims at, counting every photon path's first diffuse hit (24: half the
/// radius that 96 gave, which measured better at equal time with the
/// boundary bias that the larger radius brings; docs/ESTIMATOR.md).
const DEFAULT_PHOTONS_IN_RADIUS: f32 = 24.0;
/// The default radius schedule exponent α (Knaus and Zwicker's 2/3:
/// measured better than the seed's 1/2 at equal time; docs/ESTIMATOR.md).
pub const DEFAULT_ALPHA: f32 = 2.0 / 3.0;

/// The default least roughness (√α) of the glossy surfaces that caustic
/// photons are gathered on ([`CameraSettings::glossy_gather`]). Measured at
/// equal time (docs/ARCHITECTURE.md, "Design decisions").
pub const DEFAULT_GLOSSY_GATHER: f32 = 0.3;

/// Domain-separation tags for the sample streams.
const CAMERA_STREAM: u32 = 0x00ca_3e7a;
const PHOTON_STREAM: u32 = 0x0070_f070;

/// The squared radius of pass `k` (1-based): `r0² · k^(α−1)`.
pub fn radius_squared(r0: f32, alpha: f32, k: u32) -> f32 {
    r0 * r0 * (k.max(1) as f32).powf(alpha - 1.0)
}

/// The default initial radius for `photons` photon paths per pass.
///
/// The radius at which a query on a uniformly lit diffuse surface would hold
/// `DEFAULT_PHOTONS_IN_RADIUS` photons per pass (`√(24·A / (π·N))` with `A`
/// the diffuse area), clamped to between 1 and 8 pixel footprints at the
/// distance from the eye to `look_at`: small enough not to blur what the
/// image resolves, large enough not to be all noise.
pub fn default_radius(scene: &Scene, photons: usize) -> f32 {
    let cam = &scene.camera;
    let footprint = cam.pixel_footprint((cam.look_at - cam.eye).length());
    let density = (DEFAULT_PHOTONS_IN_RADIUS * scene.diffuse_area() / (PI * photons.max(1) as f32)).sqrt();
    density.clamp(footprint, 8.0 * footprint)
}

/// How the photon mapper counts light that reaches a query location
/// straight from a light (or through specular surfaces from the camera's
/// side only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DirectLight {
    /// Next-event estimation at the query location (one shadow ray to a
    /// light sample per query per pass); photons then carry only light that
    /// has bounced at least once (diffuse interreflection and every caustic
    /// path, light → specular → diffuse).
    #[default]
    Nee,
    /// Photons straight from the lights are stored too and carry the
    /// direct light (the seed's estimator).
    Photons,
}

/// What the camera rays of one pass produced.
#[derive(Debug, Default)]
pub struct CameraPass {
    /// Query locations, in pixel order.
    pub queries: Vec<Query>,
    /// Per pixel: emission (and background) seen directly or through
    /// specular bounces, and with [`DirectLight::Nee`] the direct light at
    /// the query location.
    pub emission: Vec<[f32; 3]>,
    /// Query locations on glossy surfaces (with
    /// [`CameraSettings::glossy_gather`]), in pixel order.
    pub glossy: Vec<GlossyQuery>,
}

/// A query location on a glossy surface: the photons found there are
/// weighted by the BSDF for their own direction of arrival.
#[derive(Clone, Copy, Debug)]
pub struct GlossyQuery {
    /// Position, pixel, shading normal (front side), depth limit; the
    /// filter is the camera path's weight over the disk's covered fraction.
    pub query: Query,
    /// The BSDF there (textures looked up), its shading frame and the
    /// direction to the camera: what the search weighs each photon with.
    pub lobe: simppm_search::lobe::Lobe,
}

/// Traces one jittered camera ray per pixel through specular bounces to its
/// first non-specular hit.
pub fn camera_pass(scene: &Scene, pass: u32, settings: &CameraSettings) -> CameraPass {
    let seed = settings.seed;
    let cam = &scene.camera;
    let width = cam.width as usize;
    let rows: Vec<CameraPass> = (0..cam.height as usize)
        .into_par_iter()
        .map(|y| {
            let mut queries = Vec::with_capacity(width);
            let mut emission = Vec::with_capacity(width);
            let mut glossy = Vec::new();
            for x in 0..width {
                let pixel = (y * width + x) as u32;
                let mut s = PathSampler::new(u64::from(pass), hash_words(&[seed, CAMERA_STREAM, pixel]));
                let [jx, jy] = s.next2();
                let dir = cam.direction(x as f32 + jx, y as f32 + jy);
                let (q, e) = trace_camera_path(scene, cam.eye, dir, pixel, &mut s, settings, &mut glossy);
                if let Some(q) = q {
                    queries.push(q);
                }
                emission.push(e.to_array());
            }
            CameraPass {
                queries,
                emission,
                glossy,
            }
        })
        .collect();
    let mut out = CameraPass {
        queries: Vec::with_capacity(cam.pixels()),
        emission: Vec::with_capacity(cam.pixels()),
        glossy: Vec::new(),
    };
    for row in rows {
        out.queries.extend(row.queries);
        out.emission.extend(row.emission);
        out.glossy.extend(row.glossy);
    }
    out
}

/// Where a camera path stands against the caustic photons of the glossy
/// query locations it made.
#[derive(Clone, Copy, PartialEq, Eq)]
enum CausticChain {
    /// No gathering glossy vertex since the last other non-specular one.
    None,
    /// The last non-specular vertex gathered caustic photons.
    Gathered,
    /// ... and specular bounces followed: light found now is a caustic at
    /// that vertex, which its photons carry.
    Specular,
}

/// Follows one camera path: emission and light samples into the returned
/// value, its diffuse query location (if it reaches one) returned, glossy
/// ones pushed to `glossy`.
fn trace_camera_path(
    scene: &Scene,
    mut origin: Vec3,
    mut dir: Vec3,
    pixel: u32,
    s: &mut PathSampler,
    settings: &CameraSettings,
    glossy: &mut Vec<GlossyQuery>,
) -> (Option<Query>, Vec3) {
    let &CameraSettings {
        max_depth,
        direct,
        light_samples,
        boundary_radius,
        glossy_gather,
        ..
    } = settings;
    let mut weight = Vec3::ONE;
    let mut emitted = Vec3::ZERO;
    let mut emission = EmissionWeight::Full;
    let mut chain = CausticChain::None;
    // `bounce` scattering events so far: emission seen now closes a path of
    // `bounce` bounces; a query here one of `bounce + 1` plus the photon's.
    for bounce in 0..=max_depth {
        let counts = chain != CausticChain::Specular;
        let Some(hit) = scene.intersect(origin, dir) else {
            if counts {
                emitted += weight * scene.escaped(dir) * emission.weight(scene, dir, None);
            }
            return (None, emitted);
        };
        let m = &scene.materials[hit.material as usize];
        if hit.front && m.is_emissive() && counts {
            emitted += weight * m.ke * emission.weight(scene, dir, Some(&hit));
        }
        if bounce == max_depth {
            break;
        }
        // The query location on a diffuse surface (or a plastic's base) of
        // reflectance `kd`, seen through a coat of index `coat`.
        let query = |weight: Vec3, kd: Vec3, coat: Option<f32>, s: &mut PathSampler, emitted: &mut Vec3| {
            let filter = weight * kd / PI;
            if direct == DirectLight::Nee {
                let mut e = Vec3::ZERO;
                for _ in 0..light_samples {
                    e += direct_light_coated(scene, &hit, coat, s);
                }
                *emitted += filter * e / light_samples.max(1) as f32;
            }
            // The photons' share: divided by the part of the disk on this surface.
            let filter = match boundary_radius {
                Some(r) if r > 0.0 && r.is_finite() => {
                    filter / boundary_fraction(scene, &hit, r, s.next_1d())
                }
                _ => filter,
            };
            Query::new(
                hit.position.to_array(),
                hit.shading_normal.to_array(),
                pixel,
                filter.to_array(),
            )
            .with_depth_limit(max_depth - 1 - bounce)
        };
        let wo = -dir;
        let next = match m.surface {
            Surface::Diffuse => {
                let kd = scene.reflectance(&hit);
                if !hit.front || kd.max_element() <= 0.0 {
                    return (None, emitted);
                }
                let q = query(weight, kd, None, s, &mut emitted);
                return (Some(q), emitted);
            }
            Surface::Glossy(Glossy::Plastic { ggx, ior, .. }) => {
                // One lobe per path: the coat's reflection, continued, or
                // the base, where photons are gathered (their flux already
                // carries the coat's transmission on the way in).
                let kd = scene.reflectance(&hit);
                let cos_o = wo.dot(hit.shading_normal);
                if !hit.front || cos_o <= 0.0 {
                    return (None, emitted);
                }
                let p = microfacet::plastic_spec_probability(cos_o, ior, kd);
                if s.next_1d() >= p {
                    let kd = kd * microfacet::coat_transmission(cos_o, ior);
                    let q = query(weight / (1.0 - p), kd, Some(ior), s, &mut emitted);
                    return (Some(q), emitted);
                }
                let coat = Glossy::plastic_coat(ggx, ior);
                weight /= p;
                let (direct, next) = glossy_vertex(scene, &hit, &coat, wo, Vec3::ONE, s);
                emitted += weight * direct;
                chain = CausticChain::None;
                next
            }
            Surface::Glossy(g) if stores_glossy_photons(m, glossy_gather) => {
                let bsdf = bsdf_at(scene, &hit, g);
                let filter = match boundary_radius {
                    Some(r) if r > 0.0 && r.is_finite() => {
                        weight
                            / boundary_fraction_for(
                                scene,
                                &hit,
                                r,
                                s.next_1d(),
                                Stored::Glossy(glossy_gather),
                            )
                    }
                    _ => weight,
                };
                let q = Query::new(
                    hit.position.to_array(),
                    hit.shading_normal.to_array(),
                    pixel,
                    filter.to_array(),
                )
                .with_depth_limit(max_depth - 1 - bounce);
                let frame = crate::geometry::Frame::new(hit.shading_normal);
                glossy.push(GlossyQuery {
                    query: q,
                    lobe: bsdf.lobe(frame.axes(), frame.to_local(wo)),
                });
                let (direct, next) = glossy_vertex(scene, &hit, &g, wo, m.tf, s);
                emitted += weight * direct;
                chain = CausticChain::Gathered;
                next
            }
            Surface::Glossy(g) => {
                let (direct, next) = glossy_vertex(scene, &hit, &g, wo, m.tf, s);
                emitted += weight * direct;
                chain = CausticChain::None;
                next
            }
            Surface::Mirror | Surface::Dielectric => {
                let e = specular_event(scene, m, &hit, dir, s);
                if chain != CausticChain::None {
                    chain = CausticChain::Specular;
                }
                Some((e.direction, e.weight * e.radiance_scale, EmissionWeight::Full))
            }
        };
        let Some((d, w, e)) = next else {
            return (None, emitted);
        };
        weight *= w;
        if weight.max_element() <= 0.0 {
            return (None, emitted);
        }
        emission = e;
        origin = hit.position;
        dir = d;
    }
    (None, emitted)
}

/// The scattering of direction `dir` at a mirror or glass `hit` of `m`.
fn specular_event(
    scene: &Scene,
    m: &crate::materials::material::Material,
    hit: &crate::scene::SurfaceHit,
    dir: Vec3,
    s: &mut PathSampler,
) -> crate::materials::material::SpecularEvent {
    let kind = m.surface.specular().expect("a specular surface");
    let mut e = crate::materials::material::scatter_specular(
        kind,
        m,
        dir,
        hit.shading_normal,
        hit.front,
        s.next_1d(),
    );
    if kind == crate::materials::material::Specular::Mirror {
        e.weight *= scene.specular_tint(hit);
    }
    e
}

/// A camera path's glossy vertex: the light sample (weighted against the
/// BSDF's), and the next direction with its weight and how emission found
/// along it counts.
fn glossy_vertex(
    scene: &Scene,
    hit: &crate::scene::SurfaceHit,
    bsdf: &Glossy,
    wo: Vec3,
    tf: Vec3,
    s: &mut PathSampler,
) -> (Vec3, Option<(Vec3, Vec3, EmissionWeight)>) {
    let direct = direct_glossy(scene, hit, bsdf, 1.0, wo, s);
    let Some(b) = sample_glossy(hit, bsdf, wo, tf, s) else {
        return (direct, None);
    };
    let next = Some((
        b.direction,
        b.weight * b.radiance_scale,
        EmissionWeight::Mis {
            position: hit.position,
            normal: sampling_normal(hit, wo),
            pdf: b.pdf,
        },
    ));
    (direct, next)
}

/// What shapes a pass's camera paths besides the scene.
#[derive(Clone, Copy, Debug)]
pub struct CameraSettings {
    /// Seed of the render.
    pub seed: u32,
    /// Longest path in bounces.
    pub max_depth: u32,
    /// How direct light is counted.
    pub direct: DirectLight,
    /// Light samples (shadow rays) per query location with
    /// [`DirectLight::Nee`].
    pub light_samples: u32,
    /// The pass's search radius, for [`boundary_fraction`]; `None` leaves
    /// the filters uncorrected.
    pub boundary_radius: Option<f32>,
    /// Make glossy query locations on rough metal and rough glass of at
    /// least this roughness (√α, as in MTL `Pr`; `None`: none). They gather
    /// the caustic photons (every bounce since the light specular, at least
    /// one); the camera path goes on through the surface as it would
    /// without gathering, and leaves the light it finds through specular
    /// surfaces alone (the photons carry it).
    pub glossy_gather: Option<f32>,
}

/// Directions per query location that [`boundary_fraction`] probes.
const BOUNDARY_RAYS: usize = 4;
/// The smallest disk fraction credited (a query in a three-way corner sees
/// a quarter of its disk; below an eighth the estimate is all noise).
const BOUNDARY_MIN_FRACTION: f32 = 0.125;
/// Bisection steps that place a convex edge along a direction (its reach
/// then known within `r / 2^(steps + 1)`).
const BOUNDARY_EDGE_STEPS: u32 = 3;

/// Whether photons landing at `hit` would count for a query of unit normal
/// `n`: a front-facing diffuse surface that stores photons, its normal
/// within the acceptance rule's 60° of `n` (the same surface continuing,
/// a shallow bend or a mesh's next facet, not a wall or a step).
fn lands_photons(scene: &Scene, hit: &crate::scene::SurfaceHit, n: Vec3, stored: Stored) -> bool {
    let m = &scene.materials[hit.material as usize];
    let c = hit.shading_normal.dot(n);
    let stores = match stored {
        Stored::Diffuse => hit.front && m.stores_photons(),
        Stored::Glossy(min_alpha) => stores_glossy_photons(m, min_alpha),
    };
    stores && c > 0.0 && c * c > simppm_search::NORMAL_COS2_MIN
}

/// Which photons a query gathers.
#[derive(Clone, Copy, Debug)]
enum Stored {
    /// Those on diffuse surfaces and plastic bases (front sides).
    Diffuse,
    /// Those on glossy surfaces of at least this roughness (either side).
    Glossy(Option<f32>),
}

/// Whether photons are stored on `m` for glossy queries: a rough metal or
/// rough glass of roughness (√α) at least `min_roughness`.
pub fn stores_glossy_photons(m: &crate::materials::material::Material, min_roughness: Option<f32>) -> bool {
    match m.surface {
        Surface::Glossy(Glossy::Plastic { .. }) => false,
        Surface::Glossy(g) => min_roughness.is_some_and(|r| g.alpha() >= r * r),
        _ => false,
    }
}

/// The fraction of the disk of radius `r` about the query at `hit` that its
/// own surface covers, the part where its photons can land, estimated
/// along `BOUNDARY_RAYS` directions of the tangent plane at stratified
/// angles (rotated by `u`): `(1/K) Σ (ρ_k/r)²`, the polar area of the
/// region reachable before the surface stops, over `π r²`.
///
/// Along each direction the surface stops at the nearest of
/// - a **concave crease**: the tangent ray meets a surface whose photons
///   would not count here (a wall meeting the floor, the corner of a room,
///   a box on a table); a surface that would count (a shallow bend up, the
///   next facet of a concave mesh) is taken to go on to the rim;
/// - a **convex edge**: the surface is gone beneath the tangent plane (a
///   ray down the normal from the tangent point finds, within `r`, no
///   surface whose photons would count: a table's edge, a box's top face
///   meeting its side), placed by bisection.
///
/// A query within `r` of either finds photons only on that part of its
/// disk; dividing the flux by the whole disk made it dark there (the
/// boundary bias). 1 in the open.
pub fn boundary_fraction(scene: &Scene, hit: &crate::scene::SurfaceHit, r: f32, u: f32) -> f32 {
    boundary_fraction_for(scene, hit, r, u, Stored::Diffuse)
}

/// [`boundary_fraction`] for a query that gathers the `stored` photons.
fn boundary_fraction_for(
    scene: &Scene,
    hit: &crate::scene::SurfaceHit,
    r: f32,
    u: f32,
    stored: Stored,
) -> f32 {
    let ng = hit.geometric_normal;
    let ns = hit.shading_normal;
    let (t, b) = crate::sampling::basis(ng);
    // Just above the surface, clear of the rays' self-intersection
    // epsilon, so that the tangent rays do not graze it.
    let lift = (1e-3 * r).max(4.0 * scene.ray_epsilon(hit.position));
    let origin = hit.position + ng * lift;
    // The probes down start a lift higher still: a surface rising less
    // than the tangent rays' lift is then at least a lift below them.
    let covered = |s: f32, dir: Vec3| {
        scene
            .intersect_within(origin + ng * lift + dir * s, -ng, r + 2.0 * lift)
            .is_some_and(|h| lands_photons(scene, &h, ns, stored))
    };
    let mut sum = 0.0f32;
    for k in 0..BOUNDARY_RAYS {
        let phi = std::f32::consts::TAU * (k as f32 + u) / BOUNDARY_RAYS as f32;
        let dir = t * phi.cos() + b * phi.sin();
        // Where the tangent ray meets a surface (or the disk's rim), and
        // whether that is this surface bending up (it goes on beyond).
        let (end, goes_on) = match scene.intersect_within(origin, dir, r) {
            Some(h) => (h.t.min(r), lands_photons(scene, &h, ns, stored)),
            None => (r, false),
        };
        // The surface reaches (just short of) that point, or it ends on
        // the way: bisect for the edge.
        let probe = 0.99 * end;
        let reach = if covered(probe, dir) {
            if goes_on {
                r
            } else {
                end
            }
        } else {
            let (mut lo, mut hi) = (0.0f32, probe);
            for _ in 0..BOUNDARY_EDGE_STEPS {
                let mid = 0.5 * (lo + hi);
                if covered(mid, dir) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        sum += (reach / r) * (reach / r);
    }
    (sum / BOUNDARY_RAYS as f32).max(BOUNDARY_MIN_FRACTION)
}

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
    /// [`CameraSettings::glossy_gather`]).
    pub glossy_gather: Option<f32>,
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
                trace_photon(scene, &mut s, count, max_depth, direct, &mut sink);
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

/// Radiance at the glossy query locations of a pass on the CPU:
/// `filter · Σ f(ωo, ωp) φp / (π r²)` over the glossy photons strictly
/// closer than `radius` that landed on a surface whose normal agrees with
/// the query's within the acceptance rule's 60° and within its depth limit
/// ([`simppm_search::lobe::Lobe::weight`]). The BSDF is evaluated in the
/// search's leaves, once per pair in range; the Vulkan search
/// (`simppm_scheduler::search_weighted`) sums the same terms in the same
/// order.
pub fn glossy_radiance(
    queries: &[GlossyQuery],
    photons: &[Photon],
    radius: f32,
) -> (Vec<[f32; 3]>, simppm_search::SearchStats) {
    // The records name their glossy query (a pixel may have several).
    let records: Vec<Query> = (0..)
        .zip(queries)
        .map(|(k, g)| Query { pixel: k, ..g.query })
        .collect();
    let weight = |q: &Query, p: &Photon| queries[q.pixel as usize].lobe.weight(q, p);
    let params = simppm_search::SearchParams::new(radius);
    simppm_search::weighted_radiance(&records, photons, &params, &weight)
}

fn trace_photon(
    scene: &Scene,
    s: &mut PathSampler,
    count: usize,
    max_depth: u32,
    direct: DirectLight,
    out: &mut PhotonSink<'_>,
) {
    // Emission: triangle by power, point uniform, direction cosine-weighted.
    let (li, pdf) = scene.light_distribution.sample(s.next_1d());
    let (u, v) = (s.next2(), s.next2());
    let (mut origin, mut dir, mut flux) = match scene.lights.get(li) {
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
                None => match scene.environment.as_ref().and_then(|env| env.emit(s)) {
                    Some(e) => e,
                    None => return,
                },
            };
            (e.origin, e.direction, e.flux / (pdf as f32 * count as f32))
        }
    };
    // `depth`: scattering events so far. A photon stored after `depth`
    // bounces completes, at a query reached through `s` specular bounces, a
    // path of `depth + 1 + s` bounces; the query's depth limit keeps that
    // within `max_depth`, so no stored photon is deeper than `max_depth − 1`.
    // `specular_only`: every bounce so far off a mirror or smooth glass.
    let mut specular_only = true;
    for depth in 0..max_depth {
        let Some(hit) = scene.intersect(origin, dir) else {
            return;
        };
        let m = &scene.materials[hit.material as usize];
        let wp = -dir;
        match m.surface {
            Surface::Diffuse => {
                let kd = scene.reflectance(&hit);
                if !hit.front || kd.max_element() <= 0.0 {
                    return;
                }
                // Flux per geometric area, seen by the shading normal.
                flux *= deposit_correction(&hit, wp);
                if depth > 0 || direct == DirectLight::Photons {
                    out.diffuse.push(Photon::new(
                        hit.position.to_array(),
                        hit.shading_normal.to_array(),
                        wp.to_array(),
                        flux.to_array(),
                        depth,
                    ));
                }
                // Diffuse bounce, Russian roulette on the reflectance.
                let survive = kd.max_element().min(1.0);
                if s.next_1d() >= survive {
                    return;
                }
                let Some(d) = diffuse_bounce(&hit, s) else {
                    return;
                };
                // With the deposit's factor above, the adjoint shading-normal
                // correction |wo·ns| |wi·ng| / (|wo·ng| |wi·ns|).
                let g = d.dot(hit.shading_normal);
                if g.is_nan() || g <= 0.0 {
                    return;
                }
                flux *= kd * (d.dot(hit.geometric_normal) / (g * survive));
                dir = d;
                specular_only = false;
            }
            Surface::Glossy(g) => {
                let bsdf = bsdf_at(scene, &hit, g);
                if let Glossy::Plastic { ior, kd, .. } = bsdf {
                    // The base stores the photon, with the share that
                    // crosses the coat on the way in.
                    let cos = wp.dot(hit.shading_normal);
                    if !hit.front || cos <= 0.0 {
                        return;
                    }
                    if kd.max_element() > 0.0 && (depth > 0 || direct == DirectLight::Photons) {
                        let deposit =
                            flux * (deposit_correction(&hit, wp) * microfacet::coat_transmission(cos, ior));
                        out.diffuse.push(Photon::new(
                            hit.position.to_array(),
                            hit.shading_normal.to_array(),
                            wp.to_array(),
                            deposit.to_array(),
                            depth,
                        ));
                    }
                } else if stores_glossy_photons(m, out.glossy_gather) && depth > 0 && specular_only {
                    out.glossy.push(Photon::new(
                        hit.position.to_array(),
                        hit.shading_normal.to_array(),
                        wp.to_array(),
                        (flux * deposit_correction(&hit, wp)).to_array(),
                        depth,
                    ));
                }
                let Some(b) = sample_glossy(&hit, &bsdf, wp, m.tf, s) else {
                    return;
                };
                // Flux: no (η_o/η_i)² on refraction; the adjoint
                // shading-normal correction; Russian roulette on the weight.
                let w = b.weight * adjoint_correction(&hit, wp, b.direction);
                let survive = w.max_element().min(1.0);
                if survive.is_nan() || survive <= 0.0 || s.next_1d() >= survive {
                    return;
                }
                flux *= w / survive;
                dir = b.direction;
                specular_only = false;
            }
            Surface::Mirror | Surface::Dielectric => {
                let e = specular_event(scene, m, &hit, dir, s);
                let survive = e.weight.max_element().min(1.0);
                if survive <= 0.0 || s.next_1d() >= survive {
                    return;
                }
                flux *= e.weight / survive;
                dir = e.direction;
            }
        }
        origin = hit.position;
    }
}
