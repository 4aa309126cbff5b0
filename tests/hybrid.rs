//! The hybrid integrator (the path tracer with photon-mapped caustics)
//! against the path tracer on every built-in scene: bit for bit where
//! nothing makes caustics, within noise and the density estimate's bias
//! per tile where something does; deterministic across thread counts, and
//! a resumed render equal to an uninterrupted one. (Its caustics from a
//! spot light, which no path tracer finds, are checked against a light
//! tracer in tests/caustic.rs.)

use glam::Vec3;
use simppm::film::Film;
use simppm::scene::camera::Camera;
use simppm::{Integrator, RenderSettings, Renderer, Scene};
use std::path::PathBuf;

fn built_in_scenes() -> Vec<(String, Scene)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("scenes/")
        .map(|e| e.expect("entry").path())
        .collect();
    dirs.sort();
    dirs.iter()
        .map(|d| {
            let name = d.file_name().expect("name").to_string_lossy().into_owned();
            let scene = Scene::load(&d.join(format!("{name}.toml"))).expect("scene loads");
            (name, scene)
        })
        .collect()
}

/// `scene` seen by its own camera at `width` × `height` pixels.
fn small(mut scene: Scene, width: u32, height: u32) -> Scene {
    let c = scene.camera.clone();
    scene.camera = Camera::new(c.eye, c.look_at, Vec3::Y, c.fov_y_deg, width, height);
    scene
}

fn settings(integrator: Integrator, seed: u32) -> RenderSettings {
    RenderSettings {
        integrator,
        photons: 50_000,
        seed,
        ..RenderSettings::default()
    }
}

fn render(scene: &Scene, settings: RenderSettings, passes: u32) -> Vec<[f32; 3]> {
    let mut r = Renderer::new(scene, settings).expect("settings");
    for _ in 0..passes {
        r.render_pass().expect("pass");
    }
    r.film().image()
}

fn has_caustics(scene: &Scene) -> bool {
    scene.materials.iter().any(|m| m.is_specular())
}

#[test]
fn hybrid_is_the_path_tracer_bit_for_bit_where_nothing_makes_caustics() {
    let scenes = built_in_scenes();
    assert!(scenes.len() >= 7, "{} built-in scenes", scenes.len());
    let mut plain = 0;
    for (name, scene) in scenes {
        let scene = small(scene, 32, 24);
        let path = render(&scene, settings(Integrator::Path, 3), 2);
        let mut r = Renderer::new(&scene, settings(Integrator::Hybrid, 3)).expect("settings");
        let reports: Vec<_> = (0..2).map(|_| r.render_pass().expect("pass")).collect();
        let hybrid = r.film().image();
        if has_caustics(&scene) {
            assert!(
                reports.iter().all(|p| p.queries > 0 && p.photons > 0),
                "{name}: mirrors or glass but no caustic photons or queries"
            );
            assert_ne!(
                path, hybrid,
                "{name}: caustics gathered but the image is the path tracer's"
            );
        } else {
            plain += 1;
            assert!(
                reports.iter().all(|p| p.queries == 0 && p.photon_paths == 0),
                "{name}: no mirrors or glass, yet photons were traced"
            );
            assert_eq!(path, hybrid, "{name}: not the path tracer's image");
        }
    }
    assert!(plain >= 2, "only {plain} built-in scenes without caustics");
}

/// The luminance means of `tiles` × `tiles` tiles of a `w`-wide image.
fn tile_means(img: &[[f32; 3]], w: usize, tiles: usize) -> Vec<f64> {
    let h = img.len() / w;
    let mut sums = vec![0.0f64; tiles * tiles];
    let mut counts = vec![0usize; tiles * tiles];
    for (i, p) in img.iter().enumerate() {
        let (x, y) = (i % w, i / w);
        let t = (y * tiles / h) * tiles + x * tiles / w;
        sums[t] += f64::from(p[0] + p[1] + p[2]) / 3.0;
        counts[t] += 1;
    }
    sums.iter().zip(&counts).map(|(s, &c)| s / c as f64).collect()
}

