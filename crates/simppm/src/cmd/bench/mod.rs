//! The benchmark commands (`bench-quality`, `bench-search` and its
//! per-measurement child `bench-search-one`), built with the `bench`
//! feature: they bring the peers (and `kiddo`) and the plots (`plotters`),
//! which the renderer does not need.

mod quality;
mod search;

use super::bench_args::{BenchQualityArgs, BenchSearchArgs, BenchSearchOneArgs};
use anyhow::{bail, Context, Result};
use simppm::{RenderSettings, Renderer, Scene};
use std::path::Path;

pub(crate) fn bench_quality(args: BenchQualityArgs) -> Result<()> {
    use quality::{curve, markdown, reference, svg_plot, Config};
    crate::cmd::scene_args::start_threads(args.threads)?;
    let configs = args
        .configs
        .iter()
        .map(|c| Config::parse(c))
        .collect::<simppm::Result<Vec<_>>>()?;
    let mut times = args.times.clone();
    if times.is_empty() || times.iter().any(|t| !(*t > 0.0 && t.is_finite())) {
        bail!("--times must be positive seconds");
    }
    times.sort_by(f64::total_cmp);
    if !(args.reference_time > 0.0 && args.reference_time.is_finite()) {
        bail!("--reference-time must be positive seconds");
    }
    // Built-in scenes by name, others by their file (named by its stem).
    let scenes = args
        .scenes
        .iter()
        .map(|n| {
            if simppm::scene::BUILTIN_SCENES.contains(&n.as_str()) {
                Scene::builtin(n).map(|s| (n.clone(), s))
            } else {
                let path = Path::new(n);
                let stem = path
                    .file_stem()
                    .map_or_else(|| n.clone(), |s| s.to_string_lossy().into_owned());
                Scene::load(path).map(|s| (stem, s))
            }
        })
        .collect::<simppm::Result<Vec<_>>>()?;
    let mut points = Vec::new();
    let mut floors = Vec::new();
    for (name, scene) in &scenes {
        eprintln!(
            "{name}: reference ({} s of path tracing, cached in {})",
            args.reference_time,
            args.cache.display()
        );
        let depth = configs.first().map_or(16, |c| c.settings.max_depth);
        let r = reference(scene, name, &args.cache, args.reference_time, depth)?;
        eprintln!(
            "{name}: reference of {} passes, noise floor {:.2e}",
            r.passes, r.noise_floor
        );
        floors.push((name.clone(), r.noise_floor));
        for c in &configs {
            let got = curve(scene, name, c, &r.image, &times, |p| {
                eprintln!(
                    "{name} {}: {:.1} s, {} passes, rel MSE {:.3e}, worst 1% hold {:.0}%, luminance {:.4}",
                    p.config,
                    p.seconds,
                    p.passes,
                    p.error.rel_mse,
                    100.0 * p.error.worst_percent_share,
                    p.error.luminance_ratio
                )
            })?;
            points.extend(got);
        }
    }
    if args.json {
        let rows: Vec<_> = points
            .iter()
            .map(|p| {
                serde_json::json!({
                    "scene": p.scene, "config": p.config, "seconds": p.seconds, "passes": p.passes,
                    "rel_mse": p.error.rel_mse, "rmse": p.error.rmse,
                    "luminance_ratio": p.error.luminance_ratio,
                    "worst_percent_share": p.error.worst_percent_share,
                })
            })
            .collect();
        say!(
            "{}",
            serde_json::json!({ "threads": rayon::current_num_threads(), "results": rows })
        );
    } else {
        print!("{}", markdown(&points, &floors));
    }
    if let Some(path) = &args.table {
        simppm::io::output::write_atomically(path, markdown(&points, &floors).as_bytes())?;
    }
    if let Some(path) = &args.plot {
        simppm::io::output::write_atomically(path, svg_plot(&points)?.as_bytes())?;
    }
    Ok(())
}

