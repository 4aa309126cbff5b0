//! The camera pass: one jittered camera path per pixel, through specular
//! and glossy bounces, to its query location on a diffuse surface (or a
//! plastic's base), making glossy query locations on the way where caustic
//! photons are gathered, with light samples and the emission it sees.

use super::boundary::{boundary_fraction_for, stores_glossy_photons, Stored};
use super::DirectLight;
use crate::geometry::Frame;
use crate::integrators::direct::{direct_glossy, direct_light_coated, EmissionWeight};
use crate::integrators::vertex::{PathRay, PathVertex, Scatter};
use crate::materials::material::Surface;
use crate::materials::microfacet::{self, Ggx, Glossy};
use crate::sampling::{hash_words, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use simppm_search::Query;
use std::f32::consts::PI;

/// Domain-separation tag of the camera paths' sample streams.
const CAMERA_STREAM: u32 = 0x00ca_3e7a;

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
    /// The pass's search radius: each query's.
    pub radius: f32,
    /// The pass's search radius, for [`super::boundary_fraction`]; `None`
    /// leaves the filters uncorrected.
    pub boundary_radius: Option<f32>,
    /// Make glossy query locations on rough metal and rough glass of at
    /// least this roughness (√α, as in MTL `Pr`; `None`: none). They gather
    /// the caustic photons (every bounce since the light specular, at least
    /// one); the camera path goes on through the surface as it would
    /// without gathering, and leaves the light it finds through specular
    /// surfaces alone (the photons carry it).
    pub glossy_gather: Option<f32>,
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

/// One camera path on its way: what stays fixed along it, and what it has
/// found so far.
struct CameraPath<'a> {
    scene: &'a Scene,
    settings: &'a CameraSettings,
    pixel: u32,
    /// Emission and light samples found so far, times the path's weight.
    emitted: Vec3,
    chain: CausticChain,
}

/// What a camera path does at a vertex.
enum Step {
    /// It ends at its (diffuse) query location.
    Query(Query),
    /// It ends without one.
    End,
    /// It goes on.
    Next(Scatter),
}

/// Follows one camera path: emission and light samples into the returned
/// value, its diffuse query location (if it reaches one) returned, glossy
/// ones pushed to `glossy`.
fn trace_camera_path(
    scene: &Scene,
    origin: Vec3,
    dir: Vec3,
    pixel: u32,
    s: &mut PathSampler,
    settings: &CameraSettings,
    glossy: &mut Vec<GlossyQuery>,
) -> (Option<Query>, Vec3) {
    let mut path = CameraPath {
        scene,
        settings,
        pixel,
        emitted: Vec3::ZERO,
        chain: CausticChain::None,
    };
    let mut ray = PathRay {
        origin,
        dir,
        weight: Vec3::ONE,
    };
    let mut emission = EmissionWeight::Full;
    // `bounce` scattering events so far: emission seen now closes a path of
    // `bounce` bounces; a query here one of `bounce + 1` plus the photon's.
    for bounce in 0..=settings.max_depth {
        let counts = path.chain != CausticChain::Specular;
        let Some(mut v) = ray.trace(scene, bounce) else {
            if counts {
                path.emitted += ray.escaped_radiance(scene, emission);
            }
            return (None, path.emitted);
        };
        if counts {
            if let Some(e) = v.emitted_radiance(scene, emission) {
                path.emitted += e;
            }
        }
        if bounce == settings.max_depth {
            break;
        }
        let next = match path.scatter(&mut v, s, glossy) {
            Step::Query(q) => return (Some(q), path.emitted),
            Step::End => return (None, path.emitted),
            Step::Next(next) => next,
        };
        ray = v.next(next.direction, next.weight);
        if ray.weight.max_element() <= 0.0 {
            return (None, path.emitted);
        }
        emission = next.emission;
    }
    (None, path.emitted)
}

