//! Vertex connection and merging against the path tracer on every
//! built-in scene: without merging (bidirectional path tracing, unbiased)
//! within noise per tile; with it, within noise and the merging's bias;
//! deterministic across thread counts, a resumed render equal to an
//! uninterrupted one.

mod common;

use common::{built_in_scenes, small};
use simppm::integrators::vcm::efficiency::{LIGHT_PATH_PROBE, PROBE_PASSES};
use simppm::integrators::vcm::mis::Mask;
use simppm::integrators::vcm::{vcm_pass, VcmSettings};
use simppm::{Integrator, RenderSettings, Renderer, Scene};

/// The luminance means of `tiles` × `tiles` tiles of a `w`-wide image.
fn tile_means(img: &[[f64; 3]], w: usize, tiles: usize) -> Vec<f64> {
    let h = img.len() / w;
    let mut sums = vec![0.0f64; tiles * tiles];
    let mut counts = vec![0usize; tiles * tiles];
    for (i, p) in img.iter().enumerate() {
        let (x, y) = (i % w, i / w);
        let t = (y * tiles / h) * tiles + x * tiles / w;
        sums[t] += (p[0] + p[1] + p[2]) / 3.0;
        counts[t] += 1;
    }
    sums.iter().zip(&counts).map(|(s, &c)| s / c as f64).collect()
}

/// The mean of `passes` passes of the path tracer.
fn path_image(scene: &Scene, seed: u32, passes: u32, max_depth: u32) -> Vec<[f64; 3]> {
    let settings = RenderSettings {
        integrator: Integrator::Path,
        seed,
        max_depth,
        ..RenderSettings::default()
    };
    let mut r = Renderer::new(scene, settings).expect("settings");
    for _ in 0..passes {
        r.render_pass().expect("pass");
    }
    r.film().image().iter().map(|p| p.map(f64::from)).collect()
}

/// The mean of `passes` passes of vertex connection and merging with the
/// given techniques (merging at a fixed radius `radius`).
fn vcm_image(scene: &Scene, seed: u32, passes: u32, masks: &[Mask], radius: f32) -> Vec<[f64; 3]> {
    let settings = VcmSettings {
        seed,
        max_depth: 16,
        radius,
        light_paths: scene.camera.pixels(),
        only: None,
    };
    let mut sum = vec![[0.0f64; 3]; scene.camera.pixels()];
    for k in 1..=passes {
        let out = vcm_pass(scene, k, &settings, Some(masks));
        for (s, v) in sum.iter_mut().zip(&out.values) {
            for c in 0..3 {
                s[c] += f64::from(v[c]);
            }
        }
    }
    sum.iter().map(|s| s.map(|v| v / f64::from(passes))).collect()
}

/// Asserts that two pairs of independent renders agree per tile of a
/// 4 × 4 grid within three standard errors of their difference plus
/// `slack` of the tile.
fn agree(name: &str, what: &str, a: [&[f64]; 2], b: [&[f64]; 2], slack: f64) {
    for tile in 0..a[0].len() {
        let (a0, a1, b0, b1) = (a[0][tile], a[1][tile], b[0][tile], b[1][tile]);
        let (ma, mb) = (0.5 * (a0 + a1), 0.5 * (b0 + b1));
        let sigma = (0.25 * (a0 - a1).powi(2) + 0.25 * (b0 - b1).powi(2)).sqrt();
        let tolerance = 3.0 * sigma + slack * mb + 1e-4;
        eprintln!(
            "{name}, tile {tile}: {what} {ma:.4} ({a0:.4}, {a1:.4}), path {mb:.4} ({b0:.4}, {b1:.4}), off {:+.2}%, \
             tolerance {:.2}%",
            (ma / mb - 1.0) * 100.0,
            tolerance / mb * 100.0
        );
        assert!(
            (ma - mb).abs() <= tolerance,
            "{name}, tile {tile}: {what} {ma}, path tracer {mb} ± {tolerance}"
        );
    }
}

/// Whether the path tracer is a reference here: not with spot lights,
/// whose caustics (through glass, off rough metal) it finds only by
/// fireflies if at all (tests/caustic.rs checks those against a light
/// tracer).
fn path_traceable(scene: &Scene) -> bool {
    scene.delta_lights.is_empty()
}

