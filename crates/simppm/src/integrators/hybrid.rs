//! Path tracing with photon-mapped caustics (`--integrator hybrid`): the
//! path tracer's camera paths, and at each path's first diffuse, plastic or
//! rough vertex a query location that gathers the pass's caustic photons.
//!
//! The two estimators split path space, so nothing is counted twice and
//! nothing is weighed. Take a full path from the light to the eye and its
//! vertex `x` nearest the eye that is diffuse, plastic or rough (metal or
//! glass of at least the gathering roughness): if the bounce just before
//! `x` on the light's side is off a mirror or smooth glass, the path is a
//! *caustic* at `x` and photons carry it; otherwise the path tracer does.
//! So a photon is stored where it lands on such a surface straight after a
//! specular bounce (whatever came before: light that bounced off a wall
//! and then through glass too), and photon paths go on as the photon
//! mapper's do. A camera path gathers them at its own first such vertex,
//! and where its next bounce from there is specular it ends: all it could
//! still find is caustic light at that vertex. Everything else (light
//! samples, emission found by BSDF samples with multiple importance
//! sampling, all the light that reaches the first vertex by non-specular
//! bounces) it path-traces. The path tracer alone finds a caustic only
//! when its BSDF sample happens to bounce into the light through the
//! glass (noise, and never for a point light); the photon mapper's bias at
//! shadow and lamp edges (light that was a path tracer's easy case) is
//! gone, since photons carry nothing else.
//!
//! In a scene without mirrors and smooth glass there are no caustics: the
//! pass traces no photons, searches nothing and is the path tracer's pass
//! bit for bit (the same sample streams).

use crate::geometry::Frame;
use crate::integrators::path::{camera_ray, radiance, Gather, PATH_STREAM};
use crate::integrators::ppm::{boundary_fraction_for, caustic_list, CausticList, GlossyQuery, Stored};
use crate::integrators::vertex::PathVertex;
use crate::materials::microfacet::Glossy;
use crate::sampling::{hash_words, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use simppm_search::Query;
use std::f32::consts::PI;

/// What shapes a hybrid pass's camera paths besides the scene.
#[derive(Clone, Copy, Debug)]
pub struct HybridSettings {
    /// Seed of the render.
    pub seed: u32,
    /// Longest path in bounces.
    pub max_depth: u32,
    /// Make query locations (the scene has mirrors or smooth glass).
    pub caustics: bool,
    /// The pass's search radius: each query's.
    pub radius: f32,
    /// The pass's search radius, for the boundary correction of the
    /// queries' flux; `None` leaves it uncorrected.
    pub boundary_radius: Option<f32>,
    /// The least roughness (√α) of the rough metal and glass that gather
    /// caustic photons (`None`: none; plastics always do).
    pub gather: Option<f32>,
}

/// What the camera paths of one hybrid pass produced.
#[derive(Debug, Default)]
pub struct HybridPass {
    /// Per pixel, the path-traced radiance (all light but the caustics).
    pub radiance: Vec<[f32; 3]>,
    /// Query locations on diffuse surfaces, in pixel order.
    pub queries: Vec<Query>,
    /// Query locations on plastic and rough surfaces, in pixel order.
    pub glossy: Vec<GlossyQuery>,
}

/// One path-traced sample per pixel for pass `pass`, with the query
/// locations of the caustic photons.
pub fn hybrid_pass(scene: &Scene, pass: u32, settings: &HybridSettings) -> HybridPass {
    let cam = &scene.camera;
    let width = cam.width as usize;
    let rows: Vec<HybridPass> = (0..cam.height as usize)
        .into_par_iter()
        .map(|y| {
            let mut row = HybridPass {
                radiance: Vec::with_capacity(width),
                ..HybridPass::default()
            };
            for x in 0..width {
                let pixel = (y * width + x) as u32;
                let mut s =
                    PathSampler::new(u64::from(pass), hash_words(&[settings.seed, PATH_STREAM, pixel]));
                let dir = camera_ray(scene, x, y, &mut s);
                let mut g = Caustics {
                    scene,
                    settings,
                    pixel,
                    chain: Chain::Before,
                    queries: &mut row.queries,
                    glossy: &mut row.glossy,
                };
                let l = radiance(scene, cam.eye, dir, &mut s, settings.max_depth, &mut g);
                row.radiance.push(l.to_array());
            }
            row
        })
        .collect();
    let mut out = HybridPass {
        radiance: Vec::with_capacity(cam.pixels()),
        ..HybridPass::default()
    };
    for row in rows {
        out.radiance.extend(row.radiance);
        out.queries.extend(row.queries);
        out.glossy.extend(row.glossy);
    }
    out
}

/// Where a camera path stands against its gathering vertex.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Chain {
    /// No gathering vertex yet.
    Before,
    /// The last vertex gathered.
    Gathered,
    /// ... and the bounce from there is specular: what the path could find
    /// from here on is a caustic there, which the photons carry.
    Caustic,
    /// Past the gathering vertex by a non-specular bounce: everything
    /// counts.
    After,
}

/// The hybrid's [`Gather`]: the query location at a camera path's first
/// gathering vertex.
struct Caustics<'a, 'b> {
    scene: &'a Scene,
    settings: &'a HybridSettings,
    pixel: u32,
    chain: Chain,
    queries: &'b mut Vec<Query>,
    glossy: &'b mut Vec<GlossyQuery>,
}

impl Caustics<'_, '_> {
    /// Whether the path gathers at `v`; moves the chain past it.
    fn gathers(&mut self, v: &PathVertex<'_>, glossy: bool) -> bool {
        let gathers = self.settings.caustics
            && self.chain == Chain::Before
            && caustic_list(v.material, v.hit.front, self.settings.gather) == Some(glossy);
        self.chain = match (gathers, self.chain) {
            (true, _) => Chain::Gathered,
            (false, Chain::Before) => Chain::Before,
            (false, _) => Chain::After,
        };
        gathers
    }

    /// `filter` over the part of the disk at `v` that the photons of the
    /// list `glossy` can land on (one sample value), as a query record.
    fn record(&self, v: &PathVertex<'_>, filter: Vec3, glossy: bool, s: &mut PathSampler) -> Query {
        let list = CausticList {
            glossy,
            gather: self.settings.gather,
        };
        let filter = match self.settings.boundary_radius {
            Some(r) if r > 0.0 && r.is_finite() => {
                filter / boundary_fraction_for(self.scene, &v.hit, r, s.next_1d(), Stored::Caustic(list))
            }
            _ => filter,
        };
        // A photon of `d` bounces found here completes a path of
        // `v.depth + 1 + d` bounces.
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

impl Gather for Caustics<'_, '_> {
    fn goes_on(&self) -> bool {
        self.chain != Chain::Caustic
    }

    fn diffuse(&mut self, v: &PathVertex<'_>, kd: Vec3, s: &mut PathSampler) {
        if self.gathers(v, false) {
            let q = self.record(v, v.weight * kd / PI, false, s);
            self.queries.push(q);
        }
    }

    fn glossy(&mut self, v: &PathVertex<'_>, bsdf: &Glossy, s: &mut PathSampler) {
        if self.gathers(v, true) {
            let frame = Frame::new(v.hit.shading_normal);
            let q = GlossyQuery {
                query: self.record(v, v.weight, true, s),
                lobe: bsdf.lobe(frame.axes(), frame.to_local(v.wo)),
            };
            self.glossy.push(q);
        }
    }

    fn specular(&mut self) {
        if self.chain == Chain::Gathered {
            self.chain = Chain::Caustic;
        }
    }
}
