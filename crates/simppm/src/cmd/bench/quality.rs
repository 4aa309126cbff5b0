//! Image quality at equal time (`simppm bench-quality`): per scene, a long
//! path-traced reference (rendered once and cached), then each configuration
//! (photon mapping in its variants, the path tracer) rendered for a time
//! budget, its error against the reference recorded at checkpoints along the
//! way (the render is progressive, so one run gives the whole curve).
//!
//! Only render time counts: the clock stops while an image is compared.

use simppm::error::{Error, Result};
use simppm::film::compare::{compare, ImageError};
use simppm::integrators::ppm::DirectLight;
use simppm::io::image::{read_exr, write_exr};
use simppm::render::{Integrator, RenderSettings, Renderer};
use simppm::scene::Scene;
use std::path::Path;
use std::time::{Duration, Instant};

/// One configuration measured: a name and the settings it renders with.
#[derive(Clone, Debug)]
pub struct Config {
    /// As given on the command line (`ppm`, `path`, `ppm:alpha=0.667`, ...).
    pub name: String,
    /// The render settings (seed and backend included).
    pub settings: RenderSettings,
    /// Multiplies the default initial radius (when no radius is given).
    pub radius_scale: f32,
    /// Photon (light) paths per pass as given; `None`: the integrator's
    /// default for the scene, as the command line's
    /// ([`simppm::render::default_photons`]).
    pub photons: Option<usize>,
}

/// The keys a configuration may set.
const KEYS: &str = "alpha, radius, rscale, direct, lights, boundary, photons, glossy, pilot";

impl Config {
    /// Parses `ppm`, `path`, `hybrid` or `vcm`, optionally followed by `:key=value,...` with
    /// keys `alpha`, `radius` (scene units), `rscale` (times the default
    /// radius), `direct` (`nee` or `photons`), `lights` (light samples per
    /// query), `boundary` (`on` or `off`), `photons` (paths per pass),
    /// `glossy` (the least roughness gathered on, or `off`), `pilot`
    /// (`vcm`'s pilot passes).
    pub fn parse(text: &str) -> Result<Self> {
        let bad = |m: String| Error::Settings(format!("config {text:?}: {m}"));
        let (base, rest) = text.split_once(':').unwrap_or((text, ""));
        let integrator = match base {
            "ppm" => Integrator::Ppm,
            "path" => Integrator::Path,
            "hybrid" => Integrator::Hybrid,
            "vcm" => Integrator::Vcm,
            other => return Err(bad(format!("{other:?} is not ppm, path, hybrid or vcm"))),
        };
        let mut c = Config {
            name: text.to_string(),
            settings: RenderSettings {
                integrator,
                ..RenderSettings::default()
            },
            radius_scale: 1.0,
            photons: None,
        };
        for kv in rest.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| bad(format!("{kv:?} is not key=value")))?;
            let num = || {
                v.parse::<f32>()
                    .map_err(|_| bad(format!("{k}={v:?} is not a number")))
            };
            match k {
                "alpha" => c.settings.alpha = num()?,
                "glossy" => {
                    c.settings.glossy_gather =
                        match v {
                            "off" => None,
                            _ => Some(Some(num()?).filter(|r| (0.0..=1.0).contains(r)).ok_or_else(|| {
                                bad(format!("glossy={v:?}: a roughness from 0 to 1, or off"))
                            })?),
                        }
                }
                "radius" => c.settings.radius = Some(num()?),
                "rscale" => c.radius_scale = num()?,
                "pilot" => {
                    c.settings.pilot_passes = v
                        .parse()
                        .map_err(|_| bad(format!("pilot={v:?} is not a count")))?
                }
                "boundary" => {
                    c.settings.boundary_correction = match v {
                        "on" => true,
                        "off" => false,
                        _ => return Err(bad(format!("boundary={v:?}: on or off"))),
                    }
                }
                "lights" => {
                    c.settings.light_samples = v
                        .parse()
                        .map_err(|_| bad(format!("lights={v:?} is not a count")))?
                }
                "photons" => {
                    c.photons = Some(
                        v.parse()
                            .map_err(|_| bad(format!("photons={v:?} is not a count")))?,
                    )
                }
                "direct" => {
                    c.settings.direct = match v {
                        "nee" => DirectLight::Nee,
                        "photons" => DirectLight::Photons,
                        _ => return Err(bad(format!("direct={v:?}: nee or photons"))),
                    }
                }
                _ => return Err(bad(format!("unknown key {k:?} ({KEYS})"))),
            }
        }
        if !(c.radius_scale > 0.0 && c.radius_scale.is_finite()) {
            return Err(bad("rscale must be positive".into()));
        }
        Ok(c)
    }
}

