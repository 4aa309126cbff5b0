//! The weights of every technique that can make a full path sum to one.
//!
//! Full paths are drawn in every built-in scene: a camera path by BSDF
//! sampling (specular bounces included) and a light sample at its last
//! vertex, so that the light is an area light, a light without area or the
//! environment as the scene has them. For each path, the camera subpath's
//! and the light subpath's partial weights are carried along it from both
//! ends with the same [`Partial`] updates the integrator makes, and each
//! technique's weight is evaluated as the integrator evaluates it: the
//! camera path finding the light, the light sample, every connection,
//! light tracing, and a merge at every non-specular vertex with no diffuse
//! vertex between it and the camera (found here from the vertices'
//! materials, not from [`MergeReach`]), for each mask of techniques a pixel
//! can have; a path of one vertex (direct light) by the hit and the light
//! sample alone.

use super::bsdf::VertexBsdf;
use super::lights::{area_hit, environment_hit, sample_direct, start_densities};
use super::mis::{
    camera_weight, connection_weight, direct_hit_weight, direct_light_sample_weight, hit_weight,
    light_sample_weight, merge_weight, Factors, LightPartial, Mask, MergeReach, Partial,
};
use crate::geometry::SurfaceHit;
use crate::materials::material::Material;
use crate::sampling::PathSampler;
use crate::scene::Scene;
use glam::Vec3;
use std::path::PathBuf;

/// A camera path's vertex: its hit, and its scattering unless specular.
struct Vertex<'s> {
    hit: SurfaceHit,
    material: &'s Material,
    bsdf: Option<VertexBsdf>,
}

/// Where the full path ends on the light side.
struct LightEnd {
    /// The point (for the environment and a directional light: far away
    /// along the direction).
    point: Vec3,
    light: usize,
    pick: f32,
    /// Unit direction from the last camera vertex towards the light.
    w: Vec3,
    sample_pdf: f32,
    emission_ratio: f32,
}

/// Draws a full path in `scene`: up to `max` camera vertices (the last
/// non-specular) and a light sample there; `None` where the draw fails.
fn draw<'s>(scene: &'s Scene, s: &mut PathSampler, max: usize) -> Option<(Vec<Vertex<'s>>, LightEnd)> {
    let cam = &scene.camera;
    let [x, y] = s.next2();
    let mut origin = cam.eye;
    let mut dir = cam.direction(x * cam.width as f32, y * cam.height as f32);
    let mut path = Vec::new();
    let len = 1 + (s.next_1d() * max as f32) as usize;
    for _ in 0..len.min(max) {
        let hit = scene.intersect(origin, dir)?;
        let material = &scene.materials[hit.material as usize];
        let we = -dir;
        if material.is_specular() {
            let (d, _, _) = super::bsdf::specular_bounce(scene, &hit, material, we, false, s);
            path.push(Vertex {
                hit,
                material,
                bsdf: None,
            });
            origin = hit.position;
            dir = d;
            continue;
        }
        let bsdf = VertexBsdf::new(scene, &hit, material, we)?;
        path.push(Vertex {
            hit,
            material,
            bsdf: Some(bsdf),
        });
        let x = bsdf.sample_camera(we, s)?;
        origin = hit.position;
        dir = x.dir;
    }
    while path.last()?.bsdf.is_none() {
        path.pop();
    }
    let last = path.last()?;
    let d = sample_direct(scene, last.hit.position, s)?;
    let we = if path.len() > 1 {
        (path[path.len() - 2].hit.position - last.hit.position).normalize()
    } else {
        (cam.eye - last.hit.position).normalize()
    };
    last.bsdf?.eval(we, d.w)?;
    let end = LightEnd {
        point: d.far,
        light: d.light.0,
        pick: d.light.1,
        w: d.w,
        sample_pdf: d.pdf,
        emission_ratio: d.emission_ratio,
    };
    Some((path, end))
}

