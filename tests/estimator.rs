//! The photon mapper's estimator where bias hides: along the edges of a box
//! (convex edges glowed before photons carried their surface normal,
//! concave ones darken with the radius), and on a smooth-shaded sphere
//! (shading normals in the photon transport). Each against the path tracer
//! run long, per pixel in the pixels that matter, not only on average.

mod common;

use common::{quad, write_scene};
use glam::Vec3;
use simppm::integrators::ppm::DirectLight;
use simppm::{Integrator, RenderSettings, Renderer, Scene};

fn render(scene: &Scene, settings: RenderSettings, passes: u32) -> Vec<[f32; 3]> {
    let mut r = Renderer::new(scene, settings).expect("settings");
    for _ in 0..passes {
        r.render_pass().expect("pass");
    }
    r.film().image()
}

fn lum(c: [f32; 3]) -> f32 {
    (c[0] + c[1] + c[2]) / 3.0
}

/// The pixels along creases: those whose centre and a neighbour's centre
/// see surfaces of different orientation that meet (hit points within
/// `reach` of each other), the box's convex edges and its concave edges
/// against the floor, not its silhouettes against the floor far behind.
fn crease_pixels(scene: &Scene, reach: f32) -> Vec<usize> {
    let cam = &scene.camera;
    let (w, h) = (cam.width as i64, cam.height as i64);
    let hit_at = |x: i64, y: i64| -> Option<(Vec3, Vec3)> {
        let hit = scene.intersect(cam.eye, cam.direction(x as f32 + 0.5, y as f32 + 0.5))?;
        Some((hit.position, hit.geometric_normal))
    };
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let Some((p, n)) = hit_at(x, y) else { continue };
            let crease = [(-1, 0), (1, 0), (0, -1), (0, 1)].iter().any(|&(dx, dy)| {
                let (nx, ny) = (x + dx, y + dy);
                (0..w).contains(&nx)
                    && (0..h).contains(&ny)
                    && hit_at(nx, ny).is_some_and(|(q, m)| m.dot(n) < 0.9 && (q - p).length() < reach)
            });
            if crease {
                out.push((y * w + x) as usize);
            }
        }
    }
    out
}

/// A 0.6 box standing on a 4 × 4 floor, lit by a 0.6 × 0.6 lamp above, seen
/// from above and in front, so that the image holds the box's convex edges
/// (top against front and sides) and concave ones (box against floor).
fn box_on_a_plane(dir: &std::path::Path) -> Scene {
    let (a, t) = (0.3f32, 0.6f32);
    let floor = [[-2., 0., -2.], [-2., 0., 2.], [2., 0., 2.], [2., 0., -2.]];
    // In front of the box: photons reach its top from the front, so a front-face
    // query that took them would count them as facing it.
    let lamp = [
        [-0.3, 2.0, 0.6],
        [0.3, 2.0, 0.6],
        [0.3, 2.0, 1.2],
        [-0.3, 2.0, 1.2],
    ]; // faces -y
    let faces = [
        [[-a, t, -a], [-a, t, a], [a, t, a], [a, t, -a]], // top, +y
        [[-a, 0., a], [a, 0., a], [a, t, a], [-a, t, a]], // front, +z
        [[a, 0., a], [a, 0., -a], [a, t, -a], [a, t, a]], // right, +x
        [[-a, 0., -a], [-a, 0., a], [-a, t, a], [-a, t, -a]], // left, -x
    ];
    let mut obj = quad(floor, 0, "floor") + &quad(lamp, 4, "lamp");
    for (i, f) in faces.iter().enumerate() {
        obj += &quad(*f, 8 + 4 * i, "box");
    }
    let camera = "eye = [1.2, 1.5, 2.4]\nlook_at = [0.0, 0.25, 0.0]\nfov_y_deg = 32\nresolution = [40, 40]";
    let toml = write_scene(
        dir,
        "box",
        &obj,
        "newmtl floor\nKd 0.7 0.7 0.7\nnewmtl box\nKd 0.6 0.5 0.4\nnewmtl lamp\nKd 0 0 0\nKe 8 8 8\n",
        camera,
    );
    Scene::load(&toml).expect("box scene")
}