/// The error of one configuration at one checkpoint.
#[derive(Clone, Debug)]
pub struct Point {
    /// Scene name.
    pub scene: String,
    /// Configuration name.
    pub config: String,
    /// Render time so far (seconds, comparisons excluded).
    pub seconds: f64,
    /// Passes so far.
    pub passes: u32,
    /// The error against the reference.
    pub error: ImageError,
}

/// A scene's reference: the image and its own noise.
#[derive(Clone, Debug)]
pub struct Reference {
    /// The image (mean of two independent halves).
    pub image: Vec<[f32; 3]>,
    /// Passes of the path tracer in it.
    pub passes: u32,
    /// The rel MSE that the reference's own noise adds to every measured
    /// error: a quarter of the rel MSE between its two halves.
    pub noise_floor: f64,
}

fn render_for(scene: &Scene, settings: RenderSettings, budget: Duration) -> Result<Renderer<'_>> {
    let mut r = Renderer::new(scene, settings)?;
    let t = Instant::now();
    while t.elapsed() < budget {
        r.render_pass()?;
    }
    Ok(r)
}

/// The reference of `scene` (named `name`): two path-traced halves of
/// `seconds / 2` each with their own seeds, averaged; read from `cache` when
/// a reference of the same scene, size, depth and length is there, else
/// rendered and written there (EXR plus a small text file of its passes and
/// noise floor).
pub fn reference(scene: &Scene, name: &str, cache: &Path, seconds: f64, max_depth: u32) -> Result<Reference> {
    let cam = &scene.camera;
    let key = format!(
        "{name}-{:016x}-{}x{}-d{max_depth}-{}s",
        scene.content_hash, cam.width, cam.height, seconds as u64
    );
    let exr = cache.join(format!("{key}.exr"));
    let meta = cache.join(format!("{key}.txt"));
    if let (Ok((w, h, image)), Ok(text)) = (read_exr(&exr), std::fs::read_to_string(&meta)) {
        let mut fields = text.split_whitespace();
        let passes = fields.next().and_then(|v| v.parse().ok());
        let floor = fields.next().and_then(|v| v.parse().ok());
        if let (Some(passes), Some(noise_floor), true) = (passes, floor, (w, h) == (cam.width, cam.height)) {
            return Ok(Reference {
                image,
                passes,
                noise_floor,
            });
        }
    }
    std::fs::create_dir_all(cache).map_err(|e| Error::io(cache, e))?;
    let half = Duration::from_secs_f64(seconds / 2.0);
    let mut halves = Vec::new();
    for seed in [0x7e7e_0001u32, 0x7e7e_0002] {
        let settings = RenderSettings {
            integrator: Integrator::Path,
            seed,
            max_depth,
            ..RenderSettings::default()
        };
        let r = render_for(scene, settings, half)?;
        halves.push((r.film().image(), r.film().passes()));
    }
    let (a, pa) = &halves[0];
    let (b, pb) = &halves[1];
    // Weighted by passes, so the mean is the estimate of all passes.
    let (wa, wb) = (*pa as f32, *pb as f32);
    let image: Vec<[f32; 3]> = a
        .iter()
        .zip(b)
        .map(|(x, y)| [0, 1, 2].map(|c| (x[c] * wa + y[c] * wb) / (wa + wb)))
        .collect();
    let noise_floor = compare(a, b).rel_mse / 4.0;
    let passes = pa + pb;
    write_exr(&exr, cam.width, cam.height, &image)?;
    let tmp = cache.join(format!(".{key}.txt.tmp"));
    std::fs::write(&tmp, format!("{passes} {noise_floor:e}\n")).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, &meta).map_err(|e| Error::io(&meta, e))?;
    Ok(Reference {
        image,
        passes,
        noise_floor,
    })
}