fn render(scene: &Scene, settings: RenderSettings, passes: u32) -> Vec<[f64; 3]> {
    let mut r = Renderer::new(scene, settings).expect("settings");
    for _ in 0..passes {
        r.render_pass().expect("pass");
    }
    r.film().image().iter().map(|p| p.map(f64::from)).collect()
}

/// The render's settings with one light path per pixel of `scene` (the
/// command line's default).
fn vcm_settings(scene: &Scene, seed: u32) -> RenderSettings {
    RenderSettings {
        integrator: Integrator::Vcm,
        seed,
        photons: scene.camera.pixels(),
        ..RenderSettings::default()
    }
}

/// Without merging the estimator is bidirectional path tracing: unbiased,
/// so it agrees with the path tracer on every built-in scene whose light
/// the path tracer finds (the camera paths' light samples, hits and
/// connections, and light tracing into the camera, weighed by the
/// recursive MIS weights; the module's unit test checks the weights on the
/// scenes with spot lights too). With merging (through the render's own
/// pass loop and radius schedule, from a radius of a hundredth of the
/// scene) it agrees within noise and the merging's bias; and so it does
/// with a mask of techniques per pixel (the four there are, side by side),
/// since each full path's weights are taken over its own pixel's.
#[test]
fn vcm_and_its_connections_alone_agree_with_the_path_tracer_on_every_built_in_scene() {
    let mut tested = 0;
    for (name, scene) in built_in_scenes() {
        if !path_traceable(&scene) {
            continue;
        }
        let scene = small(scene, 32, 24);
        let w = 32;
        let bdpt_masks = vec![
            Mask {
                connect: true,
                merge: false,
            };
            scene.camera.pixels()
        ];
        // 8192 passes: the path tracer's estimate of cornell-glass's top
        // right tile (light off the glass onto the ceiling, found only by
        // rare hits of the lamp) converges from below; after 2048 passes
        // it was 3.5% under that of 32 768 passes, after 8192 1.2%, which
        // the tolerance from two seeds did not cover.
        let path: Vec<Vec<f64>> = [1, 2]
            .map(|seed| tile_means(&path_image(&scene, seed, 8192, 16), w, 4))
            .into();
        let bdpt: Vec<Vec<f64>> = [1, 2]
            .map(|seed| tile_means(&vcm_image(&scene, seed, 512, &bdpt_masks, 0.01), w, 4))
            .into();
        agree(&name, "bdpt", [&bdpt[0], &bdpt[1]], [&path[0], &path[1]], 0.02);
        // Every pixel with its own techniques: the four masks in 2 × 2
        // blocks, so that each tile holds all four.
        let mixed: Vec<Mask> = (0..scene.camera.pixels())
            .map(|i| {
                let (x, y) = (i % w, i / w);
                Mask {
                    connect: (x / 2) % 2 == 0,
                    merge: (y / 2) % 2 == 0,
                }
            })
            .collect();
        let radius = 0.01 * scene.diagonal();
        let masked: Vec<Vec<f64>> = [1, 2]
            .map(|seed| tile_means(&vcm_image(&scene, seed, 1024, &mixed, radius), w, 4))
            .into();
        agree(
            &name,
            "per-pixel masks",
            [&masked[0], &masked[1]],
            [&path[0], &path[1]],
            0.025,
        );
        let settings = |seed| RenderSettings {
            radius: Some(0.01 * scene.diagonal()),
            ..vcm_settings(&scene, seed)
        };
        let vcm: Vec<Vec<f64>> = [1, 2]
            .map(|seed| tile_means(&render(&scene, settings(seed), 512), w, 4))
            .into();
        agree(&name, "vcm", [&vcm[0], &vcm[1]], [&path[0], &path[1]], 0.025);
        tested += 1;
    }
    assert!(tested >= 5, "{tested} scenes");
}