/// Along the box's edges, PPM (next-event estimation and photons alike)
/// agrees with the path tracer per pixel.
///
/// What remains is noise (the reference's ~2% a pixel at 8192 paths,
/// PPM's over 512 passes of 25 000 photons, antialiasing at the crease
/// included) and the radius's boundary bias: a query within r of a crease
/// finds only the photons of its own face, so its disk reaches past the
/// face and the indirect light there comes out dark (by up to half the
/// indirect light at the crease itself, falling with the radius, r0 = 0.05
/// about one pixel; the boundary correction, on by default, takes it off
/// the concave creases and the convex edges alike). Measured at this commit
/// (deterministic: fixed seeds): mean relative error over the crease pixels
/// 2.0% (nee) and 3.5% (photons), worst pixel 13% and 19%; with the
/// correction blind to convex edges (before) 2.8% and 8.0%, worst 13% and
/// 36% (photons: a convex edge, dark). Asserted: mean below 6%, every
/// crease pixel below 30%.
///
/// What the normal rule changes here, measured with it disabled: at
/// r0 = 0.05 nothing beyond noise; at r0 = 0.15 (3.5 pixels) with photons
/// for direct light the front face glows 40% at its top edge without the
/// rule and darkens by as much with it (the boundary bias, no longer hidden
/// by photons of the wrong face); with next-event estimation the crease
/// error is a third of that either way. docs/ESTIMATOR.md has the numbers.
#[test]
fn ppm_agrees_with_the_path_tracer_along_the_edges_of_a_box() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = box_on_a_plane(dir.path());
    // Pixel footprint at the box: about 0.043.
    let edges = crease_pixels(&scene, 0.1);
    assert!(edges.len() > 60, "only {} crease pixels", edges.len());
    let reference = render(
        &scene,
        RenderSettings {
            integrator: Integrator::Path,
            ..RenderSettings::default()
        },
        8192,
    );
    for direct in [DirectLight::Nee, DirectLight::Photons] {
        let ppm = render(
            &scene,
            RenderSettings {
                photons: 25_000,
                radius: Some(0.05),
                direct,
                ..RenderSettings::default()
            },
            512,
        );
        let rel: Vec<(usize, f32)> = edges
            .iter()
            .map(|&i| {
                let r = lum(reference[i]);
                (i, (lum(ppm[i]) - r).abs() / r.max(0.02))
            })
            .collect();
        let mean = rel.iter().map(|e| e.1).sum::<f32>() / rel.len() as f32;
        let worst = rel
            .iter()
            .copied()
            .fold((0, 0.0f32), |a, b| if b.1 > a.1 { b } else { a });
        eprintln!(
            "{direct:?}: {} edge pixels, mean relative error {mean:.4}, worst {:.4} at pixel {} ({} vs {})",
            rel.len(),
            worst.1,
            worst.0,
            lum(ppm[worst.0]),
            lum(reference[worst.0])
        );
        assert!(
            mean < 0.06,
            "{direct:?}: mean relative error {mean} along the edges"
        );
        assert!(
            worst.1 < 0.3,
            "{direct:?}: edge pixel {} off by {}",
            worst.0,
            worst.1
        );
    }
}

/// A UV sphere of `rings × segments` with vertex normals (OBJ `vn`).
/// `base` vertices (and no normals) precede it in the file.
fn smooth_sphere(
    centre: Vec3,
    radius: f32,
    rings: usize,
    segments: usize,
    material: &str,
    base: usize,
) -> String {
    let mut s = String::new();
    let index = |r: usize, k: usize| 1 + r * segments + (k % segments);
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for k in 0..segments {
            let phi = 2.0 * std::f32::consts::PI * k as f32 / segments as f32;
            let n = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            let p = centre + n * radius;
            s += &format!("v {} {} {}\nvn {} {} {}\n", p.x, p.y, p.z, n.x, n.y, n.z);
        }
    }
    s += &format!("usemtl {material}\n");
    for r in 0..rings {
        for k in 0..segments {
            let (a, b, c, d) = (index(r, k), index(r, k + 1), index(r + 1, k + 1), index(r + 1, k));
            let f = |i: usize| format!("{}//{i}", base + i);
            // Counter-clockwise seen from outside.
            if r > 0 {
                s += &format!("f {} {} {}\n", f(a), f(b), f(c));
            }
            if r + 1 < rings {
                s += &format!("f {} {} {}\n", f(a), f(c), f(d));
            }
        }
    }
    s
}

