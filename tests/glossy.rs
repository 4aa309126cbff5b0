//! Glossy surfaces (rough metal, rough glass, plastic) in a closed box lit
//! by an area light: the photon mapper converges to the path tracer.
//!
//! Camera paths continue through glossy surfaces (with light samples
//! weighted against BSDF samples) and gather photons on diffuse surfaces
//! and plastic bases; the path tracer samples the same BSDFs with its own
//! light samples. The tolerance is derived from the path tracer's own noise
//! (two independent halves of its reference) plus the photon mapper's
//! density-estimation bias at this pass count, bounded at 3% of a region's
//! mean.

mod common;

use common::*;
use glam::Vec3;
use simppm::{Integrator, RenderSettings, Scene};

const SIZE: u32 = 32;

/// A box [-1, 1]³ open towards the camera, a ceiling lamp, a metal sphere
/// on the left and a glass sphere on the right; `metal`, `glass` and
/// `floor` are MTL bodies.
fn scene(dir: &std::path::Path, name: &str, metal: &str, glass: &str, floor: &str) -> Scene {
    let faces = [
        (
            [[-1., -1., -1.], [-1., -1., 1.], [1., -1., 1.], [1., -1., -1.]],
            "floor",
        ),
        (
            [[-1., 1., -1.], [1., 1., -1.], [1., 1., 1.], [-1., 1., 1.]],
            "white",
        ),
        (
            [[-1., -1., -1.], [1., -1., -1.], [1., 1., -1.], [-1., 1., -1.]],
            "white",
        ),
        (
            [[-1., -1., -1.], [-1., 1., -1.], [-1., 1., 1.], [-1., -1., 1.]],
            "red",
        ),
        (
            [[1., -1., -1.], [1., -1., 1.], [1., 1., 1.], [1., 1., -1.]],
            "green",
        ),
        (
            [
                [-0.3, 0.99, -0.3],
                [0.3, 0.99, -0.3],
                [0.3, 0.99, 0.3],
                [-0.3, 0.99, 0.3],
            ],
            "lamp",
        ),
    ];
    let mut obj = String::new();
    for (k, (f, m)) in faces.iter().enumerate() {
        obj += &quad(*f, 4 * k, m);
    }
    let per_sphere = 25 * 48;
    obj += &sphere(Vec3::new(-0.45, -0.6, -0.2), 0.4, 24, 0, "metal");
    obj += &sphere(
        Vec3::new(0.45, -0.6, 0.2),
        0.4,
        24 + per_sphere,
        per_sphere,
        "glass",
    );
    let mtl = format!(
        "newmtl floor\n{floor}\nnewmtl white\nKd 0.7 0.7 0.7\nnewmtl red\nKd 0.6 0.1 0.1\n\
         newmtl green\nKd 0.1 0.6 0.1\nnewmtl lamp\nKd 0 0 0\nKe 15 15 15\n\
         newmtl metal\n{metal}\nnewmtl glass\n{glass}\n"
    );
    let toml = write_scene(
        dir,
        name,
        &obj,
        &mtl,
        &format!(
            "eye = [0.0, 0.0, 3.4]\nlook_at = [0.0, 0.0, 0.0]\nfov_y_deg = 40\nresolution = [{SIZE}, {SIZE}]"
        ),
    );
    let scene = Scene::load(&toml).expect("glossy scene");
    assert!(scene.warnings.is_empty(), "{name}: {:?}", scene.warnings);
    scene
}

/// Pixels whose camera ray first hits the material named `name`.
fn seen(scene: &Scene, name: &str) -> Vec<usize> {
    let k = scene
        .materials
        .iter()
        .position(|m| m.name == name)
        .expect("material") as u32;
    let cam = &scene.camera;
    (0..cam.pixels())
        .filter(|&i| {
            let (x, y) = ((i % SIZE as usize) as f32 + 0.5, (i / SIZE as usize) as f32 + 0.5);
            scene
                .intersect(cam.eye, cam.direction(x, y))
                .is_some_and(|h| h.material == k)
        })
        .collect()
}

fn lum(p: [f32; 3]) -> f64 {
    f64::from(p[0] + p[1] + p[2]) / 3.0
}

