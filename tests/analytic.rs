//! Light transport against closed forms: the furnace (a closed diffuse
//! enclosure) and a small area light over a large diffuse plane, for the
//! photon mapper and the path tracer; PPM converging to the path tracer; and
//! determinism across runs and thread counts.

mod common;

use common::*;
use glam::Vec3;
use simppm::{Integrator, RenderSettings, Scene};

/// Furnace: every face emits Le = 1 and reflects with albedo a = 0.5, so the
/// radiance is Le / (1 − a) = 2 everywhere. The density is uniform, so the
/// radius adds no bias away from the edges; the camera sees only the middle
/// of one wall (at least 0.7 from any edge, radius 0.05). Truncation at 64
/// bounces leaves 0.5^64 of the answer out.
#[test]
fn furnace_ppm_and_path_tracer_give_le_over_one_minus_albedo() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = write_scene(
        dir.path(),
        "furnace",
        &closed_cube("glow"),
        "newmtl glow\nKd 0.5 0.5 0.5\nKe 1 1 1\n",
        "eye = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, -1.0]\nfov_y_deg = 30\nresolution = [24, 24]",
    );
    let scene = Scene::load(&toml).expect("furnace scene");
    let expected = 2.0;
    let ppm = render(
        &scene,
        RenderSettings {
            photons: 100_000,
            radius: Some(0.05),
            max_depth: 64,
            ..RenderSettings::default()
        },
        16,
    );
    // Per pass a query gathers ~65 photons (N·πr²/A · 2 hits per path) at
    // the first radius, ~30 on average over 16 passes with the shrinking
    // radius: reflected part (1 of 2) has ~1/sqrt(16·30) = 4.6% noise, so
    // the pixel noise is ~2.3% of 2 and the 576-pixel mean ~0.1%.
    let m = mean(&ppm);
    eprintln!("furnace: PPM mean {m}, expected {expected}");
    assert!(
        (m - expected).abs() < 0.01 * expected,
        "PPM furnace mean {m}, expected {expected}"
    );
    let worst = ppm
        .iter()
        .map(|p| (f64::from(p[0]) - expected).abs())
        .fold(0.0, f64::max);
    eprintln!("furnace: PPM worst pixel off by {worst}");
    assert!(worst < 0.15 * expected, "PPM furnace worst pixel off by {worst}");

    let path = render(
        &scene,
        RenderSettings {
            integrator: Integrator::Path,
            max_depth: 64,
            ..RenderSettings::default()
        },
        1024,
    );
    let m = mean(&path);
    eprintln!("furnace: path mean {m}");
    assert!(
        (m - expected).abs() < 0.01 * expected,
        "path furnace mean {m}, expected {expected}"
    );
}

/// Irradiance at `x` (normal `n`) from a uniform Lambertian polygon of
/// radiance `le`, by Lambert's closed form: E = le/2 · Σ θ_i (n · ĝ_i) with
/// θ_i the angle subtended by edge i and ĝ_i the unit normal of the plane
/// through x and that edge.
fn polygon_irradiance(x: Vec3, n: Vec3, polygon: &[Vec3], le: f32) -> f32 {
    let mut sum = 0.0;
    for i in 0..polygon.len() {
        let a = (polygon[i] - x).normalize();
        let b = (polygon[(i + 1) % polygon.len()] - x).normalize();
        let theta = a.dot(b).clamp(-1.0, 1.0).acos();
        sum += theta * n.dot(a.cross(b).normalize());
    }
    0.5 * le * sum.abs()
}

/// The scene of [`small_area_light_over_a_plane_matches_the_closed_form`]
/// (written into `dir`) and each pixel's closed-form radiance.
fn lamp_over_a_plane(dir: &std::path::Path) -> (Scene, Vec<f32>) {
    let s = 0.1;
    let light = [[-s, 1.0, -s], [s, 1.0, -s], [s, 1.0, s], [-s, 1.0, s]]; // faces -y
    let plane = [[-20., 0., -20.], [-20., 0., 20.], [20., 0., 20.], [20., 0., -20.]]; // faces +y
    let obj = quad(plane, 0, "floor") + &quad(light, 4, "lamp");
    let camera = "eye = [3.0, 1.5, 0.0]\nlook_at = [0.7, 0.0, 0.0]\nfov_y_deg = 8\nresolution = [16, 16]";
    let toml = write_scene(
        dir,
        "lamp",
        &obj,
        "newmtl floor\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 10 10 10\n",
        camera,
    );
    let scene = Scene::load(&toml).expect("lamp scene");
    let cam = &scene.camera;
    let polygon: Vec<Vec3> = light.iter().map(|p| Vec3::from(*p)).collect();
    let expected: Vec<f32> = (0..cam.pixels())
        .map(|i| {
            let (x, y) = ((i % 16) as f32 + 0.5, (i / 16) as f32 + 0.5);
            let d = cam.direction(x, y);
            let hit = cam.eye + d * (-cam.eye.y / d.y);
            0.5 / std::f32::consts::PI * polygon_irradiance(hit, Vec3::Y, &polygon, 10.0)
        })
        .collect();
    (scene, expected)
}

