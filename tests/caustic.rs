//! The caustic of a spot light through a glass sphere: PPM and the hybrid
//! (the path tracer with photon-mapped caustics) converge to an
//! independent light tracer.
//!
//! The reference cannot be the path tracer: it lights by next-event
//! estimation, and a shadow ray from the floor cannot pass through glass
//! to a point light (no path tracer can sample a delta light through a
//! specular chain). Its adjoint can: a **light tracer** follows light from
//! the spot through the glass and, at each diffuse vertex, connects to the
//! pinhole camera. Written here from the definitions (the spot's glTF
//! falloff, the pinhole's importance), it shares with the renderer only the
//! ray casts and the Fresnel scattering that tests/analytic.rs checks
//! against closed forms; no density estimation, no radius, no search.
//!
//! Pixel measurement of a pinhole camera with a box filter, as an integral
//! over the visible surface: `I_j = 1/A_pix ∫ L(x→eye) cosθ_x / (d² cos³θ_c) dA`
//! (`A_pix` the pixel's area on the image plane at distance 1, `θ_c` the
//! ray's angle to the view axis). A Lambertian vertex reached with flux Φ
//! (of N emitted) adds `Φ/N · kd/π · cosθ_x / (d² cos³θ_c A_pix)` to the pixel
//! it projects to, when the eye sees it.

mod common;

use common::*;
use glam::Vec3;
use rand::{Rng, SeedableRng};
use simppm::materials::material::{scatter_specular, Specular};
use simppm::{Integrator, RenderSettings, Scene};

const SPOT: Vec3 = Vec3::new(0.0, 3.0, 0.0);
const INTENSITY: f32 = 30.0;
const INNER_DEG: f32 = 10.0;
const OUTER_DEG: f32 = 20.0;
const KD: f32 = 0.5;
const WIDTH: usize = 48;
const HEIGHT: usize = 32;

fn scene(dir: &std::path::Path) -> Scene {
    let floor = quad(
        [[-3., 0., -3.], [-3., 0., 3.], [3., 0., 3.], [3., 0., -3.]],
        0,
        "floor",
    );
    let obj = format!("{floor}{}", sphere(Vec3::new(0.0, 0.7, 0.0), 0.5, 4, 0, "glass"));
    let toml = write_scene(
        dir,
        "caustic",
        &obj,
        &format!("newmtl floor\nKd {KD} {KD} {KD}\nnewmtl glass\nillum 7\nNi 1.5\n"),
        &format!(
            "eye = [0.0, 0.7, 2.6]\nlook_at = [0.0, 0.0, 0.0]\nfov_y_deg = 18\nresolution = [{WIDTH}, {HEIGHT}]\n\
             [[light]]\ntype = \"spot\"\nposition = [{}, {}, {}]\ndirection = [0.0, -1.0, 0.0]\n\
             intensity = {INTENSITY}\ninner_cone_deg = {INNER_DEG}\nouter_cone_deg = {OUTER_DEG}",
            SPOT.x, SPOT.y, SPOT.z
        ),
    );
    let scene = Scene::load(&toml).expect("caustic scene");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    scene
}

/// glTF's recommended spot falloff: the square of the linear ramp in the
/// cosine from the outer angle (0) to the inner (1).
fn falloff(cos: f32) -> f32 {
    let (ci, co) = (INNER_DEG.to_radians().cos(), OUTER_DEG.to_radians().cos());
    let t = ((cos - co) / (ci - co)).clamp(0.0, 1.0);
    t * t
}