/// The sum of the weights of every technique of `mask` that makes the
/// path.
fn weight_sum(scene: &Scene, path: &[Vertex<'_>], end: &LightEnd, f: &Factors, mask: Mask) -> Option<f64> {
    let cam = &scene.camera;
    let k = path.len();
    // Points along the full path from the eye: P[0] the eye, P[1..=k] the
    // camera vertices.
    let mut p: Vec<Vec3> = vec![cam.eye];
    p.extend(path.iter().map(|v| v.hit.position));
    let toward = |from: usize, to: usize| (p[to] - p[from]).normalize();
    // The direction from vertex j towards the light side.
    let light_dir = |j: usize| if j == k { end.w } else { toward(j, j + 1) };
    let light_area = scene.lights.get(end.light).is_some();
    let infinite_end = !light_area
        && !matches!(
            scene.delta_lights.get(end.light - scene.lights.len()),
            Some(
                crate::lights::delta::DeltaLight::Point { .. }
                    | crate::lights::delta::DeltaLight::Spot { .. }
            )
        );

    // Whether a merge at camera vertex j is a technique: every
    // non-specular vertex before it is a rough metal or rough glass.
    let glossy = |v: &Vertex<'_>| {
        matches!(
            v.material.surface,
            crate::materials::material::Surface::Glossy(
                crate::materials::microfacet::Glossy::Conductor { .. }
                    | crate::materials::microfacet::Glossy::Dielectric { .. }
            )
        )
    };
    let merges_at = |j: usize| path[..j - 1].iter().all(|v| v.bsdf.is_none() || glossy(v));
    let reach = |j: usize| MergeReach {
        here: merges_at(j),
        beyond: merges_at(j) && glossy(&path[j - 1]),
    };
    // The camera subpath's partial weights arriving at each vertex.
    let first = toward(0, 1);
    let cos0 = first.dot(cam.forward());
    let dp = cam.image_plane_distance();
    let mut c = Partial::camera(dp * dp / (cos0 * cos0 * cos0), f);
    let mut cams = vec![Partial::default()];
    for j in 1..=k {
        let v = &path[j - 1];
        let we = toward(j, j - 1);
        c.arrive(
            (p[j] - p[j - 1]).length_squared(),
            we.dot(v.hit.shading_normal).abs(),
        );
        cams.push(c);
        let l = light_dir(j);
        match &v.bsdf {
            None => c.specular(l.dot(v.hit.shading_normal).abs()),
            Some(b) => {
                let e = b.eval(we, l)?;
                c.scatter(b.cos(l), e.pdf_l, e.pdf_e, f, mask, reach(j));
            }
        }
    }
    // `c` has now left vertex k towards the light.

    // The light subpath's partial weights arriving at each camera vertex
    // (lights[j]: at vertex j, from the light side).
    let leave = -end.w;
    let cos_light = if light_area {
        scene.triangles[scene.lights[end.light] as usize]
            .normal
            .dot(leave)
    } else {
        1.0
    };
    let (direct, emission, cos, _) = start_densities(scene, end.light, end.pick, leave, cos_light);
    let mut l = LightPartial::start(direct, emission, cos, f);
    let mut lights = vec![LightPartial::default(); k + 1];
    for j in (1..=k).rev() {
        let v = &path[j - 1];
        let wl = light_dir(j);
        let d2 = (j < k || !infinite_end).then(|| {
            let to = if j == k { end.point } else { p[j + 1] };
            (to - p[j]).length_squared()
        });
        l.arrive(d2, wl.dot(v.hit.shading_normal).abs());
        if v.bsdf.is_some() && !glossy(v) {
            l.close();
        }
        lights[j] = l;
        let e = toward(j, j - 1);
        match &v.bsdf {
            None => l.specular(e.dot(v.hit.shading_normal).abs()),
            Some(b) => {
                let x = b.eval(e, wl)?;
                l.scatter(b.cos(e), x.pdf_e, x.pdf_l, f);
            }
        }
    }

    let mut sum = 0.0f64;
    // Direct light: one vertex, seen straight from the camera.
    let direct_light = k == 1;
    // The camera path finds the light (an area light or the environment).
    if light_area {
        let mut at = c;
        let hit = scene.intersect(p[k], end.w)?;
        if hit.triangle != scene.lights[end.light] {
            return None;
        }
        at.arrive(
            (hit.position - p[k]).length_squared(),
            end.w.dot(hit.shading_normal).abs(),
        );
        let (direct, emission) = area_hit(scene, &hit, end.w)?;
        sum += f64::from(if direct_light {
            direct_hit_weight(&at, direct)
        } else {
            hit_weight(&at, direct, emission)
        });
    } else if scene.lights.len() + scene.delta_lights.len() <= end.light {
        let (direct, emission) = environment_hit(scene, end.w);
        sum += f64::from(if direct_light {
            direct_hit_weight(&c, direct)
        } else {
            hit_weight(&c, direct, emission)
        });
    }
    // The light sample at vertex k.
    let last = path[k - 1].bsdf?;
    let e = last.eval(toward(k, k - 1), end.w)?;
    let cos = last.cos(end.w);
    if direct_light {
        sum += f64::from(direct_light_sample_weight(e.pdf_l, end.sample_pdf));
        return Some(sum);
    }
    sum += f64::from(light_sample_weight(
        &cams[k],
        e.pdf_l,
        e.pdf_e,
        end.sample_pdf,
        end.emission_ratio * cos,
        f,
        mask,
        reach(k),
    ));
    // Connections of camera vertex j with light vertex j + 1.
    for j in (1..k).filter(|_| mask.connect) {
        let (Some(bc), Some(bl)) = (path[j - 1].bsdf, path[j].bsdf) else {
            continue;
        };
        let w = toward(j, j + 1);
        let d2 = (p[j + 1] - p[j]).length_squared();
        let ec = bc.eval(toward(j, j - 1), w)?;
        let el = bl.eval(-w, light_dir(j + 1))?;
        let (cc, cl) = (bc.cos(w), bl.cos(w));
        sum += f64::from(connection_weight(
            &cams[j],
            &lights[j + 1].eval(mask, reach(j).beyond),
            ec.pdf_l * cl / d2,
            el.pdf_e * cc / d2,
            ec.pdf_e,
            el.pdf_l,
            f,
            mask,
            reach(j),
        ));
    }
    // Light tracing: the light subpath reaches vertex 1 and the eye.
    if let Some(b) = path[0].bsdf.filter(|_| mask.connect) {
        let w = toward(1, 0);
        let e = b.eval(w, light_dir(1))?;
        let d2 = (p[1] - p[0]).length_squared();
        let camera_pdf = dp * dp / (cos0 * cos0 * cos0) * b.cos(w) / d2;
        sum += f64::from(camera_weight(
            &lights[1].eval(mask, true),
            camera_pdf,
            e.pdf_l,
            f,
            mask,
        ));
    }
    // Merges at every non-specular vertex with no diffuse one before it.
    if mask.merge {
        for j in (1..=k).filter(|&j| merges_at(j)) {
            let Some(b) = path[j - 1].bsdf else { continue };
            let e = b.eval(toward(j, j - 1), light_dir(j))?;
            sum += f64::from(merge_weight(
                &cams[j],
                &lights[j].eval(mask, reach(j).beyond),
                e.pdf_l,
                e.pdf_e,
                f,
                mask,
            ));
        }
    }
    Some(sum)
}