fn check(scene: &Scene, what: &str) {
    let path = |seed: u32| {
        render(
            scene,
            RenderSettings {
                integrator: Integrator::Path,
                seed,
                ..RenderSettings::default()
            },
            1024,
        )
    };
    let (a, b) = (path(1), path(2));
    // Camera paths continued through every glossy surface; (the default)
    // caustic photons gathered on the rough ones as well.
    let rough = RenderSettings::default().glossy_gather;
    let variants = [("continued", None), ("with caustics gathered where rough", rough)];
    for (how, glossy_gather) in variants {
        let ppm = |seed: u32| {
            render(
                scene,
                RenderSettings {
                    photons: 100_000,
                    glossy_gather,
                    seed,
                    ..RenderSettings::default()
                },
                64,
            )
        };
        compare_regions(
            scene,
            &format!("{what}, glossy {how}"),
            [&a, &b],
            [&ppm(1), &ppm(2)],
        );
    }
    // The hybrid: the path tracer, with the caustic photons gathered on
    // the first diffuse, plastic or rough vertex (without mirrors and
    // smooth glass it is the path tracer bit for bit: tests/hybrid.rs).
    if !scene.materials.iter().any(|m| m.is_specular()) {
        return;
    }
    let hybrid = |seed: u32| {
        render(
            scene,
            RenderSettings {
                integrator: Integrator::Hybrid,
                photons: 100_000,
                seed,
                ..RenderSettings::default()
            },
            128,
        )
    };
    compare_regions(
        scene,
        &format!("{what}, hybrid"),
        [&a, &b],
        [&hybrid(1), &hybrid(2)],
    );
}

/// Asserts that the photon mapper (two independent renders) agrees with the
/// path tracer (two independent halves) over each region within three
/// standard errors of the difference (each side's from its two halves)
/// plus 3% of the reference (the density estimate's bias at this pass
/// count).
fn compare_regions(scene: &Scene, what: &str, path: [&[[f32; 3]]; 2], ppm: [&[[f32; 3]]; 2]) {
    for region in ["metal", "glass", "floor", "white"] {
        let px = seen(scene, region);
        assert!(px.len() >= 20, "{what}: {region} covers {} pixels", px.len());
        let mean = |img: &[[f32; 3]]| px.iter().map(|&i| lum(img[i])).sum::<f64>() / px.len() as f64;
        let (ma, mb) = (mean(path[0]), mean(path[1]));
        let (pa, pb) = (mean(ppm[0]), mean(ppm[1]));
        let (reference, mp) = (0.5 * (ma + mb), 0.5 * (pa + pb));
        // Each mean's standard error from its halves' difference.
        let sigma = (0.25 * (ma - mb).powi(2) + 0.25 * (pa - pb).powi(2)).sqrt();
        let tolerance = 3.0 * sigma + 0.03 * reference;
        eprintln!(
            "{what}, {region} ({} px): ppm {mp:.4} (renders {pa:.4}, {pb:.4}), path {reference:.4} (halves {ma:.4}, {mb:.4}), off {:+.2}%, tolerance {:.2}%",
            px.len(),
            (mp / reference - 1.0) * 100.0,
            tolerance / reference * 100.0
        );
        assert!(
            (mp - reference).abs() < tolerance,
            "{what}, {region}: ppm {mp}, path {reference} ± {tolerance}"
        );
    }
}

#[test]
fn ppm_converges_to_the_path_tracer_on_smooth_ish_glossy_surfaces() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = scene(
        dir.path(),
        "smooth",
        "illum 5\nKs 0.9 0.7 0.3\nPr 0.15",
        "illum 7\nNi 1.5\nPr 0.1",
        "Kd 0.5 0.5 0.5",
    );
    check(&scene, "metal Pr 0.15, glass Pr 0.1");
}

#[test]
fn ppm_converges_to_the_path_tracer_on_rough_glossy_surfaces_and_plastic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = scene(
        dir.path(),
        "rough",
        "illum 5\nKs 0.9 0.7 0.3\nPr 0.6",
        "illum 7\nNi 1.5\nPr 0.5",
        "Kd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nNs 100",
    );
    check(&scene, "metal Pr 0.6, glass Pr 0.5, plastic floor Ns 100");
}

