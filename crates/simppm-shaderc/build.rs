//! Adds the static glslang and SPIRV-Tools archives that Debian's
//! `libshaderc_combined.a` lacks (see the crate documentation).
//!
//! - `SHADERC_LIB_DIR` or `VULKAN_SDK` set: `shaderc-sys` links the
//!   complete library found there; nothing is added.
//! - Otherwise, on Linux, the archives are looked for where `shaderc-sys`
//!   looks for shaderc (`/usr/lib/<arch>-linux-gnu`, else `/usr/lib64`, else
//!   `/usr/lib`); if any is missing the build stops with the packages to
//!   install.
//!
//! They are linked whole (`+whole-archive`, unbundled): rustc puts a
//! crate's native libraries right after its own rlib, which is before
//! `shaderc-sys`'s `libshaderc_combined.a` (this crate depends on it), so an
//! order-sensitive linker (GNU ld) would find nothing to take from them yet.
//! Whole archives are taken in full wherever they stand; `--gc-sections`
//! drops what is unused. Only the kernel build script and the layout test
//! link shaderc; the renderer does not.

use std::path::{Path, PathBuf};

const ARCHIVES: [&str; 8] = [
    "glslang",
    "MachineIndependent",
    "GenericCodeGen",
    "OSDependent",
    "OGLCompiler",
    "SPIRV",
    "SPIRV-Tools-opt",
    "SPIRV-Tools",
];

fn main() {
    println!("cargo:rerun-if-env-changed=SHADERC_LIB_DIR");
    println!("cargo:rerun-if-env-changed=VULKAN_SDK");
    if std::env::var_os("SHADERC_LIB_DIR").is_some() || std::env::var_os("VULKAN_SDK").is_some() {
        return;
    }
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux") {
        return;
    }
    let arch = match std::env::var("CARGO_CFG_TARGET_ARCH").as_deref() {
        Ok("x86") => "i386".to_owned(),
        Ok(a) => a.to_owned(),
        Err(_) => "x86_64".to_owned(),
    };
    let dir = [
        format!("/usr/lib/{arch}-linux-gnu"),
        "/usr/lib64".into(),
        "/usr/lib".into(),
    ]
    .into_iter()
    .map(PathBuf::from)
    .find(|d| d.join("libshaderc_combined.a").exists())
    .unwrap_or_else(|| PathBuf::from(format!("/usr/lib/{arch}-linux-gnu")));
    let missing: Vec<String> = std::iter::once("shaderc_combined")
        .chain(ARCHIVES)
        .filter(|a| !archive(&dir, a).exists())
        .map(|a| archive(&dir, a).display().to_string())
        .collect();
    if !missing.is_empty() {
        panic!(
            "\n\nsimppm compiles its GLSL kernels with shaderc and links it statically with glslang and \
             SPIRV-Tools, but these are missing:\n  {}\nOn Debian or Ubuntu install them with\n  \
             sudo apt-get install libshaderc-dev glslang-dev spirv-tools\n(./scripts/ensure-toolchain.sh \
             installs everything simppm needs), or set SHADERC_LIB_DIR to a directory holding a complete \
             libshaderc_combined.a (the Vulkan SDK's, with VULKAN_SDK, works too).\n\n",
            missing.join("\n  ")
        );
    }
    println!("cargo:rustc-link-search=native={}", dir.display());
    for a in ARCHIVES {
        println!("cargo:rerun-if-changed={}", archive(&dir, a).display());
        println!("cargo:rustc-link-lib=static:+whole-archive,-bundle={a}");
    }
}

fn archive(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("lib{name}.a"))
}