/// The image is the same bytes at any thread count, and a render resumed
/// from its film equals the uninterrupted one: resumed inside the pilot
/// passes, inside the probe passes and after them (where the resumed
/// render renders the pilot and probe passes again for the statistics its
/// masks and its share of the light paths are chosen from).
#[test]
fn vcm_is_deterministic_across_threads_and_resumes_exactly() {
    // Resumed inside the pilot, inside the probe passes and after them, on
    // every built-in scene (at this size all but spot-room keep every
    // light path).
    let mut divisors = Vec::new();
    for (name, scene) in built_in_scenes() {
        let scene = small(scene, 64, 48);
        let base = vcm_settings(&scene, 7);
        // The lamp in the large room with 16 light paths per pixel: there
        // the probe's share of them pays.
        let photons = if name == "spot-room" {
            16 * base.photons
        } else {
            base.photons
        };
        let settings = RenderSettings {
            pilot_passes: 3,
            photons,
            ..base
        };
        let passes = 3 + PROBE_PASSES + 2;
        let run = |threads: usize, passes: u32| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool")
                .install(|| {
                    let mut r = Renderer::new(&scene, settings.clone()).expect("settings");
                    for _ in 0..passes {
                        r.render_pass().expect("pass");
                    }
                    (r.film().clone(), r.light_path_divisor())
                })
        };
        let (one, divisor) = run(1, passes);
        divisors.push((name.to_string(), divisor));
        let two = run(2, passes).0;
        assert_eq!(one.image(), two.image(), "{name}: 1 and 2 threads differ");
        for from in [2, 4, 6, passes - 1] {
            let mut resumed = Renderer::new(&scene, settings.clone()).expect("settings");
            resumed.set_film(run(2, from).0).expect("film");
            for _ in from..passes {
                resumed.render_pass().expect("pass");
            }
            assert_eq!(
                resumed.film().image(),
                one.image(),
                "{name}: resumed after {from} passes differs"
            );
            assert_eq!(
                resumed.light_path_divisor(),
                divisor,
                "{name}: resumed after {from}"
            );
        }
        if name != "cornell-glass" {
            continue;
        }
        assert_ne!(run(1, passes - 1).0.image(), one.image());
        // The masks chosen matter: without pilot passes (every technique
        // everywhere) the image differs.
        let mut all = Renderer::new(
            &scene,
            RenderSettings {
                pilot_passes: 0,
                ..settings.clone()
            },
        )
        .expect("settings");
        for _ in 0..passes {
            all.render_pass().expect("pass");
        }
        assert_ne!(all.film().image(), one.image(), "the masks changed nothing");
    }
    // Both choices were made, and rebuilt by resumed renders.
    assert!(divisors.iter().all(|d| d.1.is_some()), "{divisors:?}");
    for share in [1, LIGHT_PATH_PROBE] {
        assert!(
            divisors.iter().any(|d| d.1 == Some(share)),
            "no scene chose 1/{share} of the light paths: {divisors:?}"
        );
    }
}

/// A pilot pass weighs every camera path under all four masks at once;
/// each of its lanes is the pass that mask would have rendered everywhere,
/// from the same samples: per pixel the luminance of that pass (within
/// float rounding of sums taken in another order), on every built-in
/// scene. So each lane is as unbiased as its mask's render, and its
/// variance over pilot passes is that render's.
#[test]
fn each_pilot_lane_is_the_pass_its_mask_renders() {
    use simppm::integrators::vcm::efficiency::luminance;
    for (name, scene) in built_in_scenes() {
        let scene = small(scene, 24, 18);
        let settings = VcmSettings {
            seed: 3,
            max_depth: 16,
            radius: 0.05 * scene.diagonal(),
            light_paths: scene.camera.pixels(),
            only: None,
        };
        let pilot = vcm_pass(&scene, 2, &settings, None);
        let lanes = pilot.pilot.as_ref().expect("a pilot pass reports its lanes");
        for (k, mask) in Mask::EVERY.into_iter().enumerate() {
            let out = vcm_pass(&scene, 2, &settings, Some(&vec![mask; scene.camera.pixels()]));
            let (mut worst, mut total) = (0.0f64, 0.0f64);
            for (p, (lane, v)) in lanes.iter().zip(&out.values).enumerate() {
                let want = f64::from(luminance(glam::Vec3::from(*v)));
                let got = f64::from(lane.lum[k]);
                let off = (got - want).abs() / (want.abs() + 1e-3);
                assert!(
                    off < 1e-3,
                    "{name}, mask {}, pixel {p}: lane {got}, pass {want}",
                    mask.name()
                );
                worst = worst.max(off);
                total += want;
            }
            eprintln!(
                "{name}, mask {}: worst relative difference {worst:.1e}, sum {total:.3}",
                mask.name()
            );
        }
        let image = vcm_pass(
            &scene,
            2,
            &settings,
            Some(&vec![Mask::ALL; scene.camera.pixels()]),
        );
        assert_eq!(
            pilot.values, image.values,
            "{name}: the pilot's image is every technique's"
        );
    }
}