/// The case that gathering on glossy surfaces is for: a caustic on a rough
/// metal floor (light through a smooth glass ball), which a continued
/// camera path finds only by hitting the lamp through the glass (and which
/// it must not count again where the photons carry it).
#[test]
fn ppm_converges_to_the_path_tracer_on_a_caustic_on_rough_metal() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = scene(
        dir.path(),
        "caustic",
        "Kd 0.7 0.7 0.7",
        "illum 7\nNi 1.5",
        "illum 5\nKs 0.9 0.9 0.9\nPr 0.8",
    );
    check(&scene, "metal floor Pr 0.8 under a glass ball");
}

/// A glass ball's caustic on a plastic floor: the photon mapper gathers on
/// the plastic's base, the hybrid on the whole plastic (its glossy list,
/// weighed by the full BSDF, coat included), the path tracer finds it by
/// hitting the lamp through the glass.
#[test]
fn ppm_and_hybrid_converge_to_the_path_tracer_on_a_caustic_on_plastic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = scene(
        dir.path(),
        "plastic-caustic",
        "Kd 0.7 0.7 0.7",
        "illum 7\nNi 1.5",
        "Kd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nNs 100",
    );
    check(&scene, "plastic floor Ns 100 under a glass ball");
}

#[test]
fn material_tables_make_named_materials_glossy_and_bad_ones_name_the_problem() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let obj = quad(
        [[-1., 0., -1.], [-1., 0., 1.], [1., 0., 1.], [1., 0., -1.]],
        0,
        "floor",
    );
    let mtl = "newmtl floor\nKd 0.5 0.5 0.5\nKe 1 1 1\n";
    let camera = "eye = [0.0, 2.0, 2.0]\nlook_at = [0.0, 0.0, 0.0]";
    let toml = write_scene(d, "m", &obj, mtl, camera);
    let base = std::fs::read_to_string(&toml).expect("toml");
    let with = |table: &str| {
        std::fs::write(&toml, format!("{base}\n[[material]]\n{table}\n")).expect("toml");
        Scene::load(&toml)
    };
    let scene = with("name = \"floor\"\ntype = \"metal\"\nmetal = \"gold\"\nroughness = 0.3").expect("gold");
    let floor = scene.materials.iter().find(|m| m.name == "floor").expect("floor");
    match floor.surface {
        simppm::materials::material::Surface::Glossy(simppm::materials::microfacet::Glossy::Conductor {
            ggx,
            fresnel,
        }) => {
            assert!((ggx.alpha - 0.09).abs() < 1e-6);
            // Gold: red reflects more than blue at normal incidence.
            let r = fresnel.eval(1.0);
            assert!(r.x > 0.9 && r.z < 0.5, "{r}");
        }
        other => panic!("gold is {other:?}"),
    }
    for (table, expect) in [
        (
            "name = \"roof\"\ntype = \"metal\"",
            "no material of this name (it has: floor)",
        ),
        (
            "name = \"floor\"\ntype = \"velvet\"",
            "type 'velvet' is not one of",
        ),
        (
            "name = \"floor\"\ntype = \"metal\"\nroughness = 1.5",
            "roughness must be from 0 to 1",
        ),
        (
            "name = \"floor\"\ntype = \"metal\"\nmetal = \"mithril\"",
            "no metal preset 'mithril' (there are: gold",
        ),
        (
            "name = \"floor\"\ntype = \"glass\"\nior = 0.5",
            "ior must be a number above 1",
        ),
        (
            "name = \"floor\"\ntype = \"plastic\"\ncolor = [2.0, 0.0, 0.0]",
            "color must be from 0 to 1",
        ),
        (
            "name = \"floor\"\ntype = \"glass\"\nmetal = \"gold\"",
            "metal = … is for type = \"metal\"",
        ),
    ] {
        let e = with(table).expect_err(table).to_string();
        assert!(e.contains("m.toml") && e.contains(expect), "{table}: {e}");
    }
}

