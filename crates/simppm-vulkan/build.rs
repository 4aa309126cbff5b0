//! Compiles every `glsl/*.comp` to SPIR-V (Vulkan 1.2 target) with shaderc
//! into OUT_DIR. A GLSL error fails the build with glslang's message, which
//! names the file and line.

use simppm_shaderc as shaderc;
use std::path::{Path, PathBuf};

fn main() {
    let glsl = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../glsl");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("OUT_DIR"));
    println!("cargo:rerun-if-changed={}", glsl.display());
    let compiler = shaderc::Compiler::new().expect("shaderc compiler");
    let mut names = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(&glsl)
        .expect("read glsl/")
        .map(|e| e.expect("glsl/ entry").path())
        .collect();
    entries.sort();
    for common in std::fs::read_dir(glsl.join("common")).expect("read glsl/common/") {
        println!(
            "cargo:rerun-if-changed={}",
            common.expect("entry").path().display()
        );
    }
    for path in entries
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "comp"))
    {
        println!("cargo:rerun-if-changed={}", path.display());
        let source = std::fs::read_to_string(path).expect("read shader");
        let mut options = shaderc::CompileOptions::new().expect("shaderc options");
        options.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_2 as u32);
        options.set_target_spirv(shaderc::SpirvVersion::V1_5);
        options.set_optimization_level(shaderc::OptimizationLevel::Performance);
        options.set_generate_debug_info();
        let common = glsl.join("common");
        options.set_include_callback(move |name, _kind, _from, _depth| {
            let file = common.join(name);
            std::fs::read_to_string(&file)
                .map(|content| shaderc::ResolvedInclude {
                    resolved_name: file.display().to_string(),
                    content,
                })
                .map_err(|e| format!("{}: {e}", file.display()))
        });
        let name = path.file_stem().expect("stem").to_string_lossy().into_owned();
        let file = path.display().to_string();
        match compiler.compile_into_spirv(
            &source,
            shaderc::ShaderKind::Compute,
            &file,
            "main",
            Some(&options),
        ) {
            Ok(artifact) => {
                if artifact.get_num_warnings() > 0 {
                    println!(
                        "cargo:warning={}",
                        artifact.get_warning_messages().replace('\n', " | ")
                    );
                }
                std::fs::write(out.join(format!("{name}.spv")), artifact.as_binary_u8()).expect("write spv");
                names.push(name);
            }
            Err(e) => {
                eprintln!("{e}");
                panic!("GLSL compilation failed: {e}");
            }
        }
    }
    let list: String = names
        .iter()
        .map(|n| format!("(\"{n}\", include_bytes!(concat!(env!(\"OUT_DIR\"), \"/{n}.spv\"))),\n"))
        .collect();
    std::fs::write(out.join("spirv_list.rs"), format!("&[\n{list}]")).expect("write list");
}