/// Each technique of vertex connection and merging alone (weight 1, no
/// multiple importance sampling) converges to the closed form of the small
/// area light over a plane, where each draws each path one way: the camera
/// path hitting the lamp, the light sample, the light path's splat into
/// the camera, the merge (radius 0.03: its kernel bias below 0.1%); and
/// every technique weighed together. Connections between subpath vertices
/// draw nothing here (the plane cannot see itself): alone they give black.
#[test]
fn each_vcm_technique_alone_matches_the_closed_form() {
    use simppm::integrators::vcm::mis::Mask;
    use simppm::integrators::vcm::{vcm_pass, Technique, VcmSettings};
    let dir = tempfile::tempdir().expect("tempdir");
    let (scene, expected) = lamp_over_a_plane(dir.path());
    let expected_mean = expected.iter().map(|&e| f64::from(e)).sum::<f64>() / expected.len() as f64;
    let masks = vec![Mask::ALL; scene.camera.pixels()];
    // (technique, light paths, passes, tolerance of the mean, of a pixel:
    // none where a pixel's few hits of the lamp are too noisy).
    let cases = [
        (Some(Technique::LightSample), 1000, 64, 0.01, Some(0.1)),
        (Some(Technique::Hit), 1000, 4096, 0.03, None),
        (Some(Technique::LightTracing), 200_000, 32, 0.02, Some(0.3)),
        (Some(Technique::Merge), 200_000, 32, 0.015, Some(0.25)),
        (None, 200_000, 32, 0.01, Some(0.1)),
        (Some(Technique::Connection), 1000, 8, 0.0, Some(0.0)),
    ];
    for (only, light_paths, passes, tol_mean, tol_pixel) in cases {
        let settings = VcmSettings {
            seed: 1,
            max_depth: 16,
            radius: 0.03,
            light_paths,
            only,
        };
        let mut image = vec![[0.0f32; 3]; scene.camera.pixels()];
        for k in 1..=passes {
            let out = vcm_pass(&scene, k, &settings, Some(&masks));
            for (p, v) in image.iter_mut().zip(&out.values) {
                for c in 0..3 {
                    p[c] += v[c] / passes as f32;
                }
            }
        }
        let name = only.map_or("every technique".to_string(), |t| format!("{t:?} alone"));
        let m = mean(&image);
        let worst = image
            .iter()
            .zip(&expected)
            .map(|(p, e)| ((p[1] - e) / e).abs())
            .fold(0.0f32, f32::max);
        eprintln!("vcm: {name} mean {m}, closed form {expected_mean}, worst pixel {worst:.4}");
        if only == Some(Technique::Connection) {
            assert!(m == 0.0, "{name}: {m} where no path has a connection");
            continue;
        }
        assert!(
            (m - expected_mean).abs() < tol_mean * expected_mean,
            "{name}: mean {m}, closed form {expected_mean}"
        );
        if let Some(tol) = tol_pixel {
            assert!(
                f64::from(worst) < tol,
                "{name}: a pixel {worst:.3} off the closed form"
            );
        }
    }
}

