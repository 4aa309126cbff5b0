//! The hybrid integrator (the path tracer with photon-mapped caustics)
//! against the path tracer on every built-in scene: bit for bit where
//! nothing makes caustics, within noise and the density estimate's bias
//! per tile where something does; deterministic across thread counts, and
//! a resumed render equal to an uninterrupted one. (Its caustics from a
//! spot light, which no path tracer finds, are checked against a light
//! tracer in tests/caustic.rs.)

mod common;

use common::{built_in_scenes, small};
use simppm::film::Film;
use simppm::{Integrator, RenderSettings, Renderer, Scene};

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

/// Asserts that the hybrid (two independent renders of 256 passes) agrees
/// with the path tracer (two of 2048) in every tile of a 4 × 4 grid within
/// three standard errors of the difference (each side's from its two
/// renders) plus 4% of the tile (the caustics' density estimate blurs them
/// by the radius at this pass count); `max_depth` for both.
fn agrees_per_tile(name: &str, scene: &Scene, w: usize, max_depth: u32) {
    let with = |integrator, seed| RenderSettings {
        max_depth,
        ..settings(integrator, seed)
    };
    let path: Vec<Vec<f64>> = [11, 12]
        .map(|seed| tile_means(&render(scene, with(Integrator::Path, seed), 2048), w, 4))
        .into();
    let hybrid: Vec<Vec<f64>> = [11, 12]
        .map(|seed| tile_means(&render(scene, with(Integrator::Hybrid, seed), 256), w, 4))
        .into();
    for tile in 0..16 {
        let (ma, mb) = (path[0][tile], path[1][tile]);
        let (ha, hb) = (hybrid[0][tile], hybrid[1][tile]);
        let (reference, mh) = (0.5 * (ma + mb), 0.5 * (ha + hb));
        let sigma = (0.25 * (ma - mb).powi(2) + 0.25 * (ha - hb).powi(2)).sqrt();
        let tolerance = 3.0 * sigma + 0.04 * reference;
        eprintln!(
            "{name}, depth {max_depth}, tile {tile}: hybrid {mh:.4} ({ha:.4}, {hb:.4}), path {reference:.4} \
             ({ma:.4}, {mb:.4}), off {:+.2}%, tolerance {:.2}%",
            (mh / reference - 1.0) * 100.0,
            tolerance / reference * 100.0
        );
        assert!(
            (mh - reference).abs() <= tolerance,
            "{name}, depth {max_depth}, tile {tile}: hybrid {mh}, path tracer {reference} ± {tolerance}"
        );
    }
}

/// On every built-in scene with mirrors or glass lit by area lights or the
/// environment (the path tracer finds those caustics, slowly), the hybrid
/// agrees with the path tracer per tile ([`agrees_per_tile`]). Scenes lit
/// by delta lights are left to tests/caustic.rs: the path tracer cannot
/// see their caustics through glass at all.
#[test]
fn hybrid_converges_to_the_path_tracer_per_tile_on_the_built_in_caustic_scenes() {
    let mut checked = Vec::new();
    for (name, scene) in built_in_scenes() {
        if !has_caustics(&scene) || !scene.delta_lights.is_empty() {
            continue;
        }
        let t = std::time::Instant::now();
        agrees_per_tile(&name, &small(scene, 40, 30), 40, 16);
        eprintln!("{name}: {:.1} s", t.elapsed().as_secs_f64());
        checked.push(name);
    }
    eprintln!("checked: {checked:?}");
    assert!(checked.len() >= 2, "only {checked:?} checked");
}

/// The depth limits of the caustic photons and their queries against the
/// path tracer's: on the glass box at 2 and 3 bounces, where the floor's
/// caustic (lamp, into the sphere, out, the floor: 3 bounces) is cut off
/// and just within (an off-by-one on either side moves the caustic's
/// whole light in or out of its tiles).
#[test]
fn hybrid_truncates_the_same_paths_as_the_path_tracer() {
    let (_, scene) = built_in_scenes()
        .into_iter()
        .find(|(n, _)| n == "cornell-glass")
        .expect("cornell-glass");
    let scene = small(scene, 40, 30);
    for max_depth in [2, 3] {
        agrees_per_tile("cornell-glass", &scene, 40, max_depth);
    }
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

/// A camera background is seen, never lighting, in the path tracer and the
/// hybrid alike: a floor under a tilted mirror that shows it a bright
/// background renders the same bytes as with a black one (the light the
/// mirror would bring down is the background's), while the pixels that
/// see the background (directly or in the mirror) change.
#[test]
fn a_background_lights_nothing_even_through_a_mirror() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, background: f32| {
        let floor = common::quad(
            [
                [-2.0, 0.0, -2.0],
                [-2.0, 0.0, 2.0],
                [2.0, 0.0, 2.0],
                [2.0, 0.0, -2.0],
            ],
            0,
            "floor",
        );
        // Tilted 45° above the floor's back half, facing down and forward.
        let mirror = common::quad(
            [
                [-2.0, 1.0, -2.0],
                [2.0, 1.0, -2.0],
                [2.0, 2.0, -1.0],
                [-2.0, 2.0, -1.0],
            ],
            4,
            "mirror",
        );
        let lamp = common::quad(
            [
                [-0.2, 3.0, -0.2],
                [0.2, 3.0, -0.2],
                [0.2, 3.0, 0.2],
                [-0.2, 3.0, 0.2],
            ],
            8,
            "lamp",
        );
        let path = common::write_scene(
            dir.path(),
            name,
            &format!("{floor}{mirror}{lamp}"),
            "newmtl floor\nKd 0.6 0.6 0.6\nnewmtl mirror\nillum 5\nKs 0.9 0.9 0.9\nnewmtl lamp\nKe 20 20 20\n",
            &format!(
                "eye = [0.0, 2.5, 4.0]\nlook_at = [0.0, 0.5, 0.0]\nfov_y_deg = 50\nresolution = [24, 20]\n\
                 background = [{background}, {background}, {background}]"
            ),
        );
        Scene::load(&path).expect("scene")
    };
    let (dark, bright) = (write("dark", 0.0), write("bright", 5.0));
    for integrator in [Integrator::Path, Integrator::Hybrid] {
        let a = render(&dark, settings(integrator, 4), 4);
        let b = render(&bright, settings(integrator, 4), 4);
        let mut seen = 0;
        for (i, (p, q)) in a.iter().zip(&b).enumerate() {
            let (x, y) = ((i % 24) as f32 + 0.5, (i / 24) as f32 + 0.5);
            let cam = &dark.camera;
            let first = dark.intersect(cam.eye, cam.direction(x, y));
            let on_floor = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .iter()
                .all(|(dx, dy)| {
                    dark.intersect(cam.eye, cam.direction(x - 0.5 + dx, y - 0.5 + dy))
                        .is_some_and(|h| dark.materials[h.material as usize].name == "floor")
                });
            if on_floor {
                assert_eq!(p, q, "{integrator:?}: floor pixel {i} lit by the background");
            }
            seen += usize::from(first.is_none() && p != q);
        }
        assert!(seen > 0, "{integrator:?}: the background is not seen");
    }
}