/// A coarse (12 × 16) smooth-shaded diffuse sphere on a floor under a lamp:
/// PPM with shading normals (the adjoint correction on photon bounces, the
/// shading cosine at the deposit) converges to the path tracer over the
/// sphere's pixels. The coarse tessellation makes shading and geometric
/// normals differ by up to 11°, enough for the corrections to matter.
///
/// Tolerances: the reference's noise is ~2% a pixel, PPM's (512 passes of
/// 25 000 photons) more on the sphere's underside, lit only by the floor.
/// Measured at this commit: mean relative error 3.7% (nee) and 5.1%
/// (photons), luminance ratio over the sphere 1.0009 and 1.0032. Asserted:
/// mean relative error below 10%, the sphere's mean luminance within 2%.
#[test]
fn ppm_converges_to_the_path_tracer_on_a_smooth_shaded_sphere() {
    let dir = tempfile::tempdir().expect("tempdir");
    let floor = [[-2., 0., -2.], [-2., 0., 2.], [2., 0., 2.], [2., 0., -2.]];
    let lamp = [
        [-0.4, 2.0, -0.4],
        [0.4, 2.0, -0.4],
        [0.4, 2.0, 0.4],
        [-0.4, 2.0, 0.4],
    ];
    let obj = quad(floor, 0, "floor")
        + &quad(lamp, 4, "lamp")
        + &smooth_sphere(Vec3::new(0.0, 0.5, 0.0), 0.5, 12, 16, "ball", 8);
    let camera = "eye = [0.0, 1.2, 2.6]\nlook_at = [0.0, 0.45, 0.0]\nfov_y_deg = 30\nresolution = [40, 40]";
    let toml = write_scene(
        dir.path(),
        "ball",
        &obj,
        "newmtl floor\nKd 0.6 0.6 0.6\nnewmtl ball\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0 0 0\nKe 6 6 6\n",
        camera,
    );
    let scene = Scene::load(&toml).expect("ball scene");
    let cam = &scene.camera;
    let ball: Vec<usize> = (0..cam.pixels())
        .filter(|&i| {
            let (x, y) = (
                (i % cam.width as usize) as f32 + 0.5,
                (i / cam.width as usize) as f32 + 0.5,
            );
            scene.intersect(cam.eye, cam.direction(x, y)).is_some_and(|h| {
                (h.position - Vec3::new(0.0, 0.5, 0.0)).length() < 0.51 && h.position.y > 0.05
            })
        })
        .collect();
    assert!(ball.len() > 200, "the sphere covers {} pixels", ball.len());
    let reference = render(
        &scene,
        RenderSettings {
            integrator: Integrator::Path,
            ..RenderSettings::default()
        },
        8192,
    );
    for direct in [DirectLight::Nee, DirectLight::Photons] {
        let ppm = render(
            &scene,
            RenderSettings {
                photons: 25_000,
                radius: Some(0.05),
                direct,
                ..RenderSettings::default()
            },
            512,
        );
        let rel = ball
            .iter()
            .map(|&i| {
                let r = lum(reference[i]);
                (lum(ppm[i]) - r).abs() / r.max(0.02)
            })
            .sum::<f32>()
            / ball.len() as f32;
        let sum = |img: &[[f32; 3]]| ball.iter().map(|&i| f64::from(lum(img[i]))).sum::<f64>();
        let ratio = sum(&ppm) / sum(&reference);
        eprintln!("{direct:?}: sphere mean relative error {rel:.4}, luminance ratio {ratio:.4}");
        assert!(rel < 0.10, "{direct:?}: mean relative error {rel} on the sphere");
        assert!(
            (ratio - 1.0).abs() < 0.02,
            "{direct:?}: luminance ratio {ratio} on the sphere"
        );
    }
}

/// `simppm::integrators::ppm::boundary_fraction` at `hit` averaged over 4000 rotations
/// (its expectation over the random rotation of each pass).
fn mean_fraction(scene: &Scene, hit: &simppm::scene::SurfaceHit, r: f32) -> f64 {
    let n = 4000;
    (0..n)
        .map(|i| {
            f64::from(simppm::integrators::ppm::boundary_fraction(
                scene,
                hit,
                r,
                (i as f32 + 0.5) / n as f32,
            ))
        })
        .sum::<f64>()
        / f64::from(n)
}