/// A pixel whose mask has neither connections nor merging is the path
/// tracer's, bit for bit (its rule and its sample stream), on every
/// built-in scene: where path tracing pays, vertex connection and merging
/// costs what the path tracer does.
#[test]
fn a_path_traced_pixel_is_the_path_tracers() {
    for (name, scene) in built_in_scenes() {
        let scene = small(scene, 24, 18);
        let settings = VcmSettings {
            seed: 9,
            max_depth: 16,
            radius: 0.01 * scene.diagonal(),
            light_paths: scene.camera.pixels(),
            only: None,
        };
        let n = scene.camera.pixels();
        // Every other pixel path-traced, the rest with every technique.
        let masks: Vec<Mask> = (0..n)
            .map(|p| if p % 2 == 0 { Mask::NONE } else { Mask::ALL })
            .collect();
        let out = vcm_pass(&scene, 3, &settings, Some(&masks));
        let path = simppm::integrators::path::path_pass(&scene, 3, 9, 16);
        for p in (0..n).step_by(2) {
            assert!(
                out.values[p].map(f32::to_bits) == path[p].map(f32::to_bits),
                "{name}, pixel {p}: {:?}, the path tracer's {:?}",
                out.values[p],
                path[p]
            );
        }
        // Every pixel path-traced: the path tracer's pass, no light path.
        let out = vcm_pass(&scene, 3, &settings, Some(&vec![Mask::NONE; n]));
        assert!(out.values == path, "{name}: every pixel path-traced");
        assert_eq!(out.light_vertices, 0);
    }
}

/// The light a pilot pass counts as missed by the path tracer and by
/// connections (from the kinds of each path's vertices) is what their
/// lanes lack against every technique's: per pass, the image's total
/// missed light and the lanes' total gap agree within noise (and
/// merging's bias, at a small radius), on every built-in scene; where
/// the lights can all be hit (area lights, the environment) nothing is
/// missed at all.
#[test]
fn the_light_a_mask_misses_is_its_lanes_gap() {
    let passes = 48u32;
    let mut tested = 0;
    for (name, scene) in built_in_scenes() {
        let scene = small(scene, 24, 18);
        let settings = VcmSettings {
            seed: 5,
            max_depth: 16,
            radius: 0.005 * scene.diagonal(),
            light_paths: scene.camera.pixels(),
            only: None,
        };
        // Per pass and lane (path tracer, connections): the image's
        // total gap to every technique's, and the total missed.
        let (mut gap, mut missed) = (vec![[0.0f64; 2]; 0], vec![[0.0f64; 2]; 0]);
        let mut image = 0.0f64;
        for j in 1..=passes {
            let out = vcm_pass(&scene, j, &settings, None);
            let lanes = out.pilot.expect("a pilot pass reports its lanes");
            let (mut g, mut m) = ([0.0f64; 2], [0.0f64; 2]);
            for s in &lanes {
                for k in 0..2 {
                    g[k] += f64::from(s.lum[3] - s.lum[k]);
                    m[k] += f64::from(s.missed[k]);
                }
                image += f64::from(s.lum[3]);
            }
            gap.push(g);
            missed.push(m);
        }
        let image = image / f64::from(passes);
        if path_traceable(&scene) && scene.delta_lights.is_empty() {
            assert!(
                missed.iter().all(|m| m == &[0.0; 2]),
                "{name}: light missed where every light can be hit"
            );
        }
        for k in 0..2 {
            // The mean and standard error of the per-pass difference.
            let d: Vec<f64> = gap.iter().zip(&missed).map(|(g, m)| g[k] - m[k]).collect();
            let n = f64::from(passes);
            let mean = d.iter().sum::<f64>() / n;
            let se = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
            let total = missed.iter().map(|m| m[k]).sum::<f64>() / n;
            let lane = ["path", "connect"][k];
            eprintln!(
                "{name}, {lane}: missed {total:.4} ({:.2}% of {image:.3}), gap less missed {mean:+.4} ± {se:.4}",
                100.0 * total / image
            );
            assert!(
                mean.abs() <= 4.0 * se + 0.01 * image,
                "{name}, {lane}: the lane's gap to every technique is {mean:+.4} ± {se:.4} beyond what it misses \
                 ({total:.4})"
            );
            tested += usize::from(total > 0.01 * image);
        }
    }
    // The spot-lit scenes make the test: light the path tracer misses.
    assert!(tested >= 2, "only {tested} lanes miss light");
}
