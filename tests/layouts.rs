//! The host and shader record layouts cannot drift: `glsl/common/records.glsl`
//! is compiled with shaderc (as the build compiles the kernels) and the member
//! offsets and array strides that the SPIR-V declares are compared with the
//! `#[repr(C)]` Rust structs' `offset_of!` and `size_of`.

use simppm_search::{Photon, Query};
use simppm_shaderc as shaderc;
use std::collections::HashMap;
use std::mem::{offset_of, size_of};

const PROBE: &str = r#"
#version 450
#extension GL_GOOGLE_include_directive : require
#include "records.glsl"
layout(local_size_x = 1) in;
layout(std430, binding = 0) buffer Queries { Query queries[]; };
layout(std430, binding = 1) buffer Photons { Photon photons[]; };
void main() {
    queries[0].pixel = photons[0].normal_oct + queries[1].depth_limit + photons[2].depth + uint(photons[1].flux.x + queries[2].filter_weight.y);
}
"#;

/// What the SPIR-V says about its structs: name → (member offsets by member
/// name, array stride of the runtime array of it).
struct Layouts {
    offsets: HashMap<String, HashMap<String, u32>>,
    strides: HashMap<String, u32>,
}

fn string_at(words: &[u32]) -> String {
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

fn parse(spirv: &[u32]) -> Layouts {
    let mut names: HashMap<u32, String> = HashMap::new();
    let mut member_names: HashMap<(u32, u32), String> = HashMap::new();
    let mut member_offsets: Vec<(u32, u32, u32)> = Vec::new();
    let mut array_strides: HashMap<u32, u32> = HashMap::new();
    let mut array_element: HashMap<u32, u32> = HashMap::new();
    let mut i = 5;
    while i < spirv.len() {
        let count = (spirv[i] >> 16) as usize;
        let op = spirv[i] & 0xffff;
        let args = &spirv[i + 1..i + count.max(1)];
        match op {
            5 => {
                names.insert(args[0], string_at(&args[1..]));
            }
            6 => {
                member_names.insert((args[0], args[1]), string_at(&args[2..]));
            }
            71 if args[1] == 6 => {
                array_strides.insert(args[0], args[2]);
            }
            72 if args[2] == 35 => member_offsets.push((args[0], args[1], args[3])),
            29 => {
                // OpTypeRuntimeArray: result id, element type
                array_element.insert(args[0], args[1]);
            }
            _ => {}
        }
        i += count.max(1);
    }
    let mut offsets: HashMap<String, HashMap<String, u32>> = HashMap::new();
    for (ty, member, offset) in member_offsets {
        let (Some(ty_name), Some(m)) = (names.get(&ty), member_names.get(&(ty, member))) else {
            continue;
        };
        offsets
            .entry(ty_name.clone())
            .or_default()
            .insert(m.clone(), offset);
    }
    let strides = array_element
        .iter()
        .filter_map(|(arr, elem)| Some((names.get(elem)?.clone(), *array_strides.get(arr)?)))
        .collect();
    Layouts { offsets, strides }
}

fn compile() -> Vec<u32> {
    let common = concat!(env!("CARGO_MANIFEST_DIR"), "/glsl/common");
    let compiler = shaderc::Compiler::new().expect("shaderc");
    let mut options = shaderc::CompileOptions::new().expect("options");
    options.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_2 as u32);
    options.set_generate_debug_info();
    options.set_include_callback(move |name, _, _, _| {
        let path = std::path::Path::new(common).join(name);
        std::fs::read_to_string(&path)
            .map(|content| shaderc::ResolvedInclude {
                resolved_name: path.display().to_string(),
                content,
            })
            .map_err(|e| e.to_string())
    });
    compiler
        .compile_into_spirv(
            PROBE,
            shaderc::ShaderKind::Compute,
            "layout_probe.comp",
            "main",
            Some(&options),
        )
        .expect("compile the layout probe")
        .as_binary()
        .to_vec()
}

#[test]
fn query_and_photon_layouts_match_the_shader_header() {
    let layouts = parse(&compile());
    let query = &layouts.offsets["Query"];
    let expect_query = [
        ("position", offset_of!(Query, position)),
        ("pixel", offset_of!(Query, pixel)),
        ("normal", offset_of!(Query, normal)),
        ("depth_limit", offset_of!(Query, depth_limit)),
        ("filter_weight", offset_of!(Query, filter)),
        ("radius", offset_of!(Query, radius)),
    ];
    for (member, offset) in expect_query {
        assert_eq!(query.get(member).copied(), Some(offset as u32), "Query.{member}");
    }
    let photon = &layouts.offsets["Photon"];
    let expect_photon = [
        ("position", offset_of!(Photon, position)),
        ("normal_oct", offset_of!(Photon, normal)),
        ("direction", offset_of!(Photon, direction)),
        ("pad1", offset_of!(Photon, _pad1)),
        ("flux", offset_of!(Photon, flux)),
        ("depth", offset_of!(Photon, depth)),
    ];
    for (member, offset) in expect_photon {
        assert_eq!(
            photon.get(member).copied(),
            Some(offset as u32),
            "Photon.{member}"
        );
    }
    assert_eq!(query.len(), expect_query.len(), "Query members: {query:?}");
    assert_eq!(photon.len(), expect_photon.len(), "Photon members: {photon:?}");
    assert_eq!(
        layouts.strides.get("Query").copied(),
        Some(size_of::<Query>() as u32)
    );
    assert_eq!(
        layouts.strides.get("Photon").copied(),
        Some(size_of::<Photon>() as u32)
    );
}
