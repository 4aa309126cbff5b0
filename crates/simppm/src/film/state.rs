//! Render states: the exact per-pixel sums of a range of passes with the
//! settings and scene that produced them, so a render can be resumed after a
//! crash or split across machines and merged, bit for bit.
//!
//! Format (little-endian): magic `SPPMSTAT`, version u32 = 1, fingerprint
//! length u32 and its UTF-8 text (`key=value` lines), width u32, height u32,
//! first pass u32, passes u32, target last pass u32 (0: none), then
//! width·height·3 i128 sums (2^-64 units, see [`crate::film`]), then an
//! FNV-1a 64 checksum of everything before it.

use crate::error::{Error, Result};
use crate::film::Film;
use crate::render::{Integrator, Renderer};
use crate::scene::digest::{fnv1a, FNV_OFFSET};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"SPPMSTAT";
const VERSION: u32 = 1;

/// The settings and scene a film depends on, as ordered `key=value` pairs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fingerprint(pub Vec<(String, String)>);

impl Fingerprint {
    /// The fingerprint of a renderer's settings and scene.
    pub fn of(renderer: &Renderer<'_>) -> Self {
        let s = renderer.settings();
        let scene = renderer.scene();
        let cam = &scene.camera;
        let mut pairs = vec![
            ("scene", format!("{:016x}", scene.content_hash)),
            ("resolution", format!("{}x{}", cam.width, cam.height)),
            ("integrator", s.integrator.name().to_string()),
            ("seed", s.seed.to_string()),
            ("max_depth", s.max_depth.to_string()),
        ];
        if s.integrator.uses_photons() {
            pairs.push(("photons", s.photons.to_string()));
            // Bit patterns: the radius schedule must match exactly.
            pairs.push((
                "radius",
                format!(
                    "{} ({:08x})",
                    renderer.initial_radius(),
                    renderer.initial_radius().to_bits()
                ),
            ));
            pairs.push(("alpha", format!("{} ({:08x})", s.alpha, s.alpha.to_bits())));
            pairs.extend((s.integrator == Integrator::Ppm).then(|| {
                (
                    "direct",
                    match s.direct {
                        crate::integrators::ppm::DirectLight::Nee => "nee".to_string(),
                        crate::integrators::ppm::DirectLight::Photons => "photons".to_string(),
                    },
                )
            }));
            pairs.push(("boundary_correction", s.boundary_correction.to_string()));
            // Absent (as in states written before it existed): paths
            // continue through every glossy surface.
            if let Some(r) = s.glossy_gather {
                pairs.push(("glossy_gather", format!("{r} ({:08x})", r.to_bits())));
                // The one mode left (states written with the removed
                // `all` still differ here).
                pairs.push(("glossy_mode", "caustics".to_string()));
            }
            if s.integrator == Integrator::Vcm {
                pairs.push(("pilot_passes", s.pilot_passes.to_string()));
            }
            if s.integrator == Integrator::Ppm && s.direct == crate::integrators::ppm::DirectLight::Nee {
                pairs.push(("light_samples", s.light_samples.to_string()));
            }
        }
        Self(pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
    }

    fn to_text(&self) -> String {
        self.0.iter().map(|(k, v)| format!("{k}={v}\n")).collect()
    }

    fn from_text(text: &str) -> Self {
        Self(
            text.lines()
                .filter_map(|l| l.split_once('='))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        )
    }

    /// What differs between `self` (a state's) and `other` (this render's),
    /// one `key: state has X, this render Y` item per difference.
    pub fn differences(&self, other: &Fingerprint) -> Vec<String> {
        let get = |f: &Fingerprint, k: &str| f.0.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
        let mut keys: Vec<&str> = self.0.iter().map(|(k, _)| k.as_str()).collect();
        for (k, _) in &other.0 {
            if !keys.contains(&k.as_str()) {
                keys.push(k);
            }
        }
        keys.into_iter()
            .filter_map(|k| {
                let (a, b) = (get(self, k), get(other, k));
                (a != b).then(|| {
                    let show = |v: Option<String>| v.unwrap_or_else(|| "(none)".into());
                    if k == "scene" {
                        format!(
                            "scene: the scene files differ (content hash {} vs {})",
                            show(a),
                            show(b)
                        )
                    } else {
                        format!("{k}: state has {}, this render {}", show(a), show(b))
                    }
                })
            })
            .collect()
    }
}

/// A render state.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderState {
    /// What produced it.
    pub fingerprint: Fingerprint,
    /// The sums.
    pub film: Film,
    /// The last pass the render was asked for, if a count was given.
    pub target_last_pass: Option<u32>,
}