/// Light-traced image of `photons` paths from the spot (at most `max_depth`
/// bounces), per pixel the box-filtered radiance of the diffuse surfaces the
/// eye sees directly.
fn light_trace(scene: &Scene, photons: usize, max_depth: u32, seed: u64) -> Vec<f64> {
    let cam = &scene.camera;
    let forward = cam.forward();
    let tan_half = (cam.fov_y_deg.to_radians() * 0.5).tan();
    let aspect = WIDTH as f32 / HEIGHT as f32;
    // Image-plane basis at distance 1 (right = forward × up).
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    let a_pix = f64::from((2.0 * tan_half / HEIGHT as f32).powi(2));
    let cos_outer = OUTER_DEG.to_radians().cos();
    let pdf_dir = 1.0 / (std::f32::consts::TAU * (1.0 - cos_outer));
    let threads = 2;
    let per = photons / threads;
    let images: Vec<Vec<f64>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed * 1000 + t as u64);
                    let mut image = vec![0.0f64; WIDTH * HEIGHT];
                    for _ in 0..per {
                        // Uniform direction in the outer cone about −y.
                        let cos = 1.0 - rng.random::<f32>() * (1.0 - cos_outer);
                        let sin = (1.0 - cos * cos).max(0.0).sqrt();
                        let phi = std::f32::consts::TAU * rng.random::<f32>();
                        let mut dir = Vec3::new(sin * phi.cos(), -cos, sin * phi.sin());
                        let mut flux = Vec3::splat(INTENSITY * falloff(cos) / pdf_dir);
                        let mut origin = SPOT;
                        for _ in 0..max_depth {
                            let Some(hit) = scene.intersect(origin, dir) else {
                                break;
                            };
                            let m = &scene.materials[hit.material as usize];
                            match m.surface.specular() {
                                Some(kind) => {
                                    let e = scatter_specular(
                                        kind,
                                        m,
                                        dir,
                                        hit.shading_normal,
                                        hit.front,
                                        rng.random(),
                                    );
                                    assert_eq!(kind, Specular::Dielectric);
                                    flux *= e.weight;
                                    dir = e.direction;
                                }
                                None => {
                                    if !hit.front {
                                        break;
                                    }
                                    let x = hit.position;
                                    let n = hit.geometric_normal;
                                    let to_eye = cam.eye - x;
                                    let d = to_eye.length();
                                    let w = to_eye / d;
                                    let cos_x = n.dot(w);
                                    let cos_c = (-w).dot(forward);
                                    if cos_x > 0.0 && cos_c > 0.0 && !scene.occluded(x, cam.eye) {
                                        let p = -w / cos_c;
                                        let sx = p.dot(right) / (tan_half * aspect);
                                        let sy = p.dot(up) / tan_half;
                                        let px = (sx + 1.0) * 0.5 * WIDTH as f32;
                                        let py = (1.0 - sy) * 0.5 * HEIGHT as f32;
                                        if (0.0..WIDTH as f32).contains(&px)
                                            && (0.0..HEIGHT as f32).contains(&py)
                                        {
                                            let f = KD / std::f32::consts::PI;
                                            let c = f64::from(flux.x * f * cos_x / (d * d * cos_c.powi(3)));
                                            image[py as usize * WIDTH + px as usize] += c / a_pix;
                                        }
                                    }
                                    // Diffuse bounce, Russian roulette on kd.
                                    if rng.random::<f32>() >= KD {
                                        break;
                                    }
                                    let (t, b) = simppm::sampling::basis(n);
                                    let r = rng.random::<f32>().sqrt();
                                    let a = std::f32::consts::TAU * rng.random::<f32>();
                                    let z = (1.0 - r * r).max(0.0).sqrt();
                                    dir = t * (r * a.cos()) + b * (r * a.sin()) + n * z;
                                }
                            }
                            origin = hit.position;
                        }
                    }
                    image
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("thread")).collect()
    });
    let n = (per * threads) as f64;
    (0..WIDTH * HEIGHT)
        .map(|i| images.iter().map(|im| im[i]).sum::<f64>() / n)
        .collect()
}

/// Pixels whose whole square sees the floor directly (its corners and
/// centre): where the light tracer's camera connections give the whole
/// answer (the eye sees through the glass elsewhere).
fn floor_pixels(scene: &Scene) -> Vec<usize> {
    let cam = &scene.camera;
    let floor = scene
        .materials
        .iter()
        .position(|m| m.name == "floor")
        .expect("floor") as u32;
    (0..WIDTH * HEIGHT)
        .filter(|&i| {
            let (x, y) = ((i % WIDTH) as f32, (i / WIDTH) as f32);
            [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)]
                .iter()
                .all(|(dx, dy)| {
                    scene
                        .intersect(cam.eye, cam.direction(x + dx, y + dy))
                        .is_some_and(|h| h.material == floor)
                })
        })
        .collect()
}