impl CameraPath<'_> {
    /// The path at vertex `v`: a query location, the end, or the way on.
    fn scatter(
        &mut self,
        v: &mut PathVertex<'_>,
        s: &mut PathSampler,
        glossy: &mut Vec<GlossyQuery>,
    ) -> Step {
        match v.material.surface {
            Surface::Diffuse => {
                let kd = v.reflectance(self.scene);
                if !v.hit.front || kd.max_element() <= 0.0 {
                    return Step::End;
                }
                Step::Query(self.query(v, v.weight, kd, None, s))
            }
            Surface::Glossy(Glossy::Plastic { ggx, ior, .. }) => self.plastic(v, ggx, ior, s),
            Surface::Glossy(g) if stores_glossy_photons(v.material, self.settings.glossy_gather) => {
                glossy.push(self.glossy_query(v, g, s));
                self.chain = CausticChain::Gathered;
                self.glossy(v, &v.bsdf(self.scene, g), v.material.tf, s)
            }
            Surface::Glossy(g) => {
                self.chain = CausticChain::None;
                self.glossy(v, &v.bsdf(self.scene, g), v.material.tf, s)
            }
            Surface::Mirror | Surface::Dielectric => {
                let e = v.specular(self.scene, s);
                if self.chain != CausticChain::None {
                    self.chain = CausticChain::Specular;
                }
                Step::Next(Scatter {
                    direction: e.direction,
                    weight: e.camera_weight(),
                    emission: EmissionWeight::Full,
                })
            }
        }
    }

    /// A plastic: one lobe per path, the coat's reflection (continued) or
    /// the base, where photons are gathered (their flux already carries the
    /// coat's transmission on the way in).
    fn plastic(&mut self, v: &mut PathVertex<'_>, ggx: Ggx, ior: f32, s: &mut PathSampler) -> Step {
        let kd = v.reflectance(self.scene);
        let cos_o = v.wo.dot(v.hit.shading_normal);
        if !v.hit.front || cos_o <= 0.0 {
            return Step::End;
        }
        let p = microfacet::plastic_spec_probability(cos_o, ior, kd);
        if s.next_1d() >= p {
            let kd = kd * microfacet::coat_transmission(cos_o, ior);
            return Step::Query(self.query(v, v.weight / (1.0 - p), kd, Some(ior), s));
        }
        let coat = Glossy::plastic_coat(ggx, ior);
        v.weight /= p;
        self.chain = CausticChain::None;
        self.glossy(v, &coat, Vec3::ONE, s)
    }

    /// A glossy vertex continued: the light sample (weighted against the
    /// BSDF's) and a BSDF sample. (`bsdf` is the material's, its textures
    /// not looked up, as the camera pass was built.)
    fn glossy(&mut self, v: &PathVertex<'_>, bsdf: &Glossy, tf: Vec3, s: &mut PathSampler) -> Step {
        let direct = direct_glossy(self.scene, &v.hit, bsdf, 1.0, v.wo, s);
        let next = v.glossy_scatter(bsdf, tf, s);
        self.emitted += v.weight * direct;
        next.map_or(Step::End, Step::Next)
    }

    /// The query location on a diffuse surface (or a plastic's base) of
    /// reflectance `kd`, seen through a coat of index `coat`, for a path of
    /// weight `weight`; with [`DirectLight::Nee`] its light samples into
    /// `self.emitted`.
    fn query(
        &mut self,
        v: &PathVertex<'_>,
        weight: Vec3,
        kd: Vec3,
        coat: Option<f32>,
        s: &mut PathSampler,
    ) -> Query {
        let &CameraSettings {
            direct,
            light_samples,
            ..
        } = self.settings;
        let filter = weight * kd / PI;
        if direct == DirectLight::Nee {
            let mut e = Vec3::ZERO;
            for _ in 0..light_samples {
                e += direct_light_coated(self.scene, &v.hit, coat, s);
            }
            self.emitted += filter * e / light_samples.max(1) as f32;
        }
        // The photons' share: divided by the part of the disk on this surface.
        let filter = self.boundary_corrected(v, filter, Stored::Diffuse, s);
        self.record(v, filter)
    }

    /// The glossy query location at `v` on glossy material `g`: the query
    /// record and the BSDF (its textures looked up) that weighs photons.
    fn glossy_query(&self, v: &PathVertex<'_>, g: Glossy, s: &mut PathSampler) -> GlossyQuery {
        let bsdf = v.bsdf(self.scene, g);
        let stored = Stored::Glossy(self.settings.glossy_gather);
        let filter = self.boundary_corrected(v, v.weight, stored, s);
        let frame = Frame::new(v.hit.shading_normal);
        GlossyQuery {
            query: self.record(v, filter),
            lobe: bsdf.lobe(frame.axes(), frame.to_local(v.wo)),
        }
    }

    /// `filter` over the part of the disk at `v` that its `stored`
    /// photons can land on (with a boundary radius; one sample value).
    fn boundary_corrected(
        &self,
        v: &PathVertex<'_>,
        filter: Vec3,
        stored: Stored,
        s: &mut PathSampler,
    ) -> Vec3 {
        match self.settings.boundary_radius {
            Some(r) if r > 0.0 && r.is_finite() => {
                filter / boundary_fraction_for(self.scene, &v.hit, r, s.next_1d(), stored)
            }
            _ => filter,
        }
    }

    /// The query record at `v` of filter `filter`: paths through it end
    /// within the depth limit.
    fn record(&self, v: &PathVertex<'_>, filter: Vec3) -> Query {
        Query::new(
            v.hit.position.to_array(),
            v.hit.shading_normal.to_array(),
            self.pixel,
            filter.to_array(),
            self.settings.radius,
        )
        .with_depth_limit(self.settings.max_depth - 1 - v.depth)
    }
}