/// A 0.2 × 0.2 light of radiance 10 at height 1 facing a 40 × 40 plane of
/// albedo 0.5. The plane's radiance is a/π · E(x) with E from Lambert's
/// formula; the camera looks at x ≈ 0.7 from the axis, away from the light.
#[test]
fn small_area_light_over_a_plane_matches_the_closed_form() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (scene, expected) = lamp_over_a_plane(dir.path());
    let expected_mean = expected.iter().map(|&e| f64::from(e)).sum::<f64>() / expected.len() as f64;

    // ~80 photons per query per pass at r = 0.03 (density N·E/Φ); 32 passes.
    // The kernel bias r²/8·∇²E is below 0.1% here. Measured per-pixel noise
    // ~4% (the worst of 256 pixels ~13%), so pixels get 25% and the mean 1.5%.
    // Direct light by next-event estimation (the default) and by photons.
    let ppm_nee = render(
        &scene,
        RenderSettings {
            photons: 200_000,
            radius: Some(0.03),
            direct: simppm::integrators::ppm::DirectLight::Nee,
            ..RenderSettings::default()
        },
        32,
    );
    let ppm = render(
        &scene,
        RenderSettings {
            photons: 200_000,
            radius: Some(0.03),
            direct: simppm::integrators::ppm::DirectLight::Photons,
            ..RenderSettings::default()
        },
        32,
    );
    let path = render(
        &scene,
        RenderSettings {
            integrator: Integrator::Path,
            ..RenderSettings::default()
        },
        64,
    );
    // Next-event estimation: one light sample per pixel per pass, as the
    // path tracer's direct light but 32 passes: the path tracer's tolerances
    // widened by √2.
    for (name, image, tol_mean, tol_pixel) in [
        ("ppm --direct nee", &ppm_nee, 0.015, 0.15),
        ("ppm --direct photons", &ppm, 0.015, 0.25),
        ("path", &path, 0.01, 0.1),
    ] {
        let m = mean(image);
        let worst = image
            .iter()
            .zip(&expected)
            .map(|(p, e)| ((p[1] - e) / e).abs())
            .fold(0.0f32, f32::max);
        eprintln!("area light: {name} mean {m}, closed form {expected_mean}, worst pixel {worst:.4}");
        assert!(
            (m - expected_mean).abs() < tol_mean * expected_mean,
            "{name}: mean {m}, closed form {expected_mean}"
        );
        for (p, e) in image.iter().zip(&expected) {
            assert!(
                (p[1] - e).abs() < tol_pixel * e,
                "{name}: pixel {} vs closed form {e}",
                p[1]
            );
        }
    }
}

/// PPM converges to the path tracer on a small diffuse scene (the embedded
/// Cornell box at 32 × 32): the error falls as passes grow.
#[test]
fn ppm_converges_to_the_path_tracer() {
    let mut scene = Scene::default_scene().expect("default scene");
    let c = scene.camera.clone();
    scene.camera = simppm::scene::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 32, 32);
    let reference = render(
        &scene,
        RenderSettings {
            integrator: Integrator::Path,
            ..RenderSettings::default()
        },
        4096,
    );
    let settings = RenderSettings {
        photons: 50_000,
        radius: Some(0.08),
        ..RenderSettings::default()
    };
    let mut r = simppm::Renderer::new(&scene, settings).expect("settings");
    let mut errors = Vec::new();
    for passes in [4u32, 16, 64, 256] {
        while r.film().passes() < passes {
            r.render_pass().expect("pass");
        }
        errors.push((passes, rmse(&r.film().image(), &reference)));
    }
    eprintln!("PPM vs path tracer RMSE by passes: {errors:?}");
    for w in errors.windows(2) {
        assert!(
            w[1].1 < w[0].1,
            "error did not fall from {:?} to {:?}",
            w[0],
            w[1]
        );
    }
    let scale = mean(&reference);
    let last = errors.last().expect("errors").1;
    assert!(
        last < 0.1 * scale,
        "RMSE {last} after 256 passes vs mean radiance {scale}"
    );
}

/// The same seed and settings give the same image bit for bit, across runs
/// and thread counts, for both integrators.
#[test]
fn images_are_deterministic_across_runs_and_thread_counts() {
    let mut scene = Scene::default_scene().expect("default scene");
    let c = scene.camera.clone();
    scene.camera = simppm::scene::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 48, 40);
    for integrator in [Integrator::Ppm, Integrator::Path] {
        let settings = RenderSettings {
            integrator,
            photons: 30_000,
            seed: 7,
            ..RenderSettings::default()
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool")
                .install(|| render(&scene, settings.clone(), 3))
        };
        let a = run(1);
        assert_eq!(a, run(2), "{integrator:?}: 1 vs 2 threads");
        assert_eq!(a, run(3), "{integrator:?}: 1 vs 3 threads");
        assert_eq!(a, run(2), "{integrator:?}: second run");
        let other_seed = render(
            &scene,
            RenderSettings {
                seed: 8,
                ..settings.clone()
            },
            3,
        );
        assert_ne!(a, other_seed, "{integrator:?}: the seed changes nothing");
    }
}

