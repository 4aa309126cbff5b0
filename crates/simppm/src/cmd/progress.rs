//! What `simppm render` prints as it goes: the progress bar (or plain
//! lines), per-pass statistics and the lights' shares of the photons.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use simppm::{PassReport, Scene};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

pub(crate) fn stats_line(r: &PassReport) -> String {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    match &r.search_stats {
        None => format!("pass {}: {:.1} ms", r.pass, ms(r.camera)),
        Some(s) => format!(
            "pass {}: r={:.5} queries={}{} photons={}{} | camera {:.1} ms, photons {:.1} ms, search {:.1} ms ({}) | \
             pairs tested {} in range {} ({:.2} per hit), nodes {}, leaves {}, depth {}, replication {:.2}",
            r.pass,
            r.radius,
            r.queries,
            glossy_part(r.glossy_queries),
            r.photons,
            glossy_part(r.glossy_photons),
            ms(r.camera),
            ms(r.photon_tracing),
            ms(r.search),
            match r.search_form {
                Some(simppm::SearchForm::Vulkan) => "vulkan",
                _ => "cpu",
            },
            s.pairs_tested,
            s.pairs_in_range,
            s.tests_per_hit(),
            s.nodes,
            s.leaves,
            s.max_depth,
            s.replication()
        ),
    }
}

/// A progress bar on a terminal, plain lines (at most one a second) elsewhere.
pub(crate) struct Progress {
    bar: Option<ProgressBar>,
    passes: Option<u32>,
    budget: Option<Duration>,
    last_line: std::cell::Cell<Option<Instant>>,
}

impl Progress {
    pub(crate) fn new(passes: Option<u32>, budget: Option<Duration>) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let len = passes.map_or(budget.map_or(0, |b| b.as_secs()), u64::from);
            let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            let template = if passes.is_some() {
                "{bar:30} pass {pos}/{len} {msg} [{elapsed_precise}, ETA {eta}]"
            } else {
                "{bar:30} {msg} [{elapsed_precise} of the time budget]"
            };
            bar.set_style(
                ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            passes,
            budget,
            last_line: std::cell::Cell::new(None),
        }
    }

    pub(crate) fn println(&self, line: &str) {
        match &self.bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// A line printer for other threads (above the bar, on a terminal).
    pub(crate) fn printer(&self) -> impl Fn(&str) + Send + 'static {
        let bar = self.bar.clone();
        move |line: &str| match &bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    pub(crate) fn update(&self, pass: u32, photon_paths: usize, elapsed: Duration) {
        let rate = photon_paths as f64 / elapsed.as_secs_f64().max(1e-9);
        let msg = if photon_paths > 0 {
            format!("{:.2} M photons/s", rate / 1e6)
        } else {
            format!(
                "{:.1} passes/s",
                f64::from(pass) / elapsed.as_secs_f64().max(1e-9)
            )
        };
        if let Some(b) = &self.bar {
            if self.passes.is_some() {
                b.set_position(u64::from(pass));
            } else {
                b.set_position(elapsed.as_secs());
            }
            b.set_message(format!("pass {pass}, {msg}"));
            return;
        }
        let due = self
            .last_line
            .get()
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        let last = self.passes == Some(pass);
        if due || last {
            self.last_line.set(Some(Instant::now()));
            let total = match (self.passes, self.budget) {
                (Some(p), _) => {
                    let eta = elapsed.as_secs_f64() / f64::from(pass) * f64::from(p.saturating_sub(pass));
                    format!("pass {pass}/{p}, ETA {eta:.0} s")
                }
                (None, Some(b)) => format!("pass {pass}, budget {:.0} s", b.as_secs_f64()),
                (None, None) => format!("pass {pass}"),
            };
            eprintln!("{total}, {msg}, elapsed {:.1} s", elapsed.as_secs_f64());
        }
    }

    pub(crate) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// How the photons (and light samples) are split among the lights: by
/// emitted power, the emissive triangles together and each other light.
pub(crate) fn light_shares(scene: &Scene) -> String {
    let d = &scene.light_distribution;
    let n = scene.lights.len();
    let mut parts = Vec::new();
    if n > 0 {
        let share: f64 = (0..n).map(|i| d.pdf(i)).sum();
        parts.push(format!("{n} emissive triangle(s) {:.1}%", 100.0 * share));
    }
    for (k, light) in scene.delta_lights.iter().enumerate() {
        let kind = match light {
            simppm::lights::delta::DeltaLight::Point { .. } => "point",
            simppm::lights::delta::DeltaLight::Spot { .. } => "spot",
            simppm::lights::delta::DeltaLight::Directional { .. } => "directional",
        };
        parts.push(format!("light {} ({kind}) {:.1}%", k + 1, 100.0 * d.pdf(n + k)));
    }
    if scene.environment.is_some() {
        let k = n + scene.delta_lights.len();
        parts.push(format!("environment {:.1}%", 100.0 * d.pdf(k)));
    }
    format!("photons and light samples by power: {}", parts.join(", "))
}

/// ` (glossy N)` when some of a pass's queries or photons are on glossy
/// surfaces, else nothing.
fn glossy_part(n: usize) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" (glossy {n})")
    }
}