/// Renders `config` on `scene` until the last checkpoint (seconds of render
/// time), comparing the image with the reference at each checkpoint passed.
pub fn curve(
    scene: &Scene,
    scene_name: &str,
    config: &Config,
    reference: &[[f32; 3]],
    checkpoints: &[f64],
    mut progress: impl FnMut(&Point),
) -> Result<Vec<Point>> {
    let mut settings = config.settings.clone();
    settings.photons = config
        .photons
        .unwrap_or_else(|| simppm::render::default_photons(settings.integrator, scene));
    if settings.radius.is_none() && config.radius_scale != 1.0 {
        let r0 = if settings.integrator == simppm::Integrator::Vcm {
            simppm::integrators::vcm::default_radius(scene)
        } else {
            simppm::integrators::ppm::default_radius(scene, settings.photons)
        };
        settings.radius = Some(r0 * config.radius_scale);
    }
    let mut r = Renderer::new(scene, settings)?;
    let mut elapsed = Duration::ZERO;
    let mut points = Vec::new();
    for &t in checkpoints {
        let budget = Duration::from_secs_f64(t);
        while elapsed < budget {
            let start = Instant::now();
            r.render_pass()?;
            elapsed += start.elapsed();
        }
        let p = Point {
            scene: scene_name.to_string(),
            config: config.name.clone(),
            seconds: elapsed.as_secs_f64(),
            passes: r.film().passes(),
            error: compare(&r.film().image(), reference),
        };
        progress(&p);
        points.push(p);
    }
    Ok(points)
}

/// A Markdown table: one row per scene and checkpoint (the n-th checkpoint
/// of every configuration side by side; its time is the first
/// configuration's), one column per configuration (rel MSE), the ratio of
/// the first to the last once the reference's noise floor is taken off
/// both, and that floor.
pub fn markdown(points: &[Point], floors: &[(String, f64)]) -> String {
    let mut configs: Vec<&str> = Vec::new();
    for p in points {
        if !configs.contains(&p.config.as_str()) {
            configs.push(&p.config);
        }
    }
    let mut s = String::from("| scene | seconds |");
    for c in &configs {
        s += &format!(" {c} |");
    }
    if configs.len() >= 2 {
        s += &format!(
            " {} / {}, noise floor removed |",
            configs[0],
            configs[configs.len() - 1]
        );
    }
    s += " reference noise |\n|---|---|";
    for _ in 0..configs.len() + usize::from(configs.len() >= 2) + 1 {
        s += "---|";
    }
    s += "\n";
    let scenes: Vec<&str> = {
        let mut v: Vec<&str> = Vec::new();
        for p in points {
            if !v.contains(&p.scene.as_str()) {
                v.push(&p.scene);
            }
        }
        v
    };
    for scene in scenes {
        let rows = points
            .iter()
            .filter(|p| p.scene == scene && p.config == configs[0])
            .count();
        for i in 0..rows {
            let at = |c: &str| points.iter().filter(|p| p.scene == scene && p.config == c).nth(i);
            let t = at(configs[0]).map_or(0.0, |p| p.seconds);
            s += &format!("| {scene} | {t:.0} |");
            let mut first = None;
            let mut last = None;
            for c in &configs {
                match at(c) {
                    Some(p) => {
                        s += &format!(" {:.3e} |", p.error.rel_mse);
                        first = first.or(Some(p.error.rel_mse));
                        last = Some(p.error.rel_mse);
                    }
                    None => s += " – |",
                }
            }
            let floor = floors.iter().find(|f| f.0 == scene).map_or(f64::NAN, |f| f.1);
            if configs.len() >= 2 {
                // The reference's own noise adds its floor to every error
                // (independent noise); the ratio of what is left.
                match (first, last) {
                    (Some(a), Some(b)) if b > floor && a > floor => {
                        s += &format!(" {:.2}× |", (a - floor) / (b - floor))
                    }
                    _ => s += " – |",
                }
            }
            s += &format!(" {floor:.1e} |\n");
        }
    }
    s
}