#[test]
fn the_glossy_ring_example_loads_without_warnings() {
    let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glossy-ring/glossy-ring.toml");
    let scene = Scene::load(&toml).expect("glossy-ring");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    let glossy = scene
        .materials
        .iter()
        .filter(|m| matches!(m.surface, simppm::materials::material::Surface::Glossy(_)))
        .count();
    assert_eq!(glossy, 3, "ring, ball and tile are glossy");
}

/// Multiple importance sampling at glossy vertices weighs emission found by
/// a BSDF sample with `light_pdf`: it must be the density with which
/// `sample_light` draws that direction, for area lights and environment
/// maps alike.
#[test]
fn light_pdf_is_the_density_light_samples_are_drawn_with() {
    use simppm::integrators::direct::{light_pdf, sample_light};
    use simppm::sampling::PathSampler;
    let dir = tempfile::tempdir().expect("tempdir");
    let (w, h) = (16u32, 8u32);
    let map: Vec<[f32; 3]> = (0..w * h).map(|i| [1.0 + (i % 7) as f32, 2.0, 1.0]).collect();
    simppm::io::image::write_exr(&dir.path().join("sky.exr"), w, h, &map).expect("sky");
    let plane = quad(
        [[-1., 0., -1.], [-1., 0., 1.], [1., 0., 1.], [1., 0., -1.]],
        0,
        "floor",
    );
    let lamp = quad(
        [[-0.2, 1., -0.2], [0.2, 1., -0.2], [0.2, 1., 0.2], [-0.2, 1., 0.2]],
        4,
        "lamp",
    );
    let toml = write_scene(
        dir.path(),
        "sky",
        &format!("{plane}{lamp}"),
        "newmtl floor\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 300 300 300\n",
        "eye = [0.0, 2.0, 2.0]\nlook_at = [0.0, 0.0, 0.0]\n[environment]\nmap = \"sky.exr\"",
    );
    // (The lamp's winding faces it down, towards the floor.)
    let scene = Scene::load(&toml).expect("scene");
    let x = Vec3::new(0.1, 0.0, 0.2);
    let n = Vec3::Y;
    let (mut area, mut sky) = (0, 0);
    for i in 0..2000u64 {
        let mut s = PathSampler::new(i, 3);
        let Some(l) = sample_light(&scene, x, n, |_| true, &mut s) else {
            continue;
        };
        let hit = scene.intersect(x, l.w);
        let expected = light_pdf(&scene, x, n, l.w, hit.as_ref());
        assert!(
            (expected - l.pdf).abs() <= 1e-3 * l.pdf,
            "direction {}: drawn with {}, light_pdf says {expected}",
            l.w,
            l.pdf
        );
        if hit.is_some() {
            area += 1;
        } else {
            sky += 1;
        }
    }
    assert!(area > 50 && sky > 50, "{area} lamp and {sky} sky samples");
}

#[test]
fn the_glossy_box_example_loads_without_warnings() {
    let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glossy-box/glossy-box.toml");
    let scene = Scene::load(&toml).expect("glossy-box");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
}

#[test]
fn the_metal_caustic_example_loads_without_warnings_and_gathers_on_its_floor() {
    let toml =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/metal-caustic/metal-caustic.toml");
    let scene = Scene::load(&toml).expect("metal-caustic");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    let floor = scene.materials.iter().find(|m| m.name == "floor").expect("floor");
    assert!(
        simppm::integrators::ppm::stores_glossy_photons(floor, RenderSettings::default().glossy_gather),
        "the rough metal floor is gathered on by default"
    );
    let glass = scene.materials.iter().find(|m| m.name == "glass").expect("glass");
    assert!(glass.is_specular(), "the ball is smooth glass");
}

#[test]
fn a_glossy_gather_threshold_outside_0_to_1_is_refused() {
    let toml =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/metal-caustic/metal-caustic.toml");
    let scene = Scene::load(&toml).expect("metal-caustic");
    for bad in [1.5, -0.1, f32::NAN] {
        let e = simppm::Renderer::new(
            &scene,
            RenderSettings {
                glossy_gather: Some(bad),
                ..RenderSettings::default()
            },
        )
        .expect_err("refused")
        .to_string();
        assert!(e.contains("--glossy-gather"), "{bad}: {e}");
    }
}