#[test]
fn ppm_and_hybrid_converge_to_a_light_tracer_on_a_spot_caustic_through_glass() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = scene(dir.path());
    let pixels = floor_pixels(&scene);
    assert!(pixels.len() > WIDTH * HEIGHT / 2, "{} floor pixels", pixels.len());
    let t = std::time::Instant::now();
    let reference = light_trace(&scene, 8_000_000, 16, 1);
    eprintln!("light tracer: {:.1} s", t.elapsed().as_secs_f64());
    let lum = |p: [f32; 3]| f64::from(p[0] + p[1] + p[2]) / 3.0;
    // The caustic: pixels well above the brightest the spot makes the open
    // floor (the ball's focus is below the floor: a small, dense disc).
    let lit_max = falloff(1.0) * INTENSITY * KD / std::f32::consts::PI / 9.0;
    let caustic: Vec<usize> = pixels
        .iter()
        .copied()
        .filter(|&i| reference[i] > 3.0 * f64::from(lit_max))
        .collect();
    eprintln!(
        "{} floor pixels, {} in the caustic (reference peak {:.2}, the open floor under the spot {:.3})",
        pixels.len(),
        caustic.len(),
        caustic.iter().map(|&i| reference[i]).fold(0.0, f64::max),
        lit_max
    );
    assert!(caustic.len() >= 4, "the reference shows no caustic");
    // The light tracer against the closed form where the spot lights the
    // floor directly (within its cone, no glass on the way):
    // L = kd/π · I falloff(θ) cosθ / d² at the pixel's centre (its square's
    // mean differs by second order in the footprint) for the light tracer's
    // first hits: with the bounces, the floor's light that the ball sends
    // back adds ~5% there.
    let cam = &scene.camera;
    let cos_outer = OUTER_DEG.to_radians().cos();
    let open: Vec<(usize, f64)> = pixels
        .iter()
        .filter_map(|&i| {
            let (x, y) = ((i % WIDTH) as f32, (i / WIDTH) as f32);
            let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)].map(|(dx, dy)| {
                scene
                    .intersect(cam.eye, cam.direction(x + dx, y + dy))
                    .expect("floor")
                    .position
            });
            let lit = corners
                .iter()
                .all(|&p| (p - SPOT).normalize().dot(-Vec3::Y) > cos_outer && !scene.occluded(p, SPOT));
            lit.then(|| {
                let p = corners[4];
                let d = SPOT - p;
                let cos = d.y / d.length();
                let e = INTENSITY * falloff(cos) * cos / d.length_squared();
                (i, f64::from(KD / std::f32::consts::PI * e))
            })
        })
        .collect();
    let first_hits = light_trace(&scene, 2_000_000, 1, 2);
    let sum_ref: f64 = open.iter().map(|&(i, _)| first_hits[i]).sum();
    let sum_closed: f64 = open.iter().map(|&(_, l)| l).sum();
    eprintln!(
        "light tracer on {} directly lit pixels: {:+.2}% from the closed form",
        open.len(),
        (sum_ref / sum_closed - 1.0) * 100.0
    );
    assert!(open.len() > 50, "{} directly lit pixels", open.len());
    assert!(
        (sum_ref / sum_closed - 1.0).abs() < 0.02,
        "the light tracer is {sum_ref} where the closed form says {sum_closed}"
    );
    // PPM as by default (next-event estimation for the direct light; the
    // caustic comes by photons in either mode), the hybrid (the path
    // tracer with the caustic photons alone) and vertex connection and
    // merging, at 16, 64 and 128 passes.
    for integrator in [Integrator::Ppm, Integrator::Hybrid, Integrator::Vcm] {
        let mut errors = Vec::new();
        let mut r = simppm::Renderer::new(
            &scene,
            RenderSettings {
                integrator,
                photons: if integrator == Integrator::Vcm {
                    scene.camera.pixels()
                } else {
                    100_000
                },
                ..RenderSettings::default()
            },
        )
        .expect("settings");
        let t = std::time::Instant::now();
        for passes in [16u32, 64, 128] {
            while r.film().passes() < passes {
                r.render_pass().expect("pass");
            }
            let image = r.film().image();
            let sum = |set: &[usize], f: &dyn Fn(usize) -> f64| set.iter().map(|&i| f(i)).sum::<f64>();
            let floor_rel = sum(&pixels, &|i| lum(image[i])) / sum(&pixels, &|i| reference[i]) - 1.0;
            let caustic_rel = sum(&caustic, &|i| lum(image[i])) / sum(&caustic, &|i| reference[i]) - 1.0;
            let rms =
                (sum(&pixels, &|i| (lum(image[i]) - reference[i]).powi(2)) / pixels.len() as f64).sqrt();
            eprintln!(
                "{integrator:?}, {passes} passes: floor mean {:+.2}%, caustic mean {:+.2}%, rms error {rms:.4}",
                floor_rel * 100.0,
                caustic_rel * 100.0
            );
            errors.push((floor_rel, caustic_rel, rms));
        }
        eprintln!("{integrator:?}: {:.1} s", t.elapsed().as_secs_f64());
        // Measured (2 threads), ppm: floor +1.2%, +0.2%, +0.2%; caustic
        // −5.9%, −4.7%, −3.9% (the radius still blurs the peak); rms 0.23,
        // 0.17, 0.15. The hybrid: floor −0.5%, −0.3%, +0.0%; caustic −7.6%,
        // −5.4%, −4.1%; rms 0.22, 0.17, 0.14. VCM (one light path per
        // pixel): floor +0.6% throughout; caustic −4.4%, −1.9%, −1.0%; rms
        // 0.18, 0.10, 0.07 (in 0.3 s against ppm's 7.6 s).
        let (floor_rel, caustic_rel, rms) = errors[2];
        assert!(
            floor_rel.abs() < 0.02,
            "{integrator:?}: floor mean off by {floor_rel}"
        );
        assert!(
            caustic_rel.abs() < 0.05,
            "{integrator:?}: caustic mean off by {caustic_rel}"
        );
        assert!(
            rms < 0.8 * errors[0].2,
            "{integrator:?}: rms error does not fall with passes: {errors:?}"
        );
    }
}