/// A log-log plot of rel MSE against render time, one line per
/// configuration, one panel per scene, as SVG.
pub fn svg_plot(points: &[Point]) -> Result<String> {
    use plotters::prelude::*;
    let mut scenes: Vec<&str> = Vec::new();
    let mut configs: Vec<&str> = Vec::new();
    for p in points {
        if !scenes.contains(&p.scene.as_str()) {
            scenes.push(&p.scene);
        }
        if !configs.contains(&p.config.as_str()) {
            configs.push(&p.config);
        }
    }
    if points.is_empty() {
        return Err(Error::Settings("no quality results to plot".into()));
    }
    let mut svg = String::new();
    {
        let plot_error = |e: &dyn std::fmt::Display| Error::Settings(format!("plot: {e}"));
        let root = SVGBackend::with_string(&mut svg, (420 * scenes.len() as u32, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(&e))?;
        let panels = root.split_evenly((1, scenes.len()));
        for (panel, scene) in panels.iter().zip(&scenes) {
            let mine: Vec<&Point> = points.iter().filter(|p| p.scene == *scene).collect();
            let (x0, x1) = mine.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
                (a.min(p.seconds), b.max(p.seconds))
            });
            let (y0, y1) = mine.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
                (a.min(p.error.rel_mse), b.max(p.error.rel_mse))
            });
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{scene}: rel MSE vs render time"), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d(
                    (x0 * 0.8..x1 * 1.25).log_scale(),
                    (y0 * 0.7..y1 * 1.4).log_scale(),
                )
                .map_err(|e| plot_error(&e))?;
            chart
                .configure_mesh()
                .x_desc("seconds (2 cores)")
                .y_desc("rel MSE")
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()
                .map_err(|e| plot_error(&e))?;
            for (i, config) in configs.iter().enumerate() {
                let line: Vec<(f64, f64)> = mine
                    .iter()
                    .filter(|p| p.config == *config)
                    .map(|p| (p.seconds, p.error.rel_mse))
                    .collect();
                if line.is_empty() {
                    continue;
                }
                let colour = Palette99::pick(i).to_rgba();
                chart
                    .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
                    .map_err(|e| plot_error(&e))?
                    .label(config.to_string())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(line.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                    .map_err(|e| plot_error(&e))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| plot_error(&e))?;
        }
        root.present().map_err(|e| plot_error(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_sets_the_pilot_passes_and_refuses_a_bad_count() {
        let c = Config::parse("vcm:pilot=3,photons=5000").expect("a valid config");
        assert_eq!(c.settings.integrator, Integrator::Vcm);
        assert_eq!(c.settings.pilot_passes, 3);
        assert_eq!(c.photons, Some(5000));
        let default = Config::parse("vcm").expect("a valid config");
        assert_eq!(
            default.settings.pilot_passes,
            simppm::render::DEFAULT_PILOT_PASSES
        );
        let bad = Config::parse("vcm:pilot=-1")
            .expect_err("not a count")
            .to_string();
        assert!(bad.contains("pilot=\"-1\" is not a count"), "{bad}");
        let unknown = Config::parse("vcm:pilots=2")
            .expect_err("no such key")
            .to_string();
        assert!(unknown.contains("pilot)"), "{unknown}");
    }
}