#[test]
fn the_weights_of_all_techniques_sum_to_one_on_every_built_in_scene() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut names: Vec<String> = std::fs::read_dir(&root)
        .expect("scenes/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= 7, "{names:?}");
    for name in names {
        let scene = Scene::load(&root.join(&name).join(format!("{name}.toml"))).expect("scene");
        let n = scene.camera.pixels();
        let f = Factors::new(0.01 * scene.diagonal(), n);
        for (connect, merge) in [(true, true), (true, false), (false, true), (false, false)] {
            let mask = Mask { connect, merge };
            let (mut tested, mut specular, mut kinds) = (0, 0, [0usize; 3]);
            for i in 0..60_000u64 {
                let mut s = PathSampler::new(i, 0x5eed);
                let Some((path, end)) = draw(&scene, &mut s, 6) else {
                    continue;
                };
                let Some(sum) = weight_sum(&scene, &path, &end, &f, mask) else {
                    continue;
                };
                assert!(
                    (sum - 1.0).abs() < 1e-4,
                    "{name}, {mask:?}, path {i} of {} vertices: weights sum to {sum}",
                    path.len()
                );
                tested += 1;
                specular += usize::from(path.iter().any(|v| v.bsdf.is_none()));
                kinds[if scene.lights.get(end.light).is_some() {
                    0
                } else if end.light < scene.lights.len() + scene.delta_lights.len() {
                    1
                } else {
                    2
                }] += 1;
            }
            assert!(tested >= 1000, "{name}: only {tested} full paths tested");
            eprintln!(
                "{name}, {mask:?}: {tested} paths, {specular} through mirrors or glass, by light kind \
                 (area, without area, environment) {kinds:?}"
            );
        }
    }
}