/// Unpolarised Fresnel reflectance at an air–glass interface for incidence
/// cosine `mu` (an independent implementation of the textbook formula).
fn fresnel_air_glass(mu: f64, n: f64) -> f64 {
    let sin_t = (1.0 - mu * mu).max(0.0).sqrt() / n;
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    let rs = (mu - n * cos_t) / (mu + n * cos_t);
    let rp = (n * mu - cos_t) / (n * mu + cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// Caustics through glass with a closed form: a uniform emitter (Le = 1,
/// facing down, absorbing) over a parallel glass slab (n = 1.5) over a
/// diffuse floor of albedo a, all inside perfect mirror walls, which make
/// the 2 × 2 box an infinite plane-parallel layout (the image method). Every
/// interface reflects R(θ); a non-absorbing slab, summing its internal
/// reflections incoherently, reflects ρ(θ) = 2R/(1+R) and transmits 1−ρ.
/// With ρ_h = 2∫ρ(μ)μ dμ its hemispherical reflectance, the floor's radiance
/// is a·Le·(1−ρ_h) / (1 − a·ρ_h) (light bouncing between floor and slab
/// included). All light reaching the floor went through glass: a caustic for
/// the photon mapper, paths through specular vertices for the path tracer.
/// The field is uniform, so the radius adds no bias.
#[test]
fn glass_slab_under_a_uniform_sky_matches_the_fresnel_closed_form() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut obj = String::new();
    let mut n = 0;
    let mut add = |v: [[f32; 3]; 4], m: &str| {
        obj += &quad(v, n, m);
        n += 4;
    };
    add(
        [[-1., 0., -1.], [-1., 0., 1.], [1., 0., 1.], [1., 0., -1.]],
        "floor",
    ); // faces +y
    add(
        [[-1., 1., -1.], [1., 1., -1.], [1., 1., 1.], [-1., 1., 1.]],
        "sky",
    ); // faces -y
    let (lo, hi) = (0.4f32, 0.6f32);
    add(
        [[-1., hi, -1.], [-1., hi, 1.], [1., hi, 1.], [1., hi, -1.]],
        "glass",
    ); // top, +y
    add(
        [[-1., lo, -1.], [1., lo, -1.], [1., lo, 1.], [-1., lo, 1.]],
        "glass",
    ); // bottom, -y
    for (a, b) in
        [(-1., -1.), (1., -1.), (1., 1.), (-1., 1.)]
            .iter()
            .zip([(1., -1.), (1., 1.), (-1., 1.), (-1., -1.)])
    {
        add(
            [[a.0, 0., a.1], [b.0, 0., b.1], [b.0, 1., b.1], [a.0, 1., a.1]],
            "mirror",
        );
    }
    let albedo = 0.5;
    for tf in [1.0, 0.5] {
        let toml = write_scene(
            dir.path(),
            "slab",
            &obj,
            &format!(
                "newmtl floor\nKd {albedo} {albedo} {albedo}\nnewmtl sky\nKd 0 0 0\nKe 1 1 1\n\
                 newmtl glass\nillum 7\nNi 1.5\nTf {tf} {tf} {tf}\nnewmtl mirror\nillum 5\nKs 1 1 1\n"
            ),
            "eye = [0.0, 0.3, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\nfov_y_deg = 60\nresolution = [12, 12]",
        );
        let scene = Scene::load(&toml).expect("slab scene");
        // With the filter t applied once per passage (on entering), the slab
        // transmits T = t(1−R)/(1+R) and reflects ρ = R + tR(1−R)/(1+R).
        let t: f64 = tf;
        let simpson = |f: &dyn Fn(f64) -> f64| {
            let steps = 20_000;
            let h = 1.0 / steps as f64;
            (0..=steps)
                .map(|i| {
                    let w = if i == 0 || i == steps {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    w * f(i as f64 * h)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        let r = |mu: f64| fresnel_air_glass(mu, 1.5);
        let t_h = 2.0 * simpson(&|mu| t * (1.0 - r(mu)) / (1.0 + r(mu)) * mu);
        let rho_h = 2.0 * simpson(&|mu| (r(mu) + t * r(mu) * (1.0 - r(mu)) / (1.0 + r(mu))) * mu);
        let expected = albedo * t_h / (1.0 - albedo * rho_h);

        // ~670 photons per query per pass at r = 0.1; the 144 queries share
        // most of them, so the image mean carries ~1.5% noise at most (QMC
        // does better); the path tracer's 147K paths ~0.5%.
        let ppm = render(
            &scene,
            RenderSettings {
                photons: 100_000,
                radius: Some(0.1),
                max_depth: 64,
                ..RenderSettings::default()
            },
            8,
        );
        let path = render(
            &scene,
            RenderSettings {
                integrator: Integrator::Path,
                max_depth: 64,
                ..RenderSettings::default()
            },
            1024,
        );
        for (name, image) in [("ppm", &ppm), ("path", &path)] {
            let m = mean(image);
            eprintln!("slab Tf {tf}: {name} mean {m}, closed form {expected}");
            assert!(
                (m - expected).abs() < 0.015 * expected,
                "Tf {tf}: {name}: mean {m}, closed form {expected}"
            );
        }
    }
}

/// The closed forms of the lights without area over a 4 × 4 plane of
/// albedo 0.5 (its radiance a/π · E): a point light, E = I cosθ / d²; a spot
/// light, the same times glTF's falloff (the view spans its inner cone and
/// the falloff band); a directional light, E cosθ. PPM with next-event
/// estimation, PPM with direct light from photons, and the path tracer.
#[test]
fn point_spot_and_directional_lights_match_their_closed_forms() {
    use std::f32::consts::PI;
    let plane = [[-2., 0., -2.], [-2., 0., 2.], [2., 0., 2.], [2., 0., -2.]];
    let obj = quad(plane, 0, "floor");
    let mtl = "newmtl floor\nKd 0.5 0.5 0.5\n";
    // The view spans x from about -0.15 to 0.65: inside the spot's cone.
    let camera = "eye = [3.0, 1.5, 0.0]\nlook_at = [0.3, 0.0, 0.0]\nfov_y_deg = 8\nresolution = [16, 16]";
    let lamp = Vec3::new(0.0, 1.0, 0.0);
    let (cos_i, cos_o) = (20f32.to_radians().cos(), 40f32.to_radians().cos());
    let sun = Vec3::new(0.6, -0.8, 0.0);
    type Irradiance = Box<dyn Fn(Vec3) -> f32>;
    let cases: [(&str, &str, Irradiance); 3] = [
        (
            "point",
            "type = \"point\"\nposition = [0.0, 1.0, 0.0]\ncolor = [1.0, 1.0, 1.0]\nintensity = 2.0",
            Box::new(move |x: Vec3| {
                let d = lamp - x;
                2.0 * d.y / d.length().powi(3)
            }),
        ),
        (
            "spot",
            "type = \"spot\"\nposition = [0.0, 1.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nintensity = 5.0\n\
             inner_cone_deg = 20.0\nouter_cone_deg = 40.0",
            Box::new(move |x: Vec3| {
                let d = lamp - x;
                let c = d.y / d.length();
                let t = ((c - cos_o) / (cos_i - cos_o)).clamp(0.0, 1.0);
                5.0 * t * t * d.y / d.length().powi(3)
            }),
        ),
        (
            "directional",
            "type = \"directional\"\ndirection = [0.6, -0.8, 0.0]\nintensity = 3.0",
            Box::new(move |_| 3.0 * -sun.y),
        ),
    ];
    for (kind, light, irradiance) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let toml = write_scene(
            dir.path(),
            kind,
            &obj,
            mtl,
            &format!("{camera}\n[[light]]\n{light}"),
        );
        let scene = Scene::load(&toml).expect("scene");
        let cam = &scene.camera;
        let expected: Vec<f32> = (0..cam.pixels())
            .map(|i| {
                let (x, y) = ((i % 16) as f32 + 0.5, (i / 16) as f32 + 0.5);
                let d = cam.direction(x, y);
                let hit = cam.eye + d * (-cam.eye.y / d.y);
                0.5 / PI * irradiance(hit)
            })
            .collect();
        let expected_mean = expected.iter().map(|&e| f64::from(e)).sum::<f64>() / expected.len() as f64;
        let ppm = |direct| {
            render(
                &scene,
                RenderSettings {
                    photons: 200_000,
                    radius: Some(0.03),
                    direct,
                    ..RenderSettings::default()
                },
                32,
            )
        };
        let ppm_nee = ppm(simppm::integrators::ppm::DirectLight::Nee);
        let ppm_photons = ppm(simppm::integrators::ppm::DirectLight::Photons);
        let path = render(
            &scene,
            RenderSettings {
                integrator: Integrator::Path,
                ..RenderSettings::default()
            },
            64,
        );
        for (name, image, tol_mean, tol_pixel) in [
            ("ppm --direct nee", &ppm_nee, 0.015, 0.15),
            ("ppm --direct photons", &ppm_photons, 0.015, 0.25),
            ("path", &path, 0.01, 0.1),
        ] {
            let m = mean(image);
            let worst = image
                .iter()
                .zip(&expected)
                .map(|(p, e)| ((p[1] - e) / e).abs())
                .fold(0.0f32, f32::max);
            eprintln!("{kind} light: {name} mean {m}, closed form {expected_mean}, worst pixel {worst:.4}");
            assert!(
                (m - expected_mean).abs() < tol_mean * expected_mean,
                "{kind} light, {name}: mean {m}, closed form {expected_mean}"
            );
            assert!(
                worst < tol_pixel,
                "{kind} light, {name}: worst pixel off by {worst}"
            );
        }
    }
}

/// An environment over a 4 × 4 plane of albedo 0.5 facing +y, with nothing
/// else in the scene: E = π L from the upper hemisphere, so the plane's
/// radiance is 0.5 L. A constant colour, and an equirectangular EXR map whose
/// upper half (the sky the plane sees) is 3 and whose lower half is a
/// brighter 5 that must not light it (rotated, which changes nothing here).
#[test]
fn an_environment_over_a_plane_gives_pi_l() {
    let plane = [[-2., 0., -2.], [-2., 0., 2.], [2., 0., 2.], [2., 0., -2.]];
    let obj = quad(plane, 0, "floor");
    let mtl = "newmtl floor\nKd 0.5 0.5 0.5\n";
    let camera = "eye = [3.0, 1.5, 0.0]\nlook_at = [0.3, 0.0, 0.0]\nfov_y_deg = 8\nresolution = [16, 16]";
    let dir = tempfile::tempdir().expect("tempdir");
    let (w, h) = (64u32, 32u32);
    let map: Vec<[f32; 3]> = (0..w * h)
        .map(|i| if i / w < h / 2 { [3.0; 3] } else { [5.0; 3] })
        .collect();
    simppm::io::image::write_exr(&dir.path().join("sky.exr"), w, h, &map).expect("write sky.exr");
    // The same map as Radiance HDR (3 and 5 are exact in RGBE).
    let rgb: Vec<image::Rgb<f32>> = map.iter().map(|p| image::Rgb(*p)).collect();
    let hdr = std::fs::File::create(dir.path().join("sky.hdr")).expect("create sky.hdr");
    image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(hdr))
        .encode(&rgb, w as usize, h as usize)
        .expect("write sky.hdr");
    for (name, environment, radiance) in [
        ("constant", "color = [2.0, 2.0, 2.0]", 2.0f64),
        ("map", "map = \"sky.exr\"\nrotation_deg = 30.0", 3.0),
        ("hdr map", "map = \"sky.hdr\"\nrotation_deg = 30.0", 3.0),
    ] {
        let toml = write_scene(
            dir.path(),
            name,
            &obj,
            mtl,
            &format!("{camera}\n[environment]\n{environment}"),
        );
        let scene = Scene::load(&toml).expect("scene");
        let expected = 0.5 * radiance;
        let ppm = |direct| {
            render(
                &scene,
                RenderSettings {
                    photons: 200_000,
                    radius: Some(0.06),
                    direct,
                    ..RenderSettings::default()
                },
                32,
            )
        };
        let path = render(
            &scene,
            RenderSettings {
                integrator: Integrator::Path,
                ..RenderSettings::default()
            },
            64,
        );
        for (integrator, image) in [
            (
                "ppm --direct nee",
                ppm(simppm::integrators::ppm::DirectLight::Nee),
            ),
            (
                "ppm --direct photons",
                ppm(simppm::integrators::ppm::DirectLight::Photons),
            ),
            ("path", path),
        ] {
            let m = mean(&image);
            eprintln!("{name} environment: {integrator} mean {m}, closed form {expected}");
            assert!(
                (m - expected).abs() < 0.02 * expected,
                "{name}, {integrator}: mean {m}, closed form {expected}"
            );
        }
    }
}