/// The default state path beside an image: `render.exr` → `render.state`.
pub fn state_path(image: &Path) -> PathBuf {
    image.with_extension("state")
}

impl RenderState {
    /// Serialises the state.
    pub fn to_bytes(&self) -> Vec<u8> {
        let text = self.fingerprint.to_text();
        let f = &self.film;
        let mut b = Vec::with_capacity(64 + text.len() + f.sums().len() * 48);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(text.len() as u32).to_le_bytes());
        b.extend_from_slice(text.as_bytes());
        for v in [
            f.width,
            f.height,
            f.first_pass(),
            f.passes(),
            self.target_last_pass.unwrap_or(0),
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for px in f.sums() {
            for c in px {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        let check = fnv1a(FNV_OFFSET, &b);
        b.extend_from_slice(&check.to_le_bytes());
        b
    }

    /// Parses a state; `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self> {
        let bad = |message: &str| Error::State {
            path: path.to_owned(),
            message: message.to_string(),
        };
        if bytes.len() < 8 + 4 + 4 + 20 + 8 || &bytes[..8] != MAGIC {
            return Err(bad("not a simppm render state (no SPPMSTAT header)"));
        }
        let (body, check) = bytes.split_at(bytes.len() - 8);
        let check = u64::from_le_bytes(check.try_into().map_err(|_| bad("truncated"))?);
        if fnv1a(FNV_OFFSET, body) != check {
            return Err(bad("checksum mismatch: the file is truncated or corrupt"));
        }
        let mut at = 8;
        let word = |at: &mut usize| -> Result<u32> {
            let w = body.get(*at..*at + 4).ok_or_else(|| bad("truncated"))?;
            *at += 4;
            Ok(u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        };
        let version = word(&mut at)?;
        if version != VERSION {
            return Err(bad(&format!(
                "state format version {version}, this simppm reads {VERSION}"
            )));
        }
        let len = word(&mut at)? as usize;
        let text = body.get(at..at + len).ok_or_else(|| bad("truncated"))?;
        let text = std::str::from_utf8(text).map_err(|_| bad("fingerprint is not UTF-8"))?;
        at += len;
        let fingerprint = Fingerprint::from_text(text);
        let (width, height, first, passes, target) = (
            word(&mut at)?,
            word(&mut at)?,
            word(&mut at)?,
            word(&mut at)?,
            word(&mut at)?,
        );
        // Pass numbers within 1..=MAX_PASS, the target at or past the last
        // pass done (a hand-edited or corrupted range would wrap or merge
        // into a wrong image).
        let max = crate::film::MAX_PASS;
        let next = first.checked_add(passes).filter(|&n| first >= 1 && n <= max + 1);
        let Some(next) = next else {
            return Err(bad(&format!(
                "its pass range ({passes} passes from pass {first}) is not within passes 1..{max}"
            )));
        };
        if target != 0 && (target > max || target + 1 < next || target < first) {
            return Err(bad(&format!(
                "its target pass {target} does not fit its passes {first}..{}",
                next - 1
            )));
        }
        let pixels = width as usize * height as usize;
        if body.len() != at + pixels * 48 {
            return Err(bad(&format!(
                "{width}x{height} pixels need {} bytes of sums",
                pixels * 48
            )));
        }
        let sums = body[at..]
            .chunks_exact(48)
            .map(|px| {
                let c = |k: usize| i128::from_le_bytes(px[16 * k..16 * k + 16].try_into().unwrap_or([0; 16]));
                [c(0), c(1), c(2)]
            })
            .collect::<Vec<_>>();
        check_sums(&sums, width, passes).map_err(|m| bad(&m))?;
        Ok(Self {
            fingerprint,
            film: Film::from_parts(width, height, first, passes, sums)?,
            target_last_pass: (target > 0).then_some(target),
        })
    }

    /// Reads a state file.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = crate::io::input::read_file(path, "render state", crate::io::input::MAX_STATE_BYTES)?;
        Self::from_bytes(&bytes, path)
    }

    /// Writes the state atomically (temporary file, fsync, rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::output::write_atomically(path, &self.to_bytes())
    }
}

/// The most one pass adds to a pixel channel's sum (a value at the film's
/// clamp), as the film itself computes it.
fn max_pass_sum() -> i128 {
    let mut film = Film::new(1, 1, 1);
    film.add_pass(&[[f32::MAX; 3]]);
    film.sums()[0][0]
}