/// The disk fraction of `simppm::integrators::ppm::boundary_fraction` against its closed
/// form: on a floor at distance d from a wall, the disk of radius r loses the
/// circular segment beyond the wall, f = 1 − (acos(δ) − δ√(1−δ²))/π with
/// δ = d/r (the polar estimate is exact in expectation over the rotation);
/// 1 in the open, a quarter-disk-plus in a corner of two walls.
#[test]
fn boundary_fraction_matches_the_circular_segment() {
    let dir = tempfile::tempdir().expect("tempdir");
    let floor = [[-2., 0., -2.], [-2., 0., 2.], [2., 0., 2.], [2., 0., -2.]];
    let wall = [[1., 0., -2.], [1., 2., -2.], [1., 2., 2.], [1., 0., 2.]]; // x = 1, faces -x
    let back = [[-2., 0., -1.], [2., 0., -1.], [2., 2., -1.], [-2., 2., -1.]]; // z = -1, faces +z
    let lamp = [
        [-0.1, 1.9, -0.1],
        [0.1, 1.9, -0.1],
        [0.1, 1.9, 0.1],
        [-0.1, 1.9, 0.1],
    ];
    let obj =
        quad(floor, 0, "white") + &quad(wall, 4, "white") + &quad(back, 8, "white") + &quad(lamp, 12, "lamp");
    let toml = write_scene(
        dir.path(),
        "crease",
        &obj,
        "newmtl white\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 1 1 1\n",
        "eye = [0.0, 1.0, 1.5]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [8, 8]",
    );
    let scene = Scene::load(&toml).expect("crease scene");
    let floor_at = |x: f32, z: f32| {
        scene
            .intersect(Vec3::new(x, 1.0, z), Vec3::NEG_Y)
            .expect("the floor")
    };
    let r = 0.1f32;
    let mean = |x: f32, z: f32| {
        let hit = floor_at(x, z);
        mean_fraction(&scene, &hit, r)
    };
    assert!((mean(0.0, 0.0) - 1.0).abs() < 1e-9, "open floor");
    for d in [0.01f32, 0.03, 0.05, 0.08] {
        let delta = f64::from(d / r);
        let want = 1.0 - (delta.acos() - delta * (1.0 - delta * delta).sqrt()) / std::f64::consts::PI;
        let got = mean(1.0 - d, 0.0);
        assert!(
            (got - want).abs() < 0.01,
            "d = {d}: fraction {got}, closed form {want}"
        );
    }
    // In the corner of the two walls, at (d, d) from both: about a quarter
    // of the disk plus the parts reaching towards the walls.
    let corner = mean(1.0 - 0.005, -1.0 + 0.005);
    assert!((0.25..0.4).contains(&corner), "corner fraction {corner}");
}

/// The disk fraction at a convex edge and at shallow bends: on a plate
/// ending at x = 1 over a drop deeper than the radius (a table's edge), the
/// disk loses the same circular segment as at a wall, now found by probing
/// for the surface beneath the tangent plane (placed within r/16 along each
/// direction: measured within 0.005 of the closed form at these distances,
/// asserted within 0.01); where the plate bends by 20° up or down instead,
/// photons beyond the bend still count, so the fraction stays 1.
#[test]
fn boundary_fraction_finds_convex_edges_and_ignores_shallow_bends() {
    let dir = tempfile::tempdir().expect("tempdir");
    let h = 20f32.to_radians().tan();
    let strip = |z0: f32, z1: f32| [[-2., 0., z0], [-2., 0., z1], [1., 0., z1], [1., 0., z0]];
    let ramp = |z0: f32, z1: f32, y: f32| [[1., 0., z0], [1., 0., z1], [2., y, z1], [2., y, z0]];
    let ground = [[-3., -2., -3.], [-3., -2., 3.], [3., -2., 3.], [3., -2., -3.]];
    let lamp = [
        [-0.1, 1.9, -0.1],
        [0.1, 1.9, -0.1],
        [0.1, 1.9, 0.1],
        [-0.1, 1.9, 0.1],
    ];
    let obj = quad(strip(-2.0, -1.2), 0, "white")
        + &quad(strip(-0.4, 0.4), 4, "white")
        + &quad(ramp(-0.4, 0.4, h), 8, "white")
        + &quad(strip(1.2, 2.0), 12, "white")
        + &quad(ramp(1.2, 2.0, -h), 16, "white")
        + &quad(ground, 20, "white")
        + &quad(lamp, 24, "lamp");
    let toml = write_scene(
        dir.path(),
        "edges",
        &obj,
        "newmtl white\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 1 1 1\n",
        "eye = [0.0, 1.0, 1.5]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [8, 8]",
    );
    let scene = Scene::load(&toml).expect("edge scene");
    let r = 0.1f32;
    let mean = |x: f32, z: f32| {
        let hit = scene
            .intersect(Vec3::new(x, 1.0, z), Vec3::NEG_Y)
            .expect("the plate");
        assert!(hit.position.y.abs() < 1e-4, "hit the plate at {x}, {z}");
        mean_fraction(&scene, &hit, r)
    };
    for d in [0.01f32, 0.03, 0.05, 0.08] {
        let delta = f64::from(d / r);
        let want = 1.0 - (delta.acos() - delta * (1.0 - delta * delta).sqrt()) / std::f64::consts::PI;
        let got = mean(1.0 - d, -1.6);
        eprintln!("edge at {d}: fraction {got:.4}, closed form {want:.4}");
        assert!(
            (got - want).abs() < 0.01,
            "d = {d}: fraction {got} at the edge, closed form {want}"
        );
        for (z, bend) in [(0.0, "up"), (1.6, "down")] {
            let got = mean(1.0 - d, z);
            assert!(
                (got - 1.0).abs() < 1e-6,
                "d = {d}: fraction {got} before a 20° bend {bend}"
            );
        }
    }
}