pub(crate) fn bench_search(args: BenchSearchArgs) -> Result<()> {
    use search::{Case, Method};
    let methods = args
        .methods
        .iter()
        .map(|m| {
            Method::parse(m).with_context(|| {
                let all: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("--methods: unknown method {m:?} (there are: {})", all.join(", "))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if args.reps == 0 {
        bail!("--reps must be at least 1");
    }
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    if let Some(bad) = args.photon_scale.iter().find(|s| !(**s > 0.0 && s.is_finite())) {
        bail!("--photon-scale {bad}: scales must be positive");
    }
    let threads = if args.threads.is_empty() {
        vec![rayon::current_num_threads()]
    } else {
        args.threads.clone()
    };
    if threads.contains(&0) {
        bail!("--threads must be at least 1");
    }
    let device = if methods.contains(&Method::Vulkan) {
        let ctx = simppm_vulkan::Context::new(&simppm_vulkan::ContextOptions::default())
            .context("--methods vulkan needs a Vulkan device")?;
        Some(ctx.info().name.clone())
    } else {
        None
    };
    let mut cases = Vec::new();
    for &photons in &args.synthetic_photons {
        if !(1.0..=1e9).contains(&photons) {
            bail!("--synthetic-photons {photons}: between 1 and 1e9");
        }
        for &queries in &args.synthetic_queries {
            if queries == 0 || queries > 1 << 26 {
                bail!("--synthetic-queries {queries}: between 1 and 2^26");
            }
            cases.push(search::synthetic(photons as usize, queries, 1));
        }
    }
    for name in args.scenes.iter().filter(|n| !n.is_empty()) {
        let scene = if simppm::scene::BUILTIN_SCENES.contains(&name.as_str()) {
            Scene::builtin(name)?
        } else {
            Scene::load(Path::new(name))?
        };
        for &scale in &args.photon_scale {
            let photons = ((args.photons as f64) * scale).round().max(1.0) as usize;
            let settings = RenderSettings {
                photons,
                ..RenderSettings::default()
            };
            let renderer = Renderer::new(&scene, settings)?;
            let dump = renderer.pass_inputs(args.pass);
            cases.push(Case {
                scene: name.clone(),
                queries: dump.queries,
                photons: dump.photons,
                radius: dump.radius,
            });
        }
    }
    for path in &args.dumps {
        let dump = simppm_search::dump::PassDump::read(path)
            .with_context(|| format!("{}: cannot read the pass dump", path.display()))?;
        cases.push(Case {
            scene: path.display().to_string(),
            queries: dump.queries,
            photons: dump.photons,
            radius: dump.radius,
        });
    }
    if let Some(bad) = args.radius_spread.iter().find(|s| !(**s >= 1.0 && s.is_finite())) {
        bail!("--radius-spread {bad}: spreads must be at least 1");
    }
    let cases: Vec<Case> = cases
        .iter()
        .flat_map(|c| {
            args.radius_spread
                .iter()
                .map(|&s| search::spread_radii(c, s as f32))
        })
        .collect();
    let scratch = tempfile::tempdir().context("cannot create a scratch directory for the cases")?;
    if !args.json {
        if let Some(d) = &device {
            eprintln!("vulkan device: {d}");
        }
        print!("{}", search::markdown(&[]));
    }
    let mut rows = Vec::new();
    for (ci, case) in cases.iter().enumerate() {
        let dump_path = scratch.path().join(format!("case{ci}.dump"));
        simppm_search::dump::PassDump {
            pass: 1,
            radius: case.radius,
            queries: case.queries.clone(),
            photons: case.photons.clone(),
        }
        .write(&dump_path)?;
        let mut reference: Option<u64> = None;
        let mut digest_of: Option<(u64, String)> = None;
        for &t in &threads {
            // Per method, its measurement in each round (the methods take
            // turns within a round).
            let mut measured: Vec<(Method, Vec<search::Measurement>)> = Vec::new();
            for m in (0..args.rounds).flat_map(|_| methods.iter().copied()) {
                // The Vulkan search runs on the device and the CPU breadth-first
                // search on one thread (it is the kernels' reference, not a fast
                // path): measure them once, at the most threads.
                if matches!(m, Method::Vulkan | Method::BfsCpu) && Some(&t) != threads.iter().max() {
                    continue;
                }
                if m == Method::BruteForce && case.queries.len() as f64 * case.photons.len() as f64 > 2e10 {
                    eprintln!(
                        "brute-force skipped on {} ({} x {} pairs)",
                        case.scene,
                        case.queries.len(),
                        case.photons.len()
                    );
                    continue;
                }
                let exe = std::env::current_exe().context("cannot find the simppm executable")?;
                let mut child = std::process::Command::new(exe);
                child
                    .arg("bench-search-one")
                    .arg("--dump")
                    .arg(&dump_path)
                    .args(["--scene-name", &case.scene, "--method", m.name()])
                    .args(["--threads", &t.to_string(), "--reps", &args.reps.to_string()])
                    .stderr(std::process::Stdio::inherit());
                if args.profile {
                    child.arg("--profile");
                }
                let output = child.output().context("cannot run a measurement process")?;
                if !output.status.success() {
                    let code = output.status.code();
                    if m == Method::Vulkan && code == Some(3) {
                        continue; // too large for the device: said on stderr
                    }
                    bail!(
                        "{} on {}: the measurement failed ({code:?})",
                        m.name(),
                        case.scene
                    );
                }
                let row: search::Measurement = serde_json::from_slice(&output.stdout)
                    .with_context(|| format!("{} on {}: unreadable measurement", m.name(), case.scene))?;
                match reference {
                    None => reference = Some(row.pairs_in_range),
                    Some(p) if p != row.pairs_in_range => bail!(
                        "{} on {}: {} pairs in range, but the first method found {p}",
                        row.method,
                        case.scene,
                        row.pairs_in_range
                    ),
                    Some(_) => {}
                }
                // The simultaneous searches agree bit for bit.
                match (&digest_of, row.radiance_digest) {
                    (None, Some(d)) => digest_of = Some((d, row.method.clone())),
                    (Some((d, first)), Some(e)) if *d != e => bail!(
                        "{} on {}: radiance differs from {first}'s (bit for bit)",
                        row.method,
                        case.scene
                    ),
                    _ => {}
                }
                match measured.iter_mut().find(|(k, _)| *k == m) {
                    Some((_, runs)) => runs.push(row),
                    None => measured.push((m, vec![row])),
                }
            }
            for (_, runs) in measured {
                let row = search::Measurement::of_rounds(&runs);
                if !args.json {
                    let line = search::markdown(std::slice::from_ref(&row));
                    print!(
                        "{}",
                        line.lines().skip(2).map(|l| format!("{l}\n")).collect::<String>()
                    );
                }
                rows.push(row);
            }
        }
    }
    if args.json {
        say!("{}", serde_json::json!({ "cases": rows }));
    }
    if let Some(path) = &args.table {
        simppm::io::output::write_atomically(path, search::markdown(&rows).as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    if let Some(path) = &args.plot {
        let queries = args.synthetic_queries.first().copied().unwrap_or(65536);
        let svg = search::svg_plot(&rows, "synthetic-box", queries)?;
        simppm::io::output::write_atomically(path, svg.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

pub(crate) fn bench_search_one(args: BenchSearchOneArgs) -> Result<()> {
    use search::{measure, Case, Method};
    let method = Method::parse(&args.method).with_context(|| format!("unknown method {:?}", args.method))?;
    let dump = simppm_search::dump::PassDump::read(&args.dump)?;
    let case = Case {
        scene: args.scene_name,
        queries: dump.queries,
        photons: dump.photons,
        radius: dump.radius,
    };
    let mut vulkan = if method == Method::Vulkan {
        let ctx = simppm_vulkan::Context::new(&simppm_vulkan::ContextOptions::default())?;
        let mut v = simppm_vulkan::VulkanSearch::new(ctx)?;
        v.set_profiling(args.profile);
        Some(v)
    } else {
        None
    };
    let row = match measure(&case, method, args.threads, args.reps, vulkan.as_mut()) {
        Ok(row) => row,
        Err(simppm::Error::Vulkan(why)) if why.contains("exceeds the device") => {
            eprintln!(
                "vulkan skipped on {} with {} photons: {why}",
                case.scene,
                case.photons.len()
            );
            std::process::exit(3);
        }
        Err(e) => return Err(e.into()),
    };
    if args.profile {
        if let Some(v) = vulkan.as_mut() {
            eprintln!(
                "vulkan profile ({} submissions over {} searches; kernels: GPU timestamps):",
                v.submissions(),
                args.reps + 1
            );
            for (name, time, calls) in v.take_profile() {
                eprintln!("  {name:24} {:9.1} ms {calls:7} calls", time.as_secs_f64() * 1e3);
            }
        }
    }
    say!("{}", serde_json::to_string(&row)?);
    Ok(())
}