/// Whether `sums` can come from `passes` passes: each pass adds between 0
/// and [`max_pass_sum`] to each channel (saturating), so a state of no
/// passes holds only zeros (a crafted or corrupted one would add its light
/// to the resumed render's: twice the image).
fn check_sums(sums: &[[i128; 3]], width: u32, passes: u32) -> std::result::Result<(), String> {
    let per_pass = max_pass_sum();
    let most = per_pass.saturating_mul(i128::from(passes));
    let Some(i) = sums.iter().position(|px| px.iter().any(|&c| c < 0 || c > most)) else {
        return Ok(());
    };
    let w = width.max(1) as usize;
    let (x, y) = (i % w, i / w);
    Err(if passes == 0 {
        format!("it holds no passes, yet its pixel at x {x} y {y} holds light: the sums are corrupt")
    } else {
        format!(
            "its pixel at x {x} y {y} holds sums {:?} that {passes} pass(es) cannot give (each adds 0 to {per_pass}): \
             the sums are corrupt",
            sums[i]
        )
    })
}

/// Sums the states of disjoint, contiguous pass ranges into one. Mismatched
/// settings, overlapping ranges and gaps are errors naming the files.
pub fn merge(states: &[(PathBuf, RenderState)]) -> Result<RenderState> {
    let Some((first_path, first)) = states.first() else {
        return Err(Error::Settings("merge needs at least one state".into()));
    };
    for (path, s) in &states[1..] {
        let diff = first.fingerprint.differences(&s.fingerprint);
        if !diff.is_empty() {
            return Err(Error::Settings(format!(
                "{} and {} come from different renders: {}",
                first_path.display(),
                path.display(),
                diff.join("; ").replace("this render", "the other")
            )));
        }
    }
    let mut order: Vec<&(PathBuf, RenderState)> = states.iter().collect();
    order.sort_by_key(|(_, s)| s.film.first_pass());
    let range = |s: &RenderState| (s.film.first_pass(), s.film.next_pass() - 1);
    let (p0, s0) = order[0];
    if s0.film.first_pass() != 1 {
        return Err(Error::Settings(format!(
            "passes 1..{} are missing (the earliest state, {}, starts at pass {})",
            s0.film.first_pass() - 1,
            p0.display(),
            s0.film.first_pass()
        )));
    }
    let mut film = s0.film.clone();
    let mut last_path = p0;
    for (path, s) in &order[1..] {
        let (a, b) = range(s);
        let next = film.next_pass();
        if a < next {
            return Err(Error::Settings(format!(
                "{} (passes {a}..{b}) overlaps {} (passes ..{})",
                path.display(),
                last_path.display(),
                next - 1
            )));
        }
        if a > next {
            return Err(Error::Settings(format!(
                "passes {next}..{} are missing between {} and {}",
                a - 1,
                last_path.display(),
                path.display()
            )));
        }
        film.append(&s.film)?;
        last_path = path;
    }
    Ok(RenderState {
        fingerprint: first.fingerprint.clone(),
        target_last_pass: Some(film.next_pass() - 1),
        film,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(passes: u32, sums: Vec<[i128; 3]>) -> Vec<u8> {
        RenderState {
            fingerprint: Fingerprint(vec![("scene".into(), "x".into())]),
            film: Film::from_parts(2, 1, 1, passes, sums).expect("film"),
            target_last_pass: None,
        }
        .to_bytes()
    }

    #[test]
    fn sums_must_fit_the_pass_count() {
        let p = Path::new("s.state");
        let one = max_pass_sum();
        assert!(one > 0);
        assert!(RenderState::from_bytes(&state(0, vec![[0; 3]; 2]), p).is_ok());
        assert!(RenderState::from_bytes(&state(1, vec![[one; 3], [0; 3]]), p).is_ok());
        assert!(RenderState::from_bytes(&state(2, vec![[i128::MAX; 3], [1; 3]]), p).is_ok());
        let e = RenderState::from_bytes(&state(0, vec![[0; 3], [0, 5, 0]]), p)
            .expect_err("light in no passes")
            .to_string();
        assert!(
            e.starts_with("s.state: ") && e.contains("no passes") && e.contains("x 1 y 0"),
            "{e}"
        );
        let e = RenderState::from_bytes(&state(1, vec![[one + 1, 0, 0], [0; 3]]), p)
            .expect_err("more than one pass gives")
            .to_string();
        assert!(e.contains("x 0 y 0") && e.contains("corrupt"), "{e}");
        assert!(RenderState::from_bytes(&state(3, vec![[0; 3], [0, 0, -1]]), p).is_err());
    }
}