/// `--max-depth D` truncates the same light paths in the path tracer and in
/// the photon mapper (camera and photon sides together, both direct modes):
/// on the Cornell box at D = 1 (direct light only) and D = 2 (one bounce
/// more, about half again as bright), the mean radiance agrees within 2%
/// (measured: −0.2% and −0.9% with next-event estimation, −1.3% and −1.6%
/// with photons for direct light, whose convex edges stay a little dark). An
/// off-by-one on either side moves a mean by the difference between the
/// two depths, twenty times the tolerance.
#[test]
fn max_depth_truncates_the_same_paths_in_every_integrator() {
    let mut scene = Scene::default_scene().expect("default scene");
    let c = scene.camera.clone();
    scene.camera = simppm::scene::camera::Camera::new(c.eye, c.look_at, Vec3::Y, c.fov_y_deg, 24, 24);
    // The lamp's pixels are left out: seen directly at radiance ~17, their
    // antialiasing noise over 64 passes would dominate the mean.
    let lamp: Vec<bool> = {
        let cam = &scene.camera;
        (0..cam.pixels())
            .map(|i| {
                let (x, y) = ((i % 24) as f32, (i / 24) as f32);
                [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                    .iter()
                    .any(|&(dx, dy)| {
                        scene
                            .intersect(cam.eye, cam.direction(x + dx, y + dy))
                            .is_some_and(|h| scene.materials[h.material as usize].is_emissive())
                    })
            })
            .collect()
    };
    let mean = |img: &[[f32; 3]]| {
        let kept: Vec<f64> = img
            .iter()
            .zip(&lamp)
            .filter(|(_, &l)| !l)
            .map(|(&p, _)| f64::from(lum(p)))
            .collect();
        kept.iter().sum::<f64>() / kept.len() as f64
    };
    let mut means = Vec::new();
    for max_depth in [1u32, 2] {
        let path = mean(&render(
            &scene,
            RenderSettings {
                integrator: Integrator::Path,
                max_depth,
                ..RenderSettings::default()
            },
            2048,
        ));
        for direct in [DirectLight::Nee, DirectLight::Photons] {
            let ppm = mean(&render(
                &scene,
                RenderSettings {
                    photons: 50_000,
                    max_depth,
                    direct,
                    ..RenderSettings::default()
                },
                64,
            ));
            eprintln!("max depth {max_depth}, {direct:?}: ppm mean {ppm:.5}, path tracer {path:.5}");
            assert!(
                (ppm - path).abs() < 0.02 * path,
                "max depth {max_depth}, {direct:?}: ppm {ppm} vs path tracer {path}"
            );
        }
        means.push(path);
    }
    assert!(means[1] > 1.1 * means[0], "depth 2 adds a bounce: {means:?}");
}
