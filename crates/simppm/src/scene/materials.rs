//! Materials as the renderer models them, from a mesh's (MTL keys, or a
//! glTF's converted to them) and from a scene file's `[[material]]` tables.

use crate::error::{Error, Result};
use crate::materials::material::{Material, Surface};
use crate::materials::microfacet::{ConductorFresnel, Glossy};
use crate::scene::description::MaterialDescription;
use crate::scene::limits::MAX_RADIANCE;
use glam::Vec3;
use std::collections::BTreeSet;
use std::path::Path;

fn color(v: Option<[f32; 3]>, default: [f32; 3], key: &str, m: &tobj::Material, path: &Path) -> Result<Vec3> {
    let c = Vec3::from(v.unwrap_or(default));
    if !c.is_finite() || c.min_element() < 0.0 {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!(
                "material '{}': {key} must be finite and non-negative, got {:?}",
                m.name,
                c.to_array()
            ),
        });
    }
    Ok(c)
}

/// An MTL error about material `m`: `material '<name>': <what>`.
fn mtl_error(path: &Path, m: &tobj::Material, what: String) -> Error {
    Error::Mtl {
        path: path.to_owned(),
        message: format!("material '{}': {what}", m.name),
    }
}

/// A material from its MTL terms; `kd_map` is its decoded diffuse texture,
/// if it has one (which then gives the reflectance, times `Kd` for glTF's
/// factor but in place of `Kd` for an MTL file: see [`load_mtl_textures`]).
pub(crate) fn convert_material(
    m: &tobj::Material,
    kd_map: Option<u32>,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Material> {
    let illum = m.illumination_model.unwrap_or(2);
    let surface = match illum {
        5 => Surface::Mirror,
        7 => Surface::Dielectric,
        _ => Surface::Diffuse,
    };
    let (kd, ke, mut ks) = colours(m, surface, path, warnings)?;
    let tf = transmission(m, surface, path, warnings)?;
    let ior = m.optical_density.unwrap_or(1.5);
    if surface == Surface::Dielectric && !(ior.is_finite() && ior > 0.0) {
        return Err(mtl_error(
            path,
            m,
            format!("Ni must be a positive number, got {ior}"),
        ));
    }
    let alpha_pr = roughness_alpha(m, path)?;
    let surface = if metallic(m, path)? && surface == Surface::Diffuse {
        ks = kd;
        Surface::Mirror
    } else {
        surface
    };
    check_scalars(m, path)?;
    let mut ignored = BTreeSet::new();
    let has_ks = m.specular.is_some_and(|s| s.iter().any(|&c| c > 0.0));
    let lobe = Lobe {
        illum,
        alpha_pr,
        has_ks,
        kd,
        ks,
        ior,
    };
    let surface = lobe.surface(surface, m, &mut ignored);
    let textured = is_textured(surface, m);
    ignored_terms(m, &lobe, surface, kd_map.is_some() && textured, &mut ignored);
    if !ignored.is_empty() {
        warnings.push(format!(
            "{}: material '{}': ignored {}",
            path.display(),
            m.name,
            ignored.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(Material {
        name: m.name.clone(),
        surface,
        kd,
        ke,
        ks,
        ior,
        tf,
        kd_map: kd_map.filter(|_| textured),
    })
}

/// `Kd`, `Ke` and `Ks`, checked: reflectances above 1 clamped with a warning
/// (`Ks` only where it is a mirror's or glass's), emission within
/// [`MAX_RADIANCE`].
fn colours(
    m: &tobj::Material,
    surface: Surface,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Vec3, Vec3, Vec3)> {
    let mut kd = color(m.diffuse, [0.8; 3], "Kd", m, path)?;
    if kd.max_element() > 1.0 {
        warnings.push(format!(
            "material '{}': Kd {:?} reflects more than it receives; clamped to 1",
            m.name,
            kd.to_array()
        ));
        kd = kd.min(Vec3::ONE);
    }
    let ke = color(m.emissive, [0.0; 3], "Ke", m, path)?;
    if ke.max_element() > MAX_RADIANCE {
        return Err(mtl_error(
            path,
            m,
            format!(
                "Ke {:?} is above {MAX_RADIANCE:e}, beyond which the image's sums \
                 can overflow: scale the emission down (images are linear, so scale them back after)",
                ke.to_array()
            ),
        ));
    }
    let mut ks = color(m.specular, [1.0; 3], "Ks", m, path)?;
    if surface != Surface::Diffuse && ks.max_element() > 1.0 {
        warnings.push(format!(
            "material '{}': Ks {:?} reflects more than it receives; clamped to 1",
            m.name,
            ks.to_array()
        ));
        ks = ks.min(Vec3::ONE);
    }
    Ok((kd, ke, ks))
}

/// `Tf` (one or three numbers; 1 when absent), clamped to 1, with a warning
/// where glass would transmit more than it receives.
fn transmission(
    m: &tobj::Material,
    surface: Surface,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Vec3> {
    let Some(text) = m.unknown_param.get("Tf") else {
        return Ok(Vec3::ONE);
    };
    let parts: Vec<f32> = text.split_whitespace().filter_map(|w| w.parse().ok()).collect();
    let v = match parts.as_slice() {
        [g] => [*g; 3],
        [r, g, b] => [*r, *g, *b],
        _ => {
            return Err(mtl_error(
                path,
                m,
                format!("Tf '{text}' is not one or three numbers"),
            ))
        }
    };
    let tf = color(Some(v), [1.0; 3], "Tf", m, path)?;
    if surface == Surface::Dielectric && tf.max_element() > 1.0 {
        warnings.push(format!(
            "material '{}': Tf {:?} transmits more than it receives; clamped to 1",
            m.name,
            tf.to_array()
        ));
    }
    Ok(tf.min(Vec3::ONE))
}

/// The GGX α from `Pr` (the PBR extension's roughness, α = Pr²), if given.
fn roughness_alpha(m: &tobj::Material, path: &Path) -> Result<Option<f32>> {
    let Some(text) = m.unknown_param.get("Pr") else {
        return Ok(None);
    };
    let pr = text
        .trim()
        .parse::<f32>()
        .ok()
        .filter(|r| (0.0..=1.0).contains(r))
        .ok_or_else(|| mtl_error(path, m, format!("Pr must be a number from 0 to 1, got '{text}'")))?;
    Ok(Some(pr * pr))
}

/// Whether `Pm` (the PBR extension's metallic) is at least ½: a metal of the
/// colour `Kd`.
fn metallic(m: &tobj::Material, path: &Path) -> Result<bool> {
    let Some(text) = m.unknown_param.get("Pm") else {
        return Ok(false);
    };
    let pm = text
        .trim()
        .parse::<f32>()
        .ok()
        .filter(|v| (0.0..=1.0).contains(v))
        .ok_or_else(|| mtl_error(path, m, format!("Pm must be a number from 0 to 1, got '{text}'")))?;
    Ok(pm >= 0.5)
}

/// The ranges of `Ns`, `d` and `Ni`, whatever the surface.
fn check_scalars(m: &tobj::Material, path: &Path) -> Result<()> {
    if let Some(ns) = m.shininess.filter(|n| !(n.is_finite() && *n >= 0.0)) {
        return Err(mtl_error(
            path,
            m,
            format!("Ns must be a non-negative number, got {ns}"),
        ));
    }
    if let Some(d) = m.dissolve.filter(|d| !(0.0..=1.0).contains(d)) {
        return Err(mtl_error(
            path,
            m,
            format!("d must be a number from 0 to 1, got {d}"),
        ));
    }
    if let Some(ni) = m.optical_density.filter(|n| !n.is_finite()) {
        return Err(mtl_error(
            path,
            m,
            format!("Ni must be a finite number, got {ni}"),
        ));
    }
    Ok(())
}

/// The terms that choose a material's lobe beyond its `illum`.
struct Lobe {
    illum: u8,
    /// α from `Pr`.
    alpha_pr: Option<f32>,
    /// Whether `Ks` is given and not black.
    has_ks: bool,
    kd: Vec3,
    ks: Vec3,
    ior: f32,
}

impl Lobe {
    /// The surface of `illum`'s `surface` with its roughness: rough metals
    /// and glass where `Pr` makes them so, and a plastic for a diffuse
    /// surface with a highlight (`Ks` with `Pr` or the Phong exponent `Ns`,
    /// by Walter et al.'s (2007) match α = √(2 / (Ns + 2))).
    fn surface(&self, surface: Surface, m: &tobj::Material, ignored: &mut BTreeSet<String>) -> Surface {
        use crate::materials::microfacet::{Ggx, MIN_ALPHA};
        let ggx = |alpha: f32| Ggx {
            alpha: alpha.max(MIN_ALPHA),
        };
        match surface {
            Surface::Mirror => match self.alpha_pr {
                Some(a) if a >= MIN_ALPHA => Surface::Glossy(Glossy::Conductor {
                    ggx: ggx(a),
                    fresnel: ConductorFresnel::Schlick(self.ks),
                }),
                _ => Surface::Mirror,
            },
            Surface::Dielectric => match self.alpha_pr {
                Some(a) if a >= MIN_ALPHA => Surface::Glossy(Glossy::Dielectric {
                    ggx: ggx(a),
                    ior: self.ior,
                }),
                _ => Surface::Dielectric,
            },
            _ if self.has_ks && self.illum >= 2 => {
                let alpha = self
                    .alpha_pr
                    .or(m.shininess.map(|n| (2.0 / (n.max(0.0) + 2.0)).sqrt()));
                match alpha {
                    Some(a) => Surface::Glossy(Glossy::Plastic {
                        ggx: ggx(a),
                        ior: if self.ior.is_finite() && self.ior > 1.0 {
                            self.ior
                        } else {
                            1.5
                        },
                        kd: self.kd,
                    }),
                    None => {
                        ignored.insert("Ks without Ns or Pr (diffuse here)".to_string());
                        Surface::Diffuse
                    }
                }
            }
            other => other,
        }
    }
}

/// Whether `surface` takes a diffuse texture: diffuse surfaces and plastic
/// bases; a glTF metal's base colour too (MTL's map_Kd is not a mirror's
/// colour).
fn is_textured(surface: Surface, m: &tobj::Material) -> bool {
    match surface {
        Surface::Diffuse | Surface::Glossy(Glossy::Plastic { .. }) => true,
        Surface::Mirror
        | Surface::Glossy(Glossy::Conductor {
            fresnel: ConductorFresnel::Schlick(_),
            ..
        }) => m.diffuse_texture.is_none(),
        _ => false,
    }
}

/// Adds to `ignored` the terms of `m` that its `surface` does not use;
/// `textured`: whether its diffuse texture is used.
fn ignored_terms(
    m: &tobj::Material,
    lobe: &Lobe,
    surface: Surface,
    textured: bool,
    ignored: &mut BTreeSet<String>,
) {
    let illum = lobe.illum;
    if lobe.has_ks && illum < 2 {
        ignored.insert(format!("Ks (illum {illum} has no highlight)"));
    }
    if matches!(surface, Surface::Mirror | Surface::Dielectric) && m.shininess.is_some() {
        ignored.insert("Ns (a perfectly smooth mirror or glass; Pr makes it rough)".to_string());
    }
    if matches!(surface, Surface::Diffuse) && lobe.alpha_pr.is_some() {
        ignored.insert("Pr (no specular lobe: Ks)".to_string());
    }
    if !matches!(
        surface,
        Surface::Dielectric | Surface::Glossy(Glossy::Dielectric { .. })
    ) {
        let coated = matches!(surface, Surface::Glossy(Glossy::Plastic { .. }));
        if !coated && m.optical_density.is_some_and(|n| n != 1.0) {
            ignored.insert("Ni (only glass, illum 7, refracts, and a plastic's coat)".to_string());
        }
        if m.unknown_param.contains_key("Tf") {
            ignored.insert("Tf".to_string());
        }
    }
    if m.ambient.is_some_and(|a| a.iter().any(|&c| c > 0.0)) {
        ignored.insert("Ka".to_string());
    }
    if m.dissolve.is_some_and(|d| d < 1.0) {
        ignored.insert("d (transparency)".to_string());
    }
    if !matches!(illum, 0..=2 | 5 | 7) {
        let as_what = if matches!(surface, Surface::Glossy(Glossy::Plastic { .. })) {
            "treated as illum 2: a plastic"
        } else {
            "treated as diffuse"
        };
        ignored.insert(format!("illum {illum} ({as_what})"));
    }
    for (key, tex) in [
        ("map_Ka", &m.ambient_texture),
        ("map_Ks", &m.specular_texture),
        ("map_Bump/norm", &m.normal_texture),
        ("map_Ns", &m.shininess_texture),
        ("map_d", &m.dissolve_texture),
    ] {
        if tex.is_some() {
            ignored.insert(key.to_string());
        }
    }
    if m.diffuse_texture.is_some() && !textured {
        ignored.insert("map_Kd (only diffuse surfaces are textured)".to_string());
    }
    for key in m.unknown_param.keys() {
        if !matches!(key.as_str(), "Tf" | "Pr" | "Pm") {
            ignored.insert(key.clone());
        }
    }
}

/// Applies a `[[material]]` table to the scene's material of its name.
pub(crate) fn apply_material(materials: &mut [Material], d: &MaterialDescription, path: &Path) -> Result<()> {
    let err = |message: String| Error::SceneDescription {
        path: path.to_owned(),
        message: format!("material '{}': {message}", d.name),
    };
    let Some(m) = materials.iter_mut().find(|m| m.name == d.name) else {
        let names: Vec<&str> = materials
            .iter()
            .map(|m| m.name.as_str())
            .filter(|n| *n != "(default)")
            .collect();
        return Err(err(format!(
            "the mesh has no material of this name (it has: {})",
            names.join(", ")
        )));
    };
    let roughness = d.roughness.unwrap_or(0.0);
    if !(0.0..=1.0).contains(&roughness) {
        return Err(err(format!("roughness must be from 0 to 1, got {roughness}")));
    }
    let ior = d.ior.unwrap_or(1.5);
    if !(ior.is_finite() && ior > 1.0 && ior < 10.0) {
        return Err(err(format!(
            "ior must be a number above 1 (and below 10), got {ior}"
        )));
    }
    let color = match d.color {
        Some(c) => {
            let c = Vec3::from(c);
            if !c.is_finite() || c.min_element() < 0.0 || c.max_element() > 1.0 {
                return Err(err(format!(
                    "color must be from 0 to 1 per channel, got {:?}",
                    c.to_array()
                )));
            }
            Some(c)
        }
        None => None,
    };
    let alpha = roughness * roughness;
    let ggx = crate::materials::microfacet::Ggx {
        alpha: alpha.max(crate::materials::microfacet::MIN_ALPHA),
    };
    let rough = alpha >= crate::materials::microfacet::MIN_ALPHA;
    if d.metal.is_some() && d.kind != "metal" {
        return Err(err("metal = … is for type = \"metal\"".into()));
    }
    m.surface = match d.kind.as_str() {
        "diffuse" => {
            m.kd = color.unwrap_or(m.kd);
            Surface::Diffuse
        }
        "plastic" => {
            m.kd = color.unwrap_or(m.kd);
            Surface::Glossy(Glossy::Plastic { ggx, ior, kd: m.kd })
        }
        "mirror" => {
            m.ks = color.unwrap_or(Vec3::ONE);
            m.kd_map = None;
            Surface::Mirror
        }
        "metal" => {
            let fresnel = match (&d.metal, color) {
                (Some(_), Some(_)) => return Err(err("give color or metal, not both".into())),
                (Some(name), None) => {
                    let Some(&(_, preset)) = crate::materials::microfacet::Metal::ALL
                        .iter()
                        .find(|(n, _)| n == name)
                    else {
                        let names: Vec<&str> = crate::materials::microfacet::Metal::ALL
                            .iter()
                            .map(|(n, _)| *n)
                            .collect();
                        return Err(err(format!(
                            "no metal preset '{name}' (there are: {})",
                            names.join(", ")
                        )));
                    };
                    let (eta, k) = preset.index();
                    ConductorFresnel::Complex { eta, k }
                }
                (None, c) => ConductorFresnel::Schlick(c.unwrap_or(m.ks)),
            };
            m.kd_map = None;
            m.ks = match fresnel {
                ConductorFresnel::Schlick(c) => c,
                _ => fresnel.eval(1.0),
            };
            if rough {
                Surface::Glossy(Glossy::Conductor { ggx, fresnel })
            } else if let ConductorFresnel::Schlick(_) = fresnel {
                Surface::Mirror
            } else {
                // A smooth metal of a complex index: the narrowest lobe.
                Surface::Glossy(Glossy::Conductor { ggx, fresnel })
            }
        }
        "glass" => {
            m.tf = color.unwrap_or(Vec3::ONE);
            m.ior = ior;
            m.kd_map = None;
            if rough {
                Surface::Glossy(Glossy::Dielectric { ggx, ior })
            } else {
                Surface::Dielectric
            }
        }
        other => {
            return Err(err(format!(
                "type '{other}' is not one of diffuse, plastic, metal, mirror, glass"
            )))
        }
    };
    Ok(())
}
