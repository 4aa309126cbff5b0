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
    let mut ignored = BTreeSet::new();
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
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!(
                "material '{}': Ke {:?} is above {MAX_RADIANCE:e}, beyond which the image's sums \
                 can overflow: scale the emission down (images are linear, so scale them back after)",
                m.name,
                ke.to_array()
            ),
        });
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
    let tf = match m.unknown_param.get("Tf") {
        Some(text) => {
            let parts: Vec<f32> = text.split_whitespace().filter_map(|w| w.parse().ok()).collect();
            let v = match parts.as_slice() {
                [g] => [*g; 3],
                [r, g, b] => [*r, *g, *b],
                _ => {
                    return Err(Error::Mtl {
                        path: path.to_owned(),
                        message: format!("material '{}': Tf '{text}' is not one or three numbers", m.name),
                    })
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
            tf.min(Vec3::ONE)
        }
        None => Vec3::ONE,
    };
    let ior = m.optical_density.unwrap_or(1.5);
    if surface == Surface::Dielectric && !(ior.is_finite() && ior > 0.0) {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!("material '{}': Ni must be a positive number, got {ior}", m.name),
        });
    }
    // Roughness: `Pr` (the PBR extension's roughness, α = Pr²) for metals,
    // glass and plastic; for a plastic also the Phong exponent `Ns`, by
    // Walter et al.'s (2007) match α = √(2 / (Ns + 2)).
    let pr = match m.unknown_param.get("Pr") {
        Some(text) => Some(
            text.trim()
                .parse::<f32>()
                .ok()
                .filter(|r| (0.0..=1.0).contains(r))
                .ok_or_else(|| Error::Mtl {
                    path: path.to_owned(),
                    message: format!(
                        "material '{}': Pr must be a number from 0 to 1, got '{text}'",
                        m.name
                    ),
                })?,
        ),
        None => None,
    };
    let alpha_pr = pr.map(|r| r * r);
    // `Pm` ≥ ½ (the PBR extension's metallic): a metal of the colour `Kd`.
    let metallic = match m.unknown_param.get("Pm") {
        Some(text) => {
            text.trim()
                .parse::<f32>()
                .ok()
                .filter(|v| (0.0..=1.0).contains(v))
                .ok_or_else(|| Error::Mtl {
                    path: path.to_owned(),
                    message: format!(
                        "material '{}': Pm must be a number from 0 to 1, got '{text}'",
                        m.name
                    ),
                })?
                >= 0.5
        }
        None => false,
    };
    let surface = if metallic && surface == Surface::Diffuse {
        ks = kd;
        Surface::Mirror
    } else {
        surface
    };
    if let Some(ns) = m.shininess.filter(|n| !(n.is_finite() && *n >= 0.0)) {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!(
                "material '{}': Ns must be a non-negative number, got {ns}",
                m.name
            ),
        });
    }
    if let Some(d) = m.dissolve.filter(|d| !(0.0..=1.0).contains(d)) {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!("material '{}': d must be a number from 0 to 1, got {d}", m.name),
        });
    }
    if let Some(ni) = m.optical_density.filter(|n| !n.is_finite()) {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!("material '{}': Ni must be a finite number, got {ni}", m.name),
        });
    }
    let has_ks = m.specular.is_some_and(|s| s.iter().any(|&c| c > 0.0));
    let ggx = |alpha: f32| crate::materials::microfacet::Ggx {
        alpha: alpha.max(crate::materials::microfacet::MIN_ALPHA),
    };
    let surface = match surface {
        Surface::Mirror => match alpha_pr {
            Some(a) if a >= crate::materials::microfacet::MIN_ALPHA => Surface::Glossy(Glossy::Conductor {
                ggx: ggx(a),
                fresnel: ConductorFresnel::Schlick(ks),
            }),
            _ => Surface::Mirror,
        },
        Surface::Dielectric => match alpha_pr {
            Some(a) if a >= crate::materials::microfacet::MIN_ALPHA => {
                Surface::Glossy(Glossy::Dielectric { ggx: ggx(a), ior })
            }
            _ => Surface::Dielectric,
        },
        _ if has_ks && illum >= 2 => {
            let alpha = alpha_pr.or(m.shininess.map(|n| (2.0 / (n.max(0.0) + 2.0)).sqrt()));
            match alpha {
                Some(a) => Surface::Glossy(Glossy::Plastic {
                    ggx: ggx(a),
                    ior: if ior.is_finite() && ior > 1.0 { ior } else { 1.5 },
                    kd,
                }),
                None => {
                    ignored.insert("Ks without Ns or Pr (diffuse here)".to_string());
                    Surface::Diffuse
                }
            }
        }
        other => other,
    };
    if has_ks && illum < 2 {
        ignored.insert(format!("Ks (illum {illum} has no highlight)"));
    }
    if matches!(surface, Surface::Mirror | Surface::Dielectric) && m.shininess.is_some() {
        ignored.insert("Ns (a perfectly smooth mirror or glass; Pr makes it rough)".to_string());
    }
    if matches!(surface, Surface::Diffuse) && alpha_pr.is_some() {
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
    // Textured: diffuse surfaces and plastic bases; a glTF metal's base
    // colour too (MTL's map_Kd is not a mirror's colour).
    let textured = match surface {
        Surface::Diffuse | Surface::Glossy(Glossy::Plastic { .. }) => true,
        Surface::Mirror
        | Surface::Glossy(Glossy::Conductor {
            fresnel: ConductorFresnel::Schlick(_),
            ..
        }) => m.diffuse_texture.is_none(),
        _ => false,
    };
    if m.diffuse_texture.is_some() && (kd_map.is_none() || !textured) {
        ignored.insert("map_Kd (only diffuse surfaces are textured)".to_string());
    }
    for key in m.unknown_param.keys() {
        if !matches!(key.as_str(), "Tf" | "Pr" | "Pm") {
            ignored.insert(key.clone());
        }
    }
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