/// On every built-in scene with mirrors or glass lit by area lights or the
/// environment (the path tracer finds those caustics, slowly), the hybrid
/// agrees with the path tracer in every tile of a 4 × 4 grid within three
/// standard errors of the difference (each side's from two independent
/// renders) plus 4% of the tile (the caustics' density estimate blurs them
/// by the radius at this pass count). Scenes lit by delta lights only
/// through glass are left to tests/caustic.rs: the path tracer cannot see
/// their caustics at all.
#[test]
fn hybrid_converges_to_the_path_tracer_per_tile_on_the_built_in_caustic_scenes() {
    let mut checked = Vec::new();
    for (name, scene) in built_in_scenes() {
        if !has_caustics(&scene) || scene.lights.is_empty() && scene.environment.is_none() {
            continue;
        }
        if !scene.delta_lights.is_empty() {
            // Their caustics are the path tracer's blind spot.
            continue;
        }
        let (w, h) = (40, 30);
        let scene = small(scene, w as u32, h as u32);
        let t = std::time::Instant::now();
        let path: Vec<Vec<f64>> = [11, 12]
            .map(|seed| tile_means(&render(&scene, settings(Integrator::Path, seed), 2048), w, 4))
            .into();
        let hybrid: Vec<Vec<f64>> = [11, 12]
            .map(|seed| tile_means(&render(&scene, settings(Integrator::Hybrid, seed), 256), w, 4))
            .into();
        eprintln!("{name}: {:.1} s", t.elapsed().as_secs_f64());
        for tile in 0..16 {
            let (ma, mb) = (path[0][tile], path[1][tile]);
            let (ha, hb) = (hybrid[0][tile], hybrid[1][tile]);
            let (reference, mh) = (0.5 * (ma + mb), 0.5 * (ha + hb));
            let sigma = (0.25 * (ma - mb).powi(2) + 0.25 * (ha - hb).powi(2)).sqrt();
            let tolerance = 3.0 * sigma + 0.04 * reference;
            eprintln!(
                "{name} tile {tile}: hybrid {mh:.4} ({ha:.4}, {hb:.4}), path {reference:.4} ({ma:.4}, {mb:.4}), \
                 off {:+.2}%, tolerance {:.2}%",
                (mh / reference - 1.0) * 100.0,
                tolerance / reference * 100.0
            );
            assert!(
                (mh - reference).abs() <= tolerance,
                "{name}, tile {tile}: hybrid {mh}, path tracer {reference} ± {tolerance}"
            );
        }
        checked.push(name);
    }
    eprintln!("checked: {checked:?}");
    assert!(checked.len() >= 2, "only {checked:?} checked");
}

#[test]
fn hybrid_is_deterministic_across_thread_counts_and_resumes_exactly() {
    let (_, scene) = built_in_scenes()
        .into_iter()
        .find(|(n, _)| n == "cornell-glass")
        .expect("cornell-glass");
    let scene = small(scene, 40, 30);
    let run = |threads: usize, passes: u32| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| render(&scene, settings(Integrator::Hybrid, 5), passes))
    };
    let a = run(1, 4);
    assert_eq!(a, run(2, 4), "1 vs 2 threads");
    assert_eq!(a, run(3, 4), "1 vs 3 threads");
    // Passes 1..2, then 3..4 into a film that starts at pass 3, appended.
    let mut first = Renderer::new(&scene, settings(Integrator::Hybrid, 5)).expect("settings");
    first.render_pass().expect("pass");
    first.render_pass().expect("pass");
    let mut second = Renderer::new(&scene, settings(Integrator::Hybrid, 5)).expect("settings");
    second
        .set_film(Film::new(scene.camera.width, scene.camera.height, 3))
        .expect("film");
    second.render_pass().expect("pass");
    second.render_pass().expect("pass");
    let mut film = first.film().clone();
    film.append(second.film()).expect("append");
    assert_eq!(film.image(), a, "passes 1-2 + 3-4 differ from 1-4");
}
